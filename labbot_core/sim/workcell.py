"""The simulated lab's manipulation side: where the devices really are, and what touching them does.

Frames (homogeneous transforms, metres, radians), all in the arm's base frame:

* ``DEV`` a device's taught frame (``scripts/transforms/devices.trsf``): where
  it is when the platform has docked exactly at its station;
* ``E`` the docking error: the device as seen from where the platform really
  stands (from the ground truth), ``E = delta^-1`` for a platform off its
  docking pose by ``delta``;
* ``M`` the device's own displacement: people move equipment a little
  (``[sim.devices] moved_sigma``, drawn once per device and run);
* the true device frame ``D = E @ DEV @ M``.

The scripts never see ``D``; they see the camera's picture of the device's
labels (:mod:`labbot_core.sim.camera_vision`) and the force sensor's
contacts. Touching a device is decided from the true tool pose against the
true device geometry, within the clearances of the real parts:

* ``close`` on a full slot chosen by ``selectslot`` takes its item (the tool
  must be at the item's grasp pose within the gripper's tolerance; else the
  gripper closes on nothing and the line fails); ``close`` on a lid handle
  grips the lid;
* ``open`` puts the held item into the chosen free slot (at its seat), into
  the waste bin, or lets go of a lid; anywhere else the item falls, and the
  line fails;
* an ``fmove`` that ends seated at the sampler hands the held tube to it
  (the robot keeps holding it: ``holding=sampler``); pressing until the
  force control holds on a button presses it (the centrifuge's start/stop);
* a ``move`` that raises the held item from under the pipette's needle onto
  it (within the needle's clearance of the item's axis, else the needle meets
  the rim) holds it there at that depth, and the pipette aspirates from it or,
  with liquid in its syringe, dispenses into it; a ``move`` that brings a
  held tube in front of the scanner's window holds it there while the
  scanner reads, the tube moved a little along the window between attempts;
  the next motion away takes the item back;
* a ``circle`` about the centrifuge's lid hinge while gripping its handle
  swings the lid open or shut; a move while gripping the fridge's sliding
  lid handle slides it;
* ``mobile forward`` onto the charger's contacts docks, off them undocks;
* ``selectslot centrifuge`` turns the chosen cage slot to the front (the
  line waits for it).

Every grasp, placing and needle raise records the tool's lateral error
from the slot's, seat's or needle's axis (``tool_errors``): the arm's
positioning error left after the visual compensation.

Devices refuse what the real ones would (a second tube in a full slot, the
centrifuge's lid while it runs, ...): the refusal is the script line's error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from labbot_core.boundedlog import BoundedLog
from labbot_core.errors import LabBotError
from labbot_core.events import EventBus
from labbot_core.hw.arm import Transform
from labbot_core.hw.force import ForceCondition, Wrench
from labbot_core.lab import Inventory, InventorySlots
from labbot_core.lab.items import Item
from labbot_core.platform.ops import MotionPlatformOps
from labbot_core.script.operations import CenteringSettings, SeamOperations, VisionOps
from labbot_core.script.transforms import load_transforms
from labbot_core.sim.devices import Devices
from labbot_core.sim.devices.base import ContactSurface
from labbot_core.sim.devices.scanner import Scanner
from labbot_core.sim.force import Contact, SimForceSensor
from labbot_core.sim.gripper import SimGripper
from labbot_core.sim.pa10_arm import SimPa10Arm
from labbot_core.timing import Scheduler

__all__ = ["Workcell", "WorkcellError", "WorkcellOperations"]

#: device kind -> its taught transform's name in devices.trsf
DEVICE_TRANSFORM = {"sampler": "SAMPLER", "pipette": "PIPETTE", "centrifuge": "CENTRIFUGE",
                    "cedex": "CEDEX", "fridge": "FRIDGE", "scanner": "SCANNER",
                    "storage": "STORAGE", "waste": "WASTE", "charger": "CHARGER"}
#: grasp pose of an item kind, relative to its slot (tools.trsf)
GRASP = {"nunc": "NUNC_GRASP", "barcode": "NUNC_GRASP", "cedex": "CEDEX_GRASP"}


class WorkcellError(LabBotError):
    """The arm's action had no effect the script expected (nothing gripped, an item fell)."""


@dataclass
class _Grip:
    what: str                  # "item" or "handle"
    device: str = ""
    handle: str = ""           # "centrifuge lid", "fridge lid"
    start: Transform | None = None


class Workcell:
    """The devices placed in the simulated lab, and the rules of touching them."""

    def __init__(self, clock: Scheduler, devices: Devices, inventory: Inventory,
                 slots: InventorySlots, platform: MotionPlatformOps, arm: SimPa10Arm,
                 force: SimForceSensor, scripts: Path, rng: np.random.Generator,
                 moved_sigma: float = 0.002, moved_heading_sigma: float = math.radians(0.3),
                 grasp_tolerance: float = 0.0025, needle_clearance: float = 0.002,
                 scan_tolerance: float = 0.005, events: EventBus | None = None) -> None:
        self.clock = clock
        self.devices = devices
        self.inventory = inventory
        self.slots = slots
        self.platform = platform
        self.arm = arm
        self.force = force
        self.events = events
        self.grasp_tolerance = grasp_tolerance
        self.needle_clearance = needle_clearance
        self.scan_tolerance = scan_tolerance
        named, _problems = load_transforms(Path(scripts))
        self.taught = {n: t.value for n, t in named.items()}
        self.moved = {kind: Transform.from_coords(
            float(rng.normal(0, moved_sigma)), float(rng.normal(0, moved_sigma)), 0.0, 0.0, 0.0,
            float(rng.normal(0, moved_heading_sigma))) for kind in DEVICE_TRANSFORM}
        self.held: Item | None = None
        self.grip: _Grip | None = None
        self.lent: tuple[str, Item] | None = None  # a device holding the held item
        self.selected: dict[str, tuple[str, int]] = {}  # device -> (kind, slot)
        self.last_barcode: str | None = None
        #: (device, distance of the tool from the target) of every grasp, for the bench
        self.tool_errors: BoundedLog[tuple[str, float]] = BoundedLog(10_000)
        slots.on_select = self._on_select
        self._pending_samples: list[Item] = []

    # -- geometry -------------------------------------------------------------
    def device_frame(self, kind: str) -> Transform:
        """Where device ``kind`` truly is, in the arm's base frame (docked at its station)."""
        return self.platform.docking_error @ self.taught[DEVICE_TRANSFORM[kind]] @ \
            self.moved[kind]

    @property
    def docked(self) -> str | None:
        return self.platform.at

    def _slot_frame(self, device: str, kind: str, slot: int) -> Transform:
        rack = self.inventory.rack(device, kind if len(self.inventory.kinds(device)) > 1
                                   else None)
        return self.device_frame(device) @ rack.offset(slot)

    def _near(self, target: Transform, tol: float | None = None) -> tuple[bool, float]:
        d = float(np.linalg.norm(self.arm.pose().position - target.position))
        return d <= (self.grasp_tolerance if tol is None else tol), d

    def _lateral(self, target: Transform) -> float:
        """The tool's distance from ``target``'s z axis (its error across a slot or needle)."""
        local = (target.inverse() @ self.arm.pose()).position
        return float(np.hypot(local[0], local[1]))

    def update_contacts(self) -> None:
        """The force sensor's contacts at the docked device (and its selected slot)."""
        kind = self.docked
        contacts: list[Contact] = []
        if kind is not None and kind in DEVICE_TRANSFORM:
            dev = self.devices.device(kind)
            frame = self.device_frame(kind)
            sel = self.selected.get(kind)
            for s in dev.contacts:
                if s.frame == "slot":
                    if sel is None:
                        continue
                    f = self._slot_frame(kind, sel[0], sel[1])
                else:
                    f = frame
                contacts.append(_contact(s, f))
        self.force.contacts = contacts

    # -- hooks ------------------------------------------------------------------
    def _on_select(self, device: str, flags: str, kind: str, slot: int) -> None:
        self.selected[device] = (kind, slot)
        self.update_contacts()

    async def slot_chosen(self, device: str) -> None:
        """After ``selectslot``: the centrifuge turns the chosen cage slot to the front."""
        sel = self.selected.get(device)
        if device == "centrifuge" and sel is not None:
            await self.devices.centrifuge.turn_to(sel[1])

    def after_docking(self) -> None:
        self.selected.clear()
        self.update_contacts()

    def after_forward(self, distance: float) -> None:
        charger = self.devices.charger
        if self.docked == "charger" and distance > 0 and not charger.docked:
            charger.dock()
        elif distance < 0 and charger.docked:
            charger.undock()
        self.update_contacts()

    def close(self, gripping: bool) -> bool:
        """The gripper has closed: on what?"""
        kind = self.docked
        if kind is None:
            raise WorkcellError("the gripper closed between stations")
        handle = self._handle_at(kind)
        if handle is not None:
            self.grip = _Grip("handle", kind, handle, self.arm.pose())
            return True
        if self.held is not None:
            return True  # already holding (re-grip)
        sel = self.selected.get(kind)
        if sel is None:
            raise WorkcellError(f"the gripper closed on nothing at the {kind} (no slot chosen)")
        item_kind, slot = sel
        grasp = self._slot_frame(kind, item_kind, slot) @ self.taught[GRASP[item_kind]]
        ok, off = self._near(grasp)
        self.tool_errors.append((kind, self._lateral(grasp)))
        if not ok:
            raise WorkcellError(f"the gripper closed on nothing: {off * 1e3:.1f} mm off the "
                                f"{item_kind} in {kind} slot {slot}")
        dev = self.devices.device(kind)
        if kind == "storage":
            self.held = self.devices.storage.take(item_kind, slot)
        else:
            self.held = dev.take(slot)  # type: ignore[attr-defined]
        self.grip = _Grip("item", kind)
        self._publish("grasped", device=kind, slot=slot, item=self.held.id)
        return True

    def open(self) -> None:
        """The gripper has opened: what did it let go of, and where?"""
        grip, self.grip = self.grip, None
        kind = self.docked
        if grip is not None and grip.what == "handle":
            self._let_go_of_handle(grip)
            return
        if self.held is None:
            return
        if self.lent is not None:
            raise WorkcellError(f"the gripper let go of the {self.held.kind} while the "
                                f"{self.lent[0]} holds it")
        item = self.held
        if kind == "waste":
            self.devices.waste.drop(item)
            self.held = None
            self._publish("dropped", device="waste", item=item.id)
            return
        sel = self.selected.get(kind) if kind else None
        if kind is None or sel is None:
            self.held = None
            raise WorkcellError(f"the {item.kind} fell: let go of at no slot")
        item_kind, slot = sel
        seat = self._slot_frame(kind, item_kind, slot) @ self.taught["SEAT"]
        ok, off = self._near(seat, self.grasp_tolerance + 0.01)  # seated: within its travel
        self.tool_errors.append((kind, self._lateral(seat)))
        if not ok:
            self.held = None
            raise WorkcellError(f"the {item.kind} fell: let go of {off * 1e3:.1f} mm off "
                                f"{kind} slot {slot}")
        if kind == "storage":
            self.devices.storage.place(item_kind, slot, item)
        else:
            self.devices.device(kind).place(slot, item)  # type: ignore[attr-defined]
        self.held = None
        if kind == "fridge":
            self._pending_samples.append(item)
        self._publish("placed", device=kind, slot=slot, item=item.id)

    async def seated(self, wrench: Wrench) -> None:
        """An fmove ended on its force condition: seated in a holder, or a button pressed."""
        kind = self.docked
        if kind is None:
            return
        frame = self.device_frame(kind)
        button = self._button_at(kind, frame)
        if button is not None:
            self.devices.centrifuge.press(button)
            self._publish("pressed", device=kind, button=button)
            return
        if self.held is None or kind != "sampler" or self.lent is not None:
            return
        self.devices.sampler.hold(self.held)
        self._lend(kind, self.held)

    def _lend(self, kind: str, item: Item) -> None:
        self.lent = (kind, item)
        self._publish("lent", device=kind, item=item.id)

    async def arrived(self, start: Transform, speed: float) -> None:
        """A move from ``start`` ended: a held item raised onto the pipette's needle from
        below it, or brought in front of the scanner."""
        kind = self.docked
        if self.held is None or self.lent is not None or kind not in ("pipette", "scanner"):
            return
        frame = self.device_frame(kind)
        local = (frame.inverse() @ self.arm.pose()).position
        item = self.held
        if kind == "pipette":
            if local[2] <= 0.0 or (frame.inverse() @ start).position[2] > 0.0:
                return  # not raised from under the needle's tip onto it
            radius = item.inner_diameter / 2.0 - self.needle_clearance
            off = float(np.hypot(local[0], local[1]))
            self.tool_errors.append((kind, off))
            if off > radius:
                raise WorkcellError(f"the pipette's needle met the rim of {item.describe()}: "
                                    f"{off * 1e3:.1f} mm off its axis (at most "
                                    f"{radius * 1e3:.1f} mm)")
            self.devices.pipette.hold(item, float(local[2]))
            self._lend(kind, item)
            await self._pipette(item)
            return
        window = self.taught.get("SCAN_POSE", Transform.identity())
        ok, off = self._near(frame @ window, self.scan_tolerance)
        if not ok:
            return
        scanner = self.devices.scanner
        scanner.hold(item)
        self._lend(kind, item)
        self.last_barcode = await self._scan(scanner, frame @ window, speed)

    async def _scan(self, scanner: Scanner, window: Transform, speed: float,
                    attempts: int = 10) -> str:
        """Read attempts, the tube moved a little (along the window) between them."""
        async def shift(attempt: int) -> None:
            await self.arm.move(window @ Transform.from_coords(scanner.shift(attempt), 0.0,
                                                               0.0), speed)

        return await scanner.read(attempts, between=shift)

    def moved_away(self) -> None:
        """A motion away from a device that holds the held item: take it back."""
        if self.lent is None:
            return
        kind, item = self.lent
        dev = self.devices.device(kind)
        back = dev.release()  # type: ignore[attr-defined]
        if back is not item:
            raise WorkcellError(f"the {kind} gave back another item")
        self.lent = None
        self._publish("taken_back", device=kind, item=item.id)

    def swung(self) -> None:
        """A circle ended: a swing of the centrifuge's lid if its handle is gripped."""
        if self.grip is None or self.grip.handle != "centrifuge lid":
            return
        c = self.devices.centrifuge
        start = self.grip.start
        end = self.arm.pose()
        lower = start is not None and end.position[2] < start.position[2]
        if lower:
            c.close_lid()
        else:
            c.open_lid()
        self.grip.start = end

    # -- devices' details -------------------------------------------------------
    def _handle_at(self, kind: str) -> str | None:
        if kind == "centrifuge":
            names = ("LID_HANDLE", "LID_HANDLE_CLOSED")
            label = "centrifuge lid"
        elif kind == "fridge":
            names = ("FRIDGE_LID_CLOSED", "FRIDGE_LID_OPEN")
            label = "fridge lid"
        else:
            return None
        frame = self.device_frame(kind)
        for n in names:
            t = self.taught.get(n)
            if t is not None and self._near(frame @ t, 0.01)[0]:
                return label
        return None

    def _let_go_of_handle(self, grip: _Grip) -> None:
        if grip.handle == "fridge lid" and grip.start is not None:
            moved = float(np.linalg.norm(self.arm.pose().position - grip.start.position))
            fridge = self.devices.fridge
            if moved > 0.05:
                if fridge.lid == "closed":
                    fridge.open_lid()
                else:
                    fridge.close_lid()

    def _button_at(self, kind: str, frame: Transform) -> str | None:
        if kind != "centrifuge":
            return None
        tip = self.arm.pose().position
        for s in self.devices.centrifuge.contacts:
            if s.what != "button":
                continue
            origin = (frame @ Transform.from_coords(*s.origin)).position
            if float(np.linalg.norm((tip - origin)[:2])) <= s.radius:
                return s.name.split()[1]  # "centrifuge start button" -> "start"
        return None

    async def _pipette(self, item: Item) -> None:
        pip = self.devices.pipette
        if pip.syringe_volume > 0.0:
            await pip.dispense()
        else:
            ml = 1.5 if item.centrifuged else 1.0
            await pip.aspirate(ml)

    def take_samples(self) -> list[Item]:
        """Barcode tubes stored since the last call (each is one sample of the run)."""
        out, self._pending_samples = self._pending_samples, []
        return out

    def _publish(self, what: str, **payload: object) -> None:
        if self.events is not None:
            self.events.publish("workcell", what=what, **payload)


def _contact(s: ContactSurface, frame: Transform) -> Contact:
    origin = (frame @ Transform.from_coords(*s.origin)).position
    normal = frame.rotation @ np.asarray(s.normal, float)
    return Contact(s.name, tuple(float(v) for v in origin), tuple(float(v) for v in normal),
                   s.stiffness, s.radius)


class WorkcellOperations(SeamOperations):
    """The script operations with the workcell's rules of touching devices."""

    def __init__(self, arm: SimPa10Arm, gripper: SimGripper, force: SimForceSensor,
                 platform: MotionPlatformOps, vision: VisionOps, slots: InventorySlots,
                 centering: CenteringSettings, workcell: Workcell) -> None:
        super().__init__(arm, gripper, force, platform, vision, slots, centering)
        self.workcell = workcell

    async def mobile_move(self, device: str) -> None:
        await super().mobile_move(device)
        self.workcell.after_docking()

    async def mobile_forward(self, distance: float) -> None:
        await super().mobile_forward(distance)
        self.workcell.after_forward(distance)

    async def open(self) -> None:
        await super().open()
        self.workcell.open()

    async def close(self) -> bool:
        gripping = await super().close()
        return self.workcell.close(gripping)

    async def move(self, target: Transform, speed: float) -> None:
        self.workcell.moved_away()
        start = self.arm.pose()
        await super().move(target, speed)
        await self.workcell.arrived(start, speed)

    async def movej(self, target: Transform, speed: float) -> None:
        self.workcell.moved_away()
        await super().movej(target, speed)

    async def arm_retreat(self, target: Transform, speed: float) -> None:
        self.workcell.moved_away()
        await super().arm_retreat(target, speed)

    async def select_slot(self, device: str, flags: str) -> Transform:
        offset = await super().select_slot(device, flags)
        await self.workcell.slot_chosen(device)
        return offset

    async def circle(self, centre: Transform, sweep: Transform, end: Transform,
                     speed: float) -> None:
        await super().circle(centre, sweep, end, speed)
        self.workcell.swung()

    async def fmove(self, target: Transform, speed: float, ctrl: Sequence[ForceCondition],
                    abort: Sequence[ForceCondition]) -> Wrench:
        w = await super().fmove(target, speed, ctrl, abort)
        if ctrl:
            await self.workcell.seated(w)
        return w
