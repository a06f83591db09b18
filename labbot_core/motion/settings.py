"""Configuration of motion execution: controller gains, stops, resumption."""

from __future__ import annotations

from dataclasses import dataclass

from labbot_core.config import Config
from labbot_core.config.schema import Key, register

MOTION = register("motion", "Path following, protective stops and resumption.", [
    Key("rate", 100.0, "Control loop rate.", unit="Hz", min=10.0, max=1000.0),
    Key("k_along", 2.0, "Along-track gain (1/s).", min=0.0, max=50.0),
    Key("k_heading", 4.0, "Heading-error gain (1/s).", min=0.0, max=50.0),
    Key("k_cross", 12.0, "Cross-track gain (1/m^2 per unit speed).", min=0.0, max=500.0),
    Key("k_cross_i", 2.0, "Cross-track integral gain (1/(m s)).", min=0.0, max=100.0),
    Key("k_turn", 5.0, "Heading gain when turning in place (1/s).", min=0.0, max=50.0),
    Key("overshoot", 0.003, "The along-track profile aims this far beyond the target so "
        "the platform always crosses the perpendicular line.", unit="m", min=0.0,
        max=0.05),
    Key("turn_tolerance", 0.05, "A turn in place ends once the heading is within this of "
        "its target after the profile.", unit="deg", min=0.001, max=5.0),
    Key("turn_timeout", 5.0, "A turn that has not converged this long after its profile "
        "fails.", unit="s", min=0.1, max=60.0),
    Key("min_turn", 0.2, "Segments whose heading differs less than this need no turn in "
        "place.", unit="deg", min=0.0, max=10.0),
    Key("stop_decel", 0.6, "Deceleration of a protective stop.", unit="m/s^2", min=0.05,
        max=5.0),
    Key("react", 0.08, "Time from an intrusion to braking: the scan's period and "
        "transmission (up to 30 ms at 75 Hz and 500 kbaud), then the check, the command by "
        "RPDO at the next SYNC and the drive's velocity loop (40 ms from the stop to the "
        "first deceleration, measured in the simulated lab with bench/docking.py).",
        unit="s", min=0.0, max=1.0),
    Key("side_margin", 0.10, "Protective field: added to the footprint's half-width.",
        unit="m", min=0.0, max=1.0),
    Key("turn_margin", 0.15, "Protective field when turning in place: ring around the "
        "footprint.", unit="m", min=0.0, max=1.0),
    Key("explained", 0.08, "A scan point this close to a mapped wall or obstacle is the "
        "map, not an intrusion.", unit="m", min=0.0, max=1.0),
    Key("resume", "acknowledge", "After an obstacle stop: wait for an operator's "
        "acknowledgement, or resume by itself once the field stayed clear (the paper's "
        "behaviour).", choices=("acknowledge", "auto")),
    Key("clear_time", 2.0, "With resume = auto: how long the field must stay clear.",
        unit="s", min=0.0, max=600.0),
    Key("notify_after", 30.0, "With resume = auto: a stop lasting longer notifies the "
        "operator.", unit="s", min=0.0, max=3600.0),
])


@dataclass(frozen=True)
class MotionParams:
    max_speed: float
    max_accel: float
    max_turn_rate: float
    max_turn_accel: float
    safety_margin: float
    wheel_radius: float
    wheel_base: float
    max_wheel_speed: float
    robot_radius: float
    rate: float = 100.0
    k_along: float = 2.0
    k_heading: float = 4.0
    k_cross: float = 12.0
    k_cross_i: float = 2.0
    k_turn: float = 5.0
    overshoot: float = 0.003
    turn_tolerance: float = 0.00087
    turn_timeout: float = 5.0
    min_turn: float = 0.0035
    stop_decel: float = 0.6
    react: float = 0.05
    side_margin: float = 0.1
    turn_margin: float = 0.15
    explained: float = 0.08
    resume: str = "acknowledge"
    clear_time: float = 2.0
    notify_after: float = 30.0

    @classmethod
    def from_config(cls, cfg: Config, robot_radius: float) -> MotionParams:
        lim = cfg.section("limits")
        plat = cfg.section("platform")
        m = cfg.section("motion")
        return cls(lim.max_speed, lim.max_accel, lim.max_turn_rate, lim.max_turn_accel,
                   lim.safety_margin, plat.wheel_radius, plat.wheel_base,
                   plat.max_wheel_speed, robot_radius, m.rate, m.k_along, m.k_heading,
                   m.k_cross, m.k_cross_i, m.k_turn, m.overshoot, m.turn_tolerance,
                   m.turn_timeout, m.min_turn, m.stop_decel, m.react, m.side_margin,
                   m.turn_margin, m.explained, m.resume, m.clear_time, m.notify_after)
