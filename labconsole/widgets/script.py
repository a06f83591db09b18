"""The running script's source: the executing line marked, breakpoints, a cursor.

The gutter of each line reads ``›●▶ 12 text``: ``›`` the cursor (where ``b``
sets or clears a breakpoint), ``●`` a breakpoint, ``▶`` the line executing
(or about to, when paused), which is also in reverse video. A failed line
gets ``✗``. Nothing depends on colour.
"""

from __future__ import annotations

from typing import ClassVar

from rich.segment import Segment
from rich.style import Style
from textual.binding import Binding, BindingType
from textual.geometry import Region, Size
from textual.message import Message
from textual.reactive import reactive
from textual.scroll_view import ScrollView
from textual.strip import Strip

__all__ = ["ScriptView"]

_EXEC = Style(reverse=True, bold=True)
_FAILED = Style(reverse=True, bold=True, underline=True)
_CURSOR = Style(underline=True)
_BREAK = Style(color="red", bold=True)
_COMMENT = Style(dim=True)
_NUMBER = Style(dim=True)


class ScriptView(ScrollView, can_focus=True):
    """A script's lines; the app sets the source, the position and the breakpoints."""

    DEFAULT_CSS = """
    ScriptView { height: 1fr; }
    """

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("up", "cursor(-1)", "Up", show=False),
        Binding("down", "cursor(1)", "Down", show=False),
        Binding("pageup", "cursor(-10)", "Page up", show=False),
        Binding("pagedown", "cursor(10)", "Page down", show=False),
        Binding("home", "cursor_to(1)", "First line", show=False),
        Binding("end", "cursor_to(-1)", "Last line", show=False),
        Binding("b", "toggle_breakpoint", "Breakpoint"),
    ]

    class BreakpointToggled(Message):
        """The operator asked for a breakpoint at ``line`` of ``script`` to be set or cleared."""

        def __init__(self, script: str, line: int, on: bool) -> None:
            super().__init__()
            self.script = script
            self.line = line
            self.on = on

    cursor: reactive[int] = reactive(1)

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self.script: str | None = None
        self.lines: list[str] = []
        self.executing: int | None = None
        self.failed = False
        self.breakpoints: set[int] = set()

    # -- feeding ---------------------------------------------------------
    def set_source(self, script: str, text: str) -> None:
        if script == self.script and text.splitlines() == self.lines:
            return
        self.script = script
        self.lines = text.splitlines() or [""]
        self.cursor = self._first_statement()
        self.virtual_size = Size(max(len(x) for x in self.lines) + 8, len(self.lines))
        self.refresh()

    def set_position(self, line: int | None, failed: bool = False) -> None:
        """The line executing (1-based), or None when nothing runs here."""
        if line == self.executing and failed == self.failed:
            return
        self.executing, self.failed = line, failed
        if line is not None:
            if not self.has_focus:
                self.cursor = line
            self.scroll_to_region(Region(0, line - 1, 1, 1), animate=False)
        self.refresh()

    def set_breakpoints(self, lines: set[int]) -> None:
        if lines != self.breakpoints:
            self.breakpoints = set(lines)
            self.refresh()

    def _first_statement(self) -> int:
        for k, text in enumerate(self.lines, 1):
            if text.strip() and not text.lstrip().startswith("#"):
                return k
        return 1

    # -- keys ------------------------------------------------------------
    def watch_cursor(self, _old: int, new: int) -> None:
        self.scroll_to_region(Region(0, new - 1, 1, 1), animate=False)
        self.refresh()

    def action_cursor(self, delta: int) -> None:
        if self.lines:
            self.cursor = max(1, min(len(self.lines), self.cursor + delta))

    def action_cursor_to(self, line: int) -> None:
        if self.lines:
            self.cursor = len(self.lines) if line < 0 else max(1, min(len(self.lines), line))

    def action_toggle_breakpoint(self) -> None:
        if self.script is None or not self.lines:
            self.notify("no script shown: pick a function's script (v) first", severity="warning")
            return
        text = self.lines[self.cursor - 1].strip()
        if not text or text.startswith("#"):
            self.notify(f"line {self.cursor} is not a command", severity="warning")
            return
        # straight to the app (not bubbling through every container): a key's
        # effect should not wait for five message queues
        self.app.post_message(self.BreakpointToggled(self.script, self.cursor,
                                                     self.cursor not in self.breakpoints))

    # -- drawing ---------------------------------------------------------
    def render_line(self, y: int) -> Strip:
        scroll_x, scroll_y = self.scroll_offset
        k = y + scroll_y
        width = self.size.width
        if k >= len(self.lines):
            return Strip.blank(width)
        n = k + 1
        text = self.lines[k]
        cursor = "›" if n == self.cursor else " "
        brk = "●" if n in self.breakpoints else " "
        here = n == self.executing
        mark = ("✗" if self.failed else "▶") if here else " "
        segs = [Segment(cursor, _CURSOR if n == self.cursor else None),
                Segment(brk, _BREAK if brk != " " else None),
                Segment(mark + " "),
                Segment(f"{n:>3} ", _NUMBER)]
        if here:
            style = _FAILED if self.failed else _EXEC
        elif n == self.cursor and self.has_focus:
            style = _CURSOR
        elif text.lstrip().startswith("#"):
            style = _COMMENT
        else:
            style = None
        segs.append(Segment(text, style))
        strip = Strip(segs).crop(scroll_x, scroll_x + width)
        return strip.extend_cell_length(width)

    def on_focus(self) -> None:
        self.refresh()

    def on_blur(self) -> None:
        self.refresh()
