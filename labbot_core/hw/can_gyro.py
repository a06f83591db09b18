"""The yaw-rate gyro on the CAN bus (the paper's "gyro compass"), as a :class:`Gyro`.

Its rate is the ``phi'`` of the EKF's measurement vector (paper, section III.A).

Frame layout (one classic 11-bit frame per sample, identifier ``gyro.can_id``,
default 0x190, sent every ``gyro.period``, 100 Hz by default):

=====  =======  ==============================================================
byte   type     meaning
=====  =======  ==============================================================
0-3    float32  yaw rate in rad/s, little-endian, counter-clockwise positive
                (about the platform's up axis)
4      uint8    rolling counter: +1 per sample, 255 wraps to 0
5      uint8    status: bit 0 VALID (rate valid, built-in test passed), bit 1
                OVER-RANGE, bit 2 WARM-UP; bits 3-7 reserved, ignored
6-7    -        reserved, ignored
=====  =======  ==============================================================

A sample is accepted if the frame has 8 bytes, the status is VALID without
OVER-RANGE or WARM-UP, and the rate is a finite number; otherwise it is
counted (``bad_length``, ``bad_status``, ``bad_value``) and dropped. A frame
whose counter has not advanced is a repeat (``repeated``), not a fresh
sample; skipped counter values are counted as ``counter_gaps``.

Stale-data check: no fresh sample for ``stale_periods`` periods (silence,
a frozen counter, or only bad frames) publishes ``gyro_stale`` with the
cause; the next fresh sample publishes ``gyro_fresh``. The check is one timer
that re-arms itself once per stale interval, not per frame.

Power save (:meth:`CanGyro.sleep`, :meth:`CanGyro.wake`): the rate frame is
the gyro's TPDO 1 in the CiA 301 predefined connection set, so its node ID is
``can_id - 0x180`` (0x10 for 0x190) and it obeys NMT on COB-ID 0x000: sleep
sends NMT stop ``[0x02, node]`` and disarms the stale-data check (a sleeping
gyro is silent on purpose); wake sends NMT start ``[0x01, node]`` and starts
again as :meth:`CanGyro.start` does (the future ends at the first valid
sample, the check re-armed from then).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

from labbot_core.config import Config
from labbot_core.errors import LabBotError
from labbot_core.events import EventBus
from labbot_core.hw.cantransport.base import CanTransport
from labbot_core.hw.cia402.frames import COB_NMT, NMT_START, NMT_STOP, nmt
from labbot_core.hw.gyro import Gyro, GyroReading
from labbot_core.timing import Clock, Future, TimerHandle

__all__ = [
    "RATE_FRAME",
    "STATUS_OVERRANGE",
    "STATUS_VALID",
    "STATUS_WARMUP",
    "CanGyro",
    "GyroError",
    "GyroParams",
    "decode_rate_frame",
    "encode_rate_frame",
]

RATE_FRAME = struct.Struct("<fBB2x")
STATUS_VALID = 0x01
STATUS_OVERRANGE = 0x02
STATUS_WARMUP = 0x04
_STATUS_MASK = STATUS_VALID | STATUS_OVERRANGE | STATUS_WARMUP


def encode_rate_frame(rate: float, counter: int, status: int = STATUS_VALID) -> bytes:
    return RATE_FRAME.pack(rate, counter & 0xFF, status & 0xFF)


def decode_rate_frame(data: bytes) -> tuple[float, int, int]:
    """``(rate, counter, status)`` of an 8-byte rate frame."""
    rate, counter, status = RATE_FRAME.unpack(data)
    return rate, counter, status


class GyroError(LabBotError):
    """The gyro did not deliver a valid sample when it had to."""


@dataclass(frozen=True)
class GyroParams:
    period: float = 0.01
    stale_periods: int = 5
    #: how long :meth:`CanGyro.start` waits for the first valid sample
    start_timeout: float = 1.0

    @property
    def stale_after(self) -> float:
        return self.period * self.stale_periods

    @classmethod
    def from_config(cls, config: Config) -> GyroParams:
        g = config.section("gyro")
        return cls(period=g["period"], stale_periods=int(g["stale_periods"]))


class CanGyro(Gyro):
    """Yaw rate from a CAN gyro; delivers a :class:`GyroReading` per fresh sample."""

    def __init__(self, clock: Clock, transport: CanTransport, *, can_id: int,
                 params: GyroParams | None = None, events: EventBus | None = None,
                 name: str = "gyro") -> None:
        super().__init__(name, clock, events)
        self.transport = transport
        self.can_id = can_id
        self.params = params or GyroParams()
        #: True while the stale-data check has fired and no fresh sample came since
        self.is_stale = False
        self._last_counter: int | None = None
        self._fresh_t = -math.inf
        self._repeats = 0        # repeated frames since the last fresh one
        self._bad = 0            # bad frames since the last fresh one
        self._timer: TimerHandle | None = None
        self._unsubscribe: Callable[[], None] | None = None
        self._started: Future[None] | None = None
        self._start_timer: TimerHandle | None = None
        #: NMT node ID (the rate frame is its TPDO 1); None: the gyro cannot be stopped
        self.node_id: int | None = can_id - 0x180 if 0x181 <= can_id <= 0x1FF else None
        #: True between :meth:`sleep` and :meth:`wake`: frames are not expected
        self.asleep = False

    @classmethod
    def from_config(cls, clock: Clock, transport: CanTransport, config: Config,
                    events: EventBus | None = None) -> CanGyro:
        return cls(clock, transport, can_id=int(config["gyro.can_id"]),
                   params=GyroParams.from_config(config), events=events)

    def start(self) -> Future[None]:
        """Listen; the future ends at the first valid sample (:class:`GyroError` if none)."""
        fut: Future[None] = Future(self.clock)
        if self._unsubscribe is None:
            self._unsubscribe = self.transport.subscribe(self.can_id, self._on_frame)
        self._started = fut
        self._fresh_t = self.clock.now()
        self._arm(self._fresh_t + self.params.stale_after)
        timeout = self.params.start_timeout

        def expire() -> None:
            if not fut.done():
                fut.set_exception(GyroError(
                    f"{self.name}: no valid sample on CAN id 0x{self.can_id:03X} within "
                    f"{timeout:g} s ({self._problems()})"))

        self._start_timer = self.clock.call_later(timeout, expire)
        return fut

    def stop(self) -> None:
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None
        for timer in (self._timer, self._start_timer):
            if timer is not None:
                timer.cancel()
        self._timer = self._start_timer = None

    def sleep(self) -> None:
        """Power save: NMT stop to the gyro, the stale-data check disarmed.

        Raises :class:`GyroError` if the frame id is no TPDO 1 (no node ID to stop).
        """
        if self.node_id is None:
            raise GyroError(f"{self.name}: CAN id 0x{self.can_id:03X} is not a TPDO 1 "
                            "(0x181 to 0x1FF): no NMT node ID to stop the gyro")
        self.asleep = True
        for timer in (self._timer, self._start_timer):
            if timer is not None:
                timer.cancel()
        self._timer = self._start_timer = None
        if self._started is not None and not self._started.done():
            self._started.set_exception(GyroError(f"{self.name}: put to sleep while starting"))
        self._started = None
        self.transport.send(COB_NMT, nmt(NMT_STOP, self.node_id))

    def wake(self) -> Future[None]:
        """NMT start to the gyro; the future ends at its first valid sample (as :meth:`start`)."""
        self.asleep = False
        self._last_counter = None   # no counter gap is counted across the sleep
        if self.node_id is not None:
            self.transport.send(COB_NMT, nmt(NMT_START, self.node_id))
        return self.start()

    # -- frames ---------------------------------------------------------------
    def _on_frame(self, _can_id: int, data: bytes, t: float) -> None:
        if self.asleep:
            self.counters["frames_while_asleep"] += 1
            return
        if len(data) != 8:
            self._drop("bad_length")
            return
        rate, counter, status = RATE_FRAME.unpack(data)
        if status & _STATUS_MASK != STATUS_VALID:
            self._drop("bad_status")
            return
        if not math.isfinite(rate):
            self._drop("bad_value")
            return
        last = self._last_counter
        if last is not None:
            step = (counter - last) & 0xFF
            if step == 0:
                self.counters["repeated"] += 1
                self._repeats += 1
                return
            if step > 1:
                self.counters["counter_gaps"] += step - 1
        self._last_counter = counter
        self._fresh_t = t
        self._repeats = self._bad = 0
        if self.is_stale:
            self.is_stale = False
            self.publish("gyro_fresh", counter=counter)
        if self._timer is None:
            self._arm(t + self.params.stale_after)
        started = self._started
        if started is not None:
            self._started = None
            if self._start_timer is not None:
                self._start_timer.cancel()
                self._start_timer = None
            if not started.done():
                started.set_result(None)
        self.deliver(GyroReading(t, rate, counter))

    def _drop(self, what: str) -> None:
        self.counters[what] += 1
        self._bad += 1

    # -- stale-data check ---------------------------------------------------------
    def _arm(self, due: float) -> None:
        if self._timer is not None:
            self._timer.cancel()
        self._timer = self.clock.call_at(due, self._watch)

    def _watch(self) -> None:
        self._timer = None
        now = self.clock.now()
        due = self._fresh_t + self.params.stale_after
        if now < due:
            self._arm(due)
            return
        if self.is_stale:
            return
        self.is_stale = True
        age = now - self._fresh_t
        if self._repeats:
            cause = "frozen"
            reason = f"counter stuck at {self._last_counter} for {self._repeats} frames"
        elif self._bad:
            cause = "bad_frames"
            reason = f"{self._bad} bad frames and no valid one ({self._problems()})"
        else:
            cause = "silent"
            reason = f"no frame for {age:.3f} s"
        self.count("stale")
        self.publish("gyro_stale", cause=cause, reason=f"{self.name}: {reason}", age=age)

    def _problems(self) -> str:
        kinds = ("bad_length", "bad_status", "bad_value", "repeated")
        seen = [f"{k} {self.counters[k]}" for k in kinds if self.counters[k]]
        return ", ".join(seen) if seen else "no frames"
