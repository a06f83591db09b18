"""The ahead-of-execution check of a sequence: run it on models, move nothing.

The paper proposes simulating a sequence before the robot executes it.
:func:`dry_run` interprets every step of the sequence with the real
interpreter, the real scripts and transforms (re-read as for a run) and a
copy of the robot's attributes and consumables, on models of the moving
parts:

* the arm is the PA-10's kinematics on a private accelerated clock: every
  target is solved and every path checked against the joint limits (its
  workspace margin recorded), as the real arm's path planning does;
* the platform plans each ``mobile move`` on the map from the station it is
  at (a station that cannot be reached fails the step);
* vision returns no displacement and force-controlled moves end at their
  target: the devices are assumed exactly where they were taught;
* the state machine and the consumables' books refuse what they would
  refuse for real.

Nothing of the robot itself moves or changes. The report names the first
step that would fail and why.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from labbot_core.config import Config
from labbot_core.errors import LabBotError
from labbot_core.events import EventBus
from labbot_core.hw.arm import ArmSettings, Transform
from labbot_core.hw.force import ForceCondition, Wrench
from labbot_core.lab import Inventory, InventorySlots
from labbot_core.planning import LabMap
from labbot_core.planning.planner import Planner
from labbot_core.script.interpreter import Interpreter
from labbot_core.script.operations import CenteringSettings, PlatformError, SeamOperations
from labbot_core.script.sequence import SequenceStep, load_sequence
from labbot_core.sim.force import SimForceParams, SimForceSensor
from labbot_core.sim.gripper import SimGripper, SimGripperParams
from labbot_core.sim.pa10_arm import SimPa10Arm, SimPa10Params
from labbot_core.statemachine import StateMachine, load_tables
from labbot_core.timing import Scheduler

__all__ = ["DryRunReport", "DryStep", "dry_run"]


@dataclass
class DryStep:
    """One step of the sequence as the check found it."""

    step: str
    ok: bool
    error: str = ""
    margin_deg: float | None = None   # smallest workspace margin over its arm motions
    margin_joint: str = ""
    path_m: float = 0.0               # platform path planned for it
    motions: int = 0


@dataclass
class DryRunReport:
    steps: list[DryStep] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(s.ok for s in self.steps)

    @property
    def first_failure(self) -> DryStep | None:
        return next((s for s in self.steps if not s.ok), None)

    def to_dict(self) -> dict[str, Any]:
        bad = self.first_failure
        return {"ok": self.ok, "first_failure": None if bad is None else bad.step,
                "error": "" if bad is None else bad.error,
                "steps": [asdict(s) for s in self.steps]}


class _PlannedPlatform:
    """``mobile move`` planned on the map, not driven."""

    def __init__(self, lab_map: LabMap, at: str | None) -> None:
        self.map = lab_map
        self.planner = Planner.for_map(lab_map)
        self.at = at
        st = self._station(at) if at is not None else None
        self.pos: tuple[float, float] | None = None if st is None else (st.x, st.y)
        self.heading = 0.0 if st is None else st.heading
        self.path_m = 0.0
        self.dockings = 0
        self.docking_error = Transform.identity()

    def _station(self, device: str) -> Any:
        for s in self.map.stations:
            if s.device == device or s.name == device:
                return s
        raise PlatformError(f"mobile move {device}: no station for '{device}' on "
                            f"{self.map.file}")

    async def move_to(self, device: str) -> None:
        goal = self._station(device)
        if self.pos is not None:
            try:
                path = self.planner.plan(self.pos, (goal.x, goal.y))
            except LabBotError as exc:
                raise PlatformError(f"mobile move {device}: {exc}") from None
            self.path_m += path.length
        self.at = goal.device
        self.pos, self.heading = (goal.x, goal.y), goal.heading
        self.dockings += 1

    async def forward(self, distance: float) -> None:
        self.path_m += abs(distance)
        if self.pos is not None:
            self.pos = (self.pos[0] + distance * math.cos(self.heading),
                        self.pos[1] + distance * math.sin(self.heading))

    def halt(self) -> None:
        pass


class _NominalVision:
    """The devices exactly where they were taught: no displacement to correct."""

    async def confirm_model(self, device: str) -> Transform:
        return Transform.identity()

    async def model_offset(self, device: str) -> Transform:
        return Transform.identity()

    async def region_offset(self, colour: str) -> Transform:
        return Transform.identity()


class _DryOperations(SeamOperations):
    """Force-controlled moves end at their target; the gripper always takes hold."""

    async def fmove(self, target: Transform, speed: float, ctrl: Sequence[ForceCondition],
                    abort: Sequence[ForceCondition]) -> Wrench:
        await self.arm.move(target, speed)
        return Wrench(self.arm.clock.now())

    async def close(self) -> bool:
        await super().close()
        return True


def dry_run(config: Config, lab_map: LabMap, *, scripts: str | Path,
            attributes: dict[str, str], inventory: Inventory, at: str | None,
            steps: list[SequenceStep] | None = None) -> DryRunReport:
    """Check ``steps`` (default: the sequence file) from the given state; see the module."""
    clock = Scheduler(realtime=False)
    events = EventBus(clock)
    books = Inventory.from_dict(inventory.to_dict())
    arm = SimPa10Arm("arm", clock, ArmSettings.from_section(config.section("arm")),
                     SimPa10Params.from_section(config.section("sim.arm")))
    gripper = SimGripper("gripper", clock,
                         SimGripperParams.from_section(config.section("sim.gripper")))
    force = SimForceSensor("force", clock, arm,
                           SimForceParams.from_section(config.section("sim.force")),
                           np.random.default_rng(0))
    platform = _PlannedPlatform(lab_map, at)
    slots = InventorySlots(books, clock)
    ops = _DryOperations(arm, gripper, force, platform, _NominalVision(), slots,
                         CenteringSettings.from_section(config.section("script")))
    root = Path(scripts)
    machine = StateMachine(load_tables(root), state=attributes)
    interp = Interpreter(clock, ops, root=root, events=events, machine=machine,
                         max_depth=config["script.max_depth"])
    report = DryRunReport()
    for step in steps if steps is not None else load_sequence(root):
        if step.kind != "function":
            report.steps.append(DryStep(str(step), True))
            continue
        name = step.name
        n_margin = len(arm.margin_log)
        path0 = platform.path_m
        entry = DryStep(name, True)
        report.steps.append(entry)
        try:
            books.begin(name)
            task = interp.invoke(name)
            clock.run_until_complete(task, timeout=None)
            books.complete(name)
        except LabBotError as exc:  # refused, out of stock, out of reach, no path ...
            entry.ok = False
            entry.error = str(exc)
        recs = arm.margin_log[n_margin:]
        entry.motions = len(recs)
        if recs:
            worst = min(recs, key=lambda r: r.path_margin)
            entry.margin_deg, entry.margin_joint = worst.path_margin, worst.path_joint
        entry.path_m = platform.path_m - path0
        if not entry.ok:
            break
    return report
