"""A plain platform stand-in for scripts: plans the path, takes its time, docks roughly.

``mobile move DEVICE`` plans the tangent-graph path from the present station
to the device's station on the lab map and takes ``length / mean_speed +
dock_time`` simulated seconds; it then leaves a random docking error (the
``[sim.platform_ops]`` sigmas) that the vision stand-in shows to the arm as
the device's displacement. ``mobile forward D`` takes ``|D| / mean_speed`` and
shifts that displacement by ``D``. Issue 4's motion execution replaces it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from labbot_core.boundedlog import BoundedLog
from labbot_core.events import EventBus
from labbot_core.hw.arm import Transform
from labbot_core.planning import LabMap, Planner, Station
from labbot_core.script.operations import PlatformError
from labbot_core.timing import CancelledError, Scheduler

__all__ = ["SimPlatform", "SimPlatformParams"]


@dataclass(frozen=True)
class SimPlatformParams:
    """The ``[sim.platform_ops]`` figures (program units)."""

    mean_speed: float = 0.35
    dock_time: float = 3.0
    docking_sigma: float = 0.005
    docking_heading_sigma: float = math.radians(0.25)

    @classmethod
    def from_section(cls, sec: object) -> SimPlatformParams:
        return cls(**{k: sec[k] for k in cls.__dataclass_fields__})  # type: ignore[index]


class SimPlatform:
    """Implements :class:`~labbot_core.script.operations.PlatformOps`."""

    def __init__(self, scheduler: Scheduler, lab_map: LabMap,
                 params: SimPlatformParams | None = None, rng: np.random.Generator | None = None,
                 events: EventBus | None = None, at: str = "charger") -> None:
        self.scheduler = scheduler
        self.lab_map = lab_map
        self.params = params or SimPlatformParams()
        self.rng = rng or np.random.default_rng(0)
        self.events = events
        self._planner: Planner | None = None
        #: device whose station the platform is docked at (None: between stations)
        self.at: str | None = at
        #: the docked device's true displacement in the arm base frame
        self.docking_error = Transform.identity()
        #: (clock time, command, argument, duration)
        self.record: BoundedLog[tuple[float, str, str | float, float]] = BoundedLog(10_000)
        self.moving = False
        #: how many times the platform has docked
        self.dockings = 0

    def _station(self, device: str) -> Station:
        for s in self.lab_map.stations:
            if s.device == device:
                return s
        known = ", ".join(sorted({s.device for s in self.lab_map.stations}))
        raise PlatformError(f"mobile move: no station for device '{device}' on the map "
                            f"{self.lab_map.file} (devices: {known})")

    def _dock_error(self) -> Transform:
        p = self.params
        dx, dy = self.rng.normal(0.0, p.docking_sigma, 2)
        dphi = self.rng.normal(0.0, p.docking_heading_sigma)
        return Transform.from_coords(float(dx), float(dy), 0.0, 0.0, 0.0, float(dphi))

    async def _travel(self, duration: float) -> None:
        self.moving = True
        try:
            await self.scheduler.sleep(duration)
        except CancelledError:
            self.at = None
            raise
        finally:
            self.moving = False

    async def move_to(self, device: str) -> None:
        goal = self._station(device)
        if self.at == device:
            length = 0.0
        else:
            if self.at is None:
                raise PlatformError("mobile move: the platform is between stations; "
                                    "an operator must bring it to one first")
            start = self._station(self.at)
            if self._planner is None:
                self._planner = Planner.for_map(self.lab_map)
            length = self._planner.plan((start.x, start.y), (goal.x, goal.y)).length
        duration = length / self.params.mean_speed + self.params.dock_time
        self.record.append((self.scheduler.now(), "move", device, duration))
        self.at = None
        await self._travel(duration)
        self.at = device
        self.docking_error = self._dock_error()
        self.dockings += 1
        if self.events is not None:
            self.events.publish("platform_docked", device=device, path_m=round(length, 3),
                                duration_s=round(duration, 3))

    async def forward(self, distance: float) -> None:
        duration = abs(distance) / self.params.mean_speed
        self.record.append((self.scheduler.now(), "forward", distance, duration))
        await self._travel(duration)
        # the platform moved along its x axis: the device appears moved back by as much
        self.docking_error = Transform.from_coords(-distance) @ self.docking_error

    def halt(self) -> None:
        """Nothing to stop beyond the cancelled wait: the stand-in has no drive."""
