"""The extended Kalman filter of the paper's section III.A.

State vector (the paper's, plus what the sensors make estimable)::

    x = (wR, wL, x', y', phi', x, y, phi, b_g, s_g, o_1 .. o_s, xf1, yf1, .., xfi, yfi)

wheel angular velocities, platform velocity (world frame) and yaw rate, pose,
then the gyro's bias ``b_g`` and scale error ``s_g`` and one range offset
``o_k`` per laser scanner (these errors are persistent, so they are
estimated, not treated as noise: a scale error of 500 ppm alone turns a
3-radian move into 1.5 mrad of heading), then the reflector positions, which
start from the map with their survey uncertainty and are refined as the
robot drives.

Process model over ``dt`` (continuous-time white-noise densities ``q``)::

    wR, wL, x', y', phi', b_g   random walks
    x   += x' dt,  y += y' dt,  phi += phi' dt
    s_g, o_k, xf_i, yf_i        constant

so the transition Jacobian ``F`` is the identity except
``d(x, y, phi)/d(x', y', phi') = dt I``, and ``F P F^T`` touches only three
rows and columns (:meth:`ReflectorEKF.predict`).

Measurements:

* odometry: ``z = (wR, wL)`` directly, together with the kinematic
  constraint of the differential drive as a pseudo-measurement
  ``0 = (x', y') - r (wR + wL) / 2 (cos phi, sin phi)`` and
  ``0 = phi' - r (wR - wL) / b``, whose noise is the slip and geometry
  mismatch (along-track proportional to speed, a small lateral floor);
* gyro: ``z = (1 + s_g) phi' + b_g``;
* reflector ``i`` seen by scanner ``k`` mounted at ``m = (mx, my, mphi)`` on
  the platform, at ``tau`` seconds from the update time::

      pose(tau) = (x + x' tau, y + y' tau, phi + phi' tau)
      s = pose(tau) (+) m                  (scanner position, world frame)
      range   = |f_i - s| + o_k
      bearing = atan2(f_i - s) - phi(tau) - mphi

  With ``d = f_i - s = (dx, dy)``, ``q = dx^2 + dy^2``,
  ``a = s - (x, y)(tau)`` (the mount lever arm in the world frame)::

      d range / d(x, y)   = -(dx, dy) / sqrt(q)
      d range / d phi     = (dx a_y - dy a_x) / sqrt(q)
      d range / d f_i     = (dx, dy) / sqrt(q),   d range / d o_k = 1
      d bearing / d(x, y) = (dy, -dx) / q
      d bearing / d phi   = -(dx a_x + dy a_y) / q - 1
      d bearing / d f_i   = (-dy, dx) / q

  and the velocity columns are the pose columns times ``tau``.

Measurements taken within a few milliseconds of each other are fused in
one batch (:meth:`ReflectorEKF.update_rows`); a reflector's expected value at
``tau`` is then taken to first order, ``h(tau) = h(0) + J_pose (x', y', phi')
tau``, which is exact to well under a micrometre over a sweep.

Updates use the Joseph form, written with rank-m terms so it costs no more
than the textbook form: with ``M = H P`` and ``S = H P H^T + R``,
``(I - K H) P (I - K H)^T + K R K^T = P - K M - M^T K^T + K S K^T``
``= P + K W + W^T K^T`` with ``W = S K^T / 2 - M``; it is symmetric by
construction and stays positive for any gain. Measurements with NaN or
infinite values are refused, and every variance is bounded. The inner
loops are compiled (:mod:`labbot_core.localization.kernels`); odometry and
gyro samples are fused by one compiled call each (predict, rows, update).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from labbot_core.geometry import Pose2D
from labbot_core.localization import kernels
from labbot_core.localization.settings import EkfParams

__all__ = [
    "BG",
    "OFF",
    "PHI",
    "SG",
    "VW",
    "VX",
    "VY",
    "WL",
    "WR",
    "ReflectorEKF",
    "Rows",
    "ScanMatch",
    "X",
    "Y",
]

WR, WL, VX, VY, VW, X, Y, PHI, BG, SG = range(10)
OFF = 10  # the first scanner's range offset
_OFF = OFF

#: variances are capped here (a LOST filter must not overflow)
_VAR_CAP = {X: 1e4, Y: 1e4, PHI: 40.0, VX: 100.0, VY: 100.0, VW: 100.0, WR: 1e4, WL: 1e4,
            BG: 1.0, SG: 1.0}


@dataclass(frozen=True, eq=False)
class Rows:
    """Rows of a batch update: dense Jacobian ``H`` (m x n), innovations, noise variances."""

    H: np.ndarray
    nu: np.ndarray
    r: np.ndarray

    @staticmethod
    def stack(parts: Sequence[Rows]) -> Rows:
        parts = [p for p in parts if len(p.nu)]
        if not parts:
            raise ValueError("no rows to stack")
        if len(parts) == 1:
            return parts[0]
        return Rows(np.concatenate([p.H for p in parts]), np.concatenate([p.nu for p in parts]),
                    np.concatenate([p.r for p in parts]))


@dataclass(frozen=True, eq=False)
class ScanMatch:
    """One scan's detections matched to landmarks, and the update rows they give."""

    rows: Rows
    detections: np.ndarray   # index of the detection of each match
    landmarks: np.ndarray    # landmark index of each match
    rejected: int            # detections that passed no gate
    ambiguous: int           # detections that passed several, or lost a landmark


class ReflectorEKF:
    """Pose, velocities, sensor biases and reflector positions of one platform."""

    def __init__(self, params: EkfParams, landmarks: np.ndarray, landmark_sigma: np.ndarray,
                 n_scanners: int, pose: Pose2D, pose_sigma: tuple[float, float, float],
                 t0: float = 0.0) -> None:
        self.p = params
        self.n_scanners = n_scanners
        self.n_landmarks = len(landmarks)
        self.lm0 = _OFF + n_scanners
        n = self.lm0 + 2 * self.n_landmarks
        self.n = n
        self.x = np.zeros(n)
        self.P = np.zeros((n, n))
        self.t = t0
        self.x[X], self.x[Y], self.x[PHI] = pose.x, pose.y, pose.phi
        self.x[self.lm0:] = np.asarray(landmarks, dtype=float).reshape(-1)
        d = np.zeros(n)
        d[WR] = d[WL] = 0.05 ** 2
        d[VX] = d[VY] = 0.005 ** 2
        d[VW] = 0.01 ** 2
        d[X], d[Y], d[PHI] = (s * s for s in pose_sigma)
        d[BG] = 0.005 ** 2
        d[SG] = params.gyro_scale_sigma ** 2
        d[_OFF:self.lm0] = params.range_offset_sigma ** 2
        d[self.lm0:] = np.repeat(np.asarray(landmark_sigma, dtype=float) ** 2, 2)
        self.P[np.diag_indices(n)] = d
        self._q = np.zeros(n)  # white-noise densities per unit time
        self._q[WR] = self._q[WL] = params.wheel_accel_noise ** 2
        self._q[VX] = self._q[VY] = params.velocity_noise ** 2
        self._q[VW] = params.turn_rate_noise ** 2
        self._q[BG] = params.gyro_bias_walk ** 2
        self._cap_idx = np.array(list(_VAR_CAP), dtype=np.int64)
        self._cap_val = np.array(list(_VAR_CAP.values()))
        self._odo_consts = np.array([params.wheel_radius, params.wheel_base,
                                     params.wheel_sigma, params.slip_rel, params.slip_floor])
        self._gyro_var = params.gyro_sigma * params.gyro_sigma
        self._all = np.arange(self.n_landmarks, dtype=np.int64)
        self.refused = 0  # measurements refused (NaN, not positive definite)
        kernels.warm_up()

    # -- views ------------------------------------------------------------
    @property
    def pose(self) -> Pose2D:
        return Pose2D(float(self.x[X]), float(self.x[Y]), float(self.x[PHI]))

    @property
    def pose_cov(self) -> np.ndarray:
        return self.P[X:PHI + 1, X:PHI + 1].copy()

    @property
    def velocity(self) -> tuple[float, float, float]:
        return float(self.x[VX]), float(self.x[VY]), float(self.x[VW])

    @property
    def landmarks(self) -> np.ndarray:
        return self.x[self.lm0:].reshape(-1, 2)

    def landmark_cols(self, i: int) -> tuple[int, int]:
        c = self.lm0 + 2 * i
        return c, c + 1

    def offset(self, scanner: int) -> float:
        return float(self.x[_OFF + scanner])

    def reset_pose(self, pose: Pose2D, sigma: tuple[float, float, float]) -> None:
        """Start again from ``pose`` (relocalization): pose and velocities forgotten."""
        cols = [WR, WL, VX, VY, VW, X, Y, PHI]
        self.P[cols, :] = 0.0
        self.P[:, cols] = 0.0
        self.x[[WR, WL, VX, VY, VW]] = 0.0
        self.x[X], self.x[Y], self.x[PHI] = pose.x, pose.y, pose.phi
        for c, v in zip(cols, (0.05 ** 2, 0.05 ** 2, 0.005 ** 2, 0.005 ** 2, 0.01 ** 2,
                               sigma[0] ** 2, sigma[1] ** 2, sigma[2] ** 2), strict=True):
            self.P[c, c] = v

    # -- predict and update -------------------------------------------------
    def predict(self, t: float) -> None:
        """Propagate the state to time ``t`` (no-op for times not after the filter's)."""
        dt = t - self.t
        if dt <= 0.0:
            return
        kernels.predict_inplace(self.x, self.P, self._q, dt, self._cap_idx, self._cap_val)
        self.t = t

    def update_rows(self, rows: Rows) -> float | None:
        """One batch update with every row of ``rows``; returns the NIS, or None if refused."""
        if len(rows.nu) == 0:
            return None
        nis = kernels.update_inplace(self.x, self.P, rows.H, rows.nu, rows.r, PHI)
        if nis < 0.0:
            self.refused += 1
            return None
        return nis

    # -- odometry and gyro ------------------------------------------------
    def odometry_rows(self, w_left: float, w_right: float) -> Rows:
        """Measured wheel speeds and the drive's kinematic constraint (5 rows).

        The constraint is written along and across the heading, where its
        noise is independent: ``c x' + s y' - r (wR + wL) / 2 = 0`` (slip,
        proportional to speed), ``-s x' + c y' = 0`` (no lateral slip, a small
        floor) and ``phi' - r (wR - wL) / b = 0``.
        """
        p, x = self.p, self.x
        r, b = p.wheel_radius, p.wheel_base
        wr, wl, phi, vx, vy = x[WR], x[WL], x[PHI], x[VX], x[VY]
        c, s = math.cos(phi), math.sin(phi)
        v = 0.5 * r * (wr + wl)
        omega = r * (wr - wl) / b
        H = np.zeros((5, self.n))
        H[0, WR] = 1.0
        H[1, WL] = 1.0
        H[2, VX], H[2, VY], H[2, PHI], H[2, WR], H[2, WL] = c, s, -s * vx + c * vy, -0.5 * r, \
            -0.5 * r
        H[3, VX], H[3, VY], H[3, PHI] = -s, c, -c * vx - s * vy
        H[4, VW], H[4, WR], H[4, WL] = 1.0, -r / b, r / b
        nu = np.array([w_right - wr, w_left - wl, -(c * vx + s * vy - v), -(-s * vx + c * vy),
                       -(x[VW] - omega)])
        # squares as products, like the compiled kernels (x ** 2 is pow, rounded differently)
        ws, fl = p.wheel_sigma, p.slip_floor
        sv, so, sb, fb = p.slip_rel * v, p.slip_rel * omega, p.slip_rel * v / b, 2 * fl / b
        var = np.array([ws * ws, ws * ws, sv * sv + fl * fl, fl * fl,
                        so * so + sb * sb + fb * fb])
        return Rows(H, nu, var)

    def gyro_rows(self, rates: Sequence[float]) -> Rows:
        """Yaw-rate samples, one row each: ``z = (1 + s_g) phi' + b_g``."""
        m = len(rates)
        H = np.zeros((m, self.n))
        x = self.x
        H[:, VW] = 1.0 + x[SG]
        H[:, BG] = 1.0
        H[:, SG] = x[VW]
        z = np.asarray(rates, dtype=float)
        nu = z - ((1.0 + x[SG]) * x[VW] + x[BG])
        return Rows(H, nu, np.full(m, self._gyro_var))

    def update_odometry(self, t: float, w_left: float, w_right: float) -> float | None:
        """Predict to ``t``, then fuse the wheel speeds: :meth:`odometry_rows` and
        :meth:`update_rows` in one compiled call (the same numbers); the NIS or None."""
        dt = t - self.t
        nis = kernels.fuse_odometry(self.x, self.P, self._q, dt, self._cap_idx, self._cap_val,
                                    w_left, w_right, self._odo_consts, PHI)
        if dt > 0.0:
            self.t = t
        if nis < 0.0:
            self.refused += 1
            return None
        return nis

    def update_gyro(self, t: float, rate: float) -> float | None:
        """Predict to ``t``, then fuse one yaw-rate sample (:meth:`gyro_rows`, compiled)."""
        dt = t - self.t
        nis = kernels.fuse_gyro(self.x, self.P, self._q, dt, self._cap_idx, self._cap_val,
                                rate, self._gyro_var, BG, SG, PHI)
        if dt > 0.0:
            self.t = t
        if nis < 0.0:
            self.refused += 1
            return None
        return nis

    # -- reflectors -------------------------------------------------------
    def scan_rows(self, scanner: int, mount: Pose2D, detections: np.ndarray,
                  landmarks: np.ndarray | None = None, fov: float = math.pi / 2 + 0.2,
                  within: float = math.inf) -> ScanMatch:
        """Associate one scan's detections and build their update rows.

        ``detections`` has one row per detected reflector: range (to its
        centre), bearing (scanner frame), tau (beam time minus the filter's
        time), sigma_range, sigma_bearing. ``landmarks`` limits the candidates
        (default: all), and so does ``within``: only landmarks at most that far
        from the platform's estimated position. See
        :func:`labbot_core.localization.kernels.scan_rows` for the gating rule.
        """
        near = (self._all if landmarks is None
                else np.ascontiguousarray(landmarks, dtype=np.int64))
        H, nu, r, det_idx, lm_idx, rejected, ambiguous = kernels.scan_rows(
            self.x, self.P, self.lm0, _OFF + scanner, near,
            np.array([mount.x, mount.y, mount.phi]), np.ascontiguousarray(detections,
                                                                          dtype=float),
            self.p.gate, fov, float(within))
        return ScanMatch(Rows(H, nu, r), det_idx, lm_idx, int(rejected), int(ambiguous))
