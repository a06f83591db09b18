"""Fault injection on the whole robot in the simulated lab (issue 10).

Each fault acts where the real one would (the wire, the device, the lab; see
``labbot_core/sim/faults.py``). For each: the safe behaviour (a stop, the
state left behind, the event, the message to the operator) and that nothing
already recorded is lost or changed.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from labbot_core.api.robot import Robot
from labbot_core.api.types import JobInfo, JobState
from labbot_core.config import load_config
from labbot_core.errors import LabBotError
from labbot_core.events import Event
from labbot_core.localization.localizer import LocalizationStatus
from labbot_core.motion.controller import MoveState
from labbot_core.store import StoreError


class Bot:
    """A started accelerated robot, its event log, and helpers to run jobs."""

    def __init__(self, tmp_path: Path, **over: object) -> None:
        cfg = load_config(sim=True, overrides={"sim.clock": "accelerated", **over})
        self.robot = Robot(cfg, store_path=tmp_path / "labbot.db")
        self.events: list[Event] = []
        self.robot.events.subscribe(
            lambda e: self.events.append(e) if e.kind not in ("pose", "script_line") else None)
        self.robot.start()
        self.clock = self.robot.clock

    def call(self, function: str) -> JobInfo:
        return self.robot.call(function)

    def finish(self, job: JobInfo, timeout: float = 900.0) -> JobInfo:
        end = self.clock.now() + timeout
        while job.state in (JobState.QUEUED, JobState.RUNNING):
            assert self.clock.now() < end, f"{job.name} still {job.state} at {job.current}"
            self.clock.run_for(1.0)
        return job

    def run(self, function: str) -> JobInfo:
        return self.finish(self.call(function))

    def until(self, cond: object, timeout: float = 120.0, step: float = 0.1) -> None:
        end = self.clock.now() + timeout
        while not cond():  # type: ignore[operator]
            assert self.clock.now() < end, "condition not reached in time"
            self.clock.run_for(step)

    def of(self, kind: str) -> list[Event]:
        return [e for e in self.events if e.kind == kind]

    def ends(self) -> list[tuple[str | None, str]]:
        return [(e.function, e.result) for e in self.robot.store.audit(kinds=["end"])]

    def moving(self) -> bool:
        v, w = self.robot.platform.sim.truth.velocity()
        return abs(v) > 1e-4 or abs(w) > 1e-4

    def close(self) -> None:
        self.robot.close()


@pytest.fixture
def bot(tmp_path: Path):  # type: ignore[no-untyped-def]
    b = Bot(tmp_path)
    assert b.run("UnparkCharger").state is JobState.DONE
    yield b
    b.close()


def _record(bot: Bot) -> list[tuple[int, str, str]]:
    return [(e.id, e.kind, e.result) for e in bot.robot.store.audit()]


def test_a_laser_falling_silent_stops_the_platform_until_it_returns(bot: Bot) -> None:
    # a silent scanner is a blind protective field: the platform stops and waits
    job = bot.call("PickCedexCedex")
    bot.until(bot.moving)
    bot.clock.run_for(2.0)
    bot.robot.faults.inject("laser_silent", scanner="front")
    bot.until(lambda: bot.robot.platform.localizer.status is LocalizationStatus.DEGRADED,
              timeout=2.0)
    bot.until(lambda: not bot.moving(), timeout=5.0)
    stops = bot.of("motion_stop")
    assert stops and stops[-1].payload == {"reason": "localization degraded",
                                           "detail": "laser front silent"}
    status = bot.robot.status()
    assert status["localization"]["reason"] == "laser front silent"
    assert status["motion"]["state"] == "waiting_for_localization"
    bot.clock.run_for(30.0)
    assert not bot.moving() and job.state is JobState.RUNNING
    bot.robot.faults.clear("laser_silent")
    bot.finish(job)
    assert job.state is JobState.DONE, job.error
    assert bot.robot.platform.localizer.status is LocalizationStatus.OK


def test_a_laser_silent_before_a_move_holds_it_until_the_laser_returns(bot: Bot) -> None:
    # the soak found it: a laser falling silent while the platform stood (the arm working)
    # failed the next mobile move outright; now the move waits as one under way does
    r = bot.robot
    r.faults.inject("laser_silent", scanner="rear")
    bot.until(lambda: r.platform.localizer.status is LocalizationStatus.DEGRADED, 5.0)
    job = bot.call("PickCedexCedex")
    bot.until(lambda: r.platform.motion.state is MoveState.WAITING_FOR_LOCALIZATION, 10.0)
    bot.clock.run_for(20.0)
    assert not bot.moving() and job.state is JobState.RUNNING
    stops = bot.of("motion_stop")
    assert stops[-1].payload == {"reason": "localization degraded",
                                 "detail": "laser rear silent"}
    r.faults.clear("laser_silent")
    bot.finish(job)
    assert job.state is JobState.DONE, job.error
    assert any(e.payload.get("reason") == "localization OK again"
               for e in bot.of("motion_resumed"))


def test_garbage_and_bad_crcs_on_a_laser_line_are_counted_and_survived(bot: Bot) -> None:
    job = bot.call("PickCedexCedex")
    bot.until(bot.moving)
    drv = next(d for d in bot.robot.platform.lasers if d.name == "front")
    before = dict(drv.counters)
    for _ in range(5):
        bot.robot.faults.inject("laser_garbage", scanner="front", garbage=200, bad_crcs=3)
        bot.clock.run_for(0.5)
    bot.finish(job)
    assert job.state is JobState.DONE, job.error
    assert drv.counters["crc_errors"] >= before.get("crc_errors", 0) + 15
    assert drv.counters["garbage_bytes"] > before.get("garbage_bytes", 0)


def test_a_drive_heartbeat_lost_mid_move_stops_the_platform_and_fails_the_function(
        bot: Bot) -> None:
    recorded = _record(bot)
    job = bot.call("PickCedexCedex")
    bot.until(bot.moving)
    bot.clock.run_for(2.0)
    bot.robot.faults.inject("drive_heartbeat", drive="left")
    bot.finish(job)
    assert job.state is JobState.FAILED
    assert "PickCedexCedex.seq" in job.error and "drive" in job.error and "lost" in job.error
    bot.clock.run_for(1.0)
    assert not bot.moving()
    assert bot.ends()[-1] == ("PickCedexCedex", "failed")
    # what the function may have changed is unknown until an operator confirms it
    assert "gripper" in bot.robot.status()["unknown"]
    assert _record(bot)[:len(recorded)] == recorded
    assert any(e.payload.get("state") == "failed" for e in bot.of("job"))


def test_a_frozen_gyro_goes_stale_and_the_platform_drives_on(bot: Bot) -> None:
    job = bot.call("PickCedexCedex")
    bot.until(bot.moving)
    bot.robot.faults.inject("gyro_freeze")
    bot.until(lambda: bot.robot.platform.gyro.is_stale, timeout=2.0)
    bot.finish(job)
    assert job.state is JobState.DONE, job.error
    truth = bot.robot.platform.sim.truth.pose()
    est = bot.robot.platform.localizer.estimate().pose
    assert math.hypot(truth.x - est.x, truth.y - est.y) < 0.02


def test_black_camera_frames_fail_the_function_at_the_vision_line(bot: Bot) -> None:
    recorded = _record(bot)
    bot.robot.faults.inject("camera_black")
    job = bot.run("PickCedexCedex")
    assert job.state is JobState.FAILED
    assert "confirmmodel cedex" in job.error
    assert not bot.robot.parts.arm.moving
    assert bot.robot.parts.workcell.held is None  # it never reached for the cup
    assert bot.ends()[-1] == ("PickCedexCedex", "failed")
    assert _record(bot)[:len(recorded)] == recorded


def test_a_stuck_centrifuge_lid_fails_the_unload_with_the_devices_reason(bot: Bot) -> None:
    r = bot.robot
    # a tube spun earlier waits in the centrifuge (set up on the lab and the books)
    c = r.parts.devices.centrifuge
    tube = r.parts.devices.maker.make("nunc")
    c.cage.place(0, tube)
    c.close_lid()
    r.inventory.confirm("centrifuge", 0, "full")
    r.confirm_state({"centrifugeloaded": "true"})
    r.faults.inject("centrifuge_lid_stuck")
    job = bot.run("StopAndUnloadCentrifuge")
    assert job.state is JobState.FAILED
    assert "centrifuge" in job.error and "stuck" in job.error
    assert c.lid == "closed" and c.cage.items[0] is tube
    assert [e for e in bot.of("device") if e.payload.get("what") == "refused"]


def test_an_obstacle_that_never_clears_holds_the_platform_until_aborted(bot: Bot) -> None:
    r = bot.robot
    job = bot.call("PickCedexCedex")
    bot.until(lambda: r.platform.sim.truth.distance > 0.6)  # on the first straight
    truth = r.platform.sim.truth.pose()
    # someone stands 1.2 m ahead on the path and stays
    r.faults.inject("obstacle", x=truth.x + 1.2 * math.cos(truth.phi),
                    y=truth.y + 1.2 * math.sin(truth.phi))
    bot.until(lambda: r.platform.motion.state is MoveState.WAITING_FOR_CLEARANCE, 10.0)
    bot.clock.run_for(2.0)
    assert not bot.moving()
    # occupied on every scan of both scanners: the rear one seeing nothing clears nothing
    seen = []
    for _ in range(60):
        bot.clock.run_for(0.05)
        seen.append(r.platform.motion.field_occupied)
    assert all(seen), f"the field read clear on {seen.count(False)} of {len(seen)} looks"
    person = r.faults._people[0]
    stop = r.platform.sim.truth.pose()
    assert math.hypot(stop.x - person.waypoints[0][0], stop.y - person.waypoints[0][1]) > 0.5
    assert bot.of("obstacle_stop") or bot.of("motion")
    with pytest.raises(LabBotError, match="occupied"):
        r.acknowledge()
    bot.clock.run_for(60.0)
    assert r.platform.motion.state is MoveState.WAITING_FOR_CLEARANCE
    assert job.state is JobState.RUNNING
    r.abort()
    bot.finish(job, timeout=30.0)
    assert job.state is JobState.ABORTED
    assert not bot.moving()
    assert bot.ends()[-1] == ("PickCedexCedex", "failed")


def test_a_person_seen_by_one_scanner_keeps_the_field_occupied(bot: Bot) -> None:
    """Only the front scanner sees the person: the rear one's empty scans clear nothing."""
    from tests.test_console_support import point_along

    r = bot.robot
    pose = r.status()["pose"]
    st = r.map.station("cedex")
    path = r.platform.planner.plan((pose["x"], pose["y"]), (st.x, st.y)).points
    x, y = point_along([tuple(p) for p in path], 1.6)
    r.faults.inject("obstacle", x=x, y=y)
    job = bot.call("PickCedexCedex")
    bot.until(lambda: r.platform.motion.state is MoveState.WAITING_FOR_CLEARANCE, 60.0)
    # the field as it stands after each scan of each scanner (listeners run in order,
    # so these run after the controller's check of the same scan)
    seen: list[tuple[str, bool]] = []
    for laser in r.platform.lasers:
        laser.add_listener(lambda scan: seen.append((scan.scanner,
                                                     r.platform.motion.field_occupied)))
    bot.clock.run_for(3.0)
    assert len({name for name, _ in seen}) == 2, seen
    clear = [name for name, occupied in seen if not occupied]
    assert not clear, f"the field read clear after {len(clear)} of {len(seen)} scans {clear[:3]}"
    with pytest.raises(LabBotError, match="occupied"):
        r.acknowledge()
    r.abort()
    bot.finish(job, timeout=30.0)
    assert job.state is JobState.ABORTED


def test_a_platform_pushed_off_its_pose_is_lost_and_refuses_to_drive(bot: Bot) -> None:
    r = bot.robot
    r.faults.inject("push", dx=0.6, dy=0.3, dphi=0.4)
    bot.until(lambda: r.platform.localizer.status is LocalizationStatus.LOST, 10.0)
    job = bot.run("PickCedexCedex")
    assert job.state is JobState.FAILED
    assert "locali" in job.error
    assert not bot.moving()


def test_a_full_disk_refuses_the_function_before_anything_moves(bot: Bot) -> None:
    r = bot.robot
    r.store.limit_pages(r.store.page_count())
    for size in (2000, 500, 100, 10, 0):  # fill the quota up: the disk is full now
        with pytest.raises(StoreError):
            for k in range(10_000):
                r.store.record_action("test", f"filler {k} " + "x" * size)
    recorded = _record(bot)
    at = r.platform_ops.at
    job = bot.run("PickCedexCedex")
    assert job.state is JobState.FAILED
    assert "labbot.db" in job.error and "full" in job.error
    bot.clock.run_for(2.0)
    assert not bot.moving() and r.platform_ops.at == at and not r.parts.arm.moving
    assert r.parts.arm.margin_log == []  # the arm never moved
    r.store.limit_pages(1_000_000)
    assert _record(bot) == recorded  # nothing lost, nothing half-written
    # with room again the robot works on
    assert bot.run("PickCedexCedex").state is JobState.DONE
