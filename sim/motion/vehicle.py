"""What a flown vehicle is: the ``Vehicle`` protocol, and ``Multirotor``, its implementation for
any rotor count (the Crazyflie 2.x X quadrotor by default, or any vehicle from JSON).

The default numbers are the Crazyflie 2.x's published ones (mass, arm, thrust and torque
coefficients in N/rpm^2 and N m/rpm^2, thrust-to-weight, inertia, drag). Everything derived
from them (rotor speeds in rad/s, the rotor positions of its frame, the allocation of thrust
and moments to rotors and the mixer that inverts it) is computed here, once, for the controller
and the physics alike. The frame (where the rotors sit, which way they spin) is one module of
``sim.motion.frames``, named by ``frame``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from maps.files import MissingFileError, UserFileError, parse_json, read_user_text
from sim.motion.frames import frames

GRAVITY_M_S2 = 9.81
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
MAX_VEHICLE_BYTES = 1024 ** 2


@runtime_checkable
class Vehicle(Protocol):
    """What the physics (``sim.motion.flight``), a controller (``sim.motion.control``) and the
    pictures read of a vehicle (SI units: kg, m, s, N, rad/s)."""

    name: str
    mass_kg: float
    radius_m: float                 # the collision sphere: the shape PyBullet's contacts use
    tracking_margin_m: float        # what the default --clearance adds to the radius
    motor_time_constant_s: float
    drag_xy_kg_per_rad: float
    drag_z_kg_per_rad: float
    prop_radius_m: float            # for the ground effect (--ground-effect)
    ground_effect_coefficient: float
    quadratic_drag_n_per_m2_s2: tuple   # body x, y, z (--quadratic-drag)
    max_body_rate_rad_s: float      # the fastest rotation it may be asked for
    sensors: dict                   # its sensors' noise (sim.motion.sensing.SensorModel fields)

    @property
    def rotor_count(self) -> int: ...
    @property
    def inertia(self) -> np.ndarray: ...            # (3, 3) kg m^2
    @property
    def kf(self) -> float: ...                      # thrust per (rad/s)^2, N
    @property
    def km(self) -> float: ...                      # reaction torque per (rad/s)^2, N m
    @property
    def max_rotor_speed(self) -> float: ...
    @property
    def hover_rotor_speed(self) -> float: ...
    @property
    def max_rotor_thrust_n(self) -> float: ...
    @property
    def rotor_positions(self) -> np.ndarray: ...    # (N, 3) body frame, m
    @property
    def spin(self) -> np.ndarray: ...               # (N,) sign of each rotor's reaction torque about body z
    @property
    def allocation(self) -> np.ndarray: ...         # (4, N): [thrust, Mx, My, Mz] = allocation @ rotor thrusts

    def mix(self, wrench: np.ndarray) -> np.ndarray: ...    # (4,) -> rotor thrusts (N,), unclipped
    def outline(self, rotation: np.ndarray, position: np.ndarray, scale: float = 1.0) -> list: ...
    def describe(self) -> dict: ...


class VehicleError(ValueError):
    """A vehicle file or parameter that cannot describe a flyable quadrotor (one line)."""


@dataclass(frozen=True)
class Multirotor:
    """A multirotor (a ``Vehicle``): ``frame`` names where its rotors sit and how they spin
    (``sim.motion.frames``; ``quad_x``, the Crazyflie's X, by default), ``arm_m`` their distance
    from the centre.

    ``radius_m``: the collision sphere enclosing frame and rotors (arm + rotor radius +
    margin), the shape PyBullet's contacts use; ``tracking_margin_m``: what the default
    ``--clearance`` adds to it for tracking error. ``motor_time_constant_s``: first-order lag
    of a rotor's speed behind its command; ``thrust_to_weight``: all rotors at full speed
    against the weight.
    """

    name: str = "crazyflie2"
    mass_kg: float = 0.027
    arm_m: float = 0.0397
    thrust_coefficient_n_per_rpm2: float = 3.16e-10
    torque_coefficient_nm_per_rpm2: float = 7.94e-12
    thrust_to_weight: float = 2.25
    inertia_kg_m2: tuple = (1.4e-5, 1.4e-5, 2.17e-5)
    drag_xy_kg_per_rad: float = 9.1785e-7
    drag_z_kg_per_rad: float = 10.311e-7
    motor_time_constant_s: float = 0.005
    radius_m: float = 0.065         # 0.0397 arm + 0.0225 rotor (45 mm propeller) + 3 mm
    tracking_margin_m: float = 0.05
    frame: str = "quad_x"
    # the optional aerodynamics (--ground-effect, --quadratic-drag): gym-pybullet-drones' cf2x.urdf
    # propeller radius and ground-effect coefficient, RotorPy's Crazyflie parasitic drag
    prop_radius_m: float = 0.0231348
    ground_effect_coefficient: float = 11.36859
    quadratic_drag_n_per_m2_s2: tuple = (0.5e-2, 0.5e-2, 1e-2)
    # the fastest rotation it can measure (its BMI088 gyroscope's range, 2000 deg/s): no flight
    # may ask for more (``sim.robots.check_flyable``)
    max_body_rate_rad_s: float = 34.9
    # its sensors' noise for --sensing noisy: fields of sim.motion.sensing.SensorModel (missing
    # ones: that model's defaults, the Crazyflie's IMU and a motion-capture fix)
    sensors: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("name", "frame"):
                if not isinstance(value, str) or not value.strip():
                    raise VehicleError(f"vehicle {f.name} must be a non-empty string")
                continue
            if f.name == "sensors":
                if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
                    raise VehicleError("vehicle sensors must be a JSON object of sensor model parameters")
                continue
            triple = f.name in ("inertia_kg_m2", "quadratic_drag_n_per_m2_s2")
            values = value if triple else (value,)
            if triple and (not isinstance(value, (tuple, list)) or len(value) != 3):
                raise VehicleError(f"{f.name} must be three numbers (body x, y, z)")
            for v in values:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise VehicleError(f"vehicle {f.name} must be a finite number, got {v!r}")
                lowest = 0.0 if f.name in ("drag_xy_kg_per_rad", "drag_z_kg_per_rad", "tracking_margin_m",
                                           "ground_effect_coefficient", "quadratic_drag_n_per_m2_s2") else None
                if (lowest is None and v <= 0) or (lowest is not None and v < lowest):
                    raise VehicleError(f"vehicle {f.name} must be {'>= 0' if lowest is not None else '> 0'}, got {v!r}")
        object.__setattr__(self, "inertia_kg_m2", tuple(float(v) for v in self.inertia_kg_m2))
        object.__setattr__(self, "quadratic_drag_n_per_m2_s2", tuple(float(v) for v in self.quadratic_drag_n_per_m2_s2))
        if self.thrust_to_weight <= 1.0:
            raise VehicleError(f"vehicle thrust_to_weight must be > 1 (it could not hover), got {self.thrust_to_weight!r}")
        if self.radius_m < self.arm_m:
            raise VehicleError(f"vehicle radius_m {self.radius_m:g} must enclose the arms ({self.arm_m:g} m)")
        if self.frame not in frames():
            raise VehicleError(f"unknown vehicle frame {self.frame!r} (known: {', '.join(sorted(frames()))})")
        if np.linalg.matrix_rank(self.allocation) < 4:
            raise VehicleError(f"the {self.frame} frame cannot command thrust and all three moments")

    # -- derived, SI units -------------------------------------------------------------
    @property
    def kf(self) -> float:
        """Thrust coefficient, N / (rad/s)^2."""
        return self.thrust_coefficient_n_per_rpm2 / RPM_TO_RAD_S ** 2

    @property
    def km(self) -> float:
        """Torque coefficient, N m / (rad/s)^2."""
        return self.torque_coefficient_nm_per_rpm2 / RPM_TO_RAD_S ** 2

    @property
    def weight_n(self) -> float:
        return self.mass_kg * GRAVITY_M_S2

    @property
    def rotor_count(self) -> int:
        return len(self.spin)

    @property
    def max_rotor_thrust_n(self) -> float:
        return self.thrust_to_weight * self.weight_n / self.rotor_count

    @property
    def max_rotor_speed(self) -> float:
        """rad/s."""
        return math.sqrt(self.max_rotor_thrust_n / self.kf)

    @property
    def hover_rotor_speed(self) -> float:
        """rad/s."""
        return math.sqrt(self.weight_n / self.rotor_count / self.kf)

    @cached_property
    def _layout(self) -> tuple[np.ndarray, np.ndarray]:
        positions, spin = frames()[self.frame].layout(self.arm_m)
        return np.asarray(positions, dtype=float).reshape(-1, 3), np.asarray(spin, dtype=float).reshape(-1)

    @property
    def rotor_positions(self) -> np.ndarray:
        """(N, 3) m in the body frame."""
        return self._layout[0]

    @property
    def spin(self) -> np.ndarray:
        """(N,) the sign of each rotor's reaction torque about body z."""
        return self._layout[1]

    @cached_property
    def allocation(self) -> np.ndarray:
        """(4, N): [total thrust N, Mx, My, Mz N m] = allocation @ rotor thrusts (N)."""
        p = self.rotor_positions
        return np.vstack([np.ones(len(p)), p[:, 1], -p[:, 0], self.spin * self.km / self.kf])

    @cached_property
    def _mixer(self) -> np.ndarray:
        """(N, 4): the least-norm rotor thrusts giving a wrench (the inverse for four rotors)."""
        return np.linalg.pinv(self.allocation)

    def mix(self, wrench: np.ndarray) -> np.ndarray:
        """Rotor thrusts (N,) N for a wrench [thrust N, Mx, My, Mz N m] (not yet clipped)."""
        return self._mixer @ np.asarray(wrench, dtype=float)

    @property
    def inertia(self) -> np.ndarray:
        return np.diag(self.inertia_kg_m2)

    def describe(self) -> dict:
        return {f.name: dict(getattr(self, f.name)) if f.name == "sensors" else getattr(self, f.name)
                for f in fields(self)}

    def outline(self, rotation: np.ndarray, position: np.ndarray, scale: float = 1.0) -> list[np.ndarray]:
        """Polylines (each (N, 3), world metres) that draw the vehicle at an attitude
        (``rotation``, body to world) and ``position``, ``scale`` times its size: an arm from
        the centre to each rotor and the rotor discs (radius ``radius_m - arm_m``)."""
        R = np.asarray(rotation, dtype=float).reshape(3, 3)
        p = np.asarray(position, dtype=float).reshape(3)
        rotors = self.rotor_positions
        ring = np.linspace(0.0, 2.0 * math.pi, 17)
        disc = max(self.radius_m - self.arm_m, 0.3 * self.arm_m)
        shapes = [np.vstack([np.zeros(3), r]) for r in rotors]
        shapes += [c + disc * np.column_stack([np.cos(ring), np.sin(ring), np.zeros_like(ring)]) for c in rotors]
        return [p + scale * (shape @ R.T) for shape in shapes]


CRAZYFLIE = Multirotor()


def load_vehicle(path: str | Path) -> Multirotor:
    """A vehicle from a JSON object of ``Multirotor`` fields (missing ones: the Crazyflie's;
    ``"frame"`` names one of ``sim.motion.frames``).
    Raises VehicleError with one line for anything else."""
    try:
        data = parse_json(read_user_text(path, MAX_VEHICLE_BYTES, "vehicle file"), str(path))
    except MissingFileError:
        raise VehicleError(f"{path}: no such vehicle file") from None
    except UserFileError as exc:
        raise VehicleError(str(exc)) from None
    if not isinstance(data, dict):
        raise VehicleError(f"{path}: a vehicle file is a JSON object of parameters")
    known = {f.name for f in fields(Multirotor)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise VehicleError(f"{path}: unknown vehicle parameter {unknown[0]!r} (known: {', '.join(sorted(known))})")
    if "inertia_kg_m2" in data and isinstance(data["inertia_kg_m2"], list):
        data["inertia_kg_m2"] = tuple(data["inertia_kg_m2"])
    try:
        return Multirotor(**data)
    except VehicleError as exc:
        raise VehicleError(f"{path}: {exc}") from None
