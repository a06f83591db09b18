"""The protocol's methods: their parameters, who may call them, what they do.

Every method of :class:`~labbot_core.api.client.RobotClient` is a method of
the protocol with the same name and parameters (named, or in that order by
position), carried out on an in-process client of the robot under the
calling client's name; the server adds its own (``hello``, ``ping``,
``reserve``, ``release``, ``reservation``, ``stats``, ``subscribe``,
``unsubscribe``).

Who may call what (:class:`Access`): anybody authenticated reads and
subscribes; the client holding the reservation (an operator or the process
control system) controls; any operator acknowledges, confirms the physical
state, restocks, pauses and aborts, whoever holds the reservation; the
holder may pause and abort too.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from labbot_core.api.client import RobotClient
from labbot_core.api.robot import FunctionRefused, RequestReused, RobotBusy, UnknownJob
from labbot_core.errors import InputError, LabBotError
from labbot_core.motion.controller import ResumeRefused
from labbot_core.script.interpreter import ScriptBusy
from labbot_core.server.errors import (
    APP_BUSY,
    APP_INPUT,
    APP_REFUSED,
    APP_REQUEST_REUSED,
    APP_RESUME_REFUSED,
    APP_ROBOT_ERROR,
    APP_ROBOT_TIMEOUT,
    APP_UNKNOWN_JOB,
    INVALID_PARAMS,
)
from labbot_core.server.jsonrpc import Fault

__all__ = ["METHODS", "WRITES", "Access", "Method", "Param", "bind", "fault_of"]


class Access(enum.Enum):
    OPEN = "before hello"            # hello
    READ = "any client"              # read, subscribe
    CONTROL = "the holder"           # the reservation's holder (taken if free)
    STOP = "an operator or the holder"   # pause, abort
    OPERATOR = "any operator"        # acknowledge, confirm_state, restock


@dataclass(frozen=True)
class Param:
    """A parameter: its name, a test of its value, what the test wants (for -32602)."""

    name: str
    check: Callable[[Any], bool]
    expected: str
    required: bool = True


@dataclass(frozen=True)
class Method:
    name: str
    params: tuple[Param, ...]
    access: Access
    #: carried out on a worker thread with the caller's client of the robot; None for the
    #: methods the server answers itself
    run: Callable[[RobotClient, dict[str, Any]], Any] | None
    doc: str


def _str(v: Any) -> bool:
    return isinstance(v, str)


def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _opt(test: Callable[[Any], bool]) -> Callable[[Any], bool]:
    return lambda v: v is None or test(v)


def _str_map(v: Any) -> bool:
    return isinstance(v, dict) and all(isinstance(x, str) for x in v.values())


def _count_map(v: Any) -> bool:
    return isinstance(v, dict) and all(_int(x) for x in v.values())


def _str_list(v: Any) -> bool:
    return isinstance(v, list) and all(isinstance(x, str) for x in v)


def _p(name: str, check: Callable[[Any], bool], expected: str, required: bool = True) -> Param:
    return Param(name, check, expected, required)


_REQUEST_ID = _p("request_id", _opt(_str), "a string or null", False)
_FILE_LINE = (_p("file", _str, "a string (a script's path, file name or name)"),
              _p("line", _int, "an integer (a line number)"))


def _m(name: str, access: Access, run: Callable[[RobotClient, dict[str, Any]], Any] | None,
       doc: str, *params: Param) -> Method:
    return Method(name, tuple(params), access, run, doc)


def _none(fn: Callable[[], Any]) -> None:
    fn()


METHODS: dict[str, Method] = {m.name: m for m in (
    # the server's own
    _m("hello", Access.OPEN, None, "authenticate the connection",
       _p("client", _str, "a string (the client's name)"),
       _p("token", _str, "a string (the client's token)"),
       _p("protocol", _int, "an integer (the protocol version, 1)", False)),
    _m("ping", Access.READ, None, "keep the connection and the reservation alive"),
    _m("reserve", Access.CONTROL, None, "take the reservation (control of the robot)"),
    _m("release", Access.READ, None, "give the reservation back"),
    _m("reservation", Access.READ, None, "who holds the reservation"),
    _m("stats", Access.READ, None, "the server's counters and the robot's scheduler"),
    _m("subscribe", Access.READ, None, "events of these kinds (all: null) as notifications",
       _p("kinds", _opt(_str_list), "an array of event kinds (strings) or null", False)),
    _m("unsubscribe", Access.READ, None, "stop a subscription",
       _p("subscription", _int, "an integer (the id subscribe returned)")),
    # RobotClient, method for method
    _m("functions", Access.READ, lambda c, a: c.functions(),
       "every high-level function, whether it may run now and why not"),
    _m("call", Access.CONTROL, lambda c, a: c.call(a["function"], a.get("request_id")),
       "start a high-level function; its job",
       _p("function", _str, "a string (a high-level function)"), _REQUEST_ID),
    _m("sequence", Access.CONTROL, lambda c, a: c.sequence(a.get("request_id")),
       "start the whole sample sequence; its job", _REQUEST_ID),
    _m("job", Access.READ, lambda c, a: c.job(a["job_id"]), "a job by its id",
       _p("job_id", _str, "a string (a job id)")),
    _m("pause", Access.STOP, lambda c, a: _none(c.pause), "pause before the next line"),
    _m("resume", Access.CONTROL, lambda c, a: _none(c.resume), "go on after a pause"),
    _m("step", Access.CONTROL, lambda c, a: _none(c.step), "run one line, then pause"),
    _m("abort", Access.STOP, lambda c, a: _none(c.abort), "stop whatever runs"),
    _m("set_breakpoint", Access.CONTROL,
       lambda c, a: _none(lambda: c.set_breakpoint(a["file"], a["line"])),
       "pause before a line of a script", *_FILE_LINE),
    _m("clear_breakpoint", Access.CONTROL,
       lambda c, a: _none(lambda: c.clear_breakpoint(a["file"], a["line"])),
       "remove a breakpoint", *_FILE_LINE),
    _m("acknowledge", Access.OPERATOR, lambda c, a: _none(c.acknowledge),
       "an operator's go-ahead after an obstacle stop"),
    _m("confirm_state", Access.OPERATOR,
       lambda c, a: _none(lambda: c.confirm_state(a["values"])),
       "an operator states the physical state of attributes",
       _p("values", _str_map, "an object of attribute names to values (strings)")),
    _m("restock", Access.OPERATOR, lambda c, a: c.restock(a["counts"]),
       "what staff refilled or emptied (counts are what is there now)",
       _p("counts", _count_map, "an object of consumable names to counts (integers)")),
    _m("status", Access.READ, lambda c, a: c.status(),
       "pose, localization, motion, script, attributes, job, consumables"),
    _m("attributes", Access.READ, lambda c, a: c.attributes(), "the state machine's attributes"),
    _m("samples", Access.READ, lambda c, a: c.samples(a.get("since")),
       "the sample records (since a UNIX time)",
       _p("since", _opt(_number), "a number (UNIX time) or null", False)),
    _m("script_source", Access.READ, lambda c, a: c.script_source(a["name"]),
       "the text of a script", _p("name", _str, "a string (a script's name or file)")),
    _m("map_text", Access.READ, lambda c, a: c.map_text(), "the lab map (TOML)"),
)}

#: methods that change the robot (their answer renews the status snapshot)
WRITES = frozenset(n for n, m in METHODS.items()
                   if m.access in (Access.CONTROL, Access.STOP, Access.OPERATOR)
                   and m.run is not None)


def bind(method: Method, params: Mapping[str, Any] | list[Any] | None) -> dict[str, Any]:
    """The parameters of a call by name; :class:`Fault` -32602 names what is wrong."""
    specs = method.params
    names = ", ".join(p.name for p in specs) or "no parameters"
    if params is None:
        given: dict[str, Any] = {}
    elif isinstance(params, list):
        if len(params) > len(specs):
            raise Fault(INVALID_PARAMS, f"invalid params: {method.name} takes at most "
                        f"{len(specs)} parameter(s) ({names}), got {len(params)}")
        given = {p.name: v for p, v in zip(specs, params, strict=False)}
    else:
        given = dict(params)
        unknown = sorted(set(given) - {p.name for p in specs})
        if unknown:
            raise Fault(INVALID_PARAMS, f"invalid params: {method.name} has no parameter "
                        f"{', '.join(repr(u) for u in unknown)} (it takes {names})")
    for p in specs:
        if p.name not in given:
            if p.required:
                raise Fault(INVALID_PARAMS, f"invalid params: {method.name} needs "
                            f"{p.name!r} ({p.expected})")
            continue
        if not p.check(given[p.name]):
            raise Fault(INVALID_PARAMS, f"invalid params: {method.name} {p.name!r} must be "
                        f"{p.expected}")
    return given


def fault_of(exc: BaseException) -> Fault:
    """The answer to an exception the robot raised."""
    if isinstance(exc, FunctionRefused):
        return Fault(APP_REFUSED, str(exc),
                     [{"attribute": u.attribute, "required": u.required, "current": u.current}
                      for u in exc.unmet])
    if isinstance(exc, RobotBusy | ScriptBusy):
        return Fault(APP_BUSY, str(exc))
    if isinstance(exc, UnknownJob):
        return Fault(APP_UNKNOWN_JOB, str(exc), {"job_id": exc.job_id})
    if isinstance(exc, ResumeRefused):
        return Fault(APP_RESUME_REFUSED, str(exc))
    if isinstance(exc, RequestReused):
        return Fault(APP_REQUEST_REUSED, str(exc),
                     {"request_id": exc.request_id, "job": exc.job})
    if isinstance(exc, InputError):
        problems = [{"file": p.file, "line": p.line, "message": p.message}
                    for p in exc.problems]
        return Fault(APP_INPUT, str(exc), problems or None)
    if isinstance(exc, LabBotError):
        return Fault(APP_ROBOT_ERROR, str(exc), {"type": type(exc).__name__})
    if isinstance(exc, TimeoutError):
        return Fault(APP_ROBOT_TIMEOUT, "the robot did not answer in time")
    raise exc
