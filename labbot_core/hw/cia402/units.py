"""Wheel velocities on the wire: encoder increments per second at the motor.

The drives count quadrature encoder increments on the motor shaft
(``resolution`` per motor revolution; a 500-line encoder gives 2000) and the
wheel turns once per ``gear_ratio`` motor revolutions. Target velocity
(0x60FF) and velocity actual value (0x606C) are INTEGER32 increments/s;
profile acceleration, deceleration and quick-stop deceleration (0x6083,
0x6084, 0x6085) are UNSIGNED32 increments/s^2. A wheel angular velocity
``w`` (rad/s) is ``w * gear_ratio * resolution / (2 pi)`` increments/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["INT32_MAX", "VelocityUnits"]

INT32_MAX = 2**31 - 1
UINT32_MAX = 2**32 - 1


@dataclass(frozen=True, slots=True)
class VelocityUnits:
    """Conversion between wheel rad/s and the drive's increments/s."""

    gear_ratio: float
    resolution: int
    #: increments per wheel radian, worked out once (every wheel sample converts)
    _per_radian: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_per_radian",
                           self.gear_ratio * self.resolution / (2.0 * math.pi))

    @property
    def per_radian(self) -> float:
        """Increments per wheel radian."""
        return self._per_radian

    def to_wire(self, omega: float) -> int:
        """Wheel rad/s to increments/s (rounded, clamped to INTEGER32)."""
        v = round(omega * self._per_radian)
        return max(-INT32_MAX - 1, min(INT32_MAX, v))

    def from_wire(self, increments: float) -> float:
        """Increments/s (or increments) to wheel rad/s (or radians)."""
        return increments / self._per_radian

    def accel_to_wire(self, alpha: float) -> int:
        """Wheel rad/s^2 to increments/s^2 (UNSIGNED32, at least 1)."""
        return max(1, min(UINT32_MAX, round(abs(alpha) * self._per_radian)))
