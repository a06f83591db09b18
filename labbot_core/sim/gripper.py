"""A plain simulated gripper: takes simulated time, records every command.

What lies between the jaws when they close is :attr:`SimGripper.object_present`,
set by whoever simulates the device (issue 7's devices, or a test).
"""

from __future__ import annotations

from dataclasses import dataclass

from labbot_core.boundedlog import BoundedLog
from labbot_core.events import EventBus
from labbot_core.hw.gripper import Gripper
from labbot_core.timing import Clock, Future

__all__ = ["SimGripper", "SimGripperParams"]


@dataclass(frozen=True)
class SimGripperParams:
    """The ``[sim.gripper]`` figures."""

    open_time: float = 0.6
    close_time: float = 0.8

    @classmethod
    def from_section(cls, sec: object) -> SimGripperParams:
        return cls(sec["open_time"], sec["close_time"])  # type: ignore[index]


class SimGripper(Gripper):
    def __init__(self, name: str, clock: Clock, params: SimGripperParams | None = None,
                 events: EventBus | None = None) -> None:
        super().__init__(name, clock, events)
        self.params = params or SimGripperParams()
        #: an object between the jaws: closing stops on it
        self.object_present = True
        #: (clock time, "open" | "close", gripping)
        self.record: BoundedLog[tuple[float, str, bool]] = BoundedLog(10_000)

    def _open(self) -> Future[None]:
        fut: Future[None] = Future(self.clock)
        self.moving = True

        def done() -> None:
            self.moving = False
            self._report(False, False)
            self.record.append((self.clock.now(), "open", False))
            fut.set_result_if_pending(None)

        self.clock.call_later(self.params.open_time, done)
        return fut

    def _close(self) -> Future[bool]:
        fut: Future[bool] = Future(self.clock)
        self.moving = True

        def done() -> None:
            self.moving = False
            gripping = self.object_present
            self._report(True, gripping)
            self.record.append((self.clock.now(), "close", gripping))
            fut.set_result_if_pending(gripping)

        self.clock.call_later(self.params.close_time, done)
        return fut
