"""Hypothesis, structure-aware: valid-looking scripts, transforms, sequences and tables with
random mutations, through the same fuzz targets and the parsers' own entry points.

The oracles: nothing but the documented errors (the targets check that); a problem only on
a line that was mutated; every line that was not mutated parses as it does alone, with the
values an independent computation gives (units, degrees to radians); the tables read back as
generated, and a planted mistake is reported on its line.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from labbot_core.hw.arm import Transform
from labbot_core.planning import DEVICE_KINDS
from labbot_core.script.parser import parse_line, parse_script
from labbot_core.script.sequence import parse_sequence
from labbot_core.script.transforms import parse_transforms
from labbot_core.statemachine.tables import parse_attributes, parse_functions
from tests.fuzz_targets import pack_files, run, statement_numbers

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

#: words the parsers read as keywords where a name could stand
KEYWORDS = {"REQUIRES", "CHANGES", "CTRL", "ABORT", "WAIT"}
TRSF = st.from_regex(r"[A-Z][A-Z0-9_]{0,5}", fullmatch=True).filter(
    lambda s: s not in KEYWORDS | {"I"})
NAME = st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,7}", fullmatch=True).filter(
    lambda s: s.upper() not in KEYWORDS)
#: whitespace between tokens: spaces, tabs, and characters str.splitlines() would break at
SPACE = st.sampled_from([" ", "  ", "\t", " \x1e ", " \u2028 ", " \x85 ", " \x0c "])
LENGTH_UNITS = {"": 1.0, "m": 1.0, "cm": 0.01, "mm": 0.001}
ANGLE_UNITS = {"": math.pi / 180.0, "deg": math.pi / 180.0, "rad": 1.0}


def number(lo: float = -1e4, hi: float = 1e4) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False).map(lambda v: float(f"{v:.6g}"))


@st.composite
def quantity(draw, units: dict[str, float]) -> tuple[str, float]:
    """A number with a unit as written, and its value in program units."""
    v = draw(number())
    unit = draw(st.sampled_from(sorted(units)))
    return f"{v:g}{unit}", v * units[unit]


@st.composite
def poseq(draw) -> str:
    terms = draw(st.lists(st.tuples(TRSF, st.booleans()), min_size=1, max_size=4))
    sep = draw(st.sampled_from(["*", " * ", "  *\t"]))
    return sep.join(f"{n}^-1" if inv else n for n, inv in terms)


@st.composite
def script_line(draw) -> tuple[str, str, tuple[float, ...] | None]:
    """``(line, command, values)``: one valid command line; ``values`` where they are known."""
    kind = draw(st.integers(0, 13))
    if kind == 0:
        text, value = draw(quantity(LENGTH_UNITS))
        return f"mobile forward {text}", "mobile forward", (value,)
    if kind == 1:
        v = draw(st.floats(0.01, 10.0).map(lambda v: float(f"{v:.4g}")))
        return f"pushspeed {v:g}", "pushspeed", (v,)
    if kind == 2:
        n = draw(st.sampled_from([3, 6]))
        xyz = [draw(quantity(LENGTH_UNITS)) for _ in range(3)]
        rot = [draw(quantity(ANGLE_UNITS)) for _ in range(n - 3)]
        words = " ".join(t for t, _v in xyz + rot)
        values = tuple(v for _t, v in xyz + rot) + (0.0,) * (6 - n)
        cmd = draw(st.sampled_from(["settrsf", "newtrsf"]))
        return f"{cmd} {draw(TRSF)} {words}", cmd, values
    if kind == 3:
        return f"move {draw(poseq())}", "move", None
    if kind == 4:
        return f"movej {draw(poseq())}", "movej", None
    if kind == 5:
        word = draw(st.sampled_from(["open", "close", "popspeed", "arm start", "arm stop"]))
        return word, "", None
    if kind == 6:
        pairs = draw(st.lists(st.tuples(NAME, NAME), min_size=1, max_size=3))
        req = ", ".join(f"{a}={b}" for a, b in pairs)
        return f"checkstate REQUIRES {req}", "checkstate", None
    if kind == 7:
        comp = draw(st.sampled_from(["fx", "fy", "fz"]))
        op = draw(st.sampled_from(["<", "<=", ">", ">="]))
        limit = draw(number(-50, 50))
        return f"fmove CTRL {comp} {op} {limit:g} {draw(poseq())}", "fmove", (limit,)
    if kind == 8:
        text, value = draw(quantity(LENGTH_UNITS))
        return (f"callif TRANS {draw(TRSF)} < {text} {draw(NAME)}", "callif", (value,))
    if kind == 9:
        flag = draw(st.sampled_from(["free", "full"]))
        return (f"selectslot {draw(st.sampled_from(DEVICE_KINDS))} {flag} {draw(TRSF)}",
                "selectslot", None)
    if kind == 10:
        return f"call {draw(NAME)}", "call", None
    if kind == 11:
        return f"mobile move {draw(st.sampled_from(DEVICE_KINDS))}", "mobile move", None
    if kind == 12:
        return f"circle {draw(TRSF)} {draw(TRSF)} {draw(TRSF)} {draw(poseq())}", "circle", None
    return f"multtrsf {draw(TRSF)} {draw(TRSF)}", "multtrsf", None


#: characters a mutation inserts (never a \n or \r: the line structure is the oracle's)
ODD = st.sampled_from([*"#=*,()<>^-+.e09aZ_ ;:!$%&'\"\\/@|~`", "\x00", "\x1e", "\x85", "\u2028",
                       "\u00e9", "\t", "1e999", "5xyz", "^-1", "REQUIRES"])


@st.composite
def mutate(draw, line: str) -> str:
    how = draw(st.integers(0, 4))
    i = draw(st.integers(0, len(line)))
    if how == 0:
        return line[:i] + draw(ODD) + line[i:]
    if how == 1:
        return line[:i] + line[i + 1:]
    if how == 2:
        return line[:i]
    words = line.split(" ")
    k = draw(st.integers(0, len(words) - 1))
    if how == 3:
        words[k] = draw(ODD)
    else:
        words.insert(k, draw(ODD))
    return " ".join(words)


@st.composite
def mutated_script(draw) -> tuple[list[str], list[tuple[str, tuple | None] | None]]:
    """Lines of a script and, for each, (command, values) if it was left valid, else None."""
    lines: list[str] = []
    truth: list[tuple[str, tuple | None] | None] = []
    for _ in range(draw(st.integers(1, 12))):
        extra = draw(st.integers(0, 9))
        if extra == 0:
            lines.append(draw(st.sampled_from(["", "   ", "# a comment \x1e\u2028", "\t# x"])))
            truth.append(("", None))
            continue
        text, cmd, values = draw(script_line())
        text = text.replace(" ", draw(SPACE))
        if draw(st.integers(0, 3)) == 0:
            lines.append(draw(mutate(text)))
            truth.append(None)
        else:
            comment = draw(st.sampled_from(["", "  # note", "\t#\u2028 x"]))
            lines.append(text + comment)
            truth.append((cmd or text.split()[0], values))
    return lines, truth


@SETTINGS
@given(mutated_script(), st.sampled_from(["\n", "\r\n"]))
def test_mutated_scripts_fail_only_on_mutated_lines(script, newline):
    lines, truth = script
    text = newline.join(lines) + newline
    parsed, problems = parse_script(text, "fuzz.seq")
    by_line = {s.line: s for s in parsed.statements}
    for p in problems:
        assert truth[p.line - 1] is None, (p, lines[p.line - 1])
        assert p.file == "fuzz.seq" and p.column is not None and p.column >= 1
    for lineno, (line, want) in enumerate(zip(lines, truth, strict=True), start=1):
        alone = parse_line(line) if want is not None else None
        if want is None:
            continue
        cmd, values = want
        if cmd == "":
            assert lineno not in by_line
            continue
        st_ = by_line[lineno]
        assert st_.command.startswith(cmd.split()[0]) and st_.args == alone[1]
        if values is not None:
            got = list(statement_numbers(st_.args))
            assert np.allclose(got, values, rtol=1e-12, atol=0.0), (line, got, values)
    # the same text as a file, through the fuzz target (file, line range, finiteness)
    run("script", text.encode())


@SETTINGS
@given(st.binary(max_size=300))
def test_arbitrary_bytes_as_a_script_file(data):
    run("script", data)


@st.composite
def transform_file(draw) -> tuple[list[str], dict[str, tuple[float, ...]], set[int]]:
    names = draw(st.lists(TRSF.filter(lambda n: n != "HERE"), min_size=1, max_size=8,
                          unique=True))
    lines: list[str] = []
    want: dict[str, tuple[float, ...]] = {}
    mutated: set[int] = set()
    for name in names:
        if draw(st.integers(0, 4)) == 0:
            lines.append(draw(st.sampled_from(["", "# name x y z rx ry rz", "  # \u2028"])))
        n = draw(st.sampled_from([3, 6]))
        xyz = [draw(quantity(LENGTH_UNITS)) for _ in range(3)]
        rot = [draw(quantity(ANGLE_UNITS)) for _ in range(n - 3)]
        line = draw(SPACE).join([name, *(t for t, _v in xyz + rot)])
        if draw(st.integers(0, 4)) == 0:
            lines.append(draw(mutate(line)))
            mutated.add(len(lines))
        else:
            lines.append(line)
            want[name] = tuple(v for _t, v in xyz + rot) + (0.0,) * (6 - n)
    return lines, want, mutated


@SETTINGS
@given(transform_file())
def test_transform_files_read_back_with_independent_values(generated):
    lines, want, mutated = generated
    found, problems = parse_transforms("\n".join(lines) + "\n", "fuzz.trsf")
    for p in problems:
        # a mutation can also make a name that a later, clean line then defines again
        assert p.line in mutated or "defined twice" in p.message, p
    for name, values in want.items():
        if name not in found:  # taken by an earlier mutated line of the same name
            assert any(p.line in mutated or "defined twice" in p.message for p in problems)
            continue
        expected = Transform.from_coords(*values).m
        assert np.allclose(found[name].value.m, expected, rtol=1e-12, atol=1e-12)
    run("transforms", ("\n".join(lines) + "\n").encode())


@st.composite
def sequence_file(draw) -> tuple[str, list[tuple[int, str, float | None]], set[int]]:
    lines: list[str] = []
    steps: list[tuple[int, str, float | None]] = []
    bad: set[int] = set()
    for _ in range(draw(st.integers(1, 10))):
        kind = draw(st.integers(0, 4))
        pad = draw(st.sampled_from(["", "  ", "\t"]))
        note = draw(st.sampled_from(["", "  # why", " #\u2028"]))
        if kind == 0:
            lines.append(pad + note)
            continue
        name = draw(NAME)
        if kind == 1:
            lines.append(f"{pad}{name}{note}")
            steps.append((len(lines), name, None))
            continue
        secs = draw(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                              st.integers(-5, 10**6).map(float)))
        text = draw(st.sampled_from([repr(secs), f"{secs:g}"]))
        if kind == 2 and not math.isnan(secs):
            text = text.replace("inf", "1e999")
        lines.append(f"{pad}wait {name} {text}{note}")
        value = float(text) if _is_float(text) else math.nan
        if math.isfinite(value) and value >= 0:
            steps.append((len(lines), name, value))
        else:
            bad.add(len(lines))
    return "\n".join(lines) + "\n", steps, bad


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@SETTINGS
@given(sequence_file())
def test_sequences_and_their_waits(generated):
    text, steps, bad = generated
    try:
        got = parse_sequence(text, "sequence.txt")
    except Exception as exc:
        lines = {p.line for p in exc.problems}
        assert lines == bad or (not steps and not bad and lines == {None}), exc
    else:
        assert not bad
        assert [(s.line, s.name, s.seconds) for s in got] == steps
    run("sequence", text.encode())


# -- the state machine's tables ------------------------------------------------------

@st.composite
def tables(draw):
    """Attribute and function lines, and what they declare."""
    names = draw(st.lists(st.from_regex(r"[a-z][a-z0-9_]{0,6}", fullmatch=True).filter(
        lambda n: n not in ("holding", "requires", "changes")), max_size=5, unique=True))
    attrs = {"holding": ("safety", ("false", "charger", "sampler"))}
    for n in names:
        values = draw(st.lists(st.from_regex(r"[a-z][a-z0-9]{0,5}", fullmatch=True).filter(
            lambda v: v != "unknown"), min_size=2, max_size=4, unique=True))
        attrs[n] = (draw(st.sampled_from(["safety", "reasonability"])), tuple(values))
    a_lines = ["# attribute  class  initial  values"]
    initial = {}
    for n, (kind, values) in attrs.items():
        initial[n] = draw(st.sampled_from(values))
        a_lines.append(draw(SPACE).join([n, kind, initial[n], *values]))
    f_lines = ["# function conditions"]
    rules = {}
    for fname in draw(st.lists(st.from_regex(r"[A-Z][A-Za-z0-9]{0,8}", fullmatch=True).filter(
            lambda n: n.upper() not in ("REQUIRES", "CHANGES")), max_size=5, unique=True)):
        req = draw(st.dictionaries(st.sampled_from(sorted(attrs)), st.integers(0, 3),
                                   max_size=3))
        chg = draw(st.dictionaries(st.sampled_from(sorted(attrs)), st.integers(0, 3),
                                   min_size=1, max_size=3))
        req = {a: attrs[a][1][i % len(attrs[a][1])] for a, i in req.items()}
        chg = {a: attrs[a][1][i % len(attrs[a][1])] for a, i in chg.items()}
        sep = draw(st.sampled_from([", ", " ", ",  "]))
        parts = []
        if req:
            parts.append("REQUIRES " + sep.join(f"{a}={v}" for a, v in req.items()))
        parts.append("CHANGES " + sep.join(f"{a}={v}" for a, v in chg.items()))
        if draw(st.booleans()) and len(parts) == 2:
            f_lines += [f"{fname} {parts[0]}", f"    {parts[1]}"]
        else:
            f_lines.append(f"{fname} {' '.join(parts)}")
        rules[fname] = (req, chg)
    return a_lines, f_lines, attrs, initial, rules


@SETTINGS
@given(tables())
def test_generated_tables_read_back(generated):
    a_lines, f_lines, attrs, initial, rules = generated
    got_attrs, problems = parse_attributes("\n".join(a_lines) + "\n", "attributes.txt")
    assert problems == []
    assert {n: (a.kind, a.values) for n, a in got_attrs.items()} == attrs
    assert {n: a.initial for n, a in got_attrs.items()} == initial
    got, problems = parse_functions("\n".join(f_lines) + "\n", "functions.txt", got_attrs)
    assert problems == []
    assert {n: (dict(r.requires), dict(r.changes)) for n, r in got.items()} == rules


#: planted mistakes: (file, how to change a line, the words of the expected message)
PLANTS = [
    ("a", lambda words: [words[0], "physical", *words[2:]], "expected safety or reasonability"),
    ("a", lambda words: [*words[:2], "nowhere", *words[3:]], "is not one of its values"),
    ("a", lambda words: [*words, words[-1]], "listed twice"),
    ("a", lambda words: [*words, "unknown"], "reserved"),
    ("a", lambda words: words[:3], "got 3 words"),
    ("f", lambda words: [words[0], "REQUIRES", "nosuch=yes", *words[1:]], "unknown attribute"),
    ("f", lambda words: [words[0], "CHANGES", "holding=flying"], "is not a value of holding"),
    ("f", lambda words: [words[0], "WANTS", "holding=false"], "expected REQUIRES or CHANGES"),
    ("f", lambda words: [words[0], "CHANGES", "holding"], "expected '=' after 'holding'"),
]


@SETTINGS
@given(tables(), st.sampled_from(range(len(PLANTS))), st.data())
def test_a_planted_table_mistake_is_reported_on_its_line(generated, plant, data):
    a_lines, f_lines, *_ = generated
    which, change, words_expected = PLANTS[plant]
    lines = a_lines if which == "a" else f_lines
    candidates = [i for i, line in enumerate(lines) if line and not line[:1].isspace()
                  and not line.startswith("#")]
    if not candidates:
        lines.append("Extra CHANGES holding=false")
        candidates = [len(lines) - 1]
    i = data.draw(st.sampled_from(candidates))
    lines[i] = " ".join(change(lines[i].split()))
    files = {"attributes.txt": ("\n".join(a_lines) + "\n").encode(),
             "functions.txt": ("\n".join(f_lines) + "\n").encode()}
    attrs, a_problems = parse_attributes(files["attributes.txt"].decode(), "attributes.txt")
    _rules, f_problems = parse_functions(files["functions.txt"].decode(), "functions.txt",
                                         attrs)
    problems = a_problems if which == "a" else f_problems
    assert any(p.line == i + 1 and words_expected in p.message for p in problems), (
        lines[i], problems)
    run("tables", pack_files(files))
    run("check", pack_files(files))
