"""Hypothesis, structure-aware: TOML maps, robot configurations, colour and model files with
random values, types, missing and unknown keys, through the fuzz targets and the loaders.

The text is written by a small serializer here that knows the line of every key, so each
oracle is exact: a value the format's documentation forbids is reported on its own line (a
missing key on its table's line), a file without such a value loads and reads back what was
written; comments holding U+2028 or U+0085 shift nothing.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from labbot_core.config import load_config
from labbot_core.config.loader import _import_sections
from labbot_core.config.schema import Key, registry
from labbot_core.errors import ConfigError, InputError, MapError
from labbot_core.planning.mapfile import parse_map
from labbot_core.tomlsource import parse_toml
from labbot_core.vision.colours import parse_colours
from labbot_core.vision.models import parse_model
from tests.fuzz_targets import MODEL_COLOURS, run

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])
ROOT = Path(__file__).resolve().parent.parent


# -- a TOML writer that knows where it put each key ------------------------------------

def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


class Doc:
    """Tables of ``(key, value)`` written in order; ``line[(table, i, key)]`` after render."""

    def __init__(self) -> None:
        self.parts: list[tuple[str, str, int, list[tuple[str, Any]]]] = []
        self.line: dict[tuple, int] = {}

    def table(self, kind: str, name: str, items: list[tuple[str, Any]], index: int = 0) -> None:
        self.parts.append((kind, name, index, items))

    def render(self, comments: list[str] | None = None) -> str:
        out: list[str] = []
        comments = list(comments or [])
        for kind, name, index, items in self.parts:
            if comments:
                out.append("# " + comments.pop())
            if kind == "top":
                pass
            else:
                out.append(f"[[{name}]]" if kind == "array" else f"[{name}]")
                self.line[(name, index)] = len(out)
            for key, value in items:
                out.append(f"{key} = {toml_value(value)}")
                self.line[(name, index, key)] = len(out)
                if comments:
                    out.append("# " + comments.pop())
        return "\n".join(out) + "\n"


COMMENT = st.text(st.sampled_from([*"abc xyz-,.", "\u2028", "\x85", "\u2029", "\u00e9"]),
                  max_size=12)

#: any TOML value
ANY = st.recursive(
    st.one_of(st.booleans(), st.integers(-10**6, 10**6), st.floats(), st.text(max_size=8)),
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.from_regex(r"[a-z]{1,4}", fullmatch=True),
                                            inner, max_size=3)),
    max_leaves=8)


# -- maps ---------------------------------------------------------------------------------

def base_map(draw) -> dict[tuple, Any]:
    """A valid map as ``{(table, index, key): value}``, with optional keys drawn."""
    m: dict[tuple, Any] = {
        ("lab", 0, "robot_radius"): draw(st.sampled_from([0.3, 0.4, 0.45])),
        ("room", 0, "outline"): [[0, 0], [20, 0], [20, 10], [0, 10]],
        ("obstacle", 0, "name"): "bench",
        ("obstacle", 0, "outline"): [[8, 4], [12, 4], [12, 6], [8, 6]],
        ("reflector", 0, "name"): "R1",
        ("reflector", 0, "position"): [0.0, 5.0],
        ("reflector", 0, "sigma"): 0.005,
        ("station", 0, "name"): "sampler",
        ("station", 0, "pose"): [3.0, 3.0, draw(st.floats(-180, 180))],
    }
    if draw(st.booleans()):
        m[("lab", 0, "name")] = draw(st.text(min_size=1, max_size=10).filter(str.strip))
    if draw(st.booleans()):
        m[("lab", 0, "arc_sides")] = draw(st.sampled_from([8, 16, 32, 128]))
    if draw(st.booleans()):
        m[("obstacle", 0, "kind")] = "bench"
    if draw(st.booleans()):
        m[("reflector", 0, "on")] = "west wall"
    if draw(st.booleans()):
        m[("station", 0, "device")] = "sampler"
    return m


NOT_NUMBER = st.one_of(st.text(max_size=5), st.booleans(), st.lists(st.integers(), max_size=2),
                       st.just(math.inf), st.just(-math.inf), st.just(math.nan))
BAD_POINTS = st.one_of(NOT_NUMBER, st.lists(st.lists(st.integers(), min_size=2, max_size=2),
                                            max_size=2),
                       st.just([[0, 0], [1e5, 0], [0, 1]]), st.just([[0, 0], [1, 0], [0]]),
                       st.just([[0, 0], [1, "x"], [0, 1]]), st.just([[0, 0], [1, 1], [2, 2]]),
                       st.just([[0, 0], [1, 1], [1, 0], [0, 1]]))
#: values the map format forbids, by key
BAD = {
    "name": st.one_of(st.integers(), st.booleans(), st.just(""), st.just("  "),
                      st.lists(st.text(), max_size=1)),
    "robot_radius": st.one_of(NOT_NUMBER, st.floats(-10, 0), st.floats(5.001, 1e6)),
    "arc_sides": st.one_of(st.integers(-5, 200).filter(lambda s: not (8 <= s <= 128
                                                                       and s % 4 == 0)),
                           st.floats(), st.text(max_size=3), st.booleans()),
    "outline": BAD_POINTS,
    "kind": st.one_of(st.integers(), st.booleans(), st.just("")),
    "position": st.one_of(NOT_NUMBER, st.lists(st.floats(0, 1), min_size=3, max_size=3),
                          st.just([1e5, 0.0])),
    "sigma": st.one_of(NOT_NUMBER, st.floats(-1, 0), st.floats(0.5001, 100)),
    "on": st.one_of(st.integers(), st.just("")),
    "device": st.one_of(st.text(max_size=6).filter(lambda d: d != "sampler"), st.integers()),
    "pose": st.one_of(NOT_NUMBER, st.lists(st.floats(0, 1), min_size=2, max_size=2),
                      st.just([1e5, 3.0, 0.0]), st.just([3.0, "x", 0.0])),
}
REQUIRED = {("lab", "robot_radius"), ("room", "outline"), ("obstacle", "name"),
            ("obstacle", "outline"), ("reflector", "name"), ("reflector", "position"),
            ("reflector", "sigma"), ("station", "name"), ("station", "pose")}


def render_map(m: dict[tuple, Any], comments: list[str]) -> tuple[str, Doc]:
    doc = Doc()
    for table in ("lab", "room", "obstacle", "reflector", "station"):
        items = [(k, v) for (t, _i, k), v in m.items() if t == table]
        doc.table("array" if table in ("obstacle", "reflector", "station") else "table",
                  table, items)
    return doc.render(comments), doc


@SETTINGS
@given(st.data(), st.lists(COMMENT, max_size=6))
def test_a_forbidden_map_value_is_reported_on_its_line(data, comments):
    m = base_map(data.draw)
    key = data.draw(st.sampled_from(sorted(m)))
    m[key] = data.draw(BAD[key[2]])
    text, doc = render_map(m, comments)
    with pytest.raises(MapError) as err:
        parse_map(text, "lab.toml")
    lines = {p.line for p in err.value.problems}
    assert doc.line[key] in lines, (key, m[key], err.value.problems)
    run("map", text.encode())


@SETTINGS
@given(st.data(), st.lists(COMMENT, max_size=6))
def test_a_missing_or_unknown_map_key_is_reported_on_its_table_or_own_line(data, comments):
    m = base_map(data.draw)
    drop = data.draw(st.sampled_from(sorted(REQUIRED)))
    del m[(drop[0], 0, drop[1])]
    extra = (data.draw(st.sampled_from(["lab", "room", "obstacle", "reflector", "station"])), 0,
             data.draw(st.from_regex(r"x[a-z_]{0,6}", fullmatch=True)))
    m[extra] = data.draw(ANY)
    text, doc = render_map(m, comments)
    with pytest.raises(MapError) as err:
        parse_map(text, "lab.toml")
    got = {(p.line, p.message) for p in err.value.problems}
    assert any(line == doc.line[(drop[0], 0)] and f"has no '{drop[1]}'" in msg
               for line, msg in got), (drop, got)
    assert any(line == doc.line[extra] and f"unknown key '{extra[2]}'" in msg
               for line, msg in got), (extra, got)


@SETTINGS
@given(st.data(), st.lists(COMMENT, max_size=6))
def test_a_valid_map_with_any_comments_loads_as_written(data, comments):
    m = base_map(data.draw)
    text, _doc = render_map(m, comments)
    lab = parse_map(text, "lab.toml")
    assert lab.robot_radius == m[("lab", 0, "robot_radius")]
    (station,) = lab.stations
    assert math.isclose(station.heading, math.radians(m[("station", 0, "pose")][2]),
                        abs_tol=1e-12)
    run("map", text.encode())


@SETTINGS
@given(st.data())
def test_any_value_anywhere_in_a_map(data):
    m = base_map(data.draw)
    for _ in range(data.draw(st.integers(1, 3))):
        m[data.draw(st.sampled_from(sorted(m)))] = data.draw(ANY)
    text, _doc = render_map(m, [])
    run("map", text.encode())


# -- robot configuration ----------------------------------------------------------------

def _keys() -> list[tuple[str, Key]]:
    _import_sections()
    return [(name, key) for name, s in sorted(registry.sections.items())
            for key in s.keys.values()]


KEYS = _keys()


def valid(key: Key, v: Any, base: Path) -> bool:
    """Independent reading of the schema's documentation: kind, choices, min, max."""
    def num(x: Any) -> bool:
        return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)

    def in_range(x: float) -> bool:
        return (key.min is None or x >= key.min) and (key.max is None or x <= key.max)

    ok = {"bool": lambda: isinstance(v, bool),
          "int": lambda: isinstance(v, int) and not isinstance(v, bool) and in_range(v),
          "float": lambda: num(v) and in_range(v),
          "str": lambda: isinstance(v, str),
          "path": lambda: isinstance(v, str) and v != "" and (base / v).exists(),
          "floats": lambda: isinstance(v, list) and all(num(x) and in_range(x) for x in v),
          }[key.kind]()
    return ok and (key.choices is None or v in key.choices)


def value_for(key: Key) -> st.SearchStrategy[Any]:
    near = [key.default]
    if key.choices:
        near += [*key.choices, "not-a-choice"]
    if key.min is not None:
        near += [key.min, key.min - 1]
    if key.max is not None:
        near += [key.max, key.max + 1]
    if key.kind == "path":
        near += ["map.toml", "missing.toml", ""]
    return st.one_of(st.sampled_from(near), ANY)


@SETTINGS
@given(st.data(), st.lists(COMMENT, max_size=4))
def test_configuration_values_against_the_schema(tmp_path_factory, data, comments):
    base = tmp_path_factory.mktemp("cfg")
    (base / "map.toml").write_bytes((ROOT / "maps" / "biolab.toml").read_bytes())
    chosen = data.draw(st.lists(st.sampled_from(KEYS), min_size=1, max_size=5,
                                unique_by=lambda k: (k[0], k[1].name)))
    values = {(s, k.name): data.draw(value_for(k)) for s, k in chosen}
    unknown = data.draw(st.booleans())
    doc = Doc()
    for section in sorted({s for s, _k in chosen}):
        items = [(k.name, values[(s, k.name)]) for s, k in chosen if s == section]
        if unknown and section == chosen[0][0]:
            items.append(("no_such_key", 1))
        doc.table("table", section, items)
    path = base / "robot.toml"
    path.write_text(doc.render(comments), encoding="utf-8")
    bad = {(s, k.name) for s, k in chosen if not valid(k, values[(s, k.name)], base)}
    if unknown:
        bad.add((chosen[0][0], "no_such_key"))
    try:
        config = load_config(path)
    except ConfigError as err:
        got = {p.line for p in err.value.problems} if hasattr(err, "value") else {
            p.line for p in err.problems}
        assert bad, err
        assert got == {doc.line[(s, 0, k)] for s, k in bad}, (bad, err)
        assert all(p.file == str(path) for p in err.problems)
    else:
        assert not bad
        for s, k in chosen:
            setting = config.setting(f"{s}.{k.name}")
            want = values[(s, k.name)]
            if k.kind == "path":
                want = str((base / want).resolve())
            assert setting.value == want
            assert setting.origin == f"{path}:{doc.line[(s, 0, k.name)]}"
    run("config", path.read_bytes())


# -- vision files -------------------------------------------------------------------------

#: the colour file's documented ranges (module docstring of labbot_core.vision.colours)
COLOUR_RANGES = {"hue": (-360.0, 360.0), "f": (0.0, 50.0), "seed": (0.0, 14.0),
                 "fill": (0.0, 1.0), "min_area": (0.0, 5000.0)}


def colour_ok(key: str, v: Any) -> bool:
    if key not in COLOUR_RANGES or isinstance(v, bool) or not isinstance(v, int | float):
        return False
    lo, hi = COLOUR_RANGES[key]
    return math.isfinite(v) and lo <= v <= hi and not (key == "f" and v <= 0)


@SETTINGS
@given(st.data(), st.lists(COMMENT, max_size=4))
def test_colour_files(data, comments):
    names = data.draw(st.lists(st.one_of(st.from_regex(r"[a-z][a-z0-9_]{0,6}", fullmatch=True),
                                         st.text(max_size=4)), min_size=1, max_size=4,
                               unique=True))
    doc = Doc()
    want_bad: set[int] = set()
    for name in names:
        items = []
        for key in data.draw(st.lists(st.sampled_from([*COLOUR_RANGES, "hue", "f", "shade"]),
                                      max_size=6, unique=True)):
            v = data.draw(st.one_of(st.floats(-400, 400), st.integers(-10, 60), ANY))
            items.append((key, v))
        doc.table("table", "colour." + json.dumps(name), items)
        ok_name = name.isascii() and name[:1].isalpha() and name[:1].islower() and all(
            c.islower() or c.isdigit() or c == "_" for c in name)
        keys = dict(items)
        if not ok_name:
            want_bad.add(("name", name))
            continue
        for key, v in items:
            if not colour_ok(key, v):
                want_bad.add((name, key))
        for key in ("hue", "f"):
            if key not in keys:
                want_bad.add((name, "missing " + key))
    text = doc.render(comments)
    try:
        src = parse_toml(text, "colours.toml")
    except InputError:
        assume(False)  # a name the writer could not make a TOML key of
    try:
        colours = parse_colours(src)
    except InputError as err:
        assert want_bad, err
        lines = {p.line for p in err.problems}
        for what in want_bad:
            name, key = what
            if what[0] == "name":
                assert doc.line[("colour." + json.dumps(key), 0)] in lines
            elif key.startswith("missing"):
                assert doc.line[("colour." + json.dumps(name), 0)] in lines
            else:
                assert doc.line[("colour." + json.dumps(name), 0, key)] in lines
    else:
        assert not want_bad
        for name in names:
            body = dict(next(items for kind, n, _i, items in doc.parts
                             if n == "colour." + json.dumps(name)))
            assert colours[name].hue_deg == body["hue"] and colours[name].f == body["f"]
    run("colours", text.encode())


@SETTINGS
@given(st.data(), st.lists(COMMENT, max_size=4))
def test_model_files(data, comments):
    n = data.draw(st.integers(0, 5))
    points = data.draw(st.lists(st.tuples(st.integers(-60, 60), st.integers(-60, 60)),
                                min_size=n, max_size=n, unique=True))
    doc = Doc()
    doc.table("top", "", [("device", data.draw(st.sampled_from(["centrifuge", "centrifuge",
                                                                   "fridge", 7])))])
    bad: set[tuple] = set()
    if doc.parts[0][3][0][1] != "centrifuge":
        bad.add(("", 0, "device"))
    for i, (x, y) in enumerate(points):
        region: list[tuple[str, Any]] = [
            ("colour", data.draw(st.sampled_from([*MODEL_COLOURS, "magenta", 3]))),
            ("x", float(x)), ("y", float(y))]
        if data.draw(st.booleans()):
            region.append(("area", data.draw(st.one_of(st.floats(0, 500), st.floats(-5, -0.1),
                                                       st.text(max_size=2)))))
        if data.draw(st.integers(0, 5)) == 0:
            k = data.draw(st.sampled_from([1, 2]))
            region[k] = (region[k][0], data.draw(st.one_of(st.just(1e4), st.just(math.inf),
                                                           st.text(max_size=2))))
        doc.table("array", "region", region, index=i)
        for key, v in region:
            if key == "colour" and v not in MODEL_COLOURS:
                bad.add(("region", i, key))
            if key in ("x", "y") and not (isinstance(v, float) and abs(v) <= 1000):
                bad.add(("region", i, key))
            if key == "area" and not (isinstance(v, float) and v >= 0):
                bad.add(("region", i, key))
    text = doc.render(comments)
    try:
        model = parse_model(parse_toml(text, "centrifuge.toml"), MODEL_COLOURS)
    except InputError as err:
        lines = {p.line for p in err.problems}
        assert bad or n < 3, err
        for key in bad:
            line = doc.line.get(key, 1)
            assert line in lines, (key, err)
    else:
        assert not bad and n >= 3
        assert [(p.x, p.y) for p in model.points] == [(float(x), float(y)) for x, y in points]
    run("model", text.encode())
