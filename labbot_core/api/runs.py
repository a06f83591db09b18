"""Whole sample sequences on the accelerated simulated lab, and their figures.

:func:`run_sequences` has an accelerated :class:`~labbot_core.api.robot.Robot`
run the sequence of ``scripts/sequence.txt`` a number of times in a row (the
robot parks at its charger after each), driving the clock itself, and
returns one :class:`SequenceRun` per run: outcome, simulated and wall
duration, the per-function results (duration, workspace margin, the tool's
positioning errors) and the samples recorded. :func:`function_table` folds
the runs into figures per function. ``labbot sequence``, the benchmark and
the tests use them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from labbot_core.api.robot import Robot
from labbot_core.api.types import JobInfo, JobState

__all__ = ["FunctionFigures", "SequenceRun", "function_table", "run_sequences"]

#: called with the job while it runs (about every ``chunk`` simulated seconds)
Progress = Callable[[int, JobInfo], None]


@dataclass
class SequenceRun:
    run: int
    state: str
    error: str
    steps_done: int
    steps: int
    sim_s: float
    wall_s: float
    functions: list[dict[str, Any]] = field(default_factory=list)
    samples: list[dict[str, Any]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.state == JobState.DONE.value

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / max(self.wall_s, 1e-9)

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "real_time_factor": self.real_time_factor}


def run_sequences(robot: Robot, runs: int = 1, progress: Progress | None = None,
                  chunk: float = 5.0, timeout: float = 6 * 3600.0) -> list[SequenceRun]:
    """Run the sequence ``runs`` times on ``robot`` (accelerated clock, started)."""
    if robot.clock.realtime:
        raise ValueError("run_sequences drives an accelerated clock")
    out = []
    for k in range(runs):
        seen = {s["id"] for s in robot.samples()}
        t0, w0 = robot.clock.now(), time.perf_counter()
        job = robot.sequence(who="labbot sequence")
        while job.state in (JobState.QUEUED, JobState.RUNNING):
            if robot.clock.now() - t0 > timeout:
                robot.abort("labbot sequence: the run took too long")
            robot.clock.run_for(chunk)
            if progress is not None:
                progress(k, job)
        run = SequenceRun(k + 1, job.state.value, job.error, job.step, job.steps,
                          robot.clock.now() - t0, time.perf_counter() - w0,
                          list(job.results),
                          [s for s in robot.samples() if s["id"] not in seen])
        out.append(run)
        if not run.ok:
            break
    return out


@dataclass
class FunctionFigures:
    function: str
    calls: int
    mean_s: float
    max_s: float
    margin_deg: float | None      # the smallest workspace margin of any call
    margin_joint: str | None
    tool_error_max_mm: float | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def function_table(runs: Sequence[SequenceRun]) -> list[FunctionFigures]:
    """Per function, in the sequence's order: durations, margins, tool errors."""
    rows: dict[str, list[dict[str, Any]]] = {}
    for run in runs:
        for res in run.functions:
            rows.setdefault(res["function"], []).append(res)
    out = []
    for name, results in rows.items():
        durations = [r["duration_s"] for r in results]
        margins = [(r["margin_deg"], r["margin_joint"]) for r in results
                   if r.get("margin_deg") is not None]
        worst = min(margins) if margins else (None, None)
        errors = [e for r in results for e in r.get("tool_errors_mm", [])]
        out.append(FunctionFigures(name, len(results), sum(durations) / len(durations),
                                   max(durations), worst[0], worst[1],
                                   max(errors) if errors else None))
    return out
