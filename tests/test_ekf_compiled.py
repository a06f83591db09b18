"""The compiled EKF paths against plain numpy and against the general row path.

The fused odometry and gyro updates must give exactly the numbers of
``odometry_rows``/``gyro_rows`` followed by ``update_rows``; the batch update
must be the textbook Joseph form ``(I - K H) P (I - K H)^T + K R K^T`` to
rounding; the landmark radius of ``scan_rows`` must select what a distance
test in numpy selects.
"""

import math

import numpy as np
import pytest

from labbot_core.geometry import Pose2D
from labbot_core.localization.ekf import PHI, ReflectorEKF, Rows
from labbot_core.localization.settings import EkfParams
from tests.test_ekf import LANDMARKS, detections_at_truth, make_filter


def _twin(seed: int) -> tuple[ReflectorEKF, ReflectorEKF]:
    a, b = make_filter(seed), make_filter(seed)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.P, b.P)
    return a, b


def test_fused_odometry_and_gyro_are_the_row_path_exactly():
    fused, rows = _twin(11)
    rng = np.random.default_rng(3)
    t = fused.t
    for k in range(300):
        t += rng.choice([0.0, 0.002, 0.005, 0.01])     # dt = 0 too: no prediction
        wl, wr = rng.normal(1.0, 0.3, 2)
        rate = rng.normal(0.1, 0.05)
        if k % 3 == 0:
            wl = float("nan")                           # refused by both
        n1 = fused.update_odometry(t, wl, wr)
        rows.predict(t)
        n2 = rows.update_rows(rows.odometry_rows(wl, wr))
        assert n1 == n2
        n1 = fused.update_gyro(t, rate)
        rows.predict(t)
        n2 = rows.update_rows(rows.gyro_rows([rate]))
        assert n1 == n2
        assert fused.t == rows.t
        assert np.array_equal(fused.x, rows.x) and np.array_equal(fused.P, rows.P)
    assert fused.refused == rows.refused == 100


def joseph_reference(x, P, H, nu, r, phi_col=PHI):
    S = H @ P @ H.T + np.diag(r)
    K = P @ H.T @ np.linalg.inv(S)
    I_KH = np.eye(len(x)) - K @ H
    x2 = x + K @ nu
    x2[phi_col] = (x2[phi_col] + math.pi) % (2 * math.pi) - math.pi
    return x2, I_KH @ P @ I_KH.T + K @ np.diag(r) @ K.T, float(nu @ np.linalg.solve(S, nu))


@pytest.mark.parametrize("m", [1, 2, 3, 4, 5, 8, 16, 24])
def test_batch_update_is_the_joseph_form(m):
    f = make_filter(m)
    rng = np.random.default_rng(m)
    A = rng.standard_normal((f.n, f.n))
    f.P = A @ A.T * 1e-4 + np.eye(f.n) * 1e-6
    f.P = 0.5 * (f.P + f.P.T)
    H = np.zeros((m, f.n))
    for i in range(m):
        cols = rng.choice(f.n, 6, replace=False)
        H[i, cols] = rng.standard_normal(6)
    nu = rng.normal(0, 0.01, m)
    r = rng.uniform(1e-5, 1e-4, m)
    x_ref, P_ref, nis_ref = joseph_reference(f.x.copy(), f.P.copy(), H, nu, r)
    nis = f.update_rows(Rows(H, nu, r))
    assert nis == pytest.approx(nis_ref, rel=1e-9)
    np.testing.assert_allclose(f.x, x_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(f.P, P_ref, rtol=0, atol=1e-12 * np.abs(P_ref).max())
    assert np.array_equal(f.P, f.P.T)


def test_scan_rows_within_a_radius_is_the_numpy_selection():
    rng = np.random.default_rng(8)
    lms = rng.uniform(-8, 8, (40, 2))
    f = ReflectorEKF(EkfParams(), lms, np.full(40, 0.003), 2, Pose2D(0.5, -0.3, 0.2),
                     (0.01, 0.01, 0.005))
    mount = Pose2D(0.3, 0.05, 0.0)
    dets = detections_at_truth(f, 0, mount, 0.002, visible_only=True)
    for radius in (2.0, 4.0, 6.5, 9.0, math.inf):
        near = np.flatnonzero(np.hypot(lms[:, 0] - f.x[5], lms[:, 1] - f.x[6]) <= radius)
        a = f.scan_rows(0, mount, dets, near)
        b = f.scan_rows(0, mount, dets, within=radius)
        assert a.landmarks.tolist() == b.landmarks.tolist()
        assert a.detections.tolist() == b.detections.tolist()
        assert (a.rejected, a.ambiguous) == (b.rejected, b.ambiguous)
        assert np.array_equal(a.rows.H, b.rows.H) and np.array_equal(a.rows.nu, b.rows.nu)
    assert len(f.scan_rows(0, mount, dets, within=2.0).landmarks) < \
        len(f.scan_rows(0, mount, dets).landmarks)


def test_fused_updates_converge_like_the_filter_should():
    """A static platform fed the compiled odometry and gyro paths keeps its pose."""
    f = ReflectorEKF(EkfParams(), LANDMARKS, np.full(4, 1e-4), 1, Pose2D(1.0, 2.0, 0.3),
                     (0.01, 0.01, 0.01))
    for k in range(1000):
        t = (k + 1) * 0.01
        assert f.update_odometry(t, 0.0, 0.0) is not None
        assert f.update_gyro(t, 0.0) is not None
    assert abs(f.x[2]) < 1e-6 and abs(f.x[3]) < 1e-6 and abs(f.x[4]) < 1e-6
    assert f.pose.x == pytest.approx(1.0, abs=1e-6) and f.pose.y == pytest.approx(2.0, abs=1e-6)


def test_localizer_pose_is_the_estimate_pose(biolab):
    from labbot_core.localization.localizer import Localizer, LocalizerSettings
    from labbot_core.timing import Scheduler
    clock = Scheduler()
    loc = Localizer(clock, biolab, EkfParams(), LocalizerSettings(0.06, 2, 1.0, 3.0, 20, 0.5,
                                                                  0.3, 0.01, 0.01),
                    [], Pose2D(1.0, 2.0, 3.1))
    loc.ekf.x[2:5] = (0.3, -0.2, 0.5)          # moving: the pose is predicted ahead
    for t in (0.0, 0.013, 0.5, 2.0):
        clock.run_until(t)
        assert loc.pose == loc.estimate().pose
