"""A flown vehicle's controller: the ``Controller`` protocol, and ``SE3Controller``, geometric
tracking control on SE(3) for a multirotor (Lee, Leok & McClamroch, 2010), with the reference's
acceleration as thrust feedforward and its jerk as body-rate feedforward (Mellinger & Kumar,
2011). The heading is the reference's ``yaw`` (0 unless the flight follows the direction of
travel), its rate fed forward.

A controller sees a ``State`` (what it believes the vehicle's state to be) and a ``Reference``
(where the trajectory wants it), and gives a ``Command``: rotor thrusts, already clipped to
what the rotors can do. The vehicle's mixer (``Vehicle.mix``) turns a wrench into rotor thrusts
for any rotor count.

Two additions for a real vehicle in real air: the body drag that still air would give at the
reference velocity is fed forward, and a disturbance observer (the measured acceleration, from
successive velocities, minus what the last command asked for, low-passed with ``observer_s``)
cancels wind and model error; a small integral, run only while the error is small, removes what
is left.

Gains are natural frequencies and damping in disguise: position kp (1/s^2) and kv (1/s) per
axis; attitude kr (1/s^2) and kw (1/s), multiplied by the inertia so they do not depend on the
vehicle's size. The commanded rotor thrusts go through the vehicle's saturation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim.motion.vehicle import GRAVITY_M_S2, Vehicle

E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class ControlGains:
    """Position ``kp`` (1/s^2), ``kv`` (1/s) and ``ki`` (1/s^3) per axis (x, y, z); attitude
    ``kr`` (1/s^2) and ``kw`` (1/s), scaled by the inertia. The integral rejects steady wind."""

    kp: tuple = (8.0, 8.0, 16.0)
    kv: tuple = (5.0, 5.0, 8.0)
    kr: float = 500.0
    kw: float = 45.0
    ki: tuple = (2.0, 2.0, 4.0)         # integral of the position error, 1/s^3
    integral_limit_m_s: float = 0.5     # |ki * integral| per axis, m/s^2 (anti-windup)
    integrate_within_m: float = 0.05    # the integral runs only while the error is below this per axis, m
    observer_s: float = 0.05            # time constant of the disturbance observer, s (0: none)


@dataclass
class Command:
    """One control step's output: rotor thrusts (N,) N after saturation, whether any was
    clipped, and the desired attitude's rotation matrix (3, 3)."""

    thrusts: np.ndarray
    saturated: bool
    attitude: np.ndarray


@dataclass(frozen=True)
class State:
    """A vehicle's state as the controller sees it: position ``p`` (3,) m, velocity ``v`` (3,)
    m/s, attitude ``R`` (3, 3) body to world, body rates ``w`` (3,) rad/s, and its rotors'
    speeds summed (rad/s, for the drag still air would give)."""

    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    w: np.ndarray
    rotor_speed_sum: float = 0.0


@dataclass(frozen=True)
class Reference:
    """Where the trajectory wants the vehicle: position ``p`` (m), velocity ``v`` (m/s),
    acceleration ``a`` (m/s^2) and jerk ``j`` (m/s^3), each (3,); its heading ``yaw`` (rad,
    body x from world x about world z) and the heading's rate ``yaw_rate`` (rad/s)."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    yaw: float = 0.0
    yaw_rate: float = 0.0


class Controller(Protocol):
    """Rotor thrusts from a state and a reference, every control period."""

    def command(self, state: State, ref: Reference, dt: float) -> Command:
        """``dt``: seconds since the last command (0 at the first)."""


def _cross(a, b) -> np.ndarray:
    """np.cross for two 3-vectors, without its per-call overhead (this runs every control step)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def norm3(v: np.ndarray) -> float:
    """np.linalg.norm of a vector: its own arithmetic (the square root of the vector's dot with
    itself), without its per-call overhead (this too runs every control or physics step)."""
    return math.sqrt(float(v @ v))


def _vee(m: np.ndarray) -> np.ndarray:
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


class SE3Controller:
    """Geometric tracking on SE(3) (a ``Controller``): rotor thrusts from the state and a
    reference (position, velocity, acceleration, jerk)."""

    def __init__(self, vehicle: Vehicle, gains: ControlGains = ControlGains()):
        self.vehicle = vehicle
        self.gains = gains
        self._kp = np.asarray(gains.kp, dtype=float)
        self._kv = np.asarray(gains.kv, dtype=float)
        self._ki = np.asarray(gains.ki, dtype=float)
        self._integral_max = gains.integral_limit_m_s / np.maximum(self._ki, 1e-12)   # per axis
        self._J = vehicle.inertia
        self._drag = np.array([vehicle.drag_xy_kg_per_rad, vehicle.drag_xy_kg_per_rad, vehicle.drag_z_kg_per_rad])
        self._integral = np.zeros(3)
        self._dist = np.zeros(3)          # estimated external acceleration (wind, model error), m/s^2
        self._last = None                 # (velocity, the acceleration the last command asked for)

    def command(self, state: State, ref: Reference, dt: float = 0.0) -> Command:
        """The still-air drag at the reference velocity is fed forward (from the rotors'
        summed speeds); ``dt`` drives the integral and the disturbance observer."""
        pos, vel, R, omega_body = state.p, state.v, state.R, state.w
        ref_p, ref_v, ref_a, ref_j, rotor_speed_sum = ref.p, ref.v, ref.a, ref.j, state.rotor_speed_sum
        veh = self.vehicle
        m = veh.mass_kg
        err = pos - ref_p
        small = np.abs(err) < self.gains.integrate_within_m     # conditional integration: no wind-up on a step
        top = self._integral_max
        self._integral = np.minimum(np.maximum(self._integral + np.where(small, err, 0.0) * dt, -top), top)
        drag = rotor_speed_sum * (R @ (self._drag * (R.T @ ref_v)))
        if self._last is not None and dt > 0 and self.gains.observer_s > 0:
            # disturbance observer: the measured acceleration minus what the last command asked for
            seen = (vel - self._last[0]) / dt - self._last[1]
            self._dist += min(1.0, dt / self.gains.observer_s) * (seen - self._dist)
        force = m * (-self._kp * err - self._kv * (vel - ref_v) - self._ki * self._integral + ref_a
                     + GRAVITY_M_S2 * E3 - self._dist) + drag
        norm = norm3(force)
        if norm < 1e-9:
            force, norm = m * 1e-3 * E3, m * 1e-3      # free fall asked: keep a defined attitude
        b3 = force / norm
        cy, sy = math.cos(ref.yaw), math.sin(ref.yaw)
        b2 = _cross(b3, np.array([cy, sy, 0.0]))      # body x toward the heading, in the thrust's plane
        if norm3(b2) < 1e-6:                          # thrust along the heading: take it from its normal
            b2 = _cross(b3, np.array([-sy, cy, 0.0]))
        b2 /= norm3(b2)
        b1 = _cross(b2, b3)
        Rd = np.array([b1, b2, b3]).T
        thrust = float(force @ R[:, 2])
        self._last = (np.array(vel, dtype=float), (thrust * R[:, 2] - drag) / m - GRAVITY_M_S2 * E3)
        # body rates the reference's jerk asks for (the thrust direction's rate of change)
        h = m / norm * (ref_j - float(b3 @ ref_j) * b3)
        omega_d = np.array([-float(h @ b2), float(h @ b1), ref.yaw_rate * float(b3[2])])
        e_r = 0.5 * _vee(Rd.T @ R - R.T @ Rd)
        e_w = omega_body - R.T @ Rd @ omega_d
        J = self._J
        moment = J @ (-self.gains.kr * e_r - self.gains.kw * e_w) + _cross(omega_body, J @ omega_body)
        wanted = veh.mix(np.array([thrust, *moment]))
        thrusts = np.clip(wanted, 0.0, veh.max_rotor_thrust_n)
        return Command(thrusts, bool(np.any(np.abs(thrusts - wanted) > 1e-12)), Rd)
