"""The event log: stops, errors, acknowledgements, jobs, and what the operator did."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import RichLog

from labconsole.state import LogEntry

__all__ = ["EventLog", "entry_text"]

_TAG_STYLE = {"error": "bold reverse", "warning": "bold underline", "operator": "bold italic",
              "info": "bold"}


def entry_text(e: LogEntry) -> Text:
    """``HH:MM:SS TAG text``: the tag in words, errors in reverse video."""
    t = Text(f"{e.wall} ", "dim")
    t.append(f"{e.tag:<7}", _TAG_STYLE.get(e.severity, "bold"))
    t.append(f" {e.text}")
    return t


class EventLog(RichLog):
    """The log lines, newest at the bottom; the app writes each entry once."""

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id, wrap=True, markup=False, highlight=False, max_lines=2000,
                         auto_scroll=True)
        self.written = 0

    def add(self, entries: list[LogEntry]) -> None:
        for e in entries:
            self.write(entry_text(e))
        self.written += len(entries)
