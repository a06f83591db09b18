"""TOML files with line numbers, so every problem can name file and line.

``tomllib`` parses but forgets where things were. :func:`load_toml` parses
with ``tomllib`` and also scans the text once to map each key path (tables,
array-of-table elements, keys, and the elements of multi-line arrays) to the
line it starts on. :meth:`TomlSource.line` answers the best line for a path,
falling back to the nearest enclosing item.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from labbot_core.errors import InputError, Problem

__all__ = ["PathPart", "TomlSource", "load_toml", "parse_toml"]

PathPart = str | int

_BARE = r"[A-Za-z0-9_-]+"
_QUOTED = r'"(?:[^"\\]|\\.)*"|\'[^\']*\''
_KEY = rf"(?:{_BARE}|{_QUOTED})(?:\s*\.\s*(?:{_BARE}|{_QUOTED}))*"
_ARRAY_HEADER = re.compile(rf"^\s*\[\[\s*({_KEY})\s*\]\]")
_TABLE_HEADER = re.compile(rf"^\s*\[\s*({_KEY})\s*\]")
_KEY_LINE = re.compile(rf"^\s*({_KEY})\s*=")
_KEY_PART = re.compile(rf"{_BARE}|{_QUOTED}")
_TOMLLIB_POS = re.compile(r"\(at line (\d+), column (\d+)\)")


def _basic_string(quoted: str) -> str:
    """A quoted key's text with its escapes decoded (``"\\u001f"`` is the key tomllib sees)."""
    if "\\" not in quoted:
        return quoted[1:-1]
    try:
        return tomllib.loads(f"k = {quoted}")["k"]
    except tomllib.TOMLDecodeError:  # tomllib parsed the whole file: cannot happen
        return quoted[1:-1]


def _split_key(key: str) -> list[str]:
    parts = []
    for m in _KEY_PART.finditer(key):
        p = m.group(0)
        if p[0] == "'":
            p = p[1:-1]
        elif p[0] == '"':
            p = _basic_string(p)
        parts.append(p)
    return parts


@dataclass
class TomlSource:
    """A parsed TOML document with the line of every key path."""

    file: str
    data: dict[str, Any]
    lines: dict[tuple[PathPart, ...], int] = field(default_factory=dict)

    def line(self, *path: PathPart) -> int | None:
        """The line where ``path`` (or its nearest recorded ancestor) starts."""
        p = tuple(path)
        while p:
            if p in self.lines:
                return self.lines[p]
            p = p[:-1]
        return None

    def problem(self, path: Sequence[PathPart], message: str) -> Problem:
        return Problem(self.file, self.line(*path), message)


class _Scanner:
    """Walks TOML text line by line, tracking strings and bracket depth."""

    def __init__(self) -> None:
        self.lines: dict[tuple[PathPart, ...], int] = {}
        self.table: tuple[PathPart, ...] = ()
        self.array_counts: dict[tuple[PathPart, ...], int] = {}
        # state of a value that spans lines
        self.depth = 0
        self.in_string: str | None = None  # '"', "'", '"""' or "'''"
        self.value_path: tuple[PathPart, ...] = ()
        self.element_index = -1
        self.expect_element = False

    def _resolve(self, parts: list[str]) -> tuple[PathPart, ...]:
        out: list[PathPart] = []
        for part in parts:
            out.append(part)
            key = tuple(out)
            if key in self.array_counts:
                out.append(self.array_counts[key] - 1)
        return tuple(out)

    def feed(self, lineno: int, text: str) -> None:
        pos = 0
        if self.depth == 0 and self.in_string is None:
            m = _ARRAY_HEADER.match(text)
            if m:
                parts = _split_key(m.group(1))
                prefix = self._resolve(parts[:-1])
                key = (*prefix, parts[-1])
                self.array_counts[key] = self.array_counts.get(key, 0) + 1
                self.table = (*key, self.array_counts[key] - 1)
                for k in range(1, len(key) + 1):
                    self.lines.setdefault(key[:k], lineno)
                self.lines[self.table] = lineno
                return
            m = _TABLE_HEADER.match(text)
            if m:
                self.table = self._resolve(_split_key(m.group(1)))
                for k in range(1, len(self.table) + 1):
                    self.lines.setdefault(self.table[:k], lineno)
                return
            m = _KEY_LINE.match(text)
            if not m:
                return
            self.value_path = (*self.table, *_split_key(m.group(1)))
            self.lines.setdefault(self.value_path, lineno)
            self.element_index = -1
            self.expect_element = False
            pos = m.end()
        self._scan_value(lineno, text, pos)

    def _scan_value(self, lineno: int, text: str, pos: int) -> None:
        n = len(text)
        while pos < n:
            if self.in_string is not None:
                close = self.in_string
                if len(close) == 1 and close == '"':
                    while pos < n and text[pos] != '"':
                        pos += 2 if text[pos] == "\\" else 1
                    if pos < n:
                        self.in_string = None
                    pos += 1
                    continue
                idx = text.find(close, pos)
                if idx < 0:
                    return
                self.in_string = None
                pos = idx + len(close)
                continue
            c = text[pos]
            if c == "#":
                return
            if c.isspace():
                pos += 1
                continue
            if self.depth == 1 and self.expect_element and c not in "],":
                self.element_index += 1
                self.lines.setdefault((*self.value_path, self.element_index), lineno)
                self.expect_element = False
            if text.startswith('"""', pos) or text.startswith("'''", pos):
                self.in_string = text[pos:pos + 3]
                pos += 3
            elif c in "\"'":
                self.in_string = c
                pos += 1
            elif c in "[{":
                self.depth += 1
                if self.depth == 1 and c == "[":
                    self.expect_element = True
                pos += 1
            elif c in "]}":
                self.depth = max(0, self.depth - 1)
                pos += 1
            elif c == ",":
                if self.depth == 1:
                    self.expect_element = True
                pos += 1
            else:
                pos += 1


def parse_toml(text: str, file: str = "<string>") -> TomlSource:
    """Parse TOML ``text``; a syntax error raises :class:`InputError` with line and column."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = _TOMLLIB_POS.search(msg)
        line = col = None
        if m:
            line, col = int(m.group(1)), int(m.group(2))
            msg = msg[: m.start()].strip()
        raise InputError([Problem(file, line, f"TOML syntax: {msg}", col)]) from None
    scanner = _Scanner()
    # lines end at \n only, as tomllib and editors count them (str.splitlines also splits
    # at \x1c-\x1e, \x85, \u2028... and would shift every later line number)
    for lineno, line_text in enumerate(text.split("\n"), start=1):
        scanner.feed(lineno, line_text)
    return TomlSource(file=file, data=data, lines=scanner.lines)


def load_toml(path: str | Path) -> TomlSource:
    """Read and parse a TOML file; unreadable or malformed files raise :class:`InputError`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError([Problem(str(p), None, "no such file")]) from None
    except IsADirectoryError:
        raise InputError([Problem(str(p), None, "is a directory, expected a TOML file")]) from None
    except UnicodeDecodeError as exc:
        raise InputError([Problem(str(p), None, f"not UTF-8 text ({exc.reason})")]) from None
    except OSError as exc:
        raise InputError([Problem(str(p), None, f"cannot read: {exc.strerror}")]) from None
    return parse_toml(text, str(p))
