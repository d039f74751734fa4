"""The kinds of robot a run executes its trajectory with, by ``--robot`` name.

``point``: the kinematic check alone (the rollout). ``quadrotor``: the same, and the trajectory
flown by a vehicle in PyBullet's physics (``sim.motion.flight``). A kind says what it needs
before planning (``setup``: checked options, or None) and what clearance its paths keep; the
fly stage (``sim.stages.fly``) flies a setup that is not None.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from planners.problem import DEFAULT_CLEARANCE_M
from sim.motion.flight import FlightError, FlightParams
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
            check_flyable(vehicle, opts.a_max)
        sensing = SensorModel() if opts.sensing == "noisy" else None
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


def check_flyable(vehicle: Vehicle, a_max: float) -> None:
    """BadRobot when a trajectory within ``a_max`` (m/s^2, a bound on |a|) may ask ``vehicle``
    for more thrust than it may use: m |a + g| <= m (a_max + g) against THRUST_HEADROOM of its
    rotors' maximum, so no flight is started that must saturate its motors."""
    most = THRUST_HEADROOM * vehicle.max_rotor_thrust_n * vehicle.rotor_count
    need = vehicle.mass_kg * (a_max + GRAVITY_M_S2)
    if need <= most:
        return
    largest = math.floor((most / vehicle.mass_kg - GRAVITY_M_S2) * 100) / 100   # rounded down: flyable
    can = f"it can fly --a-max {largest:g} at most" if largest > 0 else "it cannot even hover with that headroom"
    raise BadRobot(f"--a-max {a_max:g} m/s^2 may ask the {vehicle.name} for {need:.3g} N of thrust (m |a + g|), more "
                   f"than the {THRUST_HEADROOM:.0%} of its {most / THRUST_HEADROOM:.3g} N a trajectory may use (the "
                   f"rest is the controller's); {can}")


ROBOTS = {"point": PointRobot(), "quadrotor": Quadrotor()}


def _given(value, default) -> bool:
    return (tuple(value) if isinstance(value, (list, tuple)) else value) != default


def robot_kind(name: str):
    """The kind of robot called ``name``; BadRobot for an unknown one."""
    if name not in ROBOTS:
        raise BadRobot(f"--robot must be one of {', '.join(ROBOTS)}, got {name!r}")
    return ROBOTS[name]
