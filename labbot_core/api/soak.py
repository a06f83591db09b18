"""A cultivation soak: the sample sequence at an interval for days, on the simulated lab.

:class:`Soak` plays the process control system, the lab's people and staff,
and an operator, around an accelerated :class:`~labbot_core.api.robot.Robot`:

* every ``every`` seconds of clock time it requests the sample sequence;
  between runs the robot sleeps on its charger (:meth:`Robot.idle_until`:
  sensors and drives in their power-save states, so the idle hours are
  skipped rather than simulated beam by beam);
* during a run, people walk through the aisles (random walks between free
  points of the map, ``people_per_hour``), and a seeded share of runs
  (``fault_share``) gets one fault: a person who stands in the robot's way
  for minutes, a laser falling silent for a while, garbage on a laser line,
  a gyro frozen for a while;
* the operator acknowledges an obstacle stop once the field is clear (after
  ``ack_delay``), as the console's confirmation would;
* staff come every ``staff_every`` runs: they refill the storage racks,
  empty the fridge (the samples go to the analysis) and the waste bin, and
  tell the robot (``restock``).

The :class:`SoakReport` counts runs and their outcomes, stops and their
causes, state-machine refusals, records written against expected (one
sample per successful run, no barcode twice, one end entry per function
begun), consumables used and restocked, the process's memory after the
first run and at the end, and the wall time.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import shapely

from labbot_core.api.robot import Robot
from labbot_core.api.types import JobState
from labbot_core.events import Event
from labbot_core.motion.controller import MoveState
from labbot_core.sim.people import Person

__all__ = ["Soak", "SoakReport", "SoakSettings", "rss_bytes"]

#: staff's refill of the storage racks (kind -> items) and the counts they report
_RACKS = {"nunc": "nunc_tubes", "cedex": "cedex_cups", "barcode": "barcode_tubes"}


def rss_bytes() -> int:
    """The process's resident memory now (Linux), 0 where unknown."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


@dataclass(frozen=True)
class SoakSettings:
    days: float = 14.0
    every: float = 4 * 3600.0        # s between sequence requests
    seed: int = 1
    people_per_hour: float = 6.0
    fault_share: float = 0.25        # share of runs with one fault
    ack_delay: float = 20.0          # s the operator takes to acknowledge a clear field
    staff_every: int = 6             # runs between staff visits (daily at 4 h)
    max_run: float = 3 * 3600.0      # s: a run still going after this is aborted

    @property
    def runs(self) -> int:
        return max(1, round(self.days * 86400.0 / self.every))


@dataclass
class RunRecord:
    run: int
    requested_at: float
    state: str
    error: str
    sim_s: float
    wall_s: float
    fault: str | None
    stops: dict[str, int]
    acknowledged: int
    resumed: bool                     # every stop of the run was followed by a resumption
    samples: int
    memory_mb: float = 0.0            # the process's resident memory after the run


@dataclass
class SoakReport:
    settings: SoakSettings
    runs: list[RunRecord] = field(default_factory=list)
    refusals: int = 0
    samples_recorded: int = 0
    samples_expected: int = 0
    duplicate_barcodes: int = 0
    functions_begun: int = 0
    functions_ended: int = 0
    consumables_used: dict[str, int] = field(default_factory=dict)
    restocked: dict[str, int] = field(default_factory=dict)
    memory_start: int = 0
    memory_end: int = 0
    wall_s: float = 0.0
    sim_s: float = 0.0

    @property
    def succeeded(self) -> int:
        return sum(r.state == JobState.DONE.value for r in self.runs)

    @property
    def faulted(self) -> list[RunRecord]:
        return [r for r in self.runs if r.fault is not None]

    @property
    def memory_growth(self) -> float:
        return (self.memory_end - self.memory_start) / self.memory_start \
            if self.memory_start else 0.0

    @property
    def stops(self) -> dict[str, int]:
        total: Counter[str] = Counter()
        for r in self.runs:
            total.update(r.stops)
        return dict(total)

    @property
    def ok(self) -> bool:
        """The soak's targets: every run succeeds (a faulted one after its resumption),
        nothing lost or duplicated."""
        return (self.succeeded == len(self.runs) == self.settings.runs
                and all(r.resumed for r in self.runs)
                and self.samples_recorded == self.samples_expected
                and self.duplicate_barcodes == 0
                and self.functions_begun == self.functions_ended)

    def to_dict(self) -> dict[str, Any]:
        return {"settings": asdict(self.settings), "runs": [asdict(r) for r in self.runs],
                "succeeded": self.succeeded, "requested": self.settings.runs,
                "faulted": len(self.faulted),
                "faulted_resumed": sum(r.resumed for r in self.faulted),
                "stops": self.stops, "refusals": self.refusals,
                "samples_recorded": self.samples_recorded,
                "samples_expected": self.samples_expected,
                "duplicate_barcodes": self.duplicate_barcodes,
                "functions_begun": self.functions_begun,
                "functions_ended": self.functions_ended,
                "consumables_used": self.consumables_used, "restocked": self.restocked,
                "memory_start_mb": self.memory_start / 2**20,
                "memory_end_mb": self.memory_end / 2**20,
                "memory_growth": self.memory_growth,
                "wall_s": self.wall_s, "sim_s": self.sim_s, "ok": self.ok}


Progress = Callable[[int, int, RunRecord | None], None]


class Soak:
    """Runs the soak on ``robot`` (accelerated, started); see the module docstring."""

    def __init__(self, robot: Robot, settings: SoakSettings) -> None:
        if robot.clock.realtime:
            raise ValueError("the soak drives an accelerated clock")
        self.robot = robot
        self.s = settings
        self.rng = np.random.default_rng(settings.seed)
        self._events: list[Event] = []
        robot.events.subscribe(self._note)
        free = robot.map.free_space.buffer(-0.3)
        self._free = free
        self._bounds = free.bounds

    def _note(self, ev: Event) -> None:
        if ev.kind in ("motion_stop", "obstacle_stop", "motion_resumed", "acknowledged",
                       "fault"):
            self._events.append(ev)

    # -- the lab's people -------------------------------------------------------------
    def _free_point(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self._bounds
        for _ in range(1000):
            p = (float(self.rng.uniform(x0, x1)), float(self.rng.uniform(y0, y1)))
            if self._free.contains(shapely.Point(p)):
                return p
        raise RuntimeError("no free point found on the map")

    def _walkers(self, start: float, duration: float) -> None:
        n = int(self.rng.poisson(self.s.people_per_hour * duration / 3600.0))
        for k in range(n):
            a, b = self._free_point(), self._free_point()
            t = start + float(self.rng.uniform(0.0, duration))
            self.robot.platform.sim.crowd.add(
                Person((a, b), float(self.rng.uniform(0.8, 1.3)), t, None,
                       name=f"walker {k}"))

    def _prune_people(self) -> None:
        crowd = self.robot.platform.sim.crowd
        now = self.robot.clock.now()
        crowd.people = [p for p in crowd.people
                        if (p.t_leave if p.t_leave is not None else p.t_enter + p.walk_time)
                        > now]

    # -- staff ------------------------------------------------------------------------
    def _staff_visit(self, report: SoakReport) -> None:
        r = self.robot
        dev = r.parts.devices
        counts: dict[str, int] = {}
        for kind, res in _RACKS.items():
            free = len(dev.storage.rack(kind).free())
            if free:
                dev.storage.refill(kind, free)
            report.restocked[res] = report.restocked.get(res, 0) + free
            counts[res] = dev.storage.rack(kind).size
        taken = 0
        for slot in dev.fridge.rack.full():
            dev.fridge.rack.take(slot)
            taken += 1
        report.restocked["fridge_slots"] = report.restocked.get("fridge_slots", 0) + taken
        counts["fridge_slots"] = dev.fridge.rack.size
        emptied = len(dev.waste.empty())
        report.restocked["waste_room"] = report.restocked.get("waste_room", 0) + emptied
        counts["waste_room"] = dev.waste.capacity
        r.restock(counts, who="staff")

    # -- faults -------------------------------------------------------------------------
    def _pick_fault(self) -> str | None:
        if self.rng.random() >= self.s.fault_share:
            return None
        return str(self.rng.choice(["obstacle", "laser_silent", "laser_garbage",
                                    "gyro_freeze"]))

    def _inject(self, fault: str) -> float:
        """Start ``fault`` now; returns the clock time to clear it (inf: not to clear)."""
        r = self.robot
        now = r.clock.now()
        if fault == "obstacle":
            pose = r.platform.sim.truth.pose()
            r.faults.inject("obstacle", x=pose.x + 1.5 * math.cos(pose.phi),
                            y=pose.y + 1.5 * math.sin(pose.phi), radius=0.25)
            return now + float(self.rng.uniform(60.0, 240.0))
        if fault == "laser_silent":
            r.faults.inject("laser_silent", scanner=str(self.rng.choice(["front", "rear"])))
            return now + float(self.rng.uniform(5.0, 40.0))
        if fault == "gyro_freeze":
            r.faults.inject("gyro_freeze")
            return now + float(self.rng.uniform(10.0, 60.0))
        r.faults.inject("laser_garbage", scanner=str(self.rng.choice(["front", "rear"])),
                        garbage=int(self.rng.integers(16, 400)),
                        bad_crcs=int(self.rng.integers(1, 8)))
        return math.inf

    # -- one run ----------------------------------------------------------------------
    def _run(self, k: int, fault: str | None) -> RunRecord:
        r = self.robot
        t0, w0 = r.clock.now(), time.perf_counter()
        seen = len(self._events)
        before = len(r.samples())
        self._walkers(t0, 1500.0)
        job = r.sequence(who="pcs (soak)")
        inject_at = t0 + float(self.rng.uniform(30.0, 900.0)) if fault else math.inf
        clear_at = math.inf
        injected = False
        acks = 0
        clear_since: float | None = None
        while job.state in (JobState.QUEUED, JobState.RUNNING):
            now = r.clock.now()
            if now - t0 > self.s.max_run:
                r.abort("soak: the run took too long")
            if fault and not injected and now >= inject_at and \
                    (fault != "obstacle" or r.platform.motion.state is MoveState.FOLLOWING):
                clear_at = self._inject(fault)
                injected = True
            if injected and now >= clear_at and fault in r.faults.active:
                r.faults.clear(fault)
            motion = r.platform.motion
            if motion.state is MoveState.WAITING_FOR_CLEARANCE and not motion.field_occupied:
                clear_since = now if clear_since is None else clear_since
                if now - clear_since >= self.s.ack_delay:
                    try:
                        r.acknowledge(who="operator (soak)")
                        acks += 1
                    except Exception:  # occupied again in between: wait on
                        pass
                    clear_since = None
            else:
                clear_since = None
            r.clock.run_for(1.0)
        if fault in r.faults.active:
            r.faults.clear(fault)  # type: ignore[arg-type]
        evs = self._events[seen:]
        stops = Counter("obstacle" if e.kind == "obstacle_stop" else str(e.payload.get("reason"))
                        for e in evs if e.kind in ("motion_stop", "obstacle_stop"))
        resumed = sum(1 for e in evs if e.kind == "motion_resumed")
        self._prune_people()
        return RunRecord(k + 1, t0, job.state.value, job.error, r.clock.now() - t0,
                         time.perf_counter() - w0, fault if injected else None, dict(stops),
                         acks, resumed >= sum(stops.values()) and job.state is JobState.DONE,
                         len(r.samples()) - before)

    # -- the soak -------------------------------------------------------------------------
    def run(self, progress: Progress | None = None) -> SoakReport:
        r = self.robot
        report = SoakReport(self.s)
        w0 = time.perf_counter()
        t_start = r.clock.now()
        stock0 = r.inventory.stock()
        used: Counter[str] = Counter()
        for k in range(self.s.runs):
            if progress is not None:
                progress(k, self.s.runs, report.runs[-1] if report.runs else None)
            if k and k % self.s.staff_every == 0:
                self._staff_visit(report)
                stock0 = r.inventory.stock()
            r.idle_until(t_start + k * self.s.every)
            before = r.inventory.stock()
            rec = self._run(k, self._pick_fault())
            after = r.inventory.stock()
            for name in ("nunc_tubes", "cedex_cups", "barcode_tubes", "fridge_slots",
                         "waste_room"):
                used[name] += max(0, before[name] - after[name])
            rec.memory_mb = rss_bytes() / 2**20
            report.runs.append(rec)
            if k == 0:
                report.memory_start = rss_bytes()
            if rec.state != JobState.DONE.value:
                break
        del stock0
        if progress is not None:
            progress(len(report.runs), self.s.runs, report.runs[-1] if report.runs else None)
        report.consumables_used = dict(used)
        report.memory_end = rss_bytes()
        audit = r.store.audit()
        report.refusals = sum(e.kind == "refused" for e in audit)
        report.functions_begun = sum(e.kind == "begin" for e in audit)
        report.functions_ended = sum(e.kind == "end" for e in audit)
        samples = r.store.samples()
        report.samples_recorded = len(samples)
        # the sequence stores one sample (its barcode tube) per successful run
        report.samples_expected = report.succeeded
        barcodes = Counter(s.barcode for s in samples)
        report.duplicate_barcodes = sum(n - 1 for n in barcodes.values() if n > 1)
        report.wall_s = time.perf_counter() - w0
        report.sim_s = r.clock.now() - t_start
        return report
