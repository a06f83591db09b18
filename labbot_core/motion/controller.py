"""Motion execution: ``mobile move STATION`` and ``mobile forward D``.

No reactive behaviours (paper III.C): the platform strictly follows the
planned path, segment by segment, turning in place at the vertices, and ends
at the line perpendicular to the last segment through the target, then turns
to the station's docking heading. The result reports the remaining
deviation for the arm's visual compensation.

An unexpected object in the protective field (:mod:`labbot_core.motion.field`)
causes a controlled stop; the move then waits (WAITING_FOR_CLEARANCE) until
an operator acknowledges (the default; refused while the field is still
occupied) or, with ``resume = auto``, until the field has stayed clear for a
while (the paper's behaviour, notifying the operator only when the stop
lasts long). Other stops, each with its own event and reason: localization
not OK (waits while DEGRADED, fails when LOST), the drive lost or faulted,
a command refused, an abort.

While the platform sleeps on its charger (:meth:`MotionController.enter_sleep`,
only from IDLE) every move is refused with :class:`PlatformAsleep`.
"""

from __future__ import annotations

import contextlib
import enum
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from numba import njit
from shapely.geometry import Point

from labbot_core.errors import LabBotError
from labbot_core.events import EventBus
from labbot_core.geometry import Pose2D, wrap_angle
from labbot_core.hw.drive import CommandRefused, Drive, DriveState
from labbot_core.hw.laser import LaserScanner, Scan
from labbot_core.localization.localizer import LocalizationStatus, Localizer
from labbot_core.motion.field import MapDistance, ProtectiveField
from labbot_core.motion.follower import (
    Command,
    Deviation,
    SegmentPhase,
    StopPhase,
    TurnPhase,
    wheel_speeds,
)
from labbot_core.motion.settings import MotionParams
from labbot_core.planning.labmap import LabMap
from labbot_core.planning.planner import Planner
from labbot_core.timing import Clock, Future, TimerHandle

__all__ = ["MotionController", "MotionError", "MoveResult", "MoveState", "PlatformAsleep",
           "ResumeRefused", "SleepRefused"]


class MoveState(enum.Enum):
    IDLE = "idle"
    TURNING = "turning"
    FOLLOWING = "following"
    DOCKING = "docking"
    STOPPING = "stopping"
    WAITING_FOR_CLEARANCE = "waiting_for_clearance"
    WAITING_FOR_LOCALIZATION = "waiting_for_localization"


class MotionError(LabBotError):
    """A move that failed or was aborted; ``result`` says where and why."""

    def __init__(self, result: MoveResult) -> None:
        self.result = result
        super().__init__(f"{result.kind} {result.target}: {result.outcome}: {result.reason}")


class PlatformAsleep(LabBotError):
    """A move requested while the platform sleeps on its charger (power save)."""


class SleepRefused(LabBotError):
    """A sleep requested while the platform is not idle (a move runs or waits)."""


class ResumeRefused(LabBotError):
    """An acknowledgement that cannot resume motion (the field is still occupied)."""


@dataclass(frozen=True)
class MoveResult:
    kind: str                   # "mobile move" or "mobile forward"
    target: str                 # station name or distance
    outcome: str                # "done", "failed", "aborted"
    reason: str
    deviation: Deviation | None
    duration: float
    path: list[tuple[float, float]] = field(default_factory=list)
    stops: int = 0

    @property
    def ok(self) -> bool:
        return self.outcome == "done"

    def to_dict(self) -> dict[str, object]:
        return {"kind": self.kind, "target": self.target, "outcome": self.outcome,
                "reason": self.reason, "duration_s": self.duration, "stops": self.stops,
                "path": [list(p) for p in self.path],
                "deviation": self.deviation.to_dict() if self.deviation else None}


@dataclass(frozen=True)
class _Step:
    kind: str                       # "turn" or "segment"
    heading: float = 0.0            # turn target
    a: tuple[float, float] = (0.0, 0.0)
    b: tuple[float, float] = (0.0, 0.0)
    reverse: bool = False
    docking: bool = False


class MotionController:
    """Runs one move at a time on the platform."""

    def __init__(self, clock: Clock, drive: Drive, localizer: Localizer, planner: Planner,
                 lab_map: LabMap, scanners: Sequence[LaserScanner], params: MotionParams,
                 events: EventBus | None = None, distance: MapDistance | None = None) -> None:
        self.clock = clock
        self.drive = drive
        self.localizer = localizer
        self.planner = planner
        self.map = lab_map
        self.params = params
        self.events = events
        self.distance = distance or MapDistance(lab_map)
        self.field = ProtectiveField(params.robot_radius, params.safety_margin,
                                     params.side_margin, params.turn_margin,
                                     params.stop_decel, params.react)
        for s in scanners:
            s.add_listener(self._on_scan)
        self.state = MoveState.IDLE
        self._steps: list[_Step] = []
        self._index = 0
        self._phase: SegmentPhase | TurnPhase | StopPhase | None = None
        self._last_segment: SegmentPhase | None = None
        self._cmd = Command(0.0, 0.0)
        self._timer: TimerHandle | None = None
        self._done: Future[MoveResult] | None = None
        self._abort_reason: str | None = None
        self._after_stop: MoveState | None = None
        self._fail_reason: str | None = None
        self._occupied_since: float | None = None
        self._clear_since: float | None = None
        self._stopped_at: float | None = None
        self._notified = False
        self._kind = ""
        self._target = ""
        self._path: list[tuple[float, float]] = []
        self._t_start = 0.0
        self._stops = 0
        self._dock_heading: float | None = None
        #: True while the platform sleeps (power save): every move is refused
        self.asleep = False
        #: the latest intrusion: (clock time, world x, y) of the nearest unmapped point
        self.last_intrusion: tuple[float, float, float] | None = None
        self.field_occupied = False
        #: the scanners whose latest scan shows an intrusion: the field is occupied
        #: while any of them does (the other scanner seeing nothing clears nothing)
        self._occupied_by: set[str] = set()
        #: per scanner: its bearings array and their cosines and sines
        self._trig: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        #: the threshold as numpy compares it with the grid (in the grid's precision)
        self._explained = float(self.distance.grid.dtype.type(params.explained))
        _warm_up(self.distance.grid)   # compiled now, not on a live scan

    # -- public operations --------------------------------------------------
    @property
    def busy(self) -> bool:
        return self._done is not None and not self._done.done()

    def enter_sleep(self) -> None:
        """The platform goes to sleep: refused with :class:`SleepRefused` unless idle."""
        if self.busy or self.state is not MoveState.IDLE:
            what = f"{self._kind} {self._target}".strip() or "a move"
            raise SleepRefused(f"the platform cannot sleep: {what} is {self.state.value}")
        self.asleep = True

    def leave_sleep(self) -> None:
        self.asleep = False

    def _check_awake(self, kind: str, target: str) -> None:
        if self.asleep:
            raise PlatformAsleep(f"{kind} {target}: the platform is asleep on the charger "
                                 "(power save); it must wake up first")

    async def move_to(self, station: str) -> MoveResult:
        """``mobile move STATION``: plan, follow, dock."""
        self._check_awake("mobile move", station)
        st = self.map.station(station)
        pose = self._pose()
        path = self.planner.plan((pose.x, pose.y), (st.x, st.y))
        steps = self._steps_for(path.points, pose.phi, final_heading=st.heading)
        return await self._run("mobile move", station, steps, list(path.points), st.heading)

    async def forward(self, distance: float) -> MoveResult:
        """``mobile forward D``: straight ahead by ``D`` metres (negative: backwards)."""
        self._check_awake("mobile forward", f"{distance:+.3f} m")
        if not math.isfinite(distance):
            raise CommandRefused(f"mobile forward {distance}: not a number")
        pose = self._pose()
        end = (pose.x + distance * math.cos(pose.phi), pose.y + distance * math.sin(pose.phi))
        self._check_forward(pose, end, distance)
        steps = [_Step("segment", a=(pose.x, pose.y), b=end, reverse=distance < 0)]
        return await self._run("mobile forward", f"{distance:+.3f} m", steps,
                               [(pose.x, pose.y), end], None)

    def acknowledge(self, who: str = "operator") -> None:
        """An operator's go-ahead after an obstacle stop; refused while the field is occupied."""
        if self.state is not MoveState.WAITING_FOR_CLEARANCE:
            raise ResumeRefused(f"nothing to acknowledge: motion is {self.state.value}")
        if self.field_occupied:
            where = ""
            if self.last_intrusion is not None:
                where = f" at ({self.last_intrusion[1]:.2f}, {self.last_intrusion[2]:.2f})"
            raise ResumeRefused(f"the protective field is still occupied{where}")
        self._publish("acknowledged", by=who)
        self._resume(f"acknowledged by {who}")

    def abort(self, reason: str = "abort requested") -> None:
        """Stop the move in a controlled way; it ends as aborted."""
        if self.busy:
            self._abort_reason = reason

    # -- planning the steps ---------------------------------------------------
    def _steps_for(self, points: Sequence[tuple[float, float]], heading: float,
                   final_heading: float | None) -> list[_Step]:
        steps: list[_Step] = []
        h = heading
        for a, b in itertools.pairwise(points):
            if math.dist(a, b) < 1e-6:
                continue
            seg_heading = math.atan2(b[1] - a[1], b[0] - a[0])
            if abs(wrap_angle(seg_heading - h)) > self.params.min_turn:
                steps.append(_Step("turn", heading=seg_heading))
            steps.append(_Step("segment", a=a, b=b))
            h = seg_heading
        if final_heading is not None:
            steps.append(_Step("turn", heading=final_heading, docking=True))
        return steps

    def _check_forward(self, pose: Pose2D, end: tuple[float, float], d: float) -> None:
        sweep = shapely.LineString([(pose.x, pose.y), end]).buffer(self.params.robot_radius)
        for o in self.map.obstacles:
            if sweep.intersection(o.polygon).area > 1e-6:
                raise CommandRefused(f"mobile forward {d:+.3f} m would touch {o.name}")
        if not self.map.room.covers(sweep):
            raise CommandRefused(f"mobile forward {d:+.3f} m would touch the room walls")

    # -- running --------------------------------------------------------------
    def _pose(self) -> Pose2D:
        return self.localizer.pose

    async def _run(self, kind: str, target: str, steps: list[_Step],
                   path: list[tuple[float, float]], dock_heading: float | None) -> MoveResult:
        if self.busy:
            raise LabBotError(f"{kind} {target}: another move is running")
        self._check_awake(kind, target)
        self._check_can_move(kind, target)
        self._kind, self._target, self._steps, self._path = kind, target, steps, path
        self._dock_heading = dock_heading
        self._index = 0
        self._phase = None
        self._last_segment = None
        self._abort_reason = None
        self._fail_reason = None
        self._stops = 0
        self._t_start = self.clock.now()
        self._done = Future(self.clock)
        self._publish("move_started", kind=kind, target=target, path=[list(p) for p in path])
        self._next_step()
        if self.localizer.status is LocalizationStatus.DEGRADED and self._phase is not None:
            self._stops += 1
            self._publish("motion_stop", reason="localization degraded",
                          detail=self.localizer.status_reason)
            self.state = MoveState.WAITING_FOR_LOCALIZATION
            self._stopped_at, self._notified = self.clock.now(), False
            self._publish("motion_waiting", state=self.state.value)
        self._timer = self.clock.call_every(1.0 / self.params.rate, self._tick,
                                            first=self.clock.now())
        result = await self._done
        if not result.ok:
            raise MotionError(result)
        return result

    def _check_can_move(self, kind: str, target: str) -> None:
        if self.drive.state is not DriveState.ENABLED:
            raise LabBotError(f"{kind} {target}: drive is {self.drive.state.value}")
        # LOST (or not started): the pose is not known, nothing to wait for. DEGRADED (a
        # laser silent, too few reflectors) starts the move waiting, as one that degrades
        # on the way does: it goes once localization is OK again, or fails if it is lost
        if self.localizer.status not in (LocalizationStatus.OK, LocalizationStatus.DEGRADED):
            raise LabBotError(f"{kind} {target}: localization is "
                              f"{self.localizer.status.value} ({self.localizer.status_reason})")

    def _next_step(self) -> None:
        if self._index >= len(self._steps):
            self._finish("done", "reached the target")
            return
        self._phase = self._make_phase(self._steps[self._index])

    def _make_phase(self, step: _Step) -> SegmentPhase | TurnPhase:
        t, pose = self.clock.now(), self._pose()
        if step.kind == "turn":
            self.state = MoveState.DOCKING if step.docking else MoveState.TURNING
            return TurnPhase(pose.phi, step.heading, self.params, t)
        self.state = MoveState.FOLLOWING
        phase = SegmentPhase(step.a, step.b, self.params, t, pose, reverse=step.reverse)
        self._last_segment = phase
        return phase

    def _tick(self) -> None:
        if self._done is None or self._done.done():
            return
        t = self.clock.now()
        if self.drive.state is not DriveState.ENABLED:
            self._finish("failed", f"drive {self.drive.state.value}")
            return
        status = self.localizer.status
        moving = self.state in (MoveState.FOLLOWING, MoveState.TURNING, MoveState.DOCKING)
        if self._abort_reason is not None and self.state is not MoveState.STOPPING:
            self._begin_stop("aborted", None)
        elif moving and status is not LocalizationStatus.OK:
            self._publish("motion_stop", reason=f"localization {status.value}",
                          detail=self.localizer.status_reason)
            self._begin_stop(None, MoveState.WAITING_FOR_LOCALIZATION)
        elif moving and self.field_occupied:
            self._publish_obstacle_stop()
            self._begin_stop(None, MoveState.WAITING_FOR_CLEARANCE)
        if self.state is MoveState.WAITING_FOR_LOCALIZATION:
            self._send(Command(0.0, 0.0))
            if status is LocalizationStatus.LOST:
                self._finish("failed", f"localization lost ({self.localizer.status_reason})")
            elif status is LocalizationStatus.OK:
                self._resume("localization OK again")
            return
        if self.state is MoveState.WAITING_FOR_CLEARANCE:
            self._send(Command(0.0, 0.0))
            self._auto_resume(t)
            return
        phase = self._phase
        if phase is None:
            return
        pose = self._pose()
        cmd, done = phase.step(t, pose)
        if not self._send(cmd):
            return
        if not done:
            return
        if isinstance(phase, StopPhase):
            if not self._standstill():
                return  # commands are zero; wait until the wheels have stopped too
            self._phase = None
            if self._abort_reason is not None:
                self._finish("aborted", self._abort_reason)
            elif self._after_stop is not None:
                self.state = self._after_stop
                self._stopped_at = t
                self._notified = False
                self._publish("motion_waiting", state=self.state.value)
            return
        if isinstance(phase, TurnPhase) and phase.failed:
            self._finish("failed", "turn in place did not converge")
            return
        self._index += 1
        self._next_step()

    def _standstill(self) -> bool:
        """The wheels measured (nearly) still: a stop is over."""
        w = self.drive.latest
        return w is None or (abs(w.left) < 0.01 and abs(w.right) < 0.01)

    def _send(self, cmd: Command) -> bool:
        self._cmd = cmd
        left, right = wheel_speeds(cmd, self.params)
        try:
            self.drive.command(left, right)
        except CommandRefused as exc:
            self._finish("failed", f"command refused: {exc}")
            return False
        return True

    def _begin_stop(self, outcome: str | None, then: MoveState | None) -> None:
        self._stops += 1 if then is not None else 0
        self._after_stop = then
        self.state = MoveState.STOPPING
        self._phase = StopPhase(self._cmd, self.params.stop_decel,
                                2 * self.params.max_turn_accel, self.clock.now())
        del outcome

    def _resume(self, why: str) -> None:
        self._publish("motion_resumed", reason=why)
        self._clear_since = None
        step = self._steps[self._index]
        self._phase = self._make_phase(step)

    def _auto_resume(self, t: float) -> None:
        p = self.params
        if self._stopped_at is not None and not self._notified and p.resume == "auto" and \
                t - self._stopped_at >= p.notify_after:
            self._notified = True
            self._publish("operator_notify", reason="obstacle stop lasting",
                          seconds=t - self._stopped_at)
        if p.resume != "auto":
            return
        if self.field_occupied:
            self._clear_since = None
            return
        if self._clear_since is None:
            self._clear_since = t
        if t - self._clear_since >= p.clear_time:
            self._resume(f"field clear for {p.clear_time:g} s")

    def _finish(self, outcome: str, reason: str) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        if outcome != "done":
            with contextlib.suppress(CommandRefused):
                self.drive.command(0.0, 0.0)
        dev = None
        if self._last_segment is not None:
            dev = self._last_segment.deviation(self._pose(), self._dock_heading)
        result = MoveResult(self._kind, self._target, outcome, reason, dev,
                            self.clock.now() - self._t_start, self._path, self._stops)
        self.state = MoveState.IDLE
        self._phase = None
        self._publish("move_done" if outcome == "done" else f"move_{outcome}",
                      **result.to_dict())
        assert self._done is not None
        self._done.set_result(result)

    # -- the protective field -------------------------------------------------
    def _on_scan(self, scan: Scan) -> None:
        """The protective field check of one scan (only while a move runs).

        Each finite beam is placed in the platform frame; a point inside the
        field that the map does not explain (farther than ``explained`` from
        anything mapped, at the estimated pose) is an intrusion, and an object
        shows on two. The loops are compiled (:func:`_field_points`).
        """
        if self.state is MoveState.IDLE:
            self.field_occupied = False
            self._occupied_by.clear()
            return
        sc_mount = self._mount_of(scan.scanner)
        trig = self._trig.get(scan.scanner)
        if trig is None or trig[0] is not scan.angles:
            trig = (scan.angles, np.cos(scan.angles), np.sin(scan.angles))
            self._trig[scan.scanner] = trig
        shape = self._field_shape()
        pose = self._pose()
        d = self.distance
        found, wx, wy = _field_points(
            np.ascontiguousarray(scan.ranges, dtype=np.float64), trig[1], trig[2],
            sc_mount.x, sc_mount.y, math.cos(sc_mount.phi), math.sin(sc_mount.phi),
            shape.radius, shape.ahead, shape.half_width, shape.direction,
            pose.x, pose.y, math.cos(pose.phi), math.sin(pose.phi),
            d.grid, d.x0, d.y0, d.res, self._explained)
        if found < 0:         # no echo at all: nothing to say
            return
        if found < 2:         # a single beam is noise, an object shows on two
            self._occupied_by.discard(scan.scanner)
            self._set_occupied(bool(self._occupied_by), None)
            return
        self._occupied_by.add(scan.scanner)
        self._set_occupied(True, (wx, wy))

    def _mount_of(self, name: str) -> Pose2D:
        for sc in self.localizer.scanners:
            if sc.name == name:
                return sc.mount
        return Pose2D()

    def _field_shape(self):  # noqa: ANN202 - FieldShape
        if self.state in (MoveState.TURNING, MoveState.DOCKING):
            return self.field.shape(0.0, turning=True)
        if self.state in (MoveState.WAITING_FOR_CLEARANCE, MoveState.WAITING_FOR_LOCALIZATION):
            step = self._steps[self._index] if self._index < len(self._steps) else None
            if step is None or step.kind == "turn":
                return self.field.shape(0.0, turning=True)
            return self.field.shape(-self.params.max_speed if step.reverse
                                    else self.params.max_speed)
        return self.field.shape(self._cmd.v)

    def _set_occupied(self, occupied: bool, where: tuple[float, float] | None) -> None:
        if occupied and where is not None:
            self.last_intrusion = (self.clock.now(), where[0], where[1])
        if occupied != self.field_occupied:
            self.field_occupied = occupied
            if not occupied and self.state is MoveState.WAITING_FOR_CLEARANCE:
                self._publish("field_clear")

    def _publish_obstacle_stop(self) -> None:
        where = self.last_intrusion
        self._publish("obstacle_stop", reason="object in the protective field",
                      x=where[1] if where else None, y=where[2] if where else None,
                      speed=self._cmd.v,
                      stopping_distance=self.field.stopping_distance(self._cmd.v),
                      resume=self.params.resume)

    def _publish(self, kind: str, /, **payload: object) -> None:
        if self.events is not None:
            self.events.publish(kind, payload)


@njit(cache=True)
def _field_points(ranges: np.ndarray, cos_a: np.ndarray, sin_a: np.ndarray, mx: float,
                  my: float, mc: float, ms: float, radius: float, ahead: float,
                  half_width: float, direction: int, x: float, y: float, pc: float, ps: float,
                  grid: np.ndarray, x0: float, y0: float, res: float, explained: float
                  ) -> tuple[int, float, float]:
    """Unexplained scan points in the protective field: ``(count, wx, wy)`` of the nearest.

    The arithmetic of the field's :meth:`FieldShape.contains` and
    :class:`MapDistance` per beam: the beam's point in the platform frame from
    the scanner's mount ``(mx, my)`` with ``(mc, ms)`` its heading's cosine and
    sine; inside the circle of ``radius`` or the box ahead (``direction``
    +1 forward, -1 behind, 0 none); at the pose ``(x, y)`` with ``(pc, ps)``
    in the world, unexplained if the map's distance grid there exceeds
    ``explained``. ``count`` is -1 when no beam has an echo; the point
    returned is the unexplained one nearest the platform's centre (the first
    of equals).
    """
    h, w = grid.shape
    finite = 0
    count = 0
    best = np.inf
    bx = by = 0.0
    r2 = radius * radius
    for i in range(ranges.shape[0]):
        r = ranges[i]
        if not math.isfinite(r):
            continue
        finite += 1
        sx = r * cos_a[i]
        sy = r * sin_a[i]
        px = mx + mc * sx - ms * sy
        py = my + ms * sx + mc * sy
        inside = px * px + py * py <= r2
        if not inside and direction != 0 and ahead > 0:
            along = px * direction
            inside = along >= 0 and along <= radius + ahead and abs(py) <= half_width
        if not inside:
            continue
        wx = x + pc * px - ps * py
        wy = y + ps * px + pc * py
        gi = min(max(int(np.rint((wy - y0) / res)), 0), h - 1)
        gj = min(max(int(np.rint((wx - x0) / res)), 0), w - 1)
        if not grid[gi, gj] > explained:
            continue
        count += 1
        dist = np.hypot(px, py)
        if dist < best:
            best = dist
            bx = wx
            by = wy
    if finite == 0:
        return -1, 0.0, 0.0
    return count, bx, by


def _warm_up(grid: np.ndarray) -> None:
    """Compile (or load from the cache) :func:`_field_points` for this grid's type."""
    one = np.ones(2)
    _field_points(one, one, one, 0.0, 0.0, 1.0, 0.0, 0.5, 0.5, 0.3, 1, 0.0, 0.0, 1.0, 0.0,
                  grid, 0.0, 0.0, 0.01, 0.08)


def footprint_clear(lab_map: LabMap, x: float, y: float, radius: float) -> bool:
    """Whether a footprint circle at ``(x, y)`` touches no mapped obstacle or wall."""
    disc = Point(x, y).buffer(radius)
    return lab_map.room.covers(disc) and not any(o.polygon.intersects(disc)
                                                 for o in lab_map.obstacles)
