"""What every simulated lab device shares: a name, the clock, events, refusals, contacts.

A :class:`SimDevice` keeps its own state (the truth of the simulated lab,
which the robot's inventory only keeps books of), runs on the injected
scheduler, takes simulated time where the real device does, and reports on
the event bus as kind ``device`` with the device's name and what happened
(``{"device": "centrifuge", "what": "started", ...}``). What the real device
would refuse it refuses with :class:`DeviceRefused`, naming the device and why
(also reported, as ``what: "refused"``).

:class:`ContactSurface` describes, as data, what the arm's tool meets at a
device (a tube seating in its slot, a button and the force at which it
clicks) for the wrist force sensor's simulation (``sim/force.py``'s
contacts). Surfaces are given where the *tool point* is when the contact
begins, in the device frame (``frame="device"``) or in each slot's frame
(``frame="slot"``: add the rack's slot offset), with the outward normal.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, NoReturn

from labbot_core.boundedlog import BoundedLog
from labbot_core.errors import LabBotError
from labbot_core.events import EventBus
from labbot_core.lab.items import Item
from labbot_core.timing import Scheduler

__all__ = ["ContactSurface", "DeviceRefused", "SimDevice", "SlotHolder"]


class DeviceRefused(LabBotError):
    """A device refuses what was asked of it, as the real one would."""

    def __init__(self, device: str, why: str) -> None:
        self.device = device
        self.why = why
        super().__init__(f"{device}: {why}")


@dataclass(frozen=True)
class ContactSurface:
    """A surface the tool (or the item it holds) meets at a device.

    Force along ``normal`` is ``stiffness * depth`` for the first ``travel``
    metres (``None``: no limit), then ``stop_stiffness`` more per metre. A
    button ``click_force`` clicks (switches) when the force reaches it. A seat
    with ``clearance`` takes an item that is off by at most that much
    sideways; an item further off meets the rim instead (at the same height).
    """

    name: str
    what: str                              # "seat", "button", "needle", "contacts"
    frame: str                             # "device" or "slot"
    origin: tuple[float, float, float]     # m, where the tool point is when contact begins
    normal: tuple[float, float, float]     # out into free space
    stiffness: float                       # N/m
    radius: float = 0.01                   # m, extent of the surface
    clearance: float | None = None         # m, lateral play of a seat
    click_force: float | None = None       # N, a button switches at this force
    travel: float | None = None            # m, spring travel before the end stop
    stop_stiffness: float | None = None    # N/m, after the travel

    def force(self, depth: float) -> float:
        """Force (N) at ``depth`` metres into the surface."""
        if depth <= 0.0:
            return 0.0
        if self.travel is None or depth <= self.travel:
            return self.stiffness * depth
        return self.stiffness * self.travel + (self.stop_stiffness or 0.0) * (
            depth - self.travel)

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in self.__dict__.items()}


class SimDevice:
    """Base of every simulated device."""

    #: the device's kind, as the map's stations and the scripts name it
    kind: str = "device"

    def __init__(self, name: str, clock: Scheduler, events: EventBus | None = None) -> None:
        self.name = name
        self.clock = clock
        self.events = events
        #: (clock time, what, payload) of everything reported
        self.record: BoundedLog[tuple[float, str, dict[str, Any]]] = BoundedLog(10_000)

    def emit(self, what: str, **payload: Any) -> None:
        """Report ``what`` happened (event kind ``device``)."""
        self.record.append((self.clock.now(), what, payload))
        if self.events is not None:
            self.events.publish("device", {"device": self.name, "what": what, **payload})

    def refuse(self, why: str) -> NoReturn:
        """Refuse with :class:`DeviceRefused` (reported first)."""
        self.emit("refused", why=why)
        raise DeviceRefused(self.name, why)

    @property
    def contacts(self) -> tuple[ContactSurface, ...]:
        """The device's contact surfaces (none by default)."""
        return ()

    def state(self) -> dict[str, Any]:
        """The device's state as JSON values (for tests, records, the console)."""
        return {}


class SlotHolder:
    """The physical slots of a rack, a cage, a disk: which item sits in which slot."""

    def __init__(self, device: SimDevice, what: str, size: int, accepts: Iterable[str]) -> None:
        self.device = device
        self.what = what
        self.items: list[Item | None] = [None] * size
        self.accepts = tuple(accepts)

    @property
    def size(self) -> int:
        return len(self.items)

    def check_index(self, slot: int) -> None:
        """Refuse a slot number the holder does not have."""
        if not 0 <= slot < self.size:
            self.device.refuse(f"the {self.what} has slots 0 to {self.size - 1}, not {slot}")

    def place(self, slot: int, item: Item) -> None:
        """Put ``item`` into ``slot``: refused if the slot is full or the item does not fit."""
        self.check_index(slot)
        if item.kind not in self.accepts:
            self.device.refuse(f"a {item.label} does not fit the {self.what} (it takes "
                               f"{', '.join(self.accepts)})")
        held = self.items[slot]
        if held is not None:
            self.device.refuse(f"slot {slot} of the {self.what} already holds {held.describe()}")
        self.items[slot] = item

    def take(self, slot: int) -> Item:
        """Take the item out of ``slot``: refused if it is empty."""
        self.check_index(slot)
        item = self.items[slot]
        if item is None:
            self.device.refuse(f"slot {slot} of the {self.what} is empty")
        self.items[slot] = None
        return item

    def full(self) -> list[int]:
        return [k for k, it in enumerate(self.items) if it is not None]

    def free(self) -> list[int]:
        return [k for k, it in enumerate(self.items) if it is None]

    def state(self) -> list[dict[str, Any] | None]:
        return [None if it is None else it.to_dict() for it in self.items]
