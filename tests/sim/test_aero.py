"""The optional aerodynamics: ground effect near a surface below the rotors (the model
gym-pybullet-drones uses) and quadratic body drag, each checked against its formula in a
steady hover."""
import numpy as np
import pytest

import maps
from sim.motion.flight import FlightParams, fly, ground_effect
from sim.motion.vehicle import CRAZYFLIE, GRAVITY_M_S2
from sim.motion.wind import Wind

EMPTY = maps.Map(boundary=np.array([-5, -5, 0, 5, 5, 5.0]), blocks=np.zeros((0, 6)))
TABLE = maps.Map(boundary=np.array([-5, -5, 0, 5, 5, 5.0]), blocks=np.array([[-1.0, -1, 0, 1, 1, 1.0]]))


class _Hover:
    def __init__(self, p, duration):
        self.p, self.duration = np.asarray(p, float), duration

    def states(self, times):
        t = np.asarray(times, float).reshape(-1)
        p = np.tile(self.p, (len(t), 1))
        return p, np.zeros_like(p), np.zeros_like(p)


def _steady_thrust(result, seconds: float = 1.0) -> np.ndarray:
    """Total rotor thrust vector (N, world frame) averaged over the last ``seconds``."""
    rows = result.times >= result.times[-1] - seconds
    w = result.rows[rows, 14:]
    R = result.rotations(rows)
    return np.mean(R[:, :, 2] * (CRAZYFLIE.kf * (w * w).sum(axis=1))[:, None], axis=0)


@pytest.mark.parametrize("world, z", [(EMPTY, 0.08), (TABLE, 1.08)])   # 8 cm above the floor, above a table
def test_near_a_surface_the_rotors_need_what_the_ground_effect_model_says(world, z):
    on = fly(world, _Hover([0, 0, z], 4.0), params=FlightParams(ground_effect=True))
    off = fly(world, _Hover([0, 0, z], 4.0))
    weight = CRAZYFLIE.mass_kg * GRAVITY_M_S2
    gain = float(ground_effect(CRAZYFLIE, np.array([0.08]))[0])
    assert 0.05 < gain < 0.07                                   # C (r / 4h)^2 at 8 cm: 5.9 %
    assert _steady_thrust(off)[2] == pytest.approx(weight, rel=2e-3)
    assert _steady_thrust(on)[2] == pytest.approx(weight / (1 + gain), rel=2e-3)
    assert on.report["failure"] is None and on.tracking_error[-1000:].max() < 2e-3
    assert on.report["aerodynamics"] == {"ground_effect": True, "quadratic_drag": False}


def test_the_ground_effect_fades_with_height_and_is_clipped_near_the_surface():
    h = np.array([0.0, 0.01, 0.05, 0.1, 0.5, 2.0])
    g = ground_effect(CRAZYFLIE, h)
    assert np.all(np.diff(g) <= 0) and g[0] == g[1] and g[-1] < 1e-3
    high = fly(EMPTY, _Hover([0, 0, 2.0], 3.0), params=FlightParams(ground_effect=True))
    assert _steady_thrust(high)[2] == pytest.approx(CRAZYFLIE.mass_kg * GRAVITY_M_S2, rel=2e-3)


def _drag(result, wind: np.ndarray, quadratic: bool, seconds: float = 1.0) -> np.ndarray:
    """The drag (N, world) the formulas give at the flown states of the last ``seconds``, averaged:
    the rotors' -(sum of speeds) R diag(d) R^T air, and -R (c_D |air_b| air_b) when ``quadratic``."""
    rows = result.times >= result.times[-1] - seconds
    R, w, v = result.rotations(rows), result.rows[rows, 14:], result.rows[rows, 8:11]
    d = np.array([CRAZYFLIE.drag_xy_kg_per_rad, CRAZYFLIE.drag_xy_kg_per_rad, CRAZYFLIE.drag_z_kg_per_rad])
    c = np.asarray(CRAZYFLIE.quadratic_drag_n_per_m2_s2)
    out = []
    for Rk, wk, vk in zip(R, w, v):
        air_b = Rk.T @ (vk - wind)
        f = -wk.sum() * (Rk @ (d * air_b))
        if quadratic:
            f = f - Rk @ (c * np.linalg.norm(air_b) * air_b)
        out.append(f)
    return np.mean(out, axis=0)


def test_quadratic_drag_is_c_d_v_squared_in_a_steady_wind():
    """Holding still in 4 m/s of wind, the thrust's lean balances the drag: the linear drag
    alone without the option, plus c_D |v| v (about 0.09 N at the flown tilt) with it."""
    wind = np.array([4.0, 0.0, 0.0])
    lin = fly(EMPTY, _Hover([0, 0, 2.0], 6.0), wind=Wind(tuple(wind)))
    quad = fly(EMPTY, _Hover([0, 0, 2.0], 6.0), wind=Wind(tuple(wind)), params=FlightParams(quadratic_drag=True))
    for result, quadratic in ((lin, False), (quad, True)):
        drag = _drag(result, wind, quadratic)
        assert _steady_thrust(result)[0] == pytest.approx(-drag[0], rel=0.02)
    extra = _drag(quad, wind, True)[0] - _drag(quad, wind, False)[0]
    assert 0.08 <= extra <= 0.1               # c_Dx v^2 = 0.08 N level, more as the tilt brings in c_Dz
    assert _steady_thrust(quad)[0] < _steady_thrust(lin)[0] - 0.05   # it leans further into the wind
    assert quad.tracking_error[-1000:].max() < 5e-3 and quad.report["aerodynamics"]["quadratic_drag"]


def test_the_heading_follows_the_direction_of_travel():
    """--yaw follow on the room: body x points where the vehicle goes (within 10 deg whenever it
    moves faster than 0.5 m/s), the flight stays in its tube; fixed keeps the heading near 0 (1.2 deg
    measured: the attitude loop lags in the turns)."""
    from test_flight import CLEARANCE, _blend

    m, traj = _blend("room")
    follow = fly(m, traj, clearance_m=CLEARANCE, params=FlightParams(yaw="follow"))
    fixed = fly(m, traj, clearance_m=CLEARANCE)
    assert follow.report["failure"] is None and follow.report["tube_ok"] and follow.report["yaw"] == "follow"
    for result, follows in ((follow, True), (fixed, False)):
        R = result.rotations()
        v = result.rows[:, 8:10]
        fast = np.hypot(v[:, 0], v[:, 1]) > 0.5
        body_x = R[fast][:, :2, 0]
        cos = np.sum(body_x * v[fast], axis=1) / (np.linalg.norm(body_x, axis=1) * np.linalg.norm(v[fast], axis=1))
        heading_err = np.degrees(np.arccos(np.clip(cos, -1, 1)))
        if follows:
            assert heading_err.max() < 10.0
        else:
            assert np.degrees(np.abs(np.arctan2(R[:, 1, 0], R[:, 0, 0]))).max() < 3.0 and heading_err.max() > 45
