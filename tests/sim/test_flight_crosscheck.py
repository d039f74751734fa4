"""The flight's dynamics against an independent simulator: RotorPy's Multirotor (its own
rigid-body equations, rotor model and drag, integrated by scipy's RK45) flies the same vehicle
parameters along the same trajectory under the same controller. PyBullet's flight must agree."""
import numpy as np
import pytest
from rotorpy.vehicles.multirotor import Multirotor
from scipy.spatial.transform import Rotation

import maps
from planners.problem import Problem
from planners.registry import make_planner
from sim.motion.blend import time_blended
from sim.motion.control import Reference, SE3Controller, State
from sim.motion.flight import FlightParams, fly, reference_jerk, reference_states
from sim.motion.trajectory import Limits
from sim.motion.vehicle import CRAZYFLIE
from sim.stages.execute import corners_only

CLEARANCE = CRAZYFLIE.radius_m + CRAZYFLIE.tracking_margin_m
AGREE_M = 1.5e-3          # positions, all along the flight
ERROR_AGREE_M = 1.0e-3    # tracking errors


def _rotorpy_params(v):
    """Our vehicle in RotorPy's terms: rotor drag k_d, k_z is our body drag (per rotor speed)."""
    return {"mass": v.mass_kg, "Ixx": v.inertia_kg_m2[0], "Iyy": v.inertia_kg_m2[1], "Izz": v.inertia_kg_m2[2],
            "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0, "num_rotors": 4,
            "rotor_pos": {f"r{i + 1}": v.rotor_positions[i] for i in range(4)}, "rotor_directions": v.spin,
            "rI": np.zeros(3), "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0, "k_eta": v.kf, "k_m": v.km,
            "k_d": v.drag_xy_kg_per_rad, "k_z": v.drag_z_kg_per_rad, "k_h": 0.0, "k_flap": 0.0,
            "tau_m": v.motor_time_constant_s, "rotor_speed_min": 0.0, "rotor_speed_max": v.max_rotor_speed,
            "motor_noise_std": 0.0, "k_w": 1.0, "k_v": 1.0, "kp_att": 1.0, "kd_att": 1.0}


@pytest.mark.slow
def test_pybullet_and_rotorpy_fly_the_room_alike():
    m = maps.load_map("room")
    problem = Problem(m, *maps.scenario("room"), clearance=CLEARANCE)
    checker = problem.checker()
    path, _ = corners_only(make_planner("astar").solve(problem).path, checker, m)
    traj = time_blended(path, Limits(), checker.tree, checker.boundary)
    params = FlightParams()
    ours = fly(m, traj, params=params, clearance_m=CLEARANCE)

    dt = 1.0 / params.control_hz
    times = np.arange(int(np.ceil((traj.duration + params.settle_s) / dt)) + 1) * dt
    ref_p, ref_v, ref_a = reference_states(traj, times)
    ref_j = reference_jerk(traj, times)
    state = {"x": ref_p[0].copy(), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
             "wind": np.zeros(3), "rotor_speeds": np.full(4, CRAZYFLIE.hover_rotor_speed)}
    other = Multirotor(_rotorpy_params(CRAZYFLIE), initial_state=state, control_abstraction="cmd_motor_speeds",
                       aero=True)
    ctrl = SE3Controller(CRAZYFLIE, params.gains)
    flown = [state["x"].copy()]
    for k in range(len(times) - 1):
        R = Rotation.from_quat(state["q"]).as_matrix()
        cmd = ctrl.command(State(state["x"], state["v"], R, state["w"], float(state["rotor_speeds"].sum())),
                           Reference(ref_p[k], ref_v[k], ref_a[k], ref_j[k]), dt)
        state = other.step(state, {"cmd_motor_speeds": np.sqrt(cmd.thrusts / CRAZYFLIE.kf)}, dt)
        flown.append(state["x"].copy())
    flown = np.array(flown)
    rows = np.minimum(np.round(times * params.physics_hz).astype(int), len(ours.positions) - 1)
    pybullet_pos = ours.positions[rows]
    apart = np.linalg.norm(flown - pybullet_pos, axis=1)
    err_ours = np.linalg.norm(pybullet_pos - ref_p, axis=1)
    err_other = np.linalg.norm(flown - ref_p, axis=1)
    assert err_ours.max() > 1e-3              # both really track (this is not a comparison of two references)
    assert apart.max() < AGREE_M, apart.max()
    assert np.abs(err_ours - err_other).max() < ERROR_AGREE_M
