"""Shared harness of the console tests (no tests of its own).

Each test gets a real robot on the simulated lab, accelerated and driven on
a thread of its own (``Robot.start_in_thread``: a loaded machine slows the
lab down instead of tripping its timeouts), the console on it headless with
``run_test()``, and waits for conditions with timeouts, never fixed sleeps.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import itertools
import math
import time
from collections.abc import AsyncIterator, Callable, Coroutine
from pathlib import Path
from typing import Any

from textual import events
from textual.pilot import Pilot

from labbot_core.api.client import InProcessClient
from labbot_core.config import load_config
from labconsole.app import ConsoleApp
from labconsole.embedded import embedded_client, stop_embedded
from labconsole.screenshot import screen_lines

#: generous: the suite runs two workers on two cores shared with other work
TIMEOUT = 60.0


def run_async(fn: Callable[..., Coroutine[Any, Any, None]]) -> Callable[..., None]:
    """Run an ``async def`` test in its own event loop (no pytest-asyncio needed)."""
    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> None:
        asyncio.run(fn(*args, **kwargs))
    return wrapper


_CHARS = {"enter": "\r", "space": " ", "tab": "\t", "escape": "\x1b",
          "question_mark": "?"}


async def press(pilot: Pilot[Any], *keys: str) -> None:
    """Keys as a terminal delivers them, each followed by the screen settling.

    Not ``Pilot.press``: that waits for the whole process to go idle after
    each key (up to 2 s), which a process running an embedded robot never is.
    """
    app = pilot.app
    for key in keys:
        char = _CHARS.get(key, key if len(key) == 1 else None)
        app.post_message(events.Key(key, char))
        await pilot.pause(0)


async def choose(pilot: Pilot[Any], select_id: str, downs: int) -> None:
    """Pick an option of a Select by keyboard: open it, ``downs`` times down, enter."""
    from textual.widgets import Select

    app = pilot.app
    await wait_for(pilot, lambda: isinstance(app.focused, Select)
                   and app.focused.id == select_id, f"{select_id} focused")
    sel = app.focused
    await press(pilot, "enter")
    await wait_for(pilot, lambda: sel.expanded, f"{select_id} open")
    await pilot.pause(0.1)
    for _ in range(downs):
        await press(pilot, "down")
    await press(pilot, "enter")
    await wait_for(pilot, lambda: not sel.expanded, f"{select_id} closed")


def sim_config(**overrides: Any):
    return load_config(None, sim=True, overrides=overrides or None)


async def wait_for(pilot: Pilot[Any], cond: Callable[[], Any], what: str,
                   timeout: float = TIMEOUT) -> Any:
    """Let the app run until ``cond()`` is true; fail naming ``what`` after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        value = cond()
        if value:
            return value
        if time.monotonic() > deadline:
            shown = ""
            app = getattr(pilot, "app", None)
            if app is not None:
                try:
                    shown = "; the screen:\n" + screen(app)
                except Exception:  # the screen itself is what broke
                    shown = ""
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}{shown}")
        await pilot.pause(0.05)


def wait_job(client: InProcessClient, job_id: str, timeout: float = TIMEOUT) -> dict[str, Any]:
    """Block until the job ends (for set-up done through the client, not the console)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.job(job_id)
        if job["state"] not in ("queued", "running"):
            return job
        time.sleep(0.02)
    raise AssertionError(f"job {job_id} still running after {timeout:g} s")


def run_function(client: InProcessClient, name: str) -> dict[str, Any]:
    job = wait_job(client, client.call(name)["id"])
    assert job["state"] == "done", job
    return job


def screen(app: ConsoleApp) -> str:
    return "\n".join(screen_lines(app))


def loaded(app: ConsoleApp) -> bool:
    return bool(app.state.attributes and app.functions and app.state.pose is not None
                and app.query_one("#map").lab_map is not None)


@contextlib.asynccontextmanager
async def console(size: tuple[int, int] = (120, 40), *, client: InProcessClient | None = None,
                  store: Path | None = None, pace: float | None = None,
                  ) -> AsyncIterator[tuple[Pilot[Any], ConsoleApp, InProcessClient]]:
    """The console on an embedded robot, loaded (map, pose, attributes, functions)."""
    if client is None:
        client = embedded_client(sim_config(), realtime=False, pace=pace, store=store)
    app = ConsoleApp(client, robot_name="labbot-1 (sim)", status_every=0.5)
    try:
        async with app.run_test(size=size) as pilot:
            await wait_for(pilot, lambda: loaded(app), "the console to load")
            yield pilot, app, client
    finally:
        stop_embedded(client)


def point_along(path: list[tuple[float, float]], distance: float) -> tuple[float, float]:
    """The point ``distance`` metres along a polyline."""
    for (ax, ay), (bx, by) in itertools.pairwise(path):
        seg = math.dist((ax, ay), (bx, by))
        if distance <= seg:
            f = distance / seg
            return (ax + f * (bx - ax), ay + f * (by - ay))
        distance -= seg
    return path[-1]
