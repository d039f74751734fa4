"""A quadrotor's physical parameters: the Crazyflie 2.x by default, or any vehicle from JSON.

The default numbers are the Crazyflie 2.x's published ones (mass, arm, thrust and torque
coefficients in N/rpm^2 and N m/rpm^2, thrust-to-weight, inertia, drag). Everything derived
from them (rotor speeds in rad/s, the rotor positions of the X frame, the allocation of thrust
and moments to rotors) is computed here, once, for the controller and the physics alike.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property
from pathlib import Path

import numpy as np

from maps.files import UserFileError, parse_json, read_user_text

GRAVITY_M_S2 = 9.81
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
MAX_VEHICLE_BYTES = 1024 ** 2


class VehicleError(ValueError):
    """A vehicle file or parameter that cannot describe a flyable quadrotor (one line)."""


@dataclass(frozen=True)
class Vehicle:
    """A quadrotor in X configuration, rotors on the body x-y plane at 45, 135, 225 and 315
    degrees, spinning alternately (rotor 1 clockwise seen from above).

    ``radius_m``: the collision sphere enclosing frame and rotors (arm + rotor radius +
    margin), the shape PyBullet's contacts use; ``tracking_margin_m``: what the default
    ``--clearance`` adds to it for tracking error. ``motor_time_constant_s``: first-order lag
    of a rotor's speed behind its command.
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

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "name":
                if not isinstance(value, str) or not value.strip():
                    raise VehicleError("vehicle name must be a non-empty string")
                continue
            values = value if f.name == "inertia_kg_m2" else (value,)
            if f.name == "inertia_kg_m2" and (not isinstance(value, (tuple, list)) or len(value) != 3):
                raise VehicleError("inertia_kg_m2 must be three numbers (the diagonal, kg m^2)")
            for v in values:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise VehicleError(f"vehicle {f.name} must be a finite number, got {v!r}")
                lowest = 0.0 if f.name in ("drag_xy_kg_per_rad", "drag_z_kg_per_rad", "tracking_margin_m") else None
                if (lowest is None and v <= 0) or (lowest is not None and v < lowest):
                    raise VehicleError(f"vehicle {f.name} must be {'>= 0' if lowest is not None else '> 0'}, got {v!r}")
        object.__setattr__(self, "inertia_kg_m2", tuple(float(v) for v in self.inertia_kg_m2))
        if self.thrust_to_weight <= 1.0:
            raise VehicleError(f"vehicle thrust_to_weight must be > 1 (it could not hover), got {self.thrust_to_weight!r}")
        if self.radius_m < self.arm_m:
            raise VehicleError(f"vehicle radius_m {self.radius_m:g} must enclose the arms ({self.arm_m:g} m)")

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
    def max_rotor_thrust_n(self) -> float:
        return self.thrust_to_weight * self.weight_n / 4.0

    @property
    def max_rotor_speed(self) -> float:
        """rad/s."""
        return math.sqrt(self.max_rotor_thrust_n / self.kf)

    @property
    def hover_rotor_speed(self) -> float:
        """rad/s."""
        return math.sqrt(self.weight_n / 4.0 / self.kf)

    @cached_property
    def rotor_positions(self) -> np.ndarray:
        """(4, 3) m in the body frame."""
        angles = math.pi / 4 + np.arange(4) * math.pi / 2
        return np.column_stack([self.arm_m * np.cos(angles), self.arm_m * np.sin(angles), np.zeros(4)])

    @cached_property
    def spin(self) -> np.ndarray:
        """(4,) the sign of each rotor's reaction torque about body z."""
        return np.array([1.0, -1.0, 1.0, -1.0])

    @cached_property
    def allocation(self) -> np.ndarray:
        """(4, 4): [total thrust N, Mx, My, Mz N m] = allocation @ rotor thrusts (N)."""
        p = self.rotor_positions
        return np.vstack([np.ones(4), p[:, 1], -p[:, 0], self.spin * self.km / self.kf])

    @cached_property
    def allocation_inverse(self) -> np.ndarray:
        return np.linalg.inv(self.allocation)

    @property
    def inertia(self) -> np.ndarray:
        return np.diag(self.inertia_kg_m2)

    def describe(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def outline(self, rotation: np.ndarray, position: np.ndarray, scale: float = 1.0) -> list[np.ndarray]:
        """Polylines (each (N, 3), world metres) that draw the vehicle at an attitude
        (``rotation``, body to world) and ``position``, ``scale`` times its size: the two arms
        and the four rotor discs (radius ``radius_m - arm_m``)."""
        R = np.asarray(rotation, dtype=float).reshape(3, 3)
        p = np.asarray(position, dtype=float).reshape(3)
        rotors = self.rotor_positions
        ring = np.linspace(0.0, 2.0 * math.pi, 17)
        disc = max(self.radius_m - self.arm_m, 0.3 * self.arm_m)
        shapes = [rotors[[0, 2]], rotors[[1, 3]]]
        shapes += [c + disc * np.column_stack([np.cos(ring), np.sin(ring), np.zeros_like(ring)]) for c in rotors]
        return [p + scale * (shape @ R.T) for shape in shapes]


CRAZYFLIE = Vehicle()


def load_vehicle(path: str | Path) -> Vehicle:
    """A vehicle from a JSON object of ``Vehicle`` fields (missing ones: the Crazyflie's).
    Raises VehicleError with one line for anything else."""
    try:
        data = parse_json(read_user_text(path, MAX_VEHICLE_BYTES, "vehicle file"), str(path))
    except UserFileError as exc:
        raise VehicleError(str(exc)) from None
    if not isinstance(data, dict):
        raise VehicleError(f"{path}: a vehicle file is a JSON object of parameters")
    known = {f.name for f in fields(Vehicle)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise VehicleError(f"{path}: unknown vehicle parameter {unknown[0]!r} (known: {', '.join(sorted(known))})")
    if "inertia_kg_m2" in data and isinstance(data["inertia_kg_m2"], list):
        data["inertia_kg_m2"] = tuple(data["inertia_kg_m2"])
    try:
        return Vehicle(**data)
    except VehicleError as exc:
        raise VehicleError(f"{path}: {exc}") from None
