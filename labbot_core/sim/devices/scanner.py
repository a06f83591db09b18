"""The barcode scanner: reads the barcode of a tube held in front of it.

The paper's scanner (V.C): "a barcode-labelled tube has to be held and
possibly moved a little bit until the scanner has read the barcode".
``HoldTubeScanner`` holds the tube in front of it (``holding=scanner``);
each read attempt takes ``scanner_attempt_time`` and reads a labelled tube
with probability ``scanner_read_probability`` (the label seldom faces it
squarely); between attempts the tube is moved by :meth:`shift` (alternating
sides, growing by ``scanner_shift``); ``TakeTubeScanner`` takes it away.

Physical interface: ``hold(tube)``, ``scan() -> Future[str | None]`` (one
attempt), ``read(attempts) -> str`` (a coroutine: attempts until read),
``shift(attempt)`` (how far to move the tube before that attempt),
``release() -> tube``.

Refusals: a second tube, an attempt with nothing held or while one runs, no
read after the attempts (naming a tube without a barcode label), releasing
while it reads.

Contacts: none (the tube is held in front of the window).
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import Any

import numpy as np

from labbot_core.boundedlog import BoundedLog
from labbot_core.events import EventBus
from labbot_core.lab.items import BarcodeTube, Item
from labbot_core.sim.devices.base import SimDevice
from labbot_core.sim.devices.params import DeviceParams
from labbot_core.timing import Future, Scheduler

__all__ = ["Scanner"]


class Scanner(SimDevice):
    kind = "scanner"

    def __init__(self, name: str, clock: Scheduler, params: DeviceParams,
                 rng: np.random.Generator, events: EventBus | None = None) -> None:
        super().__init__(name, clock, events)
        self.params = params
        self.rng = rng
        self.item: Item | None = None
        self.busy = False
        self.attempts = 0
        #: every barcode read
        self.reads: BoundedLog[tuple[float, str]] = BoundedLog(10_000)

    def hold(self, tube: Item) -> None:
        if self.item is not None:
            self.refuse(f"already has {self.item.describe()} in front of it")
        self.item = tube
        self.attempts = 0
        self.emit("holding", item=tube.id)

    def release(self) -> Item:
        if self.item is None:
            self.refuse("has nothing in front of it")
        if self.busy:
            self.refuse("is still reading")
        item, self.item = self.item, None
        self.emit("released", item=item.id)
        return item

    def shift(self, attempt: int) -> float:
        """Offset (m, along the device's x) to hold the tube at for attempt ``attempt`` (0 on)."""
        step = self.params.scanner_shift
        k = (attempt + 1) // 2
        return 0.0 if attempt == 0 else (k * step if attempt % 2 else -k * step)

    def scan(self) -> Future[str | None]:
        """One read attempt of the tube in front: its barcode, or None."""
        if self.item is None:
            self.refuse("cannot read: nothing is held in front of it")
        if self.busy:
            self.refuse("is already reading")
        item = self.item
        self.busy = True
        attempt = self.attempts
        self.attempts += 1
        fut: Future[str | None] = Future(self.clock)
        hit = bool(self.rng.random() < self.params.scanner_read_probability)

        def done() -> None:
            self.busy = False
            code = item.barcode if isinstance(item, BarcodeTube) and hit else None
            if code is None:
                self.emit("no_read", item=item.id, attempt=attempt)
            else:
                self.reads.append((self.clock.now(), code))
                self.emit("read", item=item.id, attempt=attempt, barcode=code)
            fut.set_result_if_pending(code)

        self.clock.call_later(self.params.scanner_attempt_time, done)
        return fut

    async def read(self, attempts: int = 10,
                   between: Callable[[int], Awaitable[None]] | None = None) -> str:
        """Attempt up to ``attempts`` times; the barcode, or refused after the last.

        ``between(attempt)`` (optional) runs before every attempt after the first:
        the robot moving the tube a little along the window.
        """
        for attempt in range(attempts):
            if attempt and between is not None:
                await between(attempt)
            code = await self.scan()
            if code is not None:
                return code
        item = self.item
        assert item is not None
        why = "" if isinstance(item, BarcodeTube) else " (it has no barcode label)"
        self.refuse(f"read no barcode on {item.describe()} in {attempts} attempts{why}")

    def state(self) -> dict[str, Any]:
        return {"item": None if self.item is None else self.item.to_dict(),
                "busy": self.busy, "reads": [code for _t, code in self.reads]}
