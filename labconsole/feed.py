"""The console's event feed: the robot's event stream, coalesced to the screen's rate.

:class:`EventFeed` runs on a worker thread. It reads ``client.subscribe()``
and posts two kinds of message to the app (Toolong's habit):

* :class:`~labconsole.messages.PoseChanged` with the newest pose only, at
  most ``hz`` times a second: a 50 Hz pose stream becomes one small message
  per screen refresh, and an older one still queued is replaced by it;
* :class:`~labconsole.messages.RobotEvents` with every other event, in
  order, none dropped, batched with whatever else has already arrived.

A key press that makes the robot publish an event (a pause, a breakpoint)
reaches the screen without waiting for the pose's next slot: only the pose
is rate-limited.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from textual.message import Message

from labbot_core.api.client import EventStream
from labbot_core.errors import LabBotError
from labconsole.messages import FeedEnded, PoseChanged, RobotEvents

__all__ = ["EventFeed"]

#: most events taken in one batch before it is posted
_BATCH = 200


class EventFeed:
    """Reads ``stream`` until :meth:`stop`, posting messages with ``post`` (any thread)."""

    def __init__(self, stream: EventStream, post: Callable[[Message], Any], *,
                 hz: float = 15.0, clock: Callable[[], float] = time.monotonic) -> None:
        if not hz > 0:
            raise ValueError(f"hz must be positive, got {hz}")
        self.stream = stream
        self.post = post
        self.period = 1.0 / hz
        self.clock = clock
        self._stop = threading.Event()
        self._pose: dict[str, Any] | None = None
        self._pose_t = 0.0
        self._last_pose_post = -float("inf")
        #: counts of what arrived and what was posted (the benchmark reads them)
        self.received = 0
        self.poses_received = 0
        self.poses_posted = 0
        self.batches_posted = 0

    def stop(self) -> None:
        """End :meth:`run` (from any thread); the stream is closed, which wakes it."""
        self._stop.set()
        self.stream.close()

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def run(self) -> None:
        """The worker's body: read, coalesce, post, until stopped or the stream ends."""
        reason = "stopped"
        try:
            while not self._stop.is_set():
                wait = 0.25
                if self._pose is not None:
                    wait = max(0.0, self._last_pose_post + self.period - self.clock())
                ev = self.stream.get(wait)
                batch: list[dict[str, Any]] = []
                while ev is not None:
                    self._take(ev, batch)
                    if len(batch) >= _BATCH:
                        break
                    ev = self.stream.get(0)
                if batch:
                    self.batches_posted += 1
                    self.post(RobotEvents(batch))
                self._post_pose()
        except LabBotError as exc:
            reason = str(exc)
        except (OSError, ValueError) as exc:  # the transport went away under us
            reason = f"{type(exc).__name__}: {exc}"
        if not self._stop.is_set():
            self.post(FeedEnded(reason))

    def _take(self, ev: dict[str, Any], batch: list[dict[str, Any]]) -> None:
        self.received += 1
        if ev.get("kind") == "pose":
            self.poses_received += 1
            self._pose = ev.get("payload", {})
            self._pose_t = float(ev.get("t", 0.0))
        else:
            batch.append(ev)

    def _post_pose(self) -> None:
        if self._pose is None:
            return
        now = self.clock()
        if now - self._last_pose_post < self.period:
            return
        self._last_pose_post = now
        pose, self._pose = self._pose, None
        self.poses_posted += 1
        self.post(PoseChanged(pose, self._pose_t))
