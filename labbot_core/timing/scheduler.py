"""The discrete-event scheduler that runs every periodic task of the robot.

Two modes, one code path:

* **accelerated**: time jumps from one scheduled call to the next on the
  calling thread. Single-threaded and deterministic: calls due at the same
  time run in the order they were scheduled. Idle time costs nothing.
* **real time**: time is the wall clock (times ``speed``); the loop sleeps
  until the next call is due. Other threads (a CAN notifier, a pty reader, a
  network server) may schedule calls at any time; every method is thread-safe
  and a new call wakes the loop.

A call that raises stops the run and the exception propagates out of the
``run_*`` method, unless an ``on_error`` handler is given, which then decides
(the daemon turns it into an error event and a safe stop).
"""

from __future__ import annotations

import heapq
import itertools
import threading
import time
from collections.abc import Callable, Coroutine
from typing import Any, TypeVar

from labbot_core.timing.clock import Clock, TimerHandle
from labbot_core.timing.tasks import Future, Task

__all__ = ["Scheduler"]

T = TypeVar("T")
ErrorHandler = Callable[[BaseException, TimerHandle], None]


class Scheduler(Clock):
    """Clock and event loop. ``realtime=False`` is the accelerated mode."""

    def __init__(self, *, realtime: bool = False, speed: float = 1.0,
                 epoch: float | None = None, on_error: ErrorHandler | None = None) -> None:
        if speed <= 0:
            raise ValueError("speed must be positive")
        self.realtime = realtime
        self.speed = speed
        self.epoch = time.time() if epoch is None else epoch
        self.on_error = on_error
        self._heap: list[tuple[float, int, TimerHandle]] = []
        self._seq = itertools.count()
        #: guards the heap and the flags; the condition (same lock) wakes the real-time loop
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._now = 0.0
        self._wall0 = time.monotonic()
        self._stopping = False
        #: periodic calls skipped because the real-time loop ran late
        self.overruns = 0
        #: calls run so far
        self.calls = 0

    # -- the clock --------------------------------------------------------
    def now(self) -> float:
        if self.realtime:
            return (time.monotonic() - self._wall0) * self.speed
        return self._now

    def call_at(self, when: float, fn: Callable[..., Any], *args: Any) -> TimerHandle:
        handle = TimerHandle(when, fn, args)
        with self._lock:   # _push, inlined: the CAN bus and the sensors call this constantly
            heapq.heappush(self._heap, (handle.when, next(self._seq), handle))
            if self.realtime:
                self._cond.notify()
        return handle

    def call_every(self, period: float, fn: Callable[..., Any], *args: Any,
                   first: float | None = None) -> TimerHandle:
        if not period > 0:
            raise ValueError(f"period must be positive, got {period}")
        start = self.now() + period if first is None else first
        handle = TimerHandle(start, fn, args, period)
        self._push(handle)
        return handle

    def _push(self, handle: TimerHandle) -> None:
        with self._lock:
            heapq.heappush(self._heap, (handle.when, next(self._seq), handle))
            if self.realtime:
                self._cond.notify()

    # -- tasks ------------------------------------------------------------
    def future(self) -> Future[Any]:
        return Future(self)

    def spawn(self, coro: Coroutine[Any, Any, T], name: str = "") -> Task[T]:
        """Run a coroutine on this scheduler; it may ``await`` futures and :meth:`sleep`."""
        return Task(self, coro, name)

    def sleep(self, delay: float) -> Future[None]:
        fut: Future[None] = Future(self)
        handle = self.call_later(delay, fut.set_result_if_pending, None)
        fut.add_done_callback(lambda _f: handle.cancel())
        return fut

    def wait_for(self, fut: Future[T], timeout: float) -> Future[T]:
        """A future that takes ``fut``'s outcome, or :class:`TimeoutError` after ``timeout``."""
        out: Future[T] = Future(self)

        def expire() -> None:
            out.set_exception_if_pending(TimeoutError(f"timed out after {timeout:g} s"))

        handle = self.call_later(timeout, expire)

        def relay(f: Future[T]) -> None:
            handle.cancel()
            out.adopt(f)

        fut.add_done_callback(relay)
        return out

    # -- running ----------------------------------------------------------
    def stop(self) -> None:
        """Make the running loop return after the call in progress (thread-safe)."""
        with self._cond:
            self._stopping = True
            self._cond.notify()

    def pending(self) -> int:
        with self._cond:
            return sum(1 for _w, _s, h in self._heap if not h.cancelled)

    def next_due(self) -> float | None:
        with self._cond:
            while self._heap and self._heap[0][2].cancelled:
                heapq.heappop(self._heap)
            return self._heap[0][0] if self._heap else None

    def run_until(self, t_end: float) -> None:
        """Run every call due up to time ``t_end``; accelerated time ends at ``t_end``."""
        self._run(t_end, None)

    def run_for(self, duration: float) -> None:
        self.run_until(self.now() + duration)

    def run_forever(self) -> None:
        """Run until :meth:`stop`; in accelerated mode, until nothing is scheduled."""
        self._run(None, None)

    def run_until_complete(self, fut: Future[T], timeout: float | None = None) -> T:
        """Run until ``fut`` is done and return its result (or raise its exception).

        ``timeout`` is in clock seconds. Raises :class:`TimeoutError` when it
        passes, and :class:`RuntimeError` if (accelerated) nothing is left to
        run while ``fut`` is still pending.
        """
        until = None if timeout is None else self.now() + timeout
        self._run(until, fut.done)
        if not fut.done():
            if until is not None and self.now() >= until:
                raise TimeoutError(f"not done after {timeout:g} s")
            raise RuntimeError("nothing left to run and the awaited work is not done")
        return fut.result()

    def _run(self, until: float | None, stop_when: Callable[[], bool] | None) -> None:
        with self._cond:
            self._stopping = False
        if not self.realtime:
            self._run_accelerated(until, stop_when)
            return
        self._run_realtime(until, stop_when)

    def _run_realtime(self, until: float | None, stop_when: Callable[[], bool] | None) -> None:
        """Paced to the wall clock: wait for the next timer (or a new one), run it; a
        periodic timer that fell behind skips the periods it missed (counted in
        ``overruns``)."""
        heap = self._heap
        while True:
            if stop_when is not None and stop_when():
                return
            with self._cond:
                if self._stopping:
                    self._stopping = False
                    return
                while heap and heap[0][2].cancelled:
                    heapq.heappop(heap)
                now = self.now()
                due = heap[0][0] if heap else None
                if until is not None and now >= until and (due is None or due > now):
                    return
                if due is None or due > now:
                    limit = due if due is not None else until
                    if limit is None:
                        self._cond.wait()
                    else:
                        self._cond.wait(max(0.0, (limit - now) / self.speed))
                    continue
                _when, _seq, handle = heapq.heappop(heap)
                if handle.period is not None:
                    handle.index += 1
                    handle.when = handle.start + handle.index * handle.period
                    behind = int((self.now() - handle.when) // handle.period)
                    if behind > 0:
                        handle.index += behind
                        handle.when += behind * handle.period
                        self.overruns += behind
                    heapq.heappush(heap, (handle.when, next(self._seq), handle))
            self._call(handle)

    def _call(self, handle: TimerHandle) -> None:
        self.calls += 1
        try:
            handle.fn(*handle.args)
        except Exception as exc:
            if self.on_error is None:
                raise
            self.on_error(exc, handle)

    def _run_accelerated(self, until: float | None,
                         stop_when: Callable[[], bool] | None) -> None:
        """:meth:`_run` without the real-time branches (the same steps, in the same order).

        Every simulated run spends its time in this loop (millions of calls),
        so it holds its names locally and takes the plain lock, not the
        condition's Python-level wrapper of the same lock.
        """
        heap = self._heap
        lock = self._lock
        pop = heapq.heappop
        push = heapq.heappush
        seq = self._seq
        while True:
            if stop_when is not None and stop_when():
                return
            with lock:
                if self._stopping:
                    self._stopping = False
                    return
                while heap and heap[0][2].cancelled:
                    pop(heap)
                if not heap or (until is not None and heap[0][0] > until):
                    if until is not None and until > self._now:
                        self._now = until
                    return
                when, _seq, handle = pop(heap)
                if when > self._now:
                    self._now = when
                period = handle.period
                if period is not None:
                    handle.index += 1
                    handle.when = handle.start + handle.index * period
                    push(heap, (handle.when, next(seq), handle))
            self.calls += 1        # _call, inlined: one Python call less per event
            try:
                handle.fn(*handle.args)
            except Exception as exc:
                if self.on_error is None:
                    raise
                self.on_error(exc, handle)

    def start_thread(self, name: str = "labbot-scheduler") -> threading.Thread:
        """Run the loop forever on a daemon thread (real-time front ends)."""
        thread = threading.Thread(target=self.run_forever, name=name, daemon=True)
        thread.start()
        return thread
