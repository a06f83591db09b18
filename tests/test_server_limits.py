"""The daemon's limits: too many connections, silent clients, slow subscribers, floods.

Each test starts a server of its own, with small limits, on the module's robot
(real time, simulated lab), and checks both sides: the client over the limit
is told why and dropped, and the others (and the robot) go on undisturbed.
"""

from __future__ import annotations

import json
import socket
import threading
import time

import pytest

from labbot_core.server import RemoteClient
from labbot_core.server import errors as E
from tests.test_server_support import START, Raw, error_of, served, wait_until


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with served(tmp_path_factory.mktemp("limits")) as s:
        yield s


@pytest.fixture
def server(lab):
    made = []

    def make(**settings):
        srv = lab.another_server(**settings)
        made.append(srv)
        return srv

    yield make
    for srv in made:
        srv.close()


def raw(lab, srv, name=None):
    r = Raw(srv.address)
    if name is not None:
        r.hello(name, lab.token(name))
    return r


def test_too_many_connections_are_refused_without_disturbing_the_others(lab, server):
    srv = server(max_connections=3)
    first = [raw(lab, srv, "operator"), raw(lab, srv, "anna"), raw(lab, srv)]
    extra = raw(lab, srv)
    a = extra.msg()
    code, message = error_of(a)
    assert a["id"] is None and code == E.TOO_MANY_CONNECTIONS
    assert "the limit is 3" in message
    assert extra.closed_by_server()
    for r in first[:2]:
        assert r.request("attributes")["result"] == START
    first[2].hello("screen", lab.token("screen"))   # the unauthenticated one counts too
    first[0].close()
    wait_until(lambda: len(srv.connections) == 2, 5.0, "the server to see the close")
    later = raw(lab, srv, "operator")
    assert "result" in later.request("ping")
    for r in [*first[1:], extra, later]:
        r.close()


def test_idle_and_unauthenticated_clients_are_dropped(lab, server):
    srv = server(idle_timeout=0.6, auth_timeout=0.6)
    silent = raw(lab, srv, "operator")
    stranger = raw(lab, srv)            # connects and never says hello
    host, port = srv.address
    remote = RemoteClient(host, port, lab.token("anna"), who="anna")   # pings by itself
    chatty = raw(lab, srv, "pcs")
    t0 = time.monotonic()
    while time.monotonic() - t0 < 1.8:
        assert "result" in chatty.request("ping")
        time.sleep(0.15)
    code, message = error_of(silent.msg())
    assert code == E.IDLE_TIMEOUT and "nothing received for 0.6 s" in message
    assert silent.closed_by_server()
    code, message = error_of(stranger.msg())
    assert code == E.AUTH_REQUIRED and "not authenticated within 0.6 s" in message
    assert stranger.closed_by_server()
    assert remote.connected and remote.attributes() == START
    assert srv.stats["idle_closed"] == 1
    remote.close()
    for r in (silent, stranger, chatty):
        r.close()


def test_a_subscriber_too_far_behind_is_told_and_dropped(lab, server):
    """Events come faster than one subscriber reads: it alone is disconnected."""
    srv = server(max_backlog=200, write_buffer=8192)
    slow = socket.socket()
    slow.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    slow.connect(srv.address)
    r = Raw.__new__(Raw)
    r.sock, r.timeout, r.buf, r.ids = slow, 5.0, b"", 0
    r.hello("screen", lab.token("screen"))
    assert "result" in r.request("subscribe", {"kinds": ["flood"]})
    good = raw(lab, srv, "anna")
    assert "result" in good.request("subscribe", {"kinds": ["flood"]})
    got: list[int] = []

    def read_good():
        while len(got) < n:
            m = good.msg(timeout=10.0)
            if m.get("method") == "event":
                got.append(m["params"]["event"]["payload"]["i"])

    n = 20000
    reader = threading.Thread(target=read_good)
    reader.start()
    pad = "p" * 400
    for i in range(n):   # a burst of events on the robot's own bus, never to be dropped
        lab.robot.events.publish("flood", i=i, pad=pad)
    reader.join(30.0)
    assert got == list(range(n))          # the reading subscriber got every one, in order
    wait_until(lambda: srv.stats["too_slow"] == 1, 10.0, "the slow one to be dropped")
    assert lab.robot.status()["attributes"] == START   # the robot was not held up
    # the slow one, reading at last: the events it was sent, then why it was dropped
    slow.settimeout(5.0)
    data = b""
    while chunk := slow.recv(1 << 20):
        data += chunk
    last = json.loads(data.rstrip(b"\n").rsplit(b"\n", 1)[-1])
    code, message = error_of(last)
    assert code == E.TOO_SLOW and "more than 200 events behind" in message
    received = data.count(b'"method":"event"')
    assert 0 < received < n
    good.close()
    slow.close()


def test_pipelined_requests_are_all_answered_while_the_server_reads_no_faster(lab, server):
    srv = server(max_pending=8)
    greedy = raw(lab, srv, "operator")
    other = raw(lab, srv, "anna")
    n = 500
    greedy.send(b"".join(json.dumps({"jsonrpc": "2.0", "id": i, "method": "attributes"})
                         .encode() + b"\n" for i in range(n)))
    t0 = time.monotonic()
    assert other.request("attributes")["result"] == START
    assert time.monotonic() - t0 < 2.0
    ids = sorted(greedy.answer()["id"] for _ in range(n))
    assert ids == list(range(n))
    greedy.close()
    other.close()


def test_a_flood_of_malformed_lines_does_not_disturb_another_client(lab, server):
    srv = server()
    flood = raw(lab, srv, "operator")
    other = raw(lab, srv, "anna")
    bad = [b"{oops", b'{"jsonrpc":"2.0","id":1}', b'{"jsonrpc":"2.0","id":2,"method":"x"}',
           b'{"jsonrpc":"2.0","id":3,"method":"call","params":{"f":1}}', b"[]"]
    n = 3000
    flood.send(b"\n".join(bad[i % len(bad)] for i in range(n)) + b"\n")
    worst = 0.0
    for _ in range(20):
        t0 = time.monotonic()
        assert "result" in other.request("ping")
        worst = max(worst, time.monotonic() - t0)
    codes = [error_of(flood.answer())[0] for _ in range(n)]
    assert codes.count(E.PARSE_ERROR) == n // 5
    assert codes.count(E.METHOD_NOT_FOUND) == n // 5
    assert codes.count(E.INVALID_PARAMS) == n // 5
    assert codes.count(E.INVALID_REQUEST) == 2 * n // 5
    assert worst < 1.0
    assert "result" in flood.request("ping")
    flood.close()
    other.close()


def test_the_request_budget_paces_a_flood_and_answers_it_all(lab, server):
    srv = server(max_rate=200.0)           # bursts of 10, then 200 a second
    flood = raw(lab, srv, "operator")
    other = raw(lab, srv, "anna")
    n = 250
    t0 = time.monotonic()
    flood.send(b"".join(json.dumps({"jsonrpc": "2.0", "id": i, "method": "ping"}).encode()
                        + b"\n" for i in range(n)))
    flood.send([{"jsonrpc": "2.0", "id": f"b{i}", "method": "ping"} for i in range(50)])
    ids = [flood.answer(timeout=10.0)["id"] for _ in range(n)]
    batch = flood.answer(timeout=10.0)
    elapsed = time.monotonic() - t0
    assert ids == list(range(n))           # in order, none lost
    assert sorted(a["id"] for a in batch) == sorted(f"b{i}" for i in range(50))
    assert elapsed >= (n - 10) / 200.0 * 0.8   # paced: no faster than the budget allows
    assert "result" in other.request("ping", timeout=10.0)   # the others are served in turn
    assert srv.stats["budget_waits"] > 0
    flood.close()
    other.close()


def test_stats_count_what_the_server_did(lab, server):
    srv = server()
    with raw(lab, srv, "screen") as r:
        r.send(b"{nope\n")
        r.msg()
        st = r.request("stats")["result"]
    assert st["connections"] == 1 and st["authenticated"] == 1 and st["subscribers"] == 0
    assert st["counters"]["errors"] == 1 and st["counters"]["lines"] == 3
    assert st["robot"]["alive"] is True and st["robot"]["scheduler_calls"] > 0
    assert 0 <= st["robot"]["scheduler_overruns"] <= lab.robot.clock.overruns   # the counter
