"""The high-level functions: which may run now, and for a refused one what is unmet."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any, ClassVar

from rich.text import Text
from textual.binding import Binding, BindingType
from textual.message import Message
from textual.widgets import DataTable

__all__ = ["FunctionsTable", "why_not"]


def why_not(f: Mapping[str, Any]) -> str:
    """The refusal reason of function ``f``: unmet attributes, then any other reason."""
    parts = [f"{u['attribute']}={u['required']} (is {u['current']})"
             for u in f.get("unmet") or ()]
    text = ("needs " + ", ".join(parts)) if parts else ""
    if f.get("reason"):
        text = f"{text}; {f['reason']}" if text else str(f["reason"])
    return text


class FunctionsTable(DataTable[Any]):
    """One row per function: ``ok``/``no``, the name, why not; Enter runs, ``v`` views.

    The functions allowed now come first, so the next step of the sequence is
    usually the highlighted row; the highlight stays on its function when the
    rows change.
    """

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("enter", "run_function", "Run"),
        Binding("v", "view_script", "Script"),
    ]

    class Chosen(Message):
        """The operator chose ``function``: to run it (``run``) or to view its script."""

        def __init__(self, function: str, run: bool) -> None:
            super().__init__()
            self.function = function
            self.run = run

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id, cursor_type="row", zebra_stripes=False)
        self.functions: dict[str, dict[str, Any]] = {}

    def on_mount(self) -> None:
        self.add_column("now", key="now", width=4)
        # a fixed width: the header is not redrawn when cleared rows come back wider
        self.add_column("function", key="function", width=24)
        self.add_column("why not", key="why")

    def show(self, functions: Iterable[Mapping[str, Any]]) -> None:
        """The functions, those allowed now first (each group by name)."""
        ordered = sorted(functions, key=lambda f: (not f.get("allowed"), str(f["name"])))
        new = {str(f["name"]): dict(f) for f in ordered}
        if new == self.functions:
            return
        selected = self.selected()
        self.functions = new
        self.clear()
        for name, f in new.items():
            ok = bool(f.get("allowed"))
            mark = Text("ok", "bold") if ok else Text("no", "dim")
            self.add_row(mark, Text(name, "bold" if ok else ""), why_not(f), key=name)
        if selected in new:
            self.move_cursor(row=list(new).index(selected), animate=False)

    def selected(self) -> str | None:
        if not self.functions or self.cursor_row < 0 or self.cursor_row >= self.row_count:
            return None
        return list(self.functions)[self.cursor_row]

    def action_run_function(self) -> None:
        name = self.selected()
        if name is not None:
            self.app.post_message(self.Chosen(name, run=True))  # to the app, not bubbling

    def action_view_script(self) -> None:
        name = self.selected()
        if name is not None:
            self.app.post_message(self.Chosen(name, run=False))
