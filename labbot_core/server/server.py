"""The robot daemon's network service: JSON-RPC 2.0 over TCP, one JSON text a line.

The paper's robot is "a server on the lab network, waiting for the process
control system to request its services". :class:`RobotServer` serves a
:class:`~labbot_core.api.robot.Robot` (running in real time on its own
scheduler thread) to the clients of a token file, with the protocol of
``docs/PROTOCOL.md``:

* an asyncio event loop on a thread of its own does all the network work
  (:mod:`labbot_core.server.connection`); the robot's methods run on a few
  worker threads (each waits for the robot's scheduler thread), so a slow
  call never stalls another client;
* ``status`` is answered from a snapshot at most ``status_max_age`` old,
  renewed when a client changes anything and on every event but pose: a
  crowd of pollers costs the robot's thread one status a period, not one a
  query;
* one subscription to the robot's event bus feeds every subscriber: each
  event is encoded once, pose at most ``pose_rate`` times a second (the
  newest replacing an unsent one), everything else never dropped;
* at most ``max_rate`` requests a second are answered in all (a token bucket);
  beyond it the server reads no faster, so a flood of clients cannot take the
  processor time of the robot's real-time loop (it is one process, one GIL);
* a sweeper closes connections that do not authenticate in time or fall
  silent (half-open), and the reservation (one controlling client) expires
  when its holder does.

Network timeouts run on the event loop's monotonic clock (they are about the
peer), not on the robot's clock.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import ssl
import threading
from collections import Counter, deque
from collections.abc import Callable
from typing import Any

from labbot_core.api.client import InProcessClient
from labbot_core.api.robot import Robot
from labbot_core.errors import InputError, LabBotError
from labbot_core.events import TELEMETRY_KINDS, Event
from labbot_core.server.connection import PROTOCOL_VERSION, Connection
from labbot_core.server.errors import (
    AUTH_REQUIRED,
    IDLE_TIMEOUT,
    INTERNAL_ERROR,
    SHUTTING_DOWN,
    TOO_MANY_CONNECTIONS,
)
from labbot_core.server.jsonrpc import Fault, dumps
from labbot_core.server.methods import fault_of
from labbot_core.server.reservation import Reservation
from labbot_core.server.settings import ServerSettings
from labbot_core.server.tokens import ClientToken, TokenFile

__all__ = ["RobotServer", "server_tls_context"]

log = logging.getLogger("labbot.server")

StatusCallback = Callable[[bytes | None, Fault | None], None]


def server_tls_context(cert: str, key: str | None = None) -> ssl.SSLContext:
    """A TLS 1.2+ server context with the certificate chain ``cert`` and its ``key``."""
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    ctx.minimum_version = ssl.TLSVersion.TLSv1_2
    try:
        ctx.load_cert_chain(cert, key)
    except (OSError, ssl.SSLError) as exc:
        raise InputError.single(cert, None, f"cannot load the TLS certificate and key "
                                f"({key or cert}): {exc}") from None
    return ctx


class RobotServer:
    """Serves ``robot`` on ``settings.host:settings.port`` (see the module docstring)."""

    def __init__(self, robot: Robot, settings: ServerSettings,
                 tokens: TokenFile | None = None) -> None:
        self.robot = robot
        self.settings = settings
        self.tokens = tokens if tokens is not None else TokenFile.load(settings.token_file)
        self._tls = (server_tls_context(str(settings.tls_cert), str(settings.tls_key))
                     if settings.tls_cert is not None else None)
        self.loop = asyncio.new_event_loop()
        self.loop.set_exception_handler(self._loop_error)
        self.reservation = Reservation(settings.reservation_timeout, self.loop.time)
        self.pool = concurrent.futures.ThreadPoolExecutor(settings.workers,
                                                          thread_name_prefix="labbot-rpc")
        self._status_pool = concurrent.futures.ThreadPoolExecutor(
            1, thread_name_prefix="labbot-status")
        self.connections: set[Connection] = set()
        self._subscribers: set[Connection] = set()
        self._sids = 0
        self._clients: dict[str, InProcessClient] = {}
        self.stats: Counter[str] = Counter()
        self.address: tuple[str, int] | None = None
        self._server: asyncio.AbstractServer | None = None
        self._thread: threading.Thread | None = None
        self._pump_thread: threading.Thread | None = None
        self._sub = None
        self._closing = False
        # the status snapshot
        self._status: bytes | None = None
        self._status_at = 0.0
        self._status_gen = -1         # the generation the snapshot was read in
        self._gen = 0                 # bumped by whatever may change the status
        self._refreshing = False
        self._status_waiters: list[StatusCallback] = []
        # the request budget (a token bucket: max_rate a second, bursts of a 20th of it)
        self._rate = settings.max_rate
        self._burst = max(1.0, settings.max_rate / 20.0)
        self._tokens = self._burst
        self._tokens_at = 0.0
        self._starved: deque[Connection] = deque()
        self._refill_timer: asyncio.TimerHandle | None = None
        # pose decimation
        self._pose_period = 1.0 / settings.pose_rate
        self._pose_sent = -1e9
        self._pose_pending: Event | None = None
        self._pose_timer: asyncio.TimerHandle | None = None

    # -- life cycle ---------------------------------------------------------------------------
    def start(self, timeout: float = 10.0) -> tuple[str, int]:
        """Listen and serve on a thread of its own; the address actually bound."""
        ready: concurrent.futures.Future[tuple[str, int]] = concurrent.futures.Future()
        self._thread = threading.Thread(target=self._run, args=(ready,), name="labbot-server",
                                        daemon=True)
        self._thread.start()
        try:
            self.address = ready.result(timeout)
        except OSError as exc:
            self._thread.join(timeout)
            raise LabBotError(f"cannot listen on {self.settings.host}:{self.settings.port}: "
                              f"{exc.strerror or exc}") from None
        self._sub = self.robot.subscribe()
        self._pump_thread = threading.Thread(target=self._pump, name="labbot-events",
                                             daemon=True)
        self._pump_thread.start()
        log.info("serving robot %s on %s:%d%s", self.robot.config["robot.name"],
                 *self.address, " (TLS)" if self._tls else "")
        return self.address

    def _run(self, ready: concurrent.futures.Future[tuple[str, int]]) -> None:
        asyncio.set_event_loop(self.loop)
        try:
            self._server = self.loop.run_until_complete(self.loop.create_server(
                lambda: Connection(self), self.settings.host, self.settings.port,
                ssl=self._tls, backlog=128,
                ssl_handshake_timeout=self.settings.auth_timeout if self._tls else None))
        except OSError as exc:
            ready.set_exception(exc)
            self.loop.close()
            return
        host, port = self._server.sockets[0].getsockname()[:2]
        self.loop.call_soon(self._sweep)
        ready.set_result((host, port))
        try:
            self.loop.run_forever()
        finally:
            self.loop.run_until_complete(self.loop.shutdown_asyncgens())
            self.loop.close()

    def close(self, reason: str = "the daemon stops") -> None:
        """Tell every client, close the connections and stop serving (idempotent)."""
        if self._closing:
            return
        self._closing = True
        if self._sub is not None:
            self._sub.close()
        if self._thread is not None and self._thread.is_alive():
            fut = asyncio.run_coroutine_threadsafe(self._shutdown(reason), self.loop)
            try:
                fut.result(5.0)
            except (concurrent.futures.TimeoutError, RuntimeError):
                log.warning("the server did not close its connections in time")
            self.loop.call_soon_threadsafe(self.loop.stop)
            self._thread.join(5.0)
        if self._pump_thread is not None:
            self._pump_thread.join(2.0)
        if not self.loop.is_closed() and not self.loop.is_running():
            self.loop.close()     # never started (or its start failed)
        self.pool.shutdown(wait=False, cancel_futures=True)
        self._status_pool.shutdown(wait=False, cancel_futures=True)

    async def _shutdown(self, reason: str) -> None:
        if self._server is not None:
            self._server.close()
        for c in list(self.connections):
            c.fail(SHUTTING_DOWN, f"{reason}; closing the connection")
        deadline = self.loop.time() + 2.0
        while self.connections and self.loop.time() < deadline:
            await asyncio.sleep(0.02)
        for c in list(self.connections):
            if c.transport is not None:
                c.transport.abort()
        await asyncio.sleep(0)

    def _loop_error(self, loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        exc = context.get("exception")
        if isinstance(exc, ssl.SSLError | ConnectionError | TimeoutError):
            log.info("connection: %s: %s", context.get("message"), exc)
        else:
            log.error("server loop: %s", context.get("message"), exc_info=exc)

    # -- connections ---------------------------------------------------------------------------
    def admit(self, conn: Connection) -> None:
        """A new connection: served, or refused when there are too many (or while closing)."""
        if self._closing:
            conn.fail(SHUTTING_DOWN, "the daemon stops; not accepting connections")
            return
        if len(self.connections) >= self.settings.max_connections:
            self.stats["refused_connections"] += 1
            log.warning("%s: refused, %d connections already", conn.peer,
                        len(self.connections))
            conn.fail(TOO_MANY_CONNECTIONS, f"too many connections (the limit is "
                      f"{self.settings.max_connections}); try again later",
                      {"max_connections": self.settings.max_connections})
            return
        self.connections.add(conn)
        self.stats["connections"] += 1
        log.debug("%s: connected", conn.peer)

    def forget(self, conn: Connection) -> None:
        self.connections.discard(conn)
        if conn in self._starved:
            self._starved.remove(conn)
        self._subscribers.discard(conn)
        if conn.client is not None:
            log.info("%s (%s): disconnected", conn.peer, conn.client.name)

    def authenticate(self, name: str, token: str, peer: str) -> ClientToken | None:
        """The client ``name`` if ``token`` is its token (the file read again if it changed)."""
        if self.tokens.changed():
            try:
                self.tokens = TokenFile.load(self.tokens.path)
                log.info("token file %s read again", self.tokens.path)
            except InputError as exc:
                log.error("token file changed but cannot be used (keeping the old one): %s",
                          exc)
        client = self.tokens.check(token, name)
        if client is None:
            self.stats["auth_failed"] += 1
            log.warning("%s: authentication failed for client %r", peer, name)
        else:
            log.info("%s: authenticated as %s (%s)", peer, client.name, client.role)
        return client

    def hello_result(self, client: ClientToken) -> dict[str, Any]:
        s = self.settings
        return {"client": client.name, "role": client.role, "server": "labbot",
                "protocol": PROTOCOL_VERSION, "robot": self.robot.config["robot.name"],
                "simulated": self.robot.config.simulated, "tls": self._tls is not None,
                "idle_timeout": s.idle_timeout, "reservation_timeout": s.reservation_timeout,
                "max_line": s.max_line, "pose_rate": s.pose_rate,
                "reservation": self.reservation.info()}

    def stats_info(self) -> dict[str, Any]:
        """What the server has done, and whether the robot's loop keeps its time."""
        return {"connections": len(self.connections), "subscribers": len(self._subscribers),
                "authenticated": sum(1 for c in self.connections if c.client is not None),
                "counters": dict(sorted(self.stats.items())),
                "robot": {"alive": self.robot.alive,
                          "scheduler_overruns": self.robot.clock.overruns,
                          "scheduler_calls": self.robot.clock.calls}}

    def client_of(self, name: str) -> InProcessClient:
        """The robot's in-process client that acts (and is recorded) as ``name``."""
        client = self._clients.get(name)
        if client is None:
            client = self._clients[name] = InProcessClient(self.robot, who=name, owns=False)
        return client

    def fault(self, exc: BaseException, method: str) -> Fault:
        try:
            return fault_of(exc)
        except Exception:
            log.exception("internal error in %s", method)
            return Fault(INTERNAL_ERROR, f"internal error in {method}: "
                         f"{type(exc).__name__}: {exc}")

    def _sweep(self) -> None:
        """Close what did not authenticate in time, and what fell silent."""
        s = self.settings
        now = self.loop.time()
        for c in list(self.connections):
            if c.doomed:
                continue
            if c.read_paused:
                c.last_rx = now   # not read from, so not idle
            if c.client is None:
                if now - c.created > s.auth_timeout:
                    c.fail(AUTH_REQUIRED, f"not authenticated within {s.auth_timeout:g} s; closing")
            elif now - c.last_rx > s.idle_timeout:
                self.stats["idle_closed"] += 1
                log.info("%s (%s): idle for %.0f s, closed", c.peer, c.client.name,
                         now - c.last_rx)
                c.fail(IDLE_TIMEOUT, f"nothing received for {s.idle_timeout:g} s (send ping to "
                       "stay connected); closing")
        period = min(1.0, s.auth_timeout / 4, s.idle_timeout / 4)
        self.loop.call_later(period, self._sweep)

    # -- the request budget --------------------------------------------------------------------
    def take(self, cost: float = 1.0) -> bool:
        """Spend ``cost`` requests of the budget; False (spend nothing) when it is empty.

        A batch may overspend; the debt is paid by waiting. With ``max_rate`` 0 there
        is no budget.
        """
        if not self._rate:
            return True
        if self._tokens < 1.0:
            now = self.loop.time()
            self._tokens = min(self._burst, self._tokens + (now - self._tokens_at) * self._rate)
            self._tokens_at = now
            if self._tokens < 1.0:
                return False
        self._tokens -= cost
        return True

    def spend(self, cost: float) -> None:
        """Spend ``cost`` more of the budget (a batch's other requests), into debt if need be."""
        if self._rate:
            self._tokens -= cost

    def starve(self, conn: Connection) -> None:
        """``conn`` waits for the budget: woken in turn when it has refilled."""
        if conn not in self._starved:
            self._starved.append(conn)
        if self._refill_timer is None:
            wait = max(0.001, (1.0 - self._tokens) / self._rate)
            self._refill_timer = self.loop.call_later(wait, self._refill)

    def _refill(self) -> None:
        self._refill_timer = None
        self.stats["budget_waits"] += 1
        for _ in range(len(self._starved)):
            if not self._starved:
                break
            conn = self._starved.popleft()
            conn.wake()   # reads on; starves again (and queues up again) if the budget ends
        if self._starved and self._refill_timer is None:
            wait = max(0.001, (1.0 - self._tokens) / self._rate)
            self._refill_timer = self.loop.call_later(wait, self._refill)

    # -- the status snapshot ------------------------------------------------------------------
    def invalidate(self) -> None:
        """Something changed: the next status is read from the robot."""
        self._gen += 1

    def status_json(self, callback: StatusCallback) -> None:
        """Call ``callback`` with the status as JSON (from the snapshot when fresh)."""
        now = self.loop.time()
        if (self._status is not None and self._status_gen == self._gen
                and now - self._status_at <= self.settings.status_max_age):
            self.stats["status_cached"] += 1
            callback(self._status, None)
            return
        self._status_waiters.append(callback)
        if not self._refreshing:
            self._refresh()

    def _refresh(self) -> None:
        self._refreshing = True
        gen, t0 = self._gen, self.loop.time()
        waiters, self._status_waiters = self._status_waiters, []
        fut = self.loop.run_in_executor(self._status_pool, self.robot.status)

        def done(f: asyncio.Future[dict[str, Any]]) -> None:
            self._refreshing = False
            if f.cancelled():
                return
            exc = f.exception()
            raw: bytes | None = None
            fault: Fault | None = None
            if exc is not None:
                fault = self.fault(exc, "status")
            else:
                raw = dumps(f.result()).encode()
                self.stats["status_read"] += 1
                self._status, self._status_at, self._status_gen = raw, t0, gen
            for w in waiters:
                w(raw, fault)
            if self._status_waiters:
                self._refresh()

        fut.add_done_callback(done)

    # -- events ---------------------------------------------------------------------------------
    def subscribe(self, conn: Connection) -> int:
        self._sids += 1
        self._subscribers.add(conn)
        return self._sids

    def unsubscribe(self, conn: Connection) -> None:
        self._subscribers.discard(conn)

    def _pump(self) -> None:
        """The robot's events, from its bus to the loop, in batches."""
        sub = self._sub
        assert sub is not None
        while True:
            ev = sub.get(0.5)
            if ev is None:
                if sub.closed:
                    return
                continue
            batch = [ev, *sub.drain()]
            try:
                self.loop.call_soon_threadsafe(self._fanout, batch)
            except RuntimeError:  # the loop is closed
                return

    def _fanout(self, batch: list[Event]) -> None:
        for ev in batch:
            if ev.kind in TELEMETRY_KINDS:
                self._pose(ev)
            else:
                self._gen += 1
                self._deliver(ev)

    def _pose(self, ev: Event) -> None:
        now = self.loop.time()
        if now - self._pose_sent >= self._pose_period * 0.999 and self._pose_timer is None:
            self._pose_sent = now
            self._deliver(ev)
            return
        self._pose_pending = ev
        if self._pose_timer is None:
            self._pose_timer = self.loop.call_at(self._pose_sent + self._pose_period,
                                                 self._pose_flush)

    def _pose_flush(self) -> None:
        self._pose_timer = None
        ev, self._pose_pending = self._pose_pending, None
        if ev is not None:
            self._pose_sent = self.loop.time()
            self._deliver(ev)

    def _deliver(self, ev: Event) -> None:
        if not self._subscribers:
            return
        try:
            data = ev.to_json().encode()
        except (TypeError, ValueError):
            data = dumps(ev.to_dict()).encode()
        telemetry = ev.kind in TELEMETRY_KINDS
        self.stats["events"] += 1
        for conn in list(self._subscribers):
            conn.push_event(ev.kind, data, telemetry)

    # -- for tests and the benchmark -----------------------------------------------------------
    def call_in_loop(self, fn: Callable[[], Any], timeout: float = 5.0) -> Any:
        """Run ``fn()`` on the server's loop and return its result."""
        async def run() -> Any:
            return fn()
        return asyncio.run_coroutine_threadsafe(run(), self.loop).result(timeout)

