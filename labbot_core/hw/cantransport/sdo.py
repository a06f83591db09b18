"""A small expedited SDO client (CiA 301) on a :class:`CanTransport`, without threads.

The accelerated mode sets the drives up through these frames: the same bytes
canopen's client puts on the wire in real time (initiate download with the
size indicated, ``0x2F``/``0x2B``/``0x27``/``0x23`` for 1 to 4 bytes; initiate
upload ``0x40``), answered by the emulated node's canopen ``SdoServer``. So
the setup of an accelerated run is a real SDO exchange, not a shortcut into
the node's object dictionary, and it costs a few frames once per start.

Only expedited transfers (at most 4 data bytes) are supported; every object
the drives are set up through fits. One request per node is in flight at a
time; further requests wait in order.
"""

from __future__ import annotations

import struct
from collections import deque
from dataclasses import dataclass

from labbot_core.hw.cantransport.base import CanTransport, SdoError
from labbot_core.timing import Future, TimerHandle

__all__ = [
    "ExpeditedSdoClient",
    "download_request",
    "parse_response",
    "upload_request",
]

_HEADER = struct.Struct("<BHB")
_ABORT = struct.Struct("<BHBL")

CCS_DOWNLOAD = 0x20        # client: initiate download
CCS_UPLOAD = 0x40          # client: initiate upload
SCS_DOWNLOAD = 0x60        # server: initiate download response
SCS_UPLOAD = 0x40          # server: initiate upload response
ABORT = 0x80
EXPEDITED = 0x02
SIZE_INDICATED = 0x01
ABORT_TIMEOUT = 0x05040000


def download_request(index: int, subindex: int, data: bytes) -> bytes:
    """Initiate expedited download, size indicated: ``[cmd, index LE, sub, data, pad]``."""
    n = len(data)
    if not 1 <= n <= 4:
        raise ValueError(f"expedited download carries 1 to 4 bytes, not {n}")
    cmd = CCS_DOWNLOAD | ((4 - n) << 2) | EXPEDITED | SIZE_INDICATED
    return _HEADER.pack(cmd, index, subindex) + bytes(data) + bytes(4 - n)


def upload_request(index: int, subindex: int) -> bytes:
    return _HEADER.pack(CCS_UPLOAD, index, subindex) + bytes(4)


def parse_response(frame: bytes, node_id: int, index: int, subindex: int,
                   upload: bool) -> bytes:
    """The data of a server response to our request, or raise :class:`SdoError`."""
    if len(frame) != 8:
        raise SdoError(node_id, index, subindex, f"response of {len(frame)} bytes, not 8")
    cmd, r_index, r_sub = _HEADER.unpack_from(frame)
    if cmd == ABORT:
        code = _ABORT.unpack_from(frame)[3]
        raise SdoError(node_id, index, subindex, "aborted by the node", code)
    if (r_index, r_sub) != (index, subindex):
        raise SdoError(node_id, index, subindex,
                       f"answer is for 0x{r_index:04X}:{r_sub:02X}")
    if not upload:
        if cmd != SCS_DOWNLOAD:
            raise SdoError(node_id, index, subindex, f"unexpected response 0x{cmd:02X}")
        return b""
    if cmd & 0xE0 != SCS_UPLOAD:
        raise SdoError(node_id, index, subindex, f"unexpected response 0x{cmd:02X}")
    if not cmd & EXPEDITED:
        raise SdoError(node_id, index, subindex, "segmented upload is not supported")
    size = 4 - ((cmd >> 2) & 0x3) if cmd & SIZE_INDICATED else 4
    return bytes(frame[4:4 + size])


@dataclass
class _Request:
    index: int
    subindex: int
    frame: bytes
    upload: bool
    future: Future[bytes]


class ExpeditedSdoClient:
    """The SDO client for one node: requests to ``0x600 + id``, answers on ``0x580 + id``."""

    def __init__(self, transport: CanTransport, node_id: int, timeout: float) -> None:
        self.transport = transport
        self.node_id = node_id
        self.timeout = timeout
        self._queue: deque[_Request] = deque()
        self._active: _Request | None = None
        self._timer: TimerHandle | None = None
        self._unsubscribe = transport.subscribe(0x580 + node_id, self._on_response)

    def download(self, index: int, subindex: int, data: bytes) -> Future[bytes]:
        return self._submit(_Request(index, subindex, download_request(index, subindex, data),
                                     False, Future(self.transport.clock)))

    def upload(self, index: int, subindex: int) -> Future[bytes]:
        return self._submit(_Request(index, subindex, upload_request(index, subindex), True,
                                     Future(self.transport.clock)))

    def close(self) -> None:
        self._unsubscribe()
        if self._timer is not None:
            self._timer.cancel()

    def _submit(self, req: _Request) -> Future[bytes]:
        self._queue.append(req)
        if self._active is None:
            self._next()
        return req.future

    def _next(self) -> None:
        if not self._queue:
            self._active = None
            return
        req = self._active = self._queue.popleft()
        self._timer = self.transport.clock.call_later(self.timeout, self._expire, req)
        self.transport.send(0x600 + self.node_id, req.frame)

    def _finish(self, req: _Request, data: bytes | None, err: SdoError | None) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        # the request's awaiting task may have been cancelled meanwhile (a new start or a
        # stop of the drive): its future is done already, the answer only ends the transfer
        if err is not None:
            req.future.set_exception_if_pending(err)
        else:
            req.future.set_result_if_pending(data or b"")
        self._next()

    def _on_response(self, _can_id: int, data: bytes, _t: float) -> None:
        req = self._active
        if req is None:
            return  # a late answer after a timeout
        try:
            payload = parse_response(data, self.node_id, req.index, req.subindex, req.upload)
        except SdoError as err:
            self._finish(req, None, err)
            return
        self._finish(req, payload, None)

    def _expire(self, req: _Request) -> None:
        if req is not self._active:
            return
        # tell the server, as canopen's client does, then fail the request
        self.transport.send(0x600 + self.node_id,
                            _ABORT.pack(ABORT, req.index, req.subindex, ABORT_TIMEOUT))
        self._finish(req, None, SdoError(self.node_id, req.index, req.subindex,
                                         f"no answer within {self.timeout:g} s"))
