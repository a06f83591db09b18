"""The ground truth's integration: step by step against a plain reference, and standing still.

While the wheels turn, the truth must be exactly the step-by-step arc
integration with an Ornstein-Uhlenbeck slip drawn per step from the
generator. Standing still (both wheels exactly at rest) nothing may move,
the history stays short and answers past times with the standing pose, and
the slip drawn once over the standing time must have the distribution of
the step-by-step process.
"""

import math

import numpy as np
import pytest

from labbot_core.geometry import Pose2D, wrap_angle
from labbot_core.sim.world import GroundTruth, TruthParams
from labbot_core.timing import Scheduler

PARAMS = TruthParams(0.1, 0.5, 0.002, 0.003, 0.005, 0.5, 200.0)


class Wheels:
    """Wheel speeds as a function of the clock's time."""

    def __init__(self, clock: Scheduler, fn) -> None:
        self.clock, self.fn = clock, fn

    def __call__(self) -> tuple[float, float]:
        return self.fn(self.clock.now())


def reference(seed: int, fn, times, start: Pose2D, p: TruthParams = PARAMS):
    """Step-by-step integration at the given times, written out plainly."""
    rng = np.random.default_rng(seed)
    rl = p.wheel_radius * (1 + p.wheel_radius_error * rng.standard_normal())
    rr = p.wheel_radius * (1 + p.wheel_radius_error * rng.standard_normal())
    base = p.wheel_base * (1 + p.wheel_base_error * rng.standard_normal())
    slip = np.zeros(2)
    x, y, phi = start.x, start.y, start.phi
    t_prev, w_prev = 0.0, fn(0.0)
    out = []
    for t in times:
        dt = t - t_prev
        w = fn(t)
        a = math.exp(-dt / p.slip_tau)
        slip = slip * a + p.slip_sigma * math.sqrt(1 - a * a) * rng.standard_normal(2)
        vl = rl * 0.5 * (w_prev[0] + w[0]) * (1 + slip[0])
        vr = rr * 0.5 * (w_prev[1] + w[1]) * (1 + slip[1])
        v, omega = 0.5 * (vl + vr), (vr - vl) / base
        dphi = omega * dt
        if abs(dphi) < 1e-9:
            x += v * dt * math.cos(phi + 0.5 * dphi)
            y += v * dt * math.sin(phi + 0.5 * dphi)
        else:
            x += v / omega * (math.sin(phi + dphi) - math.sin(phi))
            y += -v / omega * (math.cos(phi + dphi) - math.cos(phi))
        phi = wrap_angle(phi + dphi)
        out.append((x, y, phi))
        t_prev, w_prev = t, w
    return out


def test_a_moving_platform_is_the_step_by_step_integration_exactly():
    clock = Scheduler()

    def fn(t: float) -> tuple[float, float]:
        return (3.0 + math.sin(t), 2.0 + 0.5 * math.cos(3 * t))

    start = Pose2D(1.0, 2.0, 0.5)
    truth = GroundTruth(clock, start, Wheels(clock, fn), PARAMS, np.random.default_rng(4))
    times = np.cumsum(np.random.default_rng(1).choice([0.001, 0.005, 0.00133], 3000))
    want = reference(4, fn, times, start)
    for t, (x, y, phi) in zip(times, want, strict=True):
        clock.run_until(float(t))
        p = truth.pose()
        assert (p.x, p.y, p.phi) == (x, y, phi)


def test_standing_still_moves_nothing_and_keeps_a_short_history():
    clock = Scheduler()
    moving = {"on": True}

    def fn(t: float) -> tuple[float, float]:
        return (2.0, 2.5) if moving["on"] else (0.0, 0.0)

    truth = GroundTruth(clock, Pose2D(0.0, 0.0, 3.1), Wheels(clock, fn), PARAMS,
                        np.random.default_rng(2), history=2.0)
    truth.start()
    clock.run_for(1.0)
    moving["on"] = False
    clock.run_for(0.01)        # the step that brakes: one end still turning
    stop = truth.pose()
    t_stop = clock.now()
    clock.run_for(30.0)
    assert truth.pose() == stop
    assert truth.velocity() == (0.0, 0.0)
    standing = [h for h in truth._history if h[0] > t_stop]
    assert len(standing) == 1                # the standing interval: its first and last
    for back in (0.5, 5.0, 29.0):
        assert truth.pose(clock.now() - back) == stop
    moving["on"] = True
    clock.run_for(0.5)
    moved = truth.pose()
    assert math.hypot(moved.x - stop.x, moved.y - stop.y) > 0.05
    assert truth.pose(t_stop + 10.0) == stop
    assert truth.pose(clock.now() - 0.2) != stop


def test_slip_drawn_over_a_standing_interval_has_the_step_by_step_distribution():
    """The first slip after standing T seconds: mean s0 exp(-T/tau), variance
    sigma^2 (1 - exp(-2T/tau)), whether drawn in one step or step by step."""
    n, standing = 3000, 0.4
    finals = []
    starts = []
    for seed in range(n):
        clock = Scheduler()
        state = {"w": (1.0, 1.0)}
        truth = GroundTruth(clock, Pose2D(), lambda s=state: s["w"], PARAMS,
                            np.random.default_rng(seed))
        clock.run_until(0.005)
        truth.advance()                # moving: a first slip s0
        starts.append(truth._slip_l)
        state["w"] = (0.0, 0.0)
        clock.run_until(0.01)
        truth.advance()                # braking step (one end turning)
        s_brake = truth._slip_l
        for k in range(1, 80):
            clock.run_until(0.01 + k * standing / 80)
            truth.advance()            # standing: no draws
        assert truth._slip_l == s_brake
        state["w"] = (1.0, 1.0)
        clock.run_until(0.01 + standing + 0.005)
        truth.advance()
        finals.append((s_brake, truth._slip_l))
    s0 = np.array([a for a, _ in finals])
    s1 = np.array([b for _, b in finals])
    a = math.exp(-(standing + 0.005) / PARAMS.slip_tau)
    resid = s1 - a * s0
    sd = PARAMS.slip_sigma * math.sqrt(1 - a * a)
    assert abs(resid.mean()) < 4 * sd / math.sqrt(n)
    assert np.std(resid) == pytest.approx(sd, rel=0.05)
    assert abs(np.corrcoef(resid, s0)[0, 1]) < 0.06
