"""The fuzz targets of the robot daemon (issue 8): its JSON-RPC line parser, its token file,
and a real :class:`RobotServer` sent arbitrary lines over a socket.

Registered in :data:`tests.fuzz_targets.TARGETS` as ``jsonrpc``, ``tokens`` and ``server``;
kept in a module of their own because the server target owns a robot (started once per
process, closed at exit). Like the rest of the registry, nothing of ``labbot_core`` is
imported before a target runs.

The documented errors are those of ``docs/PROTOCOL.md``:

* ``jsonrpc``: :func:`loads` may raise only ``Fault`` -32700 (parse error), :func:`to_request`
  only ``Fault`` -32600 (invalid request), :func:`bind` only ``Fault`` -32602 (invalid params);
  a request it accepts has the documented types, and its error and result answers encode to
  JSON that reads back as what was sent.
* ``tokens``: :meth:`TokenFile.load` may raise only ``InputError`` whose problems name the
  file and a line that exists; every client it accepts has a name, role and token of the
  documented forms and is found again by :meth:`TokenFile.check`.
* ``server``: every line is answered as the protocol says (a result, or an error object
  with a documented code and a message; no answer to a blank line or a notification; a
  batch by an array of its requests' answers), never with -32603 (internal error: a bug);
  the connection is closed only by one of the closing errors; the server stays up (a new
  connection authenticates and is answered) and so does the robot.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import logging
import os
import re
import socket
import tempfile
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tests.fuzz_targets import FuzzFailure, Reader, documented, work_dir

__all__ = [
    "SERVER_MAX_LINE",
    "close_served",
    "expected_answers",
    "fuzz_jsonrpc",
    "fuzz_server",
    "fuzz_tokens",
    "seed_jsonrpc",
    "seed_server",
    "seed_tokens",
]

ROOT = Path(__file__).resolve().parent.parent


# -- jsonrpc: the line and request parser ---------------------------------------------------

def _lines(data: bytes) -> list[bytes]:
    """The lines of ``data`` as the connection cuts them (``\\n``, one ``\\r`` before it)."""
    out = []
    for line in data.split(b"\n"):
        out.append(line[:-1] if line.endswith(b"\r") else line)
    return out


def _fault(exc: BaseException, code: int, what: str) -> None:
    from labbot_core.server.jsonrpc import Fault

    if not isinstance(exc, Fault):
        raise exc
    if exc.code != code:
        raise FuzzFailure(f"{what}: Fault {exc.code}, expected {code}: {exc.message}") from exc
    if not isinstance(exc.message, str) or not exc.message.strip():
        raise FuzzFailure(f"{what}: Fault {exc.code} without a message") from exc


def _readback(raw: bytes, what: str) -> dict[str, Any]:
    try:
        obj = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise FuzzFailure(f"{what}: the answer is not UTF-8 JSON: {raw[:200]!r}") from exc
    if not isinstance(obj, dict) or obj.get("jsonrpc") != "2.0" or b"\n" in raw:
        raise FuzzFailure(f"{what}: not a JSON-RPC 2.0 answer line: {raw[:200]!r}")
    return obj


def fuzz_jsonrpc(data: bytes) -> None:
    """Every line of ``data`` through :func:`loads`, each message through :func:`to_request`
    and, for a method of the protocol, its parameters through :func:`bind`; the answers
    (:func:`encode_error`, :func:`encode_result`) must read back as JSON-RPC 2.0."""
    from labbot_core.server.errors import INVALID_PARAMS, INVALID_REQUEST, PARSE_ERROR
    from labbot_core.server.jsonrpc import Fault, encode_error, encode_result, loads, to_request
    from labbot_core.server.methods import METHODS, bind

    for line in _lines(data):
        if not line.strip():
            continue
        try:
            obj = loads(line)
        except Exception as exc:
            _fault(exc, PARSE_ERROR, "loads")
            assert isinstance(exc, Fault)
            _readback(encode_error(None, exc.code, exc.message), "parse error answer")
            continue
        for item in obj if isinstance(obj, list) else [obj]:
            try:
                req = to_request(item)
            except Exception as exc:
                _fault(exc, INVALID_REQUEST, "to_request")
                assert isinstance(exc, Fault)
                rid = exc.data.get("id") if isinstance(exc.data, dict) else None
                back = _readback(encode_error(rid, exc.code, exc.message), "invalid request")
                if back["id"] != rid or back["error"]["code"] != INVALID_REQUEST:
                    raise FuzzFailure(f"invalid request answer reads back as {back}") from exc
                continue
            if not isinstance(item, dict) or req.notification != ("id" not in item):
                raise FuzzFailure(f"notification {req.notification} for {item!r}")
            if not (req.id is None or isinstance(req.id, str)
                    or (isinstance(req.id, int) and not isinstance(req.id, bool))):
                raise FuzzFailure(f"accepted the id {req.id!r}")
            if not isinstance(req.method, str) or not (
                    req.params is None or isinstance(req.params, dict | list)):
                raise FuzzFailure(f"accepted method {req.method!r}, params {req.params!r}")
            back = _readback(encode_result(req.id, item), "result answer")
            if back.get("id") != req.id or back.get("result") != item:
                raise FuzzFailure(f"the result {item!r} reads back as {back!r}")
            method = METHODS.get(req.method)
            if method is None:
                continue
            try:
                args = bind(method, req.params)
            except Exception as exc:
                _fault(exc, INVALID_PARAMS, "bind")
                continue
            names = {p.name for p in method.params}
            if not set(args) <= names or any(p.required and p.name not in args
                                              for p in method.params):
                raise FuzzFailure(f"bind({method.name}) gave {sorted(args)} of {sorted(names)}")
            for p in method.params:
                if p.name in args and not p.check(args[p.name]):
                    raise FuzzFailure(f"bind({method.name}) let {p.name}={args[p.name]!r} by")


def seed_jsonrpc() -> list[bytes]:
    """Lines of every method of the protocol and its session example (docs/PROTOCOL.md)."""
    from labbot_core.server.methods import METHODS

    out = []
    sample = {"str": "x", "int": 1}
    for name, m in sorted(METHODS.items()):
        params = {p.name: sample["int"] if "integer" in p.expected else sample["str"]
                  for p in m.params if p.required}
        out.append(json.dumps({"jsonrpc": "2.0", "id": len(out), "method": name,
                               "params": params}).encode())
    doc = (ROOT / "docs" / "PROTOCOL.md").read_bytes()
    session = [line.split(b"-> ", 1)[1] for line in doc.splitlines() if b" -> {" in line
               or b" -> [" in line]
    return [b"\n".join(out), b"\n".join(session),
            b'[{"jsonrpc":"2.0","id":6,"method":"reservation"},{"jsonrpc":"2.0",'
            b'"method":"ping"},{"jsonrpc":"2.0","id":7,"method":"job","params":["job-1"]}]\n'
            b'{"jsonrpc":"2.0","id":5,"method":"status"\n[]\n\r\n'
            b'{"jsonrpc":"2.0","id":1.5,"method":"ping","extra":1}\n{"id":NaN}\n']


# -- tokens: the token file ----------------------------------------------------------------

_NAME = re.compile(r"[A-Za-z0-9._@-]{1,64}")
_TOKEN = re.compile(r"[A-Za-z0-9_-]{16,256}")


def fuzz_tokens(data: bytes) -> None:
    """A token file (mode 0600) through :meth:`TokenFile.load`."""
    from labbot_core.errors import InputError
    from labbot_core.server.tokens import ROLES, TokenFile

    d = work_dir() / "tokens"
    d.mkdir(exist_ok=True)
    path = d / "tokens"
    with contextlib.suppress(FileNotFoundError):
        path.unlink()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    with documented((InputError,), {str(path): data}, "TokenFile.load"):
        tokens = TokenFile.load(path)
        names = [c.name for c in tokens.clients]
        if len(set(names)) != len(names) or len({c.token for c in tokens.clients}) != len(names):
            raise FuzzFailure(f"two clients of one name or token: {tokens.clients}")
        for c in tokens.clients:
            if not (_NAME.fullmatch(c.name) and c.role in ROLES and _TOKEN.fullmatch(c.token)):
                raise FuzzFailure(f"accepted the client {c.name!r} {c.role!r} {c.token!r}")
            if tokens.check(c.token, c.name) is not c or tokens.check(c.token + "x") is not None:
                raise FuzzFailure(f"check() does not find {c.name!r} by its token")


def seed_tokens() -> list[bytes]:
    return [b"# NAME  ROLE      TOKEN\npcs       pcs       w3JxAAAAAAAAAAAAAAAAAAAAAAAAAAAAA\n"
            b"operator  operator  k9QaBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBB   # the console\n"
            b"screen    observer  Ue7L-_ccccccccccccc\n\n",
            b"pcs pcs short\nx y\n\xff\xfe\n"]


# -- server: a real RobotServer on loopback ---------------------------------------------------

#: the fuzzed server's longest line (small, so that over-long lines are within reach)
SERVER_MAX_LINE = 2048
#: a fuzz input is cut to this (below the 16 x max_line without a newline that closes)
_MAX_INPUT = 8 * SERVER_MAX_LINE
#: the clients of the fuzzed server's token file; the first input byte picks who says hello
_CLIENTS = (("operator", "operator"), ("pcs", "pcs"), ("screen", "observer"))
#: the errors after which the server closes a connection (docs/PROTOCOL.md, "Errors")
_CLOSING = {-32001, -32002, -32005, -32006, -32007, -32008, -32009}
_SENTINEL = "fuzz-sentinel"
#: internal errors found by fuzzing in code this work may not change, reported to the lead
#: and tolerated (counted in ``ServerRun.known``) so that the fuzzer can go on past them;
#: each has a strict xfail test in tests/test_fuzz_server.py that fails once it is fixed
KNOWN_INTERNAL: tuple[str, ...] = (
    # none now; Robot.script_source of a name holding NUL (ValueError from Path.resolve())
    # was fixed in api/robot.py
)
_ANSWER_TIMEOUT = 10.0


@dataclass
class _Served:
    robot: Any
    server: Any
    tokens: Any
    tmp: tempfile.TemporaryDirectory[str]

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.server.close()
        with contextlib.suppress(Exception):
            self.robot.close()
        self.tmp.cleanup()


_SERVED: _Served | None = None

#: the supervision tolerant of a loaded machine's scheduler stalls (as tests/test_server_support)
_TOLERANT = {"drive.tpdo_timeout_cycles": 50, "drive.heartbeat_timeout": 2.0,
             "drive.command_timeout": 1.0, "localization.silent_scans": 12.0}


def served() -> _Served:
    """The process's robot (simulated lab, real time, as the daemon runs it) and its server."""
    global _SERVED
    if _SERVED is None:
        from labbot_core.api.robot import Robot
        from labbot_core.config import load_config
        from labbot_core.server import RobotServer, ServerSettings, TokenFile

        logging.getLogger("labbot.server").setLevel(logging.CRITICAL)  # the target reports
        tmp = tempfile.TemporaryDirectory(prefix="labbot-fuzz-server-")
        base = Path(tmp.name)
        tokens = TokenFile.create(base / "tokens", _CLIENTS)
        robot = Robot(load_config(None, sim=True, overrides=_TOLERANT),
                      store_path=base / "labbot.db")
        robot.start()
        server = RobotServer(robot, ServerSettings(port=0, token_file=base / "tokens",
                                                   max_line=SERVER_MAX_LINE), tokens)
        server.start()
        _SERVED = _Served(robot, server, tokens, tmp)
        atexit.register(_SERVED.close)
    return _SERVED


def close_served() -> None:
    """Stop the process's robot and server (a test module's teardown; also done at exit)."""
    global _SERVED
    if _SERVED is not None:
        _SERVED.close()
        _SERVED = None


def _notification(item: Any) -> bool:
    """A valid request without an id: the server answers nothing (docs/PROTOCOL.md)."""
    return (isinstance(item, dict) and item.get("jsonrpc") == "2.0" and "id" not in item
            and isinstance(item.get("method"), str)
            and (item.get("params") is None or isinstance(item.get("params"), dict | list))
            and set(item) <= {"jsonrpc", "method", "params"})


def _no_constant(name: str) -> Any:
    raise ValueError(name)


def _json(line: bytes) -> Any:
    """The JSON value of a line by the protocol: UTF-8, finite numbers, Unicode strings (no
    unpaired surrogate); ValueError (or RecursionError) if it is none."""
    value = json.loads(line.decode("utf-8"), parse_constant=_no_constant)
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, str):
            v.encode("utf-8")               # UnicodeEncodeError (a ValueError) if unpaired
        elif isinstance(v, list):
            stack.extend(v)
        elif isinstance(v, dict):
            stack.extend(v)
            stack.extend(v.values())
    return value


def hello_requests(data: bytes) -> int:
    """How many messages of ``data`` call ``hello`` (a failed one closes the connection)."""
    n = 0
    for line in _lines(data):
        with contextlib.suppress(ValueError, RecursionError):
            obj = _json(line)
            for item in obj if isinstance(obj, list) else [obj]:
                n += isinstance(item, dict) and item.get("method") == "hello"
    return n


def expected_answers(data: bytes, max_line: int) -> Counter[int]:
    """What the protocol answers to the complete lines of ``data``: a count by shape (0: a
    single answer, n > 0: a batch answered by an array of n), worked out from the text of
    docs/PROTOCOL.md independently of the server's code."""
    want: Counter[int] = Counter()
    for line in _lines(data)[:-1]:          # the piece after the last newline is not a line
        if len(line) > max_line:
            want[0] += 1                    # -32005
            continue
        if not line.strip():
            continue                        # blank lines are ignored
        try:
            obj = _json(line)
        except (ValueError, RecursionError):
            want[0] += 1                    # -32700
            continue
        if isinstance(obj, list) and obj:
            n = sum(not _notification(item) for item in obj)
            if n:
                want[n] += 1
        elif not _notification(obj):
            want[0] += 1                    # an answer, or -32600 (an empty batch too)
    return want


def _check_answer(msg: Any, sent_ids: list[Any], what: str,
                  known: Counter[str] | None = None) -> int | None:
    """The code of an error answer (None for a result); a malformed one is a crash."""
    from labbot_core.server.errors import CODE_NAMES, INTERNAL_ERROR

    if not isinstance(msg, dict) or msg.get("jsonrpc") != "2.0" or "id" not in msg:
        raise FuzzFailure(f"{what}: not a JSON-RPC answer: {msg!r}")
    keys = set(msg)
    rid = msg["id"]
    if rid is not None and not any(type(rid) is type(s) and rid == s for s in sent_ids):
        raise FuzzFailure(f"{what}: an answer to id {rid!r}, which was never sent")
    if keys == {"jsonrpc", "id", "result"}:
        return None
    if keys != {"jsonrpc", "id", "error"}:
        raise FuzzFailure(f"{what}: an answer with members {sorted(keys)}: {msg!r}")
    err = msg["error"]
    if not (isinstance(err, dict) and set(err) <= {"code", "message", "data"}
            and isinstance(err.get("code"), int) and isinstance(err.get("message"), str)
            and err["message"].strip()):
        raise FuzzFailure(f"{what}: a malformed error object: {msg!r}")
    if err["code"] == INTERNAL_ERROR:
        hit = next((k for k in KNOWN_INTERNAL if err["message"].startswith(k)), None)
        if hit is not None and known is not None:
            known[hit] += 1
            return err["code"]
        raise FuzzFailure(f"{what}: internal error (a bug in the server): {err['message']}")
    if err["code"] not in CODE_NAMES:
        raise FuzzFailure(f"{what}: error code {err['code']} is not documented: {msg!r}")
    return err["code"]


def _ids(data: bytes) -> list[Any]:
    """Every string or integer that could be a request id in ``data`` (any "id" member)."""
    ids: list[Any] = []

    def hook(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        for k, v in pairs:
            if k == "id":
                ids.append(v)
        return dict(pairs)

    for line in _lines(data):
        with contextlib.suppress(ValueError, RecursionError):
            json.loads(line, object_pairs_hook=hook, parse_constant=_no_constant)
    return ids


@dataclass
class ServerRun:
    """What :func:`fuzz_server` saw: the answers by shape, the error codes, whether the server
    closed the connection."""

    answers: Counter[int]
    codes: Counter[int]
    closed: bool
    #: the KNOWN_INTERNAL errors met
    known: Counter[str]


class _Peer:
    def __init__(self, address: tuple[str, int]) -> None:
        self.sock = socket.create_connection(address, timeout=_ANSWER_TIMEOUT)
        self.buf = b""

    def line(self) -> bytes | None:
        while b"\n" not in self.buf:
            try:
                data = self.sock.recv(65536)
            except ConnectionResetError:
                return None
            if not data:
                return None
            self.buf += data
        line, self.buf = self.buf.split(b"\n", 1)
        return line

    def close(self) -> None:
        self.sock.close()


def _hello(peer: _Peer, name: str, token: str) -> None:
    peer.sock.sendall(json.dumps({"jsonrpc": "2.0", "id": _SENTINEL + "-hello",
                                  "method": "hello",
                                  "params": {"client": name, "token": token}}).encode() + b"\n")
    while True:
        raw = peer.line()
        if raw is None:
            raise FuzzFailure(f"the server closed the connection at hello as {name}")
        msg = json.loads(raw)
        if msg.get("id") == _SENTINEL + "-hello":
            if "result" not in msg:
                raise FuzzFailure(f"hello as {name} refused: {msg}")
            return


def fuzz_server(data: bytes) -> ServerRun:
    """Arbitrary lines to a real :class:`RobotServer` over a socket (see the module docstring).

    The first byte picks the connection's client: none (not authenticated), an operator,
    the process control system or an observer; the rest (cut to ``8 x max_line``, and ended
    with a newline) is sent as it is, then a ``ping`` whose answer marks the end.
    """
    s = served()
    r = Reader(data)
    who = r.u8() % (len(_CLIENTS) + 1)
    body = r.take(_MAX_INPUT)
    if not body.endswith(b"\n"):
        body += b"\n"
    # a line of exactly max_line bytes and a \r before its newline is accepted or refused
    # depending on where TCP splits it (see docs/RELIABILITY.md): not fuzzed here
    body = b"\n".join(line[:-1] if len(line) == SERVER_MAX_LINE + 1 and line.endswith(b"\r")
                      else line for line in body.split(b"\n"))
    want = expected_answers(body, SERVER_MAX_LINE)
    sent_ids = [*_ids(body), _SENTINEL]
    assert s.server.address is not None
    peer = _Peer(s.server.address)
    got: Counter[int] = Counter()
    codes: Counter[int] = Counter()
    known: Counter[str] = Counter()
    closed = False
    try:
        if who:
            name = _CLIENTS[who - 1][0]
            _hello(peer, name, s.tokens.get(name).token)
        peer.sock.sendall(body + json.dumps({"jsonrpc": "2.0", "id": _SENTINEL,
                                             "method": "ping"}).encode() + b"\n")
        sentinel = False
        last_code: int | None = None
        while not sentinel or got != want:
            try:
                raw = peer.line()
            except TimeoutError:
                raise FuzzFailure(f"no answer within {_ANSWER_TIMEOUT} s: expected {dict(want)}"
                                  f", got {dict(got)}, sentinel {sentinel}") from None
            if raw is None:
                closed = True
                break
            try:
                msg = json.loads(raw.decode("utf-8"))
            except (UnicodeDecodeError, ValueError) as exc:
                raise FuzzFailure(f"the server sent a line that is not JSON: {raw[:300]!r}") \
                    from exc
            if isinstance(msg, dict) and msg.get("method") == "event":
                if not isinstance(msg.get("params"), dict) or "event" not in msg["params"]:
                    raise FuzzFailure(f"a malformed event: {raw[:300]!r}")
                continue
            if isinstance(msg, dict) and msg.get("id") == _SENTINEL:
                sentinel = True
                _check_answer(msg, sent_ids, "the closing ping")
                continue
            if isinstance(msg, list):
                if not msg:
                    raise FuzzFailure("an empty array was sent as an answer")
                for m in msg:
                    code = _check_answer(m, sent_ids, "a batch answer", known)
                    if code is not None:
                        codes[code] += 1
                got[len(msg)] += 1
            else:
                last_code = _check_answer(msg, sent_ids, "an answer", known)
                if last_code is not None:
                    codes[last_code] += 1
                got[0] += 1
            if any(got[k] > want[k] for k in got):
                raise FuzzFailure(f"more answers than requests: expected {dict(want)}, got "
                                  f"{dict(got)}; last {raw[:300]!r}")
        if closed:
            # closed by the server: only by a closing error, or after a hello that failed
            if not (last_code in _CLOSING or codes[-32002] or hello_requests(body)):
                raise FuzzFailure(f"the server closed the connection without a closing error "
                                  f"(expected {dict(want)}, got {dict(got)}, codes "
                                  f"{dict(codes)})")
            if any(got[k] > want[k] for k in got):
                raise FuzzFailure(f"more answers than requests: {dict(want)} < {dict(got)}")
    finally:
        peer.close()
        s.server.call_in_loop(s.server.reservation.clear)
    # the server is up: a new connection is admitted, authenticated and answered
    check = _Peer(s.server.address)
    try:
        _hello(check, "screen", s.tokens.get("screen").token)
    finally:
        check.close()
    if not s.robot.alive:
        raise FuzzFailure("the robot's scheduler thread died")
    return ServerRun(got, codes, closed, known)


def seed_server() -> list[bytes]:
    """The protocol's example session and every method, as each kind of client."""
    lines = seed_jsonrpc()
    return [bytes([who]) + lines[i % len(lines)] for i, who in enumerate((0, 1, 2, 3, 1, 2))]
