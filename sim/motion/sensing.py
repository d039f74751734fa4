"""Simulated sensors and the estimator a flight's controller flies on (``--sensing noisy``).

Sensors, drawn from a seeded ``numpy.random.Generator``:
- an IMU read at every physics step: the gyroscope (body rates plus a constant bias plus white
  noise) and the accelerometer (the specific force the rotors and the drag apply, in the body
  frame, plus a constant bias plus white noise); the noise per sample is the density times the
  square root of the rate, the biases are drawn once per flight;
- a fix at ``fix_hz`` (a motion-capture system): position and attitude with white noise.

The estimator: the attitude is the gyroscope's integral, pulled toward each attitude fix by
``attitude_gain`` (a complementary filter); position and velocity are a Kalman filter driven
by the accelerometer rotated into the world by that attitude (gravity added back) and
corrected by each position fix. The controller reads the estimate and the measured rates;
the physics, the contacts and the loading of boxes stay with the true state.

Defaults: the Crazyflie 2.x's IMU (Bosch BMI088: accelerometer 175 ug/sqrt(Hz), gyroscope
0.014 deg/s/sqrt(Hz); biases left after calibration 0.02 m/s^2 and 0.002 rad/s) and a
motion-capture fix at 100 Hz (1 mm, 0.5 deg).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.motion.control import State
from sim.motion.vehicle import GRAVITY_M_S2

SENSING_KINDS = ("ideal", "noisy")
NOISE_BATCH = 4096       # IMU noise samples drawn at once


@dataclass(frozen=True)
class SensorModel:
    """Noise of the simulated sensors (SI units) and the estimator's tuning: densities per
    sqrt(Hz), biases' standard deviations, the fix's rate and noise; ``process_accel`` is the
    filter's unmodelled acceleration (m/s^2/sqrt(Hz): the biases and the attitude error)."""

    accel_density: float = 175e-6 * GRAVITY_M_S2
    gyro_density: float = math.radians(0.014)
    accel_bias: float = 0.02
    gyro_bias: float = 0.002
    fix_hz: float = 100.0
    fix_position_m: float = 0.001
    fix_attitude_rad: float = math.radians(0.5)
    attitude_gain: float = 0.2
    process_accel: float = 0.3

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            v = getattr(self, name)
            lowest_ok = name in ("accel_bias", "gyro_bias", "accel_density", "gyro_density", "fix_position_m",
                                 "fix_attitude_rad")   # 0: that noise off
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0 or (v == 0 and not lowest_ok):
                raise ValueError(f"sensor {name} must be a finite number {'>= 0' if lowest_ok else '> 0'}, got {v!r}")
        if self.attitude_gain > 1:
            raise ValueError(f"sensor attitude_gain must be at most 1, got {self.attitude_gain!r}")

    @staticmethod
    def of(values: dict, source: str = "vehicle sensors") -> "SensorModel":
        """The model with ``values`` (field names to numbers) over the defaults; ValueError
        naming ``source`` for an unknown name or a bad value."""
        unknown = sorted(set(values) - set(SensorModel.__dataclass_fields__))
        if unknown:
            raise ValueError(f"{source}: unknown sensor parameter {unknown[0]!r} (known: "
                             f"{', '.join(SensorModel.__dataclass_fields__)})")
        try:
            return SensorModel(**values)
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None

    def describe(self) -> dict:
        return {"kind": "noisy", **{k: getattr(self, k) for k in self.__dataclass_fields__}}


def _exp(w: np.ndarray) -> np.ndarray:
    """The rotation matrix of the rotation vector ``w`` (rad), Rodrigues' formula."""
    a = float(np.linalg.norm(w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if a < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + math.sin(a) / a * K + (1.0 - math.cos(a)) / (a * a) * (K @ K)


def _log(R: np.ndarray) -> np.ndarray:
    """The rotation vector (rad) of the rotation matrix ``R``."""
    c = max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0))
    a = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return 0.5 * v if a < 1e-9 else a / (2.0 * math.sin(a)) * v


def _orthonormal(R: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(R)
    return u @ vt


class Estimator:
    """The noisy sensors and the filter of one flight (see the module docstring). ``dt``: the
    physics step (s); ``rng``: the sensors' randomness."""

    def __init__(self, model: SensorModel, dt: float, rng: np.random.Generator, start: State):
        self.model, self.dt, self.rng = model, dt, rng
        rate = 1.0 / dt
        self._sa, self._sg = model.accel_density * math.sqrt(rate), model.gyro_density * math.sqrt(rate)
        self._ba, self._bg = rng.normal(0.0, model.accel_bias, 3), rng.normal(0.0, model.gyro_bias, 3)
        self.fix_every = max(1, int(round(rate / model.fix_hz)))
        self.p, self.v, self.R = start.p.copy(), start.v.copy(), start.R.copy()
        self.w = start.w.copy()
        self.P = np.diag([model.fix_position_m ** 2, 0.01 ** 2])     # per axis: position, velocity
        q = model.process_accel ** 2
        self._F = np.array([[1.0, dt], [0.0, 1.0]])
        self._Q = q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
        self.steps = 0

    def step(self, true: State, specific_force_world: np.ndarray) -> None:
        """One physics step of IMU readings on the ``true`` state and the specific force (m/s^2,
        world frame) the physics applied; a fix every ``fix_every`` steps."""
        rng, dt = self.rng, self.dt
        if self.steps % NOISE_BATCH == 0:      # drawn in batches: one call per thousands of steps
            self._noise = rng.normal(0.0, 1.0, (NOISE_BATCH, 2, 3))
        noise = self._noise[self.steps % NOISE_BATCH]
        gyro = true.w + self._bg + self._sg * noise[0]
        accel = true.R.T @ specific_force_world + self._ba + self._sa * noise[1]
        self.w = gyro
        self.R = self.R @ _exp(gyro * dt)
        a = self.R @ accel - np.array([0.0, 0.0, GRAVITY_M_S2])
        self.p = self.p + self.v * dt + 0.5 * a * dt * dt
        self.v = self.v + a * dt
        self.P = self._F @ self.P @ self._F.T + self._Q
        self.steps += 1
        if self.steps % self.fix_every == 0:
            self._fix(true)

    def _fix(self, true: State) -> None:
        m, rng = self.model, self.rng
        z = true.p + rng.normal(0.0, m.fix_position_m, 3)
        s = self.P[0, 0] + m.fix_position_m ** 2
        gain = self.P[:, 0] / s                                   # (2,): the same for every axis
        innovation = z - self.p
        self.p = self.p + gain[0] * innovation
        self.v = self.v + gain[1] * innovation
        self.P = self.P - np.outer(gain, self.P[0, :])
        fix_R = true.R @ _exp(rng.normal(0.0, m.fix_attitude_rad, 3))
        self.R = _orthonormal(self.R @ _exp(m.attitude_gain * _log(self.R.T @ fix_R)))

    def state(self, rotor_speed_sum: float) -> State:
        """What the controller reads: the estimate, and the measured body rates."""
        return State(self.p.copy(), self.v.copy(), self.R.copy(), self.w.copy(), rotor_speed_sum)


def attitude_error_deg(R_est: np.ndarray, R_true: np.ndarray) -> float:
    """The angle (degrees) between two attitudes."""
    return math.degrees(float(np.linalg.norm(_log(R_est.T @ R_true))))
