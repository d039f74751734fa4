import json
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from cli import ROOT, RUN_SIM as SCRIPT, assert_bad_input, run_here
from cli import run_sim as run


@pytest.mark.slow
def test_room_end_to_end_with_osmesa(tmp_path):
    out = tmp_path / "room"
    r = run("--map", "room", "--out", str(out), process=True)   # the headline command, as a user starts it
    assert r.returncode == 0, r.stderr
    rep = json.loads((out / "report.json").read_text())
    assert rep["status"] == "solved" and rep["renderer"] == "osmesa"
    assert rep["path"][0] == rep["start"] and rep["path"][-1] == rep["goal"]
    assert rep["verification"]["ray_hits"] == 0 and rep["verification"]["segments"] == len(rep["path"]) - 1
    st = rep["stats"]   # the summary's search line accounts for every expansion, lattice by lattice
    parts = (sum(st["level_expansions"]), st["alternative_expansions"], st["edge_expansions"])
    assert sum(parts) == st["expansions"] and all(parts)
    assert (f"search: {st['expansions']} expansions ({st['level_expansions'][-1]} on the 0.4 m lattice, "
            f"{parts[1]} on it shifted, {parts[2]} on the edge lattice)") in r.stdout
    ex = rep["execution"]
    assert ex["mode"] == "blend" and ex["collisions"] == 0 and ex["samples"] > 100
    # blended: off the polyline only inside the certified corridor, never slower than stopping
    assert ex["max_corridor_violation"] == 0 and ex["max_deviation"] < 1.0
    assert ex["lower_bound_s"] < ex["duration_s"] <= ex["rest_to_rest_duration_s"] + 1e-9
    assert ex["max_speed"] <= 2.0 + 1e-9 and ex["max_acceleration"] <= 2.0 + 1e-9 and ex["max_jerk"] <= 10.0 + 1e-6
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert np.array_equal(rows[0, 1:], rep["start"]) and np.array_equal(rows[-1, 1:], rep["goal"])
    assert rows[0, 0] == 0 and abs(rows[-1, 0] - ex["duration_s"]) < 1e-12
    # divided differences of the file: k! times the k-th one is an average of the k-th
    # derivative, so its norm stays within the limit
    t, x = rows[:, 0], rows[:, 1:]
    d1 = np.diff(x, axis=0) / np.diff(t)[:, None]
    d2 = np.diff(d1, axis=0) / (t[2:] - t[:-2])[:, None]
    d3 = np.diff(d2, axis=0) / (t[3:] - t[:-3])[:, None]
    assert np.linalg.norm(d1, axis=1).max() <= 2.0 * (1 + 1e-9)
    assert np.linalg.norm(2 * d2, axis=1).max() <= 2.0 * (1 + 1e-6)
    assert np.linalg.norm(6 * d3, axis=1).max() <= 10.0 * (1 + 1e-4)
    assert rep["params"]["clearance"] == 0.01
    assert rep["params"]["alternative_points"] == 20_000 and rep["params"]["edge_points"] == 250_000
    assert len(rep["frames"]) >= 10
    assert (out / "rollout.gif").stat().st_size > 0 and (out / "plot.png").stat().st_size > 0
    mp4 = (out / "rollout.mp4").read_bytes()
    assert mp4[4:8] == b"ftyp" and b"avc1" in mp4 and len(mp4) > 5000   # an H.264 MP4
    assert rep["animations"] == ["rollout.gif", "rollout.mp4"] and rep["viewer"] == "viewer.html"
    html = (out / "viewer.html").read_text()
    assert (out / "viewer.html").stat().st_size < 10e6 and "Plotly.newPlot" in html and "<script src=" not in html
    imgs = [np.asarray(Image.open(out / f).convert("RGB")).astype(float) for f in rep["frames"]]
    assert all(img.std() > 10 for img in imgs)  # not blank
    # the robot (pure red) moves between the first and the last frame
    def robot_px(img):
        mask = (img[:, :, 0] > 180) & (img[:, :, 1] < 60) & (img[:, :, 2] < 60)
        ys, xs = np.nonzero(mask)
        return np.array([xs.mean(), ys.mean()])
    assert np.linalg.norm(robot_px(imgs[0]) - robot_px(imgs[-1])) > 20
    assert "verdict: OK" in r.stdout


def test_stop_execution_stays_on_the_polyline(tmp_path):
    rep_path = tmp_path / "r.json"
    r = run("--map", "room", "--execution", "stop", "--no-render", "--report", str(rep_path), "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    ex = json.loads(rep_path.read_text())["execution"]
    assert ex["mode"] == "stop" and ex["collisions"] == 0 and ex["max_deviation"] <= 1e-12
    assert ex["duration_s"] == ex["rest_to_rest_duration_s"] and ex["blended_corners"] == 0


@pytest.mark.slow
def test_video_option_chooses_the_animations(tmp_path):
    out = tmp_path / "o"
    r = run("--map", "single_cube", "--video", "mp4", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert (out / "rollout.mp4").stat().st_size > 1000 and not (out / "rollout.gif").exists()
    r = run("--map", "single_cube", "--video", "webm", "--out", str(out))
    assert r.returncode == 2 and "--video" in r.stderr


def test_window_birrt_no_render(tmp_path):
    rep_path = tmp_path / "r.json"
    r = run("--map", "window", "--planner", "birrt", "--seed", "1", "--no-render", "--report", str(rep_path),
            "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    rep = json.loads(rep_path.read_text())
    assert rep["planner"] == "birrt" and rep["params"]["seed"] == 1 and rep["frames"] == []
    assert rep["execution"]["collisions"] == 0


def test_no_path_exits_1_with_report(tmp_path):
    mapfile = tmp_path / "cage.txt"
    mapfile.write_text("boundary 0 0 0 4 4 1\n" + "\n".join(
        "block " + " ".join(map(str, b)) for b in
        [[2, 2, 0, 3, 2.1, 1], [2, 2.9, 0, 3, 3, 1], [2, 2, 0, 2.1, 3, 1], [2.9, 2, 0, 3, 3, 1]]))
    r = run("--map", str(mapfile), "--start", "0.5", "0.5", "0.5", "--goal", "2.5", "2.5", "0.5",
            "--out", str(tmp_path / "o"))
    assert r.returncode == 1
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert rep["status"] == "no_path" and rep["path"] == []
    assert rep["message"].startswith("searched all ") and "no path at this resolution" in rep["message"]
    assert "verdict: NO_PATH: searched all " in r.stdout


@pytest.mark.parametrize("args,needle", [
    (["--map", "nope"], "neither a bundled map"),
    (["--map", "room", "--weight", "0.5"], "weight"),
    (["--map", "room", "--resolution", "0"], "resolution"),
    (["--map", "room", "--resolution", "-1"], "resolution"),
    (["--map", "room", "--planner", "dijkstra"], "unknown planner"),
    (["--map", "room", "--start", "1", "5", "nan", "--goal", "9", "7", "1.5"], "finite"),
    (["--map", "room", "--start", "-3", "5", "1", "--goal", "9", "7", "1.5"], "outside"),
    (["--map", "room", "--start", "0.05", "5", "1", "--goal", "9", "7", "1.5"], "inside or touching"),
    (["--map", "room", "--start", "0.105", "5", "1", "--goal", "9", "7", "1.5"], "clearance"),
    (["--map", "room", "--v-max", "0"], "v-max"),
    (["--map", "room", "--a-max", "-2"], "a-max"),
    (["--map", "room", "--j-max", "nan"], "j-max"),
    (["--map", "room", "--time-limit", "0"], "time-limit"),
    (["--map", "room", "--control-period", "0"], "control-period"),
    (["--map", "maze", "--resolution", "0.001"], "GB"),
    (["--map", "room", "--alternative-points", "-1"], "alternative points must be >= 0"),
    (["--map", "room", "--edge-points", "2.5"], "--edge-points: invalid int"),
    (["--map", "room", "--start", "1", "5", "1"], "both --start and --goal"),
])
def test_bad_input_exit_2_one_line(tmp_path, args, needle):
    r = run_here(SCRIPT, *args, "--out", str(tmp_path / "o"))
    assert_bad_input(r, needle)
    assert not (tmp_path / "o" / "report.json").exists()


def test_map_file_problems_exit_2(tmp_path):
    empty = tmp_path / "empty.txt"
    empty.write_text("")
    binary = tmp_path / "bin.txt"
    binary.write_bytes(b"\x00\xff\xfe")
    nostart = tmp_path / "ok.txt"
    nostart.write_text("boundary 0 0 0 1 1 1\n")
    for path, needle in [(empty, "empty file"), (binary, "binary"), (nostart, "needs --start"),
                         (tmp_path / "missing.txt", "no such file")]:
        r = run_here(SCRIPT, "--map", str(path), "--out", str(tmp_path / "o"))
        assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
def test_negative_seed_and_clearance(tmp_path):
    for args, needle in ((["--seed", "-1"], "--seed"), (["--clearance", "-0.1"], "clearance"),
                         (["--clearance", "nan"], "finite")):
        r = run_here(SCRIPT, "--map", "room", *args, "--out", str(tmp_path / "o"))
        assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr


@pytest.mark.slow
def test_ctrl_c_exits_130_and_leaves_no_report(tmp_path):
    import signal
    import time
    out = tmp_path / "o"
    env = dict(os.environ, MESA_SHADER_CACHE_DISABLE="true")
    proc = subprocess.Popen([sys.executable, str(SCRIPT), "--map", "maze", "--resolution", "0.05", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.time() + 60
    while time.time() < deadline:  # wait until planning has started
        time.sleep(0.2)
        if proc.poll() is not None:
            break
        if out.exists() or time.time() > deadline - 55:
            break
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert not (out / "report.json").exists()
    assert not list(out.glob(".*tmp")) if out.exists() else True


def test_readme_python_example_runs():
    import re
    src = (ROOT / "README.md").read_text()
    code = re.search(r"## From Python\n\n```python\n(.*?)```", src, re.S).group(1)
    exec(compile(code, "README.md", "exec"), {})


def test_trajectory_csv_is_written_even_without_rendering(tmp_path):
    out = tmp_path / "o"
    r = run("--map", "room", "--no-render", "--out", str(out))
    assert r.returncode == 0, r.stderr
    rep = json.loads((out / "report.json").read_text())
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0] == "t,x,y,z"
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert len(data) == rep["execution"]["samples"]
    assert data[0, 0] == 0.0 and data[0, 1:].tolist() == rep["start"]
    assert data[-1, 0] == rep["execution"]["duration_s"] and data[-1, 1:].tolist() == rep["goal"]
    assert np.allclose(np.diff(data[:-1, 0]), 0.01)
    # full precision: the speed from divided differences stays within the limit
    speed = np.linalg.norm(np.diff(data[:, 1:], axis=0), axis=1) / np.diff(data[:, 0])
    assert speed.max() <= 2.0 + 1e-6
