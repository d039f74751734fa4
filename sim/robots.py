"""The kinds of robot a run executes its trajectory with, by ``--robot`` name.

``point``: the kinematic check alone (the rollout). ``quadrotor``: the same, and the trajectory
flown by a vehicle in PyBullet's physics (``sim.motion.flight``). A kind says what it needs
before planning (``setup``: checked options, or None) and what clearance its paths keep; the
fly stage (``sim.stages.fly``) flies a setup that is not None.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planners.problem import DEFAULT_CLEARANCE_M
from sim.motion.flight import SATURATION_MOMENT_S, FlightError, FlightParams
from sim.motion.sensing import SensorModel
from sim.motion.vehicle import CRAZYFLIE, GRAVITY_M_S2, Vehicle, VehicleError, load_vehicle
from sim.motion.wind import Wind

# of its maximum thrust a vehicle's reference may ask for; the rest is the controller's, to
# correct errors and to turn (at full collective thrust no rotor is left to tilt with)
THRUST_HEADROOM = 0.9
# (flag, options field, default): what only a flown robot reads
FLIGHT_OPTIONS = (("--vehicle", "vehicle", None), ("--wind", "wind", (0.0, 0.0, 0.0)), ("--gust", "gust", 0.0),
                  ("--wind-ramp", "wind_ramp_s", 0.0), ("--sensing", "sensing", "ideal"),
                  ("--ground-effect", "ground_effect", False), ("--quadratic-drag", "quadratic_drag", False),
                  ("--yaw", "yaw", "fixed"),
                  ("--physics-rate", "physics_hz", FlightParams.physics_hz),
                  ("--control-rate", "control_hz", FlightParams.control_hz))


class BadRobot(ValueError):
    """Robot options that cannot work (one line; the run says it as bad input)."""


@dataclass(frozen=True)
class FlightSetup:
    """What a flight needs, checked before planning: the vehicle, the rates, the wind, the
    sensors the controller flies on (None: the true state) and their seed."""

    vehicle: Vehicle
    params: FlightParams
    wind: Wind
    sensing: SensorModel | None = None
    seed: int = 0


class PointRobot:
    """The kinematic check: the executed trajectory's samples, checked with rays and exactly."""

    name = "point"

    def setup(self, opts) -> None:
        given = [flag for flag, attr, default in FLIGHT_OPTIONS if _given(getattr(opts, attr), default)]
        if given:
            raise BadRobot(f"{', '.join(given)} {'is' if len(given) == 1 else 'are'} for --robot quadrotor: the point "
                           "robot has no vehicle, sensors, wind or physics rates")
        return None

    def clearance(self, opts, setup, default: float = DEFAULT_CLEARANCE_M) -> float:
        return default if opts.clearance is None else opts.clearance


class Quadrotor:
    """A multirotor flown in PyBullet's physics under a tracking controller."""

    name = "quadrotor"

    def setup(self, opts) -> FlightSetup:
        try:
            vehicle = load_vehicle(opts.vehicle) if opts.vehicle is not None else CRAZYFLIE
            params = FlightParams(physics_hz=opts.physics_hz, control_hz=opts.control_hz,
                                  ground_effect=opts.ground_effect, quadratic_drag=opts.quadratic_drag, yaw=opts.yaw)
            wind = Wind(tuple(opts.wind), opts.gust, 0 if opts.seed is None else opts.seed, opts.wind_ramp_s)
        except (VehicleError, FlightError, ValueError) as exc:
            raise BadRobot(str(exc)) from None
        if getattr(opts, "execute", True):
            check_flyable(vehicle, opts.a_max, opts.j_max)
        try:
            sensing = SensorModel.of(vehicle.sensors, f"{opts.vehicle or vehicle.name}: sensors") \
                if opts.sensing == "noisy" else None
        except ValueError as exc:
            raise BadRobot(str(exc)) from None
        return FlightSetup(vehicle, params, wind, sensing, 0 if opts.seed is None else opts.seed)

    def clearance(self, opts, setup: FlightSetup, default: float = DEFAULT_CLEARANCE_M) -> float:
        """``--clearance``, or the vehicle's radius plus its tracking margin; at least the radius."""
        v = setup.vehicle
        if opts.clearance is None:
            return v.radius_m + v.tracking_margin_m
        if opts.clearance < v.radius_m:
            raise BadRobot(f"--clearance {opts.clearance:g} m is below the {v.name} vehicle's collision radius "
                           f"{v.radius_m:g} m: a quadrotor needs at least that (default "
                           f"{v.radius_m + v.tracking_margin_m:g} m, radius + {v.tracking_margin_m:g} m tracking margin)")
        return opts.clearance


def check_flyable(vehicle: Vehicle, a_max: float, j_max: float | None = None) -> None:
    """BadRobot when a trajectory within ``a_max`` (m/s^2, a bound on |a|) and ``j_max`` (m/s^3,
    on |j|) may ask ``vehicle`` for what it cannot give (``check_thrust``, ``check_rates``): a
    flight that must fail is not started. Passing does not promise a flight that passes."""
    check_thrust(vehicle, a_max)
    if j_max is not None:
        check_rates(vehicle, a_max, j_max)


def check_thrust(vehicle: Vehicle, a_max: float) -> None:
    """m |a + g| <= m (a_max + g) against THRUST_HEADROOM of the rotors' maximum, so no flight
    is started that must saturate its motors."""
    most = THRUST_HEADROOM * vehicle.max_rotor_thrust_n * vehicle.rotor_count
    need = vehicle.mass_kg * (a_max + GRAVITY_M_S2)
    if need <= most:
        return
    largest = math.floor((most / vehicle.mass_kg - GRAVITY_M_S2) * 100) / 100   # rounded down: flyable
    can = f"it can fly --a-max {largest:g} at most" if largest > 0 else "it cannot even hover with that headroom"
    raise BadRobot(f"--a-max {a_max:g} m/s^2 may ask the {vehicle.name} for {need:.3g} N of thrust (m |a + g|), more "
                   f"than the {THRUST_HEADROOM:.0%} of its {most / THRUST_HEADROOM:.3g} N a trajectory may use (the "
                   f"rest is the controller's); {can}")


def reference_rates(a_max: float, j_max: float) -> tuple[float, float]:
    """(the largest body rate, the largest step in it) (rad/s) a trajectory within a_max and
    j_max may ask of a multirotor: its thrust axis follows a + g, turning at |j x b3| / |a + g|
    <= j_max / (g - a_max); a jerk-limited profile's jerk steps (from +j_max to -j_max at most),
    and so does that rate. Infinite when a_max >= g (a fall at a_max leaves no thrust to steer by)."""
    if a_max >= GRAVITY_M_S2:
        return math.inf, math.inf
    rate = j_max / (GRAVITY_M_S2 - a_max)
    return rate, 2.0 * rate


def roll_acceleration(vehicle: Vehicle, a_max: float) -> float:
    """The angular acceleration (rad/s^2) the rotors can give about the weakest horizontal axis
    while they carry the thrust m (a_max + g): each rotor between 0 and its maximum."""
    base = vehicle.mix(np.array([vehicle.mass_kg * (a_max + GRAVITY_M_S2), 0.0, 0.0, 0.0]))
    inertia = np.diag(vehicle.inertia)
    weakest = math.inf
    for angle in np.linspace(0.0, np.pi, 36, endpoint=False):   # a moment and its opposite: half a turn
        u = np.array([math.cos(angle), math.sin(angle)])
        d = vehicle.mix(np.array([0.0, u[0], u[1], 0.0]))     # rotor thrusts per N m of moment
        room = [(vehicle.max_rotor_thrust_n - b) / x if x > 0 else b / -x for b, x in zip(base, d) if abs(x) > 1e-15]
        moment = max(min(room, default=0.0), 0.0)
        weakest = min(weakest, moment / float(u @ (inertia[:2] * u)))
    return weakest


def _rates_fit(vehicle: Vehicle, a_max: float, j_max: float) -> bool:
    rate, step = reference_rates(a_max, j_max)
    return rate <= vehicle.max_body_rate_rad_s and step <= roll_acceleration(vehicle, a_max) * SATURATION_MOMENT_S


def check_rates(vehicle: Vehicle, a_max: float, j_max: float) -> None:
    """The body rates a trajectory may ask (``reference_rates``) against the vehicle: the rate
    at most its ``max_body_rate_rad_s``, and each step in it made by the rotors (at
    ``roll_acceleration``) within SATURATION_MOMENT_S, the longest saturation a flight passes.
    The refusal names the largest --j-max at this --a-max and the largest --a-max at this --j-max."""
    if _rates_fit(vehicle, a_max, j_max):
        return
    rate, step = reference_rates(a_max, j_max)
    lo, hi = 0.0, GRAVITY_M_S2   # the rates grow with a_max (less thrust to steer by): bisect
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _rates_fit(vehicle, mid, j_max) else (lo, mid)
    a_can = math.floor(lo * 100) / 100
    other = f"--a-max {a_can:g} at this --j-max" if _rates_fit(vehicle, 0.0, j_max) else "no --a-max flies this --j-max"
    if not math.isfinite(rate):
        raise BadRobot(f"--a-max {a_max:g} m/s^2 is at least g ({GRAVITY_M_S2:g}): a trajectory falling at it leaves "
                       f"the {vehicle.name} no thrust to steer by; it can fly {other}")
    gap = GRAVITY_M_S2 - a_max
    alpha = roll_acceleration(vehicle, a_max)
    j_can = math.floor(min(vehicle.max_body_rate_rad_s * gap, alpha * SATURATION_MOMENT_S * gap / 2.0) * 10) / 10
    can = f"it can fly --j-max {j_can:g} at this --a-max, or {other}"
    if rate > vehicle.max_body_rate_rad_s:
        raise BadRobot(f"--j-max {j_max:g} m/s^3 with --a-max {a_max:g} may ask the {vehicle.name} to turn at "
                       f"{rate:.3g} rad/s (j / (g - a)), more than its {vehicle.max_body_rate_rad_s:g} rad/s; {can}")
    raise BadRobot(f"--j-max {j_max:g} m/s^3 with --a-max {a_max:g} may step the {vehicle.name}'s body rate by "
                   f"{step:.3g} rad/s, which its rotors take {step / alpha:.2g} s to make (at {alpha:.3g} rad/s^2), "
                   f"longer than the {SATURATION_MOMENT_S:g} s of saturation a flight may have; {can}")


ROBOTS = {"point": PointRobot(), "quadrotor": Quadrotor()}


def _given(value, default) -> bool:
    return (tuple(value) if isinstance(value, (list, tuple)) else value) != default


def robot_kind(name: str):
    """The kind of robot called ``name``; BadRobot for an unknown one."""
    if name not in ROBOTS:
        raise BadRobot(f"--robot must be one of {', '.join(ROBOTS)}, got {name!r}")
    return ROBOTS[name]
