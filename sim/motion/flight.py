"""Fly a timed trajectory with a rigid-body quadrotor stepped by PyBullet's physics.

Every physics step (``physics_hz``) applies, in the world frame, the four rotor thrusts along
the body z axis and their moments, the rotors' reaction torque about body z, and the body drag
``-(sum of rotor speeds) * R diag(dxy, dxy, dz) R^T (v - wind)``; PyBullet adds gravity and
integrates. Rotor speeds follow their commands with a first-order lag and saturate at the
vehicle's maximum. The controller (``sim.motion.control``) runs every ``1 / control_hz`` s on the
state PyBullet reports. The vehicle is a sphere of ``Vehicle.radius_m``, a real collision
body among the map's boxes near the reference (static bodies, true size): PyBullet's
``getContactPoints`` counts contacts at every step and ``getClosestPoints`` measures the
distance to the nearest boxes. Afterwards the flown positions are checked step to step by our
exact test against the boxes inflated by the radius.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from planners.collision import BoxChecker, segments_free_tree
from planners.geometry.boxtree import distance_to_boxes, overlapping_rows
from planners.geometry.world import world_tree
from sim.motion.control import ControlGains, Controller, Reference, SE3Controller, State, norm3
from sim.motion.sensing import Estimator, SensorModel, attitude_error_deg
from sim.motion.vehicle import CRAZYFLIE, GRAVITY_M_S2, Vehicle
from sim.motion.wind import Wind, WindModel
from sim.world import OwnedClient, quiet_stdio

with quiet_stdio():
    import pybullet

log = logging.getLogger(__name__)

STATE_COLUMNS = "t,x,y,z,qx,qy,qz,qw,vx,vy,vz,wx,wy,wz"   # then one rotor speed column per rotor


def flight_csv_header(rotors: int) -> str:
    """flight.csv's header for a vehicle of ``rotors`` rotors: the state, then w1 .. wN."""
    return STATE_COLUMNS + "".join(f",w{i + 1}" for i in range(rotors))


FLIGHT_CSV_HEADER = flight_csv_header(4)
JERK_STEP_S = 1e-4       # the reference's jerk: central difference of its exact acceleration
MAX_PHYSICS_STEPS = 20_000_000
# Saturated motors are a failed flight when they last longer than a moment: a rotor pinned at
# 0 or at its maximum for this long means the controller no longer commands the motion it
# needs (a single saturated control step in a sharp start is normal and recovers).
SATURATION_MOMENT_S = 0.1


EVERYWHERE = np.array([-np.inf, -np.inf, -np.inf, np.inf, np.inf, np.inf])   # a boundary that checks only boxes


class FlightError(ValueError):
    """Flight settings that cannot work (one line)."""


@dataclass(frozen=True)
class FlightParams:
    """``physics_hz`` (>= 500) and ``control_hz`` (>= 100, at most the physics rate): step
    rates; ``settle_s``: hover at the goal after the reference ends; ``query_m``: how far the
    PyBullet distance queries reach; ``load_m``: boxes within this of the reference are
    loaded as collision bodies before the flight, and at every control step those within this
    (plus what the vehicle can cover before the next step) of the flown state."""

    physics_hz: float = 1000.0
    control_hz: float = 200.0
    settle_s: float = 1.0
    query_m: float = 0.5
    load_m: float = 1.0
    gains: ControlGains = field(default_factory=ControlGains)
    yaw: str = "fixed"               # fixed: heading 0; follow: the direction of travel (``yaw_reference``)
    ground_effect: bool = False      # rotors near a surface below them give more thrust (``ground_effect``)
    quadratic_drag: bool = False     # the body's parasitic drag, -c_D |v| v in the body frame, beside the rotors'

    def __post_init__(self) -> None:
        for name, low in (("physics_hz", 500.0), ("control_hz", 100.0)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= low):
                raise FlightError(f"--{name.replace('_hz', '-rate')} must be a number >= {low:g} Hz, got {v}")
        if self.physics_hz > 100_000:
            raise FlightError(f"--physics-rate must be at most 100000 Hz, got {self.physics_hz:g}")
        if self.control_hz > self.physics_hz:
            raise FlightError(f"--control-rate ({self.control_hz:g} Hz) must not exceed --physics-rate "
                              f"({self.physics_hz:g} Hz)")
        if self.yaw not in ("fixed", "follow"):
            raise FlightError(f"--yaw must be fixed or follow, got {self.yaw!r}")

    @property
    def steps_per_control(self) -> int:
        return max(1, int(round(self.physics_hz / self.control_hz)))

    @property
    def control_hz_run(self) -> float:
        """The rate the controller really runs at: every ``steps_per_control`` physics steps
        (333.3 Hz for 300 Hz asked at 1000 Hz physics)."""
        return self.physics_hz / self.steps_per_control


@dataclass
class FlightResult:
    """The flown states, one row per physics step (``FLIGHT_CSV_HEADER``), and the report."""

    rows: np.ndarray
    reference: np.ndarray        # (T, 3) the reference position at each row's time
    report: dict
    vehicle: Vehicle = CRAZYFLIE  # the flown one (the physics' plant)

    @property
    def times(self) -> np.ndarray:
        return self.rows[:, 0]

    @property
    def positions(self) -> np.ndarray:
        return self.rows[:, 1:4]

    def rotations(self, rows=slice(None)) -> np.ndarray:
        """Body-to-world rotation matrices (T, 3, 3) of the chosen rows, from the quaternions."""
        x, y, z, w = self.rows[rows, 4:8].T
        return np.stack([np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)]),
                         np.column_stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)]),
                         np.column_stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])],
                        axis=2)

    @property
    def touched(self) -> bool:
        """PyBullet saw a contact, or the exact test found a flown step inside a box grown by the radius."""
        return self.report["contacts"] > 0 or self.report["exact_violations"] > 0

    @property
    def failed(self) -> bool:
        """The flight touched a box, left the boundary, left its certified tube or saturated
        its motors for longer than ``SATURATION_MOMENT_S`` (``report["failure"]`` says which)."""
        return self.report.get("failure") is not None

    @property
    def tracking_error(self) -> np.ndarray:
        return np.linalg.norm(self.positions - self.reference, axis=1)


def _world_torque_flag(client) -> int:
    """The flag that makes ``applyExternalTorque`` on a base act in the world frame: PyBullet
    versions have had WORLD_FRAME and LINK_FRAME swapped there (bullet3 #1949), so it is
    measured on a rotated probe body rather than assumed."""
    shape = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=0.1)
    body = client.createMultiBody(baseMass=1.0, baseCollisionShapeIndex=shape, basePosition=[0, 0, -1e4],
                                  baseOrientation=client.getQuaternionFromEuler([0.0, math.pi / 2, 0.0]))
    client.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0)
    client.setCollisionFilterGroupMask(body, -1, 0, 0)
    client.applyExternalTorque(body, -1, [1.0, 0.0, 0.0], pybullet.WORLD_FRAME)
    client.stepSimulation()
    omega = np.array(client.getBaseVelocity(body)[1])
    client.removeBody(body)
    return pybullet.WORLD_FRAME if abs(omega[0]) > abs(omega[2]) else pybullet.LINK_FRAME


def reference_states(trajectory, times):
    """The reference at ``times`` (s): positions, velocities and accelerations (T, 3), at rest
    at the end after the trajectory's duration."""
    times = np.asarray(times, dtype=float)
    end = float(trajectory.duration)
    p, v, a = trajectory.states(np.minimum(times, end))
    after = times >= end
    v[after] = 0.0
    a[after] = 0.0
    return p, v, a


def reference_jerk(trajectory, times) -> np.ndarray:
    """The reference's jerk (T, 3) at ``times`` (s): the central difference of the exact
    acceleration over JERK_STEP_S (one-sided at the ends), 0 after the end."""
    times = np.asarray(times, dtype=float)
    end = float(trajectory.duration)
    hi, lo = np.minimum(times + JERK_STEP_S, end), np.clip(times - JERK_STEP_S, 0.0, end)
    j = (trajectory.states(hi)[2] - trajectory.states(lo)[2]) / np.where(hi > lo, hi - lo, 1.0)[:, None]
    j[(hi <= lo) | (times >= end)] = 0.0
    return j


class _Rotors:
    """The rotors' speeds (rad/s): they follow their commands with a first-order lag and
    saturate at the vehicle's maximum."""

    def __init__(self, vehicle: Vehicle, dt: float):
        self.omega = np.full(vehicle.rotor_count, vehicle.hover_rotor_speed)
        self.target = self.omega.copy()
        self.lag = 1.0 - math.exp(-dt / vehicle.motor_time_constant_s)
        self.w_max = vehicle.max_rotor_speed
        self.drag = np.array([vehicle.drag_xy_kg_per_rad, vehicle.drag_xy_kg_per_rad, vehicle.drag_z_kg_per_rad])
        self.quadratic = np.asarray(vehicle.quadratic_drag_n_per_m2_s2, dtype=float)
        self.spin_km = vehicle.spin * vehicle.km
        self.kf = vehicle.kf                            # the vehicle's derived constants, once
        self.rp = vehicle.rotor_positions
        self.rp_x, self.rp_y = self.rp[:, 0], self.rp[:, 1]

    def command(self, squared_speeds: np.ndarray) -> bool:
        """Set the rotors' target speeds; whether any is beyond what the rotors can reach."""
        self.target = np.sqrt(squared_speeds)
        return bool(np.any(self.target > self.w_max))

    def advance(self) -> np.ndarray:
        # np.clip's own values, without its wrapper's cost (this runs every physics step)
        self.omega = np.minimum(np.maximum(self.omega + self.lag * (self.target - self.omega), 0.0), self.w_max)
        return self.omega


@dataclass
class _FlightLog:
    """What a flight counts as it goes: control steps and how many saturated, PyBullet contact
    steps and the first one's time, the closest PyBullet distance to a box."""

    controls: int = 0
    saturated: int = 0
    run: int = 0                  # saturated control steps in a row, now
    run_from: float = 0.0         # s, when that run began
    longest_run: int = 0          # the longest such run
    longest_from: float = 0.0     # s, when it began
    contact_steps: int = 0
    first_contact: float | None = None
    min_distance: float = math.inf

    def control(self, saturated: bool, t: float) -> None:
        """One control step at ``t`` s; ``saturated``: a rotor command was clipped."""
        self.controls += 1
        self.saturated += saturated
        self.run = self.run + 1 if saturated else 0
        if self.run == 1:
            self.run_from = t
        if self.run > self.longest_run:
            self.longest_run, self.longest_from = self.run, self.run_from

    def observe(self, world: "FlightWorld", near: list, t: float) -> None:
        cid, body = world._client._client, world.body
        if pybullet.getContactPoints(bodyA=body, physicsClientId=cid):
            self.contact_steps += 1
            if self.first_contact is None:
                self.first_contact = t
        for box in near:
            for pt in pybullet.getClosestPoints(body, box, world.params.query_m, physicsClientId=cid):
                self.min_distance = min(self.min_distance, pt[8])


class FlightWorld(OwnedClient):
    """A PyBullet physics world in metres owning its client: the map's boxes near a reference
    curve, and near the flown state as the flight goes (``load_reachable``), as static collision
    bodies, and one quadrotor body. Use as a context manager."""

    def __init__(self, world_map, reference_points: np.ndarray, vehicle: Vehicle, params: FlightParams,
                 plant: Vehicle | None = None):
        """``vehicle``: what the controller believes; ``plant``: what the physics simulates
        (default the same; a different one measures the controller's robustness)."""
        self.map = world_map
        self.vehicle = vehicle
        self.plant = plant or vehicle
        self.params = params
        self._reference_points = np.asarray(reference_points, dtype=float).reshape(-1, 3)
        super().__init__()

    def _build(self) -> None:
        c, ref = self._client, self._reference_points
        c.setGravity(0.0, 0.0, -GRAVITY_M_S2)
        c.setTimeStep(1.0 / self.params.physics_hz)
        c.setPhysicsEngineParameter(numSubSteps=0)
        self.torque_flag = _world_torque_flag(c)
        self.boxes, self.box_ids = np.zeros((0, 6)), []
        self._rows = np.zeros(len(world_tree(self.map).boxes) if len(self.map.blocks) else 0, dtype=bool)
        self._add(self._rows_near(ref, self.params.load_m + self.vehicle.radius_m))
        v = self.plant
        self._max_accel = v.max_rotor_thrust_n * v.rotor_count / v.mass_kg + GRAVITY_M_S2   # m/s^2, any direction
        shape = c.createCollisionShape(pybullet.GEOM_SPHERE, radius=v.radius_m)
        self.body = c.createMultiBody(baseMass=v.mass_kg, baseCollisionShapeIndex=shape,
                                      basePosition=ref[0].tolist())
        c.changeDynamics(self.body, -1, localInertiaDiagonal=np.diag(v.inertia).tolist(), linearDamping=0.0,
                         angularDamping=0.0, lateralFriction=0.5, restitution=0.0)

    def _rows_near(self, pts: np.ndarray, reach: float) -> np.ndarray:
        """Rows of the map's tree whose boxes come within ``reach`` m of the points (queried in
        runs of 64), not loaded yet."""
        if not len(self._rows):
            return np.zeros(0, dtype=np.int64)
        tree = world_tree(self.map)
        found = [overlapping_rows(tree, pts[i:i + 64].min(axis=0) - reach, pts[i:i + 64].max(axis=0) + reach)
                 for i in range(0, len(pts), 64)]
        rows = np.unique(np.concatenate(found))
        return rows[~self._rows[rows]]

    def _add(self, rows: np.ndarray) -> None:
        """Load the tree's boxes ``rows`` as static collision bodies."""
        if not len(rows):
            return
        c, boxes = self._client, world_tree(self.map).boxes[rows]
        for box in boxes:
            half = np.maximum((box[3:] - box[:3]) / 2.0, 1e-6)   # Bullet needs a positive extent
            col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half.tolist())
            self.box_ids.append(c.createMultiBody(baseMass=0, baseCollisionShapeIndex=col,
                                                  basePosition=((box[3:] + box[:3]) / 2.0).tolist()))
        self._rows[rows] = True
        self.boxes = np.vstack([self.boxes, boxes])

    def load_reachable(self, position: np.ndarray, velocity: np.ndarray, horizon_s: float) -> None:
        """Load every box the vehicle at ``position`` (m) moving at ``velocity`` (m/s) could reach
        within ``horizon_s`` (s, the time to the next call), at any acceleration the plant's
        rotors and gravity allow, with ``load_m`` to spare: so the engine sees each box before
        the vehicle can touch it, however far from the reference it strays."""
        reach = (self.plant.radius_m + self.params.load_m + norm3(np.asarray(velocity, dtype=float)) * horizon_s
                 + 0.5 * self._max_accel * horizon_s ** 2)
        self._add(self._rows_near(np.asarray(position, float).reshape(1, 3), reach))

    # -- the flight ---------------------------------------------------------------------
    def fly(self, trajectory, wind: WindModel = Wind(), progress=None, controller: Controller | None = None,
            sensing: SensorModel | None = None, seed: int = 0) -> FlightResult:
        """Fly ``trajectory`` (``duration`` s and ``states(times)`` -> positions, velocities,
        accelerations) from rest at its first point, then hover at its end for ``settle_s``.
        ``controller``: any ``Controller`` (default the SE(3) controller of ``vehicle``);
        ``sensing``: the controller flies on an estimate from these sensors (``sim.motion.sensing``,
        seeded by ``seed``) instead of the true state."""
        prm = self.params
        dt = 1.0 / prm.physics_hz
        horizon = float(trajectory.duration) + prm.settle_s
        n_steps = int(math.ceil(horizon * prm.physics_hz - 1e-9))
        if n_steps > MAX_PHYSICS_STEPS:
            raise FlightError(f"a {horizon:.1f} s flight at --physics-rate {prm.physics_hz:g} Hz needs {n_steps:.3g} "
                              f"steps (limit {MAX_PHYSICS_STEPS:.0e}); use a lower rate")
        k = prm.steps_per_control
        ctrl = controller if controller is not None else SE3Controller(self.vehicle, prm.gains)
        times = np.arange(n_steps + 1) * dt
        ref_p, ref_v, ref_a = reference_states(trajectory, times)
        ref_j = reference_jerk(trajectory, times[::k])
        yaw, yaw_rate = (yaw_reference(ref_v[::k], k * dt) if prm.yaw == "follow"
                         else (np.zeros(len(ref_j)), np.zeros(len(ref_j))))
        self._reset(ref_p[0], float(yaw[0]))
        rotors = _Rotors(self.plant, dt)
        rows = np.empty((n_steps + 1, 14 + self.plant.rotor_count))
        log = _FlightLog()
        t_wall = t_last = time.perf_counter()
        state = self._state(rotors.omega)
        self._log_row(rows[0], 0.0, state, rotors.omega)
        est = None if sensing is None else Estimator(sensing, dt, np.random.default_rng(seed), state)
        est_err = np.zeros((n_steps + 1, 2))     # position (m), attitude (deg)
        for n in range(n_steps):
            if n % k == 0:
                seen = state if est is None else est.state(state.rotor_speed_sum)
                cmd = ctrl.command(seen, Reference(ref_p[n], ref_v[n], ref_a[n], ref_j[n // k], float(yaw[n // k]),
                                                   float(yaw_rate[n // k])), k * dt)
                beyond = rotors.command(cmd.thrusts / self.vehicle.kf)   # the controller's belief of the rotors
                log.control(bool(cmd.saturated) or beyond, n * dt)      # clipped by it, or by the real rotors
                self.load_reachable(state.p, state.v, k * dt)
                near = self._near(state.p, prm.query_m + self.plant.radius_m)
            force = self._step(state, rotors, wind.at(n * dt))
            log.observe(self, near, (n + 1) * dt)
            state = self._state(rotors.omega)
            if est is not None:
                est.step(state, force / self.plant.mass_kg)
                est_err[n + 1] = norm3(est.p - state.p), attitude_error_deg(est.R, state.R)
            self._log_row(rows[n + 1], (n + 1) * dt, state, rotors.omega)
            if progress is not None and time.perf_counter() - t_last > 5.0:
                progress(f"flying: {(n + 1) * dt:.1f} of {horizon:.1f} s simulated ...")
                t_last = time.perf_counter()
        result = FlightResult(rows, ref_p, {}, self.plant)
        result.report = self._report(result, log, wind, time.perf_counter() - t_wall)
        result.report["sensing"] = {"kind": "ideal"} if sensing is None else sensing.describe()
        result.report["aerodynamics"] = {"ground_effect": prm.ground_effect, "quadratic_drag": prm.quadratic_drag}
        result.report["yaw"] = prm.yaw
        if est is not None:
            result.report.update(max_estimation_error_m=float(est_err[:, 0].max()),
                                 rms_estimation_error_m=float(np.sqrt(np.mean(est_err[:, 0] ** 2))),
                                 max_attitude_estimation_error_deg=float(est_err[:, 1].max()))
        return result

    def _log_row(self, row: np.ndarray, t: float, state: State, omega: np.ndarray) -> None:
        """One row of the flight log: t, position, quaternion, velocity, body rates, rotor speeds."""
        row[0] = t
        row[1:4] = state.p
        row[4:8] = self._quat
        row[8:11] = state.v
        row[11:14] = state.w
        row[14:] = omega

    def _reset(self, start: np.ndarray, yaw: float = 0.0) -> None:
        c = self._client
        c.resetBasePositionAndOrientation(self.body, start.tolist(), [0, 0, math.sin(yaw / 2), math.cos(yaw / 2)])
        c.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0])

    def _state(self, omega: np.ndarray) -> State:
        """The body's state from PyBullet (its quaternion kept in ``_quat`` for the log)."""
        cid, body = self._client._client, self.body      # the module's functions: no wrapper in the hot loop
        pos, quat = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)
        lin, ang = pybullet.getBaseVelocity(body, physicsClientId=cid)
        R = np.array(pybullet.getMatrixFromQuaternion(quat)).reshape(3, 3)
        self._quat = np.array(quat)
        return State(np.array(pos), np.array(lin), R, R.T @ np.array(ang), float(np.add.reduce(omega)))

    def _step(self, state: State, rotors: "_Rotors", wind_v: np.ndarray) -> np.ndarray:
        """One physics step: the rotors follow their commands; their thrusts, moments and reaction
        torques and the body drag act on the body; PyBullet integrates (with gravity). Returns
        the force applied (N, world frame: what an accelerometer feels, times the mass)."""
        veh, cid, body = self.plant, self._client._client, self.body
        omega = rotors.advance()
        w2 = omega * omega
        thrusts = rotors.kf * w2
        rp, rp_x, rp_y = rotors.rp, rotors.rp_x, rotors.rp_y
        torque_body = np.array([float(rp_y @ thrusts), -float(rp_x @ thrusts), float(rotors.spin_km @ w2)])
        R, air = state.R, state.v - wind_v
        if self.params.ground_effect and R[2, 2] > 0:   # upright (gym-pybullet-drones applies it so)
            extra = thrusts * ground_effect(veh, state.p[2] + (rp @ R[2]) - self._ground_below(state.p, R))
            thrusts = thrusts + extra
            torque_body += np.array([float(rp_y @ extra), -float(rp_x @ extra), 0.0])
        # np.add.reduce: ndarray.sum's own arithmetic without its wrapper (every physics step)
        force = R[:, 2] * np.add.reduce(thrusts) - np.add.reduce(omega) * (R @ (rotors.drag * (R.T @ air)))
        if self.params.quadratic_drag:
            air_body = R.T @ air
            force = force - R @ (rotors.quadratic * norm3(air_body) * air_body)
        pybullet.applyExternalForce(body, -1, force.tolist(), state.p.tolist(), pybullet.WORLD_FRAME,
                                    physicsClientId=cid)
        pybullet.applyExternalTorque(body, -1, (R @ torque_body).tolist(), self.torque_flag, physicsClientId=cid)
        pybullet.stepSimulation(physicsClientId=cid)
        return force

    def _ground_below(self, p: np.ndarray, R: np.ndarray) -> np.ndarray:
        """The height (m) of the surface under each rotor: the highest top of a loaded box
        beneath it (the tops within the rotor's height), else the boundary's floor."""
        rotors = p + self.plant.rotor_positions @ R.T
        floor = np.full(len(rotors), float(self.map.boundary[2]))
        if not len(self.boxes):
            return floor
        b = self.boxes
        under = ((b[None, :, 0] <= rotors[:, None, 0]) & (rotors[:, None, 0] <= b[None, :, 3])
                 & (b[None, :, 1] <= rotors[:, None, 1]) & (rotors[:, None, 1] <= b[None, :, 4])
                 & (b[None, :, 5] <= rotors[:, None, 2]))
        tops = np.where(under, b[None, :, 5], -np.inf).max(axis=1)
        return np.maximum(floor, tops)

    def _near(self, pos: np.ndarray, reach: float) -> list[int]:
        """PyBullet ids of the loaded boxes within ``reach`` m of ``pos`` (their bounds)."""
        if not len(self.boxes):
            return []
        lo, hi = self.boxes[:, :3], self.boxes[:, 3:]
        gap = np.maximum(np.maximum(lo - pos, pos - hi), 0.0)
        return [self.box_ids[i] for i in np.flatnonzero(np.linalg.norm(gap, axis=1) <= reach)]

    def _report(self, flown: FlightResult, log: "_FlightLog", wind, wall_s) -> dict:
        veh, prm = self.plant, self.params
        rows, pos, err = flown.rows, flown.positions, flown.tracking_error
        # tilt: the angle between body z and world z
        tilt = np.degrees(np.arccos(np.clip(flown.rotations()[:, 2, 2], -1.0, 1.0)))
        exact = distance_to_boxes(pos, self.boxes) - veh.radius_m if len(self.boxes) else np.full(len(pos), np.inf)
        violations = int((~segments_free_tree(EVERYWHERE, BoxChecker(self.map, veh.radius_m).tree,
                                              pos[:-1], pos[1:])).sum()) if len(pos) > 1 else 0
        lo, hi = np.asarray(self.map.boundary[:3]), np.asarray(self.map.boundary[3:])
        outside = np.maximum(np.maximum(lo - pos, pos - hi), 0.0).max(axis=1)   # m beyond the boundary
        exits = np.flatnonzero(outside > 0)
        min_exact = float(exact.min())
        report = {"vehicle": veh.name, "radius_m": veh.radius_m, "physics_hz": prm.physics_hz,
                  "control_hz": prm.control_hz_run, "duration_s": float(rows[-1, 0]),
                  "max_tracking_error_m": float(err.max()), "rms_tracking_error_m": float(np.sqrt(np.mean(err ** 2))),
                  "max_tilt_deg": float(tilt.max()), "saturated_fraction": log.saturated / max(log.controls, 1),
                  "longest_saturation_s": log.longest_run * prm.steps_per_control / prm.physics_hz,
                  "longest_saturation_from_s": log.longest_from if log.longest_run else None,
                  "contacts": int(log.contact_steps), "first_contact_s": log.first_contact,
                  "min_distance_m": float(log.min_distance) if math.isfinite(log.min_distance) else min_exact,
                  "min_distance_exact_m": min_exact,
                  "exact_violations": violations, "boundary_exits": int(len(exits)),
                  "first_boundary_exit_s": float(rows[exits[0], 0]) if len(exits) else None,
                  "first_boundary_exit_at": pos[exits[0]].tolist() if len(exits) else None,
                  "max_outside_boundary_m": float(outside.max()),
                  "wind": wind.describe(), "boxes_loaded": len(self.boxes), "wall_time_s": wall_s}
        if prm.control_hz_run != prm.control_hz:
            report["control_hz_asked"] = prm.control_hz
        # the cause before its effect: saturated motors often push the vehicle out of its tube (``fly``)
        report["failure"] = "contact" if log.contact_steps or violations else "boundary" if len(exits) else \
            "saturation" if report["longest_saturation_s"] > SATURATION_MOMENT_S else None
        return report


def fly(world_map, trajectory, vehicle: Vehicle = CRAZYFLIE, params: FlightParams = FlightParams(),
        wind: WindModel = Wind(), clearance_m: float | None = None, progress=None,
        plant: Vehicle | None = None, controller: Controller | None = None,
        sensing: SensorModel | None = None, seed: int = 0) -> FlightResult:
    """Fly ``trajectory`` among ``world_map``'s boxes; ``clearance_m``: the distance the
    reference keeps from every box, for ``tube_ok`` (max tracking error + radius <= it);
    ``plant``: see ``FlightWorld``; ``controller``, ``sensing``, ``seed``: see ``FlightWorld.fly``."""
    ref = trajectory.states(np.linspace(0.0, float(trajectory.duration), max(2, int(trajectory.duration * 20) + 2)))[0]
    with FlightWorld(world_map, ref, vehicle, params, plant) as fw:
        result = fw.fly(trajectory, wind, progress, controller, sensing, seed)
    r = result.report
    r["clearance_m"] = clearance_m
    _tube(r, result, vehicle.radius_m, clearance_m)
    if r["failure"] is None and r["tube_exit_s"] is not None:
        r["failure"] = "tube"
    return result


def _tube(r: dict, result: FlightResult, radius_m: float, clearance_m: float | None) -> None:
    """The certified tube: the reference keeps ``clearance_m`` from every box, so a vehicle of
    ``radius_m`` whose tracking error stays within clearance - radius touches none. Leaving it
    is a failed flight (``failure`` "tube"); the report says when, where and by how much."""
    err = result.tracking_error
    r["tube_m"] = None if clearance_m is None else clearance_m - radius_m   # the tracking error allowed
    out = np.flatnonzero(err > r["tube_m"]) if clearance_m is not None else np.zeros(0, dtype=int)
    r["tube_exit_s"] = float(result.times[out[0]]) if len(out) else None
    r["tube_exit_at"] = result.positions[out[0]].tolist() if len(out) else None
    r["tube_excess_m"] = float(err.max() - r["tube_m"]) if len(out) else 0.0
    r["tube_ok"] = bool(clearance_m is not None and not len(out) and r["contacts"] == 0
                        and r["exact_violations"] == 0 and r["boundary_exits"] == 0)


YAW_SPEED_M_S = 0.1     # below this horizontal speed the heading is held
YAW_RATE_RAD_S = 3.0    # the heading turns at most this fast (a stop between two directions)


def yaw_reference(velocity: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Headings (rad) and their rates (rad/s) that follow the direction of travel of the
    reference velocities (T, 3) at steps of ``dt`` s: the velocity's horizontal direction
    while it moves faster than YAW_SPEED_M_S, held when slower (the first direction it will
    move in at the start), turned toward at no more than YAW_RATE_RAD_S, unwrapped."""
    v = np.asarray(velocity, dtype=float).reshape(-1, 3)
    moving = np.hypot(v[:, 0], v[:, 1]) > YAW_SPEED_M_S
    want = np.arctan2(v[:, 1], v[:, 0])
    first = int(np.argmax(moving)) if moving.any() else 0
    yaw = np.zeros(len(v))
    current = float(want[first]) if moving.any() else 0.0
    step = YAW_RATE_RAD_S * dt
    for i in range(len(v)):
        if moving[i]:
            turn = (want[i] - current + math.pi) % (2 * math.pi) - math.pi    # the shorter way round
            current += max(-step, min(step, turn))
        yaw[i] = current
    rate = np.append(np.diff(yaw) / dt, 0.0) if len(yaw) else yaw
    return yaw, rate


def ground_effect(vehicle: Vehicle, height_m: np.ndarray) -> np.ndarray:
    """The thrust a rotor gains at ``height_m`` above a surface, as a fraction of its thrust:
    C (r / 4 h)^2 with the propeller's radius r and coefficient C (Shi et al. 2019, the model
    gym-pybullet-drones uses), the height clipped below at 0.25 r sqrt(15 C / N) for N rotors
    (where gym-pybullet-drones clips it)."""
    r, c = vehicle.prop_radius_m, vehicle.ground_effect_coefficient
    low = 0.25 * r * math.sqrt(15.0 * c / vehicle.rotor_count)
    h = np.maximum(np.asarray(height_m, dtype=float), low)
    return c * (r / (4.0 * h)) ** 2


def write_flight_csv(path, rows: np.ndarray) -> None:
    """``flight_csv_header`` then one row per physics step, full double precision."""
    with open(path, "w") as fh:
        fh.write(flight_csv_header(rows.shape[1] - 14) + "\n")
        np.savetxt(fh, rows, delimiter=",", fmt="%.17g")
