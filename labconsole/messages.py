"""The typed messages the console's worker threads post to its screen.

Workers (the event feed, the calls to the robot) never touch a widget: they
post one of these, and the app applies it on its own thread. Telemetry-like
messages (:class:`PoseChanged`, :class:`StatusRead`, ...) replace an older
one of their kind still waiting in the queue (Toolong's habit), so a 50 Hz
pose stream, or a slow screen, never builds a backlog.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from textual.message import Message

from labbot_core.planning.labmap import LabMap

__all__ = [
    "ActionResult",
    "FeedEnded",
    "FunctionsRead",
    "MapRead",
    "PoseChanged",
    "RobotEvents",
    "SamplesRead",
    "ScriptRead",
    "StatusRead",
]


@dataclass(eq=False)
class _Replaceable(Message):
    """A message that a newer one of the same class supersedes while both wait."""

    def can_replace(self, message: Message) -> bool:
        return type(message) is type(self)


@dataclass(eq=False)
class PoseChanged(_Replaceable):
    """The newest EKF pose (the ``pose`` event's payload) and the events' clock time."""

    pose: dict[str, Any]
    t: float


@dataclass(eq=False)
class StatusRead(_Replaceable):
    """``client.status()``: pose, localization, motion, script, attributes, job."""

    status: dict[str, Any]


@dataclass(eq=False)
class FunctionsRead(_Replaceable):
    """``client.functions()``: each function, whether allowed now, and why not."""

    functions: list[dict[str, Any]]


@dataclass(eq=False)
class SamplesRead(_Replaceable):
    """``client.samples()``: the sample records, oldest first."""

    samples: list[dict[str, Any]]


@dataclass(eq=False)
class RobotEvents(Message):
    """Events other than the pose, in order (never dropped)."""

    events: list[dict[str, Any]] = field(default_factory=list)


@dataclass(eq=False)
class MapRead(Message):
    """The lab map, parsed from ``client.map_text()``."""

    lab_map: LabMap


@dataclass(eq=False)
class ScriptRead(Message):
    """The source of script ``name`` (``client.script_source``), or why it could not be read."""

    name: str
    text: str
    error: str = ""


@dataclass(eq=False)
class ActionResult(Message):
    """How an operator action ended: ``ok``, or the robot's refusal with its unmet attributes."""

    action: str
    ok: bool
    message: str = ""
    unmet: list[dict[str, Any]] = field(default_factory=list)
    result: dict[str, Any] | None = None
    #: what the action was about, for the app to apply once the robot took it
    subject: tuple[Any, ...] = ()


@dataclass(eq=False)
class FeedEnded(Message):
    """The event stream ended (the robot went away); ``reason`` says why."""

    reason: str
