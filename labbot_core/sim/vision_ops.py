"""A plain vision stand-in for scripts: knows the truth, adds measurement noise.

It takes a frame's time plus processing time per look and answers from the
simulated lab's ground truth: the camera sees the device of the station the
platform is docked at, displaced by the platform's docking error ``E`` (arm
base frame). The first look after a docking is taken as the taught view
``X_ref`` (the model's training pose, scripts look from there first); where
the device truly is, that view is ``E X_ref``, so the tool at pose ``X``
measures the correction ``d = X^-1 E X_ref`` (``X d`` is the centred pose),
with the ``[sim.vision_ops]`` noise in the image plane (x, y, rotation about
z). Limits: no images, no colours (a region's displacement is the device's,
translation only), every model of the map's devices is known, and the first
look must come from the taught view. Issue 5's vision replaces it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from labbot_core.boundedlog import BoundedLog
from labbot_core.hw.arm import Arm, Transform
from labbot_core.script.operations import ModelNotConfirmed, VisionError
from labbot_core.sim.platform_ops import SimPlatform
from labbot_core.timing import Scheduler

__all__ = ["SimVision", "SimVisionParams"]


@dataclass(frozen=True)
class SimVisionParams:
    """The ``[sim.vision_ops]`` figures (program units)."""

    frame_time: float = 0.04
    process_time: float = 0.004
    offset_sigma: float = 0.00035
    rotation_sigma: float = math.radians(0.1)

    @classmethod
    def from_section(cls, sec: object) -> SimVisionParams:
        return cls(**{k: sec[k] for k in cls.__dataclass_fields__})  # type: ignore[index]


class SimVision:
    """Implements :class:`~labbot_core.script.operations.VisionOps`."""

    def __init__(self, scheduler: Scheduler, platform: SimPlatform, arm: Arm,
                 params: SimVisionParams | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.scheduler = scheduler
        self.platform = platform
        self.arm = arm
        self.params = params or SimVisionParams()
        self.rng = rng or np.random.default_rng(0)
        #: (clock time, request, argument)
        self.record: BoundedLog[tuple[float, str, str]] = BoundedLog(10_000)
        self._ref: Transform | None = None
        self._ref_docking = -1

    async def _look(self, request: str, arg: str) -> Transform:
        self.record.append((self.scheduler.now(), request, arg))
        await self.scheduler.sleep(self.params.frame_time + self.params.process_time)
        x = self.arm.pose()
        if self._ref is None or self._ref_docking != self.platform.dockings:
            self._ref, self._ref_docking = x, self.platform.dockings
        return x.inverse() @ self.platform.docking_error @ self._ref

    def _noisy(self, d: Transform, rotation: bool) -> Transform:
        p = self.params
        nx, ny = self.rng.normal(0.0, p.offset_sigma, 2)
        nr = float(self.rng.normal(0.0, p.rotation_sigma)) if rotation else 0.0
        return d @ Transform.from_coords(float(nx), float(ny), 0.0, 0.0, 0.0, nr)

    def _seen(self, request: str, device: str) -> None:
        seen = self.platform.at
        if seen != device:
            what = f"the camera sees the {seen}" if seen else "the platform is between stations"
            raise ModelNotConfirmed(f"{request} {device}: model '{device}' not confirmed "
                                    f"({what})")

    async def confirm_model(self, device: str) -> Transform:
        d = await self._look("confirmmodel", device)
        self._seen("confirmmodel", device)
        return self._noisy(d, True)

    async def model_offset(self, device: str) -> Transform:
        d = await self._look("centermodel", device)
        self._seen("centermodel", device)
        return self._noisy(d, True)

    async def region_offset(self, colour: str) -> Transform:
        d = await self._look("centerregion", colour)
        if self.platform.at is None:
            raise VisionError(f"centerregion {colour}: no region of colour '{colour}' in view")
        x, y = (float(v) for v in d.position[:2])
        return self._noisy(Transform.from_coords(x, y), False)
