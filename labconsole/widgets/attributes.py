"""The state machine's attributes, the last change marked, unknown ones flagged."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from rich.text import Text
from textual.widgets import Static

__all__ = ["AttributesPanel", "attributes_text"]


def attributes_text(values: Mapping[str, str], changed: Iterable[str] = (),
                    running: str | None = None) -> Text:
    """One attribute a line; the last change in reverse video with a ``◀``, unknown with ``?``."""
    changed = set(changed)
    t = Text()
    t.append("ATTRIBUTES", "bold")
    if running:
        t.append(f" ({running} running)")
    width = max((len(k) for k in values), default=8)
    for name, value in values.items():
        t.append("\n")
        unknown = value == "unknown"
        mark = "?" if unknown else "◀" if name in changed else " "
        style = "bold reverse" if unknown or name in changed else ""
        t.append(f"{name:<{width}} ")
        t.append(f"{value}", style)
        t.append(f" {mark}" if mark != " " else "")
    if not values:
        t.append("\n—")
    return t


class AttributesPanel(Static):
    """Shows :func:`attributes_text`."""

    DEFAULT_CSS = """
    AttributesPanel { height: auto; }
    """

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(attributes_text({}), id=id)
        self._lines = 2

    def show(self, values: Mapping[str, str], changed: Iterable[str] = (),
             running: str | None = None) -> None:
        text = attributes_text(values, changed, running)
        lines = len(text.plain.splitlines())
        self.update(text, layout=lines != self._lines)   # lay out only when it grows
        self._lines = lines
