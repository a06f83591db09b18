"""What the console knows of the robot, built from ``status()`` and the event stream.

:class:`ConsoleState` is plain Python (no Textual): the app feeds it status
reads and event batches and redraws the widgets whose part changed. Keeping
it apart makes every rule testable on its own: which events the log shows,
when an obstacle alert starts and when resumption may be offered, where the
script is, which attribute changed last.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["ConsoleState", "LogEntry", "ObstacleAlert", "ScriptPosition", "describe_event"]

#: how many log entries the console keeps
LOG_SIZE = 2000

UNKNOWN = "unknown"


@dataclass
class LogEntry:
    """One line of the event log: when (wall clock, HH:MM:SS), a tag, the text."""

    wall: str
    tag: str          # STOP, CLEAR, ACK, JOB, ERROR, ... (readable without colour)
    text: str
    severity: str = "info"   # info, warning, error, operator
    seq: int | None = None


@dataclass
class ObstacleAlert:
    """An obstacle stop the operator has not yet acknowledged."""

    x: float | None
    y: float | None
    reason: str
    resume: str = "acknowledge"       # or "auto": the robot resumes by itself
    field_clear: bool = False

    @property
    def where(self) -> str:
        if self.x is None or self.y is None:
            return "position unknown"
        return f"({self.x:.2f}, {self.y:.2f}) m"


@dataclass
class ScriptPosition:
    """The script the interpreter is in, its line, and how it runs."""

    script: str | None = None     # the script's name (a file's stem)
    file: str | None = None
    line: int | None = None
    text: str = ""
    function: str | None = None
    state: str = "idle"           # idle running paused done failed aborted
    reason: str = ""              # why paused (pause, step, breakpoint) or how it ended
    depth: int = 0


@dataclass
class ConsoleState:
    """The robot as the console sees it."""

    status: dict[str, Any] = field(default_factory=dict)
    pose: dict[str, Any] | None = None
    pose_t: float = 0.0
    localization: str = "unknown"
    localization_reason: str = ""
    motion: str = "idle"
    path: list[tuple[float, float]] | None = None
    move_target: str = ""
    alert: ObstacleAlert | None = None
    attributes: dict[str, str] = field(default_factory=dict)
    last_changed: set[str] = field(default_factory=set)
    running_function: str | None = None
    job: dict[str, Any] | None = None
    script: ScriptPosition = field(default_factory=ScriptPosition)
    breakpoints: set[tuple[str, int]] = field(default_factory=set)
    log: deque[LogEntry] = field(default_factory=lambda: deque(maxlen=LOG_SIZE))
    #: entries ever added to the log (the oldest fall out of ``log``)
    log_total: int = 0
    halted: str = ""
    #: clock time of the latest event applied
    last_event_t: float = -float("inf")
    wall: Callable[[], str] = field(default=lambda: time.strftime("%H:%M:%S"), repr=False)

    # -- reading ---------------------------------------------------------
    @property
    def unknown(self) -> list[str]:
        return sorted(a for a, v in self.attributes.items() if v == UNKNOWN)

    @property
    def busy(self) -> bool:
        return self.job is not None and self.job.get("state") in ("queued", "running")

    def can_acknowledge(self) -> bool:
        """Resumption is offered only for a stop waiting for the operator, field clear."""
        return (self.alert is not None and self.alert.resume != "auto"
                and self.alert.field_clear)

    # -- applying what was read -----------------------------------------
    def apply_status(self, status: Mapping[str, Any]) -> set[str]:
        """A ``status()`` read; returns the parts that changed (see :meth:`apply_events`).

        Events are the authority: a read taken before the latest event already
        applied (its clock time is older) only fills in what is still blank, so
        a slow read never brings back a stop that was just acknowledged.
        """
        changed: set[str] = set()
        self.status = dict(status)
        fresh = float(status.get("time", float("inf"))) >= self.last_event_t
        pose = status.get("pose")
        loc = status.get("localization") or {}
        if pose and self.pose is None:
            self.pose = dict(pose)
            self.pose["reflectors"] = list(loc.get("reflectors") or [])
            changed.add("pose")
        if loc.get("status") and loc["status"] != self.localization and \
                (fresh or self.localization == "unknown"):
            self.localization = str(loc["status"])
            self.localization_reason = str(loc.get("reason", ""))
            changed.add("pose")
        attrs = status.get("attributes")
        if attrs is not None and (fresh or not self.attributes) \
                and dict(attrs) != self.attributes:
            self._set_attributes(attrs)
            changed.update(("attributes", "functions"))
        job = status.get("job")
        if job is not None and (self.job is None or fresh) and job != self.job:
            self.job = dict(job)
            changed.add("status")
        script = status.get("script") or {}
        if script.get("state") and self.script.script is None:
            self.script.state = str(script["state"])
            self.script.line = _int(script.get("line"))
            self.script.file = script.get("file")
            self.script.script = _stem(script.get("file"))
            changed.add("script")
        if fresh:
            self._motion_status(status.get("motion") or {}, changed)
        return changed

    def _motion_status(self, motion: Mapping[str, Any], changed: set[str]) -> None:
        state = motion.get("state")
        if not state:
            return
        if state == "waiting_for_clearance":
            occupied = bool(motion.get("field_occupied"))
            if self.alert is None:
                where = motion.get("intrusion") or [None, None]
                self.alert = ObstacleAlert(_num(where[0]), _num(where[1]),
                                           "object in the protective field")
                self.motion = "obstacle stop"
                changed.update(("alert", "status"))
            if self.alert.field_clear == occupied:
                self.alert.field_clear = not occupied
                changed.add("alert")
            return
        if self.alert is not None:
            self.alert = None
            changed.add("alert")
        label = "idle" if state == "idle" else "moving" if state in (
            "turning", "following", "docking") else state.replace("_", " ")
        if label != self.motion:
            self.motion = label
            changed.add("status")

    def apply_pose(self, pose: Mapping[str, Any], t: float) -> None:
        self.pose = dict(pose)
        self.pose_t = t
        if pose.get("status"):
            self.localization = str(pose["status"])

    def apply_events(self, events: Iterable[Mapping[str, Any]]) -> set[str]:
        """Events in order; returns which parts changed: ``pose``, ``path``, ``alert``,
        ``attributes``, ``script``, ``breakpoints``, ``status``, ``log``, ``functions``
        (the allowed functions may differ), ``samples`` (a job ended)."""
        changed: set[str] = set()
        for ev in events:
            self._apply(ev, changed)
        return changed

    def note(self, tag: str, text: str, severity: str = "operator") -> None:
        """A line in the log for something the operator did or was told."""
        self.log.append(LogEntry(self.wall(), tag, text, severity))
        self.log_total += 1

    # -- the rules -------------------------------------------------------
    def _set_attributes(self, values: Mapping[str, str]) -> None:
        new = {str(k): str(v) for k, v in values.items()}
        diff = {k for k, v in new.items() if self.attributes.get(k) != v}
        if self.attributes and diff:
            self.last_changed = diff
        self.attributes = new

    def _log(self, ev: Mapping[str, Any], changed: set[str]) -> None:
        entry = describe_event(ev)
        if entry is not None:
            tag, text, severity = entry
            self.log.append(LogEntry(self.wall(), tag, text, severity, ev.get("seq")))
            self.log_total += 1
            changed.add("log")

    def _apply(self, ev: Mapping[str, Any], changed: set[str]) -> None:
        kind = str(ev.get("kind", ""))
        p: Mapping[str, Any] = ev.get("payload") or {}
        t = _num(ev.get("t"))
        if t is not None and t > self.last_event_t:
            self.last_event_t = t
        self._log(ev, changed)
        if kind == "localization_status":
            self.localization = str(p.get("status", self.localization))
            self.localization_reason = str(p.get("reason", ""))
            changed.add("pose")
        elif kind == "move_started":
            self.path = [(float(x), float(y)) for x, y in p.get("path", [])]
            self.move_target = str(p.get("target", ""))
            self.motion = "moving"
            changed.update(("path", "status"))
        elif kind in ("move_done", "move_failed", "move_aborted"):
            self.path = None
            self.move_target = ""
            self.motion = "idle"
            if self.alert is not None:
                self.alert = None
                changed.add("alert")
            changed.update(("path", "status"))
        elif kind == "obstacle_stop":
            self.alert = ObstacleAlert(_num(p.get("x")), _num(p.get("y")),
                                       str(p.get("reason", "obstacle")),
                                       str(p.get("resume", "acknowledge")))
            self.motion = "obstacle stop"
            changed.update(("alert", "status"))
        elif kind == "field_clear":
            if self.alert is not None:
                self.alert.field_clear = True
                changed.add("alert")
        elif kind in ("acknowledged", "motion_resumed"):
            if self.alert is not None:
                self.alert = None
                changed.add("alert")
            self.motion = "moving"
            changed.add("status")
        elif kind == "motion_stop":
            self.motion = f"stopped: {p.get('reason', '')}"
            changed.add("status")
        elif kind == "attributes":
            values = p.get("values")
            if isinstance(values, Mapping):
                self._set_attributes(values)
            self.running_function = p.get("running")
            changed.update(("attributes", "functions"))
        elif kind == "interrupted":
            changed.update(("attributes", "functions"))
        elif kind == "job":
            self._job_event(p, changed)
        elif kind == "job_progress":
            if self.job is not None and self.job.get("id") == p.get("id"):
                self.job.update(step=p.get("step"), steps=p.get("steps"),
                                current=p.get("current"))
                changed.add("status")
        elif kind.startswith("script_"):
            self._script_event(kind, p, changed)
        elif kind == "robot_halted":
            self.halted = str(p.get("reason", "the robot stopped"))
            changed.add("status")

    def _job_event(self, p: Mapping[str, Any], changed: set[str]) -> None:
        state = p.get("state")
        if self.job is None or self.job.get("id") != p.get("id"):
            self.job = {"id": p.get("id"), "kind": p.get("kind", ""), "name": p.get("name", ""),
                        "who": p.get("who", ""), "state": state, "step": 0,
                        "steps": p.get("steps", 1), "current": "", "error": ""}
        else:
            self.job.update({k: v for k, v in p.items() if k != "id"})
        changed.add("status")
        if state not in ("queued", "running"):
            changed.update(("functions", "samples"))

    def _script_event(self, kind: str, p: Mapping[str, Any], changed: set[str]) -> None:
        sp = self.script
        if kind == "script_line":
            sp.script = str(p.get("script") or _stem(p.get("file")))
            sp.file = p.get("file")
            sp.line = _int(p.get("line"))
            sp.text = str(p.get("text", ""))
            sp.depth = int(p.get("depth") or 0)
            sp.function = p.get("function")
            sp.state, sp.reason = "running", ""
        elif kind == "script_paused":
            sp.script = _stem(p.get("file")) or sp.script
            sp.file = p.get("file")
            sp.line = _int(p.get("line"))
            sp.text = str(p.get("text", ""))
            sp.state, sp.reason = "paused", str(p.get("reason", ""))
        elif kind == "script_resumed":
            sp.state, sp.reason = "running", ""
        elif kind == "script_done":
            sp.state, sp.reason = "done", ""
            sp.line = None
        elif kind == "script_error":
            sp.state = "failed"
            sp.reason = str(p.get("cause", ""))
            sp.line = _int(p.get("line"))
            sp.script = _stem(p.get("file")) or sp.script
        elif kind == "script_aborted":
            sp.state, sp.reason = "aborted", "aborted"
        else:
            return
        changed.add("script")


def _num(v: Any) -> float | None:
    try:
        return None if v is None else float(v)
    except (TypeError, ValueError):
        return None


def _int(v: Any) -> int | None:
    try:
        return None if v is None else int(v)
    except (TypeError, ValueError):
        return None


def _stem(file: Any) -> str | None:
    if not file or file == "None":
        return None
    name = str(file).replace("\\", "/").rsplit("/", 1)[-1]
    return name[:-4] if name.endswith(".seq") else name


def _fmt_where(p: Mapping[str, Any]) -> str:
    x, y = _num(p.get("x")), _num(p.get("y"))
    return f" at ({x:.2f}, {y:.2f}) m" if x is not None and y is not None else ""


def _unmet_text(unmet: Iterable[Mapping[str, Any]]) -> str:
    return ", ".join(f"{u.get('attribute')}={u.get('required')} (is {u.get('current')})"
                     for u in unmet)


def describe_event(ev: Mapping[str, Any]) -> tuple[str, str, str] | None:
    """(tag, text, severity) of an event the log shows, or None for one it leaves out.

    The log has stops, errors, acknowledgements and jobs; high-rate or
    bookkeeping kinds (pose, script lines, device chatter) are shown elsewhere.
    """
    kind = str(ev.get("kind", ""))
    p: Mapping[str, Any] = ev.get("payload") or {}
    if kind == "obstacle_stop":
        return ("STOP", f"obstacle stop{_fmt_where(p)}: {p.get('reason', '')}", "error")
    if kind == "field_clear":
        return ("CLEAR", "protective field clear", "info")
    if kind == "acknowledged":
        return ("ACK", f"obstacle stop acknowledged by {p.get('by', '?')}", "operator")
    if kind == "motion_resumed":
        return ("MOVE", f"motion resumed: {p.get('reason', '')}", "info")
    if kind == "motion_stop":
        return ("STOP", f"motion stop: {p.get('reason', '')} {p.get('detail', '')}".rstrip(),
                "warning")
    if kind == "operator_notify":
        return ("NOTE", f"{p.get('reason', '')} ({float(p.get('seconds', 0)):.0f} s)",
                "warning")
    if kind == "move_started":
        return ("MOVE", f"{p.get('kind', 'move')} {p.get('target', '')}", "info")
    if kind in ("move_failed", "move_aborted"):
        return ("STOP", f"{p.get('kind', 'move')} {p.get('target', '')}: "
                        f"{p.get('outcome', '')}: {p.get('reason', '')}", "error")
    if kind == "job":
        state = p.get("state", "")
        what = f"{p.get('kind', '')} {p.get('name', '')}".strip() or str(p.get("id", ""))
        if state == "queued":
            return ("JOB", f"{what} requested by {p.get('who', '?')} ({p.get('id', '')})",
                    "info")
        if state == "running":
            return None
        err = f": {p['error']}" if p.get("error") else ""
        sev = "info" if state == "done" else "error"
        return ("JOB", f"job {p.get('id', '')} {state}{err}", sev)
    if kind == "job_progress":
        steps = p.get("steps") or 1
        if steps <= 1:
            return None
        return ("JOB", f"step {int(p.get('step', 0)) + 1}/{steps}: {p.get('current', '')}",
                "info")
    if kind == "script_error":
        return ("ERROR", f"{_stem(p.get('file'))}:{p.get('line')}: {p.get('text', '')}: "
                         f"{p.get('cause', '')}", "error")
    if kind == "script_aborted":
        return ("ABORT", f"{p.get('name', '')} aborted at {_stem(p.get('file'))}:"
                         f"{p.get('line')}", "error")
    if kind == "script_refused":
        return ("REFUSED", f"{p.get('name', '')}: {p.get('reason', '')}", "warning")
    if kind == "state_refused":
        return ("REFUSED", f"{p.get('function', '')}: needs "
                           f"{_unmet_text(p.get('unmet', []))}", "warning")
    if kind == "script_paused":
        return ("PAUSE", f"paused ({p.get('reason', '')}) before {_stem(p.get('file'))}:"
                         f"{p.get('line')}: {p.get('text', '')}", "info")
    if kind == "script_done":
        return ("DONE", f"{p.get('name', '')} done in {float(p.get('duration', 0)):.1f} s",
                "info")
    if kind == "interrupted":
        unknown = ", ".join(p.get("unknown", []))
        return ("CRASH", f"{p.get('function', '')} was interrupted (job {p.get('job', '')}); "
                         f"unknown until confirmed: {unknown}", "error")
    if kind == "attributes":
        cause = str(p.get("cause", ""))
        if "confirmed" in cause or "failed" in cause:
            return ("ATTR", cause, "warning" if "failed" in cause else "operator")
        return None
    if kind in ("drive_lost", "drive_fault", "drive_quick_stop", "gyro_stale", "arm_halted",
                "robot_halted"):
        return ("ERROR", f"{kind.replace('_', ' ')}: {p.get('reason', '')}".rstrip(": "),
                "error")
    if kind == "drive_emcy":
        return ("ERROR", f"drive {p.get('side', '')} emergency 0x{int(p.get('code', 0)):04X}",
                "error")
    if kind == "localization_status":
        sev = "info" if p.get("status") == "ok" else "warning"
        return ("LOC", f"localization {p.get('status', '')}: {p.get('reason', '')}", sev)
    if kind == "laser_state":
        return ("LASER", f"{p.get('device', '')}: {p.get('previous', '')} -> "
                         f"{p.get('state', '')}", "info")
    if kind == "inventory" and p.get("what") in ("failed", "restocked"):
        return ("STOCK", f"inventory {p.get('what')}: {p.get('function', '')}".rstrip(": "),
                "info")
    if kind == "robot_started":
        return ("START", f"robot {p.get('name', '')} started"
                         f"{' (simulated lab)' if p.get('simulated') else ''}", "info")
    return None
