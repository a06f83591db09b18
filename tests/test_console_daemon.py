"""The console attached to a real daemon subprocess (``labbot serve --sim``)."""

from __future__ import annotations

import contextlib
import os
import re
import select
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO

ROOT = Path(__file__).resolve().parent.parent


def _port_from(proc: subprocess.Popen[bytes], timeout: float) -> int:
    """The port the daemon says it listens on (``--port 0``: any free one)."""
    assert proc.stdout is not None
    seen = b""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.5)
        if ready:
            chunk = os.read(proc.stdout.fileno(), 4096)
            if not chunk:
                break
            seen += chunk
            m = re.search(rb"(?:127\.0\.0\.1|localhost|port)[: ]+(\d{2,5})", seen)
            if m:
                return int(m.group(1))
    raise AssertionError(f"the daemon printed no port in {timeout:g} s: {seen[-2000:]!r}")


def _drain(stream: IO[bytes], into: list[bytes]) -> None:
    with contextlib.suppress(OSError, ValueError):   # closed at the end
        for line in iter(stream.readline, b""):
            into.append(line)


def test_the_console_on_a_daemon_runs_a_function(tmp_path):
    from labbot_core.server import RemoteClient, TokenFile
    from labconsole.app import ConsoleApp
    from tests.test_console_support import loaded, press, run_async, screen, wait_for

    env = dict(os.environ, XDG_STATE_HOME=str(tmp_path))
    reader: threading.Thread | None = None
    proc = subprocess.Popen([sys.executable, "-m", "labconsole", "serve", "--sim", "--port",
                             "0"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    try:
        port = _port_from(proc, 90)
        # read the daemon's log from here on, so that a full pipe never blocks it
        tail: list[bytes] = []
        assert proc.stdout is not None
        reader = threading.Thread(target=_drain, args=(proc.stdout, tail), daemon=True)
        reader.start()
        token = TokenFile.load(tmp_path / "labbot" / "tokens").get("operator").token
        client = RemoteClient("127.0.0.1", port, token, who="operator")

        @run_async
        async def drive() -> None:
            app = ConsoleApp(client, robot_name=f"127.0.0.1:{port}", status_every=0.5)
            async with app.run_test(size=(120, 40)) as pilot:
                await wait_for(pilot, lambda: loaded(app), "the console to load")
                await wait_for(pilot, lambda: "UnparkCharger" in screen(app), "the table")
                assert app.w_functions.selected() == "UnparkCharger"
                await press(pilot, "enter")
                await wait_for(pilot, lambda: app.state.job and app.state.job.get("state")
                               not in ("queued", "running"), "the job to end", timeout=120)
                assert app.state.job["state"] == "done", \
                    (app.state.job, b"".join(tail[-40:]).decode(errors="replace"))
                assert client.attributes()["holding"] == "false"
                assert any(e.tag == "JOB" for e in app.state.log)

        try:
            drive()
        finally:
            client.close()
    finally:
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if proc.stdout is not None:
            if reader is not None:
                reader.join(5)
            proc.stdout.close()
