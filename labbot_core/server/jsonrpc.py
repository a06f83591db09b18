"""JSON-RPC 2.0 messages, one JSON text a line: parsing, checking, encoding.

The framing is newline-delimited: every message is one line of UTF-8 JSON
ending in ``\\n`` (a ``\\r`` before it is allowed). A line is a request, a
notification (no ``id``: no answer) or a batch (an array of them), as the
specification says (https://www.jsonrpc.org/specification). Numbers must be
finite (no ``NaN``/``Infinity``), ids strings, integers or null.
"""

from __future__ import annotations

import enum
import json
import math
import pathlib
import re
from dataclasses import dataclass
from typing import Any

from labbot_core.server.errors import INVALID_REQUEST, PARSE_ERROR

__all__ = [
    "Fault",
    "Request",
    "dumps",
    "encode_error",
    "encode_notification",
    "encode_result",
    "encode_result_raw",
    "loads",
    "to_request",
]

_MISSING = object()


class Fault(Exception):
    """An error to answer with: a JSON-RPC code, a message, optional data."""

    def __init__(self, code: int, message: str, data: Any = None) -> None:
        self.code = code
        self.message = message
        self.data = data
        super().__init__(message)


@dataclass(slots=True)
class Request:
    """One request of a line (``notification``: it had no id and gets no answer)."""

    method: str
    params: dict[str, Any] | list[Any] | None
    id: str | int | None
    notification: bool


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


#: a \\u escape of a UTF-16 surrogate (paired ones decode to one character, lone ones stay)
_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89a-fA-F]")


def loads(line: bytes) -> Any:
    """The JSON value of ``line``, or :class:`Fault` -32700 saying what is wrong.

    The line must be UTF-8 (``json.loads`` of bytes would also take UTF-16 and UTF-32)
    and its strings Unicode text: an unpaired surrogate escape (``"\\ud800"``) is a parse
    error, not a string that no UTF-8 answer, log or record could hold.
    """
    try:
        text = line.decode("utf-8")
        value = json.loads(text, parse_constant=_no_constant)
    except UnicodeDecodeError as exc:
        raise Fault(PARSE_ERROR, f"parse error: not UTF-8 text ({exc.reason} at byte "
                    f"{exc.start})") from None
    except json.JSONDecodeError as exc:
        raise Fault(PARSE_ERROR, f"parse error: {exc.msg} at line {exc.lineno} column "
                    f"{exc.colno}") from None
    except RecursionError:
        raise Fault(PARSE_ERROR, "parse error: nested too deeply") from None
    except ValueError as exc:  # NaN/Infinity, integers with too many digits
        raise Fault(PARSE_ERROR, f"parse error: {exc}") from None
    if _SURROGATE_ESCAPE.search(text):
        try:
            json.dumps(value, ensure_ascii=False).encode("utf-8")
        except UnicodeEncodeError as exc:
            raise Fault(PARSE_ERROR, f"parse error: an unpaired surrogate "
                        f"\\u{ord(exc.object[exc.start]):04x} in a string (not Unicode "
                        "text)") from None
        except RecursionError:
            raise Fault(PARSE_ERROR, "parse error: nested too deeply") from None
    return value


def to_request(obj: Any) -> Request:
    """Check one message of a line; :class:`Fault` -32600 names what is wrong.

    The fault's ``data`` carries the id when it could be read, so the error
    answer refers to the request it is about.
    """
    if not isinstance(obj, dict):
        raise Fault(INVALID_REQUEST, f"invalid request: expected an object, got "
                    f"{_kind(obj)}")
    rid = obj.get("id", _MISSING)
    ok_id = rid is _MISSING or rid is None or isinstance(rid, str) or (
        isinstance(rid, int) and not isinstance(rid, bool))
    fault_id = rid if ok_id and rid is not _MISSING else None
    if obj.get("jsonrpc") != "2.0":
        raise Fault(INVALID_REQUEST, 'invalid request: "jsonrpc" must be "2.0"',
                    {"id": fault_id})
    if not ok_id:
        raise Fault(INVALID_REQUEST, f'invalid request: "id" must be a string, an integer '
                    f"or null, got {_kind(rid)}")
    method = obj.get("method", _MISSING)
    if not isinstance(method, str):
        what = "missing" if method is _MISSING else f"{_kind(method)}, not a string"
        raise Fault(INVALID_REQUEST, f'invalid request: "method" {what}', {"id": fault_id})
    params = obj.get("params")
    if params is not None and not isinstance(params, dict | list):
        raise Fault(INVALID_REQUEST, f'invalid request: "params" must be an object or an '
                    f"array, got {_kind(params)}", {"id": fault_id})
    extra = sorted(set(obj) - {"jsonrpc", "id", "method", "params"})
    if extra:
        raise Fault(INVALID_REQUEST, f"invalid request: unknown member(s) {', '.join(extra)}",
                    {"id": fault_id})
    return Request(method, params, None if rid is _MISSING else rid, rid is _MISSING)


def _kind(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int | float):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    return "an object" if isinstance(v, dict) else type(v).__name__


# -- encoding ---------------------------------------------------------------------------
def _default(v: Any) -> Any:
    if isinstance(v, enum.Enum):
        return v.value
    if isinstance(v, set | frozenset | tuple):
        return list(v)
    if isinstance(v, pathlib.PurePath):
        return str(v)
    if hasattr(v, "to_dict"):
        return v.to_dict()
    if hasattr(v, "tolist") and hasattr(v, "dtype"):   # a numpy scalar or array
        return v.tolist()
    raise TypeError(f"{type(v).__name__} is not a JSON value")


def _finite(v: Any) -> Any:
    """``v`` with non-finite numbers as null (JSON has none)."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_finite(x) for x in v]
    return v


def dumps(value: Any) -> str:
    """Compact JSON of ``value``; NaN and infinities become null."""
    try:
        return json.dumps(value, separators=(",", ":"), allow_nan=False, default=_default,
                          ensure_ascii=False)
    except ValueError:
        return json.dumps(_finite(json.loads(json.dumps(value, default=_default))),
                          separators=(",", ":"), allow_nan=False, ensure_ascii=False)


def _id(rid: str | int | None) -> str:
    return json.dumps(rid, ensure_ascii=False)


def encode_result(rid: str | int | None, result: Any) -> bytes:
    return encode_result_raw(rid, dumps(result).encode())


def encode_result_raw(rid: str | int | None, result_json: bytes) -> bytes:
    """A result answer whose result is already JSON (the status snapshot)."""
    return b'{"jsonrpc":"2.0","id":' + _id(rid).encode() + b',"result":' + result_json + b"}"


def encode_error(rid: str | int | None, code: int, message: str, data: Any = None) -> bytes:
    err: dict[str, Any] = {"code": code, "message": message}
    if data is not None:
        err["data"] = data
    return ('{"jsonrpc":"2.0","id":' + _id(rid) + ',"error":' + dumps(err) + "}").encode()


def encode_notification(method: str, params: Any) -> bytes:
    return ('{"jsonrpc":"2.0","method":' + _id(method) + ',"params":' + dumps(params)
            + "}").encode()
