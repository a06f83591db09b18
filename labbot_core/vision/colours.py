"""Known colours: a hue angle in the U/V plane and the paper's ``f`` (section IV.A).

Colours are read from a staff-editable file (``scripts/vision/colours.toml``)::

    [colour.red]
    hue = 104.0        # degrees: angle of (u, v) = (U - 128, V - 128); 0 = blue-ish, 90 = red-ish
    f = 2.0            # the paper's f: how sharply similarity falls off with hue
    seed = 1.0         # optional: smallest similarity that starts a region
    fill = 0.5         # optional: seed fill down to this fraction of the seed's similarity
    min_area = 20.0    # optional: smaller regions (mm^2 at the viewing height) are noise

or learned from a marked rectangle of a training picture (:func:`learn_colour`).
The colour names are the keys of ``[colour]``; other parts (the script
checker) read them from there.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from labbot_core.errors import InputError, Problem
from labbot_core.tomlsource import TomlSource, load_toml, parse_toml
from labbot_core.vision.errors import VisionFileError
from labbot_core.vision.yuv import to_yuv

__all__ = [
    "DEFAULT_FILL",
    "DEFAULT_MIN_AREA",
    "DEFAULT_SEED",
    "Colour",
    "learn_colour",
    "load_colours",
    "parse_colours",
    "write_colour",
]

DEFAULT_SEED = 1.0
DEFAULT_FILL = 0.5
DEFAULT_MIN_AREA = 20.0
_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")  # \Z: "$" would let "red\n" through
_KEYS = {
    # key: (required, min, max, meaning)
    "hue": (True, -360.0, 360.0, "a hue angle in degrees"),
    "f": (True, 0.0, 50.0, "the similarity parameter f, a number above 0"),
    "seed": (False, 0.0, 14.0, "a similarity from 0 to 14"),
    "fill": (False, 0.0, 1.0, "a fraction from 0 to 1"),
    "min_area": (False, 0.0, 5000.0, "an area in mm^2 from 0 to 5000"),
}


@dataclass(frozen=True)
class Colour:
    """A known colour. ``hue_deg`` is the angle of (u, v); ``f``, ``seed``, ``fill`` as above."""

    name: str
    hue_deg: float
    f: float
    seed: float = DEFAULT_SEED
    fill: float = DEFAULT_FILL
    min_area: float = DEFAULT_MIN_AREA

    @property
    def hue(self) -> float:
        """The hue angle in radians."""
        return math.radians(self.hue_deg)

    def to_toml(self) -> str:
        return (f"[colour.{self.name}]\n"
                f"hue = {self.hue_deg:.1f}\n"
                f"f = {self.f:.2f}\n"
                f"seed = {self.seed:g}\n"
                f"fill = {self.fill:g}\n"
                f"min_area = {self.min_area:g}\n")


def parse_colours(src: TomlSource) -> dict[str, Colour]:
    """The colours of a parsed colour file; every problem raised together with its line."""
    problems: list[Problem] = []
    for key in src.data:
        if key != "colour":
            problems.append(src.problem((key,), f"unknown table or key '{key}': a colour file "
                                        "holds only [colour.NAME] tables"))
    table = src.data.get("colour")
    if not isinstance(table, dict) or not table:
        if not problems:
            problems.append(src.problem(("colour",), "no colours: expected [colour.NAME] tables "
                                        "with hue and f"))
        raise VisionFileError(problems)
    colours: dict[str, Colour] = {}
    for name, body in table.items():
        path = ("colour", name)
        if not _NAME.match(name):
            problems.append(src.problem(path, f"colour name '{name}': expected lower-case "
                                        "letters, digits and _"))
            continue
        if not isinstance(body, dict):
            problems.append(src.problem(path, f"colour.{name} must be a table"))
            continue
        values: dict[str, float] = {}
        ok = True
        for key, value in body.items():
            if key not in _KEYS:
                problems.append(src.problem((*path, key), f"colour.{name}: unknown key '{key}' "
                                            f"(known: {', '.join(_KEYS)})"))
                ok = False
                continue
            _, lo, hi, meaning = _KEYS[key]
            bad = (not isinstance(value, int | float) or isinstance(value, bool)
                   or not math.isfinite(value) or not lo <= value <= hi
                   or (key == "f" and value <= 0))
            if bad:
                problems.append(src.problem((*path, key), f"colour.{name}.{key}: expected "
                                            f"{meaning}, got {value!r}"))
                ok = False
                continue
            values[key] = float(value)
        for key, (required, *_rest) in _KEYS.items():
            if required and key not in body:
                problems.append(src.problem(path, f"colour.{name}: missing '{key}' "
                                            f"({_KEYS[key][3]})"))
                ok = False
        if ok:
            colours[name] = Colour(name, values["hue"], values["f"],
                                   values.get("seed", DEFAULT_SEED),
                                   values.get("fill", DEFAULT_FILL),
                                   values.get("min_area", DEFAULT_MIN_AREA))
    if problems:
        raise VisionFileError(problems)
    return colours


def load_colours(path: str | Path) -> dict[str, Colour]:
    """Read a colour file (see the module docstring)."""
    try:
        src = load_toml(path)
    except InputError as exc:
        raise VisionFileError(exc.problems) from None
    return parse_colours(src)


def learn_colour(bgr: np.ndarray, rect: tuple[int, int, int, int], name: str, *,
                 seed: float = DEFAULT_SEED, fill: float = DEFAULT_FILL,
                 min_area: float = DEFAULT_MIN_AREA) -> Colour:
    """Learn a colour from the rectangle ``(x, y, w, h)`` (pixels) of a training picture.

    The hue is the direction of the mean chroma vector of the rectangle. ``f``
    is chosen so that the similarity of 95 % of its pixels is at least half
    the largest possible for their saturation, ``f = ln 2 / q95(|r_y| / r_x)``,
    but never sharper than half similarity at 10 degrees off (``f <= 3.93``),
    so that the chroma noise of a dark picture does not break its regions up.
    """
    if not _NAME.match(name):
        raise InputError(f"colour name '{name}': expected lower-case letters, digits and _")
    x, y, w, h = rect
    H, W = bgr.shape[:2]
    if w <= 0 or h <= 0 or x < 0 or y < 0 or x + w > W or y + h > H:
        raise InputError(f"marked region {x},{y},{w},{h} is not inside the {W} x {H} picture")
    yuv = to_yuv(bgr[y:y + h, x:x + w]).reshape(-1, 3).astype(float)
    u, v = yuv[:, 1] - 128.0, yuv[:, 2] - 128.0
    mu, mv = u.mean(), v.mean()
    if math.hypot(mu, mv) < 2.0:
        raise InputError(f"marked region {x},{y},{w},{h} has no colour (mean chroma "
                         f"{math.hypot(mu, mv):.1f} of 128): mark a coloured label")
    hue = math.atan2(mv, mu)
    rx = u * math.cos(hue) + v * math.sin(hue)
    ry = -u * math.sin(hue) + v * math.cos(hue)
    ratio = np.abs(ry[rx > 0]) / rx[rx > 0]
    q = max(float(np.quantile(ratio, 0.95)) if ratio.size else 1.0, math.tan(math.radians(10)))
    f = math.log(2.0) / q
    return Colour(name, round(math.degrees(hue), 1), round(f, 2), seed, fill, min_area)


def write_colour(path: str | Path, colour: Colour) -> bool:
    """Add ``colour`` to a colour file, or replace its table; ``True`` if it was new.

    Other tables and comments of the file are kept as they are. The new text
    is checked before it is written: a file that would not load is not touched.
    """
    p = Path(path)
    text = p.read_text(encoding="utf-8") if p.exists() else ""
    lines = text.splitlines(keepends=True)
    header = re.compile(rf"^\s*\[\s*colour\s*\.\s*{re.escape(colour.name)}\s*\]")
    any_header = re.compile(r"^\s*\[")
    start = next((i for i, line in enumerate(lines) if header.match(line)), None)
    block = colour.to_toml()
    if start is None:
        if text and not text.endswith("\n"):
            text += "\n"
        new_text = text + ("\n" if text else "") + block
    else:
        end = next((i for i in range(start + 1, len(lines)) if any_header.match(lines[i])),
                   len(lines))
        # keep the blank and comment lines that lead into the next table
        while end - 1 > start and (lines[end - 1].strip() == ""
                                   or lines[end - 1].lstrip().startswith("#")):
            end -= 1
        tail = lines[end:]
        new_text = "".join([*lines[:start], block,
                            *(["\n"] if tail and tail[0].strip() else []), *tail])
    parse_colours(parse_toml(new_text, str(p)))
    p.write_text(new_text, encoding="utf-8")
    return start is None
