"""The token file: one secret per named client of the daemon.

Every client of the daemon (the process control system, each operator, a
read-only display) has a name, a role and a token. The daemon writes the file
on its first start, with a token for ``pcs`` and one for ``operator``,
readable and writable only by its owner (mode 0600), and refuses to use a
file that others may read. The format, one client a line::

    # comment
    NAME  ROLE  TOKEN

``NAME`` is letters, digits and ``._@-``; ``ROLE`` one of :data:`ROLES`;
``TOKEN`` at least 16 characters of ``A-Z a-z 0-9 - _`` (the daemon makes
43, 256 random bits). The record names the client in every entry it asks
for (``who``). Lines are added with ``labbot token add NAME --role ROLE``; a
running daemon reads the file again when it changes.
"""

from __future__ import annotations

import os
import re
import secrets
import stat
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from labbot_core.errors import InputError, Problem

__all__ = ["DEFAULT_CLIENTS", "ROLES", "ClientToken", "TokenFile", "new_token"]

#: operator: may control, and acknowledge, confirm, restock, pause and abort at any time;
#: pcs: the process control system, may control; observer: reads and subscribes only
ROLES = ("operator", "pcs", "observer")
#: the clients of a token file generated on first start
DEFAULT_CLIENTS = (("pcs", "pcs"), ("operator", "operator"))

_NAME = re.compile(r"^[A-Za-z0-9._@-]{1,64}$")
_TOKEN = re.compile(r"^[A-Za-z0-9_-]{16,256}$")

_HEADER = """\
# LabBot daemon tokens. Keep this file private (mode 0600): a token lets its
# holder act on the robot under the client's name. One client a line:
#   NAME  ROLE  TOKEN
# ROLE: operator (may control; acknowledges, confirms, restocks, pauses and aborts
# at any time), pcs (the process control system: may control), observer (reads
# and subscribes only). Add a client: labbot token add NAME --role ROLE
"""


def new_token() -> str:
    """A fresh token: 256 random bits, URL-safe base64 (43 characters)."""
    return secrets.token_urlsafe(32)


@dataclass(frozen=True)
class ClientToken:
    """One client of the daemon: its name, its role and its secret."""

    name: str
    role: str
    token: str = ""

    def __repr__(self) -> str:  # never print a secret by accident
        return f"ClientToken({self.name!r}, {self.role!r})"


class TokenFile:
    """The clients of a token file (see the module docstring)."""

    def __init__(self, path: Path, clients: Iterable[ClientToken], stamp: tuple = ()) -> None:
        self.path = path
        self.clients = list(clients)
        self._stamp = stamp

    # -- reading ------------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path, *, private: bool = True) -> TokenFile:
        """Read ``path``; ``private`` refuses a file that others may read or write."""
        path = Path(path)
        try:
            st = path.stat()
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise InputError.single(path, None, "no such token file (the daemon writes it "
                                    "on its first start; or give --token-file)") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError.single(path, None, f"cannot read the token file: {exc}") from None
        if private and st.st_mode & 0o077:
            raise InputError.single(path, None, f"the token file may be read or written by "
                                    f"others (mode {stat.S_IMODE(st.st_mode):04o}); "
                                    f"make it private: chmod 600 {path}")
        return cls(path, cls._parse(path, text), (st.st_mtime_ns, st.st_size, st.st_ino))

    @staticmethod
    def _parse(path: Path, text: str) -> list[ClientToken]:
        clients: list[ClientToken] = []
        problems: list[Problem] = []
        names: dict[str, int] = {}
        tokens: dict[str, int] = {}
        # lines end at \n only (read_text turned \r\n and \r into \n): str.splitlines()
        # also splits at \x1c-\x1e, \x85, \u2028... and would shift later line numbers
        for n, raw in enumerate(text.split("\n"), 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.split()
            if len(parts) != 3:
                problems.append(Problem(str(path), n, f"expected NAME ROLE TOKEN, got "
                                        f"{len(parts)} field(s)"))
                continue
            name, role, token = parts
            if not _NAME.match(name):
                problems.append(Problem(str(path), n, f"client name {name!r}: expected 1 to "
                                        "64 letters, digits or ._@-"))
            elif name in names:
                problems.append(Problem(str(path), n, f"client {name!r} again (first on line "
                                        f"{names[name]})"))
            if role not in ROLES:
                problems.append(Problem(str(path), n, f"role {role!r}: expected one of "
                                        + ", ".join(ROLES)))
            if not _TOKEN.match(token):
                problems.append(Problem(str(path), n, "token: expected 16 to 256 characters "
                                        "of A-Z a-z 0-9 - _"))
            elif token in tokens:
                problems.append(Problem(str(path), n, f"the same token as line {tokens[token]}"))
            names.setdefault(name, n)
            tokens.setdefault(token, n)
            clients.append(ClientToken(name, role, token))
        if problems:
            raise InputError(problems)
        return clients

    @classmethod
    def open_or_create(cls, path: str | Path) -> tuple[TokenFile, bool]:
        """The token file at ``path``, written first if there is none; True if written."""
        path = Path(path)
        if path.exists():
            return cls.load(path), False
        return cls.create(path), True

    @classmethod
    def create(cls, path: str | Path,
               clients: Iterable[tuple[str, str]] = DEFAULT_CLIENTS) -> TokenFile:
        """Write a new token file (never over an existing one) with fresh tokens."""
        path = Path(path)
        made = [ClientToken(name, role, new_token()) for name, role in clients]
        stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%SZ")
        body = f"{_HEADER}# generated {stamp}\n" + "".join(
            f"{c.name:<12} {c.role:<9} {c.token}\n" for c in made)
        try:
            path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            raise InputError.single(path, None, "a token file is already there") from None
        except OSError as exc:
            raise InputError.single(path, None, f"cannot write the token file: {exc}") from None
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(body)
        return cls.load(path)

    def changed(self) -> bool:
        """True if the file on disk is not the one read (written since, or replaced)."""
        try:
            st = self.path.stat()
        except OSError:
            return False
        return (st.st_mtime_ns, st.st_size, st.st_ino) != self._stamp

    # -- using --------------------------------------------------------------------------
    def check(self, token: str, name: str | None = None) -> ClientToken | None:
        """The client whose token is ``token`` (and whose name is ``name``, if given).

        Compares with every client's token in constant time, so the answer's
        timing says nothing about how close a guess was.
        """
        found = None
        given = token.encode("utf-8", "replace")
        for c in self.clients:
            if secrets.compare_digest(given, c.token.encode()) and found is None:
                found = c
        if found is not None and name is not None and found.name != name:
            return None
        return found

    def get(self, name: str) -> ClientToken:
        """The client called ``name``."""
        for c in self.clients:
            if c.name == name:
                return c
        known = ", ".join(c.name for c in self.clients) or "none"
        raise InputError.single(self.path, None, f"no client {name!r} in the token file "
                                f"(clients: {known})")

    def add(self, name: str, role: str) -> ClientToken:
        """Append a client with a fresh token (the file stays private)."""
        if not _NAME.match(name):
            raise InputError(f"client name {name!r}: expected 1 to 64 letters, digits or ._@-")
        if role not in ROLES:
            raise InputError(f"role {role!r}: expected one of {', '.join(ROLES)}")
        if any(c.name == name for c in self.clients):
            raise InputError.single(self.path, None, f"there is a client {name!r} already")
        client = ClientToken(name, role, new_token())
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(f"{client.name:<12} {client.role:<9} {client.token}\n")
        self.clients.append(client)
        st = self.path.stat()
        self._stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
        return client
