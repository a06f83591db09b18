"""The console's dialogs: help, and stating the physical state after a crash or an error."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import ClassVar

from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Grid, Horizontal, Vertical, VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Button, Label, Select, Static
from textual.widgets._select import SelectOverlay

__all__ = ["KEYS", "ConfirmStateScreen", "HelpScreen"]

#: (key, what it does) for the help screen; the bindings themselves live in the app
KEYS: tuple[tuple[str, str], ...] = (
    ("1 2 3 4", "show the Functions, Script, Log or Samples tab"),
    ("tab / shift+tab", "move between the panels"),
    ("enter", "Functions tab: run the highlighted high-level function"),
    ("v", "Functions tab: show the highlighted function's script (to set breakpoints)"),
    ("S", "run the whole sample sequence (scripts/sequence.txt)"),
    ("p", "pause the script before its next line (the motion in progress ends first)"),
    ("c", "continue: resume after a pause, a step or a breakpoint"),
    ("n", "step: run one line, then pause (into sub-scripts); also starts stepping"),
    ("b", "Script tab: set or clear a breakpoint at the cursor line (up/down move it)"),
    ("x", "abort: stop whatever runs, in a controlled way"),
    ("a", "acknowledge an obstacle stop; offered only once the field is clear"),
    ("u", "state the physical state of unknown attributes (after a crash or an error)"),
    ("o", "map: show or hide the obstacles' outline expanded by the robot radius"),
    ("m", "map: magnify the uncertainty ellipse (x1, x10, x30)"),
    ("r", "read the robot's status, functions and samples again"),
    ("ctrl+p", "command palette: every action by name"),
    ("? / f1", "this help"),
    ("q", "quit the console (a --sim robot stops with it)"),
)


class HelpScreen(ModalScreen[None]):
    """Every key, the map's legend, and what the marks mean."""

    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    HelpScreen > VerticalScroll {
        width: 90%; max-width: 100; height: 90%;
        border: heavy $accent; background: $surface; padding: 0 1;
    }
    """

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("escape,q,question_mark,f1", "dismiss", "Close help"),
    ]

    def __init__(self, legend: Text | None = None) -> None:
        super().__init__()
        self.legend = legend

    def compose(self) -> ComposeResult:
        keys = Table.grid(padding=(0, 2))
        keys.add_column(style="bold", no_wrap=True)
        keys.add_column()
        for k, what in KEYS:
            keys.add_row(k, what)
        marks = Text.assemble(
            ("Marks (no colour needed)\n", "bold"),
            "script: ", ("›", "underline"), " cursor  ", ("●", "bold"), " breakpoint  ",
            ("▶", "reverse"), " executing line  ✗ failed line\n",
            "attributes: ", ("value ◀", "reverse"), " last change  ",
            ("unknown ?", "reverse"), " must be confirmed\n",
            "functions: ok may run now, no refused (why not: the unmet attributes)\n",
            "log tags: STOP CLEAR ACK JOB ERROR ABORT REFUSED PAUSE DONE CRASH ATTR LOC\n")
        with VerticalScroll():
            yield Static(Text("LabBot operator console: keys", "bold"))
            yield Static(keys)
            yield Static(marks)
            if self.legend is not None:
                yield Static(Text("Map", "bold"))
                yield Static(self.legend)
            yield Static(Text("escape closes this help", "dim"))


class StateSelect(Select[str]):
    """A :class:`Select` that survives the app quitting while it mounts.

    Textual's Select fills its option list on mount without checking that the
    list is still there; it is not when the console quits (``q``, or the end of
    a session) in the moment this dialog opens, after an abort left attributes
    unknown, and the quit then ends in a traceback. Textual's own
    ``_watch_expanded`` guards the same query the same way.
    """

    def _setup_options_renderables(self) -> None:
        if not self.query(SelectOverlay):
            return          # removed while mounting: nothing left to fill
        super()._setup_options_renderables()


class ConfirmStateScreen(ModalScreen[dict[str, str] | None]):
    """State each unknown attribute; returns the values, or None when put off."""

    DEFAULT_CSS = """
    ConfirmStateScreen { align: center middle; }
    ConfirmStateScreen > Vertical {
        width: 70; max-width: 95%; height: auto; max-height: 95%;
        border: heavy $warning; background: $surface; padding: 0 1;
    }
    ConfirmStateScreen Grid {
        grid-size: 2; grid-columns: 18 1fr; grid-rows: 1; grid-gutter: 0 1;
        height: auto; margin: 1 0;
    }
    ConfirmStateScreen Horizontal { height: auto; }
    ConfirmStateScreen Button { margin-right: 2; }
    ConfirmStateScreen #problem { color: $error; }
    """

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("ctrl+s", "confirm", "Confirm", priority=True),
        Binding("escape", "later", "Later"),
    ]

    def __init__(self, unknown: Sequence[str], values: Mapping[str, Sequence[str]],
                 cause: str = "") -> None:
        super().__init__()
        self.unknown = list(unknown)
        self.values = {k: list(v) for k, v in values.items()}
        self.cause = cause

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Static(Text("Confirm the physical state", "bold reverse"))
            why = f" ({self.cause})" if self.cause else ""
            yield Static(f"These attributes are unknown after a crash or an error{why}. "
                         "Look at the robot and state each one; no function that needs "
                         "them runs until you do.")
            with Grid():
                for attr in self.unknown:
                    yield Label(attr)
                    options = [(v, v) for v in self.values.get(attr, [])]
                    yield StateSelect(options, prompt=f"state {attr}", id=f"attr-{attr}",
                                      compact=True)
            yield Static("", id="problem")
            with Horizontal():
                yield Button("Confirm (ctrl+s)", id="confirm", variant="warning",
                             compact=True)
                yield Button("Later (escape)", id="later", compact=True)

    def on_mount(self) -> None:
        selects = self.query(Select)
        if selects:
            selects.first().focus()

    def chosen(self) -> dict[str, str]:
        out = {}
        for attr in self.unknown:
            sel = self.query_one(f"#attr-{attr}", Select)
            if not sel.is_blank():
                out[attr] = str(sel.value)
        return out

    def action_confirm(self) -> None:
        chosen = self.chosen()
        missing = [a for a in self.unknown if a not in chosen]
        if missing:
            self.query_one("#problem", Static).update(
                "state every attribute first: " + ", ".join(missing))
            return
        self.dismiss(chosen)

    def action_later(self) -> None:
        self.dismiss(None)

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "confirm":
            self.action_confirm()
        else:
            self.action_later()
