"""``labbot serve``: the robot daemon; ``labbot token``: its clients' tokens.

``labbot serve`` runs the robot in real time (the simulated lab with
``--sim``), restores the last committed attributes from the durable record
(``[store] path``; a function a crash interrupted is marked interrupted and its
attributes stay unknown until an operator confirms them), and serves it on the
network (``[server]``, docs/PROTOCOL.md) until SIGTERM or SIGINT. Then it
stops safely: whatever runs is aborted (a controlled stop, recorded as asked
by ``daemon``), the clients are told and disconnected, and the devices and
the record are closed. It exits 0 after such a stop, 1 if the robot's
scheduler died (so systemd restarts it, see docs/labbot.service), 2 on bad
configuration.
"""

from __future__ import annotations

import dataclasses
import logging
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType
from typing import Annotated

import typer

from labbot_core.api.robot import Robot
from labbot_core.errors import InputError
from labbot_core.server import ROLES, RobotServer, ServerSettings, TokenFile
from labbot_core.store.settings import store_path
from labconsole.cli.common import RobotOptions, out_console, robot_options

__all__ = ["register"]

log = logging.getLogger("labbot.serve")

HostOpt = Annotated[str | None, typer.Option(
    "--host", metavar="H", help="Address to listen on instead of [server] host (default "
    "127.0.0.1: loopback only; give the lab network's address to be reached from it).")]
PortOpt = Annotated[int | None, typer.Option(
    "--port", metavar="P", min=0, max=65535,
    help="TCP port instead of [server] port (default 7430; 0: any free port).")]
TokenFileOpt = Annotated[Path | None, typer.Option(
    "--token-file", metavar="F", dir_okay=False,
    help="Token file instead of [server] token_file.")]

#: how long a stop waits for the aborted job to end before closing the robot anyway
STOP_WAIT = 20.0

token_app = typer.Typer(help="The daemon's clients and their tokens (the token file).",
                        no_args_is_help=True)


def _logging(verbose: bool) -> None:
    """The daemon's log on stderr (the journal, under systemd): LabBot's own lines, and
    only the warnings of the libraries (python-can, canopen) unless ``verbose``."""
    logging.basicConfig(level=logging.DEBUG if verbose else logging.WARNING,
                        stream=sys.stderr, format="%(levelname)s %(name)s: %(message)s",
                        force=True)
    logging.getLogger("labbot").setLevel(logging.DEBUG if verbose else logging.INFO)


def _stop_robot(robot: Robot) -> None:
    """Abort whatever runs and wait (bounded) for its job to end."""
    try:
        job = robot.status()["job"]
    except Exception as exc:  # the robot may be what failed
        log.error("cannot read the robot's state to stop it: %s", exc)
        return
    if job is None:
        return
    log.info("aborting %s %s (job %s)", job["kind"], job["name"], job["id"])
    robot.abort("daemon")
    end = time.monotonic() + STOP_WAIT
    while time.monotonic() < end:
        if robot.status()["job"] is None:
            return
        time.sleep(0.05)
    log.error("job %s did not end within %g s of the abort", job["id"], STOP_WAIT)


def serve_robot(robot_opts: RobotOptions, host: str | None, port: int | None,
                token_file: Path | None) -> int:
    """The daemon's life: start, serve until a signal (or the robot dies), stop safely."""
    cfg = robot_opts.config()
    settings = ServerSettings.from_config(cfg, host=host, port=port)
    if token_file is not None:
        settings = dataclasses.replace(settings, token_file=token_file)
    tokens, created = TokenFile.open_or_create(settings.token_file)
    if created:
        log.info("wrote a new token file %s (clients: %s); give each client its line",
                 tokens.path, ", ".join(c.name for c in tokens.clients))
    stop = threading.Event()
    why: list[str] = []

    def on_signal(signum: int, frame: FrameType | None) -> None:
        why.append(signal.Signals(signum).name)
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    db = store_path(cfg)
    robot = Robot(cfg, realtime=True, store_path=db)
    server: RobotServer | None = None
    code = 0
    try:
        robot.start()
        unknown = robot.attributes()
        unknown_names = [k for k, v in unknown.items() if v == "unknown"]
        if unknown_names:
            log.warning("attributes unknown until an operator confirms them: %s",
                        ", ".join(unknown_names))
        server = RobotServer(robot, settings, tokens)
        bound_host, bound_port = server.start()
        where = "simulated lab" if cfg.simulated else "hardware"
        print(f"labbot daemon: robot {cfg['robot.name']} ({where}) listening on "
              f"{bound_host}:{bound_port}{' with TLS' if settings.tls else ''}; "
              f"tokens {tokens.path}; record {db}", flush=True)
        while not stop.wait(0.5):
            if not robot.alive:
                log.error("the robot's scheduler thread died; exiting so that the service "
                          "restarts (interrupted work is not resumed)")
                code = 1
                break
        if why:
            log.info("%s: stopping", why[0])
    finally:
        if robot.started and robot.alive:
            _stop_robot(robot)
        if server is not None:
            server.close("the daemon stops")
        robot.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    log.info("stopped")
    return code


def register(app: typer.Typer) -> None:
    @app.command("serve")
    @robot_options
    def serve(
        robot: RobotOptions,
        host: HostOpt = None,
        port: PortOpt = None,
        token_file: TokenFileOpt = None,
        verbose: Annotated[bool, typer.Option("--verbose", "-v",
                                              help="Log every connection.")] = False,
    ) -> None:
        """Run the robot and serve it on the network (JSON-RPC 2.0, docs/PROTOCOL.md) until
        SIGTERM or Ctrl-C, then stop it safely. Writes the token file on the first start."""
        _logging(verbose)
        code = serve_robot(robot, host, port, token_file)
        if code:
            raise typer.Exit(code)

    app.add_typer(token_app, name="token")


def _token_file(robot: RobotOptions, token_file: Path | None) -> Path:
    if token_file is not None:
        return token_file
    return ServerSettings.from_config(robot.config()).token_file


@token_app.command("add")
@robot_options
def token_add(
    robot: RobotOptions,
    name: Annotated[str, typer.Argument(metavar="NAME", help="The client's name (the record "
                                        "names it): letters, digits, ._@-")],
    role: Annotated[str, typer.Option("--role", metavar="ROLE",
                                      help="operator, pcs or observer.")] = "operator",
    token_file: TokenFileOpt = None,
) -> None:
    """Add a client with a fresh token to the token file (written if there is none) and
    print its line, to give to that client."""
    if role not in ROLES:
        raise InputError(f"--role {role!r}: expected one of {', '.join(ROLES)}")
    path = _token_file(robot, token_file)
    tokens, _ = TokenFile.open_or_create(path)
    client = tokens.add(name, role)
    out_console.print(f"{client.name} {client.role} {client.token}", soft_wrap=True,
                      highlight=False)


@token_app.command("list")
@robot_options
def token_list(robot: RobotOptions, token_file: TokenFileOpt = None) -> None:
    """The clients of the token file and their roles (not their tokens)."""
    tokens = TokenFile.load(_token_file(robot, token_file))
    for c in tokens.clients:
        out_console.print(f"{c.name:<16} {c.role}", highlight=False)
