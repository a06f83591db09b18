"""The robot in the console's own process: ``labbot console --sim``, tests, the benchmark."""

from __future__ import annotations

import time
from pathlib import Path

from labbot_core.api.client import InProcessClient
from labbot_core.api.robot import Robot
from labbot_core.config import Config
from labbot_core.errors import LabBotError

__all__ = ["embedded_client", "stop_embedded"]


def embedded_client(config: Config, *, who: str = "operator", store: str | Path | None = None,
                    realtime: bool = True, pace: float | None = None) -> InProcessClient:
    """A started robot on ``config`` and the client on it (closing the client stops it).

    ``realtime`` runs its clock on the wall clock (the console's ``--sim``);
    otherwise the clock is accelerated and driven on a thread of its own, at
    most ``pace`` times the wall clock (tests and benchmarks: a loaded machine
    then slows the simulated lab down instead of tripping its timeouts).
    ``store`` keeps the durable record in that file (None: a temporary one).
    """
    robot = Robot(config, realtime=realtime, store_path=store)
    try:
        if realtime:
            robot.start()
        else:
            robot.start_in_thread(pace=pace)
    except BaseException:
        robot.close()
        raise
    return InProcessClient(robot, who=who, owns=True)


def stop_embedded(client: InProcessClient, timeout: float = 15.0) -> None:
    """Stop the embedded robot; a job still running is aborted first, and waited for.

    Quitting the console stops its robot: in a controlled way (the abort is
    recorded, the attributes it leaves unknown are asked for next time), not
    by pulling the record out from under a function in the middle.
    """
    try:
        job = client.status().get("job")
        if job and job.get("state") in ("queued", "running"):
            client.abort()
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and \
                    client.job(job["id"])["state"] in ("queued", "running"):
                time.sleep(0.05)
    except LabBotError:
        pass   # the robot is already gone: nothing left to stop but the devices
    finally:
        client.close()
