"""Ground truth of the simulated lab: where the platform really is.

The platform is a differential drive whose true wheel radii and wheel base
differ from the nominal ones (drawn once per run) and whose wheels slip a
little (a correlated random process). It is driven by the emulated drives'
actual wheel speeds, read at every integration step, and integrated as arcs.
A short history of true poses answers "where was the platform at time t" for
emulated sensors that measure over an interval (the laser's sweeping beams).

Standing still (both wheels exactly at rest at both ends of a step, which is
most of a sample run while the arm works) nothing moves, so a step only
moves the clock: the slip process, which has no effect then, is not drawn
at every step but once over the whole time since its last draw when the
wheels turn again. Its exact discretisation makes that one draw distributed
exactly as the many small ones (an Ornstein-Uhlenbeck process sampled at
any times), though it takes other numbers from the generator than a
step-by-step run would. A standing interval is kept in the history as its
first and last entry (the same pose: interpolation between them is that pose).
The slip's normal numbers are drawn from the generator in blocks (the same
numbers, in the same order, as drawn one pair at a time).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from labbot_core.config import Config
from labbot_core.geometry import Pose2D, wrap_angle
from labbot_core.timing import Clock, TimerHandle

__all__ = ["GroundTruth", "TruthParams"]

#: pairs of slip numbers drawn from the generator at once
_BLOCK = 512


@dataclass(frozen=True)
class TruthParams:
    wheel_radius: float        # nominal (m)
    wheel_base: float          # nominal (m)
    wheel_radius_error: float  # relative 1-sigma
    wheel_base_error: float
    slip_sigma: float
    slip_tau: float            # s
    rate: float                # Hz

    @classmethod
    def from_config(cls, cfg: Config) -> TruthParams:
        s = cfg.section("sim.platform")
        p = cfg.section("platform")
        return cls(p.wheel_radius, p.wheel_base, s.wheel_radius_error, s.wheel_base_error,
                   s.slip_sigma, s.slip_tau, s.rate)


class GroundTruth:
    """The platform's true pose, integrated from the actual wheel speeds."""

    def __init__(self, clock: Clock, start: Pose2D,
                 wheel_speeds: Callable[[], tuple[float, float]], params: TruthParams,
                 rng: np.random.Generator, history: float = 2.0) -> None:
        self.clock = clock
        self.params = params
        self._wheel_speeds = wheel_speeds
        self._rng = rng
        self.radius_left = params.wheel_radius * (1 + params.wheel_radius_error
                                                  * rng.standard_normal())
        self.radius_right = params.wheel_radius * (1 + params.wheel_radius_error
                                                   * rng.standard_normal())
        self.base = params.wheel_base * (1 + params.wheel_base_error * rng.standard_normal())
        self._slip_l = self._slip_r = 0.0
        self._t = clock.now()
        self._slip_t = self._t         # the slip process was last drawn at this time
        self._normals: list[float] = []   # pre-drawn standard normals, used from the end
        self._x, self._y, self._phi = start.x, start.y, start.phi
        self._w = wheel_speeds()  # wheel speeds at the last step
        self._v = 0.0
        self._omega = 0.0
        self._history: deque[tuple[float, float, float, float]] = deque(
            maxlen=max(8, int(history * params.rate * 2)))
        self._history.append((self._t, self._x, self._y, self._phi))
        self.distance = 0.0  # metres travelled (true)
        self._tick: TimerHandle | None = None

    def start(self) -> None:
        """Integrate periodically at the configured rate (besides every query)."""
        if self._tick is None:
            self._tick = self.clock.call_every(1.0 / self.params.rate, self.advance)

    def stop(self) -> None:
        if self._tick is not None:
            self._tick.cancel()
            self._tick = None

    def _normal_pair(self) -> tuple[float, float]:
        """The generator's next two standard normal numbers (drawn in blocks)."""
        if not self._normals:
            self._normals = self._rng.standard_normal(2 * _BLOCK)[::-1].tolist()
        pop = self._normals.pop
        return pop(), pop()

    def advance(self) -> None:
        """Integrate from the last step to the clock's now."""
        t = self.clock.now()
        dt = t - self._t
        if dt <= 0.0:
            return
        w_now = self._wheel_speeds()
        w_then = self._w
        if w_now[0] == 0.0 and w_now[1] == 0.0 and w_then[0] == 0.0 and w_then[1] == 0.0:
            self._stand(t, w_now)
            return
        # slip: Ornstein-Uhlenbeck per wheel, exact discretisation (over the time since
        # its last draw, which is longer than dt after standing still)
        p = self.params
        if p.slip_sigma > 0:
            a = math.exp(-(t - self._slip_t) / p.slip_tau)
            k = p.slip_sigma * math.sqrt(1 - a * a)
            n_l, n_r = self._normal_pair()
            self._slip_l = self._slip_l * a + k * n_l
            self._slip_r = self._slip_r * a + k * n_r
        self._slip_t = t
        wl = 0.5 * (w_then[0] + w_now[0])
        wr = 0.5 * (w_then[1] + w_now[1])
        vl = self.radius_left * wl * (1 + self._slip_l)
        vr = self.radius_right * wr * (1 + self._slip_r)
        v = 0.5 * (vl + vr)
        omega = (vr - vl) / self.base
        dphi = omega * dt
        if abs(dphi) < 1e-9:
            dx = v * dt * math.cos(self._phi + 0.5 * dphi)
            dy = v * dt * math.sin(self._phi + 0.5 * dphi)
        else:
            rad = v / omega
            dx = rad * (math.sin(self._phi + dphi) - math.sin(self._phi))
            dy = -rad * (math.cos(self._phi + dphi) - math.cos(self._phi))
        self._x += dx
        self._y += dy
        self._phi = wrap_angle(self._phi + dphi)
        self.distance += abs(v) * dt
        self._v, self._omega = v, omega
        self._w = w_now
        self._t = t
        self._history.append((t, self._x, self._y, self._phi))

    def _stand(self, t: float, w_now: tuple[float, float]) -> None:
        """A step with both wheels at rest: the arithmetic of :meth:`advance` with zero
        wheel speeds (no slip needed: it multiplies zero), the history kept short."""
        vl = self.radius_left * (0.5 * (self._w[0] + w_now[0]))   # +-0, the sign as in
        vr = self.radius_right * (0.5 * (self._w[1] + w_now[1]))  # advance (1 + slip > 0)
        self._v = 0.5 * (vl + vr)
        self._omega = (vr - vl) / self.base
        self._phi = wrap_angle(self._phi + self._omega * (t - self._t))
        self._w = w_now
        self._t = t
        entry = (t, self._x, self._y, self._phi)
        h = self._history
        if len(h) >= 2 and h[-1][1:] == entry[1:] and h[-2][1:] == entry[1:]:
            h[-1] = entry      # the standing interval ends later
        else:
            h.append(entry)

    def pose(self, t: float | None = None) -> Pose2D:
        """The true pose now, or at a recent past time ``t`` (interpolated)."""
        self.advance()
        if t is None or t >= self._t:
            return Pose2D(self._x, self._y, self._phi)
        h = self._history
        if t <= h[0][0]:
            return Pose2D(*h[0][1:])
        lo, hi = 0, len(h) - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if h[mid][0] <= t:
                lo = mid
            else:
                hi = mid
        t0, x0, y0, p0 = h[lo]
        t1, x1, y1, p1 = h[hi]
        f = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
        return Pose2D(x0 + f * (x1 - x0), y0 + f * (y1 - y0),
                      wrap_angle(p0 + f * wrap_angle(p1 - p0)))

    def velocity(self) -> tuple[float, float]:
        """True forward speed (m/s) and yaw rate (rad/s) over the last step."""
        self.advance()
        return self._v, self._omega

    def yaw_rate(self, t: float | None = None) -> float:
        return self.velocity()[1]

    def displace(self, dx: float, dy: float, dphi: float) -> None:
        """Move the platform without its wheels turning (pushed or carried away)."""
        self.advance()
        self._x += dx
        self._y += dy
        self._phi = wrap_angle(self._phi + dphi)
        self._history.append((self._t, self._x, self._y, self._phi))
