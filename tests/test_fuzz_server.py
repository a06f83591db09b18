"""Hypothesis, structure-aware: JSON-RPC messages (every method, random parameters of random
types, random ids, notifications, batches, broken envelopes) through the daemon's parser and
a real RobotServer; the crashes found, as explicit cases.
"""

from __future__ import annotations

import json
import os
from collections import Counter

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from labbot_core.errors import InputError
from labbot_core.server.errors import INVALID_PARAMS, INVALID_REQUEST, PARSE_ERROR
from labbot_core.server.jsonrpc import Fault, loads, to_request
from labbot_core.server.methods import METHODS, bind
from labbot_core.server.tokens import TokenFile
from tests import fuzz_server
from tests.fuzz_targets import run

SETTINGS = settings(max_examples=80, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

VALUE = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(-2**40, 2**40),
                               st.floats(allow_nan=False, allow_infinity=False),
                               st.text(max_size=8)),
                     lambda inner: st.one_of(st.lists(inner, max_size=3),
                                             st.dictionaries(st.text(max_size=5), inner,
                                                             max_size=3)),
                     max_leaves=6)
#: methods the fuzzed robot may run without moving (calls are refused or answered at once)
ALL_METHODS = sorted(METHODS)
SAFE = sorted(set(METHODS) - {"call", "sequence", "resume", "step", "confirm_state",
                              "restock"})


@st.composite
def message(draw, methods: list[str] = ALL_METHODS) -> tuple[dict, str]:
    """A message and what is wrong with it: "" (a valid envelope), or the planted fault."""
    name = draw(st.one_of(st.sampled_from(methods), st.text(max_size=6)))
    m = METHODS.get(name)
    params: object = None
    if m is not None and m.params:
        chosen = draw(st.lists(st.sampled_from(m.params), unique=True))
        params = {p.name: draw(VALUE) for p in chosen}
        if draw(st.booleans()):
            params = [params.get(p.name) for p in m.params[:len(chosen)]]
    msg: dict = {"jsonrpc": "2.0", "method": name}
    if params is not None or draw(st.booleans()):
        msg["params"] = params
    if draw(st.integers(0, 3)):
        msg["id"] = draw(st.one_of(st.integers(-2**31, 2**31), st.text(max_size=6), st.none()))
    fault = draw(st.sampled_from(["", "", "", "jsonrpc", "id", "method", "params", "extra"]))
    if fault == "jsonrpc":
        msg["jsonrpc"] = draw(st.one_of(st.just("1.0"), st.integers(), st.none()))
    elif fault == "id":
        msg["id"] = draw(st.one_of(st.floats(), st.booleans(), st.lists(st.integers())))
    elif fault == "method":
        msg["method"] = draw(st.one_of(st.integers(), st.none(), st.lists(st.text())))
    elif fault == "params":
        msg["params"] = draw(st.one_of(st.integers(), st.text(), st.booleans()))
    elif fault == "extra":
        msg[draw(st.sampled_from(["ids", "result", "error", "x"]))] = 1
    return msg, fault


def encode(draw, msgs: list[dict]) -> bytes:
    out = []
    for msg in msgs:
        text = json.dumps(msg, allow_nan=True) if draw(st.booleans()) else json.dumps(
            msg, separators=(",", ":"), ensure_ascii=False)
        out.append(text.encode() + draw(st.sampled_from([b"\n", b"\r\n"])))
    return b"".join(out)


@SETTINGS
@given(st.lists(message(), min_size=1, max_size=4))
def test_messages_are_refused_with_the_code_their_fault_names(msgs):
    for msg, fault in msgs:
        obj = loads(json.dumps(msg, allow_nan=True).encode())
        if fault == "id" and isinstance(msg["id"], float) and msg["id"] != msg["id"]:
            continue                                    # NaN is a parse error, not a bad id
        try:
            req = to_request(obj)
        except Fault as f:
            assert fault and f.code == INVALID_REQUEST, (msg, f.message)
            continue
        assert not fault, (msg, fault)
        assert (req.method, req.params, req.notification) == (
            msg["method"], msg.get("params"), "id" not in msg)
        m = METHODS.get(req.method)
        if m is not None:
            try:
                bind(m, req.params)
            except Fault as f:
                assert f.code == INVALID_PARAMS and f.message.startswith("invalid params: ")


@SETTINGS
@given(st.data())
def test_lines_of_messages_and_batches_through_the_parser_target(data):
    msgs = [m for m, _f in data.draw(st.lists(message(), max_size=5))]
    if msgs and data.draw(st.booleans()):
        msgs = [msgs]                                   # type: ignore[list-item]  # a batch
    run("jsonrpc", encode(data.draw, msgs))


@pytest.fixture(scope="module")
def server():
    yield fuzz_server.served()
    fuzz_server.close_served()    # the robot runs in real time: not for the rest of the suite


@settings(SETTINGS, max_examples=25)
@given(st.data())
def test_messages_to_a_real_server_are_answered_as_the_protocol_says(server, data):
    who = data.draw(st.integers(0, 3))
    msgs = [m for m, _f in data.draw(st.lists(message(SAFE), min_size=1, max_size=6))]
    if data.draw(st.booleans()):
        msgs = [msgs]                                   # type: ignore[list-item]
    body = encode(data.draw, msgs)
    result = run("server", bytes([who]) + body)
    assert result.answers == fuzz_server.expected_answers(body, fuzz_server.SERVER_MAX_LINE) \
        or result.closed


def test_the_oracle_counts_as_the_protocol_example_says():
    body = (b'{"jsonrpc":"2.0","id":5,"method":"status"\n'
            b'[{"jsonrpc":"2.0","id":6,"method":"reservation"},{"jsonrpc":"2.0","method":"ping"},'
            b'{"jsonrpc":"2.0","id":7,"method":"job","params":["job-1"]}]\n\n'
            b'[{"jsonrpc":"2.0","method":"ping"}]\n[]\n' + b"x" * 3000 + b"\n")
    assert fuzz_server.expected_answers(body, 2048) == Counter({0: 3, 2: 1})


# -- found and fixed -----------------------------------------------------------------------

@pytest.mark.parametrize("line, where", [
    (b'{"jsonrpc":"2.0","id":"\\udc00","method":"nope"}', "\\udc00"),
    (b'{"jsonrpc":"2.0","id":1,"method":"call","params":["X","\\ud800"]}', "\\ud800"),
    (b'{"\\uDBFF":1}', "\\udbff")])
def test_an_unpaired_surrogate_is_a_parse_error(line, where):
    with pytest.raises(Fault) as err:
        loads(line)
    assert err.value.code == PARSE_ERROR
    assert err.value.message == (f"parse error: an unpaired surrogate {where} in a string "
                                 "(not Unicode text)")
    assert loads(b'["\\ud83d\\ude00"]') == ["\U0001f600"]     # a pair is one character


def test_a_line_that_is_not_utf8_is_a_parse_error():
    line = '{"jsonrpc":"2.0","id":1,"method":"ping"}'.encode("utf-16-le")
    assert json.loads(line) == {"jsonrpc": "2.0", "id": 1, "method": "ping"}  # bytes: UTF-16
    with pytest.raises(Fault, match=r"^parse error: Expecting property name") as err:
        loads(line)
    assert err.value.code == PARSE_ERROR
    with pytest.raises(Fault, match=r"^parse error: not UTF-8 text \(invalid start byte at "
                                    r"byte 0\)"):
        loads(b"\xff{}")


def test_the_server_answers_an_unpaired_surrogate_id_and_goes_on(server):
    result = run("server", b"\x02" + (fuzz_server.ROOT / "tests" / "fuzz_corpus" / "server"
                                      / "unpaired-surrogate").read_bytes()[1:])
    assert result.answers == Counter({0: 3}) and result.codes == Counter({-32700: 2})


def test_token_file_lines_count_newlines_only(tmp_path):
    path = tmp_path / "tokens"
    path.write_bytes("a\x85b pcs short\nop operator short\n".encode())
    os.chmod(path, 0o600)
    with pytest.raises(InputError) as err:
        TokenFile.load(path)
    assert [(p.line, p.message) for p in err.value.problems] == [
        (1, "expected NAME ROLE TOKEN, got 4 field(s)"),
        (2, "token: expected 16 to 256 characters of A-Z a-z 0-9 - _")]


# -- found by fuzzing, fixed ----------------------------------------------------------------

@pytest.mark.parametrize("name", ["a\x00b", "*", "Pick*", ""])
def test_script_source_of_a_name_with_nul_or_a_pattern_is_an_application_error(server, name):
    # a NUL made Path.resolve() raise ValueError (-32603); a pattern such as "*" went to
    # rglob and answered some script's text
    msg = {"jsonrpc": "2.0", "id": 1, "method": "script_source", "params": [name]}
    result = run("server", b"\x01" + json.dumps(msg).encode())
    assert not result.known, result
    assert -32603 not in result.codes, result
    assert sum(result.codes.values()) == 1, result   # an error, not a script's text
