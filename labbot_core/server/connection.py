"""One client connection of the daemon: framing, limits, dispatch, outgoing events.

A :class:`Connection` is an asyncio protocol on the server's event loop. It
splits the byte stream into lines (refusing a line over ``max_line`` bytes
and reading on after its newline), answers each JSON-RPC message, carries
the robot's methods out one after another on a worker thread (so a
client's commands keep their order; reads from the status snapshot may
overtake them), and writes the events of its subscriptions.

Back-pressure, so one client never holds up the robot or the others: when
the socket does not take more (``write_buffer`` bytes waiting), or too many
of its requests wait (``max_pending``), the server stops reading from it;
its events wait in a backlog where the newest pose replaces an unsent one,
and a subscriber more than ``max_backlog`` events behind is sent an error
and disconnected.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from labbot_core.server.errors import (
    AUTH_FAILED,
    AUTH_REQUIRED,
    INTERNAL_ERROR,
    INVALID_PARAMS,
    INVALID_REQUEST,
    LINE_TOO_LONG,
    METHOD_NOT_FOUND,
    NOT_PERMITTED,
    RESERVED,
    TOO_SLOW,
)
from labbot_core.server.jsonrpc import (
    Fault,
    Request,
    encode_error,
    encode_result,
    encode_result_raw,
    loads,
    to_request,
)
from labbot_core.server.methods import METHODS, WRITES, Access, Method, bind
from labbot_core.server.tokens import ClientToken

if TYPE_CHECKING:
    from labbot_core.server.server import RobotServer

__all__ = ["PROTOCOL_VERSION", "Connection"]

log = logging.getLogger("labbot.server")

#: the version ``hello`` answers (and accepts)
PROTOCOL_VERSION = 1
#: bytes of one over-long line read (and thrown away) before the connection is closed
_DISCARD_LIMIT_FACTOR = 16
#: seconds a closing connection gets to take its last lines before it is cut
CLOSE_GRACE = 2.0

Done = Callable[[bytes | None], None]


class Connection(asyncio.Protocol):
    """A client of the daemon (see the module docstring)."""

    def __init__(self, server: RobotServer) -> None:
        self.server = server
        self.settings = server.settings
        self.loop = server.loop
        self.transport: asyncio.Transport | None = None
        self.peer = "?"
        self.client: ClientToken | None = None
        self.created = self.last_rx = self.loop.time()
        self.subs: dict[int, frozenset[str] | None] = {}
        self.closed = False       # the transport is gone
        self.doomed = False       # closing: read nothing more
        self._buf = bytearray()
        self._discarding = 0      # bytes of an over-long line thrown away so far
        self._write_paused = False
        self._read_paused = False
        self._backlog: deque[list[Any]] = deque()     # cells [line | None, telemetry key]
        self._backlog_live = 0                         # non-telemetry events in the backlog
        self._telemetry: dict[tuple[int, str], list[Any]] = {}
        self._chain: deque[Callable[[Callable[[], None]], None]] = deque()
        self._busy = False
        self._starved = False     # waiting for the server's request budget
        self._processing = False
        self._again = False

    # -- asyncio protocol -----------------------------------------------------------------
    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        peer = transport.get_extra_info("peername")
        self.peer = f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) else str(peer)
        sock = transport.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)
        transport.set_write_buffer_limits(high=self.settings.write_buffer,
                                          low=self.settings.write_buffer // 4)
        self.server.admit(self)

    def connection_lost(self, exc: Exception | None) -> None:
        self.closed = True
        self._chain.clear()
        self._backlog.clear()
        self._telemetry.clear()
        self.server.forget(self)

    def eof_received(self) -> bool:
        return False  # the peer is done sending: close

    def pause_writing(self) -> None:
        self._write_paused = True
        self._update_reading()

    def resume_writing(self) -> None:
        self._write_paused = False
        self._flush_backlog()
        self._update_reading()

    def data_received(self, data: bytes) -> None:
        if self.doomed:
            return
        self.last_rx = self.loop.time()
        if self.client is not None:
            self.server.reservation.touch(self.client.name)
        if self._discarding:
            i = data.find(b"\n")
            if i < 0:
                self._discarding += len(data)
                limit = _DISCARD_LIMIT_FACTOR * self.settings.max_line
                if self._discarding > limit:
                    self.fail(LINE_TOO_LONG, f"no newline in {self._discarding} bytes; "
                              "closing the connection")
                return
            data = data[i + 1:]
            self._discarding = 0
        self._buf += data
        if self._starved:
            self._update_reading()    # waits for the budget; read no more than a line ahead
            return
        self._process()

    # -- lines ------------------------------------------------------------------------------
    def _process(self) -> None:
        """Answer the complete lines read so far, while the budget lasts and until too
        many requests wait (the rest stays in the buffer, and reading pauses).

        Called again from within (an answer that resumes reading), it only asks the
        running call to look at the buffer once more.
        """
        if self._processing:
            self._again = True
            return
        self._processing = True
        try:
            self._again = True
            while self._again:
                self._again = False
                self._process_lines()
        finally:
            self._processing = False

    def _process_lines(self) -> None:
        buf = self._buf
        max_line = self.settings.max_line
        start = 0
        while not self.doomed and not self._overloaded() and not self._starved:
            i = buf.find(b"\n", start)
            if i < 0:
                break
            line = bytes(buf[start:i])
            if line.endswith(b"\r"):
                line = line[:-1]
            if len(line) > max_line:
                start = i + 1
                self._refuse_long(len(line))
                continue
            if not line.strip():
                start = i + 1
                continue
            if not self.server.take():
                self._starved = True
                self.server.starve(self)
                break
            start = i + 1
            self._line(line)
        if start:
            del buf[:start]
        # a line of max_line bytes may wait for its "\n" after its "\r" (TCP splits anywhere)
        pending = len(buf) - (1 if buf.endswith(b"\r") else 0)
        if pending > max_line and buf.find(b"\n") < 0 and not self.doomed:
            self._refuse_long(None)
            self._discarding = len(buf)
            buf.clear()

    def wake(self) -> None:
        """The server's budget has refilled: read on."""
        if not self._starved or self.closed:
            return
        self._starved = False
        if self._buf:
            self._process()
        self._update_reading()

    def _refuse_long(self, length: int | None) -> None:
        size = f"of {length} bytes" if length is not None else "without a newline after"
        self.send(encode_error(None, LINE_TOO_LONG, f"line {size} {self.settings.max_line} "
                               "bytes refused (the limit); reading on after its newline",
                               {"max_line": self.settings.max_line}))
        self.server.stats["refused_lines"] += 1

    def _line(self, line: bytes) -> None:
        self.server.stats["lines"] += 1
        try:
            obj = loads(line)
        except Fault as f:
            self.server.stats["errors"] += 1
            self.send(encode_error(None, f.code, f.message))
            return
        if isinstance(obj, list):
            if not obj:
                self.send(encode_error(None, INVALID_REQUEST, "invalid request: an empty batch"))
                return
            self.server.spend(len(obj) - 1.0)   # a batch costs each of its requests
            batch = _Batch(self, len(obj))
            for k, item in enumerate(obj):
                self._request(item, batch.slot(k))
        else:
            self._request(obj, self._reply)

    def _reply(self, data: bytes | None) -> None:
        if data is not None:
            self.send(data)
        if self.doomed:
            self.close_soon()

    # -- requests ---------------------------------------------------------------------------
    def _request(self, obj: Any, done: Done) -> None:
        try:
            req = to_request(obj)
        except Fault as f:
            self.server.stats["errors"] += 1
            rid = f.data.get("id") if isinstance(f.data, dict) else None
            done(encode_error(rid, f.code, f.message))
            return
        method = METHODS.get(req.method)
        try:
            if method is None:
                raise Fault(METHOD_NOT_FOUND, f"method not found: {req.method!r}",
                            {"methods": sorted(METHODS)})
            if self.client is None and method.access is not Access.OPEN:
                raise Fault(AUTH_REQUIRED, "authenticate first: call hello with your "
                            "client name and token")
            args = bind(method, req.params)
            self._permit(method)
            if method.run is None:
                result = getattr(self, "_rpc_" + method.name)(args)
                self._answer(req, done, result=result)
            elif method.name == "status":
                self._enqueue_status(req, done)
            else:
                self._enqueue_robot(method, args, req, done)
        except Fault as f:
            self._answer(req, done, fault=f)

    def _answer(self, req: Request, done: Done, *, result: Any = None,
                fault: Fault | None = None, raw: bytes | None = None) -> None:
        if fault is not None:
            self.server.stats["errors"] += 1
        if req.notification:
            done(None)
        elif fault is not None:
            done(encode_error(req.id, fault.code, fault.message, fault.data))
        elif raw is not None:
            done(encode_result_raw(req.id, raw))
        else:
            try:
                done(encode_result(req.id, result))
            except (TypeError, ValueError) as exc:
                log.exception("cannot encode the result of %s", req.method)
                done(encode_error(req.id, INTERNAL_ERROR, f"internal error: the result of "
                                  f"{req.method} is not JSON ({exc})"))

    def _permit(self, method: Method) -> None:
        access = method.access
        if access in (Access.OPEN, Access.READ):
            return
        c = self.client
        assert c is not None
        if access is Access.OPERATOR or c.role == "observer":
            if c.role != "operator":
                who = "an operator" if access is Access.OPERATOR else "an operator or the pcs"
                raise Fault(NOT_PERMITTED, f"{method.name}: only {who} may {method.doc}; "
                            f"{c.name} is {c.role}", {"role": c.role})
            return
        if access is Access.STOP and c.role == "operator":
            return
        if not self.server.reservation.acquire(c.name):
            info = self.server.reservation.info()
            assert info is not None
            raise Fault(RESERVED, f"{method.name}: {info['holder']} holds the reservation "
                        f"(it expires {info['expires_in']:g} s after {info['holder']} falls "
                        "silent); until then you may read and subscribe", info)

    # -- the robot's methods, in order, on a worker thread -----------------------------------
    def _enqueue(self, item: Callable[[Callable[[], None]], None]) -> None:
        self._chain.append(item)
        if not self._busy:
            self._next()
        self._update_reading()

    def _next(self) -> None:
        if self.closed or not self._chain:
            self._busy = False
            self._update_reading()
            return
        self._busy = True
        self._chain.popleft()(lambda: self.loop.call_soon(self._next))

    def _enqueue_robot(self, method: Method, args: dict[str, Any], req: Request,
                       done: Done) -> None:
        assert self.client is not None and method.run is not None
        run = method.run
        client = self.server.client_of(self.client.name)

        def item(cont: Callable[[], None]) -> None:
            fut = self.loop.run_in_executor(self.server.pool, run, client, args)

            def finished(f: asyncio.Future[Any]) -> None:
                if f.cancelled():
                    cont()
                    return
                exc = f.exception()
                if method.name in WRITES:
                    self.server.invalidate()
                if exc is not None:
                    self._answer(req, done, fault=self.server.fault(exc, method.name))
                else:
                    self._answer(req, done, result=f.result())
                cont()

            fut.add_done_callback(finished)

        self._enqueue(item)

    def _enqueue_status(self, req: Request, done: Done) -> None:
        def answer(raw: bytes | None, fault: Fault | None) -> None:
            self._answer(req, done, raw=raw, fault=fault)

        if not self._busy and not self._chain:
            self.server.status_json(answer)
            return

        def item(cont: Callable[[], None]) -> None:
            def then(raw: bytes | None, fault: Fault | None) -> None:
                answer(raw, fault)
                cont()
            self.server.status_json(then)

        self._enqueue(item)

    def _overloaded(self) -> bool:
        return len(self._chain) + self._busy >= self.settings.max_pending

    def _update_reading(self) -> None:
        if self.closed or self.transport is None:
            return
        # a client waiting for the budget is read on until it has a line's worth buffered
        starved = self._starved and len(self._buf) > self.settings.max_line
        pause = self._write_paused or self._overloaded() or starved
        if pause and not self._read_paused:
            self._read_paused = True
            self.transport.pause_reading()
        elif not pause and self._read_paused:
            self._read_paused = False
            self.transport.resume_reading()
            if self._buf:
                self._process()

    @property
    def read_paused(self) -> bool:
        return self._read_paused

    # -- the server's own methods (on the loop) -------------------------------------------
    def _rpc_hello(self, args: dict[str, Any]) -> dict[str, Any]:
        if self.client is not None:
            raise Fault(INVALID_REQUEST, f"already authenticated as {self.client.name}")
        version = args.get("protocol", PROTOCOL_VERSION)
        if version != PROTOCOL_VERSION:
            raise Fault(INVALID_PARAMS, f"protocol {version}: this daemon speaks protocol "
                        f"{PROTOCOL_VERSION}")
        client = self.server.authenticate(args["client"], args["token"], self.peer)
        if client is None:
            self.doomed = True  # the answer goes out, then the connection closes
            raise Fault(AUTH_FAILED, "authentication failed: no such client, or a wrong "
                        "token; closing the connection")
        self.client = client
        return self.server.hello_result(client)

    def _rpc_ping(self, args: dict[str, Any]) -> dict[str, Any]:
        return {"reservation": self.server.reservation.info()}

    def _rpc_reserve(self, args: dict[str, Any]) -> dict[str, Any] | None:
        return self.server.reservation.info()   # _permit took it

    def _rpc_release(self, args: dict[str, Any]) -> dict[str, Any]:
        assert self.client is not None
        released = self.server.reservation.release(self.client.name)
        return {"released": released}

    def _rpc_reservation(self, args: dict[str, Any]) -> dict[str, Any] | None:
        return self.server.reservation.info()

    def _rpc_stats(self, args: dict[str, Any]) -> dict[str, Any]:
        return self.server.stats_info()

    def _rpc_subscribe(self, args: dict[str, Any]) -> dict[str, Any]:
        kinds = args.get("kinds")
        sid = self.server.subscribe(self)
        self.subs[sid] = frozenset(kinds) if kinds is not None else None
        return {"subscription": sid, "kinds": sorted(kinds) if kinds is not None else None}

    def _rpc_unsubscribe(self, args: dict[str, Any]) -> bool:
        sid = args["subscription"]
        if sid not in self.subs:
            raise Fault(INVALID_PARAMS, f"invalid params: no subscription {sid} on this "
                        f"connection (it has {sorted(self.subs) or 'none'})")
        del self.subs[sid]
        for key in [k for k in self._telemetry if k[0] == sid]:
            self._telemetry.pop(key)[0] = None
        if not self.subs:
            self.server.unsubscribe(self)
        return True

    # -- writing ------------------------------------------------------------------------------
    def send(self, data: bytes) -> None:
        """Write one message (a line); answers go out even while events wait."""
        if not self.closed and self.transport is not None:
            self.transport.write(data + b"\n")

    def push_event(self, kind: str, data: bytes, telemetry: bool) -> None:
        """An event (its JSON) for every subscription of this connection that wants it."""
        for sid, kinds in self.subs.items():
            if kinds is None or kind in kinds:
                line = (b'{"jsonrpc":"2.0","method":"event","params":{"subscription":'
                        + str(sid).encode() + b',"event":' + data + b"}}\n")
                self._push_line(line, (sid, kind) if telemetry else None)

    def _push_line(self, line: bytes, key: tuple[int, str] | None) -> None:
        if self.closed or self.doomed or self.transport is None:
            return
        if not self._write_paused and not self._backlog:
            self.transport.write(line)
            return
        cell: list[Any] = [line, key]
        if key is not None:
            old = self._telemetry.get(key)
            if old is not None:
                old[0] = None
                self.server.stats["superseded"] += 1
            self._telemetry[key] = cell
        else:
            self._backlog_live += 1
        self._backlog.append(cell)
        if self._backlog_live > self.settings.max_backlog:
            self.server.stats["too_slow"] += 1
            log.warning("%s (%s): %d events behind; disconnected", self.peer,
                        self.client.name if self.client else "?", self._backlog_live)
            self._backlog.clear()
            self._telemetry.clear()
            self._backlog_live = 0
            self.fail(TOO_SLOW, f"subscriber too slow: more than {self.settings.max_backlog} "
                      "events behind; disconnected (read faster, or subscribe to fewer "
                      "kinds)", {"max_backlog": self.settings.max_backlog})

    def _flush_backlog(self) -> None:
        while self._backlog and not self._write_paused and not self.closed:
            line, key = self._backlog.popleft()
            if key is None:
                self._backlog_live -= 1
            elif self._telemetry.get(key) is not None and self._telemetry[key][0] is line:
                del self._telemetry[key]
            if line is not None and self.transport is not None:
                self.transport.write(line)

    # -- closing -----------------------------------------------------------------------------
    def fail(self, code: int, message: str, data: Any = None) -> None:
        """Send a connection-level error (id null), then close."""
        if self.doomed or self.closed:
            return
        self.send(encode_error(None, code, message, data))
        self.close_soon()

    def close_soon(self) -> None:
        """Close once what is written has gone out; cut it after a grace time."""
        self.doomed = True
        if self.transport is None or self.closed:
            return
        transport = self.transport
        transport.close()
        self.loop.call_later(CLOSE_GRACE, transport.abort)


class _Batch:
    """The answers of a batch, sent together once all are there."""

    def __init__(self, conn: Connection, n: int) -> None:
        self.conn = conn
        self.parts: list[bytes | None] = [None] * n
        self.left = n

    def slot(self, k: int) -> Done:
        def done(data: bytes | None) -> None:
            self.parts[k] = data
            self.left -= 1
            if self.left == 0:
                replies = [p for p in self.parts if p is not None]
                if replies:
                    self.conn.send(b"[" + b",".join(replies) + b"]")
                if self.conn.doomed:
                    self.conn.close_soon()
        return done
