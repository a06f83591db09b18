"""The clock interface every part of the robot gets injected.

Time is a float in seconds since the clock's origin (``t = 0``); ``epoch`` is
the UNIX time of that origin, so ``epoch + now()`` is a wall-clock date for
records. Nothing in the core reads ``time.time()`` directly.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

__all__ = ["Clock", "TimerHandle"]


class TimerHandle:
    """A scheduled call; :meth:`cancel` it to stop it (periodic ones included)."""

    __slots__ = ("args", "cancelled", "fn", "index", "period", "start", "when")

    def __init__(self, when: float, fn: Callable[..., Any], args: tuple[Any, ...],
                 period: float | None = None) -> None:
        self.when = when
        self.fn = fn
        self.args = args
        self.period = period
        self.start = when
        self.index = 0  # how many times a periodic call has fired
        self.cancelled = False

    def cancel(self) -> None:
        self.cancelled = True

    def __repr__(self) -> str:
        name = getattr(self.fn, "__qualname__", repr(self.fn))
        state = " cancelled" if self.cancelled else ""
        every = f" every {self.period}s" if self.period else ""
        return f"<TimerHandle {name} at {self.when:.6f}{every}{state}>"


class Clock(ABC):
    """Now, and calls at a time, after a delay, or periodically."""

    #: UNIX time of the clock's origin
    epoch: float = 0.0
    #: time is the wall clock: work that blocks the clock's thread holds every timer up
    realtime: bool = False

    @abstractmethod
    def now(self) -> float:
        """Seconds since the clock's origin."""

    @abstractmethod
    def call_at(self, when: float, fn: Callable[..., Any], *args: Any) -> TimerHandle:
        """Call ``fn(*args)`` at time ``when`` (at once if that is past)."""

    @abstractmethod
    def call_every(self, period: float, fn: Callable[..., Any], *args: Any,
                   first: float | None = None) -> TimerHandle:
        """Call ``fn(*args)`` every ``period`` seconds from ``first`` (default: now + period).

        Calls keep to the grid ``first + k * period``: a late call does not shift
        the ones after it.
        """

    def call_later(self, delay: float, fn: Callable[..., Any], *args: Any) -> TimerHandle:
        """Call ``fn(*args)`` after ``delay`` seconds."""
        return self.call_at(self.now() + max(0.0, delay), fn, *args)

    def call_soon(self, fn: Callable[..., Any], *args: Any) -> TimerHandle:
        """Call ``fn(*args)`` as soon as possible, after what is already due now."""
        return self.call_at(self.now(), fn, *args)

    def cancel(self, handle: TimerHandle) -> None:
        handle.cancel()

    def timestamp(self, t: float | None = None) -> float:
        """UNIX time of clock time ``t`` (default: now)."""
        return self.epoch + (self.now() if t is None else t)
