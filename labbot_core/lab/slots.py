"""``selectslot`` backed by the robot's inventory: the script's ``SlotOps``.

:class:`InventorySlots` answers ``selectslot DEVICE free|full TRSF`` with the
displacement of the chosen slot in the device frame (from the rack's layout,
:class:`~labbot_core.lab.racks.Rack`), and books the choice in the
:class:`~labbot_core.lab.inventory.Inventory`: when the function ends,
:meth:`Inventory.complete` changes exactly that slot.

A device with racks of several kinds (the storage: Nunc tubes, CEDEX cups,
barcode tubes) needs to know which: the running function names it (the
inventory's ``begin(function)``); with no function booked, the storage's
first rack (empty Nunc tubes) is meant. A listener (``on_select``) hears
every choice: the workcell turns the centrifuge's cage to the chosen slot.
"""

from __future__ import annotations

from collections.abc import Callable

from labbot_core.boundedlog import BoundedLog
from labbot_core.hw.arm import Transform
from labbot_core.lab.inventory import RESOURCES, Inventory
from labbot_core.timing import Clock

__all__ = ["InventorySlots", "SlotChoice"]

#: (clock time, device, flags, kind, slot index)
SlotChoice = tuple[float, str, str, str, int]


class InventorySlots:
    """Implements :class:`~labbot_core.script.operations.SlotOps` on an :class:`Inventory`."""

    def __init__(self, inventory: Inventory, clock: Clock,
                 on_select: Callable[[str, str, str, int], None] | None = None) -> None:
        self.inventory = inventory
        self.clock = clock
        self.on_select = on_select
        #: every choice made
        self.record: BoundedLog[SlotChoice] = BoundedLog(10_000)

    def kind_for(self, device: str, flags: str) -> str | None:
        """The kind of rack ``selectslot device flags`` means now (None: the device's only)."""
        inv = self.inventory
        kinds = inv.kinds(device)
        if len(kinds) <= 1:
            return None
        if inv.function is not None:
            for res in inv.needs(inv.function):
                r = RESOURCES[res]
                if r.device == device and r.state == flags:
                    return r.kind
        return kinds[0]

    def choose(self, device: str, flags: str) -> tuple[str, int, Transform]:
        """(kind, slot index, displacement) of the slot ``selectslot`` chooses."""
        kind = self.kind_for(device, flags)
        k = self.inventory.select_slot(device, flags, kind)
        rack = self.inventory.rack(device, kind)
        self.record.append((self.clock.now(), device, flags, rack.kind, k))
        if self.on_select is not None:
            self.on_select(device, flags, rack.kind, k)
        return rack.kind, k, rack.offset(k)

    async def select_slot(self, device: str, flags: str) -> Transform:
        return self.choose(device, flags)[2]
