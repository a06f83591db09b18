"""The platform sleeps on its charger (power save): idle hours cost (almost) no events.

On the accelerated simulated lab the whole robot parks, sleeps four hours
through ``Robot.idle_until`` and wakes up; the CAN bus (a tap on the
scheduler bus) and both laser lines (every byte each way on the direct
transports) must be silent while it sleeps, the scheduler must process only
a handful of calls, nothing may trip a supervision, the pose estimate must
stay put, and afterwards the robot must work. Then the refusals (a move and a
function while asleep, a sleep while moving) and the exact telegrams and
frames of the power-save protocol, on small rigs of one driver and its
emulated device, written out by hand from LMS200.md and CiA 301.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from labbot_core.api.robot import FunctionRefused, Robot
from labbot_core.api.types import JobState
from labbot_core.config import load_config
from labbot_core.events import Event, EventBus
from labbot_core.geometry import Pose2D
from labbot_core.hw.can_gyro import CanGyro
from labbot_core.hw.cia402 import Cia402Drive
from labbot_core.hw.drive import DriveState
from labbot_core.hw.lms200 import DirectTransport, Lms200
from labbot_core.localization.localizer import LocalizationStatus
from labbot_core.motion.controller import MoveState, PlatformAsleep, SleepRefused
from labbot_core.sim.drive_node import build_emulated_can
from labbot_core.sim.lms200_emulator import LaserSimParams, Lms200Emulator
from labbot_core.sim.raycast import LaserScene
from labbot_core.timing import Scheduler

FOUR_HOURS = 4 * 3600.0
#: supervision and fault events that must never fire around a sleep
ALARMS = ("drive_lost", "drive_fault", "drive_emcy", "drive_quick_stop", "gyro_stale",
          "robot_halted", "platform_sleep_failed")


@dataclass
class Snapshot:
    t: float
    calls: int
    can_frames: int
    laser_bytes: int
    scans_sent: int
    pose: Pose2D
    truth: Pose2D


@dataclass
class Slept:
    """What the module's one robot saw around its four hours of sleep."""

    robot: Robot
    events: list[Event]
    frames: list[tuple[float, int, bytes]]
    laser_io: list[tuple[float, str, str, bytes]]
    asleep: Snapshot
    before_wake: Snapshot
    t_end: float
    snapshots: list[Snapshot] = field(default_factory=list)

    def of(self, kind: str) -> list[Event]:
        return [e for e in self.events if e.kind == kind]


def _snapshot(robot: Robot, frames: list, laser_io: list) -> Snapshot:
    sim = robot.platform.sim
    return Snapshot(robot.clock.now(), robot.clock.calls, len(frames), len(laser_io),
                    sum(em.counters["scans_sent"] for em in sim.lasers.values()),
                    robot.platform.localizer.estimate().pose, sim.truth.pose())


def _record_laser_io(robot: Robot, laser_io: list) -> None:
    """Every byte between each laser driver and its emulator, both ways, with its time."""
    for laser in robot.platform.lasers:
        t = laser.transport
        assert isinstance(t, DirectTransport)
        write, to_host = t.write, t.to_host

        def w(data: bytes, _w=write, _t=t, name=laser.name) -> None:
            laser_io.append((_t.clock.now(), name, "to scanner", bytes(data)))
            _w(data)

        def h(data: bytes, _h=to_host, _t=t, name=laser.name) -> None:
            laser_io.append((_t.clock.now(), name, "to host", bytes(data)))
            _h(data)

        t.write = w            # type: ignore[method-assign]
        t.to_host = h          # type: ignore[method-assign]


def _run(robot: Robot, function: str, timeout: float = 900.0):
    job = robot.call(function)
    end = robot.clock.now() + timeout
    while job.state in (JobState.QUEUED, JobState.RUNNING):
        assert robot.clock.now() < end, f"{function} still {job.state}"
        robot.clock.run_for(1.0)
    return job


@pytest.fixture(scope="module")
def slept(tmp_path_factory: pytest.TempPathFactory) -> Slept:
    cfg = load_config(sim=True, overrides={"sim.clock": "accelerated"})
    robot = Robot(cfg, store_path=Path(tmp_path_factory.mktemp("sleep")) / "labbot.db")
    events: list[Event] = []
    robot.events.subscribe(lambda e: events.append(e) if e.kind not in ("pose", "script_line")
                           else None)
    robot.start()
    assert _run(robot, "UnparkCharger").state is JobState.DONE
    assert _run(robot, "ParkCharger").state is JobState.DONE
    assert robot.platform_ops.at == "charger"
    frames: list[tuple[float, int, bytes]] = []
    robot.platform.sim.can.bus.tap(lambda t, cid, data: frames.append((t, cid, data)))
    laser_io: list[tuple[float, str, str, bytes]] = []
    _record_laser_io(robot, laser_io)
    snaps: dict[str, Snapshot] = {}

    def on_sleep(_e: Event) -> None:
        snaps["asleep"] = _snapshot(robot, frames, laser_io)

    robot.events.subscribe(on_sleep, kinds=["platform_sleep"])
    t_end = robot.clock.now() + FOUR_HOURS
    # one look just before the wake-up begins (idle_until wakes at t_end - wake_time)
    robot.clock.call_at(t_end - robot.platform.wake_time - 1.0,
                        lambda: snaps.setdefault("before_wake",
                                                 _snapshot(robot, frames, laser_io)))
    robot.idle_until(t_end)
    out = Slept(robot, events, frames, laser_io, snaps["asleep"], snaps["before_wake"], t_end)
    yield out
    robot.close()


def test_idle_until_sleeps_four_hours_with_almost_no_events(slept):
    a, b = slept.asleep, slept.before_wake
    assert b.t - a.t > FOUR_HOURS - 10.0
    # four hours at full sensor rates would be about 20 million calls
    assert b.calls - a.calls < 20, b.calls - a.calls
    assert slept.robot.clock.now() == pytest.approx(slept.t_end)
    assert len(slept.of("platform_sleep")) == 1 and len(slept.of("platform_wake")) == 1
    wake = slept.of("platform_wake")[0].payload
    assert wake["settled"] is True and wake["localization"] == "ok"
    assert wake["took"] <= slept.robot.platform.wake_time


def test_the_bus_and_the_laser_lines_are_silent_while_asleep(slept):
    a, b = slept.asleep, slept.before_wake
    assert [f for f in slept.frames if a.t < f[0] < b.t + 1.0] == []
    assert b.can_frames == a.can_frames
    assert [x for x in slept.laser_io if a.t < x[0] < b.t + 1.0] == []
    assert b.scans_sent == a.scans_sent
    # the emulated devices have no timers left: the scanners stopped, the nodes silent
    sim = slept.robot.platform.sim
    assert all(em.streaming for em in sim.lasers.values())     # streaming again now
    assert sim.can.gyro.operational


def test_no_supervision_fires_and_the_pose_stays_put(slept):
    a, b = slept.asleep, slept.before_wake
    assert [e.kind for e in slept.events if e.kind in ALARMS] == []
    statuses = [e.payload["status"] for e in slept.of("localization_status")]
    assert "degraded" not in statuses and "lost" not in statuses
    assert statuses[-2:] == ["sleeping", "ok"]
    assert (b.pose.x, b.pose.y, b.pose.phi) == (a.pose.x, a.pose.y, a.pose.phi)
    # the true platform: its wheels were below 1e-9 rad/s when the truth paused, and the
    # gap is one standing step: under a micrometre
    assert math.hypot(b.truth.x - a.truth.x, b.truth.y - a.truth.y) < 1e-6
    assert abs(b.truth.phi - a.truth.phi) < 1e-6
    # awake: the estimate goes on from where it was, within the filter's noise
    loc = slept.robot.platform.localizer
    now = loc.estimate().pose
    assert math.hypot(now.x - a.pose.x, now.y - a.pose.y) < 0.005
    truth = slept.robot.platform.sim.truth.pose()
    assert math.hypot(now.x - truth.x, now.y - truth.y) < 0.02


def test_the_sleep_used_the_protocols(slept):
    """The frames and telegrams at the sleep's start, in the recorded traffic."""
    a = slept.asleep
    # only the sleep's traffic (before the platform_sleep snapshot); the recorders
    # started just before the sleep
    can = [(cid, d) for t, cid, d in slept.frames if t <= a.t]
    assert (0x000, bytes([0x02, 0x10])) in can                        # gyro: NMT stop
    for node in (1, 2):
        assert (0x600 + node, bytes.fromhex("2b17100000000000")) in can   # 0x1017 := 0
        assert (0x600 + node, bytes.fromhex("2316100100000000")) in can   # 0x1016:1 := 0
        assert (0x000, bytes([0x80, node])) in can                    # PRE-OPERATIONAL
    laser = [(n, d) for t, n, way, d in slept.laser_io if t <= a.t and way == "to scanner"]
    assert sorted(laser) == [("front", bytes.fromhex("0200020020253508")),
                             ("rear", bytes.fromhex("0200020020253508"))]
    # and the wake-up's
    woke = [(cid, d) for t, cid, d in slept.frames if t > a.t]
    assert (0x000, bytes([0x01, 0x10])) in woke                       # gyro: NMT start
    for node in (1, 2):
        assert (0x600 + node, bytes.fromhex("2b17100064000000")) in woke  # 100 ms
        assert (0x600 + node, bytes.fromhex("231610 01 fa007f00".replace(" ", ""))) in woke
        assert (0x000, bytes([0x01, node])) in woke
    streams = [d for t, n, way, d in slept.laser_io if t > a.t and way == "to scanner"]
    assert streams == [bytes.fromhex("0200020020243408")] * 2


def test_after_waking_the_robot_works(slept):
    robot = slept.robot
    assert robot.platform.drive.state is DriveState.ENABLED
    assert robot.platform.localizer.status is LocalizationStatus.OK
    assert _run(robot, "UnparkCharger").state is JobState.DONE
    task = robot.clock.spawn(robot.platform_ops.move_to("storage"))
    robot.clock.run_until_complete(task, timeout=300.0)
    st = robot.map.station("storage")
    pose = robot.platform.sim.truth.pose()
    assert math.hypot(pose.x - st.x, pose.y - st.y) < 0.05
    assert robot.platform.localizer.status is LocalizationStatus.OK
    assert [e.kind for e in slept.events if e.kind in ALARMS] == []


def test_a_move_and_a_function_while_asleep_are_refused(slept):
    robot = slept.robot
    if robot.platform_ops.at != "charger":
        assert _run(robot, "ParkCharger").state is JobState.DONE
    robot.clock.run_until_complete(robot.clock.spawn(robot.platform.sleep()), timeout=60.0)
    assert robot.platform.asleep
    task = robot.clock.spawn(robot.platform.motion.move_to("storage"))
    robot.clock.run_for(0.1)
    with pytest.raises(PlatformAsleep, match="asleep on the charger"):
        task.result()
    with pytest.raises(FunctionRefused, match="asleep on the charger"):
        robot.call("UnparkCharger")
    robot.clock.run_until_complete(robot.clock.spawn(robot.platform.wake()), timeout=60.0)
    assert not robot.platform.asleep
    assert _run(robot, "UnparkCharger").state is JobState.DONE


def test_a_sleep_while_moving_is_refused(slept):
    robot = slept.robot
    move = robot.clock.spawn(robot.platform_ops.move_to("storage"))
    end = robot.clock.now() + 10.0
    while robot.platform.motion.state is MoveState.IDLE:
        assert robot.clock.now() < end, "the move never started"
        robot.clock.run_for(0.05)
    sleep = robot.clock.spawn(robot.platform.sleep())
    robot.clock.run_for(0.01)
    with pytest.raises(SleepRefused, match="cannot sleep"):
        sleep.result()
    assert not robot.platform.asleep and not robot.platform.motion.asleep
    robot.clock.run_until_complete(move, timeout=300.0)


# -- the wire, on small rigs -----------------------------------------------------------
def _laser_rig(biolab):
    """An emulated LMS-200 on a direct link, and the real driver on it (not started)."""
    clock = Scheduler()
    params = LaserSimParams.defaults()
    scene = LaserScene(biolab, reflector_diameter=params.reflector_diameter)
    emu = Lms200Emulator(clock, scene, lambda t: Pose2D(6.0, 2.0, math.pi / 2),
                         np.random.default_rng(1), params)
    transport = DirectTransport(clock, port="direct:front")
    emu.connect_direct(transport)
    return clock, emu, transport, Lms200("front", clock, Pose2D(), transport)


def test_laser_pause_and_resume_telegrams(biolab):
    clock, emu, transport, driver = _laser_rig(biolab)
    scans: list = []
    driver.add_listener(scans.append)
    written: list[bytes] = []
    write = transport.write
    transport.write = lambda d: (written.append(bytes(d)), write(d))[1]  # type: ignore
    clock.run_until_complete(driver.start(), timeout=30.0)
    clock.run_for(0.5)
    assert scans
    written.clear()
    clock.run_until_complete(driver.pause(), timeout=5.0)
    assert written == [bytes.fromhex("0200020020253508")]   # values on request, CRC 35 08
    assert driver.state == "standby" and not emu.streaming
    n, sent, calls = len(scans), emu.counters["scans_sent"], clock.calls
    clock.run_for(600.0)
    assert len(scans) == n and emu.counters["scans_sent"] == sent
    assert clock.calls - calls <= 2          # a scan in flight at the switch, at most
    assert clock.pending() == 0              # no timer left: not the scan clock, no retry
    written.clear()
    clock.run_until_complete(driver.resume(), timeout=5.0)
    assert written == [bytes.fromhex("0200020020243408")]   # stream all values, CRC 34 08
    clock.run_for(0.2)
    assert driver.state == "streaming" and len(scans) - n >= 10
    assert scans[-1].t > 600.0


def test_laser_resume_restarts_a_scanner_that_was_power_cycled(biolab):
    clock, emu, _transport, driver = _laser_rig(biolab)
    clock.run_until_complete(driver.start(), timeout=30.0)
    clock.run_until_complete(driver.pause(), timeout=5.0)
    emu.baud = emu.power_on_baud          # the scanner lost power: back at 9600 baud
    clock.run_until_complete(driver.resume(), timeout=30.0)
    assert driver.state == "streaming" and driver.counters["resume_restarts"] == 1


@dataclass
class CanRig:
    sched: Scheduler
    drive: Cia402Drive
    gyro: CanGyro
    frames: list[tuple[float, int, bytes]]
    events: list[Event]
    can: object


@pytest.fixture
def can_rig():
    config = load_config()
    sched = Scheduler()
    bus = EventBus(sched)
    can = build_emulated_can(sched, config, rate_source=lambda t: 0.0, mode="accelerated")
    drive = Cia402Drive.from_config(sched, can.host, config, events=bus)
    gyro = CanGyro.from_config(sched, can.host, config, events=bus)
    frames: list[tuple[float, int, bytes]] = []
    events: list[Event] = []
    bus.subscribe(events.append)
    can.bus.tap(lambda t, cid, data: frames.append((t, cid, data)))
    sched.run_until_complete(drive.start(), timeout=2.0)
    sched.run_until_complete(gyro.start(), timeout=2.0)
    yield CanRig(sched, drive, gyro, frames, events, can)
    drive.close()
    gyro.stop()
    can.close()


def test_drive_and_gyro_sleep_frames_and_a_silent_bus(can_rig):
    r = can_rig
    r.sched.run_for(0.5)
    r.frames.clear()
    r.gyro.sleep()
    r.sched.run_until_complete(r.drive.sleep(), timeout=5.0)
    assert r.drive.asleep and r.drive.state is DriveState.OFF
    sent = [(cid, d) for _t, cid, d in r.frames]
    assert sent[0] == (0x000, bytes([0x02, 0x10]))                   # gyro NMT stop
    sdo = [(cid, d) for cid, d in sent if 0x580 < cid < 0x680]
    for node in (1, 2):
        mine = [(cid, d) for cid, d in sdo if cid & 0x7F == node]
        assert mine == [
            (0x600 + node, bytes.fromhex("2b17100000000000")),    # 0x1017 := 0 (u16)
            (0x580 + node, bytes.fromhex("6017100000000000")),    # download response
            (0x600 + node, bytes.fromhex("2316100100000000")),    # 0x1016:1 := 0 (u32)
            (0x580 + node, bytes.fromhex("6016100100000000")),
        ]
    assert (0x000, bytes([0x80, 1])) in sent and (0x000, bytes([0x80, 2])) in sent
    # the last host heartbeat goes before the consumers are off, none after
    last_sdo = max(k for k, (cid, _d) in enumerate(sent) if 0x580 < cid < 0x680)
    assert all(cid != 0x77F for cid, _d in sent[last_sdo + 1:])
    n = len(r.frames)
    r.sched.run_for(3600.0)
    assert len(r.frames) == n                 # silent: no heartbeat, SYNC, PDO, gyro frame
    assert r.sched.pending() <= 1             # at most the nodes' idle watch
    kinds = [e.kind for e in r.events]
    assert not {"drive_lost", "drive_emcy", "gyro_stale"} & set(kinds)
    for node in (r.can.left, r.can.right):
        assert node.counters.get("heartbeat_timeouts", 0) == 0
    assert r.can.gyro.nmt_commands == {"stop": 1}


def test_drive_and_gyro_wake_frames(can_rig):
    r = can_rig
    r.gyro.sleep()
    r.sched.run_until_complete(r.drive.sleep(), timeout=5.0)
    r.sched.run_for(600.0)
    r.frames.clear()
    fut = r.gyro.wake()
    r.sched.run_until_complete(r.drive.wake(), timeout=5.0)
    r.sched.run_until_complete(fut, timeout=1.0)
    assert r.drive.state is DriveState.ENABLED and not r.drive.asleep
    sent = [(cid, d) for _t, cid, d in r.frames]
    assert sent[0] == (0x000, bytes([0x01, 0x10]))                   # gyro NMT start
    requests = [(cid, d) for cid, d in sent if 0x600 < cid < 0x680]
    for node in (1, 2):
        mine = [d for cid, d in requests if cid == 0x600 + node]
        assert mine == [bytes.fromhex("2b17100064000000"),     # 0x1017 := 100 ms
                        bytes.fromhex("23161001fa007f00"),     # 0x1016:1 := host 127, 250 ms
                        bytes.fromhex("4061600000000000")]     # read the mode display
        assert (0x000, bytes([0x01, node])) in sent
    assert (0x77F, bytes([0x05])) in sent                     # the host heartbeat again
    assert r.drive.counters["wake_full_setup"] == 0
    r.sched.run_for(1.0)
    assert r.drive.state is DriveState.ENABLED and not r.gyro.is_stale
    hb = [t for t, cid, _d in r.frames if cid == 0x701]
    assert len(hb) >= 9                                       # the drive's heartbeat again


def test_a_drive_that_lost_its_configuration_gets_the_whole_setup(can_rig):
    r = can_rig
    r.sched.run_until_complete(r.drive.sleep(), timeout=5.0)
    r.can.left._reset_application()      # the drive lost power while the robot slept
    r.can.left._boot()
    r.sched.run_until_complete(r.drive.wake(), timeout=5.0)
    assert r.drive.state is DriveState.ENABLED
    assert r.drive.counters["wake_full_setup"] == 1


def _on_loop(robot: Robot, make, timeout: float = 60.0):
    """Run the coroutine ``make()`` as a task on a real-time robot's loop; its result."""
    task = robot._call(lambda: robot.clock.spawn(make()))
    end = time.monotonic() + timeout
    while not task.done():
        assert time.monotonic() < end, "still running"
        time.sleep(0.02)
    return task.result()


def test_sleep_and_wake_in_real_time_on_the_threaded_transports(tmp_path):
    # the same calls as above, on canopen over python-can's virtual bus and the lasers
    # on their ptys, each protocol thread and deadline running on the wall clock
    robot = Robot(load_config(sim=True), realtime=True, store_path=tmp_path / "labbot.db")
    alarms: list[Event] = []
    robot.events.subscribe(alarms.append, kinds=list(ALARMS))
    try:
        robot.start()
        platform = robot.platform
        _on_loop(robot, platform.sleep)
        assert platform.asleep and platform.drive.asleep and robot.platform.gyro.asleep
        time.sleep(1.0)       # asleep: no heartbeat is expected, none may be missed
        _on_loop(robot, platform.wake, timeout=120.0)
        assert not platform.asleep
        assert platform.drive.state is DriveState.ENABLED
        assert platform.localizer.status is LocalizationStatus.OK
        job = robot.call("UnparkCharger")
        end = time.monotonic() + 120
        while job.state in (JobState.QUEUED, JobState.RUNNING):
            assert time.monotonic() < end, "UnparkCharger still running"
            time.sleep(0.05)
        assert job.state is JobState.DONE, job.error
    finally:
        robot.close()
    assert alarms == []
