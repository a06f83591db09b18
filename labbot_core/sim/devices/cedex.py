"""The CEDEX cell counter: a rotary disk of cup slots; counts cells by trypan blue.

The paper's CEDEX (V.C): "a small tube has to be inserted or picked out of a
rotary disk with very low clearance". A cup with a sample placed in the
disk (``PlaceCedexCedex``) is counted: after ``cedex_measure_time`` the
CEDEX has aspirated ``cedex_sample_volume`` ml of it and reports the viable
cell density, the total density and the viability, from the culture's state
when the broth left the bioreactor, with the counting noise of
:meth:`~labbot_core.sim.culture.Culture.cedex_reading`. The cup stays in the
disk until the next run throws it away (``PickCedexCedex``). While it
counts, the disk turns: nothing can be placed or taken.

Physical interface: ``place(slot, cup)``, ``take(slot) -> cup``,
``wait_idle() -> Future``, ``results`` (every :class:`CedexResult`).

Refusals: anything but a CEDEX cup, a full slot (a second cup), an empty slot,
a cup with less than the sample volume (it cannot aspirate it), taking or
placing while the disk turns for a count.

Contacts: each disk slot's seat (slot frame), with the disk's very low
``cedex_clearance``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from labbot_core.boundedlog import BoundedLog
from labbot_core.events import EventBus
from labbot_core.lab.items import CedexCup, Item
from labbot_core.sim.culture import CedexReading, Culture
from labbot_core.sim.devices.base import ContactSurface, SimDevice, SlotHolder
from labbot_core.sim.devices.params import DeviceParams
from labbot_core.timing import Future, Scheduler, TimerHandle

__all__ = ["Cedex", "CedexResult", "cell_factor"]


@dataclass(frozen=True)
class CedexResult:
    """One count: when, which cup in which slot, the broth's sampling time, the reading."""

    t: float
    slot: int
    cup: str
    sampled_at: float
    reading: CedexReading

    def to_dict(self) -> dict[str, Any]:
        r = self.reading
        return {"t": self.t, "slot": self.slot, "cup": self.cup, "sampled_at": self.sampled_at,
                "viable_density": r.viable_density, "total_density": r.total_density,
                "viability": r.viability}


def cell_factor(item: Item, pellet_fraction: float) -> float:
    """Cell concentration of ``item``'s contents relative to the broth's."""
    per = {"broth": 1.0, "supernatant": 0.0,
           "cells": 1.0 / pellet_fraction if pellet_fraction > 0 else 0.0}
    vol = item.volume
    if vol <= 0.0:
        return 0.0
    return sum(v * per[k] for k, v in item.contents.items()) / vol


class Cedex(SimDevice):
    kind = "cedex"

    def __init__(self, name: str, clock: Scheduler, params: DeviceParams, slots: int,
                 culture: Culture, rng: np.random.Generator,
                 events: EventBus | None = None) -> None:
        super().__init__(name, clock, events)
        self.params = params
        self.culture = culture
        self.rng = rng
        self.disk = SlotHolder(self, "disk", slots, ("cedex",))
        self.measuring: int | None = None
        self._timer: TimerHandle | None = None
        self._idle: Future[None] | None = None
        self.results: BoundedLog[CedexResult] = BoundedLog(10_000)

    @property
    def busy(self) -> bool:
        return self.measuring is not None

    def _turning(self, verb: str, slot: int) -> None:
        if self.measuring is not None:
            left = (self._timer.when - self.clock.now()) if self._timer else 0.0
            self.refuse(f"cannot {verb} slot {slot}: the disk turns while it counts the cup in "
                        f"slot {self.measuring} ({left:.0f} s left)")

    def place(self, slot: int, cup: Item) -> None:
        """A cup inserted into the disk; one with a sample is counted."""
        self._turning("load", slot)
        if not isinstance(cup, CedexCup):
            self.refuse(f"a {cup.label} does not fit the disk (it takes CEDEX cups)")
        need = self.params.cedex_sample_volume
        if cup.volume + 1e-9 < need:
            self.refuse(f"{cup.describe()} holds {cup.volume:.2f} ml; the CEDEX needs "
                        f"{need:.2f} ml to count a sample")
        self.disk.place(slot, cup)
        self.emit("placed", slot=slot, item=cup.id)
        self._measure(slot)

    def preload(self, slot: int, cup: CedexCup) -> None:
        """Put a cup into the disk without counting it (the lab as it is at the start)."""
        self.disk.place(slot, cup)

    def _measure(self, slot: int) -> None:
        self.measuring = slot
        cup = self.disk.items[slot]
        assert cup is not None
        self.emit("measuring", slot=slot, item=cup.id, duration=self.params.cedex_measure_time)
        self._timer = self.clock.call_later(self.params.cedex_measure_time, self._counted, slot)

    def _counted(self, slot: int) -> None:
        cup = self.disk.items[slot]
        assert isinstance(cup, CedexCup)
        p = self.params
        factor = cell_factor(cup, p.centrifuge_pellet_fraction)
        sampled_at = cup.sampled_at if cup.sampled_at is not None else self.clock.now()
        reading = self.culture.cedex_reading(sampled_at, factor, self.rng)
        take = min(p.cedex_sample_volume, cup.volume)
        scale = 1.0 - take / cup.volume
        cup.contents = {k: v * scale for k, v in cup.contents.items() if v * scale > 1e-9}
        cup.measured = True
        res = CedexResult(self.clock.now(), slot, cup.id, sampled_at, reading)
        self.results.append(res)
        self.emit("measured", **res.to_dict())
        self.measuring = None
        if self._idle is not None:
            self._idle.set_result_if_pending(None)
            self._idle = None

    def wait_idle(self) -> Future[None]:
        """Done when the cup placed last has been counted."""
        fut: Future[None] = Future(self.clock)
        if self.measuring is None:
            fut.set_result(None)
            return fut
        if self._idle is None:
            self._idle = fut
        return self._idle

    def take(self, slot: int) -> Item:
        """A cup picked out of the disk."""
        self._turning("unload", slot)
        cup = self.disk.take(slot)
        self.emit("taken", slot=slot, item=cup.id)
        return cup

    @property
    def contacts(self) -> tuple[ContactSurface, ...]:
        p = self.params
        return (ContactSurface("CEDEX disk seat", "seat", "slot", (0.0, 0.0, 0.012),
                               (0.0, 0.0, 1.0), p.seat_stiffness, 0.006,
                               clearance=p.cedex_clearance),)

    def state(self) -> dict[str, Any]:
        return {"disk": self.disk.state(), "measuring": self.measuring,
                "results": [r.to_dict() for r in self.results]}
