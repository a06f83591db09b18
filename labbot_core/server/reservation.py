"""The reservation: one controlling client at a time.

A client that controls the robot (calls a function, the sequence, resumes a
script) holds the reservation, taken when free by its first such request or
by ``reserve``. It is held by the client's *name*, so a process control
system that reconnects after a network fault keeps it (and can retry its
request ids); it ends with ``release`` or when its holder has sent nothing
for ``timeout`` seconds (every line a connection of the holder sends renews
it, ``ping`` included). The time is the server's monotonic network clock,
not the robot's: the timeout is about a peer going silent.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["Reservation"]


class Reservation:
    """Who controls the robot, until when (see the module docstring)."""

    def __init__(self, timeout: float, now: Callable[[], float]) -> None:
        self.timeout = timeout
        self._now = now
        self._holder: str | None = None
        self._last = 0.0
        self._since = 0.0

    @property
    def holder(self) -> str | None:
        """The holder now (an expired reservation is free)."""
        if self._holder is not None and self._now() - self._last > self.timeout:
            self._holder = None
        return self._holder

    def touch(self, name: str) -> None:
        """``name`` was heard from: if it holds the reservation, it is renewed."""
        if self.holder == name:
            self._last = self._now()

    def acquire(self, name: str) -> bool:
        """Take the reservation for ``name`` if free (or renew it); False if another holds it."""
        holder = self.holder
        if holder is not None and holder != name:
            return False
        if holder is None:
            self._since = self._now()
        self._holder = name
        self._last = self._now()
        return True

    def release(self, name: str) -> bool:
        """``name`` gives the reservation back; False if it did not hold it."""
        if self.holder != name:
            return False
        self._holder = None
        return True

    def clear(self) -> None:
        """Free the reservation whoever holds it (the daemon's owner, or a test)."""
        self._holder = None

    def info(self) -> dict[str, Any] | None:
        """``{holder, expires_in, held_for}`` (seconds), or None when free."""
        holder = self.holder
        if holder is None:
            return None
        now = self._now()
        return {"holder": holder, "expires_in": round(self.timeout - (now - self._last), 3),
                "held_for": round(now - self._since, 3)}
