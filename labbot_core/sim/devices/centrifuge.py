"""The centrifuge: hinged lid, a rotating cage of slots, start and stop buttons, a run time.

The paper's centrifuge (V.C): "the hinged lid has to be opened/closed, a
tube has to be placed in or picked out of the cage (which may have to be
rotated into a proper position first) and buttons have to be pressed".
``LoadAndRunCentrifuge`` places the held tube in a free slot, swings the lid
shut and presses start; ``StopAndUnloadCentrifuge`` presses stop (if it
still runs), opens the lid, turns the cage and takes the tube out.

Only the slot at the front of the cage can be reached. After a run the
rotor stops wherever it coasts to (a random slot at the front); the cage is
turned (:meth:`turn_to`, rotor positioning) to bring a slot to the front.
A run: ``centrifuge_accel_time`` to speed, ``centrifuge_run_time`` at
speed, ``centrifuge_brake_time`` to standstill (the stop button cuts the
run short and brakes at once), then the lid's lock releases after
``centrifuge_unlock_time``. Only tubes that had the full run time at speed
count as centrifuged: their broth becomes supernatant over a cell pellet
(``centrifuge_pellet_fraction`` of the volume).

Physical interface: ``open_lid()``, ``close_lid()``, ``press("start" |
"stop")``, ``turn_to(slot) -> Future``, ``place(slot, tube)``,
``take(slot) -> tube``, ``wait_stopped() -> Future``.

Refusals: opening a lid that is open or locked (the rotor turns or has
just stopped), closing a closed lid, starting with the lid open or while it
runs, a button it does not have, placing or taking with the lid closed, while
it spins or turns, at a slot that is not at the front, a full slot (a
second tube), an empty slot, a CEDEX cup.

Contacts: each slot's seat (slot frame), the start and stop buttons (device
frame, ``click_force``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from labbot_core.events import EventBus
from labbot_core.lab.items import Item
from labbot_core.sim.devices.base import ContactSurface, SimDevice, SlotHolder
from labbot_core.sim.devices.params import DeviceParams
from labbot_core.timing import Future, Scheduler, TimerHandle

__all__ = ["BUTTONS", "Centrifuge", "centrifuge_item"]

#: where the tool point is when it meets each button, in the device frame
#: (start: scripts/transforms/tools.trsf START_BUTTON, 3 mm up; stop: 40 mm nearer)
BUTTONS: dict[str, tuple[float, float, float]] = {
    "start": (0.12, 0.08, 0.023),
    "stop": (0.12, 0.04, 0.023),
}


def centrifuge_item(item: Item, pellet_fraction: float) -> None:
    """What a full run does to ``item``: its broth separates into supernatant and pellet."""
    broth = item.contents.pop("broth", 0.0)
    if broth > 0.0:
        item.contents["supernatant"] = item.contents.get("supernatant", 0.0) + broth * (
            1.0 - pellet_fraction)
        item.contents["cells"] = item.contents.get("cells", 0.0) + broth * pellet_fraction
    item.centrifuged = True


class Centrifuge(SimDevice):
    kind = "centrifuge"

    def __init__(self, name: str, clock: Scheduler, params: DeviceParams, slots: int,
                 rng: np.random.Generator, events: EventBus | None = None) -> None:
        super().__init__(name, clock, events)
        self.params = params
        self.rng = rng
        self.cage = SlotHolder(self, "cage", slots, ("nunc", "barcode"))
        self.lid = "open"
        #: idle, accelerating, running, braking, unlocking
        self.phase = "idle"
        #: the cage slot at the front
        self.front = 0
        self.turning = False
        self._timer: TimerHandle | None = None
        self._at_speed: float | None = None
        self._stopped: Future[None] | None = None
        self.runs = 0
        #: a fault: the lid's latch sticks, the lid will not open
        self.lid_stuck = False

    @property
    def running(self) -> bool:
        """The rotor turns, or the lid is still locked after it stopped."""
        return self.phase != "idle"

    # -- lid ---------------------------------------------------------------------------
    def _locked(self) -> str | None:
        if self.phase == "idle":
            return None
        left = (self._timer.when - self.clock.now()) if self._timer else 0.0
        return {"accelerating": "the rotor is speeding up",
                "running": "the rotor is running",
                "braking": "the rotor is braking",
                "unlocking": "the rotor has just stopped"}[self.phase] + \
            f" ({left:.0f} s until the next step)"

    def open_lid(self) -> None:
        if self.lid == "open":
            self.refuse("the lid is already open")
        why = self._locked()
        if why is not None:
            self.refuse(f"the lid is locked: {why}")
        if self.lid_stuck:
            self.refuse("the lid is stuck: its latch does not release")
        self.lid = "open"
        self.emit("lid_opened")

    def close_lid(self) -> None:
        if self.lid == "closed":
            self.refuse("the lid is already closed")
        self.lid = "closed"
        self.emit("lid_closed")

    # -- buttons and the run --------------------------------------------------------------
    def press(self, button: str) -> None:
        """A button clicked (the force sensor's ``click_force`` reached)."""
        if button not in BUTTONS:
            self.refuse(f"has no button {button!r} (it has {', '.join(BUTTONS)})")
        if button == "start":
            if self.lid == "open":
                self.refuse("will not start with the lid open")
            if self.phase != "idle":
                self.refuse(f"is already running ({self.phase})")
            self.emit("button", button=button)
            self._start()
            return
        self.emit("button", button=button)
        if self.phase in ("accelerating", "running"):
            self._brake()

    def _start(self) -> None:
        p = self.params
        self.phase = "accelerating"
        self._at_speed = None
        self._stopped = Future(self.clock)
        self.runs += 1
        tubes = [it.id for it in self.cage.items if it is not None]
        self.emit("started", tubes=tubes, run_time=p.centrifuge_run_time)
        self._timer = self.clock.call_later(p.centrifuge_accel_time, self._up_to_speed)

    def _up_to_speed(self) -> None:
        self.phase = "running"
        self._at_speed = self.clock.now()
        self.emit("at_speed")
        self._timer = self.clock.call_later(self.params.centrifuge_run_time, self._brake)

    def _brake(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        spun = 0.0 if self._at_speed is None else self.clock.now() - self._at_speed
        complete = spun >= self.params.centrifuge_run_time - 1e-9
        if complete:
            for k in self.cage.full():
                item = self.cage.items[k]
                assert item is not None
                centrifuge_item(item, self.params.centrifuge_pellet_fraction)
        self.phase = "braking"
        self.emit("braking", spun=spun, complete=complete)
        self._timer = self.clock.call_later(self.params.centrifuge_brake_time, self._standstill)

    def _standstill(self) -> None:
        self.front = int(self.rng.integers(self.cage.size))
        self.phase = "unlocking"
        self.emit("standstill", front=self.front)
        self._timer = self.clock.call_later(self.params.centrifuge_unlock_time, self._unlocked)

    def _unlocked(self) -> None:
        self.phase = "idle"
        self._timer = None
        self.emit("stopped")
        if self._stopped is not None:
            self._stopped.set_result_if_pending(None)

    def wait_stopped(self) -> Future[None]:
        """Done when the rotor stands and the lid's lock has released."""
        if self.phase == "idle" or self._stopped is None:
            fut: Future[None] = Future(self.clock)
            fut.set_result(None)
            return fut
        return self._stopped

    # -- the cage ---------------------------------------------------------------------------
    def turn_to(self, slot: int) -> Future[None]:
        """Turn the cage (the shorter way) until ``slot`` is at the front."""
        self.cage.check_index(slot)
        if self.phase != "idle":
            self.refuse(f"cannot turn the cage: {self._locked()}")
        if self.turning:
            self.refuse("the cage is already turning")
        n = self.cage.size
        steps = min((slot - self.front) % n, (self.front - slot) % n)
        fut: Future[None] = Future(self.clock)
        self.turning = True
        self.emit("turning", to=slot, steps=steps)

        def done() -> None:
            self.turning = False
            self.front = slot
            self.emit("turned", front=slot)
            fut.set_result_if_pending(None)

        self.clock.call_later(steps * self.params.centrifuge_turn_time, done)
        return fut

    def _reachable(self, verb: str, slot: int) -> None:
        self.cage.check_index(slot)
        if self.lid != "open":
            self.refuse(f"cannot {verb} slot {slot}: the lid is closed")
        if self.phase != "idle":
            self.refuse(f"cannot {verb} slot {slot}: {self._locked()}")
        if self.turning:
            self.refuse(f"cannot {verb} slot {slot}: the cage is turning")
        if slot != self.front:
            self.refuse(f"cannot {verb} slot {slot}: slot {self.front} is at the front (turn the "
                        "cage first)")

    def place(self, slot: int, item: Item) -> None:
        self._reachable("load", slot)
        self.cage.place(slot, item)
        self.emit("placed", slot=slot, item=item.id)

    def take(self, slot: int) -> Item:
        self._reachable("unload", slot)
        item = self.cage.take(slot)
        self.emit("taken", slot=slot, item=item.id)
        return item

    # -- data -----------------------------------------------------------------------------------
    @property
    def contacts(self) -> tuple[ContactSurface, ...]:
        p = self.params
        travel = p.button_click_force / p.button_stiffness
        buttons = tuple(
            ContactSurface(f"centrifuge {b} button", "button", "device", origin, (0.0, 0.0, 1.0),
                           p.button_stiffness, 0.008, click_force=p.button_click_force,
                           travel=travel, stop_stiffness=p.button_stop_stiffness)
            for b, origin in BUTTONS.items())
        seat = ContactSurface("centrifuge cage seat", "seat", "slot", (0.0, 0.0, 0.012),
                              (0.0, 0.0, 1.0), p.seat_stiffness, 0.01,
                              clearance=p.seat_clearance)
        return (seat, *buttons)

    def state(self) -> dict[str, Any]:
        return {"lid": self.lid, "phase": self.phase, "front": self.front,
                "turning": self.turning, "runs": self.runs, "cage": self.cage.state()}
