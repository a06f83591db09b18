"""The EKF pose: x, y, heading with their standard deviations, localization, reflectors."""

from __future__ import annotations

import math
from typing import Any

from rich.text import Text
from textual.widgets import Static

__all__ = ["PosePanel", "pose_text"]

_STATUS_MARK = {"ok": "OK", "degraded": "!! DEGRADED", "lost": "!!! LOST"}


def pose_text(pose: dict[str, Any] | None, status: str, reason: str = "") -> Text:
    """The panel's text; the localization status in words (and reverse video when not OK)."""
    t = Text()
    t.append("POSE", "bold")
    t.append(" EKF ±1σ\n")
    if pose is None:
        t.append("x  —\ny  —\nφ  —\n")
    else:
        t.append(f"x {float(pose.get('x', 0)):7.3f} ±{float(pose.get('sx', 0)):.3f} m\n")
        t.append(f"y {float(pose.get('y', 0)):7.3f} ±{float(pose.get('sy', 0)):.3f} m\n")
        t.append(f"φ {math.degrees(float(pose.get('phi', 0))):7.1f} "
                 f"±{math.degrees(float(pose.get('sphi', 0))):.1f} °\n")
    t.append("loc ")
    label = _STATUS_MARK.get(status, status.upper())
    t.append(label, "bold" if status == "ok" else "bold reverse")
    if reason and status != "ok":
        t.append(f" {reason}")
    refl = list((pose or {}).get("reflectors") or [])
    t.append(f"\nrefl {len(refl)}: ")
    t.append(" ".join(refl) if refl else "none")
    return t


class PosePanel(Static):
    """Shows :func:`pose_text`; redraws only when the text would change.

    Six lines, always (a long list of reflectors is cut, not wrapped), so a
    new pose repaints the panel and never lays out the screen again.
    """

    DEFAULT_CSS = """
    PosePanel { height: 6; text-wrap: nowrap; text-overflow: ellipsis; }
    """

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(pose_text(None, "unknown"), id=id)
        self._last = ""

    def show(self, pose: dict[str, Any] | None, status: str, reason: str = "") -> None:
        text = pose_text(pose, status, reason)
        if text.plain != self._last:
            self._last = text.plain
            self.update(text, layout=False)
