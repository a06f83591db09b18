"""Compiled inner loops of the EKF (numba).

The filter runs a hundred batch updates and a hundred and fifty scans per
second, on matrices of some forty states: in plain numpy the cost is the
overhead of hundreds of tiny array operations, not arithmetic. These kernels
do the same arithmetic in compiled loops; :mod:`labbot_core.localization.ekf`
documents the mathematics and calls them. They are compiled once and cached
on disk (``cache=True``).

State layout (see ``ekf.py``): ``WR, WL, VX, VY, VW, X, Y, PHI, BG, SG = 0..9``,
then one range offset per scanner, then the landmarks' ``(x, y)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["fuse_gyro", "fuse_odometry", "history_add", "predict_inplace", "scan_rows",
           "update_inplace"]

_VX, _VY, _VW, _X, _Y, _PHI = 2, 3, 4, 5, 6, 7
_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


@njit(cache=True)
def predict_inplace(x: np.ndarray, P: np.ndarray, q: np.ndarray, dt: float,
                    cap_idx: np.ndarray, cap_val: np.ndarray) -> None:
    """``x += f(x) dt``, ``P = F P F^T + Q dt`` with ``F = I + dt (pose <- velocity)``.

    The result is exactly symmetric; variances above their caps are scaled
    down with their row and column (which keeps ``P`` positive).
    """
    n = x.shape[0]
    x[_X] += x[_VX] * dt
    x[_Y] += x[_VY] * dt
    x[_PHI] = _wrap(x[_PHI] + x[_VW] * dt)
    for k in range(3):
        i, v = _X + k, _VX + k
        for j in range(n):
            P[i, j] += dt * P[v, j]
    for k in range(3):
        i, v = _X + k, _VX + k
        for j in range(n):
            P[j, i] += dt * P[j, v]
    for k in range(3):
        i = _X + k
        for j in range(n):
            s = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = s
            P[j, i] = s
    for i in range(n):
        P[i, i] += q[i] * dt
    for c in range(cap_idx.shape[0]):
        i = cap_idx[c]
        v = P[i, i]
        if v > cap_val[c]:
            s = math.sqrt(cap_val[c] / v)
            for j in range(n):
                P[i, j] *= s
            for j in range(n):
                P[j, i] *= s


@njit(cache=True)
def update_inplace(x: np.ndarray, P: np.ndarray, H: np.ndarray, nu: np.ndarray,
                   r: np.ndarray, phi_col: int) -> float:
    """One batch update (Joseph form, exactly symmetric); returns the NIS, -1 if refused.

    ``H`` is dense but mostly zeros: ``H P`` and ``H P H^T`` are accumulated
    over its nonzero entries only. ``P`` must be symmetric (it stays so).
    """
    m = nu.shape[0]
    n = x.shape[0]
    total = 0.0
    for i in range(m):
        total += nu[i] + r[i]
        for j in range(n):
            total += H[i, j]
    if not math.isfinite(total):
        return -1.0
    # the nonzeros of each row of H
    nz_col = np.empty((m, n), dtype=np.int64)
    nz_val = np.empty((m, n))
    nz = np.zeros(m, dtype=np.int64)
    for i in range(m):
        c = 0
        for j in range(n):
            h = H[i, j]
            if h != 0.0:
                nz_col[i, c] = j
                nz_val[i, c] = h
                c += 1
        nz[i] = c
    # M = H P (m x n), row by row over the nonzeros of H (P is symmetric: M = (P H^T)^T)
    M = np.zeros((m, n))
    for i in range(m):
        for e in range(nz[i]):
            j = nz_col[i, e]
            h = nz_val[i, e]
            for k in range(n):
                M[i, k] += P[j, k] * h
    S = np.zeros((m, m))
    for i in range(m):
        for e in range(nz[i]):
            j = nz_col[i, e]
            h = nz_val[i, e]
            for k in range(m):
                S[i, k] += h * M[k, j]
    for i in range(m):
        for k in range(i):
            s = 0.5 * (S[i, k] + S[k, i])
            S[i, k] = s
            S[k, i] = s
        S[i, i] += r[i]
    # Cholesky S = L L^T; it both solves and checks positive definiteness
    L = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1):
            s = S[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not s > 0.0:
                    return -1.0
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    # Kt = S^-1 M = K^T and w = S^-1 nu, by forward and backward substitution
    Kt = M.copy()
    w = nu.copy()
    for i in range(m):
        for k in range(i):
            lik = L[i, k]
            for c in range(n):
                Kt[i, c] -= lik * Kt[k, c]
            w[i] -= lik * w[k]
        inv = 1.0 / L[i, i]
        for c in range(n):
            Kt[i, c] *= inv
        w[i] *= inv
    for i in range(m - 1, -1, -1):
        for k in range(i + 1, m):
            lki = L[k, i]
            for c in range(n):
                Kt[i, c] -= lki * Kt[k, c]
            w[i] -= lki * w[k]
        inv = 1.0 / L[i, i]
        for c in range(n):
            Kt[i, c] *= inv
        w[i] *= inv
    nis = 0.0
    for i in range(m):
        nis += nu[i] * w[i]
    for c in range(n):
        acc = 0.0
        for i in range(m):
            acc += Kt[i, c] * nu[i]
        x[c] += acc
    x[phi_col] = _wrap(x[phi_col])
    # Joseph form: P + K S K^T - K M - M^T K^T (valid for any gain), written as the
    # rank-2m update K W + W^T K^T with W = S K^T / 2 - M (S symmetric): two products
    # per term instead of three. Each (a, b) with b >= a is computed once (the m terms
    # in order, one sum per entry) and stored in both halves, so P stays exactly
    # symmetric; the rows are accumulated along b, which vectorises.
    W = np.empty((m, n))
    for i in range(m):
        for c in range(n):
            acc = 0.0
            for k in range(m):
                acc += S[i, k] * Kt[k, c]
            W[i, c] = 0.5 * acc - M[i, c]
    row = np.empty(n)
    for a in range(n):
        width = n - a            # row[u] is the entry (a, a + u); views keep the loops simple
        for u in range(width):
            row[u] = 0.0
        for i in range(m):
            ka = Kt[i, a]
            wa = W[i, a]
            k = Kt[i, a:]
            w_ = W[i, a:]
            for u in range(width):
                row[u] += ka * w_[u] + wa * k[u]
        upper = P[a, a:]
        for u in range(width):
            upper[u] += row[u]
        for u in range(1, width):
            P[a + u, a] += row[u]
    return nis


@njit(cache=True)
def scan_rows(x: np.ndarray, P: np.ndarray, lm0: int, off_col: int, near: np.ndarray,
              mount: np.ndarray, dets: np.ndarray, gate: float, fov: float,
              radius: float = np.inf
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, int]:
    """Associate one scan's detections with the landmarks ``near`` and build update rows.

    Of ``near``, only the landmarks within ``radius`` of the platform's
    position ``(x, y)`` are candidates (the ones a scanner can see).
    ``mount`` is ``(mx, my, mphi)``; ``dets`` has one row per detection:
    range, bearing, tau (beam time minus the update time), sigma_range,
    sigma_bearing. A detection is matched when exactly one expected landmark
    passes the squared Mahalanobis ``gate`` (innovation against
    ``H P H^T + R`` at the update time); a landmark takes the nearest of the
    detections that choose it.

    Returns ``(H, nu, r, det_idx, lm_idx, rejected, ambiguous)``: two rows per
    match (range, bearing), the expected values taken to first order in tau.
    """
    n = x.shape[0]
    L = near.shape[0]
    k_det = dets.shape[0]
    px, py, ph = x[_X], x[_Y], x[_PHI]
    c, s = math.cos(ph), math.sin(ph)
    ax = c * mount[0] - s * mount[1]
    ay = s * mount[0] + c * mount[1]
    off = x[off_col]
    # expected measurement and Jacobian (cols X, Y, PHI, offset, xf, yf) per landmark
    rng = np.empty(L)
    brg = np.empty(L)
    J = np.zeros((L, 2, 6))
    ok = np.zeros(L, dtype=np.bool_)
    limited = radius < np.inf
    for i in range(L):
        col = lm0 + 2 * near[i]
        if limited and not np.hypot(x[col] - px, x[col + 1] - py) <= radius:
            continue
        dx = x[col] - (px + ax)
        dy = x[col + 1] - (py + ay)
        q = dx * dx + dy * dy
        if q <= 1e-12:
            continue
        d = math.sqrt(q)
        b = _wrap(math.atan2(dy, dx) - ph - mount[2])
        if abs(b) > fov:
            continue
        ok[i] = True
        rng[i] = d + off
        brg[i] = b
        J[i, 0, 0] = -dx / d
        J[i, 0, 1] = -dy / d
        J[i, 0, 2] = (dx * ay - dy * ax) / d
        J[i, 0, 3] = 1.0
        J[i, 0, 4] = dx / d
        J[i, 0, 5] = dy / d
        J[i, 1, 0] = dy / q
        J[i, 1, 1] = -dx / q
        J[i, 1, 2] = -(dx * ax + dy * ay) / q - 1.0
        J[i, 1, 4] = -dy / q
        J[i, 1, 5] = dx / q
    # H P H^T (2 x 2) per landmark
    hph = np.zeros((L, 2, 2))
    cols = np.empty(6, dtype=np.int64)
    cols[0], cols[1], cols[2], cols[3] = _X, _Y, _PHI, off_col
    for i in range(L):
        if not ok[i]:
            continue
        cols[4] = lm0 + 2 * near[i]
        cols[5] = cols[4] + 1
        for a in range(2):
            for b in range(a, 2):
                acc = 0.0
                for u in range(6):
                    ju = J[i, a, u]
                    if ju == 0.0:
                        continue
                    for w in range(6):
                        acc += ju * P[cols[u], cols[w]] * J[i, b, w]
                hph[i, a, b] = acc
                hph[i, b, a] = acc
    # gating
    best = np.full(k_det, -1, dtype=np.int64)
    best_d2 = np.full(k_det, np.inf)
    n_pass = np.zeros(k_det, dtype=np.int64)
    for k in range(k_det):
        sr2 = dets[k, 3] * dets[k, 3]
        sb2 = dets[k, 4] * dets[k, 4]
        for i in range(L):
            if not ok[i]:
                continue
            nr = dets[k, 0] - rng[i]
            nb = _wrap(dets[k, 1] - brg[i])
            a_ = hph[i, 0, 0] + sr2
            c_ = hph[i, 1, 1] + sb2
            b_ = hph[i, 0, 1]
            det = a_ * c_ - b_ * b_
            if det <= 0.0:
                continue
            d2 = (c_ * nr * nr - 2.0 * b_ * nr * nb + a_ * nb * nb) / det
            if d2 < gate:
                n_pass[k] += 1
                if d2 < best_d2[k]:
                    best_d2[k] = d2
                    best[k] = i
    rejected = 0
    ambiguous = 0
    owner = np.full(L, -1, dtype=np.int64)
    for k in range(k_det):
        if n_pass[k] == 0:
            rejected += 1
        elif n_pass[k] > 1:
            ambiguous += 1
        else:
            i = best[k]
            o = owner[i]
            if o < 0:
                owner[i] = k
            elif best_d2[k] < best_d2[o]:
                owner[i] = k
                ambiguous += 1
            else:
                ambiguous += 1
    m = 0
    for i in range(L):
        if owner[i] >= 0:
            m += 1
    H = np.zeros((2 * m, n))
    nu = np.empty(2 * m)
    r = np.empty(2 * m)
    det_idx = np.empty(m, dtype=np.int64)
    lm_idx = np.empty(m, dtype=np.int64)
    row = 0
    vx, vy, vw = x[_VX], x[_VY], x[_VW]
    for k in range(k_det):  # in detection order
        i = best[k]
        if i < 0 or owner[i] != k:
            continue
        tau = dets[k, 2]
        col = lm0 + 2 * near[i]
        for a in range(2):
            rr = 2 * row + a
            jx, jy, jp = J[i, a, 0], J[i, a, 1], J[i, a, 2]
            H[rr, _X], H[rr, _Y], H[rr, _PHI] = jx, jy, jp
            H[rr, _VX], H[rr, _VY], H[rr, _VW] = jx * tau, jy * tau, jp * tau
            H[rr, off_col] = J[i, a, 3]
            H[rr, col] = J[i, a, 4]
            H[rr, col + 1] = J[i, a, 5]
            ahead = (jx * vx + jy * vy + jp * vw) * tau
            if a == 0:
                nu[rr] = dets[k, 0] - (rng[i] + ahead)
                r[rr] = dets[k, 3] * dets[k, 3]
            else:
                nu[rr] = _wrap(dets[k, 1] - (brg[i] + ahead))
                r[rr] = dets[k, 4] * dets[k, 4]
        det_idx[row] = k
        lm_idx[row] = near[i]
        row += 1
    return H, nu, r, det_idx, lm_idx, rejected, ambiguous


@njit(cache=True)
def fuse_odometry(x: np.ndarray, P: np.ndarray, q: np.ndarray, dt: float, cap_idx: np.ndarray,
                  cap_val: np.ndarray, w_left: float, w_right: float, consts: np.ndarray,
                  phi_col: int) -> float:
    """Predict by ``dt`` (if positive), then one odometry update; the NIS, -1 if refused.

    The rows are those of ``ReflectorEKF.odometry_rows`` (the same
    arithmetic, so the same numbers); ``consts`` is ``(wheel radius, wheel
    base, wheel sigma, relative slip, slip floor)``.
    """
    if dt > 0.0:
        predict_inplace(x, P, q, dt, cap_idx, cap_val)
    n = x.shape[0]
    r, b, w_sigma, slip_rel, slip_floor = consts[0], consts[1], consts[2], consts[3], consts[4]
    wr, wl, phi, vx, vy = x[0], x[1], x[_PHI], x[_VX], x[_VY]
    c, s = math.cos(phi), math.sin(phi)
    v = 0.5 * r * (wr + wl)
    omega = r * (wr - wl) / b
    H = np.zeros((5, n))
    H[0, 0] = 1.0
    H[1, 1] = 1.0
    H[2, _VX] = c
    H[2, _VY] = s
    H[2, _PHI] = -s * vx + c * vy
    H[2, 0] = -0.5 * r
    H[2, 1] = -0.5 * r
    H[3, _VX] = -s
    H[3, _VY] = c
    H[3, _PHI] = -c * vx - s * vy
    H[4, _VW] = 1.0
    H[4, 0] = -r / b
    H[4, 1] = r / b
    nu = np.empty(5)
    nu[0] = w_right - wr
    nu[1] = w_left - wl
    nu[2] = -(c * vx + s * vy - v)
    nu[3] = -(-s * vx + c * vy)
    nu[4] = -(x[_VW] - omega)
    var = np.empty(5)
    var[0] = w_sigma * w_sigma
    var[1] = w_sigma * w_sigma
    a = slip_rel * v
    var[2] = a * a + slip_floor * slip_floor
    var[3] = slip_floor * slip_floor
    e = slip_rel * omega
    f = slip_rel * v / b
    g = 2 * slip_floor / b
    var[4] = e * e + f * f + g * g
    return update_inplace(x, P, H, nu, var, phi_col)


@njit(cache=True)
def fuse_gyro(x: np.ndarray, P: np.ndarray, q: np.ndarray, dt: float, cap_idx: np.ndarray,
              cap_val: np.ndarray, rate: float, var: float, bg_col: int, sg_col: int,
              phi_col: int) -> float:
    """Predict by ``dt`` (if positive), then one yaw-rate update ``z = (1 + s_g) phi' + b_g``.

    The row of ``ReflectorEKF.gyro_rows``; returns the NIS, -1 if refused.
    """
    if dt > 0.0:
        predict_inplace(x, P, q, dt, cap_idx, cap_val)
    n = x.shape[0]
    H = np.zeros((1, n))
    H[0, _VW] = 1.0 + x[sg_col]
    H[0, bg_col] = 1.0
    H[0, sg_col] = x[_VW]
    nu = np.empty(1)
    nu[0] = rate - ((1.0 + x[sg_col]) * x[_VW] + x[bg_col])
    r = np.empty(1)
    r[0] = var
    return update_inplace(x, P, H, nu, r, phi_col)


@njit(cache=True)
def history_add(ts: np.ndarray, states: np.ndarray, covs: np.ndarray, k: int, t: float,
                x: np.ndarray, P: np.ndarray) -> None:
    """Row ``k`` of the localizer's history: ``t``, (pose, velocity), pose covariance."""
    ts[k] = t
    for i in range(3):
        states[k, i] = x[_X + i]
        states[k, 3 + i] = x[_VX + i]
        for j in range(3):
            covs[k, i, j] = P[_X + i, _X + j]


_warm = False


def warm_up() -> None:
    """Compile (or load from the cache) every kernel now, not on the first live scan.

    A real-time run must not stall its clock's thread for the compiler in the
    middle of streaming sensors; the filter calls this when it is built.
    """
    global _warm
    if _warm:
        return
    n = 14
    x = np.zeros(n)
    x[10:] = (1.0, 0.0, 0.0, 1.0)
    P = np.eye(n) * 1e-4
    q = np.zeros(n)
    predict_inplace(x, P, q, 0.01, np.array([5], dtype=np.int64), np.array([1.0]))
    H = np.zeros((1, n))
    H[0, 4] = 1.0
    update_inplace(x, P, H, np.array([0.0]), np.array([1.0]), 7)
    H5 = np.zeros((5, n))
    for i in range(5):
        H5[i, i] = 1.0
    update_inplace(x, P, H5, np.zeros(5), np.ones(5), 7)
    dets = np.array([[1.0, 0.0, 0.0, 0.01, 0.01]])
    scan_rows(x, P, 10, 8, np.array([0, 1], dtype=np.int64), np.zeros(3), dets, 13.8, 2.0)
    scan_rows(x, P, 10, 8, np.array([0, 1], dtype=np.int64), np.zeros(3), dets, 13.8, 2.0,
              9.0)
    cap_idx, cap_val = np.array([5], dtype=np.int64), np.array([1.0])
    fuse_odometry(x, P, q, 0.01, cap_idx, cap_val, 0.0, 0.0, np.array([0.1, 0.5, 1e-3, 1e-2,
                                                                         1e-3]), 7)
    fuse_gyro(x, P, q, 0.01, cap_idx, cap_val, 0.0, 1e-6, 8, 9, 7)
    history_add(np.zeros(2), np.zeros((2, 6)), np.zeros((2, 3, 3)), 1, 0.0, x, P)
    _warm = True
