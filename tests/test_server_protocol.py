"""The daemon's protocol through a real socket: every error code, batches, long lines.

One robot in real time on the simulated lab serves every test of this module; a
test that changes it puts it back (:meth:`Served.settle`). Each error is checked
by its code and by what its message names, and the connection is used again after
it: an error never costs the client its connection (except a wrong token).
"""

from __future__ import annotations

import json
import time

import pytest

from labbot_core.server import errors as E
from tests.test_server_support import START, Raw, error_of, served, wait_until


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with served(tmp_path_factory.mktemp("protocol")) as s:
        yield s


@pytest.fixture
def op(lab):
    """A raw connection authenticated as the operator; the robot settled after the test."""
    with lab.raw("operator") as r:
        yield r
    lab.settle()


def still_usable(r: Raw) -> None:
    a = r.request("ping")
    assert "result" in a and "reservation" in a["result"], a


def test_hello_answers_who_the_client_is_and_the_limits(lab):
    with lab.raw() as r:
        res = r.hello("anna", lab.token("anna"))
    assert res["client"] == "anna" and res["role"] == "operator"
    assert res["protocol"] == 1 and res["server"] == "labbot"
    assert res["robot"] == "labbot-1" and res["simulated"] is True and res["tls"] is False
    assert res["max_line"] == 65536 and res["idle_timeout"] == 60.0


@pytest.mark.parametrize("line, names", [
    (b"hello", "Expecting value at line 1 column 1"),
    (b'{"jsonrpc": "2.0", "id": 1, "method": "ping"', "Expecting ',' delimiter"),
    (b'{"jsonrpc":"2.0","id":1,"method":"samples","params":{"since":NaN}}', "NaN"),
    (b'{"jsonrpc":"2.0","id":1,"method":"ping","x":"\xff\xfe"}', "not UTF-8"),
    (b"[" * 30000 + b"]" * 30000, "nested too deeply"),
    (b"1" * 5000, "digits"),
])
def test_parse_error_then_the_connection_goes_on(op, line, names):
    op.send(line + b"\n")
    a = op.msg()
    assert a["id"] is None
    code, message = error_of(a)
    assert code == E.PARSE_ERROR == -32700
    assert names in message
    still_usable(op)


@pytest.mark.parametrize("msg, rid, names", [
    ([1], None, "expected an object, got a number"),
    ("ping", None, "expected an object, got a string"),
    ({"jsonrpc": "1.0", "id": 7, "method": "ping"}, 7, '"jsonrpc" must be "2.0"'),
    ({"id": 8, "method": "ping"}, 8, '"jsonrpc" must be "2.0"'),
    ({"jsonrpc": "2.0", "id": 9}, 9, '"method" missing'),
    ({"jsonrpc": "2.0", "id": "x", "method": 5}, "x", '"method" a number, not a string'),
    ({"jsonrpc": "2.0", "id": 10, "method": "ping", "params": "all"}, 10,
     '"params" must be an object or an array, got a string'),
    ({"jsonrpc": "2.0", "id": True, "method": "ping"}, None,
     '"id" must be a string, an integer or null, got a boolean'),
    ({"jsonrpc": "2.0", "id": 1.5, "method": "ping"}, None, "got a number"),
    ({"jsonrpc": "2.0", "id": 11, "method": "ping", "param": {}}, 11,
     "unknown member(s) param"),
    ([], None, "an empty batch"),
])
def test_invalid_request(op, msg, rid, names):
    op.send(msg)
    a = op.msg()
    if isinstance(msg, list) and msg:   # a batch of one invalid element: an array of one
        assert isinstance(a, list) and len(a) == 1
        a = a[0]
    assert a["id"] == rid
    code, message = error_of(a)
    assert code == E.INVALID_REQUEST == -32600
    assert names in message
    still_usable(op)


def test_unknown_method(op):
    a = op.request("launch_rockets")
    code, message = error_of(a)
    assert code == E.METHOD_NOT_FOUND == -32601
    assert "'launch_rockets'" in message
    assert {"call", "status", "hello", "subscribe"} <= set(a["error"]["data"]["methods"])
    still_usable(op)


@pytest.mark.parametrize("method, params, names", [
    ("call", {"fn": "UnparkCharger"}, "call has no parameter 'fn' (it takes function, "
     "request_id)"),
    ("call", {}, "call needs 'function' (a string (a high-level function))"),
    ("call", {"function": 3}, "call 'function' must be a string"),
    ("call", ["UnparkCharger", 7], "call 'request_id' must be a string or null"),
    ("call", ["UnparkCharger", None, "x"], "call takes at most 2 parameter(s)"),
    ("set_breakpoint", {"file": "UnparkCharger.seq", "line": True}, "'line' must be an "
     "integer"),
    ("confirm_state", {"values": {"holding": False}}, "'values' must be an object of "
     "attribute names to values (strings)"),
    ("restock", {"counts": {"nunc_tubes": 2.5}}, "'counts' must be an object of consumable "
     "names to counts (integers)"),
    ("subscribe", {"kinds": "pose"}, "'kinds' must be an array of event kinds"),
    ("samples", {"since": "yesterday"}, "'since' must be a number (UNIX time) or null"),
    ("status", {"verbose": True}, "status has no parameter 'verbose' (it takes no "
     "parameters)"),
])
def test_bad_params(op, method, params, names):
    a = op.request(method, params)
    code, message = error_of(a)
    assert code == E.INVALID_PARAMS == -32602
    assert names in message
    still_usable(op)


def test_before_hello_nothing_is_served(lab):
    with lab.raw() as r:
        for method in ("status", "functions", "call", "subscribe"):
            code, message = error_of(r.request(method, {"function": "UnparkCharger"}
                                               if method == "call" else None))
            assert code == E.AUTH_REQUIRED == -32001
            assert "call hello" in message
        # the unknown method is still named as unknown
        assert error_of(r.request("nope"))[0] == E.METHOD_NOT_FOUND
        # hello without a token: bad params, and the client may try again
        code, message = error_of(r.request("hello", {"client": "operator"}))
        assert code == E.INVALID_PARAMS and "'token'" in message
        r.hello("operator", lab.token("operator"))
        assert "result" in r.request("attributes")
        code, message = error_of(r.request("hello", {"client": "operator",
                                                     "token": lab.token("operator")}))
        assert code == E.INVALID_REQUEST and "already authenticated as operator" in message


@pytest.mark.parametrize("client, token", [
    ("operator", "x" * 43),          # a wrong token
    ("operator", ""),                # no token
    ("pcs", None),                   # the operator's token under another name
    ("nobody", None),
])
def test_auth_refused_closes_the_connection(lab, client, token):
    with lab.raw() as r:
        a = r.request("hello", {"client": client,
                                "token": lab.token("operator") if token is None else token})
        code, message = error_of(a)
        assert code == E.AUTH_FAILED == -32002
        assert "authentication failed" in message
        assert r.closed_by_server()
    # others are not disturbed
    with lab.raw("operator") as other:
        still_usable(other)


def test_notification_gets_no_answer(op):
    op.send({"jsonrpc": "2.0", "method": "ping"})
    op.send({"jsonrpc": "2.0", "method": "no_such_method"})   # not even an error
    op.send({"jsonrpc": "2.0", "id": 42, "method": "attributes"})
    a = op.answer()
    assert a["id"] == 42 and a["result"] == START


def test_batch_answers_the_requests_in_one_array(op):
    op.send([
        {"jsonrpc": "2.0", "id": "a", "method": "attributes"},
        {"jsonrpc": "2.0", "method": "ping"},
        {"jsonrpc": "2.0", "id": "b", "method": "nope"},
        5,
        {"jsonrpc": "2.0", "id": "c", "method": "job", "params": ["job-0"]},
        {"jsonrpc": "2.0", "id": "d", "method": "status"},
    ])
    a = op.answer()
    assert isinstance(a, list) and len(a) == 5
    by_id = {m["id"]: m for m in a if m["id"] is not None}
    assert by_id["a"]["result"] == START
    assert by_id["b"]["error"]["code"] == E.METHOD_NOT_FOUND
    assert by_id["c"]["error"]["code"] == E.APP_UNKNOWN_JOB
    assert by_id["d"]["result"]["attributes"] == START
    nulls = [m for m in a if m["id"] is None]
    assert len(nulls) == 1 and nulls[0]["error"]["code"] == E.INVALID_REQUEST
    # a batch of notifications only: no answer at all
    op.send([{"jsonrpc": "2.0", "method": "ping"}, {"jsonrpc": "2.0", "method": "status"}])
    op.send({"jsonrpc": "2.0", "id": 43, "method": "ping"})
    assert op.answer()["id"] == 43


def test_application_errors(lab, op):
    # a refusal names the unmet attributes (Table II: ParkCharger requires holding=false)
    a = op.request("call", {"function": "ParkCharger"})
    code, message = error_of(a)
    assert code == E.APP_REFUSED == 1
    assert a["error"]["data"] == [{"attribute": "holding", "required": "false",
                                   "current": "charger"}]
    assert "ParkCharger" in message
    a = op.request("call", {"function": "FlyToTheMoon"})
    assert error_of(a) == (E.APP_REFUSED, "unknown function 'FlyToTheMoon'")
    assert a["error"]["data"] == []
    a = op.request("job", {"job_id": "job-12345"})
    assert error_of(a) == (E.APP_UNKNOWN_JOB, "no job 'job-12345'")
    code, message = error_of(op.request("acknowledge"))
    assert code == E.APP_RESUME_REFUSED and "nothing to acknowledge: motion is idle" in message
    a = op.request("restock", {"counts": {"nunc_tubes": 1000, "unicorns": 1}})
    code, message = error_of(a)
    assert code == E.APP_INPUT
    assert "unknown count 'unicorns'" in message and "nunc_tubes=1000" in message
    code, message = error_of(op.request("script_source", {"name": "../../pyproject.toml"}))
    assert code == E.APP_ROBOT_ERROR and "not a file under" in message
    code, message = error_of(op.request("confirm_state", {"values": {"holding": "sideways"}}))
    assert code in (E.APP_INPUT, E.APP_ROBOT_ERROR) and "sideways" in message
    still_usable(op)
    assert lab.robot.attributes() == START


def test_busy_and_a_retried_request_id(lab, op):
    """A function held at a breakpoint keeps its job running without moving anything."""
    assert "result" in op.request("subscribe", {"kinds": ["script_paused", "job"]})
    assert "result" in op.request("set_breakpoint", {"file": "UnparkCharger.seq", "line": 2})
    try:
        first = op.request("call", {"function": "UnparkCharger", "request_id": "round-1"})
        job = first["result"]
        assert job["name"] == "UnparkCharger" and job["request_id"] == "round-1"
        assert job["who"] == "operator"
        wait_until(lambda: lab.robot.status()["script"]["state"] == "paused", 10.0,
                   "the breakpoint")
        again = op.request("call", {"function": "UnparkCharger", "request_id": "round-1"})
        assert again["result"]["id"] == job["id"]
        assert again["result"]["state"] == "running"
        code, message = error_of(op.request("call", {"function": "ParkCharger",
                                                     "request_id": "round-2"}))
        assert code == E.APP_BUSY == 2 and job["id"] in message
        code, _ = error_of(op.request("sequence"))
        assert code == E.APP_BUSY
    finally:
        op.request("clear_breakpoint", {"file": "UnparkCharger.seq", "line": 2})
        op.request("abort")
    wait_until(lambda: lab.robot.status()["job"] is None, 10.0, "the abort")
    assert lab.robot.job(job["id"]).state.value == "aborted"
    begins = [e for e in lab.robot.store.audit(job=job["id"]) if e.kind == "begin"]
    assert len(begins) == 1 and begins[0].client == "operator"
    # the retried id still answers with the one job, now aborted
    again = op.request("call", {"function": "UnparkCharger", "request_id": "round-1"})
    assert again["result"]["id"] == job["id"] and again["result"]["state"] == "aborted"


def test_a_line_of_64_kib_is_read_and_a_longer_one_refused(lab, op):
    req = json.dumps({"jsonrpc": "2.0", "id": 1, "method": "ping"}).encode()
    exact = req[:-1] + b" " * (65536 - len(req)) + b"}"
    assert len(exact) == 65536
    op.send(exact + b"\n")
    assert op.answer()["id"] == 1
    # the same line ended by CRLF that TCP splits between "\r" and "\n": read, not refused
    op.send(exact + b"\r")
    time.sleep(0.2)
    op.send(b"\n")
    assert op.answer()["id"] == 1
    # one byte more: refused, and the connection reads on after the newline
    op.send(exact[:-1] + b" }\n")
    a = op.msg()
    code, message = error_of(a)
    assert a["id"] is None and code == E.LINE_TOO_LONG
    assert "65537 bytes" in message and "65536" in message
    still_usable(op)
    # a long line in pieces: refused as soon as it is too long, skipped to its newline
    with lab.raw("anna") as other:
        for _ in range(10):
            op.send(b"x" * 30000)
        code, message = error_of(op.msg())
        assert code == E.LINE_TOO_LONG and "without a newline" in message
        still_usable(other)   # another client meanwhile: not disturbed
        op.send(b"x" * 5000 + b"\n")
        still_usable(op)


def test_a_line_that_never_ends_closes_the_connection(lab):
    with lab.raw("operator") as r:
        chunk = b"y" * 65536
        sent = 0
        try:
            while sent < 20 * 65536:
                r.sock.sendall(chunk)
                sent += len(chunk)
        except (BrokenPipeError, ConnectionResetError):
            pass
        code, message = error_of(r.msg())
        assert code == E.LINE_TOO_LONG
        code, message = error_of(r.msg())
        assert code == E.LINE_TOO_LONG and "closing the connection" in message
        assert r.closed_by_server()
