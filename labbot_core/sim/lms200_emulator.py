"""An emulated SICK LMS-200: the same telegrams, scans raycast from the simulated lab.

The real driver (:class:`~labbot_core.hw.lms200.Lms200`) runs against it
unchanged. It parses requests with the same telegram module, answers with
ACK/NAK and replies (0x92 for a command it does not know), and keeps the
device's state: baud rate (with a short deaf spell after a switch),
operating mode, installation mode behind its password, the configuration
block (units, measuring mode), the variant (field and resolution), reset.
Streaming runs at the device's real rate on the injected clock
(:mod:`labbot_core.hw.lms200.timing`): 181 values at 75 Hz, 361 at 37.5 Hz at
500 kbaud, fewer at lower rates because a scan that completes while the
line is busy is dropped.

Each scan is cast (:class:`~labbot_core.sim.raycast.LaserScene`) from the
scanner's world pose at the time each beam was measured: ``pose_source(t)``
is sampled at the start, middle and end of the sweep and interpolated per
beam (piecewise linear in time; a sweep that moves less than 0.2 mm and turns
less than a microradian is cast from its middle pose). A scene with
``cast_sweep`` (the :class:`LaserScene`) is handed the three poses and the
interpolation weights, any other the per-beam poses. The datasheet noise model
of LMS200.md is applied, with its figures
from ``[sim.laser]``: a persistent per-scanner range offset and range scale
error (drawn once from the injected generator), white noise per beam,
quantisation to the configured unit; no echo within the range of the
measuring mode gives the "no echo" code. The noise is drawn with numpy from
the injected generator; making the values from it is a compiled loop.

Two attachments: :meth:`Lms200Emulator.open_pty` (a real pty pair and a
thread reading it; real time only) and :meth:`Lms200Emulator.connect_direct`
(the driver's :class:`~labbot_core.hw.lms200.transport.DirectTransport`, no
pty and no thread, for accelerated runs). On the pty the host's baud rate is
read from the tty's settings, so a driver that forgets to switch its port
hears garbage, as it would on a real line.

Fault hooks for tests and later issues: :meth:`go_silent` / :meth:`resume`,
:meth:`inject_garbage`, :meth:`corrupt_crcs`, and ``corrupt_every``.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import termios
import threading
import tty
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from numba import njit

from labbot_core.config import Config, load_config
from labbot_core.geometry import Pose2D, wrap_angle
from labbot_core.hw.lms200 import telegram as tg
from labbot_core.hw.lms200.crc import warm_up as crc_warm_up
from labbot_core.hw.lms200.telegram import Cmd, Decoder, DeviceConfig, Mode, StatusBlock, Units
from labbot_core.hw.lms200.timing import (
    MIRROR_HZ,
    beam_offsets,
    interlace,
    scan_bearings,
    tx_time,
)
from labbot_core.hw.lms200.transport import DirectTransport
from labbot_core.timing import Clock, TimerHandle

__all__ = ["DEVICE_TYPE", "LaserSimParams", "Lms200Emulator"]

#: what the emulated scanner answers to 0x3A
DEVICE_TYPE = b"LMS200;30106;V02.10 "
_VERSION = "V02.10"
#: a beam sweep whose origin moves less than this is cast from one point (m)
_ORIGIN_EPS = 2e-4
#: ... and whose heading turns less than this with one heading (rad)
_HEADING_EPS = 1e-6

_TERMIOS_BAUDS = {getattr(termios, f"B{b}"): b for b in (9600, 19200, 38400, 500000)
                  if hasattr(termios, f"B{b}")}


class Scene(Protocol):
    """What the emulator needs of the lab: a caster and the people at time ``t``.

    A scene may also offer ``cast_sweep(knots, weights, bearings, circles, *,
    max_range)`` (see :meth:`LaserScene.cast_sweep`), which the emulator then uses.
    """

    def cast(self, x: float | np.ndarray, y: float | np.ndarray, phi: float | np.ndarray,
             bearings: np.ndarray, circles: Sequence[tuple[float, float, float]] = (), *,
             max_range: float = ...) -> tuple[np.ndarray, np.ndarray]: ...

    def dynamic(self, t: float) -> list[tuple[float, float, float]]: ...


@njit(cache=True)
def _quantise(ranges: np.ndarray, flags: np.ndarray, noise: np.ndarray, scale: float,
              per_metre: float, mask: int, reflector_bits: int) -> np.ndarray:
    """The 16-bit values of a scan: each range with the persistent scale error and its
    white noise (offset included) in units, rounded (half to even), limited to
    ``mask - 8`` ("value above maximum"), ``mask`` for no echo, reflector bits set."""
    n = ranges.shape[0]
    out = np.empty(n, dtype=np.uint16)
    top = float(mask - 8)
    for i in range(n):
        r = ranges[i]
        if np.isnan(r):
            out[i] = mask
            continue
        v = r * scale
        v += noise[i] * per_metre
        v = np.rint(v)
        v = min(max(v, 0.0), top)
        q = int(v)
        if flags[i]:
            q |= reflector_bits
        out[i] = q
    return out


_warm = False


def _warm_up() -> None:
    """Compile (or load from the cache) :func:`_quantise` and the CRC now."""
    global _warm
    if _warm:
        return
    _quantise(np.array([1.0, np.nan]), np.array([False, True]), np.zeros(2), 0.0, 1000.0,
              0x1FFF, 3)
    crc_warm_up()
    _warm = True


class _Coding(NamedTuple):
    """The value coding of a configuration block, with the scanner's scale error."""

    max_range: float            # m: beyond it, "no echo"
    mask: int                   # all range bits set: the "no echo" code
    scale: float                # units per metre, times (1 + the scale error)
    per_metre: float            # units per metre
    reflector_bits: int         # the reflector level's bits (0: none)
    units: int


@dataclass(frozen=True)
class LaserSimParams:
    """The ``[sim.laser]`` figures (see ``labbot_core/sim/parameters.py`` for sources)."""

    range_offset_max: float
    range_scale_max: float
    range_sigma: float
    reflector_diameter: float
    reply_delay: float
    config_write_time: float
    baud_switch_time: float
    reset_time: float

    @classmethod
    def from_config(cls, config: Config) -> LaserSimParams:
        s = config.section("sim.laser")
        return cls(**{name: float(s[name]) for name in cls.__dataclass_fields__})

    @classmethod
    def defaults(cls) -> LaserSimParams:
        """The registered defaults (the one place they live is ``parameters.py``)."""
        return cls.from_config(load_config())


class Lms200Emulator:
    """One emulated LMS-200 (see the module docstring)."""

    def __init__(self, clock: Clock, scene: Scene, pose_source: Callable[[float], Pose2D],
                 rng: np.random.Generator, params: LaserSimParams, *,
                 resolution_deg: float = 1.0, power_on_baud: int = 9600,
                 name: str = "lms200") -> None:
        self.clock = clock
        self.scene = scene
        self.pose_source = pose_source
        self.rng = rng
        self.params = params
        self.name = name
        self.power_on_baud = power_on_baud
        #: the persistent systematic errors of this scanner (drawn once)
        self.range_offset = float(rng.uniform(-params.range_offset_max, params.range_offset_max))
        self.range_scale = float(rng.uniform(-params.range_scale_max, params.range_scale_max))
        self.baud = power_on_baud
        self.operating_mode = Mode.ON_REQUEST
        self.config = DeviceConfig.factory_default()
        self.angle_deg = 180
        self.resolution_deg = float(resolution_deg)
        if (self.angle_deg, round(resolution_deg * 100)) not in tg.VARIANTS:
            raise ValueError(f"no LMS-200 variant 180 deg at {resolution_deg} deg")
        self.counters: Counter[str] = Counter()
        #: the latest requests received: (clock time, command, data, baud rate)
        self.requests: deque[tuple[float, int, bytes, int]] = deque(maxlen=256)
        #: the latest scans sent: (clock time of the first beam, telegram as sent)
        self.sent_scans: deque[tuple[float, bytes]] = deque(maxlen=64)
        #: fault hook: corrupt the CRC of every n-th scan telegram (0: never)
        self.corrupt_every = 0
        self._corrupt_pending = 0
        self.silent = False
        self._deaf_until = -math.inf
        self._line_free = -math.inf
        self._decoder = Decoder(tg.SCANNER_ADDRESS)
        self._scan_timer: TimerHandle | None = None
        self._scan_requested = False
        self._scans_built = 0
        self._coding_of: tuple[DeviceConfig, _Coding] | None = None
        self._geometry()
        _warm_up()      # compiled before the clock runs, not on the first scan
        # attachments
        self._direct: DirectTransport | None = None
        self._master: int | None = None
        self._slave: int | None = None
        self._reader: threading.Thread | None = None
        self._closing = threading.Event()

    # -- attachments ---------------------------------------------------------------
    def open_pty(self) -> str:
        """A real pty pair; returns the device path a driver (or any tool) can open.

        Real time only: a thread reads the pty and hands bytes to the clock.
        """
        if getattr(self.clock, "realtime", True) is False:
            raise RuntimeError("open_pty needs a real-time clock; use connect_direct "
                               "in accelerated runs")
        if self._master is not None or self._direct is not None:
            raise RuntimeError(f"{self.name} is already attached")
        master, slave = os.openpty()
        tty.setraw(slave)
        attrs = termios.tcgetattr(slave)
        attrs[4] = attrs[5] = termios.B9600
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._closing.clear()
        self._reader = threading.Thread(target=self._read_pty, name=f"{self.name} pty",
                                        daemon=True)
        self._reader.start()
        return os.ttyname(slave)

    def connect_direct(self, transport: DirectTransport) -> None:
        """Attach to a driver's direct transport (same scheduler thread, no pty)."""
        if self._master is not None or self._direct is not None:
            raise RuntimeError(f"{self.name} is already attached")
        self._direct = transport
        transport.attach(self._on_host_bytes)

    def close(self) -> None:
        """Stop streaming and release the pty (if any)."""
        self._stop_streaming()
        self._closing.set()
        if self._reader is not None and self._reader is not threading.current_thread():
            self._reader.join(timeout=1.0)
        self._reader = None
        for fd in (self._master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None
        self._direct = None

    def _read_pty(self) -> None:
        master = self._master
        assert master is not None
        while not self._closing.is_set():
            try:
                ready, _, _ = select.select([master], [], [], 0.1)
            except (OSError, ValueError):
                return
            if not ready:
                continue
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                continue
            except OSError:
                return
            if data:
                self.clock.call_soon(self._on_host_bytes, data)

    def _host_baud(self) -> int | None:
        """The baud rate the host's side of the line is set to."""
        if self._direct is not None:
            return self._direct.baud
        if self._slave is not None:
            try:
                return _TERMIOS_BAUDS.get(termios.tcgetattr(self._slave)[5])
            except termios.error:
                return None
        return None

    # -- fault hooks ---------------------------------------------------------------
    def go_silent(self) -> None:
        """Stop sending anything and ignore requests (a cut cable, a dead scanner)."""
        self.silent = True

    def resume(self) -> None:
        self.silent = False

    def inject_garbage(self, data: bytes | int = 32) -> None:
        """Send ``data`` (or that many random bytes) on the line between telegrams."""
        if isinstance(data, int):
            data = self.rng.integers(0, 256, data, dtype=np.uint8).tobytes()
        self.counters["garbage_bytes_sent"] += len(data)
        self._send(bytes(data))

    def corrupt_crcs(self, n: int = 1) -> None:
        """Send the next ``n`` telegrams with a wrong CRC."""
        self._corrupt_pending += n

    # -- the line ------------------------------------------------------------------
    def _send(self, data: bytes, earliest: float | None = None) -> float:
        """Queue ``data`` on the line at the current rate; returns when it has arrived."""
        now = self.clock.now()
        start = max(now if earliest is None else earliest, self._line_free)
        end = start + tx_time(len(data), self.baud)
        self._line_free = end
        self.clock.call_at(end, self._emit, data, self.baud)
        return end

    def _emit(self, data: bytes, baud: int) -> None:
        """The bytes have crossed the line: hand them to the host."""
        if self.silent:
            self.counters["tx_dropped"] += len(data)
            return
        if self._host_baud() != baud:
            # at the wrong rate the host hears noise, about as many bytes as were sent
            self.counters["tx_garbled"] += len(data)
            data = self.rng.integers(0, 256, len(data), dtype=np.uint8).tobytes()
        if self._direct is not None:
            self._direct.to_host(data)
        elif self._master is not None:
            try:
                written = os.write(self._master, data)
            except (BlockingIOError, OSError):
                written = 0
            if written < len(data):
                self.counters["tx_dropped"] += len(data) - written

    def _telegram(self, cmd: int, data: bytes = b"") -> bytes:
        t = tg.reply(cmd, data)
        if self._corrupt_pending > 0:
            self._corrupt_pending -= 1
            t = self._corrupt(t)
        return t

    def _corrupt(self, t: bytes) -> bytes:
        self.counters["crc_corrupted"] += 1
        return t[:-1] + bytes([t[-1] ^ 0xA5])

    def _answer(self, cmd: int, data: bytes = b"", delay: float | None = None) -> float:
        """ACK, then the reply telegram; returns when the reply has arrived."""
        now = self.clock.now()
        d = self.params.reply_delay if delay is None else delay
        return self._send(bytes([tg.ACK]) + self._telegram(cmd, data), now + d)

    # -- requests ------------------------------------------------------------------
    def _on_host_bytes(self, data: bytes) -> None:
        """On the clock's thread: bytes from the host have arrived."""
        now = self.clock.now()
        if self.silent or now < self._deaf_until:
            self.counters["rx_ignored"] += len(data)
            return
        if self._host_baud() != self.baud:
            self.counters["rx_garbled"] += len(data)
            return
        before = self._decoder.crc_errors
        items = self._decoder.feed(data)
        for _ in range(self._decoder.crc_errors - before):
            self.counters["naks"] += 1
            self._send(bytes([tg.NAK]), now + self.params.reply_delay)
        for item in items:
            if isinstance(item, tg.Telegram):
                self.counters["requests"] += 1
                self.requests.append((now, item.command, item.data, self.baud))
                self._handle(item)

    def _handle(self, req: tg.Telegram) -> None:
        cmd, data = req.command, req.data
        handler = {
            Cmd.MODE: self._mode,
            Cmd.SCAN: self._scan_request,
            Cmd.STATUS: self._status,
            Cmd.DEVICE_TYPE: self._device_type,
            Cmd.VARIANT: self._variant,
            Cmd.READ_CONFIG: self._read_config,
            Cmd.WRITE_CONFIG: self._write_config,
            Cmd.RESET: self._reset,
        }.get(cmd)
        if handler is None or not handler(data):
            self.counters["incorrect_commands"] += 1
            self._answer(tg.INCORRECT_COMMAND)

    def _mode(self, data: bytes) -> bool:
        if not data:
            return False
        mode, rest = data[0], data[1:]
        reply = Cmd.MODE + 0x80
        if mode == Mode.INSTALLATION:
            if len(rest) != 8:
                return False
            if rest != tg.PASSWORD:
                self._answer(reply, b"\x01")  # wrong password
                return True
            self._stop_streaming()
            self.operating_mode = Mode.INSTALLATION
            self._answer(reply, b"\x00")
            return True
        if rest:
            return False
        if mode == Mode.STREAM_ALL:
            end = self._answer(reply, b"\x00")
            self.operating_mode = Mode.STREAM_ALL
            self._start_streaming(after=end)
            return True
        if mode == Mode.ON_REQUEST:
            self._stop_streaming()
            self.operating_mode = Mode.ON_REQUEST
            self._answer(reply, b"\x00")
            return True
        for baud, code in tg.BAUD_CODES.items():
            if mode == code:
                end = self._answer(reply, b"\x00")
                self._deaf_until = end + self.params.baud_switch_time
                self.clock.call_at(end, self._set_baud, baud)
                return True
        if mode == Mode.STREAM_SUBRANGE:
            self._answer(reply, b"\x02")  # not supported by this emulation
            return True
        return False

    def _set_baud(self, baud: int) -> None:
        self.baud = baud

    def _scan_request(self, data: bytes) -> bool:
        if data != b"\x01":
            return False
        self._send(bytes([tg.ACK]), self.clock.now() + self.params.reply_delay)
        self._scan_requested = True
        self._ensure_timer()
        return True

    def _status(self, data: bytes) -> bool:
        if data:
            return False
        block = StatusBlock(_VERSION, int(self.operating_mode), 0, self.config.measuring_mode,
                            self.angle_deg, self.resolution_deg, self.baud, self.config.units)
        self._answer(Cmd.STATUS + 0x80, block.encode())
        return True

    def _device_type(self, data: bytes) -> bool:
        if data:
            return False
        self._answer(Cmd.DEVICE_TYPE + 0x80, DEVICE_TYPE)
        return True

    def _variant(self, data: bytes) -> bool:
        if len(data) != 4:
            return False
        angle = int.from_bytes(data[0:2], "little")
        res = int.from_bytes(data[2:4], "little")
        ok = (angle, res) in tg.VARIANTS
        if ok:
            self.angle_deg, self.resolution_deg = angle, res / 100.0
            self._geometry()
            if self._scan_timer is not None:
                self._scan_timer.cancel()
                self._scan_timer = None
                self._ensure_timer()
        cur = (self.angle_deg.to_bytes(2, "little")
               + round(self.resolution_deg * 100).to_bytes(2, "little"))
        self._answer(Cmd.VARIANT + 0x80, (b"\x01" if ok else b"\x00") + cur)
        return True

    def _read_config(self, data: bytes) -> bool:
        if data:
            return False
        self._answer(Cmd.READ_CONFIG + 0x80, self.config.raw)
        return True

    def _write_config(self, data: bytes) -> bool:
        if len(data) != tg.CONFIG_LENGTH:
            return False
        new = DeviceConfig(data)
        ok = (self.operating_mode == Mode.INSTALLATION and new.units in (Units.CM, Units.MM)
              and new.measuring_mode in tg.RANGE_BITS)
        if ok:
            self.config = new
        self._answer(Cmd.WRITE_CONFIG + 0x80, (b"\x01" if ok else b"\x00") + self.config.raw,
                     delay=self.params.reply_delay + (self.params.config_write_time if ok
                                                      else 0.0))
        return True

    def _reset(self, data: bytes) -> bool:
        if data:
            return False
        end = self._answer(tg.RESET_CONFIRMED)
        self._stop_streaming()
        self.operating_mode = Mode.ON_REQUEST
        self._deaf_until = end + self.params.reset_time
        self.clock.call_at(end, self._set_baud, self.power_on_baud)
        self.clock.call_at(self._deaf_until, self._power_on_message)
        return True

    def _power_on_message(self) -> None:
        self._send(self._telegram(tg.POWER_ON, DEVICE_TYPE))

    # -- scanning ------------------------------------------------------------------
    def _geometry(self) -> None:
        self.bearings = scan_bearings(self.angle_deg, self.resolution_deg)
        self.offsets = beam_offsets(self.angle_deg, self.resolution_deg)
        self._span = float(self.offsets.max())
        self._turns = interlace(self.resolution_deg)
        # weights of the poses at (start, middle, end) of the sweep for each beam's time
        u = self.offsets / (self._span / 2)
        w = np.zeros((len(u), 3))
        first = u <= 1.0
        w[first, 0] = 1.0 - u[first]
        w[first, 1] = u[first]
        w[~first, 1] = 2.0 - u[~first]
        w[~first, 2] = u[~first] - 1.0
        self._weights = w
        self._weights_t = np.ascontiguousarray(w.T)

    @property
    def streaming(self) -> bool:
        return self.operating_mode == Mode.STREAM_ALL

    def _start_streaming(self, after: float) -> None:
        self._ensure_timer(after)

    def _stop_streaming(self) -> None:
        if self.operating_mode == Mode.STREAM_ALL:
            self.operating_mode = Mode.ON_REQUEST
        if self._scan_timer is not None and not self._scan_requested:
            self._scan_timer.cancel()
            self._scan_timer = None

    def _ensure_timer(self, after: float | None = None) -> None:
        """Run the scan clock: a scan completes every ``turns`` mirror turns."""
        if self._scan_timer is not None:
            return
        period = self._turns / MIRROR_HZ
        t0 = self.clock.now() if after is None else after
        # scans start on the mirror's grid (turn 0 at clock time 0)
        k = math.floor((t0 - self._span) / period) + 1
        first = k * period + self._span
        self._scan_timer = self.clock.call_every(period, self._scan_done, first=first)

    def _scan_done(self) -> None:
        """A scan's last beam is measured: send it if wanted and the line is free."""
        now = self.clock.now()
        wanted = self.streaming or self._scan_requested
        if not wanted:
            if self._scan_timer is not None:
                self._scan_timer.cancel()
                self._scan_timer = None
            return
        if self._line_free > now + 1e-12:
            self.counters["scans_skipped"] += 1
            return
        t_first = now - self._span
        t = self._build_scan(t_first)
        self._scans_built += 1
        if self.corrupt_every and self._scans_built % self.corrupt_every == 0:
            t = self._corrupt(t)
        self.sent_scans.append((t_first, t))
        self._send(t)
        self.counters["scans_sent"] += 1
        if self._scan_requested:
            self._scan_requested = False
            if not self.streaming and self._scan_timer is not None:
                self._scan_timer.cancel()
                self._scan_timer = None

    def measure(self, t_first: float) -> tuple[np.ndarray, np.ndarray]:
        """True ranges (m, NaN: no echo) and reflector flags of a scan starting at ``t_first``.

        The noise-free ground truth the emulated values are made from.
        """
        span = self._span
        t_mid = t_first + span / 2
        a = self.pose_source(t_first)
        b = self.pose_source(t_mid)
        c = self.pose_source(t_first + span)
        # headings made continuous over the sweep
        p0 = a.phi
        p1 = p0 + wrap_angle(b.phi - p0)
        p2 = p1 + wrap_angle(c.phi - p1)
        max_range = self._coding().max_range
        people = self.scene.dynamic(t_mid)
        xs, ys, ps = (a.x, b.x, c.x), (a.y, b.y, c.y), (p0, p1, p2)
        if (max(xs) - min(xs) < _ORIGIN_EPS and max(ys) - min(ys) < _ORIGIN_EPS
                and max(ps) - min(ps) < _HEADING_EPS):
            return self.scene.cast(b.x, b.y, p1, self.bearings, people, max_range=max_range)
        # piecewise linear in time through the three poses, for every beam at once
        knots = np.array((xs, ys, ps), dtype=float)
        sweep = getattr(self.scene, "cast_sweep", None)
        if sweep is not None:
            return sweep(knots, self._weights_t, self.bearings, people, max_range=max_range)
        x, y, phi = knots @ self._weights_t
        return self.scene.cast(x, y, phi, self.bearings, people, max_range=max_range)

    def _build_scan(self, t_first: float) -> bytes:
        """The 0xB0 telegram of the scan that started at ``t_first``, noise and all."""
        ranges, flags = self.measure(t_first)
        c = self._coding()
        noise = self.rng.normal(self.range_offset, self.params.range_sigma, len(ranges))
        values = _quantise(ranges, flags, noise, c.scale, c.per_metre, c.mask,
                           c.reflector_bits)
        return self._telegram_scan(values, c.units)

    def _coding(self) -> _Coding:
        """How values are made in the current configuration (remembered per block)."""
        cfg = self.config
        known = self._coding_of
        if known is not None and known[0] is cfg:
            return known[1]
        mode, units = cfg.measuring_mode, cfg.units
        bits = tg.RANGE_BITS[mode]
        unit = tg.UNIT_METRES[Units(units)]
        level = (1 << tg.REFLECTOR_BITS[mode]) - 1
        c = _Coding(max_range=tg.max_range(mode, units), mask=(1 << bits) - 1,
                    scale=(1.0 + self.range_scale) / unit, per_metre=1.0 / unit,
                    reflector_bits=level << bits, units=units)
        self._coding_of = (cfg, c)
        return c

    def _telegram_scan(self, values: np.ndarray, units: int) -> bytes:
        t = tg.encode_scan_reply(values, units)
        if self._corrupt_pending > 0:
            self._corrupt_pending -= 1
            t = self._corrupt(t)
        return t

    def __repr__(self) -> str:
        mode = {Mode.ON_REQUEST: "on request", Mode.STREAM_ALL: "streaming",
                Mode.INSTALLATION: "installation"}.get(self.operating_mode, "?")
        return (f"<Lms200Emulator {self.name}: {mode}, {self.baud} baud, "
                f"{len(self.bearings)} values>")
