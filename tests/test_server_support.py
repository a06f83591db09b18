"""What the daemon's tests share: a robot served on loopback, and a raw line client.

Not a test module itself (it has no tests); the ``test_server_*`` modules import it.
The robot runs in real time (the daemon's mode) on the simulated lab, with its
record in the test's directory; the token file has two operators (``operator``,
``anna``), the process control system (``pcs``), a second client of that role
(``lims``) and a read-only display (``screen``).
"""

from __future__ import annotations

import contextlib
import json
import socket
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from labbot_core.api.robot import Robot
from labbot_core.config import load_config
from labbot_core.server import RemoteClient, RobotServer, ServerSettings, TokenFile

CLIENTS = (("pcs", "pcs"), ("lims", "pcs"), ("operator", "operator"), ("anna", "operator"),
           ("screen", "observer"))
#: The supervision of the served robots, tolerant of the scheduler stalls of a shared,
#: loaded test machine: with the defaults one stall of 50 ms latches the drive LOST
#: (5 cycles without a TPDO), one of 100 ms faults the drives (no command within their
#: RPDO deadline) and one of 80 ms makes localization DEGRADED (a laser silent for 3
#: scans), and a move then fails; the supervision itself is tested by the CiA 402 and
#: localization tests. The simulated lab's figures are untouched.
TOLERANT = {"drive.tpdo_timeout_cycles": 50, "drive.heartbeat_timeout": 2.0,
            "drive.command_timeout": 1.0, "localization.silent_scans": 12.0}
#: the attributes of the simulated lab at the start (on the charger, nothing held)
START = {"holding": "charger", "gripper": "empty", "fridge": "closed",
         "centrifugeloaded": "false", "tubeempty": "true", "barcode": "false"}


@dataclass
class Served:
    robot: Robot
    server: RobotServer
    tokens: TokenFile
    tmp: Path

    @property
    def address(self) -> tuple[str, int]:
        assert self.server.address is not None
        return self.server.address

    def token(self, name: str) -> str:
        return self.tokens.get(name).token

    def client(self, name: str, **kw: Any) -> RemoteClient:
        host, port = self.address
        return RemoteClient(host, port, self.token(name), who=name, **kw)

    def raw(self, name: str | None = None) -> Raw:
        r = Raw(self.address)
        if name is not None:
            r.hello(name, self.token(name))
        return r

    def another_server(self, **settings: Any) -> RobotServer:
        """A second server on the same robot with other settings (started)."""
        s = replace(self.server.settings, port=0, **settings)
        srv = RobotServer(self.robot, s, self.tokens)
        srv.start()
        return srv

    def settle(self) -> None:
        """Back to the start for the next test: no job, no reservation, START attributes."""
        wait_until(lambda: self.robot.status()["job"] is None, 20.0, "the job to end")
        self.server.call_in_loop(self.server.reservation.clear)
        if self.robot.attributes() != START:
            self.robot.confirm_state(START, who="test")


def wait_until(cond: Any, timeout: float, what: str, state: Any = None) -> None:
    """Wait for ``cond()``; on a timeout say what was awaited (and ``state()``, if given)."""
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            extra = f": {state()}" if state is not None else ""
            raise AssertionError(f"timed out waiting for {what}{extra}")
        time.sleep(0.02)


@contextlib.contextmanager
def served(tmp: Path, robot_config: dict[str, Any] | None = None,
           **settings: Any) -> Iterator[Served]:
    """A real-time robot (configuration: the defaults, TOLERANT and ``robot_config``)
    served on a free loopback port with ``settings``."""
    tokens = TokenFile.create(tmp / "tokens", CLIENTS)
    robot = Robot(load_config(None, sim=True, overrides={**TOLERANT, **(robot_config or {})}),
                  store_path=tmp / "labbot.db")
    server: RobotServer | None = None
    try:
        robot.start()
        wait_until(lambda: robot.status()["localization"]["status"] == "ok", 30.0,
                   "localization", lambda: robot.status()["localization"])
        server = RobotServer(robot, ServerSettings(port=0, token_file=tmp / "tokens",
                                                   **settings), tokens)
        server.start()
        yield Served(robot, server, tokens, tmp)
    finally:
        if server is not None:
            server.close()
        with contextlib.suppress(Exception):
            if robot.started and robot.status()["job"] is not None:
                robot.abort("test teardown")
                wait_until(lambda: robot.status()["job"] is None, 20.0, "the abort")
        robot.close()


class Raw:
    """A client that writes and reads protocol lines as they are (no library)."""

    def __init__(self, address: tuple[str, int], timeout: float = 5.0) -> None:
        self.sock = socket.create_connection(address, timeout=timeout)
        self.timeout = timeout
        self.buf = b""
        self.ids = 0

    def send(self, data: bytes | dict | list) -> None:
        if not isinstance(data, bytes):
            data = json.dumps(data).encode() + b"\n"
        self.sock.sendall(data)

    def line(self, timeout: float | None = None) -> bytes:
        """The next line the server sent (without its newline)."""
        self.sock.settimeout(timeout or self.timeout)
        while b"\n" not in self.buf:
            data = self.sock.recv(65536)
            if not data:
                raise EOFError(f"closed by the server; unread: {self.buf[:200]!r}")
            self.buf += data
        line, self.buf = self.buf.split(b"\n", 1)
        return line

    def msg(self, timeout: float | None = None) -> Any:
        return json.loads(self.line(timeout))

    def answer(self, timeout: float | None = None) -> Any:
        """The next message that is not an event notification."""
        while True:
            m = self.msg(timeout)
            if not (isinstance(m, dict) and m.get("method") == "event"):
                return m

    def request(self, method: str, params: Any = None, **kw: Any) -> dict[str, Any]:
        self.ids += 1
        msg: dict[str, Any] = {"jsonrpc": "2.0", "id": self.ids, "method": method}
        if params is not None:
            msg["params"] = params
        self.send(msg)
        a = self.answer(**kw)
        assert a.get("id") == self.ids, a
        return a

    def hello(self, name: str, token: str) -> dict[str, Any]:
        a = self.request("hello", {"client": name, "token": token})
        assert "result" in a, a
        return a["result"]

    def closed_by_server(self, timeout: float = 5.0) -> bool:
        """True once the server closed the connection (what it sent first is skipped)."""
        self.sock.settimeout(timeout)
        try:
            while True:
                data = self.sock.recv(65536)
                if not data:
                    return True
                self.buf += data
        except TimeoutError:
            return False
        except ConnectionResetError:
            return True

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> Raw:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def error_of(answer: dict[str, Any]) -> tuple[int, str]:
    assert "error" in answer, answer
    return answer["error"]["code"], answer["error"]["message"]
