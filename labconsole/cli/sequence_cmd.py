"""``labbot sequence --sim``: the whole sample sequence in the simulated lab.

Runs Table II's sequence (``scripts/sequence.txt``) on the accelerated
simulated lab, ``--runs`` times in a row, with a progress bar; then a table
per function (durations, workspace margins, the tool's positioning errors)
and the sample record. ``--dry-run`` checks the sequence ahead of execution
instead (state machine, consumables, paths, reachability and margins) and
names the first function that would fail.
"""

from __future__ import annotations

import json
from typing import Annotated, Any

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from labbot_core.api.dryrun import DryRunReport
from labbot_core.api.robot import Robot
from labbot_core.api.runs import SequenceRun, function_table, run_sequences
from labbot_core.api.types import JobInfo
from labbot_core.config import Config, load_config
from labbot_core.errors import InputError
from labconsole.cli.common import RobotOptions, err_console, out_console, robot_options


def _config(robot: RobotOptions, seed: int | None) -> Config:
    cfg = robot.config()
    if not cfg.simulated:
        raise InputError("labbot sequence runs on the simulated lab only: add --sim "
                         "(on the real robot, 'labbot call' asks the daemon)")
    over: dict[str, Any] = {"sim.clock": "accelerated"}
    if seed is not None:
        over["sim.seed"] = seed
    return load_config(robot.config_file, sim=True, map_file=robot.map_file, overrides=over)


def register(app: typer.Typer) -> None:
    @app.command("sequence")
    @robot_options
    def sequence(
        robot: RobotOptions,
        runs: Annotated[int, typer.Option("--runs", min=1, metavar="N",
                                          help="Runs of the sequence, one after the other.")
                        ] = 1,
        seed: Annotated[int | None, typer.Option("--seed", metavar="S",
                                                 help="Seed of the simulated lab "
                                                 "(default: [sim] seed).")] = None,
        dry: Annotated[bool, typer.Option("--dry-run", help="Check the sequence ahead of "
                                          "execution; move nothing.")] = False,
        as_json: Annotated[bool, typer.Option("--json", help="Print only JSON.")] = False,
    ) -> None:
        """Run the sample sequence in the simulated lab (accelerated) and report it."""
        cfg = _config(robot, seed)
        bot = Robot(cfg)
        try:
            if dry:
                report = bot.dry_run()
                _print_dry(report, as_json)
                if not report.ok:
                    raise typer.Exit(1)
                return
            bot.start()
            done = _run(bot, runs, quiet=as_json)
        finally:
            bot.close()
        _print_runs(done, runs, as_json)
        if len(done) < runs or not all(r.ok for r in done):
            raise typer.Exit(1)


def _run(bot: Robot, runs: int, quiet: bool) -> list[SequenceRun]:
    if quiet:
        return run_sequences(bot, runs)
    with Progress(TextColumn("[bold]run {task.fields[run]}[/]"), BarColumn(),
                  MofNCompleteColumn(), TextColumn("{task.description}"),
                  TimeElapsedColumn(), console=err_console, transient=False) as bar:
        task = bar.add_task("", total=None, run=1)

        def progress(k: int, job: JobInfo) -> None:
            bar.update(task, completed=job.step, total=job.steps, run=f"{k + 1}/{runs}",
                       description=f"{job.current}  (t={bot.clock.now():.0f} s)")

        return run_sequences(bot, runs, progress)


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _print_runs(done: list[SequenceRun], runs: int, as_json: bool) -> None:
    table = function_table(done)
    samples = [s for r in done for s in r.samples]
    if as_json:
        print(json.dumps({"runs": [r.to_dict() for r in done], "requested": runs,
                          "ok": len(done) == runs and all(r.ok for r in done),
                          "functions": [f.to_dict() for f in table], "samples": samples}))
        return
    t = Table(title="functions (margin: degrees to the nearest joint limit; tool: error "
              "after visual compensation)", title_justify="left", padding=(0, 1))
    t.add_column("function", no_wrap=True, min_width=23)
    for col, just in (("n", "right"), ("mean s", "right"), ("max s", "right"),
                      ("margin°", "right"), ("joint", "left"), ("tool mm", "right")):
        t.add_column(col, justify=just, no_wrap=True)  # type: ignore[arg-type]
    for f in table:
        t.add_row(f.function, str(f.calls), f"{f.mean_s:.1f}", f"{f.max_s:.1f}",
                  _fmt(f.margin_deg, ".1f"), f.margin_joint or "-",
                  _fmt(f.tool_error_max_mm, ".3f"))
    out_console.print(t)
    s = Table(title="samples", title_justify="left")
    for col in ("barcode", "run", "sampled at (s)", "viable cells/ml", "viability %"):
        s.add_column(col)
    for smp in samples:
        s.add_row(smp["barcode"], smp["run"], f"{smp['t']:.0f}",
                  _fmt(smp.get("cell_density"), ".3g"), _fmt(smp.get("viability"), ".1f"))
    out_console.print(s)
    for r in done:
        verdict = "done" if r.ok else f"{r.state} at step {r.steps_done + 1}: {r.error}"
        out_console.print(f"run {r.run}: {verdict}; {r.sim_s:.0f} s simulated in "
                          f"{r.wall_s:.1f} s (x{r.real_time_factor:.1f})")


def _print_dry(report: DryRunReport, as_json: bool) -> None:
    if as_json:
        print(json.dumps(report.to_dict()))
        return
    t = Table(title="dry run of the sequence", title_justify="left")
    for col in ("step", "check", "margin deg", "joint", "path m"):
        t.add_column(col)
    for st in report.steps:
        t.add_row(st.step, "ok" if st.ok else "[bold]FAILS[/]", _fmt(st.margin_deg, ".1f"),
                  st.margin_joint or "-", f"{st.path_m:.2f}" if st.path_m else "-")
    out_console.print(t)
    bad = report.first_failure
    if bad is None:
        out_console.print("the sequence checks: every step would run")
    else:
        out_console.print(f"[bold]{bad.step} would fail:[/] {bad.error}")
