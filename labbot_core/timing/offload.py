"""Work that would hold the real-time loop up, done on a worker thread instead.

In real time one thread runs every timer (the drives' 10 ms cycle among them),
so a long step on it (a camera frame, an arm's path worked out joint by joint)
stops them all. :meth:`Offload.run` does such a step on a worker thread of its
own and resolves its future on the clock's thread. On an accelerated clock it
runs at once, inline: simulated time does not pass meanwhile, and the run stays
single-threaded and deterministic.

The step must only read what the clock's thread leaves alone until the future
resolves (its owner's state is taken before, or is not changed meanwhile).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

from labbot_core.timing.clock import Clock
from labbot_core.timing.tasks import Future

__all__ = ["Offload"]

T = TypeVar("T")


class Offload:
    """One worker thread (started on first use) for one device's long steps."""

    def __init__(self, clock: Clock, name: str) -> None:
        self.clock = clock
        self.name = name
        self._worker: ThreadPoolExecutor | None = None

    def run(self, step: Callable[[], T]) -> Future[T]:
        """``step()``'s result or exception, as a future on the clock's thread."""
        fut: Future[T] = Future(self.clock)
        if not self.clock.realtime:
            try:
                fut.set_result(step())
            except Exception as exc:  # the caller's to handle, as from the thread
                fut.set_exception(exc)
            return fut
        if self._worker is None:
            self._worker = ThreadPoolExecutor(1, thread_name_prefix=f"labbot-{self.name}")

        def work() -> None:
            try:
                value = step()
            except Exception as exc:  # handed to the clock's thread, and so to the caller
                self.clock.call_soon(fut.set_exception_if_pending, exc)
            else:
                self.clock.call_soon(fut.set_result_if_pending, value)

        self._worker.submit(work)
        return fut

    def close(self) -> None:
        """Wait for a step under way, then stop the thread."""
        if self._worker is not None:
            self._worker.shutdown(wait=True)
            self._worker = None
