"""The quadrotor flight: physics, not replay; a controller that hovers, steps and tracks; contacts
seen by PyBullet; the command line around it."""
import dataclasses
import json

import numpy as np
import pytest

import maps
from cli import RUN_SIM, run_here, run_sim
from planners.problem import Problem
from planners.registry import make_planner
from sim.motion.blend import time_blended
from sim.motion.flight import FLIGHT_CSV_HEADER, FlightError, FlightParams, fly
from sim.motion.trajectory import Limits
from sim.motion.vehicle import CRAZYFLIE, GRAVITY_M_S2, Multirotor, VehicleError, load_vehicle
from sim.motion.wind import Wind
from sim.stages.execute import corners_only

CLEARANCE = CRAZYFLIE.radius_m + CRAZYFLIE.tracking_margin_m
EMPTY = maps.Map(boundary=np.array([-5, -5, 0, 5, 5, 5.0]), blocks=np.zeros((0, 6)))


class _Reference:
    """Rest at ``p0`` at t = 0, then at ``p0 + step`` (a step, or a hover when ``step`` is 0)."""

    def __init__(self, p0, step, duration):
        self.p0, self.step, self.duration = np.asarray(p0, float), np.asarray(step, float), duration

    def states(self, times):
        t = np.asarray(times, float).reshape(-1)
        p = np.where((t > 0)[:, None], self.p0 + self.step, self.p0)
        return p, np.zeros_like(p), np.zeros_like(p)


def _blend(name: str, clearance: float = CLEARANCE):
    m = maps.load_map(name)
    problem = Problem(m, *maps.scenario(name), clearance=clearance)
    checker = problem.checker()
    path, _ = corners_only(make_planner("astar").solve(problem).path, checker, m)
    return m, time_blended(path, Limits(), checker.tree, checker.boundary)


@pytest.fixture(scope="module")
def room():
    m, traj = _blend("room")
    return m, traj, fly(m, traj, clearance_m=CLEARANCE)


def test_hover_holds_position_to_a_millimetre_for_10_s():
    r = fly(EMPTY, _Reference([0, 0, 2], [0, 0, 0], 10.0))
    assert r.times[-1] >= 10.0
    assert r.tracking_error.max() < 1e-3


@pytest.mark.parametrize("axis", [0, 2])
def test_a_1_m_step_settles_in_2_5_s_inside_the_tube(axis):
    """Settles to 1 cm within 2.5 s and overshoots by less than the tracking margin (0.05 m)."""
    step = np.zeros(3)
    step[axis] = 1.0
    r = fly(EMPTY, _Reference([0, 0, 2], step, 5.0))
    overshoot = r.positions[:, axis].max() - (r.reference[0, axis] + 1.0 if axis != 2 else 3.0)
    assert overshoot < CRAZYFLIE.tracking_margin_m
    late = r.times > 2.5
    assert np.abs(r.positions[late] - r.reference[late]).max() < 0.01


def test_the_flown_accelerations_are_the_rotor_forces(room):
    """Second differences of flight.csv's positions against thrust along body z from the rotor
    speeds, gravity and drag (PyBullet integrates semi-implicitly: x[n+1] - 2 x[n] + x[n-1] =
    dt^2 a[n], with a[n] from row n's attitude and velocity and row n+1's rotor speeds)."""
    _, _, r = room
    rows = r.rows
    dt = rows[1, 0] - rows[0, 0]
    v = CRAZYFLIE
    n = np.arange(1, len(rows) - 1)
    second = (rows[n + 1, 1:4] - 2 * rows[n, 1:4] + rows[n - 1, 1:4]) / dt ** 2
    q = rows[n, 4:8]
    x, y, z, w = q.T
    body_z = np.column_stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    omega = rows[n + 1, 14:18]
    thrust = v.kf * (omega ** 2).sum(axis=1)
    R = np.stack([np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)]),
                  np.column_stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)]),
                  body_z], axis=2)                        # columns: body axes in the world
    vel = rows[n, 8:11]
    drag_body = np.array([v.drag_xy_kg_per_rad, v.drag_xy_kg_per_rad, v.drag_z_kg_per_rad]) * \
        np.einsum("nji,nj->ni", R, vel)
    drag = -omega.sum(axis=1)[:, None] * np.einsum("nij,nj->ni", R, drag_body)
    expected = (body_z * thrust[:, None] + drag) / v.mass_kg - np.array([0, 0, GRAVITY_M_S2])
    err = np.linalg.norm(second - expected, axis=1)
    assert np.abs(second).max() > 1.0           # it did accelerate
    assert np.median(err) < 1e-6 and err.max() < 1e-3, (np.median(err), err.max())


def test_a_thrust_coefficient_10_percent_low_makes_the_error_grow(room):
    m, traj, calm = room
    weak = dataclasses.replace(CRAZYFLIE, thrust_coefficient_n_per_rpm2=CRAZYFLIE.thrust_coefficient_n_per_rpm2 * 0.9)
    r = fly(m, traj, clearance_m=CLEARANCE, plant=weak)
    assert r.report["max_tracking_error_m"] > 2 * calm.report["max_tracking_error_m"]


def test_a_gust_makes_the_error_grow_and_is_repeatable(room):
    m, traj, calm = room
    a = fly(m, traj, wind=Wind(gust_sigma_m_s=2.0, seed=3), clearance_m=CLEARANCE)
    b = fly(m, traj, wind=Wind(gust_sigma_m_s=2.0, seed=3), clearance_m=CLEARANCE)
    assert a.report["rms_tracking_error_m"] > 1.5 * calm.report["rms_tracking_error_m"]
    assert np.array_equal(a.rows, b.rows)


def test_the_gust_has_the_rms_it_is_given():
    w = Wind(gust_sigma_m_s=0.7, seed=1)
    samples = np.array([w.at(t) for t in np.arange(0, 2000, 0.05)])
    assert samples.std(axis=0) == pytest.approx([0.7] * 3, rel=0.1)


def test_calm_flights_of_the_room_stay_in_their_tube(room):
    _, _, r = room
    f = r.report
    assert f["contacts"] == 0 and f["exact_violations"] == 0 and f["tube_ok"]
    assert f["max_tracking_error_m"] < 0.02
    assert f["min_distance_m"] == pytest.approx(f["min_distance_exact_m"], abs=2e-3)


def test_a_box_moved_5_cm_into_the_flown_path_is_touched(room):
    m, traj, calm = room
    pos = calm.positions
    blocks = np.asarray(m.blocks, float)
    lo, hi = blocks[:, :3], blocks[:, 3:]
    gap = np.linalg.norm(np.maximum(np.maximum(lo[:, None] - pos[None], pos[None] - hi[:, None]), 0.0), axis=2)
    b, i = np.unravel_index(np.argmin(gap), gap.shape)
    closest = np.clip(pos[i], lo[b], hi[b])
    direction = (pos[i] - closest) / np.linalg.norm(pos[i] - closest)
    shift = direction * (gap[b, i] - CRAZYFLIE.radius_m + 0.05)
    moved = blocks.copy()
    moved[b] += np.concatenate([shift, shift])
    r = fly(maps.Map(boundary=m.boundary, blocks=moved), traj, clearance_m=CLEARANCE)
    assert r.touched and r.report["contacts"] > 0 and r.report["first_contact_s"] is not None
    assert r.report["exact_violations"] > 0 and not r.report["tube_ok"]


def test_flight_settings_are_checked():
    with pytest.raises(FlightError, match="physics-rate"):
        FlightParams(physics_hz=100)
    with pytest.raises(FlightError, match="control-rate"):
        FlightParams(physics_hz=500, control_hz=1000)
    with pytest.raises(VehicleError, match="thrust_to_weight"):
        Multirotor(thrust_to_weight=0.9)
    with pytest.raises(VehicleError, match="mass_kg"):
        Multirotor(mass_kg=float("nan"))
    with pytest.raises(ValueError, match="--wind"):
        Wind((float("inf"), 0, 0))


def test_a_vehicle_file_is_read_or_refused_in_one_line(tmp_path):
    good = tmp_path / "v.json"
    good.write_text(json.dumps({"name": "heavy", "mass_kg": 0.05, "inertia_kg_m2": [3e-5, 3e-5, 5e-5]}))
    v = load_vehicle(good)
    assert v.name == "heavy" and v.mass_kg == 0.05 and v.arm_m == CRAZYFLIE.arm_m
    for text, words in (("[1, 2]", "JSON object"), ("{", "not valid JSON"), ('{"wings": 2}', "unknown vehicle parameter"),
                        ('{"radius_m": 0.01}', "enclose the arms")):
        bad = tmp_path / "bad.json"
        bad.write_text(text)
        with pytest.raises(VehicleError, match=words):
            load_vehicle(bad)
    with pytest.raises(VehicleError, match="no such"):
        load_vehicle(tmp_path / "missing.json")
    with pytest.raises(VehicleError, match="directory"):
        load_vehicle(tmp_path)


@pytest.mark.slow
def test_run_sim_flies_the_room_and_writes_flight_csv(tmp_path):
    out = tmp_path / "o"
    r = run_sim("--map", "room", "--robot", "quadrotor", "--no-render", "--out", out)
    assert r.returncode == 0, r.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["params"]["clearance"] == pytest.approx(CLEARANCE)
    f = report["execution"]["flight"]
    for key in ("vehicle", "radius_m", "physics_hz", "control_hz", "duration_s", "max_tracking_error_m",
                "rms_tracking_error_m", "max_tilt_deg", "saturated_fraction", "contacts", "first_contact_s",
                "min_distance_m", "exact_violations", "tube_ok", "wind"):
        assert key in f
    assert f["contacts"] == 0 and f["tube_ok"] and f["first_contact_s"] is None
    lines = (out / "flight.csv").read_text().splitlines()
    assert lines[0] == FLIGHT_CSV_HEADER
    rows = np.loadtxt(out / "flight.csv", delimiter=",", skiprows=1)
    assert rows.shape[1] == 18 and rows[-1, 0] == pytest.approx(f["duration_s"])
    assert np.allclose(np.linalg.norm(rows[:, 4:8], axis=1), 1.0, atol=1e-9)
    assert "flown by the crazyflie2 without touching anything" in r.stdout


@pytest.mark.slow
def test_a_point_run_after_a_flight_leaves_no_flight_csv(tmp_path):
    out = tmp_path / "o"
    assert run_sim("--map", "single_cube", "--robot", "quadrotor", "--no-render", "--out", out).returncode == 0
    assert (out / "flight.csv").exists()
    assert run_sim("--map", "single_cube", "--no-render", "--out", out).returncode == 0
    assert not (out / "flight.csv").exists()


@pytest.mark.slow
@pytest.mark.parametrize("args, words", [
    (["--clearance", "0.05"], "collision radius 0.065 m"),
    (["--physics-rate", "100"], "--physics-rate"),
    (["--control-rate", "5000"], "--control-rate"),
    (["--wind", "nan", "0", "0"], "--wind"),
    (["--gust", "-1"], "--gust"),
    (["--wind-ramp", "-1"], "--wind-ramp"),
    (["--sensing", "perfect"], "--sensing"),
    (["--yaw", "sideways"], "--yaw"),
    (["--vehicle", "/nonexistent.json"], "no such vehicle file"),
    (["--robot", "blimp"], "--robot"),
    (["--v-max", "10", "--a-max", "20", "--j-max", "200"], "it can fly --a-max 10.05 at most"),
    (["--j-max", "200"], "it can fly --j-max 153.4 at this --a-max"),
    (["--a-max", "9.9"], "no thrust to steer by"),
])
def test_bad_flight_options_are_one_line_exit_2(args, words):
    extra = [] if args[0] == "--robot" else ["--robot", "quadrotor"]
    r = run_here(RUN_SIM, "--map", "room", "--no-render", *extra, *args)
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_flown_run_draws_the_vehicle_the_reference_and_the_error_panel(tmp_path):
    from PIL import Image

    out = tmp_path / "o"
    r = run_sim("--map", "single_cube", "--robot", "quadrotor", "--video", "gif", "--out", out)
    assert r.returncode == 0, r.stderr
    assert Image.open(out / "plot.png").size[1] > 900           # the tracking-error panel below the 3-D plot
    html = (out / "viewer.html").read_text()
    for name in ('"name": "vehicle"', '"name": "reference"', '"vehicle": {'):
        assert name in html
    report = json.loads((out / "report.json").read_text())
    assert "flight of the crazyflie2" in html and len(report["frames"]) > 10
    # the vehicle (dark arms and rotor discs) is drawn in the frames, where a point run has none
    dark = np.asarray(Image.open(out / report["frames"][len(report["frames"]) // 2]).convert("RGB")).astype(int)
    point = tmp_path / "p"
    assert run_sim("--map", "single_cube", "--video", "gif", "--out", point).returncode == 0
    plain = np.asarray(Image.open(point / report["frames"][len(report["frames"]) // 2]).convert("RGB")).astype(int)

    def arms(img):
        return ((img.max(axis=2) < 60) & (np.ptp(img, axis=2) < 15)).sum()
    assert arms(dark) > arms(plain) + 30
    # the reference curve (purple) ahead of the vehicle, absent from a point run's frames

    def reference(img):
        return (np.abs(img - np.array([148, 102, 189])).sum(axis=2) < 60).sum()
    assert reference(dark) > 50 and reference(plain) == 0


@pytest.mark.slow
def test_validate_flies_a_path_file_with_the_quadrotor(tmp_path):
    from cli import ROOT, run

    planned = tmp_path / "p"
    assert run_sim("--map", "room", "--robot", "quadrotor", "--no-render", "--out", planned).returncode == 0
    out = tmp_path / "v"
    r = run(ROOT / "scripts" / "validate.py", "--map", "room", "--path", planned / "report.json", "--robot", "quadrotor",
                   "--no-render", "--out", out)
    assert r.returncode == 0, r.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["params"]["clearance"] == pytest.approx(CLEARANCE)
    assert report["execution"]["flight"]["contacts"] == 0 and (out / "flight.csv").exists()
    assert "flown by the crazyflie2 without touching anything" in report["verdict"]
    # a path planned for a point robot passes too close for the vehicle: invalid at its clearance
    point = tmp_path / "q"
    assert run_sim("--map", "room", "--no-render", "--out", point).returncode == 0
    r = run(ROOT / "scripts" / "validate.py", "--map", "room", "--path", point / "report.json", "--robot", "quadrotor",
                   "--no-render", "--out", tmp_path / "w")
    assert r.returncode == 1 and "clearance zone" in r.stdout
    r = run(ROOT / "scripts" / "validate.py", "--map", "room", "--path", point / "report.json", "--robot", "quadrotor",
            "--clearance", "0.05", "--no-render", "--out", tmp_path / "x")
    assert r.returncode == 2 and "collision radius 0.065 m" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
@pytest.mark.parametrize("name", maps.names())
def test_every_bundled_map_flies_clean_in_calm_air(name):
    """A* and blend on each map (the full matrix, Bi-RRT seeds and stop too, is bench_flight.py's)."""
    m, traj = _blend(name)
    f = fly(m, traj, clearance_m=CLEARANCE).report
    assert f["contacts"] == 0 and f["exact_violations"] == 0 and f["tube_ok"], f
    assert f["max_tracking_error_m"] < 0.01 and f["saturated_fraction"] == 0.0


def test_the_log_keeps_the_longest_saturated_run_and_when_it_began():
    from sim.motion.flight import _FlightLog

    log = _FlightLog()
    for t, sat in [(0.0, False), (0.005, True), (0.01, True), (0.015, False), (0.02, True), (0.025, False)]:
        log.control(sat, t)
    assert (log.controls, log.saturated, log.longest_run, log.longest_from) == (6, 3, 2, 0.005)


def test_rotors_pinned_at_the_real_vehicles_limit_are_a_saturation_failure():
    """The controller believes the Crazyflie (thrust to weight 2.25), the physics flies one of
    1.3: on a 1 m climb the real rotors sit at their maximum for 0.75 s, which the controller's
    own clipping never sees; the log counts the real rotors, so the flight fails as saturated
    (the believed vehicle itself saturates 0.07 s there: a moment, not a failure)."""
    from sim.stages.fly import Flown

    climb = _Reference([0, 0, 1], [0, 0, 1], 4.0)
    weak = fly(EMPTY, climb, plant=dataclasses.replace(CRAZYFLIE, thrust_to_weight=1.3))
    assert weak.report["failure"] == "saturation" and weak.report["longest_saturation_s"] > 0.5
    assert Flown(weak).failed and Flown(weak).verdict.startswith("SATURATED: the crazyflie2's motors were saturated")
    strong = fly(EMPTY, climb).report
    assert strong["failure"] is None and 0 < strong["longest_saturation_s"] <= 0.1


def test_the_verdict_names_a_saturated_flight():
    from sim.stages.fly import flight_verdict

    f = {"vehicle": "crazyflie2", "contacts": 0, "exact_violations": 0, "boundary_exits": 0, "failure": "saturation",
         "longest_saturation_s": 0.35, "longest_saturation_from_s": 1.2, "saturated_fraction": 0.2,
         "min_distance_m": 0.3}
    assert flight_verdict(f).startswith("SATURATED: the crazyflie2's motors were saturated for 0.350 s from 1.200 s")


@pytest.mark.slow
def test_a_flight_that_leaves_its_tube_fails_saying_when_where_and_by_how_much(tmp_path):
    """12 m/s of wind pushes the vehicle 62 mm off a reference that keeps 115 mm from every box
    (tube: 50 mm): it touches nothing, but it left what was certified, so the run fails."""
    r = run_sim("--map", "room", "--robot", "quadrotor", "--wind", "12", "0", "0", "--no-render",
                "--out", tmp_path / "o")
    assert r.returncode == 1, r.stderr
    f = json.loads((tmp_path / "o" / "report.json").read_text())["execution"]["flight"]
    assert f["failure"] == "tube" and not f["tube_ok"] and f["contacts"] == 0 and f["exact_violations"] == 0
    assert f["tube_m"] == pytest.approx(CLEARANCE - CRAZYFLIE.radius_m)
    assert f["tube_excess_m"] == pytest.approx(f["max_tracking_error_m"] - f["tube_m"]) and f["tube_excess_m"] > 0
    assert 0 < f["tube_exit_s"] < f["duration_s"] and len(f["tube_exit_at"]) == 3
    assert "verdict: LEFT ITS TUBE: the crazyflie2 flight's tracking error passed the 50.0 mm" in r.stdout


def test_the_thrust_a_trajectory_may_ask_is_checked_before_flying():
    """m (a_max + g) against 90 % of the rotors' maximum: the Crazyflie (thrust to weight 2.25)
    flies --a-max 10.05 and is refused 10.1, with the largest it can fly in the message; a
    vehicle that cannot hover with the headroom is told so."""
    from sim.robots import THRUST_HEADROOM, BadRobot, check_flyable

    most = THRUST_HEADROOM * CRAZYFLIE.max_rotor_thrust_n * CRAZYFLIE.rotor_count
    assert most / CRAZYFLIE.mass_kg - GRAVITY_M_S2 == pytest.approx(10.06, abs=0.01)
    check_flyable(CRAZYFLIE, 10.05)
    with pytest.raises(BadRobot, match=r"--a-max 10.1 m/s\^2 may ask the crazyflie2 for 0.538 N .* at most"):
        check_flyable(CRAZYFLIE, 10.1)
    weak = dataclasses.replace(CRAZYFLIE, thrust_to_weight=1.05)
    with pytest.raises(BadRobot, match="cannot even hover with that headroom"):
        check_flyable(weak, 0.5)


def test_the_body_rates_a_trajectory_may_ask_are_checked_before_flying():
    """The thrust axis turns at up to j / (g - a) and that rate steps by twice it when the jerk
    reverses: the rate against the vehicle's gyroscope range, the step against what its rotors
    make within the 0.1 s of saturation a flight may have. The largest --j-max named flies, a
    little more does not; a_max >= g leaves no thrust to steer by."""
    from sim.robots import BadRobot, check_flyable, check_rates, roll_acceleration

    check_flyable(CRAZYFLIE, 2.0, 10.0)
    alpha = roll_acceleration(CRAZYFLIE, 2.0)
    # the X frame's weakest axis is a diagonal: two rotors an arm from it, each with the headroom
    # left at the climb's thrust, over the inertia
    headroom = CRAZYFLIE.max_rotor_thrust_n - CRAZYFLIE.mass_kg * (2.0 + GRAVITY_M_S2) / 4
    assert alpha == pytest.approx(2 * headroom * CRAZYFLIE.arm_m / CRAZYFLIE.inertia_kg_m2[0], rel=1e-6)
    with pytest.raises(BadRobot, match=r"step the crazyflie2's body rate by 51.2 rad/s.* --j-max 153.4 at this"):
        check_rates(CRAZYFLIE, 2.0, 200.0)
    check_rates(CRAZYFLIE, 2.0, 153.4)
    with pytest.raises(BadRobot):
        check_rates(CRAZYFLIE, 2.0, 153.6)
    with pytest.raises(BadRobot, match=r"turn at 110 rad/s .* more than its 34.9 rad/s; it can fly --j-max 14.7"):
        check_rates(CRAZYFLIE, 8.0, 200.0)
    check_rates(CRAZYFLIE, 8.0, 14.7)
    with pytest.raises(BadRobot, match=r"at least g .* it can fly --a-max 8.44 at this --j-max"):
        check_flyable(CRAZYFLIE, 10.0, 10.0)
    check_rates(CRAZYFLIE, 8.44, 10.0)


def test_the_engine_sees_a_floor_far_from_the_reference_when_the_vehicle_falls_to_it():
    """A reference 2.5 m above a floor slab (beyond the 1 m loaded round the reference) flown by
    a plant with a third of the thrust the controller believes: it falls, and PyBullet, not only
    the exact test, sees it hit the floor, because boxes load round the flown state too."""
    from sim.motion.trajectory import time_polyline

    m = maps.Map([0, 0, 0, 6, 6, 4], [[0, 0, 0, 6, 6, 0.2]], name="floor")
    traj = time_polyline(np.array([[2.0, 3.0, 2.7], [4.0, 3.0, 2.7]]), Limits(1.0, 1.0, 5.0))
    weak = dataclasses.replace(CRAZYFLIE, thrust_coefficient_n_per_rpm2=CRAZYFLIE.thrust_coefficient_n_per_rpm2 / 3)
    r = fly(m, traj, clearance_m=CLEARANCE, plant=weak)
    f = r.report
    assert f["boxes_loaded"] == 1 and f["contacts"] > 0 and f["failure"] == "contact", f
    assert f["first_contact_s"] is not None and r.positions[:, 2].min() < 0.5


def test_a_ramped_wind_rises_from_calm_and_holds():
    """--wind-ramp S: the mean and the gusts scale linearly from 0 at t = 0 to full at S s."""
    step, ramp = Wind((4.0, 0.0, 0.0), 1.0, seed=2), Wind((4.0, 0.0, 0.0), 1.0, seed=2, ramp_s=2.0)
    assert np.array_equal(ramp.at(0.0), [0.0, 0.0, 0.0])
    assert np.allclose(ramp.at(0.5), 0.25 * step.at(0.5)) and np.allclose(ramp.at(1.5), 0.75 * step.at(1.5))
    assert np.array_equal(ramp.at(2.0), step.at(2.0)) and np.array_equal(ramp.at(7.0), step.at(7.0))
    assert ramp.describe()["ramp_s"] == 2.0 and np.array_equal(Wind((3.0, 0, 0)).at(0.0), [3.0, 0, 0])
    with pytest.raises(ValueError, match="--wind-ramp"):
        Wind(ramp_s=float("nan"))
