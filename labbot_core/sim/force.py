"""A plain simulated wrist force/torque sensor with simple contact surfaces.

Each :class:`Contact` is a flat, spring-like surface patch (a button, the
bottom of a slot): pushing the tool point ``depth`` metres into it gives a
force ``stiffness * depth`` along the surface normal. The sensor computes its
wrench from the arm's pose every control cycle (it listens to the arm) and
expresses it in the tool frame, with the ``[sim.force]`` noise. Torques are
noise only: contacts act at the tool point. Limits: no friction, no dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from labbot_core.boundedlog import BoundedLog
from labbot_core.events import EventBus
from labbot_core.hw.arm import Arm, ArmState, Transform
from labbot_core.hw.force import ForceSensor, Wrench
from labbot_core.timing import Clock, Future

__all__ = ["Contact", "SimForceParams", "SimForceSensor"]


@dataclass(frozen=True)
class SimForceParams:
    """The ``[sim.force]`` figures."""

    noise: float = 0.15
    torque_noise: float = 0.01

    @classmethod
    def from_section(cls, sec: object) -> SimForceParams:
        return cls(sec["noise"], sec["torque_noise"])  # type: ignore[index]


@dataclass(frozen=True)
class Contact:
    """A surface patch in the arm's base frame: ``normal`` points out into free space."""

    name: str
    origin: tuple[float, float, float]
    normal: tuple[float, float, float]
    stiffness: float           # N/m
    radius: float = 0.05       # m, extent of the patch around its origin
    _n: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, float)
        object.__setattr__(self, "_n", n / np.linalg.norm(n))

    def force(self, p: np.ndarray) -> np.ndarray:
        """Force on the tool at point ``p`` (base frame, N)."""
        rel = p - np.asarray(self.origin, float)
        depth = -float(rel @ self._n)
        lateral = rel + depth * self._n
        if depth <= 0.0 or float(np.linalg.norm(lateral)) > self.radius:
            return np.zeros(3)
        return self.stiffness * depth * self._n


class SimForceSensor(ForceSensor):
    def __init__(self, name: str, clock: Clock, arm: Arm, params: SimForceParams | None = None,
                 rng: np.random.Generator | None = None, events: EventBus | None = None) -> None:
        super().__init__(name, clock, events)
        self.params = params or SimForceParams()
        self.rng = rng or np.random.default_rng(0)
        self.arm = arm
        self.contacts: list[Contact] = []
        self._bias = np.zeros(6)
        #: every wrench delivered
        self.record: BoundedLog[Wrench] = BoundedLog(10_000)
        arm.add_listener(self._on_arm)

    def true_wrench(self, pose: Transform) -> np.ndarray:
        """Noise-free (fx, fy, fz, tx, ty, tz) in the tool frame at ``pose``."""
        f = np.zeros(3)
        for c in self.contacts:
            f += c.force(pose.position)
        return np.concatenate([pose.rotation.T @ f, np.zeros(3)])

    def measure(self, pose: Transform) -> Wrench:
        p = self.params
        noise = np.concatenate([self.rng.normal(0.0, p.noise, 3),
                                self.rng.normal(0.0, p.torque_noise, 3)])
        v = self.true_wrench(pose) + noise - self._bias
        return Wrench(self.clock.now(), *(float(x) for x in v))

    def _on_arm(self, state: ArmState) -> None:
        w = self.measure(state.pose)
        self.record.append(w)
        self.deliver(w)

    def zero(self) -> Future[None]:
        self._bias = self.true_wrench(self.arm.pose())
        fut: Future[None] = Future(self.clock)
        fut.set_result(None)
        return fut
