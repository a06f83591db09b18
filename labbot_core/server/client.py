"""The remote client: :class:`~labbot_core.api.client.RobotClient` over the daemon's protocol.

``RemoteClient(host, port, token, who=...)`` connects, authenticates with
``hello`` and then offers every method of the client interface, so the
console and the command line work the same on a robot in the process and on
a daemon elsewhere. It is thread-safe: any thread may call, a background
thread reads the answers (matched by id) and the events of the
subscriptions (:meth:`subscribe` returns an
:class:`~labbot_core.api.client.EventStream`), and another pings the daemon
while the connection is otherwise quiet, so neither the connection nor a
reservation the client holds lapses while the client lives.

Errors come back as the exceptions the in-process client raises for the same
thing (see :mod:`labbot_core.server.errors`). A lost connection fails every
waiting call with :class:`~labbot_core.server.errors.ConnectionLost`, and an
event stream's ``get`` raises it once the events received are read.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import itertools
import json
import queue
import socket
import ssl
import threading
import time
from collections.abc import Iterable, Mapping
from typing import Any

from labbot_core.api.client import EventStream, RobotClient
from labbot_core.api.robot import FunctionRefused, RequestReused, RobotBusy, UnknownJob
from labbot_core.api.types import UnmetInfo
from labbot_core.errors import InputError, LabBotError, Problem
from labbot_core.motion.controller import ResumeRefused
from labbot_core.server import errors as E
from labbot_core.server.connection import PROTOCOL_VERSION
from labbot_core.server.transport import (
    PlainTransport,
    TlsTransport,
    Transport,
    client_tls_context,
)

__all__ = ["RemoteClient", "parse_address"]

_CLOSED = object()
#: connection-level errors after which the daemon closes the connection
_CLOSING = frozenset({E.AUTH_REQUIRED, E.AUTH_FAILED, E.LINE_TOO_LONG, E.TOO_MANY_CONNECTIONS,
                      E.TOO_SLOW, E.IDLE_TIMEOUT, E.SHUTTING_DOWN})


def parse_address(text: str, default_port: int) -> tuple[str, int]:
    """``HOST:PORT``, ``HOST`` or ``[V6]:PORT`` as (host, port)."""
    s = text.strip()
    host, port = s, str(default_port)
    if s.startswith("["):
        end = s.find("]")
        if end < 0:
            raise InputError(f"--connect {text!r}: expected HOST:PORT")
        host, rest = s[1:end], s[end + 1:]
        if rest:
            if not rest.startswith(":"):
                raise InputError(f"--connect {text!r}: expected [HOST]:PORT")
            port = rest[1:]
    elif s.count(":") == 1:
        host, port = s.split(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"--connect {text!r}: expected HOST:PORT with a port from 1 to 65535")
    return host, int(port)


class _Stream(EventStream):
    """The events of one subscription, as the reader thread received them."""

    def __init__(self, client: RemoteClient, sid: int, q: queue.Queue[Any]) -> None:
        self.client = client
        self.subscription = sid
        self._q = q
        self.closed = False

    def get(self, timeout: float | None = None) -> dict[str, Any] | None:
        if self.closed:
            return None
        try:
            item = self._q.get(timeout=timeout)
        except queue.Empty:
            return None
        if item is _CLOSED:
            self._q.put(_CLOSED)  # for the next get
            raise self.client._lost_error()
        return item

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.client._drop_stream(self.subscription)


class RemoteClient(RobotClient):
    """A :class:`RobotClient` on a daemon (see the module docstring).

    ``tls`` speaks TLS and verifies the daemon's certificate against
    ``cafile`` (or the system's authorities) and the host name; ``timeout``
    bounds connecting and authenticating, ``call_timeout`` every call.
    """

    def __init__(self, host: str, port: int, token: str, *, who: str, tls: bool = False,
                 cafile: str | None = None, timeout: float = 10.0,
                 call_timeout: float = 60.0, keepalive: bool = True) -> None:
        self.host = host
        self.port = port
        self.who = who
        self.call_timeout = call_timeout
        self._ids = itertools.count(1)
        self._pending: dict[int, concurrent.futures.Future[dict[str, Any]]] = {}
        self._streams: dict[int, queue.Queue[Any]] = {}
        self._dropped: set[int] = set()
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._lost: str | None = None
        self._server_error: dict[str, Any] | None = None
        self._last_send = time.monotonic()
        self._transport = self._connect(host, port, tls, cafile, timeout)
        self._reader = threading.Thread(target=self._read_loop, daemon=True,
                                        name=f"labbot-client-{who}")
        self._reader.start()
        try:
            self.hello: dict[str, Any] = self._request(
                "hello", {"client": who, "token": token, "protocol": PROTOCOL_VERSION},
                timeout=timeout)
        except BaseException:
            self._shutdown("authentication failed")
            self._reader.join(5.0)
            self._transport.close()
            raise
        self._keepalive: threading.Thread | None = None
        if keepalive:
            quiet = min(float(self.hello.get("idle_timeout", 60.0)),
                        float(self.hello.get("reservation_timeout", 30.0)))
            self._keepalive = threading.Thread(target=self._ping_loop, args=(quiet / 3.0,),
                                               daemon=True, name=f"labbot-ping-{who}")
            self._keepalive.start()

    # -- connection -------------------------------------------------------------------------
    def _connect(self, host: str, port: int, tls: bool, cafile: str | None,
                 timeout: float) -> Transport:
        where = f"{host}:{port}"
        try:
            sock = socket.create_connection((host, port), timeout=timeout)
        except OSError as exc:
            reason = exc.strerror or str(exc) or type(exc).__name__
            raise E.ConnectionLost(f"cannot connect to the daemon at {where}: {reason} "
                                   "(is `labbot serve` running there?)") from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            if tls:
                transport: Transport = TlsTransport(sock, client_tls_context(cafile), host)
            else:
                transport = PlainTransport(sock)
        except ssl.SSLCertVerificationError as exc:
            sock.close()
            raise E.ConnectionLost(f"TLS to {where}: the daemon's certificate is not "
                                   f"trusted: {exc.verify_message}") from None
        except (OSError, ssl.SSLError) as exc:
            sock.close()
            raise E.ConnectionLost(f"TLS to {where} failed: {exc} (does the daemon speak "
                                   "TLS?)") from None
        sock.settimeout(None)
        return transport

    def _read_loop(self) -> None:
        buf = b""
        reason = "the daemon closed the connection"
        try:
            while True:
                data = self._transport.recv()
                if not data:
                    break
                buf += data
                *lines, buf = buf.split(b"\n")
                for line in lines:
                    if line.strip():
                        self._dispatch(json.loads(line))
        except (OSError, ssl.SSLError, ValueError) as exc:
            if not self._closed.is_set():
                reason = f"the connection broke: {exc}"
        self._shutdown(reason)

    def _dispatch(self, msg: Any) -> None:
        if isinstance(msg, list):
            for m in msg:
                self._dispatch(m)
            return
        if not isinstance(msg, dict):
            return
        if "method" in msg:
            params = msg.get("params") or {}
            if msg["method"] == "event" and isinstance(params, dict):
                sid = params.get("subscription")
                with self._lock:
                    if sid in self._dropped:
                        return
                    q = self._streams.get(sid)
                    if q is None:
                        q = self._streams[sid] = queue.Queue()
                q.put(params.get("event"))
            return
        rid = msg.get("id")
        if rid is None:  # an error about the connection: kept if it says why it closes
            err = msg.get("error")
            if isinstance(err, dict) and err.get("code") in _CLOSING:
                self._server_error = err
            return
        with self._lock:
            fut = self._pending.pop(rid, None)
        if fut is not None:
            fut.set_result(msg)

    def _shutdown(self, reason: str) -> None:
        with self._lock:
            if self._lost is None:
                self._lost = reason
            pending, self._pending = self._pending, {}
            streams = list(self._streams.values())
        self._closed.set()
        self._transport.shutdown()
        err = self._lost_error()
        for fut in pending.values():
            if not fut.done():
                fut.set_exception(err)
        for q in streams:
            q.put(_CLOSED)

    def _lost_error(self) -> E.ConnectionLost:
        reason = self._lost or "the connection is closed"
        err = self._server_error
        if err is not None:
            return E.ConnectionLost(f"{reason}: {err.get('message')}", int(err.get("code", 0)),
                                    err.get("data"))
        return E.ConnectionLost(reason)

    def _ping_loop(self, every: float) -> None:
        while not self._closed.wait(min(every, 1.0)):
            if time.monotonic() - self._last_send < every:
                continue
            try:
                self._request("ping", timeout=max(every, 5.0))
            except LabBotError:
                return

    @property
    def connected(self) -> bool:
        return not self._closed.is_set()

    # -- requests ---------------------------------------------------------------------------
    def _request(self, method: str, params: dict[str, Any] | None = None,
                 timeout: float | None = None) -> Any:
        if self._closed.is_set():
            raise self._lost_error()
        rid = next(self._ids)
        fut: concurrent.futures.Future[dict[str, Any]] = concurrent.futures.Future()
        with self._lock:
            self._pending[rid] = fut
        msg: dict[str, Any] = {"jsonrpc": "2.0", "id": rid, "method": method}
        if params:
            msg["params"] = params
        try:
            self._transport.send(json.dumps(msg, separators=(",", ":")).encode() + b"\n")
        except OSError as exc:
            self._shutdown(f"cannot send to the daemon: {exc}")
            raise self._lost_error() from None
        self._last_send = time.monotonic()
        wait = self.call_timeout if timeout is None else timeout
        try:
            answer = fut.result(wait)
        except concurrent.futures.TimeoutError:
            with self._lock:
                self._pending.pop(rid, None)
            raise E.ConnectionLost(f"no answer to {method} from the daemon at "
                                   f"{self.host}:{self.port} within {wait:g} s") from None
        if "error" in answer:
            raise self._error(method, params or {}, answer["error"])
        return answer.get("result")

    @staticmethod
    def _error(method: str, params: Mapping[str, Any], err: Mapping[str, Any]) -> LabBotError:
        code = int(err.get("code", 0))
        message = str(err.get("message", ""))
        data = err.get("data")
        if code == E.APP_REFUSED:
            unmet = tuple(UnmetInfo(str(u.get("attribute")), str(u.get("required")),
                                    str(u.get("current")))
                          for u in (data or []) if isinstance(u, dict))
            return FunctionRefused(str(params.get("function", method)), message, unmet)
        if code == E.APP_BUSY:
            return RobotBusy(message)
        if code == E.APP_UNKNOWN_JOB:
            return UnknownJob(str(params.get("job_id", "")))
        if code == E.APP_RESUME_REFUSED:
            return ResumeRefused(message)
        if code == E.APP_REQUEST_REUSED and isinstance(data, dict):
            return RequestReused(str(data.get("request_id")), str(data.get("job")))
        if code == E.APP_INPUT:
            if isinstance(data, list) and data:
                return InputError([Problem(str(p.get("file")), p.get("line"),
                                           str(p.get("message"))) for p in data])
            return InputError(message)
        if code in (E.AUTH_REQUIRED, E.AUTH_FAILED):
            return E.AuthFailed(code, message, data)
        if code == E.NOT_PERMITTED:
            return E.NotPermitted(code, message, data)
        if code == E.RESERVED:
            return E.Reserved(code, message, data)
        if code in (E.PARSE_ERROR, E.INVALID_REQUEST, E.METHOD_NOT_FOUND, E.INVALID_PARAMS,
                    E.INTERNAL_ERROR):
            return E.ProtocolError(code, message, data)
        return E.RemoteError(code, message, data)

    # -- the daemon's own methods -------------------------------------------------------------
    def ping(self) -> dict[str, Any]:
        return self._request("ping")

    def reserve(self) -> dict[str, Any]:
        """Take the reservation (a control call takes it too, when it is free)."""
        return self._request("reserve")

    def release(self) -> bool:
        return bool(self._request("release")["released"])

    def stats(self) -> dict[str, Any]:
        """The daemon's counters, connections and the robot's scheduler (overruns)."""
        return self._request("stats")

    def reservation(self) -> dict[str, Any] | None:
        """``{holder, expires_in, held_for}``, or None when nobody holds it."""
        return self._request("reservation")

    # -- RobotClient --------------------------------------------------------------------------
    def functions(self) -> list[dict[str, Any]]:
        return self._request("functions")

    def call(self, function: str, request_id: str | None = None) -> dict[str, Any]:
        return self._request("call", {"function": function, "request_id": request_id})

    def sequence(self, request_id: str | None = None) -> dict[str, Any]:
        return self._request("sequence", {"request_id": request_id})

    def job(self, job_id: str) -> dict[str, Any]:
        return self._request("job", {"job_id": job_id})

    def pause(self) -> None:
        self._request("pause")

    def resume(self) -> None:
        self._request("resume")

    def step(self) -> None:
        self._request("step")

    def abort(self) -> None:
        self._request("abort")

    def set_breakpoint(self, file: str, line: int) -> None:
        self._request("set_breakpoint", {"file": file, "line": line})

    def clear_breakpoint(self, file: str, line: int) -> None:
        self._request("clear_breakpoint", {"file": file, "line": line})

    def acknowledge(self) -> None:
        self._request("acknowledge")

    def confirm_state(self, values: Mapping[str, str]) -> None:
        self._request("confirm_state", {"values": dict(values)})

    def restock(self, counts: Mapping[str, int]) -> dict[str, Any]:
        return self._request("restock", {"counts": dict(counts)})

    def status(self) -> dict[str, Any]:
        return self._request("status")

    def attributes(self) -> dict[str, str]:
        return self._request("attributes")

    def samples(self, since: float | None = None) -> list[dict[str, Any]]:
        return self._request("samples", {"since": since} if since is not None else None)

    def script_source(self, name: str) -> str:
        return self._request("script_source", {"name": name})

    def map_text(self) -> str:
        return self._request("map_text")

    def subscribe(self, kinds: Iterable[str] | None = None) -> EventStream:
        params = {"kinds": sorted(kinds)} if kinds is not None else None
        sid = int(self._request("subscribe", params)["subscription"])
        with self._lock:
            q = self._streams.get(sid)
            if q is None:
                q = self._streams[sid] = queue.Queue()
        return _Stream(self, sid, q)

    def _drop_stream(self, sid: int) -> None:
        with self._lock:
            self._streams.pop(sid, None)
            self._dropped.add(sid)
        if self.connected:
            with contextlib.suppress(LabBotError):
                self._request("unsubscribe", {"subscription": sid}, timeout=5.0)

    def close(self) -> None:
        """Give the reservation back if held, and close the connection."""
        if self.connected:
            try:
                info = self._request("reservation", timeout=2.0)
                if info is not None and info.get("holder") == self.who:
                    self._request("release", timeout=2.0)
            except LabBotError:
                pass
        self._shutdown("the client closed the connection")
        self._reader.join(5.0)
        if self._keepalive is not None:
            self._keepalive.join(2.0)
        self._transport.close()

    def __enter__(self) -> RemoteClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
