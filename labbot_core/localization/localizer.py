"""Localization at run time: sensors in, pose and status out.

The :class:`Localizer` listens to the drive (wheel speeds), the gyro and the
laser scanners, and fuses every measurement in time order ``lag`` seconds
after it was taken (a laser telegram arrives a sweep and a transmission
after its first beam). It reports the pose now (predicted ahead from the
filter's time: the paper's "future" estimate) and at a past time (from a
history of estimates, for a camera frame: the "past" estimate), and a status:

* ``OK``: consistent and well supported;
* ``DEGRADED``: a laser silent for more than a few scan periods, or too few
  reflectors matched for too long; the pose is still consistent but weak;
* ``LOST``: the innovations are inconsistent (most detections fail the gate,
  e.g. the robot was carried away) or the position uncertainty exploded. A
  lost filter stops fusing reflectors and stays LOST until
  :meth:`Localizer.relocalize` finds the pose again: never a silently wrong
  pose. Motion stops on anything but OK.
"""

from __future__ import annotations

import enum
import heapq
import itertools
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from labbot_core.config import Config
from labbot_core.errors import LabBotError
from labbot_core.events import EventBus
from labbot_core.geometry import Pose2D, wrap_angle
from labbot_core.hw.drive import WheelSpeeds
from labbot_core.hw.gyro import GyroReading
from labbot_core.hw.laser import LaserScanner, Scan
from labbot_core.localization import kernels
from labbot_core.localization.detect import detect_array
from labbot_core.localization.detect import warm_up as warm_up_detection
from labbot_core.localization.ekf import ReflectorEKF, Rows
from labbot_core.localization.relocalize import match_constellation
from labbot_core.localization.settings import EkfParams
from labbot_core.planning.labmap import LabMap
from labbot_core.timing import Clock, TimerHandle

__all__ = ["LocalizationStatus", "Localizer", "LocalizerSettings", "PoseEstimate",
           "RelocalizationError"]


class RelocalizationError(LabBotError):
    """The reflectors in view do not give one clear pose."""


class LocalizationStatus(enum.Enum):
    OK = "ok"
    DEGRADED = "degraded"
    LOST = "lost"


@dataclass(frozen=True)
class PoseEstimate:
    t: float
    pose: Pose2D
    cov: np.ndarray          # 3 x 3 covariance of (x, y, phi)
    status: LocalizationStatus

    @property
    def sigma(self) -> tuple[float, float, float]:
        d = np.sqrt(np.maximum(np.diag(self.cov), 0.0))
        return float(d[0]), float(d[1]), float(d[2])


@dataclass(frozen=True)
class LocalizerSettings:
    lag: float
    min_reflectors: int
    degraded_after: float
    silent_scans: float
    lost_window: int
    lost_fraction: float
    lost_sigma: float
    start_sigma: float
    start_heading_sigma: float
    odometry_delay: float = 0.005
    fuse_period: float = 0.01
    pose_rate: float = 20.0
    history: float = 10.0

    @classmethod
    def from_config(cls, cfg: Config) -> LocalizerSettings:
        s = cfg.section("localization")
        # a CiA 402 drive's velocity is the mean over the SYNC cycle before the
        # SYNC that samples it: it describes the middle of that cycle
        return cls(s.lag, s.min_reflectors, s.degraded_after, s.silent_scans, s.lost_window,
                   s.lost_fraction, s.lost_sigma, s.start_sigma, s.start_heading_sigma,
                   0.5 * cfg["drive.cycle"])


class _History:
    """Ring buffer of (t, x, y, phi, vx, vy, vw, cov 3x3) filter estimates."""

    def __init__(self, size: int) -> None:
        self.t = np.full(size, -np.inf)
        self.state = np.zeros((size, 6))
        self.cov = np.zeros((size, 3, 3))
        self.size = size
        self.head = 0
        self.count = 0

    def add(self, t: float, f: ReflectorEKF) -> None:
        k = self.head
        kernels.history_add(self.t, self.state, self.cov, k, t, f.x, f.P)
        self.head = (k + 1) % self.size
        if self.count < self.size:
            self.count += 1

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        if self.count == 0:
            return None
        order = (np.arange(self.count) + self.head - self.count) % self.size
        ts = self.t[order]
        if t < ts[0]:
            return None
        k = int(np.searchsorted(ts, t, side="right")) - 1
        i = order[k]
        st = self.state[i].copy()
        dt = t - ts[k]
        st[:3] += st[3:] * dt  # constant velocity between estimates
        return st, self.cov[i]


class Localizer:
    """Fuses odometry, gyro and reflector scans into a pose with a status."""

    def __init__(self, clock: Clock, lab_map: LabMap, params: EkfParams,
                 settings: LocalizerSettings, scanners: Sequence[LaserScanner],
                 start: Pose2D, events: EventBus | None = None) -> None:
        self.clock = clock
        self.map = lab_map
        self.params = params
        self.settings = settings
        self.events = events
        self.scanners = list(scanners)
        self._scanner_index = {s.name: k for k, s in enumerate(self.scanners)}
        landmarks = np.array([(r.x, r.y) for r in lab_map.reflectors]).reshape(-1, 2)
        sig = np.array([r.sigma for r in lab_map.reflectors])
        self.ekf = ReflectorEKF(params, landmarks, sig, len(self.scanners), start,
                                (settings.start_sigma, settings.start_sigma,
                                 settings.start_heading_sigma), clock.now())
        warm_up_detection()  # compiled before the clock runs, not on the first scan
        self._queue: list[tuple[float, int, str, object]] = []
        self._seq = itertools.count()
        self._history = _History(max(64, int(settings.history * 500)))
        self._history.add(self.ekf.t, self.ekf)
        self.status = LocalizationStatus.OK
        self.status_reason = "started at the given pose"
        self._recent: deque[bool] = deque(maxlen=settings.lost_window)  # True = rejected
        self._last_match: dict[int, float] = {}
        self._too_few_since: float | None = None
        self._timer: TimerHandle | None = None
        self._pose_timer: TimerHandle | None = None
        self._fuse_timer: TimerHandle | None = None
        #: per scanner, the latest scan's detections: one row each, the columns of
        #: :data:`labbot_core.localization.detect.COLUMNS` (``detections_of`` makes objects)
        self.latest_detections: dict[str, np.ndarray] = {}
        self.latest_scans: dict[str, Scan] = {}
        #: counters: "odometry", "gyro", "scans", "reflector_matches", "rejected", ...
        self.counts: dict[str, int] = dict.fromkeys(
            ("odometry", "gyro", "scans", "matched", "rejected", "ambiguous", "late"), 0)
        self.nis_sum = 0.0
        self.nis_dof = 0
        self.in_use: list[str] = []  # names of reflectors matched in the latest scans

    # -- wiring -------------------------------------------------------------
    def start(self) -> None:
        self._timer = self.clock.call_every(0.1, self._check_status)
        self._fuse_timer = self.clock.call_every(
            self.settings.fuse_period, lambda: self.process(self.clock.now() - self.settings.lag))
        if self.events is not None and self.settings.pose_rate > 0:
            self._pose_timer = self.clock.call_every(1.0 / self.settings.pose_rate,
                                                     self._publish_pose)

    def stop(self) -> None:
        for h in (self._timer, self._pose_timer, self._fuse_timer):
            if h is not None:
                h.cancel()

    def on_wheels(self, w: WheelSpeeds) -> None:
        self._push(w.t - self.settings.odometry_delay, "odometry", w)

    def on_gyro(self, g: GyroReading) -> None:
        self._push(g.t, "gyro", g)

    def on_scan(self, scan: Scan) -> None:
        self.latest_scans[scan.scanner] = scan
        dets = detect_array(scan, self.params.reflector_diameter, self.params.range_sigma,
                            self.params.bearing_floor)
        self.latest_detections[scan.scanner] = dets
        k = len(dets)
        t = float(dets[:, 2].sum()) / k if k else scan.t + 0.5 * len(scan) * scan.dt
        self._push(t, "scan", (scan.scanner, dets))

    def _push(self, t: float, kind: str, item: object) -> None:
        if not math.isfinite(t):
            return
        heapq.heappush(self._queue, (t, next(self._seq), kind, item))

    # -- fusion -------------------------------------------------------------
    def process(self, until: float) -> None:
        """Fuse every queued measurement taken up to ``until``, in time order.

        Each measurement is fused at its own time. (Batching several into one
        update at a common time was tried: the gyro's and the wheels' samples
        are then a few milliseconds off, which while the turn rate changes
        moves the yaw rate by more than the gyro's noise, and the filter grows
        overconfident in a wrong heading.)
        """
        q = self._queue
        f = self.ekf
        counts = self.counts
        pop = heapq.heappop
        history = self._history
        while q and q[0][0] <= until:
            t, _, kind, item = pop(q)
            if t < f.t:
                counts["late"] += 1
                t = f.t
            # odometry and gyro: predict, rows and update in one compiled call each
            if kind == "odometry":
                w: WheelSpeeds = item  # type: ignore[assignment]
                nis = f.update_odometry(t, w.left, w.right)
                dof = 5
                counts["odometry"] += 1
            elif kind == "gyro":
                g: GyroReading = item  # type: ignore[assignment]
                nis = f.update_gyro(t, g.rate)
                dof = 1
                counts["gyro"] += 1
            else:
                f.predict(t)
                name, dets = item  # type: ignore[misc]
                rows = self._scan_rows(name, dets, t)
                nis = None if rows is None else f.update_rows(rows)
                dof = 0 if rows is None else len(rows.nu)
            if nis is not None:
                self.nis_sum += nis
                self.nis_dof += dof
            history.add(f.t, f)

    def _scan_rows(self, name: str, dets: np.ndarray, t: float) -> Rows | None:
        """Associate one scan's detections (rows of ``detect_array``) and return their rows."""
        self.counts["scans"] += 1
        if not len(dets):
            return None
        k = self._scanner_index[name]
        f = self.ekf
        det = dets[:, :5].copy()
        det[:, 2] -= t  # beam time relative to the update's
        # candidates: the landmarks within the scanners' reach of the estimated position
        match = f.scan_rows(k, self.scanners[k].mount, det, within=self.params.max_range + 1.0)
        self.counts["rejected"] += match.rejected
        self.counts["ambiguous"] += match.ambiguous
        self._recent.extend([True] * match.rejected)
        self._recent.extend([False] * len(match.landmarks))
        if self.status is LocalizationStatus.LOST or len(match.landmarks) == 0:
            return None
        self.counts["matched"] += len(match.landmarks)
        idx = match.landmarks.tolist()
        self.in_use = [self.map.reflectors[i].name for i in idx]
        now = self.clock.now()
        for i in idx:
            self._last_match[i] = now
        return match.rows

    # -- estimates ----------------------------------------------------------
    def estimate(self, t: float | None = None) -> PoseEstimate:
        """The pose at clock time ``t`` (default now): past from history, ahead by prediction."""
        now = self.clock.now() if t is None else t
        f = self.ekf
        if now >= f.t:
            dt = now - f.t
            vx, vy, vw = f.velocity
            pose = Pose2D(f.x[5] + vx * dt, f.x[6] + vy * dt, wrap_angle(f.x[7] + vw * dt))
            cov = f.pose_cov
            if dt > 0:
                cov[0, 0] += f.P[2, 2] * dt * dt
                cov[1, 1] += f.P[3, 3] * dt * dt
                cov[2, 2] += f.P[4, 4] * dt * dt
            return PoseEstimate(now, pose, cov, self.status)
        got = self._history.at(now)
        if got is None:
            raise LabBotError(f"no pose estimate as old as t={now:.3f} s "
                              f"(history holds {self.settings.history:g} s)")
        st, cov = got
        return PoseEstimate(now, Pose2D(float(st[0]), float(st[1]), wrap_angle(float(st[2]))),
                            cov.copy(), self.status)

    @property
    def pose(self) -> Pose2D:
        """The pose now: ``estimate().pose`` without the covariance (motion asks 100 times
        a second and on every scan)."""
        now = self.clock.now()
        f = self.ekf
        if now < f.t:
            return self.estimate(now).pose
        dt = now - f.t
        x = f.x
        return Pose2D(x[5] + float(x[2]) * dt, x[6] + float(x[3]) * dt,
                      wrap_angle(x[7] + float(x[4]) * dt))

    @property
    def nees_ready(self) -> bool:
        return self.nis_dof > 0

    # -- status -------------------------------------------------------------
    def _set_status(self, status: LocalizationStatus, reason: str) -> None:
        if status is self.status and reason == self.status_reason:
            return
        changed = status is not self.status
        self.status, self.status_reason = status, reason
        if changed and self.events is not None:
            self.events.publish("localization_status", status=status.value, reason=reason)

    def _check_status(self) -> None:
        now = self.clock.now()
        s = self.settings
        if self.status is LocalizationStatus.LOST:
            return
        sigma = math.sqrt(max(self.ekf.P[5, 5], self.ekf.P[6, 6]))
        if sigma > s.lost_sigma:
            self._set_status(LocalizationStatus.LOST,
                             f"position uncertainty {sigma:.3f} m above {s.lost_sigma:g} m")
            return
        if len(self._recent) >= max(5, s.lost_window // 2):
            frac = sum(self._recent) / len(self._recent)
            if frac > s.lost_fraction:
                self._set_status(LocalizationStatus.LOST,
                                 f"{frac:.0%} of recent reflector detections inconsistent "
                                 "with the estimated pose")
                return
        for sc in self.scanners:
            if sc.silent(s.silent_scans):
                self._set_status(LocalizationStatus.DEGRADED, f"laser {sc.name} silent")
                return
        recent = sum(1 for t in self._last_match.values() if now - t <= s.degraded_after)
        if recent < s.min_reflectors:
            if self._too_few_since is None:
                self._too_few_since = now
            if now - self._too_few_since >= s.degraded_after:
                self._set_status(LocalizationStatus.DEGRADED,
                                 f"only {recent} reflectors seen in {s.degraded_after:g} s")
                return
        else:
            self._too_few_since = None
        self._set_status(LocalizationStatus.OK, "consistent")

    def _publish_pose(self) -> None:
        if self.events is None:
            return
        e = self.estimate()
        sx, sy, sp = e.sigma
        self.events.publish("pose", x=e.pose.x, y=e.pose.y, phi=e.pose.phi, sx=sx, sy=sy,
                            sphi=sp, status=e.status.value, reflectors=list(self.in_use))

    # -- relocalization -------------------------------------------------------
    def relocalize(self, tol: float = 0.06) -> Pose2D:
        """Find the pose from the reflectors in the latest scans and restart from it.

        The platform should stand still. Raises :class:`RelocalizationError`
        when the constellation gives no single clear pose.
        """
        pts = []
        for name, dets in self.latest_detections.items():
            mount = self.scanners[self._scanner_index[name]].mount
            for rng, bearing in dets[:, :2].tolist():
                pts.append(mount.apply(rng * math.cos(bearing), rng * math.sin(bearing)))
        landmarks = self.ekf.landmarks
        found = match_constellation(np.array(pts), landmarks, tol=tol)
        if found is None:
            raise RelocalizationError(
                f"relocalization failed: {len(pts)} reflectors in view give no single pose")
        sig = max(found.rms, 0.01)
        self.ekf.reset_pose(found.pose, (sig, sig, sig / 2))
        self._recent.clear()
        self._too_few_since = None
        self._queue = [q for q in self._queue if q[2] != "scan"]
        heapq.heapify(self._queue)
        self._set_status(LocalizationStatus.OK, f"relocalized on {len(found.inliers)} "
                                                "reflectors")
        return found.pose
