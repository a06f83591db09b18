"""The embedded robot of the console: Robot.start_in_thread, attribute_values, stopping."""

from __future__ import annotations

import threading
import time

import pytest

from labbot_core.api.client import InProcessClient, RobotClient
from labbot_core.api.robot import Robot
from labbot_core.errors import LabBotError
from labconsole.embedded import embedded_client, stop_embedded
from tests.test_console_support import run_function, sim_config


def test_an_accelerated_robot_driven_on_its_thread_answers_other_threads():
    client = embedded_client(sim_config(), realtime=False, pace=None)
    robot = client.robot
    try:
        assert robot._thread is not None and robot._thread.name == "labbot-robot"
        # calls from two other threads at once are carried out on the robot's thread
        results: list[dict] = []
        threads = [threading.Thread(target=lambda: results.append(client.status()))
                   for _ in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
        assert len(results) == 2 and all(r["attributes"]["holding"] == "charger"
                                         for r in results)
        job = run_function(client, "UnparkCharger")
        assert job["results"][0]["function"] == "UnparkCharger"
        assert client.attributes()["holding"] == "false"
    finally:
        client.close()
    assert not robot._thread or not robot._thread.is_alive()


def test_pace_caps_the_clock_to_a_multiple_of_the_wall_clock():
    client = embedded_client(sim_config(), realtime=False, pace=2.0)
    try:
        t0, w0 = client.status()["time"], time.monotonic()
        time.sleep(1.5)
        rate = (client.status()["time"] - t0) / (time.monotonic() - w0)
        assert rate <= 2.0 * 1.05, rate          # never ahead of the pace
        assert rate > 0.5, rate                  # and not stalled (a loaded machine lags)
    finally:
        client.close()


def test_start_in_thread_refuses_a_real_time_clock_and_a_bad_pace():
    robot = Robot(sim_config(), realtime=True)
    try:
        with pytest.raises(LabBotError, match="drives an accelerated clock"):
            robot.start_in_thread()
    finally:
        robot.close()
    robot = Robot(sim_config(), realtime=False)
    try:
        with pytest.raises(LabBotError, match="pace must be positive"):
            robot.start_in_thread(pace=0.0)
    finally:
        robot.close()


def test_a_crash_of_the_clock_loop_is_published_and_refuses_later_calls():
    client = embedded_client(sim_config(), realtime=False)
    robot = client.robot
    sub = robot.subscribe(["robot_halted"])
    try:
        def boom() -> None:
            raise RuntimeError("a driver bug")
        robot.clock.call_soon(boom)
        ev = sub.get(30)
        assert ev is not None and ev.payload["reason"] == "RuntimeError: a driver bug"
        robot._thread.join(10)
        with pytest.raises(LabBotError, match="the robot's clock stopped: RuntimeError"):
            client.status()
    finally:
        client.close()


def test_attribute_values_from_the_tables_and_through_script_source():
    client = InProcessClient(Robot(sim_config(), realtime=False))
    try:
        direct = client.attribute_values()
        # the interface's own way (what a remote client inherits): attributes.txt
        generic = RobotClient.attribute_values(client)
        assert direct == generic
        assert direct["gripper"] == ["empty", "nunc", "cedex"]
        assert direct["holding"][:2] == ["false", "charger"]
        assert "unknown" not in direct["holding"]
    finally:
        client.close()


def test_stopping_the_embedded_robot_aborts_a_running_job_first():
    client = embedded_client(sim_config(), realtime=False, pace=4.0)
    robot = client.robot
    run_function(client, "UnparkCharger")
    job = client.call("PickCedexCedex")
    deadline = time.monotonic() + 30
    while client.status()["motion"]["state"] == "idle" and time.monotonic() < deadline:
        time.sleep(0.02)
    stop_embedded(client)
    # aborted in a controlled way and recorded, before the record was closed
    assert robot.jobs[job["id"]].state.value == "aborted"
    assert robot.jobs[job["id"]].error.startswith("PickCedexCedex aborted")
    assert not robot._thread or not robot._thread.is_alive()
