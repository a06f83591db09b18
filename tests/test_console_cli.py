"""``labbot console``: options, the token file, and a real run in a pseudo-terminal."""

from __future__ import annotations

import contextlib
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

from labconsole.cli import main

ROOT = Path(__file__).resolve().parent.parent


def test_help_names_the_ways_to_start(capsys):
    assert main(["console", "--help"]) == 0
    out = capsys.readouterr().out
    for option in ("--sim", "--connect", "--token-file", "--client", "--tls", "--db"):
        assert option in out


def test_connect_and_sim_are_exclusive(capsys):
    assert main(["console", "--connect", "127.0.0.1:7430", "--sim"]) == 2
    assert "--connect attaches to a daemon" in capsys.readouterr().err


def _read_until(fd: int, want: bytes, timeout: float) -> bytes:
    buf = b""
    deadline = time.monotonic() + timeout
    while want not in buf:
        left = deadline - time.monotonic()
        if left <= 0:
            raise AssertionError(f"no {want!r} on the terminal in {timeout:g} s; got "
                                 f"{buf[-2000:]!r}")
        ready, _, _ = select.select([fd], [], [], min(left, 0.5))
        if ready:
            try:
                buf += os.read(fd, 65536)
            except OSError:
                break
    return buf


def _wait_draining(proc: subprocess.Popen[bytes], fd: int, timeout: float) -> int:
    """Wait for the exit while reading the terminal: a full pty blocks the console's
    writes (its last frames, the terminal's restore), and then its exit. At the
    timeout the console is made to print every thread's stack (faulthandler)."""
    buf = b""
    deadline = time.monotonic() + timeout
    while proc.poll() is None:
        if time.monotonic() > deadline:
            proc.send_signal(signal.SIGABRT)
            end = time.monotonic() + 5
            while time.monotonic() < end:
                ready, _, _ = select.select([fd], [], [], 0.2)
                if ready:
                    try:
                        buf += os.read(fd, 65536)
                    except OSError:
                        break
            raise AssertionError(f"the console did not quit in {timeout:g} s; its last "
                                 f"output: {buf[-6000:].decode(errors='replace')}")
        ready, _, _ = select.select([fd], [], [], 0.2)
        if ready:
            with contextlib.suppress(OSError):
                buf += os.read(fd, 65536)
    return proc.wait()


def test_labbot_console_sim_runs_in_a_terminal_and_quits_on_q():
    """The real thing: a real-time robot in the process, the console on a pty."""
    import pty
    import termios

    master, slave = pty.openpty()
    # 100 x 30 characters
    import fcntl
    import struct
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    env = dict(os.environ, TERM="xterm-256color", COLUMNS="100", LINES="30")
    proc = subprocess.Popen([sys.executable, "-X", "faulthandler", "-m", "labconsole",
                             "console", "--sim"],
                            stdin=slave, stdout=slave, stderr=slave, cwd=ROOT, env=env,
                            start_new_session=True)
    os.close(slave)
    try:
        out = _read_until(master, b"UnparkCharger", 90)   # the functions table, read
        assert b"MAP" in out and b"ATTRIBUTES" in out
        os.write(master, b"q")
        assert _wait_draining(proc, master, 60) == 0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        os.close(master)
