"""Named transforms (trsf) defined in text files, and their scopes while a script runs.

Every ``*.trsf`` file under ``scripts/transforms/`` holds lines of the form::

    # name        x       y       z        rx    ry    rz
    CENTRIFUGE    0.45    -0.10   0.25     0     0     -90
    GRASP         0       0       120mm

(metres and degrees unless a unit is given; the rotation is Rz Ry Rx; three
numbers mean no rotation). Names are unique across the files. ``I`` is the
identity and cannot be defined or changed.

While a function runs, the transforms read at its start form the global
scope; ``settrsf``/``multtrsf`` and the vision commands change them for the
rest of that invocation (the files are re-read at the next one). ``newtrsf``
creates a name local to the script that made it, gone when it returns.
``HERE`` is the tool's pose at the moment it is used (arm base frame), so
``move HERE * UP`` moves relative to where the arm is; it cannot be set.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from labbot_core.errors import Problem
from labbot_core.hw.arm import Transform
from labbot_core.script.parser import NAME_RE, _Fail, _Line, read_text, tokenize
from labbot_core.script.syntax import PosEq

__all__ = ["HERE_NAME", "IDENTITY_NAME", "RESERVED", "TRANSFORM_DIR", "NamedTransform", "Scope",
           "load_transforms", "parse_transforms"]

TRANSFORM_DIR = "transforms"
IDENTITY_NAME = "I"
#: the tool's pose now, in the arm base frame (read when used)
HERE_NAME = "HERE"
RESERVED = (IDENTITY_NAME, HERE_NAME)


_RESERVED_DOC = {IDENTITY_NAME: "the identity", HERE_NAME: "the tool's pose now"}


@dataclass(frozen=True)
class NamedTransform:
    name: str
    value: Transform
    file: str
    line: int


def parse_transforms(text: str, file: str) -> tuple[dict[str, NamedTransform], list[Problem]]:
    out: dict[str, NamedTransform] = {}
    problems: list[Problem] = []
    for lineno, line in enumerate(text.split("\n"), start=1):  # \n only, as in parse_script
        try:
            toks = tokenize(line)
            if not toks:
                continue
            first = toks[0]
            if first.kind != "name" or not NAME_RE.match(first.text):
                raise _Fail(first.column, f"expected a transform name, got {first.shown()}")
            name = first.text
            if name in RESERVED:
                raise _Fail(first.column, f"'{name}' is built in ({_RESERVED_DOC[name]}); it "
                            "cannot be defined")
            if name in out:
                raise _Fail(first.column, f"transform '{name}' defined twice (first on line "
                            f"{out[name].line})")
            p = _Line(toks, line, f"transform {name}")
            p.pos = 1
            if p.peek() is None or p.peek().kind != "number":  # type: ignore[union-attr]
                raise p.fail("coordinates x y z [rx ry rz]")
            c = p.coords()
            p.end()
            out[name] = NamedTransform(name, Transform.from_coords(*c.values), file, lineno)
        except _Fail as f:
            problems.append(Problem(file, lineno, f.message, f.column))
    return out, problems


def load_transforms(root: Path) -> tuple[dict[str, NamedTransform], list[Problem]]:
    """Every named transform under ``root/transforms``; duplicates across files are problems."""
    out: dict[str, NamedTransform] = {}
    problems: list[Problem] = []
    base = root / TRANSFORM_DIR
    if not base.is_dir():
        return out, problems
    for path in sorted(base.rglob("*.trsf")):
        try:
            text = read_text(path)
        except Exception as exc:  # ScriptSyntaxError
            problems += list(getattr(exc, "problems", ()))
            continue
        found, more = parse_transforms(text, str(path))
        problems += more
        for name, nt in found.items():
            if name in out:
                first = out[name]
                problems.append(Problem(str(path), nt.line, f"transform '{name}' is also defined "
                                        f"in {first.file}:{first.line}", 1))
                continue
            out[name] = nt
    return out, problems


class Scope:
    """The transforms visible to one running script: its own ``newtrsf`` names, then globals."""

    def __init__(self, globals_: dict[str, Transform],
                 here: Callable[[], Transform] | None = None) -> None:
        self.globals = globals_
        self.here = here
        self.locals: dict[str, Transform] = {}

    def child(self) -> Scope:
        """The scope of a sub-script: the same globals, no locals."""
        return Scope(self.globals, self.here)

    def get(self, name: str) -> Transform:
        if name == IDENTITY_NAME:
            return Transform.identity()
        if name == HERE_NAME and self.here is not None:
            return self.here()
        if name in self.locals:
            return self.locals[name]
        return self.globals[name]

    def set(self, name: str, value: Transform) -> None:
        if name in self.locals:
            self.locals[name] = value
        else:
            self.globals[name] = value

    def new(self, name: str, value: Transform) -> None:
        self.locals[name] = value

    def evaluate(self, eq: PosEq) -> Transform:
        out = Transform.identity()
        for t in eq.terms:
            v = self.get(t.name)
            out = out @ (v.inverse() if t.inverse else v)
        return out

    def split(self, eq: PosEq, name: str) -> tuple[Transform, Transform, Transform]:
        """``(left, trsf, right)`` of ``eq`` around its one term ``name``."""
        left, right = Transform.identity(), Transform.identity()
        seen = False
        for t in eq.terms:
            v = self.get(t.name)
            v = v.inverse() if t.inverse else v
            if t.name == name and not t.inverse and not seen:
                seen = True
                continue
            if seen:
                right = right @ v
            else:
                left = left @ v
        return left, self.get(name), right
