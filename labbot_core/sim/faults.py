"""Faults injected into the simulated lab, by name, for tests and the soak.

Every fault acts where the real one would: on the wire or in the device, never
in the software under test. A laser falls silent or sends garbage and bad
CRCs (the emulator's line), a drive's heartbeat stops (the emulated CiA 402
node), the gyro freezes (the emulated gyro node repeats its frame), the
camera returns black frames, the centrifuge's lid sticks, a person stands in
the robot's way, the platform is pushed off its pose (the ground truth moves,
the wheels do not turn).

:class:`FaultInjector` names them; ``inject(name, **options)`` starts one,
``clear(name)`` ends it where it can end (a stopped heartbeat stays stopped:
the real drive needs its power cycled). Each injection is published as an
event ``fault`` (``what``, ``action``: injected/cleared) so a soak's report
can line faults up with the robot's reactions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from labbot_core.boundedlog import BoundedLog
from labbot_core.errors import LabBotError
from labbot_core.events import EventBus
from labbot_core.sim.lab import SimLab
from labbot_core.sim.operations import SimWorkcell
from labbot_core.sim.people import Person
from labbot_core.timing import Scheduler

__all__ = ["FAULTS", "FaultInjector", "UnknownFault"]


class UnknownFault(LabBotError):
    """A fault name the simulated lab does not know."""


@dataclass(frozen=True)
class _Fault:
    doc: str
    clearable: bool


#: name -> what it does (``inject`` options in brackets)
FAULTS: dict[str, _Fault] = {
    "laser_silent": _Fault("a laser stops sending (scanner=front|rear)", True),
    "laser_garbage": _Fault("a laser sends garbage bytes and telegrams with bad CRCs "
                            "(scanner, garbage=bytes, bad_crcs=n)", False),
    "drive_heartbeat": _Fault("a drive's heartbeat stops (drive=left|right)", False),
    "gyro_freeze": _Fault("the gyro repeats its last frame", True),
    "camera_black": _Fault("the wrist camera returns black frames", True),
    "centrifuge_lid_stuck": _Fault("the centrifuge's lid will not open", True),
    "obstacle": _Fault("a person stands at (x, y) (radius, until: clock time or None "
                       "for until cleared)", True),
    "push": _Fault("the platform is pushed by (dx, dy, dphi) without its wheels turning",
                   False),
}


class FaultInjector:
    """Starts and ends the simulated lab's faults by name (see the module docstring)."""

    def __init__(self, clock: Scheduler, lab: SimLab, workcell: SimWorkcell | None = None,
                 events: EventBus | None = None) -> None:
        self.clock = clock
        self.lab = lab
        self.workcell = workcell
        self.events = events
        self.active: dict[str, dict[str, Any]] = {}
        #: (clock time, name, action, options) of every injection and clearing
        self.log: BoundedLog[tuple[float, str, str, dict[str, Any]]] = BoundedLog(10_000)
        self._people: list[Person] = []

    def names(self) -> list[str]:
        return list(FAULTS)

    def inject(self, name: str, **options: Any) -> None:
        act = self._actions(name)
        act[0](**options)
        if FAULTS[name].clearable:
            self.active[name] = options
        self._note(name, "injected", options)

    def clear(self, name: str) -> None:
        act = self._actions(name)
        if not FAULTS[name].clearable:
            raise UnknownFault(f"fault {name!r} cannot be cleared in the simulated lab "
                               "(the real part needs a power cycle or staff)")
        options = self.active.pop(name, {})
        act[1](**options)
        self._note(name, "cleared", options)

    def clear_all(self) -> None:
        for name in list(self.active):
            self.clear(name)

    # -- the faults ------------------------------------------------------------
    def _actions(self, name: str) -> tuple[Callable[..., None], Callable[..., None]]:
        table: dict[str, tuple[Callable[..., None], Callable[..., None]]] = {
            "laser_silent": (self._laser_silent, self._laser_resume),
            "laser_garbage": (self._laser_garbage, _nothing),
            "drive_heartbeat": (self._drive_heartbeat, _nothing),
            "gyro_freeze": (lambda: self.lab.can.gyro.freeze(True),
                            lambda: self.lab.can.gyro.freeze(False)),
            "camera_black": (lambda: self._camera(True), lambda: self._camera(False)),
            "centrifuge_lid_stuck": (lambda: self._lid(True), lambda: self._lid(False)),
            "obstacle": (self._obstacle, self._obstacle_gone),
            "push": (self._push, _nothing),
        }
        if name not in table:
            raise UnknownFault(f"unknown fault {name!r} (known: {', '.join(FAULTS)})")
        return table[name]

    def _laser_silent(self, scanner: str = "front") -> None:
        self.lab.lasers[scanner].go_silent()

    def _laser_resume(self, scanner: str = "front") -> None:
        self.lab.lasers[scanner].resume()

    def _laser_garbage(self, scanner: str = "front", garbage: int = 64,
                       bad_crcs: int = 5) -> None:
        em = self.lab.lasers[scanner]
        em.inject_garbage(garbage)
        em.corrupt_crcs(bad_crcs)

    def _drive_heartbeat(self, drive: str = "left") -> None:
        getattr(self.lab.can, drive).stop_heartbeat()

    def _camera(self, black: bool) -> None:
        if self.workcell is None:
            raise UnknownFault("camera_black: no workcell (arm and camera) in this lab")
        self.workcell.vision.camera.black = black

    def _lid(self, stuck: bool) -> None:
        if self.workcell is None:
            raise UnknownFault("centrifuge_lid_stuck: no devices in this lab")
        self.workcell.devices.centrifuge.lid_stuck = stuck

    def _obstacle(self, x: float, y: float, radius: float = 0.25,
                  until: float | None = None) -> None:
        now = self.clock.now()
        person = Person(((x, y),), 0.0, now, until if until is not None else 1e18, radius,
                        name="fault obstacle")
        self._people.append(person)
        self.lab.crowd.add(person)

    def _obstacle_gone(self, x: float = 0.0, y: float = 0.0, radius: float = 0.25,
                       until: float | None = None) -> None:
        for p in self._people:
            if p in self.lab.crowd.people:
                self.lab.crowd.people.remove(p)
        self._people.clear()

    def _push(self, dx: float = 0.0, dy: float = 0.0, dphi: float = 0.0) -> None:
        self.lab.truth.displace(dx, dy, dphi)

    def _note(self, name: str, action: str, options: dict[str, Any]) -> None:
        self.log.append((self.clock.now(), name, action, dict(options)))
        if self.events is not None:
            self.events.publish("fault", what=name, action=action, **options)


def _nothing(**_options: Any) -> None:
    pass
