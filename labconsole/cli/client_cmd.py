"""Client commands of a robot daemon: ``labbot call``, ``status``, ``functions``,
``confirm``, ``ack``, ``abort`` and ``pcs`` (the process control system).

Each talks to a daemon through :class:`~labbot_core.server.RemoteClient`: the
one at ``--connect HOST:PORT``, else the local one the configuration names
(``[server] host``/``port``), as the client ``--client NAME`` with its token
from ``--token-file`` (default: the local daemon's ``[server] token_file``).
``call`` and ``status`` can instead run against an embedded simulated robot
(``--embedded``: accelerated, with a temporary record), to try a function
without a daemon.
"""

from __future__ import annotations

import contextlib
import json
import re
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from labbot_core.api.client import EventStream, InProcessClient, RobotClient
from labbot_core.api.robot import RequestReused, Robot, UnknownJob
from labbot_core.errors import InputError, LabBotError
from labbot_core.server import ConnectionLost, RemoteClient, ServerSettings, TokenFile
from labbot_core.server.client import parse_address
from labbot_core.server.settings import DEFAULT_PORT
from labconsole.cli.common import RobotOptions, out_console, robot_options

__all__ = ["parse_every", "register"]

ConnectOpt = Annotated[str | None, typer.Option(
    "--connect", metavar="H:P", help="The daemon at HOST:PORT (default: the local one of the "
    "configuration, [server] host and port).")]
TokenFileOpt = Annotated[Path | None, typer.Option(
    "--token-file", metavar="F", dir_okay=False, help="Token file with this client's line "
    "(default: the local daemon's, [server] token_file).")]
TlsOpt = Annotated[bool, typer.Option("--tls", help="Speak TLS (default: when the local "
                                      "daemon's configuration has a certificate).")]
CafileOpt = Annotated[Path | None, typer.Option(
    "--cafile", metavar="F", dir_okay=False, help="Trust this certificate (PEM) for the "
    "daemon's (default: the system's; for the local daemon, its own certificate).")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON only.")]
ClientOpt = Annotated[str, typer.Option(
    "--client", metavar="NAME", help="Act as this client of the token file.")]
EmbeddedOpt = Annotated[bool, typer.Option(
    "--embedded", help="No daemon: an embedded simulated robot (accelerated, temporary "
    "record).")]

#: events a waiting ``labbot call`` shows as they come
_SHOWN = ("job", "job_progress", "script_line", "script_paused", "script_error",
          "obstacle_stop", "motion_waiting", "acknowledged", "operator_notify")

_EVERY = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*([smhd]?)\s*$")
_UNITS = {"": 1.0, "s": 1.0, "m": 60.0, "h": 3600.0, "d": 86400.0}


def parse_every(text: str) -> float:
    """Seconds of ``90s``, ``15m``, ``4h``, ``1d`` or a plain number of seconds."""
    m = _EVERY.match(text)
    if not m or float(m.group(1)) <= 0:
        raise InputError(f"--every {text!r}: expected a positive time such as 90s, 15m, 4h "
                         "or 1d")
    return float(m.group(1)) * _UNITS[m.group(2)]


@dataclass(frozen=True)
class Target:
    """Where a client command goes: a daemon, as whom."""

    host: str
    port: int
    token: str
    who: str
    tls: bool
    cafile: str | None

    def connect(self) -> RemoteClient:
        return RemoteClient(self.host, self.port, self.token, who=self.who, tls=self.tls,
                            cafile=self.cafile)


def target(robot: RobotOptions, connect: str | None, token_file: Path | None, who: str,
           tls: bool, cafile: Path | None) -> Target:
    cfg = robot.config()
    s = ServerSettings.from_config(cfg)
    if connect is not None:
        host, port = parse_address(connect, DEFAULT_PORT)
    else:
        host = "127.0.0.1" if s.host in ("", "0.0.0.0") else "::1" if s.host == "::" \
            else s.host
        port = s.port
        if port == 0:
            raise InputError("[server] port is 0 (any free port): give --connect HOST:PORT "
                             "as the daemon printed it")
    use_tls = tls or (connect is None and s.tls)
    ca = str(cafile) if cafile is not None else (
        str(s.tls_cert) if connect is None and s.tls_cert is not None else None)
    tokens = TokenFile.load(token_file or s.token_file, private=False)
    return Target(host, port, tokens.get(who).token, who, use_tls, ca)


@contextlib.contextmanager
def session(robot: RobotOptions, connect: str | None, token_file: Path | None, who: str,
            tls: bool, cafile: Path | None, embedded: bool = False
            ) -> Iterator[tuple[RobotClient, Callable[[EventStream, float], Any]]]:
    """A client, and how to wait for an event (the embedded robot's clock runs meanwhile)."""
    if embedded:
        if connect is not None:
            raise InputError("--embedded and --connect: give one of them")
        cfg = robot.config()
        from labbot_core.config import load_config
        cfg = load_config(cfg.file, sim=True, map_file=robot.map_file,
                          overrides={"sim.clock": "accelerated"})
        rb = Robot(cfg, realtime=False)
        client = InProcessClient(rb, who=who)
        try:
            rb.start()

            def pump(stream: EventStream, timeout: float) -> Any:
                ev = stream.get(0)
                if ev is None:
                    rb.clock.run_for(min(timeout, 0.5))
                    ev = stream.get(0)
                return ev

            yield client, pump
        finally:
            client.close()
        return
    remote = target(robot, connect, token_file, who, tls, cafile).connect()
    try:
        yield remote, lambda stream, timeout: stream.get(timeout)
    finally:
        remote.close()


def _print_json(value: Any) -> None:
    sys.stdout.write(json.dumps(value, indent=2, default=str) + "\n")


def _pairs(d: dict[str, Any]) -> str:
    return "  ".join(f"{k}={v}" for k, v in d.items()) or "-"


def _describe(ev: dict[str, Any]) -> str | None:
    p = ev.get("payload", {})
    kind = ev.get("kind")
    if kind == "script_line":
        return f"  {Path(str(p.get('file'))).name}:{p.get('line')}  {p.get('text')}"
    if kind == "job_progress":
        return f"  step {int(p.get('step', 0)) + 1}/{p.get('steps')}: {p.get('current')}"
    if kind == "job":
        return None
    detail = {k: v for k, v in p.items() if k in ("reason", "line", "file", "cause", "by",
                                                  "state", "message")}
    return f"  {kind}: {_pairs(detail)}"


def wait_job(client: RobotClient, job: dict[str, Any], stream: EventStream,
             pump: Callable[[EventStream, float], Any], show: bool) -> dict[str, Any]:
    """Follow ``job`` to its end, printing what it does (when ``show``)."""
    last_poll = time.monotonic()
    while job["state"] in ("queued", "running"):
        ev = pump(stream, 0.5)
        if ev is not None and show:
            text = _describe(ev)
            if text:
                out_console.print(text, soft_wrap=True, highlight=False, markup=False)
        done = ev is not None and ev.get("kind") == "job" and \
            ev["payload"].get("id") == job["id"] and \
            ev["payload"].get("state") not in ("queued", "running")
        if done or time.monotonic() - last_poll > 2.0:
            job = client.job(job["id"])
            last_poll = time.monotonic()
    return job


def _job_line(job: dict[str, Any]) -> str:
    took = ""
    if job.get("started") is not None and job.get("ended") is not None:
        took = f" in {job['ended'] - job['started']:.1f} s"
    text = f"job {job['id']}: {job['kind']} {job['name']} {job['state']}{took}"
    if job.get("error"):
        text += f": {job['error']}"
    return text


def _status_table(st: dict[str, Any], reservation: Any, where: str) -> Table:
    t = Table(title=f"Robot {where}", title_justify="left", show_header=False)
    t.add_column("", style="bold", no_wrap=True)
    t.add_column("", overflow="fold")
    p = st["pose"]
    t.add_row("pose", f"x {p['x']:.3f} m  y {p['y']:.3f} m  phi {p['phi'] * 57.29577951:.1f} "
              f"deg  (1-sigma {p['sx']:.3f} m, {p['sy']:.3f} m, "
              f"{p['sphi'] * 57.29577951:.2f} deg)")
    loc = st["localization"]
    t.add_row("localization", f"{loc['status']} ({loc['reason']}); reflectors "
              f"{' '.join(loc['reflectors']) or '-'}")
    m = st["motion"]
    t.add_row("motion", m["state"] + ("  field occupied" if m["field_occupied"] else ""))
    sc = st["script"]
    where_line = f" at {Path(sc['file']).name}:{sc['line']}" if sc.get("file") else ""
    t.add_row("script", sc["state"] + where_line)
    t.add_row("attributes", _pairs(st["attributes"]))
    if st["unknown"]:
        t.add_row("unknown", ", ".join(st["unknown"]) + "  (an operator confirms: labbot "
                  "confirm ATTRIBUTE=VALUE ...)")
    t.add_row("job", _job_line(st["job"]) if st["job"] else "-")
    t.add_row("consumables", _pairs(st["consumables"]))
    t.add_row("docked at", str(st.get("docked_at") or "-"))
    if reservation is not ...:
        t.add_row("reservation", "free" if reservation is None else
                  f"{reservation['holder']} (expires {reservation['expires_in']:.0f} s after "
                  "it falls silent)")
    return t


def register(app: typer.Typer) -> None:
    @app.command("call")
    @robot_options
    def call(
        robot: RobotOptions,
        function: Annotated[str, typer.Argument(metavar="FUNCTION",
                                                help="A high-level function (functions.txt).")],
        request_id: Annotated[str | None, typer.Option(
            "--request-id", metavar="ID", help="Your id of this request: sent again, it "
            "returns the same job instead of running a second time.")] = None,
        wait: Annotated[bool, typer.Option("--wait/--no-wait",
                                           help="Follow the job to its end.")] = True,
        as_json: JsonOpt = False,
        connect: ConnectOpt = None,
        token_file: TokenFileOpt = None,
        client: ClientOpt = "operator",
        tls: TlsOpt = False,
        cafile: CafileOpt = None,
        embedded: EmbeddedOpt = False,
    ) -> None:
        """Run a high-level function and follow it to its end (exit 1 unless it is done)."""
        with session(robot, connect, token_file, client, tls, cafile, embedded) as (c, pump):
            stream = c.subscribe(_SHOWN) if wait else None
            job = c.call(function, request_id)
            if not as_json:
                out_console.print(_job_line(job), soft_wrap=True, highlight=False)
            if stream is not None:
                job = wait_job(c, job, stream, pump, show=not as_json)
                stream.close()
            if as_json:
                _print_json(job)
            elif wait:
                out_console.print(_job_line(job), soft_wrap=True, highlight=False)
        if wait and job["state"] != "done":
            raise typer.Exit(1)

    @app.command("status")
    @robot_options
    def status(
        robot: RobotOptions,
        as_json: JsonOpt = False,
        connect: ConnectOpt = None,
        token_file: TokenFileOpt = None,
        client: ClientOpt = "operator",
        tls: TlsOpt = False,
        cafile: CafileOpt = None,
        embedded: EmbeddedOpt = False,
    ) -> None:
        """Pose, localization, motion, script, attributes, job, consumables and who holds the
        reservation; --json prints the status object of the protocol."""
        with session(robot, connect, token_file, client, tls, cafile, embedded) as (c, _):
            st = c.status()
            reservation = c.reservation() if isinstance(c, RemoteClient) else ...
            where = (f"{c.hello['robot']} at {c.host}:{c.port}" if isinstance(c, RemoteClient)
                     else "(embedded simulated lab)")
        if as_json:
            _print_json(st)
        else:
            out_console.print(_status_table(st, reservation, where))

    @app.command("functions")
    @robot_options
    def functions(
        robot: RobotOptions,
        as_json: JsonOpt = False,
        connect: ConnectOpt = None,
        token_file: TokenFileOpt = None,
        client: ClientOpt = "operator",
        tls: TlsOpt = False,
        cafile: CafileOpt = None,
    ) -> None:
        """Every high-level function, whether it may run now, and if not why."""
        with session(robot, connect, token_file, client, tls, cafile) as (c, _):
            fs = c.functions()
        if as_json:
            _print_json(fs)
            return
        t = Table(title="High-level functions", title_justify="left")
        t.add_column("function", no_wrap=True)
        t.add_column("now", no_wrap=True)
        t.add_column("why not", overflow="fold")
        for f in fs:
            why = [f"{u['attribute']} is {u['current']}, needs {u['required']}"
                   for u in f["unmet"]]
            if f["reason"]:
                why.append(f["reason"])
            t.add_row(f["name"], "[green]allowed[/]" if f["allowed"] else "[red]refused[/]",
                      "; ".join(why))
        out_console.print(t)

    @app.command("confirm")
    @robot_options
    def confirm(
        robot: RobotOptions,
        values: Annotated[list[str], typer.Argument(
            metavar="ATTRIBUTE=VALUE...", help="The physical state, seen by an operator.")],
        connect: ConnectOpt = None,
        token_file: TokenFileOpt = None,
        client: ClientOpt = "operator",
        tls: TlsOpt = False,
        cafile: CafileOpt = None,
    ) -> None:
        """An operator confirms the physical state of attributes that became unknown (after a
        crash or an error); the record names the operator."""
        pairs: dict[str, str] = {}
        for v in values:
            attr, eq, value = v.partition("=")
            if not eq or not attr or not value:
                raise InputError(f"{v!r}: expected ATTRIBUTE=VALUE, e.g. holding=charger")
            pairs[attr.strip()] = value.strip()
        with session(robot, connect, token_file, client, tls, cafile) as (c, _):
            c.confirm_state(pairs)
            out_console.print(f"confirmed by {client}: {_pairs(c.attributes())}",
                              soft_wrap=True, highlight=False)

    @app.command("ack")
    @robot_options
    def ack(robot: RobotOptions, connect: ConnectOpt = None, token_file: TokenFileOpt = None,
            client: ClientOpt = "operator", tls: TlsOpt = False,
            cafile: CafileOpt = None) -> None:
        """An operator's go-ahead after an obstacle stop (refused while the field is still
        occupied)."""
        with session(robot, connect, token_file, client, tls, cafile) as (c, _):
            c.acknowledge()
        out_console.print(f"acknowledged by {client}", highlight=False)

    @app.command("abort")
    @robot_options
    def abort(robot: RobotOptions, connect: ConnectOpt = None,
              token_file: TokenFileOpt = None, client: ClientOpt = "operator",
              tls: TlsOpt = False, cafile: CafileOpt = None) -> None:
        """Stop whatever the robot does, in a controlled way (any operator may)."""
        with session(robot, connect, token_file, client, tls, cafile) as (c, _):
            c.abort()
        out_console.print(f"aborted by {client}", highlight=False)

    @app.command("pcs")
    @robot_options
    def pcs(
        robot: RobotOptions,
        every: Annotated[str, typer.Option("--every", metavar="T", help="Time from the start "
                                           "of one round to the next: 90s, 15m, 4h, 1d.")
                         ] = "4h",
        function: Annotated[str | None, typer.Option(
            "--function", metavar="NAME", help="Request this function each round instead "
            "of the whole sample sequence.")] = None,
        rounds: Annotated[int, typer.Option("--rounds", min=0, metavar="N",
                                            help="Stop after N rounds (0: never).")] = 0,
        retry: Annotated[float, typer.Option("--retry", min=0.1, metavar="S",
                                             help="Seconds between reconnection attempts.")
                         ] = 10.0,
        as_json: Annotated[bool, typer.Option("--json", help="One JSON object a round.")
                           ] = False,
        connect: ConnectOpt = None,
        token_file: TokenFileOpt = None,
        client: ClientOpt = "pcs",
        tls: TlsOpt = False,
        cafile: CafileOpt = None,
    ) -> None:
        """Act as the process control system: request the sample sequence (or --function)
        every T, with a request id a round so that a retry never runs it twice, and print
        each result and the samples it took."""
        period = parse_every(every)
        where = target(robot, connect, token_file, client, tls, cafile)
        Pcs(where, period, function, rounds, retry, as_json).run()


class Pcs:
    """The process control system's loop (``labbot pcs``)."""

    def __init__(self, where: Target, period: float, function: str | None, rounds: int,
                 retry: float, as_json: bool) -> None:
        self.where = where
        self.period = period
        self.function = function
        self.rounds = rounds
        self.retry = retry
        self.as_json = as_json
        self.prefix = f"{where.who}-{datetime.now(UTC).strftime('%Y%m%dT%H%M%SZ')}"
        self.client: RemoteClient | None = None

    def say(self, text: str) -> None:
        if not self.as_json:
            out_console.print(text, soft_wrap=True, highlight=False, markup=False)

    def run(self) -> None:
        k = 0
        try:
            while self.rounds == 0 or k < self.rounds:
                k += 1
                start = time.monotonic()
                self.round(k)
                if self.rounds and k >= self.rounds:
                    break
                rest = start + self.period - time.monotonic()
                if rest < 0:
                    self.say(f"round {k} took longer than --every; the next starts now")
                time.sleep(max(0.0, rest))
        finally:
            if self.client is not None:
                self.client.close()

    def _connected(self) -> RemoteClient:
        if self.client is None or not self.client.connected:
            if self.client is not None:
                self.client.close()
            self.client = None
            self.client = self.where.connect()
        return self.client

    def round(self, k: int) -> None:
        rid = f"{self.prefix}-{k}"
        wall = time.time()
        what = f"function {self.function}" if self.function else "the sample sequence"
        self.say(f"round {k} ({datetime.now(UTC).isoformat(timespec='seconds')}): "
                 f"requesting {what}, request {rid}")
        job: dict[str, Any] | None = None
        note = ""
        while True:
            try:
                c = self._connected()
                # sent again after a lost connection: the same request id, the same job
                given = c.sequence(rid) if self.function is None else c.call(self.function, rid)
                if job is None:
                    self.say(f"  job {given['id']} {given['state']}")
                job = given
                while job["state"] in ("queued", "running"):
                    time.sleep(1.0)
                    job = c.job(job["id"])
                with contextlib.suppress(LabBotError):
                    c.release()   # operators may act between rounds
                break
            except ConnectionLost as exc:
                self.say(f"  {exc}; trying again in {self.retry:g} s with the same request "
                         "id (it never runs twice)")
                time.sleep(self.retry)
            except (RequestReused, UnknownJob) as exc:
                note = (f"the daemon restarted during the round; its job was interrupted "
                        f"and is not run again ({exc})")
                break
            except LabBotError as exc:   # refused, busy, not permitted: this round is over
                note = str(exc)
                break
        samples: list[dict[str, Any]] = []
        with contextlib.suppress(LabBotError):
            samples = self._connected().samples(since=wall)
        self.report(k, rid, job, note, samples)

    def report(self, k: int, rid: str, job: dict[str, Any] | None, note: str,
               samples: list[dict[str, Any]]) -> None:
        if self.as_json:
            sys.stdout.write(json.dumps({"round": k, "request_id": rid, "job": job,
                                         "note": note, "samples": samples}, default=str)
                             + "\n")
            sys.stdout.flush()
            return
        if job is not None:
            self.say("  " + _job_line(job))
        if note:
            self.say(f"  {note}")
        for s in samples:
            dens = "-" if s.get("cell_density") is None else f"{s['cell_density']:.3e}"
            via = "-" if s.get("viability") is None else f"{s['viability']:.1f} %"
            self.say(f"  sample {s.get('barcode')}: {dens} cells/mL, viability {via}")
