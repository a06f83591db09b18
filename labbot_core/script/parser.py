"""The parser of sequence scripts: one command per line, problems with line and column.

The grammar is in ``docs/SCRIPTS.md``. A script is read line by line: ``#``
starts a comment, blank lines are skipped, every other line is one command
of :data:`~labbot_core.script.commands.COMMANDS`. Command words are
case-insensitive; names (transforms, scripts, devices, colours) are not.

Numbers may carry a unit: lengths ``m`` (the default), ``cm``, ``mm``;
angles ``deg`` (the default) or ``rad``; forces ``N``, torques ``Nm``.

:func:`parse_script` returns the script and every problem found (a line with
a problem is left out, the next lines are still read), so ``labbot check``
reports them all at once; :func:`load_script` raises them as one
:class:`~labbot_core.errors.InputError`.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass
from pathlib import Path

from labbot_core.errors import InputError, Problem
from labbot_core.hw.force import COMPONENTS, ForceCondition
from labbot_core.script.commands import COMMANDS, GROUPS, SLOT_FLAGS
from labbot_core.script.syntax import (
    Assignment,
    Condition,
    Coords,
    Name,
    PosEq,
    Quantity,
    Script,
    Statement,
    Term,
)

__all__ = ["NAME_RE", "ScriptSyntaxError", "load_script", "parse_script", "read_text"]

NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

_TOKEN = re.compile(r"""
    (?P<ws>\s+)
  | (?P<comment>\#.*)
  | (?P<number>[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)(?P<unit>[A-Za-z]+)?
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op>\^-1|<=|>=|[*=<>(),])
""", re.VERBOSE)

_LENGTH = {"": 1.0, "m": 1.0, "cm": 0.01, "mm": 0.001}
_ANGLE = {"": math.pi / 180.0, "deg": math.pi / 180.0, "rad": 1.0}
_COMPARE = ("<", "<=", ">", ">=")


class ScriptSyntaxError(InputError):
    """A script (or a table, or a transform file) that cannot be read."""


@dataclass(frozen=True)
class Token:
    kind: str      # "name", "number", "op"
    text: str
    column: int
    number: float = 0.0
    unit: str = ""

    def shown(self) -> str:
        return f"'{self.text}'"


class _Fail(Exception):
    def __init__(self, column: int, message: str) -> None:
        super().__init__(message)
        self.column = column
        self.message = message


def tokenize(text: str) -> list[Token]:
    """The tokens of one line; raises :class:`_Fail` at a character no token starts with."""
    out: list[Token] = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            raise _Fail(pos + 1, f"unexpected character '{text[pos]}'")
        kind = m.lastgroup if m.lastgroup != "unit" else "number"
        if kind == "number" or m.group("number") is not None:
            out.append(Token("number", m.group(0), pos + 1, float(m.group("number")),
                             m.group("unit") or ""))
        elif kind == "name":
            out.append(Token("name", m.group(0), pos + 1))
        elif kind == "op":
            out.append(Token("op", m.group(0), pos + 1))
        elif kind == "comment":
            break
        pos = m.end()
    return out


class _Line:
    """A cursor over the tokens of one command line."""

    def __init__(self, tokens: list[Token], text: str, command: str = "") -> None:
        self.tokens = tokens
        self.text = text
        self.pos = 0
        self.command = command
        self.end_column = len(text.rstrip()) + 1

    def peek(self) -> Token | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def take(self) -> Token:
        tok = self.tokens[self.pos]
        self.pos += 1
        return tok

    def fail(self, expected: str, tok: Token | None = None) -> _Fail:
        tok = tok if tok is not None else self.peek()
        got = tok.shown() if tok is not None else "end of line"
        col = tok.column if tok is not None else self.end_column
        return _Fail(col, f"{self.command}: expected {expected}, got {got}")

    def is_op(self, op: str) -> bool:
        tok = self.peek()
        return tok is not None and tok.kind == "op" and tok.text == op

    def is_word(self, *words: str) -> bool:
        tok = self.peek()
        return tok is not None and tok.kind == "name" and tok.text.upper() in words

    # -- argument kinds ---------------------------------------------------------
    def name(self, what: str) -> Name:
        tok = self.peek()
        if tok is None or tok.kind != "name":
            raise self.fail(what)
        self.pos += 1
        return Name(tok.text, tok.column)

    def quantity(self, what: str, units: dict[str, float], unit: str) -> Quantity:
        tok = self.peek()
        if tok is None or tok.kind != "number":
            raise self.fail(what)
        if tok.unit not in units:
            known = ", ".join(u for u in units if u)
            if not known:
                raise _Fail(tok.column, f"{self.command}: expected {what} without a unit, "
                            f"got {tok.text}")
            raise _Fail(tok.column, f"{self.command}: unit '{tok.unit}' of {tok.text} is not "
                        f"one for {what} (use {known})")
        if not math.isfinite(tok.number):
            raise _Fail(tok.column, f"{self.command}: expected {what}, got {tok.text} (too "
                        "large for a number)")
        self.pos += 1
        return Quantity(tok.number * units[tok.unit], unit, tok.text, tok.column)

    def length(self, what: str = "a distance") -> Quantity:
        return self.quantity(what, _LENGTH, "m")

    def angle(self, what: str = "an angle") -> Quantity:
        return self.quantity(what, _ANGLE, "rad")

    def scale(self, what: str) -> Quantity:
        return self.quantity(what, {"": 1.0}, "")

    def poseq(self) -> PosEq:
        what = "a position equation (transform names joined by '*')"
        first = self.peek()
        terms: list[Term] = []
        while True:
            tok = self.peek()
            if tok is None or tok.kind != "name":
                raise self.fail(what if not terms else "a transform name after '*'")
            self.pos += 1
            inverse = self.is_op("^-1")
            if inverse:
                self.pos += 1
            terms.append(Term(tok.text, inverse, tok.column))
            if self.peek() is None:
                break
            if not self.is_op("*"):
                raise self.fail("'*' or end of line")
            self.pos += 1
        assert first is not None
        return PosEq(tuple(terms), first.column)

    def coords(self) -> Coords:
        start = self.peek()
        assert start is not None
        values: list[float] = []
        while (tok := self.peek()) is not None and tok.kind == "number":
            k = len(values)
            if k >= 6:
                raise _Fail(tok.column, f"{self.command}: expected at most 6 coordinates "
                            "(x y z rx ry rz), got a 7th")
            q = (self.length("a coordinate x, y or z") if k < 3
                 else self.angle("a rotation rx, ry or rz"))
            values.append(q.value)
        if len(values) not in (3, 6):
            tok = self.peek()
            raise _Fail(tok.column if tok is not None else self.end_column,
                        f"{self.command}: expected 3 or 6 coordinates (x y z [rx ry rz]), "
                        f"got {len(values)}")
        values += [0.0] * (6 - len(values))
        return Coords(tuple(values), start.column)  # type: ignore[arg-type]

    def condition(self) -> Condition:
        comp = self.peek()
        if comp is None or comp.kind != "name" or comp.text not in COMPONENTS:
            raise self.fail("a force condition such as 'fz < -8' (components: "
                            + ", ".join(COMPONENTS) + ")")
        self.pos += 1
        op = self.peek()
        if op is None or op.kind != "op" or op.text not in _COMPARE:
            raise self.fail("a comparison (<, <=, >, >=)")
        self.pos += 1
        unit = COMPONENTS[comp.text]
        q = self.quantity(f"a {'force in N' if unit == 'N' else 'torque in Nm'}",
                          {"": 1.0, unit: 1.0}, unit)
        return Condition(ForceCondition(comp.text, op.text, q.value), comp.column)

    def conditions(self) -> tuple[Condition, ...]:
        out = [self.condition()]
        while self.is_op(","):
            self.pos += 1
            out.append(self.condition())
        return tuple(out)

    def assignments(self, keyword: str) -> tuple[Assignment, ...]:
        out: list[Assignment] = []
        while (tok := self.peek()) is not None and tok.kind == "name" \
                and tok.text.upper() not in ("REQUIRES", "CHANGES"):
            self.pos += 1
            if not self.is_op("="):
                raise self.fail(f"'=' after the attribute '{tok.text}'")
            self.pos += 1
            val = self.peek()
            if val is None or val.kind != "name":
                raise self.fail(f"a value for '{tok.text}' (a name such as true, false, empty)")
            self.pos += 1
            out.append(Assignment(tok.text, val.text, tok.column, val.column))
            if self.is_op(","):
                self.pos += 1
        if not out:
            raise self.fail(f"attribute=value after {keyword}")
        return tuple(out)

    def end(self) -> None:
        tok = self.peek()
        if tok is not None:
            raise self.fail("end of line")


# -- commands ---------------------------------------------------------------------

def _checkstate(p: _Line) -> tuple[object, ...]:
    lists: dict[str, tuple[Assignment, ...]] = {}
    while p.is_word("REQUIRES", "CHANGES"):
        tok = p.take()
        key = tok.text.upper()
        if key in lists:
            raise _Fail(tok.column, f"checkstate: {key} given twice")
        lists[key] = p.assignments(key)
    if not lists:
        raise p.fail("REQUIRES or CHANGES")
    p.end()
    return (lists.get("REQUIRES", ()), lists.get("CHANGES", ()))


def _callif(p: _Line) -> tuple[object, ...]:
    if not p.is_word("TRANS", "ROT"):
        raise p.fail("TRANS or ROT")
    tok = p.take()
    kind = Name(tok.text.upper(), tok.column)
    trsf = p.name("a transform name")
    op = p.peek()
    if op is None or op.kind != "op" or op.text not in _COMPARE:
        raise p.fail("a comparison (<, <=, >, >=)")
    p.pos += 1
    limit = (p.length("a distance limit") if kind.text == "TRANS"
             else p.angle("an angle limit"))
    script = p.name("the name of the script to call")
    p.end()
    return (kind, trsf, Name(op.text, op.column), limit, script)


def _fmove(p: _Line) -> tuple[object, ...]:
    specs: dict[str, tuple[Condition, ...]] = {}
    while p.is_word("CTRL", "ABORT"):
        tok = p.take()
        key = tok.text.upper()
        if key in specs:
            raise _Fail(tok.column, f"fmove: {key} given twice")
        specs[key] = p.conditions()
    eq = p.poseq()
    return (specs.get("CTRL", ()), specs.get("ABORT", ()), eq)


def _set(p: _Line) -> tuple[object, ...]:
    trsf = p.name("a transform name")
    tok = p.peek()
    source: Coords | Name | None = None
    if tok is not None and tok.kind == "number":
        source = p.coords()
    elif tok is not None and tok.kind == "name":
        source = p.name("a transform name")
    p.end()
    return (trsf, source)


def _pushspeed(p: _Line) -> tuple[object, ...]:
    q = p.scale("a speed scale (a number such as 0.5)")
    if not q.value > 0.0:
        raise _Fail(q.column, f"pushspeed: expected a speed scale above 0, got {q.text}")
    p.end()
    return (q,)


def _selectslot(p: _Line) -> tuple[object, ...]:
    device = p.name("a device name")
    tok = p.peek()
    if tok is None or tok.kind != "name" or tok.text.lower() not in SLOT_FLAGS:
        raise p.fail("free or full")
    p.pos += 1
    flags = Name(tok.text.lower(), tok.column)
    trsf = p.name("a transform name")
    p.end()
    return (device, flags, trsf)


def _names(*what: str, poseq: bool = False):  # noqa: ANN202
    def parse(p: _Line) -> tuple[object, ...]:
        args: list[object] = [p.name(w) for w in what]
        if poseq:
            args.append(p.poseq())
        p.end()
        return tuple(args)
    return parse


def _length_arg(p: _Line) -> tuple[object, ...]:
    q = p.length("a distance in metres (may be negative)")
    p.end()
    return (q,)


_PARSERS = {
    "checkstate": _checkstate,
    "call": _names("the name of a script"),
    "callif": _callif,
    "open": _names(),
    "close": _names(),
    "pushspeed": _pushspeed,
    "popspeed": _names(),
    "move": _names(poseq=True),
    "movej": _names(poseq=True),
    "centerregion": _names("a colour name", "a transform name", poseq=True),
    "confirmmodel": _names("a device name", "a transform name"),
    "centermodel": _names("a device name", "a transform name", poseq=True),
    "fmove": _fmove,
    "selectslot": _selectslot,
    "settrsf": _set,
    "newtrsf": _set,
    "multtrsf": _names("a transform name", "a transform name"),
    "circle": _names("a transform name (the centre)", "a transform name (the sweep)",
                     "a transform name (the end)", poseq=True),
    "mobile move": _names("a device name"),
    "mobile forward": _length_arg,
    "arm start": _names(),
    "arm stop": _names(),
    "arm approach": _names(poseq=True),
    "arm retreat": _names(poseq=True),
}
assert set(_PARSERS) == set(COMMANDS)


def _command(p: _Line) -> str:
    tok = p.take()
    if tok.kind != "name":
        raise _Fail(tok.column, f"expected a command, got {tok.shown()}")
    word = tok.text.lower()
    if word in GROUPS:
        subs = GROUPS[word]
        p.command = word
        sub = p.peek()
        if sub is None or sub.kind != "name" or sub.text.lower() not in subs:
            raise p.fail(" or ".join(f"'{s}'" for s in subs))
        p.pos += 1
        return f"{word} {sub.text.lower()}"
    if word in COMMANDS:
        return word
    words = sorted({c.split()[0] for c in COMMANDS})
    close = difflib.get_close_matches(word, words, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else f" (commands: {', '.join(words)})"
    raise _Fail(tok.column, f"unknown command '{tok.text}'{hint}")


def parse_line(text: str) -> tuple[str, tuple[object, ...], int] | None:
    """Parse one line: ``(command, args, column)``, None for blank or comment lines."""
    tokens = tokenize(text)
    if not tokens:
        return None
    p = _Line(tokens, text)
    command = _command(p)
    p.command = command
    args = _PARSERS[command](p)
    return command, args, tokens[0].column


def parse_script(text: str, file: str | Path, name: str | None = None
                 ) -> tuple[Script, list[Problem]]:
    """Parse a whole script; the problems are returned, not raised."""
    path = Path(file)
    statements: list[Statement] = []
    problems: list[Problem] = []
    # lines end at \n only, as editors count them (str.splitlines also splits at
    # \x0b, \x0c, \x1c-\x1e, \x85, \u2028, \u2029 and would shift later line numbers)
    for lineno, line in enumerate(text.split("\n"), start=1):
        try:
            parsed = parse_line(line)
        except _Fail as f:
            problems.append(Problem(str(path), lineno, f.message, f.column))
            continue
        if parsed is None:
            continue
        command, args, column = parsed
        statements.append(Statement(command, args, lineno, column, line.strip()))
    return Script(name or path.stem, path, tuple(statements)), problems


def read_text(path: Path) -> str:
    """A text file's content; unreadable files raise :class:`ScriptSyntaxError`."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScriptSyntaxError([Problem(str(path), None, "no such file")]) from None
    except UnicodeDecodeError as exc:
        raise ScriptSyntaxError([Problem(str(path), None,
                                         f"not UTF-8 text ({exc.reason})")]) from None
    except OSError as exc:
        raise ScriptSyntaxError([Problem(str(path), None,
                                         f"cannot read: {exc.strerror}")]) from None


def load_script(path: str | Path) -> Script:
    """Read and parse a script file; every problem raised as one :class:`ScriptSyntaxError`."""
    p = Path(path)
    script, problems = parse_script(read_text(p), p)
    if problems:
        raise ScriptSyntaxError(problems)
    return script
