"""The arm seam: a 6-DOF cartesian arm (the paper's Mitsubishi PA-10) and its pose type.

Poses are homogeneous transforms (:class:`Transform`, the paper's *trsf*):
the tool frame in the arm's base frame, metres and radians. A motion is a
:class:`~labbot_core.timing.Future` that ends when the arm stands still at
its target (or where a guard stopped it); cancelling the future stops the arm
where it is. The arm starts braked: ``arm start`` releases the brakes
(:meth:`Arm.start`), ``arm stop`` applies them (:meth:`Arm.stop`), and every
motion is refused while braked.

The base class does the generic work (brake state, speed limits, the reach
check, records); an implementation provides ``_move``, ``_movej``, ``_circle``,
``_set_brakes`` and ``reach_problem``. Speeds are given as a factor of the
nominal speed (the interpreter's speed stack, ``pushspeed``/``popspeed``).
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from labbot_core.boundedlog import BoundedLog
from labbot_core.config.schema import Key, register
from labbot_core.errors import ConfigError, LabBotError
from labbot_core.events import EventBus
from labbot_core.hw.base import Seam
from labbot_core.timing import Clock, Future

__all__ = [
    "ARM",
    "Arm",
    "ArmBraked",
    "ArmError",
    "ArmSettings",
    "ArmState",
    "MoveEnd",
    "OutOfReach",
    "Transform",
]

ARM = register("arm", "The manipulator arm (a Mitsubishi PA-10 on the platform).", [
    Key("impl", "sim", "Implementation.", choices=("sim",), seam=True),
    Key("speed", 0.10, "Nominal cartesian tool speed at speed factor 1 (pushspeed scales it).",
        unit="m/s", min=0.001, max=1.0),
    Key("rot_speed", 30.0, "Nominal tool rotation rate at speed factor 1.", unit="deg/s",
        min=0.1, max=180.0),
    Key("max_speed", 0.25, "Tool speed never exceeded, whatever the speed stack asks.",
        unit="m/s", min=0.001, max=1.5),
    Key("approach_distance", 0.10, "'arm approach' stops this far before its target, "
        "backed off along the tool's z axis.", unit="m", min=0.0, max=0.5),
    Key("park", [0.20, 0.0, 0.60, 180.0, 0.0, 0.0], "Park pose of the tool: x, y, z in metres, "
        "then rx, ry, rz in degrees (rotation Rz*Ry*Rx).", kind="floats"),
    Key("tool", [0.0, 0.0, 0.20, 0.0, 0.0, 180.0], "Tool offset: the gripper's fingertip "
        "centre in the flange frame, x, y, z in metres, then rx, ry, rz in degrees (rotation "
        "Rz*Ry*Rx). Default: wrist force/torque sensor plus parallel gripper, about 0.2 m "
        "along the flange axis (LAAS's PA-10 tool is 0.199 m), mounted turned half a turn "
        "about it, so that a tool pointing down in front of the arm (rx 180, as the "
        "scripts teach it) has W2 near the middle of its range.", kind="floats"),
    Key("joint_speed", 0.15, "Fraction of each joint's maximum speed a joint-space motion "
        "(movej, approach, retreat) uses at speed factor 1 (pushspeed scales it, never "
        "beyond the maximum).", min=0.01, max=1.0),
])


class ArmError(LabBotError):
    """The arm refuses or cannot finish a motion."""


class ArmBraked(ArmError):
    """A motion was asked for while the brakes are on."""


class OutOfReach(ArmError):
    """A target pose the arm cannot reach."""


# -- the pose type --------------------------------------------------------------

def _rot(rx: float, ry: float, rz: float) -> np.ndarray:
    """Rz(rz) @ Ry(ry) @ Rx(rx) (radians)."""
    cx, sx = math.cos(rx), math.sin(rx)
    cy, sy = math.cos(ry), math.sin(ry)
    cz, sz = math.cos(rz), math.sin(rz)
    return np.array([
        [cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
        [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
        [-sy, cy * sx, cy * cx],
    ])


class Transform:
    """A homogeneous transform (4 x 4, rigid): the paper's *trsf*.

    ``a @ b`` (or ``a * b``) is the product, :meth:`inverse` the inverse, so a
    position equation ``A * B^-1 * C`` is ``A @ B.inverse() @ C``. Immutable.
    Coordinates are ``(x, y, z, rx, ry, rz)``: metres, and radians of the
    rotation ``Rz(rz) Ry(ry) Rx(rx)``.
    """

    __slots__ = ("m",)

    def __init__(self, m: np.ndarray | Sequence[Sequence[float]]) -> None:
        a = np.array(m, dtype=float).reshape(4, 4)
        a.setflags(write=False)
        self.m = a

    @classmethod
    def identity(cls) -> Transform:
        return cls(np.eye(4))

    @classmethod
    def from_coords(cls, x: float = 0.0, y: float = 0.0, z: float = 0.0,
                    rx: float = 0.0, ry: float = 0.0, rz: float = 0.0) -> Transform:
        m = np.eye(4)
        m[:3, :3] = _rot(rx, ry, rz)
        m[:3, 3] = (x, y, z)
        return cls(m)

    @classmethod
    def from_parts(cls, rotation: np.ndarray, position: Sequence[float]) -> Transform:
        m = np.eye(4)
        m[:3, :3] = rotation
        m[:3, 3] = position
        return cls(m)

    @property
    def position(self) -> np.ndarray:
        return self.m[:3, 3]

    @property
    def rotation(self) -> np.ndarray:
        return self.m[:3, :3]

    def __matmul__(self, other: Transform) -> Transform:
        return Transform(self.m @ other.m)

    __mul__ = __matmul__

    def inverse(self) -> Transform:
        r = self.rotation.T
        m = np.eye(4)
        m[:3, :3] = r
        m[:3, 3] = -r @ self.position
        return Transform(m)

    def trans(self) -> float:
        """Length of the translation (the script's ``TRANS``), metres."""
        return float(np.linalg.norm(self.position))

    def rot(self) -> float:
        """Angle of the rotation (the script's ``ROT``), radians in [0, pi]."""
        r = self.rotation
        c = (float(np.trace(r)) - 1.0) / 2.0
        s = 0.5 * math.hypot(r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1])
        return math.atan2(s, c)

    def coords(self) -> tuple[float, float, float, float, float, float]:
        """``(x, y, z, rx, ry, rz)``, the inverse of :meth:`from_coords`."""
        r = self.rotation
        ry = math.asin(max(-1.0, min(1.0, -r[2, 0])))
        if abs(r[2, 0]) < 1.0 - 1e-12:
            rx = math.atan2(r[2, 1], r[2, 2])
            rz = math.atan2(r[1, 0], r[0, 0])
        else:  # gimbal lock: put it all in rz
            rx = 0.0
            rz = math.atan2(-r[0, 1], r[1, 1])
        x, y, z = (float(v) for v in self.position)
        return (x, y, z, rx, ry, rz)

    def interpolate(self, other: Transform, s: float) -> Transform:
        """The pose a fraction ``s`` of the way to ``other`` (straight line, slerp)."""
        return self.path_to(other)(s)

    def path_to(self, other: Transform) -> Callable[[float], Transform]:
        """``s -> interpolate(other, s)``, set up once for the many poses of a motion."""
        rots = Rotation.from_matrix(np.stack([self.rotation, other.rotation]))
        slerp = Slerp([0.0, 1.0], rots)
        p0, dp = self.position, other.position - self.position

        def at(s: float) -> Transform:
            if s <= 0.0:
                return self
            if s >= 1.0:
                return other
            return Transform.from_parts(slerp([s]).as_matrix()[0], p0 + s * dp)

        return at

    def close_to(self, other: Transform, tol: float = 1e-9, rot_tol: float = 1e-9) -> bool:
        d = self.inverse() @ other
        return d.trans() <= tol and d.rot() <= rot_tol

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Transform) and bool(np.array_equal(self.m, other.m))

    def __hash__(self) -> int:
        return hash(self.m.tobytes())

    def __repr__(self) -> str:
        x, y, z, rx, ry, rz = self.coords()
        return (f"Transform({x * 1000:.3f} mm, {y * 1000:.3f} mm, {z * 1000:.3f} mm, "
                f"{math.degrees(rx):.3f} deg, {math.degrees(ry):.3f} deg, "
                f"{math.degrees(rz):.3f} deg)")

    def describe(self) -> str:
        """Short text for messages: position in mm, rotation angle in degrees."""
        x, y, z = (v * 1000 for v in self.position)
        return f"({x:.1f}, {y:.1f}, {z:.1f}) mm, rotated {math.degrees(self.rot()):.2f} deg"


# -- the seam --------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class ArmState:
    """What the arm delivers while it moves: the tool pose at clock time ``t``."""

    t: float
    pose: Transform
    moving: bool


@dataclass(frozen=True, slots=True)
class MoveEnd:
    """How a motion ended: ``"reached"`` its target, or stopped by a ``"guard"``."""

    reason: str
    pose: Transform
    detail: str = ""


@dataclass(frozen=True)
class ArmSettings:
    """The ``[arm]`` section in program units."""

    speed: float = 0.10
    rot_speed: float = math.radians(30.0)
    max_speed: float = 0.25
    approach_distance: float = 0.10
    park: Transform = field(default_factory=lambda: Transform.from_coords(
        0.20, 0.0, 0.60, math.pi, 0.0, 0.0))
    #: flange to tool point (the gripper's fingertip centre)
    tool: Transform = field(default_factory=lambda: Transform.from_coords(
        0.0, 0.0, 0.20, 0.0, 0.0, math.pi))
    #: fraction of the maximum joint speeds used by joint motions at speed factor 1
    joint_speed: float = 0.15

    @classmethod
    def from_section(cls, sec: object) -> ArmSettings:
        park = _coords_key(sec, "park")
        tool = _coords_key(sec, "tool")
        return cls(sec["speed"], sec["rot_speed"], sec["max_speed"],  # type: ignore[index]
                   sec["approach_distance"], park, tool, sec["joint_speed"])  # type: ignore[index]


def _coords_key(sec: object, name: str) -> Transform:
    p = list(sec[name])  # type: ignore[index]
    if len(p) != 6:
        raise ConfigError(f"arm.{name}: expected six numbers (x, y, z, rx, ry, rz), "
                          f"got {len(p)}")
    return Transform.from_coords(p[0], p[1], p[2], *(math.radians(v) for v in p[3:]))


#: a guard is asked after every control cycle of a guarded motion; a text stops it
Guard = Callable[[Transform], str | None]


class Arm(Seam[ArmState]):
    """Base of every arm implementation."""

    kind = "arm"

    def __init__(self, name: str, clock: Clock, settings: ArmSettings | None = None,
                 events: EventBus | None = None) -> None:
        super().__init__(name, clock, events)
        self.settings = settings or ArmSettings()
        self.braked = True
        self._pose = self.settings.park
        self.moving = False
        #: every motion asked for: (clock time, command, target pose, speed factor)
        self.record: BoundedLog[tuple[float, str, Transform, float]] = BoundedLog(10_000)

    # -- state -------------------------------------------------------------
    def pose(self) -> Transform:
        """The tool pose now."""
        return self._pose

    @property
    def park_pose(self) -> Transform:
        return self.settings.park

    def tool_speed(self, factor: float) -> tuple[float, float]:
        """Cartesian speed (m/s) and rotation rate (rad/s) for a speed factor."""
        if not (factor > 0.0 and math.isfinite(factor)):
            raise ArmError(f"speed factor {factor} is not a positive number")
        v = min(self.settings.speed * factor, self.settings.max_speed)
        w = self.settings.rot_speed * v / self.settings.speed
        return v, w

    def _ready(self, what: str, target: Transform | None) -> None:
        if self.braked:
            raise ArmBraked(f"{what}: the arm is braked ('arm start' releases the brakes)")
        if self.moving:
            raise ArmError(f"{what}: the arm is still moving")
        if target is not None:
            problem = self.reach_problem(target)
            if problem is not None:
                raise OutOfReach(f"{what}: {problem}")

    # -- commands ----------------------------------------------------------
    def start(self) -> Future[None]:
        """Release the brakes (the script's ``arm start``)."""
        self.record.append((self.clock.now(), "start", self._pose, 0.0))
        return self._set_brakes(False)

    def stop(self) -> Future[None]:
        """Apply the brakes (the script's ``arm stop``); refused while moving."""
        if self.moving:
            raise ArmError("arm stop: the arm is still moving")
        self.record.append((self.clock.now(), "stop", self._pose, 0.0))
        return self._set_brakes(True)

    def move(self, target: Transform, speed: float = 1.0,
             guard: Guard | None = None) -> Future[MoveEnd]:
        """Straight-line cartesian motion to ``target``; ``guard`` may stop it early."""
        self._ready("move", target)
        self.record.append((self.clock.now(), "move", target, speed))
        return self._move(target, speed, guard)

    def movej(self, target: Transform, speed: float = 1.0) -> Future[MoveEnd]:
        """Joint-interpolated motion to ``target``."""
        self._ready("movej", target)
        self.record.append((self.clock.now(), "movej", target, speed))
        return self._movej(target, speed)

    def circle(self, centre: Transform, sweep: Transform, speed: float = 1.0) -> Future[MoveEnd]:
        """Circular motion: the tool turns about ``centre``'s frame by ``sweep``.

        The path is ``centre @ S(s) @ centre^-1 @ start`` for ``S`` going from
        the identity to ``sweep``: a rotation about an axis through the centre
        (its translation, along the axis, makes a helix).
        """
        start = self._pose
        end = centre @ sweep @ centre.inverse() @ start
        self._ready("circle", end)
        self.record.append((self.clock.now(), "circle", end, speed))
        return self._circle(centre, sweep, speed)

    def halt(self) -> None:
        """Stop any motion at once, where the arm is (an abort or a runtime error)."""
        self._halt()

    # -- for implementations ------------------------------------------------
    @abstractmethod
    def reach_problem(self, target: Transform) -> str | None:
        """Why ``target`` cannot be reached, or None if it can."""

    @abstractmethod
    def _set_brakes(self, on: bool) -> Future[None]: ...

    @abstractmethod
    def _move(self, target: Transform, speed: float, guard: Guard | None) -> Future[MoveEnd]: ...

    @abstractmethod
    def _movej(self, target: Transform, speed: float) -> Future[MoveEnd]: ...

    @abstractmethod
    def _circle(self, centre: Transform, sweep: Transform, speed: float) -> Future[MoveEnd]: ...

    @abstractmethod
    def _halt(self) -> None: ...
