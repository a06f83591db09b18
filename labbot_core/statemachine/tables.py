"""The state machine's tables as staff write them: attributes and REQUIRES/CHANGES.

Two plain-text files in the scripts directory (the paper's "ASCII text in the
central database"), re-read on every invocation:

``attributes.txt`` declares each attribute, one per line::

    # attribute        class          initial   values
    holding            safety         charger   false charger sampler pipette ...
    tubeempty          reasonability  true      true false

``safety`` attributes (physical states) are always enforced;
``reasonability`` ones (derived from past actions, not observable) can be
relaxed by configuration. The value ``unknown`` is reserved: it is what an
attribute becomes when a function that would have changed it fails.

``functions.txt`` gives each high-level function its REQUIRES and CHANGES
lists; a function's entry may continue on indented lines::

    # function        conditions
    PickTubeStorage   REQUIRES holding=false, gripper=empty
                      CHANGES  gripper=nunc, tubeempty=true, barcode=false

Commas between the pairs are optional. A function that does not name
``holding`` in its REQUIRES requires ``holding=false`` (the hold/take rule:
every action but a "take" needs the robot out of contact with any device).
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from labbot_core.errors import InputError, Problem

__all__ = [
    "ATTRIBUTES_FILE",
    "FUNCTIONS_FILE",
    "HOLDING",
    "NOT_HOLDING",
    "REASONABILITY",
    "SAFETY",
    "UNKNOWN",
    "Attribute",
    "FunctionRule",
    "Tables",
    "TablesError",
    "load_tables",
    "parse_attributes",
    "parse_functions",
]

ATTRIBUTES_FILE = "attributes.txt"
FUNCTIONS_FILE = "functions.txt"

SAFETY = "safety"
REASONABILITY = "reasonability"
#: the value of an attribute whose physical state nobody knows
UNKNOWN = "unknown"
#: the contact attribute of the hold/take rule and its out-of-contact value
HOLDING = "holding"
NOT_HOLDING = "false"

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_TOKEN = re.compile(r"\s*(?:(?P<comment>#.*)|(?P<name>[A-Za-z_][A-Za-z0-9_]*)|(?P<eq>=)"
                    r"|(?P<comma>,)|(?P<other>\S+))")


class TablesError(InputError):
    """A state-machine table that cannot be read."""


@dataclass(frozen=True)
class Attribute:
    """One attribute: its class, initial value and the values it may take."""

    name: str
    kind: str                  # SAFETY or REASONABILITY
    initial: str
    values: tuple[str, ...]
    file: str = ""
    line: int | None = None

    @property
    def safety(self) -> bool:
        return self.kind == SAFETY


@dataclass(frozen=True)
class FunctionRule:
    """A high-level function's pre-conditions (REQUIRES) and results (CHANGES)."""

    name: str
    requires: Mapping[str, str]
    changes: Mapping[str, str]
    file: str = ""
    line: int | None = None
    #: column of each attribute named, for messages
    columns: Mapping[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class Tables:
    attributes: Mapping[str, Attribute]
    functions: Mapping[str, FunctionRule]

    def initial_state(self) -> dict[str, str]:
        return {a.name: a.initial for a in self.attributes.values()}


def _tokens(text: str) -> list[tuple[str, str, int]]:
    out = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            break
        kind = m.lastgroup or ""
        if kind == "comment":
            break
        out.append((kind, m.group(kind), m.start(kind) + 1))
        pos = m.end()
    return out


def _lines(text: str) -> list[str]:
    """The lines of a table: they end at ``\\n`` only, as editors count them (``str.splitlines``
    also splits at ``\\x1c``-``\\x1e``, ``\\x85``, ``\\u2028``... and would shift later line
    numbers)."""
    return text.split("\n")


def _suggest(word: str, known: list[str]) -> str:
    close = difflib.get_close_matches(word, known, n=1)
    return f" (did you mean '{close[0]}'?)" if close else f" (known: {', '.join(known)})"


def parse_attributes(text: str, file: str) -> tuple[dict[str, Attribute], list[Problem]]:
    attrs: dict[str, Attribute] = {}
    problems: list[Problem] = []
    for lineno, line in enumerate(_lines(text), start=1):
        toks = _tokens(line)
        if not toks:
            continue
        bad = [t for t in toks if t[0] != "name"]
        if bad:
            problems.append(Problem(file, lineno, f"unexpected '{bad[0][1]}': expected names "
                                    "only (attribute class initial values...)", bad[0][2]))
            continue
        if len(toks) < 5:
            col = toks[-1][2] + len(toks[-1][1])
            problems.append(Problem(file, lineno, "expected: attribute class initial value value "
                                    f"[value...], got {len(toks)} words", col))
            continue
        (_, name, ncol), (_, kind, kcol), (_, initial, icol) = toks[:3]
        values = tuple(t[1] for t in toks[3:])
        if name in attrs:
            problems.append(Problem(file, lineno, f"attribute '{name}' declared twice (first on "
                                    f"line {attrs[name].line})", ncol))
            continue
        if kind not in (SAFETY, REASONABILITY):
            problems.append(Problem(file, lineno, f"class of '{name}': expected {SAFETY} or "
                                    f"{REASONABILITY}, got '{kind}'", kcol))
            continue
        if UNKNOWN in values:
            col = toks[3 + values.index(UNKNOWN)][2]
            problems.append(Problem(file, lineno, f"'{UNKNOWN}' is reserved for attributes "
                                    "nobody knows; do not list it as a value", col))
            continue
        dup = [v for i, v in enumerate(values) if v in values[:i]]
        if dup:
            col = toks[3 + len(values) - 1 - values[::-1].index(dup[0])][2]
            problems.append(Problem(file, lineno, f"value '{dup[0]}' of '{name}' listed twice",
                                    col))
            continue
        if initial not in values:
            problems.append(Problem(file, lineno, f"initial value '{initial}' of '{name}' is not "
                                    f"one of its values ({', '.join(values)})", icol))
            continue
        attrs[name] = Attribute(name, kind, initial, values, file, lineno)
    if attrs and HOLDING not in attrs:
        problems.append(Problem(file, None, f"no '{HOLDING}' attribute: the hold/take rule "
                                "needs it"))
    elif HOLDING in attrs and NOT_HOLDING not in attrs[HOLDING].values:
        a = attrs[HOLDING]
        problems.append(Problem(file, a.line, f"'{HOLDING}' must have the value '{NOT_HOLDING}' "
                                "(out of contact with every device)"))
    elif HOLDING in attrs and not attrs[HOLDING].safety:
        problems.append(Problem(file, attrs[HOLDING].line, f"'{HOLDING}' must be a safety "
                                "attribute"))
    return attrs, problems


def _pairs(toks: list[tuple[str, str, int]], i: int, keyword: str, file: str, lineno: int,
           problems: list[Problem], end_col: int) -> tuple[list[tuple[str, str, int, int]], int]:
    out: list[tuple[str, str, int, int]] = []
    while i < len(toks) and toks[i][0] == "name" and toks[i][1].upper() not in (
            "REQUIRES", "CHANGES"):
        name, col = toks[i][1], toks[i][2]
        if i + 2 >= len(toks) or toks[i + 1][0] != "eq" or toks[i + 2][0] != "name":
            nxt = toks[i + 1] if i + 1 < len(toks) else None
            if nxt is not None and nxt[0] == "eq":
                got = toks[i + 2] if i + 2 < len(toks) else None
                what = f"a value for '{name}'"
            else:
                got, what = nxt, f"'=' after '{name}'"
            shown = f"'{got[1]}'" if got else "end of line"
            problems.append(Problem(file, lineno, f"{keyword}: expected {what}, got {shown}",
                                    got[2] if got else end_col))
            return out, -1
        out.append((name, toks[i + 2][1], col, toks[i + 2][2]))
        i += 3
        if i < len(toks) and toks[i][0] == "comma":
            i += 1
    if not out:
        got = toks[i] if i < len(toks) else None
        problems.append(Problem(file, lineno, f"{keyword}: expected attribute=value, got "
                                + (f"'{got[1]}'" if got else "end of line"),
                                got[2] if got else end_col))
        return out, -1
    return out, i


def parse_functions(text: str, file: str, attrs: Mapping[str, Attribute]
                    ) -> tuple[dict[str, FunctionRule], list[Problem]]:
    """Parse ``functions.txt``; check every attribute and value against ``attrs``."""
    rules: dict[str, FunctionRule] = {}
    problems: list[Problem] = []
    # gather entries: a line starting in column 1 opens one, indented lines continue it
    entries: list[tuple[int, list[tuple[int, list[tuple[str, str, int]], int]]]] = []
    for lineno, line in enumerate(_lines(text), start=1):
        toks = _tokens(line)
        if not toks:
            continue
        end_col = len(line.split("#", 1)[0].rstrip()) + 1
        if line[:1].isspace():
            if not entries:
                problems.append(Problem(file, lineno, "an indented line continues a function "
                                        "entry, but none came before", toks[0][2]))
                continue
            entries[-1][1].append((lineno, toks, end_col))
        else:
            entries.append((lineno, [(lineno, toks, end_col)]))
    known = sorted(attrs)
    for first_line, lines in entries:
        kind, name, col = lines[0][1][0]
        if kind != "name" or not _NAME.match(name):
            problems.append(Problem(file, first_line, f"expected a function name, got '{name}'",
                                    col))
            continue
        if name in rules:
            problems.append(Problem(file, first_line, f"function '{name}' listed twice (first "
                                    f"on line {rules[name].line})", col))
            continue
        lists: dict[str, dict[str, str]] = {}
        columns: dict[str, int] = {}
        ok = True
        for k, (lineno, toks, end_col) in enumerate(lines):
            i = 1 if k == 0 else 0
            while ok and i < len(toks):
                kw = toks[i]
                if kw[0] != "name" or kw[1].upper() not in ("REQUIRES", "CHANGES"):
                    problems.append(Problem(file, lineno, f"{name}: expected REQUIRES or CHANGES,"
                                            f" got '{kw[1]}'", kw[2]))
                    ok = False
                    break
                key = kw[1].upper()
                if key in lists:
                    problems.append(Problem(file, lineno, f"{name}: {key} given twice", kw[2]))
                    ok = False
                    break
                pairs, i = _pairs(toks, i + 1, f"{name} {key}", file, lineno, problems, end_col)
                if i < 0:
                    ok = False
                    break
                lists[key] = {}
                for attr, value, acol, vcol in pairs:
                    a = attrs.get(attr)
                    if a is None:
                        problems.append(Problem(file, lineno, f"{name}: unknown attribute "
                                                f"'{attr}'{_suggest(attr, known)}", acol))
                        ok = False
                    elif value not in a.values:
                        problems.append(Problem(file, lineno, f"{name}: '{value}' is not a value"
                                                f" of {attr} ({', '.join(a.values)})", vcol))
                        ok = False
                    elif attr in lists[key]:
                        problems.append(Problem(file, lineno, f"{name}: {attr} named twice in "
                                                f"{key}", acol))
                        ok = False
                    else:
                        lists[key][attr] = value
                        columns.setdefault(attr, acol)
        if not ok:
            continue
        if not lists:
            problems.append(Problem(file, first_line, f"{name}: expected REQUIRES or CHANGES",
                                    lines[0][2]))
            continue
        rules[name] = FunctionRule(name, lists.get("REQUIRES", {}), lists.get("CHANGES", {}),
                                   file, first_line, columns)
    return rules, problems


def _read(path: Path) -> str | Problem:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return Problem(str(path), None, "no such file")
    except UnicodeDecodeError as exc:
        return Problem(str(path), None, f"not UTF-8 text ({exc.reason})")
    except OSError as exc:
        return Problem(str(path), None, f"cannot read: {exc.strerror}")


def load_tables_collect(root: str | Path) -> tuple[Tables, list[Problem]]:
    """Read ``attributes.txt`` and ``functions.txt`` under ``root``; problems returned."""
    base = Path(root)
    problems: list[Problem] = []
    attrs: dict[str, Attribute] = {}
    rules: dict[str, FunctionRule] = {}
    a_path, f_path = base / ATTRIBUTES_FILE, base / FUNCTIONS_FILE
    a_text = _read(a_path)
    if isinstance(a_text, Problem):
        problems.append(a_text)
    else:
        attrs, more = parse_attributes(a_text, str(a_path))
        problems += more
    f_text = _read(f_path)
    if isinstance(f_text, Problem):
        problems.append(f_text)
    else:
        rules, more = parse_functions(f_text, str(f_path), attrs)
        problems += more
    return Tables(attrs, rules), problems


def load_tables(root: str | Path) -> Tables:
    """Read the tables under ``root``; any problem raises :class:`TablesError` (all of them)."""
    tables, problems = load_tables_collect(root)
    if problems:
        raise TablesError(problems)
    return tables
