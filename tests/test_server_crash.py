"""The daemon killed with SIGKILL in the middle of a function, and restarted.

A real ``labbot serve --sim`` subprocess, its record and token file in the
test's directory (``--config`` with ``[store] path``). The process control
system starts UnparkCharger held at a breakpoint before its motion (line 2): the
function has begun in the record and not ended when the daemon is killed. The
restarted daemon, on the same record, must show the function interrupted in the
trail, the attribute it would have changed unknown, nothing resumed, a further
function refused (and the retried request id not run again) until an operator
confirms the physical state; and then it stops cleanly on SIGTERM.
"""

from __future__ import annotations

import os
import queue
import re
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from labbot_core.api.robot import FunctionRefused, RequestReused
from labbot_core.server import ConnectionLost, RemoteClient, TokenFile
from labbot_core.store import Store

ROOT = Path(__file__).resolve().parent.parent
LISTENING = re.compile(r"listening on (\S+):(\d+)")


class Daemon:
    """``labbot serve --sim --config CFG`` as a subprocess, up once it says where it listens."""

    def __init__(self, cfg: Path, log: Path, timeout: float = 120.0) -> None:
        env = {**os.environ, "XDG_STATE_HOME": str(cfg.parent / "state")}
        self.log = log
        self.err = open(log, "a", encoding="utf-8")  # noqa: SIM115 (closed in stop)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "labconsole", "serve", "--sim", "--config", str(cfg)],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=self.err, text=True)
        self.lines: queue.Queue[str] = queue.Queue()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()
        end = time.monotonic() + timeout
        while True:
            try:
                line = self.lines.get(timeout=max(0.1, end - time.monotonic()))
            except queue.Empty:
                self.stop(signal.SIGKILL)
                pytest.fail(f"the daemon did not start within {timeout} s:\n"
                            + log.read_text())
            m = LISTENING.search(line)
            if m:
                self.host, self.port = m.group(1), int(m.group(2))
                return
            if self.proc.poll() is not None:
                pytest.fail(f"the daemon exited ({self.proc.returncode}):\n" + log.read_text())

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line)

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 30.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            code = self.proc.wait(timeout)
        finally:
            self.err.close()
        self.reader.join(5.0)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        return code


def wait_for(cond, timeout, what):
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.05)


def test_killed_mid_function_the_restarted_daemon_marks_it_interrupted(tmp_path):
    cfg = tmp_path / "robot.toml"
    cfg.write_text('[store]\npath = "labbot.db"\n\n[server]\nport = 0\n'
                   'token_file = "tokens"\n', encoding="utf-8")
    log = tmp_path / "daemon.log"
    daemon = Daemon(cfg, log)
    try:
        token_file = tmp_path / "tokens"
        assert stat.S_IMODE(token_file.stat().st_mode) == 0o600   # written on first start
        tokens = TokenFile.load(token_file)
        assert [(c.name, c.role) for c in tokens.clients] == [("pcs", "pcs"),
                                                              ("operator", "operator")]
        pcs = RemoteClient(daemon.host, daemon.port, tokens.get("pcs").token, who="pcs")
        pcs.set_breakpoint("UnparkCharger.seq", 2)
        job = pcs.call("UnparkCharger", request_id="pcs-round-1")
        wait_for(lambda: pcs.status()["script"]["state"] == "paused", 20.0, "the breakpoint")
        assert pcs.job(job["id"])["state"] == "running"
        with Store.open(tmp_path / "labbot.db", readonly=True) as st:
            assert [e.kind for e in st.audit(job=job["id"])] == ["begin"]
        os.kill(daemon.proc.pid, signal.SIGKILL)
        assert daemon.stop() == -signal.SIGKILL
        wait_for(lambda: not pcs.connected, 5.0, "the client to see the daemon gone")
        with pytest.raises(ConnectionLost):
            pcs.status()
        pcs.close()
    finally:
        daemon.stop(signal.SIGKILL)

    daemon = Daemon(cfg, log)
    try:
        op = RemoteClient(daemon.host, daemon.port, tokens.get("operator").token,
                          who="operator")
        st = op.status()
        assert st["attributes"]["holding"] == "unknown" and st["unknown"] == ["holding"]
        assert st["job"] is None and st["script"]["state"] == "idle"   # nothing resumed
        assert "attributes unknown until an operator confirms them: holding" in \
            log.read_text()
        with Store.open(tmp_path / "labbot.db", readonly=True) as rec:
            trail = rec.audit(job=job["id"])
        assert [(e.kind, e.result) for e in trail] == [("begin", "started"),
                                                       ("end", "interrupted")]
        assert trail[1].refers_to == trail[0].id and trail[0].client == "pcs"
        assert "stopped during the function" in trail[1].cause
        unpark = next(f for f in op.functions() if f["name"] == "UnparkCharger")
        assert unpark["allowed"] is False
        assert unpark["unmet"] == [{"attribute": "holding", "required": "charger",
                                    "current": "unknown"}]
        pcs = RemoteClient(daemon.host, daemon.port, tokens.get("pcs").token, who="pcs")
        with pytest.raises(RequestReused, match=job["id"]):
            pcs.call("UnparkCharger", request_id="pcs-round-1")   # the retry: not run again
        with pytest.raises(FunctionRefused) as exc:
            pcs.call("ParkCharger")
        assert [(u.attribute, u.current) for u in exc.value.unmet] == [("holding", "unknown")]
        # the robot never left the charger (it was held before its move): an operator says so
        op.confirm_state({"holding": "charger"})
        assert pcs.attributes()["holding"] == "charger"
        assert next(f for f in pcs.functions() if f["name"] == "UnparkCharger")["allowed"]
        pcs.close()
        op.close()
        with Store.open(tmp_path / "labbot.db", readonly=True) as rec:
            actions = [(e.client, e.cause) for e in rec.audit() if e.kind == "action"]
        assert ("operator", "confirmed the physical state") in actions
    finally:
        code = daemon.stop(signal.SIGTERM)
    assert code == 0
    text = log.read_text()
    assert "SIGTERM: stopping" in text and "stopped" in text
