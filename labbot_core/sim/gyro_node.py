"""An emulated yaw-rate gyro on CAN, sending the frames :mod:`~labbot_core.hw.can_gyro` reads.

Every ``1/rate`` seconds it samples the true yaw rate ``rate_source(t)``
(rad/s, from the simulated world) and sends::

    measured = (1 + scale_error) * true + bias + white noise
    bias     = initial bias (N(0, bias_sigma)) + random walk (bias_walk)

with the white noise's standard deviation ``noise_density * sqrt(rate)``
(angle random walk sampled at the frame rate). The figures are those of
``[sim.gyro]`` (a fibre-optic gyro class). The gyro is a minimal CANopen
slave: its rate frame is its TPDO 1 in the predefined connection set (so its
node ID is ``can_id - 0x180``, 0x10 for the default 0x190), it starts sending
at power-on by itself (auto-start) and it obeys NMT (COB-ID 0x000): stop
(0x02) and pre-operational (0x80) silence it and stop its sample clock, start
(0x01) and the resets send again; no heartbeat, no SDO. While stopped its
bias goes on drifting: at the restart the random walk over the pause is
drawn in one step (its exact discretisation).

Fault hooks: :meth:`GyroNode.freeze` (the frame repeats, counter stuck),
:meth:`GyroNode.set_silent` (no frames), :meth:`GyroNode.set_status`
(status bits, e.g. a failed built-in test).
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from dataclasses import dataclass

from labbot_core.config import Config
from labbot_core.hw.can_gyro import STATUS_VALID, encode_rate_frame
from labbot_core.hw.cantransport.base import CanTransport
from labbot_core.hw.cia402.frames import (
    COB_NMT,
    NMT_PRE_OPERATIONAL,
    NMT_RESET_COMMUNICATION,
    NMT_RESET_NODE,
    NMT_START,
    NMT_STOP,
)
from labbot_core.timing import Clock, TimerHandle

__all__ = ["GyroNode", "GyroNodeParams", "gyro_node_id"]

#: the predefined connection set's TPDO 1 base (CiA 301): frame id = 0x180 + node ID
_TPDO1 = 0x180


def gyro_node_id(can_id: int) -> int | None:
    """The gyro's NMT node ID: its rate frame is its TPDO 1 (None if ``can_id`` is not one)."""
    node = can_id - _TPDO1
    return node if 1 <= node <= 127 else None


@dataclass(frozen=True)
class GyroNodeParams:
    """The emulated gyro's figures (``[sim.gyro]``)."""

    rate: float = 100.0
    noise_density: float = 1.94e-5
    bias_sigma: float = 9.7e-5
    bias_walk: float = 8.1e-8
    scale_error: float = 0.0005

    @classmethod
    def from_config(cls, config: Config) -> GyroNodeParams:
        s = config.section("sim.gyro")
        return cls(s["rate"], s["noise_density"], s["bias_sigma"], s["bias_walk"],
                   s["scale_error"])


class GyroNode:
    """One emulated gyro: true rate plus bias, drift, scale error and noise, at its rate."""

    def __init__(self, clock: Clock, transport: CanTransport, *, can_id: int,
                 rate_source: Callable[[float], float], params: GyroNodeParams | None = None,
                 seed: int = 0, name: str = "gyro") -> None:
        self.clock = clock
        self.transport = transport
        self.can_id = can_id
        self.rate_source = rate_source
        self.params = params or GyroNodeParams()
        self.name = name
        self._rng = random.Random(f"gyro-node-{can_id}-{seed}")
        p = self.params
        self.period = 1.0 / p.rate
        #: the bias now (rad/s): what a perfect filter would estimate
        self.bias = self._rng.gauss(0.0, p.bias_sigma) if p.bias_sigma > 0 else 0.0
        self._walk = p.bias_walk * math.sqrt(self.period)
        self._noise = p.noise_density * math.sqrt(p.rate)
        self._scale = 1.0 + p.scale_error
        self.counter = 0
        self.status = STATUS_VALID
        self.frozen = False
        self.silent = False
        self.frames = 0
        #: NMT commands obeyed: "start", "stop", ...
        self.nmt_commands: dict[str, int] = {}
        self.node_id = gyro_node_id(can_id)
        self._frame: bytes | None = None
        self._timer: TimerHandle | None = None
        self._stopped_at: float | None = None   # NMT stopped since then
        self._unsub_nmt = transport.subscribe(COB_NMT, self._on_nmt) \
            if self.node_id is not None else None

    def start(self) -> None:
        if self._timer is None:
            self._timer = self.clock.call_every(self.period, self._tick)

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    @property
    def operational(self) -> bool:
        """Sending (not NMT-stopped)."""
        return self._stopped_at is None

    # -- NMT -----------------------------------------------------------------------
    def _on_nmt(self, _can_id: int, data: bytes, t: float) -> None:
        if len(data) != 2 or data[1] not in (0, self.node_id):
            return
        command = data[0]
        if command in (NMT_STOP, NMT_PRE_OPERATIONAL):
            self._count("stop" if command == NMT_STOP else "pre_operational")
            if self._stopped_at is None:
                self._stopped_at = t
                self.stop()
        elif command in (NMT_START, NMT_RESET_NODE, NMT_RESET_COMMUNICATION):
            self._count("start" if command == NMT_START else "reset")
            if self._stopped_at is not None:
                gap, self._stopped_at = t - self._stopped_at, None
                if self.params.bias_walk > 0 and gap > 0:
                    self.bias += self.params.bias_walk * math.sqrt(gap) * self._rng.gauss(0, 1)
                self.start()

    def _count(self, what: str) -> None:
        self.nmt_commands[what] = self.nmt_commands.get(what, 0) + 1

    # -- fault hooks -------------------------------------------------------------
    def freeze(self, frozen: bool = True) -> None:
        """A frozen gyro repeats its last frame: the counter stops advancing."""
        self.frozen = frozen

    def set_silent(self, silent: bool = True) -> None:
        self.silent = silent

    def set_status(self, status: int) -> None:
        self.status = status & 0xFF

    # -- sampling --------------------------------------------------------------------
    def _tick(self) -> None:
        gauss = self._rng.gauss
        if self._walk > 0.0:
            self.bias += self._walk * gauss(0.0, 1.0)
        noise = self._noise * gauss(0.0, 1.0) if self._noise > 0.0 else 0.0
        if not self.frozen or self._frame is None:
            measured = self._scale * self.rate_source(self.clock.now()) + self.bias + noise
            self.counter = (self.counter + 1) & 0xFF
            self._frame = encode_rate_frame(measured, self.counter, self.status)
        if not self.silent:
            self.frames += 1
            self.transport.send(self.can_id, self._frame)
