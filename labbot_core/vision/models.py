"""Device models: the (colour, centre of gravity) set of one training picture (IV.B).

One staff-editable file per device, ``scripts/vision/models/<device>.toml``::

    device = "centrifuge"        # must be the file's stem

    [[region]]
    colour = "blue"              # a colour of the colour file
    x = -18.02                   # COG in mm, plane frame of the training picture
    y = 8.01
    area = 96.0                  # optional, mm^2: informative only

The device names are the file stems; other parts (the script checker) read
them from there. :func:`write_model` writes what ``labbot vision train``
learns.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from labbot_core.errors import InputError, Problem
from labbot_core.tomlsource import TomlSource, load_toml
from labbot_core.vision.errors import VisionFileError
from labbot_core.vision.matching import ModelGeometry
from labbot_core.vision.regions import Region

__all__ = ["MIN_POINTS", "DeviceModel", "ModelPoint", "load_model", "load_models",
           "model_from_regions", "parse_model", "write_model"]

#: a model needs three points: two are always matched exactly by the four unknowns
MIN_POINTS = 3
_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")  # \Z: "$" would let "name\n" through
_REGION_KEYS = ("colour", "x", "y", "area")


@dataclass(frozen=True)
class ModelPoint:
    colour: str
    x: float            # mm
    y: float            # mm
    area: float | None = None


@dataclass(frozen=True)
class DeviceModel:
    """A device's model: its name and its points, in the plane frame of training."""

    device: str
    points: tuple[ModelPoint, ...]
    file: str | None = None

    def geometry(self) -> ModelGeometry:
        return ModelGeometry(self.device, [p.colour for p in self.points],
                             np.array([(p.x, p.y) for p in self.points]))

    def to_toml(self, note: str = "") -> str:
        lines = [
            f"# Vision model of the {self.device}: the colour and centre of gravity of each",
            "# region of its training picture, in mm on the plane at the viewing height",
            "# (origin on the optical axis, x right, y up the picture).",
        ]
        if note:
            lines.append(f"# {note}")
        lines += ["", f'device = "{self.device}"']
        for p in self.points:
            lines += ["", "[[region]]", f'colour = "{p.colour}"', f"x = {p.x:.3f}",
                      f"y = {p.y:.3f}"]
            if p.area is not None:
                lines.append(f"area = {p.area:.1f}")
        return "\n".join(lines) + "\n"


def _number(value: object) -> bool:
    return (isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value))


def parse_model(src: TomlSource, colours: Iterable[str] | None = None) -> DeviceModel:
    """A model from a parsed file; the device must be the file's stem, colours known."""
    known = set(colours) if colours is not None else None
    stem = Path(src.file).stem
    problems: list[Problem] = []
    data = src.data
    for key in data:
        if key not in ("device", "region"):
            problems.append(src.problem((key,), f"unknown key '{key}' (a model file holds "
                                        "device and [[region]] tables)"))
    device = data.get("device")
    if device is None:
        problems.append(Problem(src.file, 1, f'missing device = "{stem}"'))
    elif not isinstance(device, str) or not _NAME.match(device):
        problems.append(src.problem(("device",), f"device: expected a lower-case name, "
                                    f"got {device!r}"))
    elif device != stem:
        problems.append(src.problem(("device",), f"device '{device}' does not match the file "
                                    f"name: expected \"{stem}\" in {stem}.toml"))
    regions = data.get("region")
    points: list[ModelPoint] = []
    if regions is None:
        problems.append(Problem(src.file, None, "no [[region]] tables: a model needs at "
                                f"least {MIN_POINTS} regions"))
        regions = []
    elif not isinstance(regions, list) or not all(isinstance(r, dict) for r in regions):
        problems.append(src.problem(("region",), "region: expected [[region]] tables"))
        regions = []
    for i, r in enumerate(regions):
        path = ("region", i)
        bad = False
        for key in r:
            if key not in _REGION_KEYS:
                problems.append(src.problem((*path, key), f"region {i + 1}: unknown key "
                                            f"'{key}' (known: {', '.join(_REGION_KEYS)})"))
                bad = True
        colour = r.get("colour")
        if not isinstance(colour, str):
            problems.append(src.problem((*path, "colour") if "colour" in r else path,
                                        f"region {i + 1}: expected colour = \"NAME\""))
            bad = True
        elif known is not None and colour not in known:
            problems.append(src.problem((*path, "colour"), f"region {i + 1}: unknown colour "
                                        f"'{colour}' (known: {', '.join(sorted(known))})"))
            bad = True
        for key in ("x", "y"):
            if key not in r:
                problems.append(src.problem(path, f"region {i + 1}: missing {key} (mm)"))
                bad = True
            elif not _number(r[key]) or abs(r[key]) > 1000:
                problems.append(src.problem((*path, key), f"region {i + 1}: {key}: expected "
                                            f"a number of mm, got {r[key]!r}"))
                bad = True
        area = r.get("area")
        if area is not None and (not _number(area) or area < 0):
            problems.append(src.problem((*path, "area"), f"region {i + 1}: area: expected "
                                        f"mm^2 of at least 0, got {area!r}"))
            bad = True
        if not bad:
            points.append(ModelPoint(colour, float(r["x"]), float(r["y"]),  # type: ignore[arg-type]
                                     None if area is None else float(area)))
    if not problems:
        if len(points) < MIN_POINTS:
            problems.append(src.problem(("region",), f"{len(points)} region(s): a model needs "
                                        f"at least {MIN_POINTS}"))
        elif not DeviceModel(str(device), tuple(points)).geometry().conditioned:
            problems.append(src.problem(("region",), "the regions' centres are all in one "
                                        "place: the model cannot fix a rotation"))
    if problems:
        raise VisionFileError(problems)
    return DeviceModel(str(device), tuple(points), src.file)


def load_model(path: str | Path, colours: Iterable[str] | None = None) -> DeviceModel:
    try:
        src = load_toml(path)
    except InputError as exc:
        raise VisionFileError(exc.problems) from None
    return parse_model(src, colours)


def load_models(directory: str | Path, colours: Iterable[str] | None = None
                ) -> dict[str, DeviceModel]:
    """Every ``*.toml`` model in ``directory``, by device; all problems raised together."""
    d = Path(directory)
    if not d.is_dir():
        raise VisionFileError([Problem(str(d), None, "no such directory of device models")])
    names = list(colours) if colours is not None else None
    models: dict[str, DeviceModel] = {}
    problems: list[Problem] = []
    for path in sorted(d.glob("*.toml")):
        try:
            m = load_model(path, names)
        except InputError as exc:
            problems.extend(exc.problems)
            continue
        models[m.device] = m
    if problems:
        raise VisionFileError(problems)
    if not models:
        raise VisionFileError([Problem(str(d), None, "no device models (*.toml) here")])
    return models


def model_from_regions(device: str, regions: Iterable[Region]) -> DeviceModel:
    """The model one training picture gives: every region's colour and COG."""
    if not _NAME.match(device):
        raise InputError(f"device name '{device}': expected lower-case letters, digits and _")
    pts = tuple(ModelPoint(r.colour, round(r.x_mm, 3), round(r.y_mm, 3), round(r.area_mm2, 1))
                for r in regions)
    model = DeviceModel(device, pts)
    if len(pts) < MIN_POINTS:
        raise InputError(f"the training picture shows {len(pts)} region(s) of known colours; "
                         f"a model needs at least {MIN_POINTS}")
    if not model.geometry().conditioned:
        raise InputError("the training picture's regions are all in one place")
    return model


def write_model(directory: str | Path, model: DeviceModel, note: str = "") -> Path:
    """Write (or replace) ``<directory>/<device>.toml``; returns its path."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"{model.device}.toml"
    path.write_text(model.to_toml(note), encoding="utf-8")
    return path

