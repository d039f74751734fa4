"""Vehicles of any rotor count: every frame in sim.motion.frames allocates thrust and the three
moments, and a vehicle of each, from a JSON file, flies a bundled map clean in real physics."""
import json

import numpy as np
import pytest

from cli import ROOT, run_sim
from sim.motion.frames import frames
from sim.motion.vehicle import CRAZYFLIE, Multirotor, Vehicle, load_vehicle

VEHICLES = ROOT / "docs" / "vehicles"


@pytest.mark.parametrize("frame", sorted(frames()))
def test_every_frame_mixes_any_wrench_it_can_reach(frame):
    v = Multirotor(frame=frame)
    assert isinstance(v, Vehicle) and v.allocation.shape == (4, v.rotor_count)
    rng = np.random.default_rng(0)
    for _ in range(20):
        wrench = np.array([v.weight_n, *rng.normal(0.0, 1e-4, 3)])
        assert np.allclose(v.allocation @ v.mix(wrench), wrench, atol=1e-12)
    hover = v.mix(np.array([v.weight_n, 0.0, 0.0, 0.0]))
    assert np.allclose(hover, v.weight_n / v.rotor_count)          # symmetric frames hover on equal rotors
    assert np.isclose(v.kf * v.hover_rotor_speed ** 2 * v.rotor_count, v.weight_n)


def test_the_default_frame_is_the_crazyflie_x():
    assert CRAZYFLIE.frame == "quad_x" and CRAZYFLIE.rotor_count == 4
    p = CRAZYFLIE.rotor_positions
    assert np.allclose(np.degrees(np.arctan2(p[:, 1], p[:, 0])) % 360, [45, 135, 225, 315])


def test_an_unknown_frame_is_named():
    from sim.motion.vehicle import VehicleError

    with pytest.raises(VehicleError, match="unknown vehicle frame 'octo'"):
        Multirotor(frame="octo")


@pytest.mark.slow
@pytest.mark.parametrize("name, rotors", [("quad_plus", 4), ("hexarotor", 6)])
def test_a_vehicle_from_json_flies_clean_and_logs_each_rotor(tmp_path, name, rotors):
    vehicle = load_vehicle(VEHICLES / f"{name}.json")
    assert vehicle.rotor_count == rotors
    out = tmp_path / "o"
    r = run_sim("--map", "single_cube", "--robot", "quadrotor", "--vehicle", VEHICLES / f"{name}.json", "--no-render",
                "--out", out)
    assert r.returncode == 0, r.stdout + r.stderr
    f = json.loads((out / "report.json").read_text())["execution"]["flight"]
    assert f["contacts"] == 0 and f["tube_ok"] and f["vehicle"] == vehicle.name
    header = (out / "flight.csv").read_text().splitlines()[0].split(",")
    assert header[14:] == [f"w{i + 1}" for i in range(rotors)]
    rows = np.loadtxt(out / "flight.csv", delimiter=",", skiprows=1)
    assert rows.shape[1] == 14 + rotors
