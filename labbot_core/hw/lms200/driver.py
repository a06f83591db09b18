"""The SICK LMS-200 driver: start-up, streaming, one :class:`Scan` per scan telegram.

The paper's platform carries two LMS-200 laser range finders on RS422 serial
ports; they measure ranges and flag retro-reflector marks, the landmarks of
the EKF localization. This driver speaks the scanner's own telegrams
(:mod:`labbot_core.hw.lms200.telegram`) over an injected byte
:class:`~labbot_core.hw.lms200.transport.Transport`: a real serial port, or a
direct link to the emulator in accelerated runs, so the same decoding and
checking code runs in both.

Start-up (:meth:`Lms200.start`, a task on the clock):

1. open the port at the power-on rate (9600 unless configured otherwise) and
   ask for "values on request", which also stops a stream left running; if
   nothing answers, try the other rates (a scanner left at 500 kbaud);
2. read the device type and the configuration block; if units or measuring
   mode differ, enter installation mode (password) and write mm units and
   the measuring mode with reflector bits, then back to values on request;
3. set the variant (180 degrees at 1 or 0.5 degrees);
4. switch the baud rate: the request at the current rate, its reply, then
   the host port, then 250 ms of quiet;
5. start streaming (0x20 0x24).

Power save (:meth:`Lms200.pause`, :meth:`Lms200.resume`, tasks on the clock):
pause asks for "values on request" (0x20 0x25, the real telegram that stops
continuous output) and waits for its reply; the port stays open at the
streaming rate and the scanner keeps its configuration, so nothing is on the
line until resume. Resume resynchronises the decoder (whatever half-telegram
is left is dropped, as after a baud switch) and asks for the stream again
(0x20 0x24); a scanner that does not answer at the streaming rate (it was
power-cycled) gets the whole start-up instead. State ``standby`` in between.

Every request has a timeout and retries; a scanner that never answers ends
the start with :class:`LaserTimeout` naming the port and the request. The
transport's reader (a thread for a serial port) decodes telegrams and hands
scans to the scheduler with :meth:`Seam.deliver_threadsafe`; replies to
requests are handed over the same way. Incidents are counted in
``counters`` (``crc_errors``, ``garbage_bytes``, ``resyncs``, ``timeouts``,
``retries``, ``naks``, ``bad_scans`` ...); none of them stops the stream.

Scan times: a scan telegram is sent after its last beam; ``Scan.t`` (first
beam) is the reception time minus the telegram's time on the line minus the
sweep from first to last beam (:mod:`labbot_core.hw.lms200.timing`). At
1 degree ``Scan.dt`` is exact (37.04 us per beam). At 0.5 degrees the device
interlaces two mirror turns, so beam times are not linear in the index;
``Scan.dt`` is then the mean spacing and :attr:`Lms200.beam_offsets` gives
each beam's exact time after ``Scan.t``.
"""

from __future__ import annotations

import threading
from collections.abc import Coroutine
from dataclasses import dataclass
from typing import Any, TypeVar

from labbot_core.config import Config
from labbot_core.errors import ConfigError, Problem
from labbot_core.events import EventBus
from labbot_core.geometry import Pose2D
from labbot_core.hw.laser import LaserScanner, Scan
from labbot_core.hw.lms200 import telegram as tg
from labbot_core.hw.lms200.crc import warm_up as crc_warm_up
from labbot_core.hw.lms200.errors import LaserError, LaserRefused, LaserTimeout
from labbot_core.hw.lms200.telegram import (
    Ack,
    Cmd,
    Decoder,
    DeviceConfig,
    Nak,
    StatusBlock,
    Telegram,
    TelegramError,
    Units,
)
from labbot_core.hw.lms200.timing import (
    beam_offsets,
    scan_bearings,
    scan_length,
    scan_period,
    tx_time,
)
from labbot_core.hw.lms200.transport import Transport
from labbot_core.timing import Clock, Future, Task

__all__ = ["FIELD_ANGLE", "Lms200", "Lms200Options"]

T = TypeVar("T")

#: the field the driver configures (degrees)
FIELD_ANGLE = 180
#: quiet time after switching the host's baud rate (LMS200.md: "wait about 250 ms")
BAUD_SETTLE = 0.25
#: rates tried, after the configured power-on rate, when the scanner does not answer
PROBE_ORDER = (9600, 500000, 38400, 19200)
RESOLUTIONS = (1.0, 0.5)
#: measuring modes whose values carry reflector bits
REFLECTOR_MODES = (0x01, 0x03, 0x05)


@dataclass(frozen=True)
class Lms200Options:
    """The driver's settings, as the ``[laser.*]`` configuration sections give them."""

    resolution_deg: float = 1.0
    baud: int = 500000
    power_on_baud: int = 9600
    measuring_mode: int = 0x01
    request_timeout: float = 0.5
    retries: int = 1

    @classmethod
    def from_config(cls, config: Config, section: str) -> Lms200Options:
        """Read ``[section]`` (``laser.front``...) and check the values the schema cannot.

        Raises :class:`ConfigError` naming the file and line of a bad value.
        """
        problems: list[Problem] = []

        def get(key: str, allowed: tuple[Any, ...], what: str) -> Any:
            s = config.setting(f"{section}.{key}")
            if s.value not in allowed:
                file, _, line = s.origin.rpartition(":")
                where = (file, int(line)) if line.isdigit() else (s.origin, None)
                problems.append(Problem(where[0], where[1],
                                        f"{s.dotted}: expected {what}, got {s.value!r}"))
            return s.value

        res = get("resolution", RESOLUTIONS, "1 or 0.5 (degrees)")
        baud = get("baud", tuple(tg.BAUD_CODES), "9600, 19200, 38400 or 500000")
        pob = get("power_on_baud", tuple(tg.BAUD_CODES), "9600, 19200, 38400 or 500000")
        mode = get("measuring_mode", REFLECTOR_MODES, "1, 3 or 5")
        if problems:
            raise ConfigError(problems)
        return cls(resolution_deg=float(res), baud=int(baud), power_on_baud=int(pob),
                   measuring_mode=int(mode),
                   request_timeout=float(config[f"{section}.request_timeout"]))


@dataclass
class _Pending:
    expect: int
    future: Future[tuple[Telegram, float]]
    what: str


class _NakReceived(Exception):
    pass


class Lms200(LaserScanner):
    """An LMS-200 on a byte transport.

    ``resolution_deg`` is 1 or 0.5, ``baud`` the streaming rate, ``power_on_baud``
    the rate the scanner listens at when the driver opens the port.
    """

    def __init__(self, name: str, clock: Clock, mount: Pose2D, transport: Transport, *,
                 resolution_deg: float = 1.0, baud: int = 500000,
                 events: EventBus | None = None, power_on_baud: int = 9600,
                 measuring_mode: int = 0x01, request_timeout: float = 0.5,
                 retries: int = 1) -> None:
        super().__init__(name, clock, mount, events)
        crc_warm_up()   # compiled before the clock runs, not on the first telegram
        if resolution_deg not in RESOLUTIONS:
            raise ValueError(f"{name}: resolution must be 1 or 0.5 degrees, got {resolution_deg}")
        for what, b in (("baud", baud), ("power_on_baud", power_on_baud)):
            if b not in tg.BAUD_CODES:
                raise ValueError(f"{name}: {what} must be 9600, 19200, 38400 or 500000, got {b}")
        if measuring_mode not in tg.RANGE_BITS:
            raise ValueError(f"{name}: measuring mode 0x{measuring_mode:02X} is not supported")
        if not request_timeout > 0:
            raise ValueError(f"{name}: request timeout must be positive")
        self.transport = transport
        self.resolution_deg = float(resolution_deg)
        self.baud = baud
        self.power_on_baud = power_on_baud
        self.measuring_mode = measuring_mode
        self.units = Units.MM
        self.request_timeout = request_timeout
        self.retries = retries
        self.n_values = scan_length(FIELD_ANGLE, self.resolution_deg)
        bearings = scan_bearings(FIELD_ANGLE, self.resolution_deg)
        bearings.flags.writeable = False
        self.bearings = bearings
        offsets = beam_offsets(FIELD_ANGLE, self.resolution_deg)
        offsets.flags.writeable = False
        #: exact time of each beam after ``Scan.t`` (interlaced at 0.5 degrees)
        self.beam_offsets = offsets
        self._span = float(offsets.max())
        self._dt = self._span / (self.n_values - 1)
        self.period = scan_period(FIELD_ANGLE, self.resolution_deg, baud)
        #: "off", "starting", "streaming", "standby" (paused), "stopped" or "failed"
        self.state = "off"
        self.device_type = ""
        self.device_config: DeviceConfig | None = None
        #: the scanner's baud rate as far as the driver knows
        self.current_baud: int | None = None
        self._decoder = Decoder(tg.HOST_ADDRESS)
        self._rx_lock = threading.Lock()
        self._pending: _Pending | None = None
        self._expect: int | None = None  # read by the reader thread
        self._accept_stream = False      # read by the reader thread
        self._task: Task[None] | None = None

    # -- public ---------------------------------------------------------------
    @property
    def port(self) -> str:
        return self.transport.port

    def start(self) -> Future[None]:
        """Bring the scanner up and start streaming; the future ends when scans flow."""
        if self._task is not None and not self._task.done():
            raise RuntimeError(f"{self.name}: already starting")
        self._task = self._spawn(self._start(), f"{self.name} start")
        return self._task

    def stop(self) -> None:
        """Back to values on request (and the power-on baud rate), then close the port.

        The requests are written and flushed but their replies not awaited:
        ``stop`` runs on the scheduler's thread and returns at once.
        """
        if self._task is not None and not self._task.done():
            self._task.cancel()
        self._accept_stream = False
        if self.transport.is_open:
            try:
                self.transport.write(tg.values_on_request_request())
                if self.current_baud is not None and self.current_baud != self.power_on_baud:
                    self.transport.write(tg.baud_request(self.power_on_baud))
                self.transport.flush()
            except LaserError:
                self.count("stop_write_errors")
            self.transport.close()
        self.current_baud = None
        self._set_state("stopped")

    def pause(self) -> Future[None]:
        """Power save: stop continuous output (0x20 0x25) and wait for the scanner's reply.

        Only from ``streaming``; the future fails with :class:`LaserError` otherwise,
        or with the request's error (the state is then ``failed``).
        """
        if self.state != "streaming" or (self._task is not None and not self._task.done()):
            fut: Future[None] = Future(self.clock)
            fut.set_exception(LaserError(f"{self.port}: cannot pause a scanner that is "
                                         f"{self.state}"))
            return fut
        self._task = self._spawn(self._pause(), f"{self.name} pause")
        return self._task

    def resume(self) -> Future[None]:
        """Back from :meth:`pause`: resynchronise and stream again (0x20 0x24)."""
        if self.state != "standby" or (self._task is not None and not self._task.done()):
            fut: Future[None] = Future(self.clock)
            fut.set_exception(LaserError(f"{self.port}: cannot resume a scanner that is "
                                         f"{self.state}"))
            return fut
        self._task = self._spawn(self._resume(), f"{self.name} resume")
        return self._task

    def request_status(self) -> Future[StatusBlock]:
        """Read the scanner's status block (0x31)."""
        async def run() -> StatusBlock:
            tel, _t = await self._request(tg.status_request(), "the status request (0x31)",
                                          Cmd.STATUS + 0x80)
            try:
                return StatusBlock.decode(tel.data)
            except TelegramError as exc:
                raise LaserError(f"{self.port}: bad status reply: {exc}") from None
        return self._spawn(run(), f"{self.name} status")

    def request_scan(self) -> Future[Scan]:
        """One scan on request (0x30 0x01), for a scanner that is not streaming."""
        async def run() -> Scan:
            tel, t_rx = await self._request(tg.scan_request(), "the scan request (0x30 0x01)",
                                            Cmd.SCAN + 0x80)
            scan = self._scan_from(tel, t_rx)
            if scan is None:
                raise LaserError(f"{self.port}: the scan reply could not be decoded")
            return scan
        return self._spawn(run(), f"{self.name} scan")

    def incident_counts(self) -> dict[str, int]:
        """Every counter, decoder counts included (a copy)."""
        return dict(self.counters)

    # -- start-up ---------------------------------------------------------------
    async def _start(self) -> None:
        self._set_state("starting")
        self._decoder = Decoder(tg.HOST_ADDRESS)
        self.transport.open(self.power_on_baud, self._on_bytes)
        try:
            await self._find_scanner()
            tel, _ = await self._request(tg.device_type_request(),
                                         "the device type request (0x3A)", Cmd.DEVICE_TYPE + 0x80)
            self.device_type = tel.data.decode("ascii", "replace").strip("\x00 ")
            await self._configure()
            await self._set_variant()
            if self.current_baud != self.baud:
                await self._switch_baud(self.baud)
            self._accept_stream = True
            await self._mode(tg.Mode.STREAM_ALL, tg.stream_all_request(),
                             "the stream request (0x20 0x24)")
        except BaseException:
            self._accept_stream = False
            self.transport.close()
            self.current_baud = None
            self._set_state("failed")
            raise
        self._set_state("streaming")

    async def _pause(self) -> None:
        try:
            # scans already on their way still count; the stream ends with the reply
            await self._mode(tg.Mode.ON_REQUEST, tg.values_on_request_request(),
                             "the values-on-request request (0x20 0x25)")
        except BaseException:
            self._accept_stream = False
            self._set_state("failed")
            raise
        self._accept_stream = False
        self._set_state("standby")

    async def _resume(self) -> None:
        with self._rx_lock:
            self._decoder.abandon()   # resynchronise: nothing half-received survives
            self._sync_counters()
        self._accept_stream = True
        try:
            await self._mode(tg.Mode.STREAM_ALL, tg.stream_all_request(),
                             "the stream request (0x20 0x24)")
        except LaserTimeout:
            # no answer at the streaming rate: the scanner restarted; the whole start-up
            self.count("resume_restarts")
            self._accept_stream = False
            self.transport.close()
            self.current_baud = None
            await self._start()
            return
        except BaseException:
            self._accept_stream = False
            self._set_state("failed")
            raise
        self._set_state("streaming")

    async def _find_scanner(self) -> None:
        rates = [self.power_on_baud] + [b for b in PROBE_ORDER if b != self.power_on_baud]
        what = "the values-on-request request (0x20 0x25)"
        for i, rate in enumerate(rates):
            if i:
                self.count("baud_probes")
            self.transport.set_baud(rate)
            try:
                await self._mode(tg.Mode.ON_REQUEST, tg.values_on_request_request(), what,
                                 tries=None if i == 0 else 1)
            except (LaserTimeout, LaserRefused):
                # at the wrong rate the line is noise, and noise holds NAK bytes too
                continue
            self.current_baud = rate
            return
        tried = ", ".join(str(r) for r in rates)
        raise LaserTimeout(f"{self.port}: no LMS-200 answers {what} at {tried} baud "
                           f"({self.request_timeout:g} s each)")

    async def _configure(self) -> None:
        tel, _ = await self._request(tg.read_config_request(),
                                     "the configuration read (0x74)", Cmd.READ_CONFIG + 0x80)
        try:
            have = DeviceConfig(tel.data[:tg.CONFIG_LENGTH])
        except TelegramError as exc:
            raise LaserError(f"{self.port}: bad configuration reply: {exc}") from None
        want = have.replace(measuring_mode=self.measuring_mode, units=self.units)
        if want == have:
            self.device_config = have
            return
        await self._mode(tg.Mode.INSTALLATION, tg.installation_mode_request(),
                         "the installation mode request (0x20 0x00 + password)")
        what = "the configuration write (0x77)"
        tel, _ = await self._request(tg.write_config_request(want), what,
                                     Cmd.WRITE_CONFIG + 0x80,
                                     timeout=max(3.0, 5 * self.request_timeout), tries=1)
        if not tel.data or tel.data[0] != 0x01:
            raise LaserRefused(f"{self.port}: the LMS-200 refused {what}")
        try:
            got = DeviceConfig(tel.data[1:1 + tg.CONFIG_LENGTH])
        except TelegramError as exc:
            raise LaserError(f"{self.port}: bad reply to {what}: {exc}") from None
        if got.measuring_mode != self.measuring_mode or got.units != self.units:
            raise LaserRefused(f"{self.port}: after {what} the scanner reports measuring mode "
                               f"0x{got.measuring_mode:02X} and units 0x{got.units:02X}")
        self.device_config = got
        await self._mode(tg.Mode.ON_REQUEST, tg.values_on_request_request(),
                         "the values-on-request request (0x20 0x25)")

    async def _set_variant(self) -> None:
        what = f"the variant request (0x3B, {FIELD_ANGLE} deg at {self.resolution_deg:g} deg)"
        tel, _ = await self._request(tg.variant_request(FIELD_ANGLE, self.resolution_deg), what,
                                     Cmd.VARIANT + 0x80)
        d = tel.data
        if len(d) < 5 or d[0] != 0x01:
            raise LaserRefused(f"{self.port}: the LMS-200 refused {what}")
        angle = int.from_bytes(d[1:3], "little")
        res = int.from_bytes(d[3:5], "little")
        if angle != FIELD_ANGLE or res != round(self.resolution_deg * 100):
            raise LaserRefused(f"{self.port}: after {what} the scanner reports {angle} deg at "
                               f"{res / 100:g} deg")

    async def _switch_baud(self, baud: int) -> None:
        await self._mode(tg.BAUD_CODES[baud], tg.baud_request(baud),
                         f"the baud rate request (0x20 0x{tg.BAUD_CODES[baud]:02X}, {baud} baud)")
        self.transport.set_baud(baud)
        self.current_baud = baud
        await self._sleep(BAUD_SETTLE)
        with self._rx_lock:
            self._decoder.abandon()  # nothing half-received at the old rate survives

    async def _mode(self, mode: int, request: bytes, what: str, tries: int | None = None) -> None:
        tel, _ = await self._request(request, what, Cmd.MODE + 0x80, tries=tries)
        code = tel.data[0] if tel.data else 0xFF
        if code != 0x00:
            reason = {0x01: "wrong password", 0x02: "error in the scanner"}.get(code, "failure")
            raise LaserRefused(f"{self.port}: the LMS-200 refused {what} "
                               f"(status 0x{code:02X}: {reason})")

    # -- requests ---------------------------------------------------------------
    async def _request(self, data: bytes, what: str, expect: int, *,
                       timeout: float | None = None,
                       tries: int | None = None) -> tuple[Telegram, float]:
        timeout = self.request_timeout if timeout is None else timeout
        tries = 1 + self.retries if tries is None else tries
        nak = False
        for attempt in range(tries):
            if attempt:
                self.count("retries")
            fut: Future[tuple[Telegram, float]] = Future(self.clock)
            self._pending = _Pending(expect, fut, what)
            self._expect = expect
            handle = self.clock.call_later(timeout, fut.set_exception_if_pending,
                                           TimeoutError(what))
            try:
                self.transport.write(data)
                return await fut
            except TimeoutError:
                self.count("timeouts")
                nak = False
                with self._rx_lock:
                    items = self._decoder.abandon()
                    self._sync_counters()
                self._dispatch(items, self.clock.now())
            except _NakReceived:
                nak = True
            finally:
                handle.cancel()
                self._pending = None
                self._expect = None
        if nak:
            raise LaserRefused(f"{self.port}: the LMS-200 answered NAK to {what} "
                               f"({tries} {'try' if tries == 1 else 'tries'})")
        raise LaserTimeout(f"{self.port}: no reply from the LMS-200 to {what} within "
                           f"{timeout:g} s ({tries} {'try' if tries == 1 else 'tries'} at "
                           f"{self.transport.baud} baud)")

    def _on_reply(self, item: Telegram | Ack | Nak, t_rx: float) -> None:
        """On the scheduler's thread: an ACK/NAK or a reply telegram."""
        p = self._pending
        if isinstance(item, Ack):
            self.count("acks")
            return
        if isinstance(item, Nak):
            self.count("naks")
            if p is not None:
                p.future.set_exception_if_pending(_NakReceived())
            return
        if p is not None and item.command == p.expect:
            p.future.set_result_if_pending((item, t_rx))
        elif item.command == tg.POWER_ON:
            self.count("power_on_messages")  # the scanner restarted (at its power-on rate)
        elif p is not None and item.command == tg.INCORRECT_COMMAND:
            p.future.set_exception_if_pending(LaserRefused(
                f"{self.port}: the LMS-200 refused {p.what} (0x92: incorrect command)"))
        else:
            self.count("unexpected_telegrams")

    # -- reception (reader thread, or the scheduler's with a direct transport) ---------
    def _on_bytes(self, data: bytes, t_rx: float) -> None:
        with self._rx_lock:
            items = self._decoder.feed(data)
            self._sync_counters()
        self._dispatch(items, t_rx)

    def _dispatch(self, items: list[Telegram | Ack | Nak], t_rx: float) -> None:
        scan_reply = Cmd.SCAN + 0x80
        for item in items:
            if (isinstance(item, Telegram) and item.command == scan_reply
                    and self._expect != scan_reply):
                if self._accept_stream:
                    scan = self._scan_from(item, t_rx)
                    if scan is not None:
                        self.deliver_threadsafe(scan)
                else:
                    self.count("unrequested_scans")
            else:
                self.clock.call_soon(self._on_reply, item, t_rx)

    def _sync_counters(self) -> None:
        d = self._decoder
        c = self.counters
        c["crc_errors"] = d.crc_errors
        c["garbage_bytes"] = d.garbage_bytes
        c["resyncs"] = d.resyncs
        c["bad_headers"] = d.bad_headers

    def _scan_from(self, tel: Telegram, t_rx: float) -> Scan | None:
        try:
            values = tg.decode_scan(tel, self.measuring_mode, self.units)
        except TelegramError:
            self.count("bad_scans")
            return None
        if len(values.ranges) != self.n_values:
            self.count("wrong_size_scans")
            return None
        if values.unit_bits != self.units:
            self.count("unit_mismatches")
        self.count("scans")
        t_first = t_rx - tx_time(len(tel.raw), self.transport.baud) - self._span
        return Scan(self.name, t_first, self._dt, self.bearings, values.ranges,
                    values.reflector)

    # -- helpers ------------------------------------------------------------------
    def _spawn(self, coro: Coroutine[Any, Any, T], name: str) -> Task[T]:
        return Task(self.clock, coro, name)

    def _sleep(self, delay: float) -> Future[None]:
        fut: Future[None] = Future(self.clock)
        self.clock.call_later(delay, fut.set_result_if_pending, None)
        return fut

    def _set_state(self, state: str) -> None:
        if state == self.state:
            return
        old, self.state = self.state, state
        self.publish("laser_state", state=state, previous=old, port=self.port)

    def __repr__(self) -> str:
        return (f"<Lms200 {self.name} on {self.port}: {self.state}, {self.n_values} values, "
                f"{self.baud} baud, {1 / self.period:.1f} Hz>")
