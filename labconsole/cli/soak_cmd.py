"""``labbot soak --days 14 --every 4h --sim``: a cultivation's worth of runs, accelerated.

Runs :class:`labbot_core.api.soak.Soak` on the simulated lab: the sample
sequence at the interval, people in the aisles, a seeded mix of faults an
operator acknowledges, staff restocking; then the report (runs, stops and
their causes, refusals, records written against expected, consumables,
memory, wall time). Exit code 1 when a target is missed.
"""

from __future__ import annotations

import json
import re
from typing import Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from labbot_core.api.robot import Robot
from labbot_core.api.soak import RunRecord, Soak, SoakReport, SoakSettings
from labbot_core.config import load_config
from labbot_core.errors import InputError
from labconsole.cli.common import RobotOptions, err_console, out_console, robot_options

_UNITS = {"s": 1.0, "m": 60.0, "min": 60.0, "h": 3600.0, "d": 86400.0}


def parse_duration(text: str, option: str) -> float:
    """``4h``, ``30m``, ``90s``, ``1.5d`` or plain seconds."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*(s|m|min|h|d)?\s*", text)
    if m is None or float(m.group(1)) <= 0:
        raise InputError(f"{option} {text!r}: expected a positive duration such as 4h, 30m, "
                         "90s or 1.5d")
    return float(m.group(1)) * _UNITS[m.group(2) or "s"]


def register(app: typer.Typer) -> None:
    @app.command("soak")
    @robot_options
    def soak(
        robot: RobotOptions,
        days: Annotated[float, typer.Option("--days", min=0.001, help="Length of the "
                                            "cultivation.")] = 14.0,
        every: Annotated[str, typer.Option("--every", metavar="DURATION",
                                           help="Interval between samples (4h, 30m, ...).")
                         ] = "4h",
        seed: Annotated[int, typer.Option("--seed", help="Seed of the lab, its people "
                                          "and its faults.")] = 1,
        fault_share: Annotated[float, typer.Option("--fault-share", min=0.0, max=1.0,
                                                   help="Share of runs with one fault.")
                               ] = 0.25,
        as_json: Annotated[bool, typer.Option("--json", help="Print only JSON.")] = False,
    ) -> None:
        """A cultivation soak on the accelerated simulated lab, and its report."""
        settings = SoakSettings(days=days, every=parse_duration(every, "--every"), seed=seed,
                                fault_share=fault_share)
        cfg = robot.config()
        if not cfg.simulated:
            raise InputError("labbot soak runs on the simulated lab only: add --sim")
        cfg = load_config(robot.config_file, sim=True, map_file=robot.map_file,
                          overrides={"sim.clock": "accelerated", "sim.seed": seed})
        bot = Robot(cfg)
        try:
            bot.start()
            report = _run(Soak(bot, settings), quiet=as_json)
        finally:
            bot.close()
        if as_json:
            print(json.dumps(report.to_dict()))
        else:
            _print(report)
        if not report.ok:
            raise typer.Exit(1)


def _run(soak: Soak, quiet: bool) -> SoakReport:
    if quiet:
        return soak.run()
    with Progress(TextColumn("[bold]soak[/]"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("{task.description}"), TimeElapsedColumn(),
                  console=err_console) as bar:
        task = bar.add_task("", total=soak.s.runs)

        def progress(k: int, n: int, last: RunRecord | None) -> None:
            what = "" if last is None else (f"run {last.run}: {last.state}"
                                            f"{' (' + last.fault + ')' if last.fault else ''}")
            bar.update(task, completed=k, total=n, description=what)

        return soak.run(progress)


def _print(rep: SoakReport) -> None:
    d = rep.to_dict()
    t = Table(title="soak", title_justify="left", show_header=False)
    t.add_column("what", style="bold")
    t.add_column("value")
    t.add_row("runs", f"{rep.succeeded} of {rep.settings.runs} succeeded "
                      f"({len(rep.runs)} run)")
    t.add_row("faulted runs", f"{len(rep.faulted)}, resumed {d['faulted_resumed']}")
    t.add_row("stops", ", ".join(f"{k}: {v}" for k, v in sorted(rep.stops.items())) or "none")
    t.add_row("refusals", str(rep.refusals))
    t.add_row("samples", f"{rep.samples_recorded} recorded, {rep.samples_expected} expected, "
                         f"{rep.duplicate_barcodes} duplicated")
    t.add_row("functions", f"{rep.functions_begun} begun, {rep.functions_ended} ended")
    t.add_row("consumables used", ", ".join(f"{k} {v}" for k, v in rep.consumables_used.items()))
    t.add_row("restocked", ", ".join(f"{k} {v}" for k, v in rep.restocked.items()) or "-")
    growth = 100 * rep.memory_growth
    t.add_row("memory", f"{d['memory_start_mb']:.0f} MB after the first run, "
                        f"{d['memory_end_mb']:.0f} MB at the end ({growth:+.1f} %)")
    t.add_row("time", f"{rep.sim_s / 86400:.2f} days simulated in {rep.wall_s / 60:.1f} min")
    out_console.print(t)
    for r in rep.runs:
        if r.state != "done":
            out_console.print(f"run {r.run} {r.state}: {r.error}")
    out_console.print("targets met" if rep.ok else "[bold]targets missed[/]")
