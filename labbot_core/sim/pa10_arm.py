"""The simulated Mitsubishi PA-10: joint state, brakes, servo-rate motions on its kinematics.

:class:`SimPa10Arm` implements the :class:`~labbot_core.hw.arm.Arm` seam on
:class:`~labbot_core.arm.pa10.Pa10Kinematics`. The arm's state is its seven
joint angles; the tool pose is always their forward kinematics.

- ``move``: a straight line of the tool (position linear, rotation by slerp)
  at the ``[arm]`` tool speed. The inverse kinematics is solved at every
  servo step, from the previous step's joints, before the arm moves: a line
  that leaves the workspace or the joint ranges anywhere is refused as a
  whole (:class:`~labbot_core.hw.arm.OutOfReach`), and a line some joint
  could only follow faster than its maximum speed is slowed down.
- ``movej``: joint-space interpolation to the inverse kinematics solution of
  the target that has the best joint scope (the largest workspace margin
  along the self motion); the park pose always maps to the same park joints.
- ``circle``: the tool turns about an axis (the base class's semantics),
  followed like a line.
- guards (``fmove``): asked after every servo step, with the pose just
  delivered to listeners (the force sensor), as a real controller would.

Every motion leaves a :class:`MarginRecord` in :attr:`SimPa10Arm.margin_log`:
its target's workspace margin (degrees to the nearest joint limit, and the
joint), and the smallest margin along the way, for the per-function report of
the paper's figure 13.

Limits stated plainly: no dynamics (every joint follows its command at the
servo rate exactly), no acceleration ramps, no collision model (the arm may
pass through its own base or the platform), no payload effects.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from labbot_core.arm.pa10 import READY, IkFailed, Pa10Kinematics, Solution
from labbot_core.arm.paths import circle_poses, follow, line_poses
from labbot_core.boundedlog import BoundedLog
from labbot_core.errors import ConfigError
from labbot_core.events import EventBus
from labbot_core.hw.arm import (
    Arm,
    ArmSettings,
    ArmState,
    Guard,
    MoveEnd,
    OutOfReach,
    Transform,
)
from labbot_core.timing import Clock, Future, TimerHandle
from labbot_core.timing.offload import Offload

__all__ = ["MarginRecord", "SimPa10Arm", "SimPa10Params"]


@dataclass(frozen=True)
class SimPa10Params:
    """The ``[sim.arm]`` figures (program units; see :mod:`labbot_core.sim.parameters`)."""

    update_period: float = 0.01
    brake_time: float = 0.4
    joint_speed_max: tuple[float, ...] = tuple(
        math.radians(v) for v in (57.0, 57.0, 114.0, 114.0, 360.0, 360.0, 360.0))

    @classmethod
    def from_section(cls, sec: object) -> SimPa10Params:
        speeds = tuple(sec["joint_speed_max"])  # type: ignore[index]
        if len(speeds) != 7:
            raise ConfigError(f"sim.arm.joint_speed_max: expected seven speeds (S1 to W2), "
                              f"got {len(speeds)}")
        return cls(sec["update_period"], sec["brake_time"], speeds)  # type: ignore[index]


@dataclass(frozen=True)
class MarginRecord:
    """The workspace margin of one motion: at its target, and the smallest on the way."""

    t: float            # clock time the motion started
    command: str        # "move", "movej" or "circle"
    target: Transform   # the tool pose it goes to
    margin: float       # degrees to the nearest joint limit at the target
    joint: str          # the joint nearest its limit at the target
    path_margin: float  # the smallest margin along the motion (degrees)
    path_joint: str     # the joint of that smallest margin


@dataclass
class _Plan:
    """A motion worked out before it starts: its joints at every servo step."""

    command: str
    target: Transform
    qs: np.ndarray          # (steps, 7), the last row the target's joints
    dt: float
    margin: MarginRecord | None = None


class _Motion:
    def __init__(self, future: Future[MoveEnd], plan: _Plan | None,
                 guard: Guard | None) -> None:
        self.future = future
        self.plan = plan
        self.k = 0
        self.guard = guard
        self.handle: TimerHandle | None = None


class SimPa10Arm(Arm):
    """The simulated PA-10. ``record`` (base class) lists every motion asked for;
    ``trace`` every pose it passed through at the servo cycle (``joint_trace`` its
    joints); ``margin_log`` the workspace margin of every motion."""

    def __init__(self, name: str, clock: Clock, settings: ArmSettings | None = None,
                 params: SimPa10Params | None = None, events: EventBus | None = None) -> None:
        super().__init__(name, clock, settings, events)
        self.params = params or SimPa10Params()
        self.kin = Pa10Kinematics(self.settings.tool)
        self._qdot_max = np.array(self.params.joint_speed_max, dtype=float)
        try:
            park = self.kin.solution(self.settings.park, READY, optimize=True)
        except IkFailed as e:
            raise ConfigError(f"arm.park: the park pose {e}") from e
        #: the joints of the park pose ("best joint scope" from the ready configuration)
        self.park_joints = park.q.copy()
        self._q = park.q.copy()
        self._pose = self.kin.fk(self._q)
        self._motion: _Motion | None = None
        self._goals: dict[tuple[Transform, bytes], Solution] = {}
        self._pending: _Plan | None = None
        self._offload = Offload(clock, f"arm-{name}")
        #: (clock time, pose) at every servo cycle of every motion
        self.trace: BoundedLog[tuple[float, Transform]] = BoundedLog(20_000)
        #: (clock time, joints) at every servo cycle of every motion
        self.joint_trace: BoundedLog[tuple[float, np.ndarray]] = BoundedLog(20_000)
        #: the workspace margin of every motion, in order
        self.margin_log: BoundedLog[MarginRecord] = BoundedLog(10_000)

    # -- state -----------------------------------------------------------------------
    def joints(self) -> np.ndarray:
        """The seven joint angles now (rad), S1 to W2."""
        return self._q.copy()

    def margin(self) -> tuple[float, str]:
        """The workspace margin now: degrees to the nearest joint limit, and the joint."""
        return self.kin.margin(self._q)

    def goal(self, target: Transform) -> Solution:
        """The joints a ``movej`` to ``target`` would end at (best joint scope from now)."""
        if target == self.settings.park:
            m, j = self.kin.margin(self.park_joints)
            return Solution(self.park_joints.copy(), m, j)
        key = (target, self._q.tobytes())
        sol = self._goals.get(key)
        if sol is None:
            sol = self.kin.solution(target, self._q, optimize=True)
            if len(self._goals) > 64:
                self._goals.clear()
            self._goals[key] = sol
        return sol

    def reach_problem(self, target: Transform) -> str | None:
        """Why ``target`` cannot be reached from the present joints, or None.

        A quick sphere test of the tool point first, then the inverse
        kinematics with the best joint scope (what ``movej`` would do). A
        ``move`` or ``circle`` also follows its whole path before it starts
        and is refused if any point of it is out of reach.
        """
        pending = self._pending
        if pending is not None and pending.target == target:
            return None  # a cartesian path already followed to it
        sphere = self._sphere_problem(target)
        if sphere is not None:
            return sphere
        try:
            self.goal(target)
        except IkFailed as e:
            return str(e)
        return None

    def _sphere_problem(self, target: Transform) -> str | None:
        """The quick test: the tool point's distance from the shoulder."""
        p = target.position
        shoulder = np.array([0.0, 0.0, self.kin.shoulder_height])
        d = float(np.linalg.norm(p - shoulder))
        lo_w, hi_w = self.kin.wrist_reach
        lo = max(0.0, lo_w - self.kin.wrist_to_tool)
        hi = hi_w + self.kin.wrist_to_tool
        if d > hi or d < lo:
            return (f"target ({p[0] * 1000:.1f}, {p[1] * 1000:.1f}, {p[2] * 1000:.1f}) mm is "
                    f"{d:.3f} m from the shoulder; the arm reaches {lo:.3f} to {hi:.3f} m")
        return None

    # -- brakes ------------------------------------------------------------------------
    def _set_brakes(self, on: bool) -> Future[None]:
        fut: Future[None] = Future(self.clock)

        def done() -> None:
            self.braked = on
            self.publish("arm_brakes", on=on)
            fut.set_result_if_pending(None)

        if on:
            self.braked = True  # refuse motions at once; the brakes grip after brake_time
        self.clock.call_later(self.params.brake_time, done)
        return fut

    # -- planning ------------------------------------------------------------------------
    def _steps(self, duration: float) -> tuple[int, float]:
        period = self.params.update_period
        steps = max(1, math.ceil(duration / period - 1e-9))
        return steps, max(duration, period) / steps

    def _cartesian_plan(self, command: str, target: Transform, duration: float,
                        sample: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
                        ) -> _Plan:
        """Follow a sampled cartesian path; slow it down until no joint is too fast."""
        for _ in range(4):
            steps, dt = self._steps(duration)
            s = np.arange(1, steps + 1) / steps
            rot, pos = sample(s)
            try:
                qs = follow(self.kin, self._q, rot, pos, target)
            except IkFailed as e:
                raise OutOfReach(f"{command}: {e}") from e
            ratio = self._speed_ratio(qs, dt)
            if ratio <= 1.0 + 1e-9:
                return _Plan(command, target, qs, dt)
            duration = max(duration, self.params.update_period) * ratio * 1.001
        return _Plan(command, target, qs, dt)

    def _speed_ratio(self, qs: np.ndarray, dt: float) -> float:
        """How much faster than allowed the fastest joint goes (above 1: too fast)."""
        steps = np.abs(np.diff(np.vstack([self._q, qs]), axis=0))
        return float(np.max(steps.max(axis=0) / (self._qdot_max * dt)))

    def _line_plan(self, target: Transform, speed: float) -> _Plan:
        start = self._pose
        d = start.inverse() @ target
        v, w = self.tool_speed(speed)
        duration = max(d.trans() / v, d.rot() / w)
        return self._cartesian_plan("move", target, duration,
                                    lambda s: line_poses(start, target, s))

    def _circle_plan(self, centre: Transform, sweep: Transform, speed: float) -> _Plan:
        start = self._pose
        end = centre @ sweep @ centre.inverse() @ start
        radius = float(np.linalg.norm((centre.inverse() @ start).position[:2]))
        angle = sweep.rot()
        v, w = self.tool_speed(speed)
        duration = max((angle * radius + sweep.trans()) / v, angle / w)
        return self._cartesian_plan("circle", end, duration,
                                    lambda s: circle_poses(start, centre, sweep, s))

    def _joint_plan(self, target: Transform, speed: float) -> _Plan:
        self.tool_speed(speed)  # refuses a speed factor that is not a positive number
        goal = self.goal(target).q
        rate = np.minimum(self._qdot_max * self.settings.joint_speed * speed, self._qdot_max)
        dq = goal - self._q
        duration = float(np.max(np.abs(dq) / rate))
        for _ in range(4):
            steps, dt = self._steps(duration)
            s = np.arange(1, steps + 1) / steps
            qs = self._q + s[:, None] * dq
            qs[-1] = goal
            # the tool must not exceed the cartesian speed limit on the way
            pts = np.array([self._pose.position] +
                           [self.kin.fk(q).position for q in qs[:: max(1, steps // 50)]])
            every = max(1, steps // 50) * dt
            v = float(np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1))) / every
            if v <= self.settings.max_speed * (1.0 + 1e-9) or duration == 0.0:
                return _Plan("movej", target, qs, dt)
            duration *= v / self.settings.max_speed * 1.001
        return _Plan("movej", target, qs, dt)

    def _note_margin(self, plan: _Plan) -> None:
        m, j = self.kin.margin(plan.qs[-1])
        all_m = np.vstack([self.kin.margins(self._q), self.kin.margins(plan.qs)])
        k, i = np.unravel_index(int(np.argmin(all_m)), all_m.shape)
        rec = MarginRecord(self.clock.now(), plan.command, plan.target, m, j,
                           float(all_m[k, i]), self.kin.names[int(i)])
        plan.margin = rec
        self.margin_log.append(rec)

    # -- commands (cartesian paths are worked out before the base class records them) ---
    def move(self, target: Transform, speed: float = 1.0,
             guard: Guard | None = None) -> Future[MoveEnd]:
        self._ready("move", None)
        sphere = self._sphere_problem(target)
        if sphere is not None:
            raise OutOfReach(f"move: {sphere}")
        return self._planned(lambda: self._line_plan(target, speed),
                             lambda: super(SimPa10Arm, self).move(target, speed, guard))

    def circle(self, centre: Transform, sweep: Transform, speed: float = 1.0) -> Future[MoveEnd]:
        self._ready("circle", None)
        end = centre @ sweep @ centre.inverse() @ self._pose
        sphere = self._sphere_problem(end)
        if sphere is not None:
            raise OutOfReach(f"circle: {sphere}")
        return self._planned(lambda: self._circle_plan(centre, sweep, speed),
                             lambda: super(SimPa10Arm, self).circle(centre, sweep, speed))

    def _planned(self, plan: Callable[[], _Plan],
                 go: Callable[[], Future[MoveEnd]]) -> Future[MoveEnd]:
        """Work the cartesian path out, then start it (``go`` finds it in ``_pending``).

        Accelerated: at once, and a path out of reach raises here. In real time
        the path is worked out on a worker thread (a long straight move takes
        50 ms of inverse kinematics, the drives' cycle is 10 ms), the arm counts
        as moving meanwhile (a halt ends it "halted"), and a path out of reach
        fails the future.
        """
        if not self.clock.realtime:
            self._pending = plan()
            try:
                return go()
            finally:
                self._pending = None
        out: Future[MoveEnd] = Future(self.clock)
        planning = _Motion(out, None, None)
        self._motion = planning       # the arm is busy, and a halt finds it
        self.moving = True

        def planned(f: Future[_Plan]) -> None:
            if self._motion is not planning:
                return                # halted while the path was worked out
            self._ended(planning)
            try:
                self._pending = f.result()
                inner = go()
            except Exception as exc:  # out of reach, or refused: the caller's
                out.set_exception_if_pending(exc)
                return
            finally:
                self._pending = None
            inner.add_done_callback(out.adopt)

        self._offload.run(plan).add_done_callback(planned)
        return out

    def close(self) -> None:
        """Stop the planning thread (real time)."""
        self._offload.close()

    def _move(self, target: Transform, speed: float, guard: Guard | None) -> Future[MoveEnd]:
        plan = self._pending if self._pending is not None else self._line_plan(target, speed)
        return self._run(plan, guard)

    def _circle(self, centre: Transform, sweep: Transform, speed: float) -> Future[MoveEnd]:
        plan = (self._pending if self._pending is not None
                else self._circle_plan(centre, sweep, speed))
        return self._run(plan, None)

    def _movej(self, target: Transform, speed: float) -> Future[MoveEnd]:
        return self._run(self._joint_plan(target, speed), None)

    # -- execution ------------------------------------------------------------------------
    def _run(self, plan: _Plan, guard: Guard | None) -> Future[MoveEnd]:
        self._note_margin(plan)
        fut: Future[MoveEnd] = Future(self.clock)
        motion = _Motion(fut, plan, guard)
        self._motion = motion
        self.moving = True
        motion.handle = self.clock.call_every(plan.dt, self._tick, motion,
                                              first=self.clock.now() + plan.dt)
        fut.add_done_callback(lambda f: self._ended(motion))
        return fut

    def _tick(self, motion: _Motion) -> None:
        if motion.future.done():
            return
        qs = motion.plan.qs
        k = motion.k
        motion.k = k + 1
        self._q = qs[k].copy()
        self._pose = self.kin.fk(self._q)
        now = self.clock.now()
        last = motion.k >= len(qs)
        self.trace.append((now, self._pose))
        self.joint_trace.append((now, self._q))
        self.deliver(ArmState(now, self._pose, not last))
        if motion.guard is not None:
            why = motion.guard(self._pose)
            if why is not None:
                motion.future.set_result(MoveEnd("guard", self._pose, why))
                self._ended(motion)
                return
        if last:
            motion.future.set_result(MoveEnd("reached", self._pose))
            self._ended(motion)

    def _ended(self, motion: _Motion) -> None:
        if motion.handle is not None:
            motion.handle.cancel()
        if self._motion is motion:
            self._motion = None
            self.moving = False

    def _halt(self) -> None:
        motion = self._motion
        if motion is None:
            return
        motion.future.set_result_if_pending(MoveEnd("halted", self._pose))
        self._ended(motion)
        self.publish("arm_halted", position_mm=[round(float(v) * 1000, 3)
                                                for v in self._pose.position],
                     joints_deg=[round(math.degrees(float(v)), 3) for v in self._q])

