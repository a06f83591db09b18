"""Who may do what over the network, through RemoteClient on a real socket.

One controlling client at a time (the reservation), the others read and
subscribe; any operator aborts, pauses, acknowledges and confirms whoever holds
it; an observer only reads. The record names who asked. Also: RemoteClient
returns what the in-process client returns and raises the same exceptions, a
pcs that reconnects and retries its request id gets the same job, and event
notifications arrive by kind, pose at the bounded rate.

A function held at a breakpoint (``UnparkCharger.seq`` line 2, its only motion)
keeps a job running without moving anything; the obstacle test moves for real.
"""

from __future__ import annotations

import json
import time

import pytest

from labbot_core.api.client import InProcessClient, RobotClient
from labbot_core.api.robot import FunctionRefused, RobotBusy, UnknownJob
from labbot_core.motion.controller import ResumeRefused
from labbot_core.server import ConnectionLost, NotPermitted, Reserved
from labbot_core.sim.people import Person
from tests.test_server_support import START, served, wait_until

BREAK = ("UnparkCharger.seq", 2)


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    # at half speed the real-time lab costs half the CPU and rides out twice the stall
    # (in wall time) of a loaded machine: the obstacle test moves for real
    with served(tmp_path_factory.mktemp("control"), {"sim.speed": 0.5}) as s:
        yield s


@pytest.fixture
def clients(lab):
    made = {}

    def get(name, **kw):
        if name not in made:
            made[name] = lab.client(name, **kw)
        return made[name]

    yield get
    for c in made.values():
        c.close()
    lab.robot.clear_breakpoint(*BREAK)
    lab.settle()


def as_json(value):
    """The value as JSON gives it back (the in-process client returns tuples for lists)."""
    return json.loads(json.dumps(value))


def finished(client, job, timeout):
    """Wait for ``job`` to end, and check that it ended done."""
    wait_until(lambda: client.job(job["id"])["state"] not in ("queued", "running"), timeout,
               f"{job['name']} to end", lambda: client.job(job["id"]))
    end = client.job(job["id"])
    assert end["state"] == "done", f"{end['name']} {end['state']}: {end['error']}"


def held_at_breakpoint(lab, client, request_id=None):
    """Start UnparkCharger through ``client`` and wait until it rests at the breakpoint."""
    client.set_breakpoint(*BREAK)
    job = client.call("UnparkCharger", request_id)
    wait_until(lambda: lab.robot.status()["script"]["state"] == "paused", 10.0,
               "the breakpoint")
    return job


def test_remote_client_answers_as_the_in_process_one(lab, clients):
    remote = clients("screen")
    assert isinstance(remote, RobotClient)
    local = InProcessClient(lab.robot, who="screen", owns=False)
    assert remote.functions() == as_json(local.functions())
    assert remote.attributes() == local.attributes() == START
    assert remote.map_text() == local.map_text()
    assert remote.script_source("UnparkCharger.seq") == local.script_source("UnparkCharger.seq")
    assert remote.samples() == local.samples() == []
    st = remote.status()
    assert set(st) == set(local.status())
    assert st["attributes"] == START and st["job"] is None
    with pytest.raises(UnknownJob, match="no job 'job-0'"):
        remote.job("job-0")
    with pytest.raises(ResumeRefused, match="nothing to acknowledge"):
        clients("anna").acknowledge()


def test_one_controller_at_a_time(lab, clients):
    pcs, lims, anna, screen = (clients(n) for n in ("pcs", "lims", "anna", "screen"))
    info = pcs.reserve()
    assert info["holder"] == "pcs" and 29.0 < info["expires_in"] <= 30.0
    for other in (lims, anna):
        with pytest.raises(Reserved, match="pcs holds the reservation") as exc:
            other.call("UnparkCharger")
        assert exc.value.data["holder"] == "pcs"
        with pytest.raises(Reserved):
            other.resume()
        with pytest.raises(Reserved):
            other.set_breakpoint(*BREAK)
    with pytest.raises(NotPermitted, match="screen is observer"):
        screen.call("UnparkCharger")
    with pytest.raises(NotPermitted, match="only an operator may"):
        pcs.restock({"nunc_tubes": 24})
    # readers are served meanwhile
    assert screen.status()["attributes"] == START
    assert anna.reservation()["holder"] == "pcs"
    # the holder lets go: the next controller takes it with its call
    assert pcs.release() is True
    assert pcs.release() is False
    assert anna.reservation() is None
    job = held_at_breakpoint(lab, anna)
    assert job["who"] == "anna"
    assert pcs.reservation()["holder"] == "anna"
    with pytest.raises(Reserved, match="anna holds"):
        pcs.call("ParkCharger")
    anna.abort()


def test_any_operator_aborts_and_confirms_whoever_holds_the_reservation(lab, clients):
    pcs, lims, anna, screen = (clients(n) for n in ("pcs", "lims", "anna", "screen"))
    job = held_at_breakpoint(lab, pcs)
    with pytest.raises(RobotBusy, match=job["id"]):
        pcs.call("ParkCharger")
    with pytest.raises(Reserved):
        lims.abort()          # the pcs role aborts only what it controls
    with pytest.raises(NotPermitted):
        screen.abort()
    anna.pause()              # an operator's stop: accepted
    anna.abort()
    wait_until(lambda: pcs.job(job["id"])["state"] == "aborted", 10.0, "the abort")
    # the interrupted function's attributes are unknown until an operator confirms
    assert pcs.attributes()["holding"] == "unknown"
    with pytest.raises(FunctionRefused) as exc:
        pcs.call("UnparkCharger")
    assert [(u.attribute, u.required, u.current) for u in exc.value.unmet] == [
        ("holding", "charger", "unknown")]
    with pytest.raises(NotPermitted, match="only an operator"):
        pcs.confirm_state({"holding": "charger"})
    assert pcs.reservation()["holder"] == "pcs"
    anna.confirm_state({"holding": "charger"})
    assert screen.attributes() == START
    actions = [(e.client, e.cause) for e in lab.robot.store.audit(client="anna")
               if e.kind == "action"]
    assert ("anna", "abort") in actions
    assert ("anna", "confirmed the physical state") in actions
    begin = [e for e in lab.robot.store.audit(job=job["id"]) if e.kind == "begin"]
    assert [e.client for e in begin] == ["pcs"]


def test_a_reconnected_pcs_retrying_its_request_gets_the_same_job(lab, clients):
    first = lab.client("pcs")
    job = held_at_breakpoint(lab, first, request_id="pcs-round-7")
    first._transport.shutdown()        # the network goes away under the client
    wait_until(lambda: not first.connected, 5.0, "the client to see it")
    with pytest.raises(ConnectionLost):
        first.status()
    first.close()
    again = clients("pcs")             # the reservation is the client's, not the socket's
    retried = again.call("UnparkCharger", request_id="pcs-round-7")
    assert retried["id"] == job["id"]
    assert len(lab.robot.jobs) == len({j.id for j in lab.robot.jobs.values()})
    assert sum(1 for j in lab.robot.jobs.values() if j.request_id == "pcs-round-7") == 1
    again.abort()


def test_events_by_kind_and_pose_at_the_bounded_rate(lab, clients):
    pcs = clients("pcs")
    rate = lab.server.settings.pose_rate
    poses = pcs.subscribe(["pose"])
    every = pcs.subscribe()
    t0 = time.monotonic()
    n = 0
    while time.monotonic() - t0 < 2.0:
        ev = poses.get(0.5)
        if ev is not None:
            assert ev["kind"] == "pose" and {"x", "y", "phi"} <= set(ev["payload"])
            n += 1
    assert 0.6 * 2.0 * rate <= n <= 1.1 * 2.0 * rate + 1
    job = held_at_breakpoint(lab, pcs)
    pcs.abort()
    wait_until(lambda: pcs.job(job["id"])["state"] == "aborted", 10.0, "the abort")
    seen = []
    while (ev := every.get(1.0)) is not None:
        seen.append(ev)
        if ev["kind"] == "job" and ev["payload"].get("state") == "aborted":
            break
    kinds = [e["kind"] for e in seen]
    states = [e["payload"]["state"] for e in seen if e["kind"] == "job"]
    assert states == ["queued", "running", "aborted"]
    assert "job_progress" in kinds and "script_paused" in kinds
    assert "script_aborted" in kinds
    seqs = [e["seq"] for e in seen]
    assert seqs == sorted(seqs)
    every.close()
    poses.close()
    assert pcs.ping()["reservation"]["holder"] == "pcs"


def test_any_operator_acknowledges_an_obstacle_stop(lab, clients):
    """A person stands in front of the charger while the pcs parks; anna acknowledges."""
    pcs, anna = clients("pcs"), clients("anna")
    events = pcs.subscribe(["obstacle_stop", "motion_waiting", "field_clear", "job",
                            "acknowledged"])
    done = pcs.call("UnparkCharger")
    finished(pcs, done, 20.0)
    t = lab.robot.clock.now()
    lab.robot.platform.sim.crowd.add(Person(((0.45, 6.0),), 0.0, t, t + 2.0, radius=0.2))
    job = pcs.call("ParkCharger")

    def next_of(kind, timeout=10.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ev = events.get(0.5)
            if ev is not None and ev["kind"] == kind:
                return ev
        raise AssertionError(f"no {kind} event")

    stop = next_of("obstacle_stop")
    assert stop["payload"]["resume"] == "acknowledge"
    with pytest.raises(NotPermitted, match="only an operator"):
        pcs.acknowledge()
    wait_until(lambda: lab.robot.clock.now() > t + 2.2, 10.0, "the person to leave")
    wait_until(lambda: not lab.robot.status()["motion"]["field_occupied"], 5.0, "clear")
    anna.acknowledge()
    assert next_of("acknowledged")["payload"]["by"] == "anna"
    finished(pcs, job, 30.0)
    assert pcs.attributes() == START
    acks = [e for e in lab.robot.store.audit(client="anna")
            if e.cause == "acknowledged an obstacle stop"]
    assert len(acks) == 1
