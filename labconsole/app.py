"""The operator console: a Textual app in front of one :class:`RobotClient`.

The app receives its client in the constructor (Harlequin's habit) and never
talks to the robot any other way, so ``labbot console --sim`` (an embedded
robot) and ``--connect`` (a daemon) show the same screens. Every call to
the client is blocking and runs on a worker thread; the thread posts a typed
message (:mod:`labconsole.messages`) back, and the app applies it to its
:class:`~labconsole.state.ConsoleState` and redraws what changed. The event
stream is read by an :class:`~labconsole.feed.EventFeed` on a worker thread
of its own, which coalesces the pose to the screen's rate.

The screen, top to bottom: a status line (robot, job, motion, script,
localization); the obstacle alert and the unknown-attributes line when they
apply; the live map beside the EKF pose and the attributes; tabs for the
script (source, executing line, breakpoints), the functions (allowed now or
why not), the event log and the samples (table and plot); the key bindings.
Everything is done by keyboard (see :data:`labconsole.screens.KEYS`), every
action is also in the command palette, and nothing depends on colour.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Iterable
from typing import Any, ClassVar

from rich.text import Text
from textual import work
from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Static, TabbedContent, TabPane

from labbot_core.api.client import RobotClient
from labbot_core.errors import LabBotError
from labbot_core.planning.mapfile import parse_map
from labconsole.feed import EventFeed
from labconsole.messages import (
    ActionResult,
    FeedEnded,
    FunctionsRead,
    MapRead,
    PoseChanged,
    RobotEvents,
    SamplesRead,
    ScriptRead,
    StatusRead,
)
from labconsole.screens import ConfirmStateScreen, HelpScreen
from labconsole.state import ConsoleState
from labconsole.widgets.attributes import AttributesPanel
from labconsole.widgets.banners import ObstacleBanner, StatusBar, UnknownBanner
from labconsole.widgets.eventlog import EventLog
from labconsole.widgets.functions import FunctionsTable, why_not
from labconsole.widgets.map import ELLIPSE_SCALES, LabMapView
from labconsole.widgets.pose import PosePanel
from labconsole.widgets.samples import SamplesPanel
from labconsole.widgets.script import ScriptView

__all__ = ["ConsoleApp"]

#: below this size the panels sit side by side in a compact layout
WIDE = (110, 34)


def _unmet_dicts(exc: BaseException) -> list[dict[str, Any]]:
    out = []
    for u in getattr(exc, "unmet", ()) or ():
        if dataclasses.is_dataclass(u) and not isinstance(u, type):
            out.append(dataclasses.asdict(u))
        elif isinstance(u, dict):
            out.append(dict(u))
    return out


class ConsoleApp(App[None]):
    """The console on ``client``; ``robot_name`` heads the status line."""

    TITLE = "LabBot console"

    CSS = """
    Screen { layout: vertical; }
    #top { height: 12; }
    #map { width: 1fr; min-width: 30; }
    #side { width: 45; layout: horizontal; }
    #pose { width: 19; padding: 0 1 0 0; }
    #attributes { width: 1fr; }
    #tabs { height: 1fr; }
    #tabs TabPane { padding: 0; }
    #script-title { height: 1; background: $panel; }
    #legend { display: none; }
    Screen.-wide #top { height: 24; }
    Screen.-wide #side { width: 48; layout: vertical; }
    Screen.-wide #pose { width: 1fr; height: 7; padding: 0 0 1 0; }
    Screen.-wide #attributes { height: auto; padding: 0 0 1 0; }
    Screen.-wide #legend { display: block; height: auto; }
    """

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("question_mark,f1", "help", "Help", key_display="?"),
        Binding("S", "sequence", "Sequence", key_display="S"),
        Binding("p", "pause", "Pause"),
        Binding("c", "resume", "Cont."),
        Binding("n", "step", "Step"),
        Binding("x", "abort", "Abort"),
        Binding("a", "acknowledge", "Ack"),
        Binding("u", "confirm_state", "State"),
        Binding("q", "quit", "Quit"),
        Binding("o", "toggle_outline", "Outline", show=False),
        Binding("m", "ellipse_scale", "Ellipse", show=False),
        Binding("r", "reload", "Reload", show=False),
        Binding("1", "tab('tab-functions')", "Functions", show=False),
        Binding("2", "tab('tab-script')", "Script", show=False),
        Binding("3", "tab('tab-log')", "Log", show=False),
        Binding("4", "tab('tab-samples')", "Samples", show=False),
    ]

    def __init__(self, client: RobotClient, *, robot_name: str = "labbot",
                 refresh_hz: float = 15.0, status_every: float = 2.0,
                 state: ConsoleState | None = None) -> None:
        super().__init__()
        self.client = client
        self.robot_name = robot_name
        self.refresh_hz = refresh_hz
        self.status_every = status_every
        self.state = state or ConsoleState()
        self.functions: list[dict[str, Any]] = []
        self.samples: list[dict[str, Any]] = []
        self.attribute_domains: dict[str, list[str]] = {}
        self.scripts: dict[str, str] = {}
        self.feed: EventFeed | None = None
        self._feed_ready = threading.Event()
        self._log_written = 0
        self._asked_unknown: tuple[str, ...] = ()
        self._confirming = False
        self._viewing: str | None = None    # a script the operator chose to view
        self._follow_run = False            # show the Script tab once the run starts
        self._offered: tuple[bool | None, bool | None] = (False, False)

    # -- layout -------------------------------------------------------------
    def compose(self) -> ComposeResult:
        yield StatusBar(id="status")
        yield ObstacleBanner(id="alert")
        yield UnknownBanner(id="unknown")
        with Horizontal(id="top"):
            yield LabMapView(id="map")
            with Vertical(id="side"):
                yield PosePanel(id="pose")
                yield AttributesPanel(id="attributes")
                yield Static(id="legend")
        with TabbedContent(id="tabs", initial="tab-functions"):
            with TabPane("1 Functions", id="tab-functions"):
                yield FunctionsTable(id="functions")
            with TabPane("2 Script", id="tab-script"):
                yield Static(Text("no script yet: v on a function shows its script", "dim"),
                             id="script-title")
                yield ScriptView(id="script")
            with TabPane("3 Log", id="tab-log"):
                yield EventLog(id="log")
            with TabPane("4 Samples", id="tab-samples"):
                yield SamplesPanel(id="samples")
        yield Footer()

    def on_mount(self) -> None:
        # the widgets, found once: a message may still arrive while the app shuts down
        self.w_map = self.query_one(LabMapView)
        self.w_pose = self.query_one(PosePanel)
        self.w_attributes = self.query_one(AttributesPanel)
        self.w_unknown = self.query_one(UnknownBanner)
        self.w_alert = self.query_one(ObstacleBanner)
        self.w_status = self.query_one(StatusBar)
        self.w_functions = self.query_one(FunctionsTable)
        self.w_script = self.query_one(ScriptView)
        self.w_script_title = self.query_one("#script-title", Static)
        self.w_log = self.query_one(EventLog)
        self.w_samples = self.query_one(SamplesPanel)
        self.w_tabs = self.query_one(TabbedContent)
        self.w_functions.focus()
        self._layout_for(self.size.width, self.size.height)
        self.w_status.show(self.state, self.robot_name)
        self._start()
        self.set_interval(self.status_every, self._poll)

    def on_resize(self) -> None:
        self._layout_for(self.size.width, self.size.height)

    def _layout_for(self, width: int, height: int) -> None:
        wide = width >= WIDE[0] and height >= WIDE[1]
        self.screen.set_class(wide, "-wide")
        # narrow: every key must fit on one line (the palette stays on ctrl+p)
        footer = self.query_one(Footer)
        footer.compact = not wide
        footer.show_command_palette = wide

    def on_unmount(self) -> None:
        if self.feed is not None:
            self.feed.stop()

    # -- workers: reading ---------------------------------------------------
    @work(thread=True, exclusive=True, group="feed", exit_on_error=False)
    def _start(self) -> None:
        """Subscribe first (nothing is missed), read everything once, then follow events."""
        try:
            stream = self.client.subscribe()
        except LabBotError as exc:
            self.post_message(FeedEnded(f"cannot subscribe: {exc}"))
            return
        self.feed = EventFeed(stream, self.post_message, hz=self.refresh_hz)
        self._feed_ready.set()
        self._read_all()
        self.feed.run()

    def _read_all(self) -> None:
        self._read_domains_now()    # first: a crash recovery asks for them at once
        try:
            self.post_message(MapRead(parse_map(self.client.map_text(), "<robot map>")))
        except LabBotError as exc:
            self.post_message(ActionResult("read the map", False, str(exc)))
        for read in (self._read_status_now, self._read_functions_now, self._read_samples_now):
            read()

    def _read_domains_now(self) -> bool:
        try:
            self.attribute_domains = self.client.attribute_values()
        except LabBotError as exc:
            self.post_message(ActionResult("read the attributes' values", False, str(exc)))
            return False
        return True

    @work(thread=True, exclusive=True, group="domains", exit_on_error=False)
    def _read_domains_then_confirm(self) -> None:
        if self._read_domains_now():
            self.call_from_thread(self.action_confirm_state)

    def _read_status_now(self) -> None:
        try:
            self.post_message(StatusRead(self.client.status()))
        except LabBotError as exc:
            self.post_message(ActionResult("read the status", False, str(exc)))

    def _read_functions_now(self) -> None:
        try:
            self.post_message(FunctionsRead(self.client.functions()))
        except LabBotError as exc:
            self.post_message(ActionResult("read the functions", False, str(exc)))

    def _read_samples_now(self) -> None:
        try:
            self.post_message(SamplesRead(self.client.samples()))
        except LabBotError as exc:
            self.post_message(ActionResult("read the samples", False, str(exc)))

    @work(thread=True, exclusive=True, group="status", exit_on_error=False)
    def _read_status(self) -> None:
        self._read_status_now()

    @work(thread=True, exclusive=True, group="functions", exit_on_error=False)
    def _read_functions(self) -> None:
        self._read_functions_now()

    @work(thread=True, exclusive=True, group="samples", exit_on_error=False)
    def _read_samples(self) -> None:
        self._read_samples_now()

    @work(thread=True, group="scripts", exit_on_error=False)
    def _read_script(self, name: str) -> None:
        try:
            self.post_message(ScriptRead(name, self.client.script_source(name)))
        except LabBotError as exc:
            self.post_message(ScriptRead(name, "", str(exc)))

    def _poll(self) -> None:
        self._read_status()

    # -- workers: acting ----------------------------------------------------
    @work(thread=True, group="actions", exit_on_error=False)
    def _act(self, action: str, fn: Callable[..., Any], *args: Any,
             subject: tuple[Any, ...] = ()) -> None:
        """Carry out one operator action; its outcome comes back as :class:`ActionResult`.

        Actions are not exclusive: each key press is one request, carried out
        in order by the robot (an abort must never cancel a breakpoint).
        """
        try:
            result = fn(*args)
        except LabBotError as exc:
            self.post_message(ActionResult(action, False, str(exc), _unmet_dicts(exc),
                                           subject=subject))
            return
        self.post_message(ActionResult(action, True,
                                       result=result if isinstance(result, dict) else None,
                                       subject=subject))

    # -- messages -----------------------------------------------------------
    def on_map_read(self, msg: MapRead) -> None:
        view = self.w_map
        view.set_map(msg.lab_map)
        self.query_one("#legend", Static).update(view.legend())  # once, at the start

    def on_status_read(self, msg: StatusRead) -> None:
        self._apply(self.state.apply_status(msg.status))

    def on_pose_changed(self, msg: PoseChanged) -> None:
        self.state.apply_pose(msg.pose, msg.t)
        self._apply({"pose"})

    def on_robot_events(self, msg: RobotEvents) -> None:
        self._apply(self.state.apply_events(msg.events))

    def on_functions_read(self, msg: FunctionsRead) -> None:
        self.functions = msg.functions
        self.w_functions.show(msg.functions)

    def on_samples_read(self, msg: SamplesRead) -> None:
        self.samples = msg.samples
        self.w_samples.show(msg.samples)

    def on_script_read(self, msg: ScriptRead) -> None:
        if msg.error:
            self.state.note("SCRIPT", f"cannot show {msg.name}: {msg.error}", "warning")
            self._apply({"log"})
            return
        self.scripts[msg.name] = msg.text
        if msg.name == self._shown_script():
            self._show_script()

    def on_feed_ended(self, msg: FeedEnded) -> None:
        self.state.note("LOST", f"event stream ended: {msg.reason}", "error")
        self._apply({"log"})
        self.notify(f"event stream ended: {msg.reason}", severity="error", timeout=30)

    def on_action_result(self, msg: ActionResult) -> None:
        if msg.ok and msg.subject[:1] == ("breakpoint",):
            # shown once the robot has it: the marks are the robot's breakpoints
            _, script, line, on = msg.subject
            (self.state.breakpoints.add if on else self.state.breakpoints.discard)(
                (script, line))
            self._show_script()
        if msg.ok:
            text = {"pause": "pause requested", "resume": "continue requested",
                    "step": "step requested", "abort": "abort requested",
                    "acknowledge": "obstacle stop acknowledged"}.get(msg.action, msg.action)
            if msg.result and msg.result.get("id"):
                text += f" (job {msg.result['id']})"
            self.state.note("YOU", text)
        else:
            unmet = ", ".join(f"{u.get('attribute')}={u.get('required')} "
                              f"(is {u.get('current')})" for u in msg.unmet)
            reason = f"needs {unmet}" if unmet else msg.message
            self.state.note("REFUSED", f"{msg.action}: {reason}", "error")
            if msg.action.startswith("run"):
                self._follow_run = False
            self.notify(f"{msg.action} refused: {reason}", severity="error", timeout=8)
        self._apply({"log"})
        self._read_status()
        self._read_functions()

    def on_functions_table_chosen(self, msg: FunctionsTable.Chosen) -> None:
        if msg.run:
            self._call_function(msg.function)
        else:
            self._viewing = msg.function
            self._show_script()
            self.action_tab("tab-script")

    def on_script_view_breakpoint_toggled(self, msg: ScriptView.BreakpointToggled) -> None:
        subject = ("breakpoint", msg.script, msg.line, msg.on)
        if msg.on:
            self._act(f"breakpoint at {msg.script}:{msg.line}", self.client.set_breakpoint,
                      msg.script, msg.line, subject=subject)
        else:
            self._act(f"breakpoint cleared at {msg.script}:{msg.line}",
                      self.client.clear_breakpoint, msg.script, msg.line, subject=subject)

    # -- applying changes to the widgets ------------------------------------
    def _apply(self, changed: Iterable[str]) -> None:
        if not self.screen_stack:  # shutting down: messages may still arrive
            return
        changed = set(changed)
        s = self.state
        if changed & {"pose", "path", "alert"}:
            self.w_map.show(
                pose=s.pose, path=s.path,
                alert=(s.alert.x, s.alert.y) if s.alert is not None else None)
        if "pose" in changed:
            self.w_pose.show(s.pose, s.localization, s.localization_reason)
        if "alert" in changed:
            self._show_alert()
        if "attributes" in changed:
            self.w_attributes.show(s.attributes, s.last_changed,
                                                 s.running_function)
            self.w_unknown.show(s.unknown)
        if changed & {"attributes", "status"}:
            self._maybe_ask_state()     # also when the job that left them unknown ends
        if "functions" in changed:
            self._read_functions()
        if "samples" in changed:
            self._read_samples()
        if "script" in changed:
            if s.script.state == "running":
                self._viewing = None
                if self._follow_run:
                    self._follow_run = False
                    self.action_tab("tab-script")
            self._show_script()
        if changed & {"status", "alert", "script", "attributes"}:
            self.w_status.show(s, self.robot_name)
            self._refresh_keys()
        if "log" in changed:
            self._write_log()

    def _refresh_keys(self) -> None:
        """Redraw the footer's keys, only when what they offer changed (it lays out anew)."""
        offer = (self.check_action("acknowledge", ()), self.check_action("confirm_state", ()))
        if offer != self._offered:
            self._offered = offer
            self.refresh_bindings()

    def _show_alert(self) -> None:
        alert = self.state.alert
        banner = self.w_alert
        was = banner.has_class("-active")
        banner.show(alert)
        if alert is not None and not was:
            self.bell()
            self.notify(f"OBSTACLE STOP at {alert.where}", severity="error", timeout=10)
        self._refresh_keys()

    def _write_log(self) -> None:
        total = self.state.log_total
        new = total - self._log_written
        if new <= 0:
            return
        entries = list(self.state.log)[-min(new, len(self.state.log)):]
        self.w_log.add(entries)
        self._log_written = total

    def _shown_script(self) -> str | None:
        return self._viewing or self.state.script.script

    def _show_script(self) -> None:
        name = self._shown_script()
        view = self.w_script
        title = self.w_script_title
        if name is None:
            return
        text = self.scripts.get(name)
        if text is None:
            self._read_script(name)
            title.update(Text(f"SCRIPT {name} (reading)", "bold"), layout=False)
            return
        view.set_source(name, text)
        view.set_breakpoints({ln for sc, ln in self.state.breakpoints if sc == name})
        sp = self.state.script
        here = sp.script == name and sp.state in ("running", "paused", "failed")
        view.set_position(sp.line if here else None, failed=here and sp.state == "failed")
        t = Text("SCRIPT ", "bold")
        t.append(name)
        if sp.script == name:
            t.append(f" · {sp.state}")
            if sp.state == "paused":
                t.append(f" ({sp.reason}) before line {sp.line}", "bold reverse")
            elif sp.state == "running" and sp.line:
                t.append(f" at line {sp.line}")
            elif sp.state == "failed":
                t.append(f" at line {sp.line}: {sp.reason}", "bold reverse")
        else:
            t.append(" · viewing")
        t.append("  b breakpoint · n step · c continue", "dim")
        title.update(t, layout=False)

    def _maybe_ask_state(self) -> None:
        unknown = tuple(self.state.unknown)
        if not unknown:
            self._asked_unknown = ()
            return
        if self.state.busy or self._confirming or unknown == self._asked_unknown:
            return
        self._asked_unknown = unknown
        self.action_confirm_state()

    # -- actions --------------------------------------------------------------
    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        """Resumption is offered only once the field is clear; the footer shows what applies."""
        if action == "acknowledge":
            if self.state.alert is None:
                return False
            return True if self.state.can_acknowledge() else None
        if action == "confirm_state":
            return bool(self.state.unknown)
        return True

    def _call_function(self, name: str) -> None:
        f = next((f for f in self.functions if f.get("name") == name), None)
        if f is not None and not f.get("allowed"):
            # ask anyway: the robot is the judge, and its refusal is what the log shows
            self.notify(f"{name} is not allowed now: {why_not(f)}", severity="warning")
        self._act(f"run {name}", self.client.call, name)
        self._follow_run = True

    def action_sequence(self) -> None:
        self._act("run the whole sequence", self.client.sequence)
        self._follow_run = True

    def action_pause(self) -> None:
        self._act("pause", self.client.pause)

    def action_resume(self) -> None:
        self._act("resume", self.client.resume)

    def action_step(self) -> None:
        self._act("step", self.client.step)

    def action_abort(self) -> None:
        self._act("abort", self.client.abort)

    def action_acknowledge(self) -> None:
        if not self.state.can_acknowledge():
            self.notify("the protective field is still occupied: wait until it is clear",
                        severity="warning")
            return
        self._act("acknowledge", self.client.acknowledge)

    def action_confirm_state(self) -> None:
        unknown = self.state.unknown
        if not unknown:
            self.notify("no attribute is unknown")
            return
        if self._confirming:
            return
        if any(a not in self.attribute_domains for a in unknown):
            self._read_domains_then_confirm()
            return
        self._confirming = True
        domains = {a: self.attribute_domains[a] for a in unknown}

        def done(values: dict[str, str] | None) -> None:
            self._confirming = False
            if values:
                self._act("confirm the physical state " +
                          ", ".join(f"{k}={v}" for k, v in values.items()),
                          self.client.confirm_state, values)

        self.push_screen(ConfirmStateScreen(unknown, domains), done)

    def action_help(self) -> None:
        self.push_screen(HelpScreen(self.w_map.legend()))

    def action_toggle_outline(self) -> None:
        view = self.w_map
        view.show_expanded = not view.show_expanded

    def action_ellipse_scale(self) -> None:
        view = self.w_map
        k = ELLIPSE_SCALES.index(view.ellipse_scale) if view.ellipse_scale in ELLIPSE_SCALES \
            else 0
        view.ellipse_scale = ELLIPSE_SCALES[(k + 1) % len(ELLIPSE_SCALES)]

    def action_reload(self) -> None:
        self.scripts.clear()
        self._read_status()
        self._read_functions()
        self._read_samples()
        self._show_script()

    def action_tab(self, tab: str) -> None:
        """Show a tab and give its panel the keyboard."""
        self.w_tabs.active = tab
        target = {"tab-functions": FunctionsTable, "tab-script": ScriptView,
                  "tab-log": EventLog, "tab-samples": SamplesPanel}[tab]
        widget = self.query_one(target)
        if isinstance(widget, SamplesPanel):
            widget.focus_table()
        else:
            widget.focus()

    def get_system_commands(self, screen: Screen) -> Iterable[SystemCommand]:
        yield from super().get_system_commands(screen)
        yield SystemCommand("Run the whole sequence", "Start the sample sequence (S)",
                            self.action_sequence)
        yield SystemCommand("Pause", "Pause the script before its next line (p)",
                            self.action_pause)
        yield SystemCommand("Continue", "Resume after a pause, step or breakpoint (c)",
                            self.action_resume)
        yield SystemCommand("Step", "Run one line, then pause (n)", self.action_step)
        yield SystemCommand("Abort", "Stop whatever runs, in a controlled way (x)",
                            self.action_abort)
        yield SystemCommand("Acknowledge obstacle stop",
                            "Resume after an obstacle stop, once the field is clear (a)",
                            self.action_acknowledge)
        yield SystemCommand("Confirm the physical state",
                            "State the unknown attributes after a crash or an error (u)",
                            self.action_confirm_state)
        yield SystemCommand("Toggle expanded outline",
                            "Obstacles grown by the robot radius on the map (o)",
                            self.action_toggle_outline)
        yield SystemCommand("Magnify uncertainty ellipse", "x1, x10, x30 (m)",
                            self.action_ellipse_scale)
        yield SystemCommand("Reload", "Read status, functions and samples again (r)",
                            self.action_reload)
        yield SystemCommand("Help", "Every key and the map's legend (?)", self.action_help)
        for f in self.functions:
            name = str(f.get("name"))
            why = "allowed now" if f.get("allowed") else f"refused now: {why_not(f)}"
            yield SystemCommand(f"Run {name}", why,
                                lambda n=name: self._call_function(n))  # type: ignore[misc]
            yield SystemCommand(f"View script {name}", "show it to set breakpoints",
                                lambda n=name: self.on_functions_table_chosen(
                                    FunctionsTable.Chosen(n, run=False)),
                                discover=False)
