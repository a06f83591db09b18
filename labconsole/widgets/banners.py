"""The lines across the top: the status bar, the obstacle alert, unknown attributes.

The obstacle alert is what an operator cannot miss: a full-width block in
reverse video and heavy border with ``!!`` marks, saying where the stop is
(the ``X`` on the map), whether the protective field is still occupied, and
only once it is clear, which key resumes.
"""

from __future__ import annotations

from typing import Any

from rich.text import Text
from textual.widgets import Static

from labconsole.state import ConsoleState, ObstacleAlert

__all__ = ["ObstacleBanner", "StatusBar", "UnknownBanner", "alert_text", "status_text"]


def alert_text(alert: ObstacleAlert) -> Text:
    t = Text()
    t.append("!! OBSTACLE STOP !!", "bold")
    t.append(f" at {alert.where} (X on the map): {alert.reason}\n")
    if alert.resume == "auto":
        t.append("The robot resumes by itself once the field has stayed clear.")
    elif alert.field_clear:
        t.append("Field CLEAR. ", "bold")
        t.append("Press ")
        t.append(" a ", "bold reverse")
        t.append(" to acknowledge and resume the motion.")
    else:
        t.append("Field OCCUPIED. ", "bold")
        t.append("The robot waits; resumption is offered once the field is clear.")
    return t


class ObstacleBanner(Static):
    """Shown while an obstacle stop waits; hidden otherwise."""

    DEFAULT_CSS = """
    ObstacleBanner {
        display: none; height: auto; width: 1fr;
        background: $error; color: $text; text-style: bold reverse;
        border: heavy $error; padding: 0 1;
    }
    ObstacleBanner.-active { display: block; }
    """

    def show(self, alert: ObstacleAlert | None) -> None:
        if alert is None:
            self.remove_class("-active")
            return
        self.update(alert_text(alert))
        self.add_class("-active")


class UnknownBanner(Static):
    """A line naming the unknown attributes until the operator states them."""

    DEFAULT_CSS = """
    UnknownBanner {
        display: none; height: 1; width: 1fr;
        background: $warning; color: $text; text-style: bold reverse;
    }
    UnknownBanner.-active { display: block; }
    """

    def show(self, unknown: list[str]) -> None:
        if not unknown:
            self.remove_class("-active")
            return
        self.update(Text.assemble("?? unknown: ", ", ".join(unknown),
                                  " · press u to state the physical state"))
        self.add_class("-active")


def _job_text(job: dict[str, Any] | None) -> str:
    if not job:
        return "no job"
    name = job.get("name") or job.get("kind") or job.get("id", "")
    text = f"{name} {job.get('state', '')}"
    steps = job.get("steps") or 1
    if steps > 1:
        text += f" {job.get('step', 0)}/{steps}"
        if job.get("current"):
            text += f" {job['current']}"
    return text


def status_text(s: ConsoleState, robot: str) -> Text:
    """One line: robot, job, motion, script, localization; words, not colours."""
    t = Text(no_wrap=True, overflow="ellipsis")
    t.append(f" {robot} ", "bold reverse")
    if s.halted:
        t.append(f" HALTED: {s.halted}", "bold reverse")
        return t
    t.append(" JOB ", "bold")
    t.append(_job_text(s.job))
    t.append(" │ MOVE ", "bold")
    motion = s.motion
    if s.move_target and motion == "moving":
        motion += f"→{s.move_target}"
    t.append(motion, "bold reverse" if s.alert else "")
    t.append(" │ SCRIPT ", "bold")
    sp = s.script
    where = f" {sp.script}:{sp.line}" if sp.script and sp.line else ""
    t.append(f"{sp.state}{where}", "bold reverse" if sp.state in ("failed", "aborted") else "")
    t.append(" │ LOC ", "bold")
    t.append(s.localization, "" if s.localization == "ok" else "bold reverse")
    return t


class StatusBar(Static):
    """The first line of the screen."""

    DEFAULT_CSS = """
    StatusBar { height: 1; width: 1fr; background: $panel; }
    """

    def show(self, state: ConsoleState, robot: str) -> None:
        self.update(status_text(state, robot), layout=False)
