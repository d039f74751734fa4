"""Noisy sensing: the controller flies on an estimate from a simulated IMU and motion-capture
fixes; the flight stays in its tube on the room in calm air, and the estimation error is
reported beside the tracking error."""
import numpy as np
import pytest

from cli import RUN_SIM, run_here, run_sim
from sim.motion.control import State
from sim.motion.flight import fly
from sim.motion.sensing import Estimator, SensorModel, attitude_error_deg
from test_flight import CLEARANCE, EMPTY, _blend, _Reference

HOVER = State(np.array([0.0, 0, 2]), np.zeros(3), np.eye(3), np.zeros(3))


def _hover_estimate(model: SensorModel, seconds: float, dt: float = 1e-3):
    """The estimator at hover for ``seconds``: the true state stays put, the IMU feels g up."""
    est = Estimator(model, dt, np.random.default_rng(4), HOVER)
    errors = []
    for _ in range(int(seconds / dt)):
        est.step(HOVER, np.array([0.0, 0.0, 9.81]))
        errors.append((np.linalg.norm(est.p - HOVER.p), attitude_error_deg(est.R, HOVER.R)))
    return est, np.array(errors)


def test_without_noise_the_estimate_is_the_truth():
    quiet = SensorModel(accel_density=0, gyro_density=0, accel_bias=0, gyro_bias=0, fix_position_m=1e-9,
                        fix_attitude_rad=0)
    _, err = _hover_estimate(quiet, 2.0)
    assert err[:, 0].max() < 1e-6 and err[:, 1].max() < 1e-6


def test_the_fixes_bound_the_drift_of_a_biased_imu():
    """Biases 50 times the default: integrated alone they would drift metres in 10 s."""
    model = SensorModel(accel_bias=1.0, gyro_bias=0.1)
    est, err = _hover_estimate(model, 10.0)
    assert err[-2000:, 0].max() < 0.05 and err[-2000:, 1].max() < 10.0
    no_fix = SensorModel(accel_bias=1.0, gyro_bias=0.1, fix_hz=1e-9)   # one fix, never again
    _, drift = _hover_estimate(no_fix, 10.0)
    assert drift[-1, 0] > 1.0


def test_noisy_hover_holds_within_a_few_millimetres():
    r = fly(EMPTY, _Reference([0, 0, 2], [0, 0, 0], 5.0), sensing=SensorModel(), seed=1).report
    assert r["sensing"]["kind"] == "noisy" and 0 < r["max_estimation_error_m"] < 0.01
    assert r["max_tracking_error_m"] < 0.01 and r["failure"] is None


def test_noisy_sensing_stays_in_its_tube_on_the_room_and_is_repeatable():
    m, traj = _blend("room")
    a = fly(m, traj, clearance_m=CLEARANCE, sensing=SensorModel(), seed=3).report
    b = fly(m, traj, clearance_m=CLEARANCE, sensing=SensorModel(), seed=3).report
    ideal = fly(m, traj, clearance_m=CLEARANCE).report
    assert a["failure"] is None and a["tube_ok"] and a["max_tracking_error_m"] < a["tube_m"]
    assert a["max_tracking_error_m"] == b["max_tracking_error_m"]           # seeded
    assert a["max_tracking_error_m"] > ideal["max_tracking_error_m"]        # the noise costs something
    assert 0 < a["rms_estimation_error_m"] <= a["max_estimation_error_m"] < 0.02
    assert 0 < a["max_attitude_estimation_error_deg"] < 5 and ideal["sensing"] == {"kind": "ideal"}
    assert "max_estimation_error_m" not in ideal


@pytest.mark.slow
def test_run_sim_flies_on_noisy_sensing_and_says_so(tmp_path):
    r = run_sim("--map", "room", "--robot", "quadrotor", "--sensing", "noisy", "--no-render", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "noisy sensing: estimation error max" in r.stdout
    bad = run_here(RUN_SIM, "--map", "room", "--sensing", "noisy", "--no-render", "--out", str(tmp_path / "p"))
    assert bad.returncode == 2 and "--sensing is for --robot quadrotor" in bad.stderr


def test_a_vehicle_file_sets_its_sensors_noise(tmp_path):
    """--vehicle's "sensors" object sets the noise --sensing noisy flies on (the rest are the
    defaults); an unknown name or a bad value is one line, exit 2, before any work."""
    import json

    from sim.motion.vehicle import load_vehicle

    f = tmp_path / "v.json"
    f.write_text(json.dumps({"name": "cf-gnss", "sensors": {"fix_hz": 10, "fix_position_m": 0.02}}))
    model = SensorModel.of(load_vehicle(f).sensors)
    assert model.fix_hz == 10 and model.fix_position_m == 0.02 and model.gyro_density == SensorModel().gyro_density
    r = run_sim("--map", "single_cube", "--robot", "quadrotor", "--sensing", "noisy", "--vehicle", str(f),
                "--no-render", "--out", str(tmp_path / "o"))
    assert r.returncode in (0, 1), r.stderr
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    sensing = report["execution"]["flight"]["sensing"]
    assert sensing["fix_hz"] == 10 and sensing["fix_position_m"] == 0.02
    for sensors, words in (({"gps_hz": 5}, "unknown sensor parameter 'gps_hz'"),
                           ({"fix_hz": -1}, "sensor fix_hz must be a finite number > 0"),
                           ([1, 2], "vehicle sensors must be a JSON object")):
        f.write_text(json.dumps({"sensors": sensors}))
        bad = run_here(RUN_SIM, "--map", "single_cube", "--robot", "quadrotor", "--sensing", "noisy", "--vehicle", str(f),
                      "--no-render", "--out", str(tmp_path / "b"))
        assert bad.returncode == 2 and words in bad.stderr and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
