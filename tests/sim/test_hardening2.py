"""Hardening, round two: outputs never replace inputs; start == goal; collinear vertices are not corners."""
import shutil

import pytest

from cli import ROOT, RUN_SIM, assert_bad_input, run, run_here, run_sim

VALIDATE = ROOT / "scripts" / "validate.py"


@pytest.mark.slow
def test_run_sim_report_never_replaces_the_map_or_another_output(tmp_path):
    m = tmp_path / "mymap.txt"
    shutil.copy(ROOT / "maps" / "data" / "room.txt", m)
    before = m.read_bytes()
    r = run_sim("--map", m, "--start", "1", "5", "1.5", "--goal", "9", "7", "1.5", "--report", m, "--no-render")
    assert_bad_input(r, "would replace the map file")
    assert m.read_bytes() == before
    out = tmp_path / "out"
    assert_bad_input(run_here(RUN_SIM, "--map", "room", "--out", out, "--report", out / "trajectory.csv",
                              "--no-render"), "would replace the report")
    assert_bad_input(run_here(RUN_SIM, "--map", "room", "--out", out, "--report", out / "viewer.html"),
                     "would replace the report")
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.slow
def test_validate_report_never_replaces_the_map_the_path_or_another_output(tmp_path):
    m = tmp_path / "mymap.txt"
    shutil.copy(ROOT / "maps" / "data" / "room.txt", m)
    p = tmp_path / "p.txt"
    p.write_text("1 5 1.5\n9 7 1.5\n")
    for report, needle in ((m, "the map file"), (p, "the path file"), (tmp_path / "o" / "trajectory.csv", "the report")):
        r = run(VALIDATE, "--map", m, "--path", p, "--out", tmp_path / "o", "--report", report)
        assert_bad_input(r, needle)
    assert p.read_text() == "1 5 1.5\n9 7 1.5\n"


@pytest.mark.slow
def test_start_equal_to_goal_succeeds_in_both_modes(tmp_path):
    for mode in ("blend", "stop"):
        r = run_sim("--map", "room", "--start", "1", "5", "1.5", "--goal", "1", "5", "1.5", "--execution", mode,
                    "--out", tmp_path / mode, "--video", "gif")
        assert r.returncode == 0, r.stderr


@pytest.mark.slow
def test_collinear_vertices_are_not_corners(tmp_path):
    import json

    import pytest

    pytest.importorskip("skimage")
    r = run_sim("--map", "room", "--planner", "skimage-mcp", "--no-render", "--out", tmp_path / "m")
    assert r.returncode == 0, r.stderr
    e = json.loads((tmp_path / "m" / "report.json").read_text())["execution"]
    assert e["collinear_vertices_dropped"] > 50
    # it used to stop at each of them: about 65 s against a 6.7 s lower bound
    assert e["duration_s"] < 3 * e["lower_bound_s"]


@pytest.mark.slow
def test_the_output_directory_holds_one_runs_set(tmp_path):
    out = tmp_path / "o"
    assert run_sim("--map", "room", "--out", out, "--video", "both").returncode == 0
    assert (out / "rollout.mp4").exists()
    (out / "notes.txt").write_text("mine")                    # not ours: never touched
    assert run_sim("--map", "single_cube", "--out", out, "--video", "gif").returncode == 0
    assert not (out / "rollout.mp4").exists() and (out / "rollout.gif").exists()
    assert run_sim("--map", "single_cube", "--out", out, "--no-render").returncode == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["notes.txt", "report.json", "trajectory.csv"]   # not even an empty frames/


@pytest.mark.slow
def test_a_staging_directory_left_by_a_killed_run_is_removed(tmp_path):
    out = tmp_path / "o"
    stale = out / ".boxplan-staging-999999999-x"
    stale.mkdir(parents=True)
    (stale / "report.json").write_text("{}")
    assert run_sim("--map", "room", "--out", out, "--no-render").returncode == 0
    assert not stale.exists()


@pytest.mark.slow
def test_long_names_are_refused_up_front_or_work(tmp_path):
    out = tmp_path / "o"
    long_report = out / ("r" * 250 + ".json")                # legal: its temporary name must be too
    r = run_sim("--map", "room", "--out", out, "--no-render", "--report", long_report)
    assert r.returncode == 0, r.stderr
    assert long_report.exists()
    assert_bad_input(run_here(RUN_SIM, "--map", "room", "--no-render", "--out", tmp_path / ("d" * 300)),
                     "longer than the system's")
    deep = tmp_path / "/".join(["x" * 200] * 25)
    assert_bad_input(run_here(RUN_SIM, "--map", "room", "--no-render", "--out", deep), "longer than the system's")


@pytest.mark.slow
def test_a_full_disk_is_one_line_and_keeps_the_earlier_set(tmp_path):
    import os
    import subprocess

    import pytest

    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=5m", "tmpfs", str(disk)],
                                           capture_output=True).returncode != 0:
        pytest.skip("needs root to mount a 5 MB tmpfs")
    try:
        out = disk / "o"
        assert run_sim("--map", "room", "--out", out, "--no-render").returncode == 0
        before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
        free = os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize
        (disk / "fill").write_bytes(b"\0" * max(0, free - 300_000))
        r = run_sim("--map", "room", "--out", out)
        lines = [line for line in r.stderr.splitlines() if "error" in line]
        assert r.returncode == 1 and len(lines) == 1 and "No space left on device" in lines[0], r.stderr
        assert "Traceback" not in r.stderr
        assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
        assert not list(out.glob(".boxplan-staging-*"))
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


@pytest.mark.slow
def test_the_viewer_page_is_bounded_on_huge_maps(tmp_path):
    import numpy as np

    from maps.generate import random_forest
    from sim.views.viewer import write_viewer

    m = random_forest(450_000, np.random.default_rng(0))
    s, g = m.boundary[:3] + 0.5, m.boundary[3:] - 0.5
    t = np.linspace(0, 1, 50)
    write_viewer(tmp_path / "v.html", m, np.array([s, g]), t, s + (g - s) * t[:, None], s, g, "forest")
    html = (tmp_path / "v.html").read_text()
    assert len(html) < 25e6                      # was 112 MB at 100,000 boxes, MemoryError at 450,000
    # the boxes nearest the path as boxes, the others as cells (sim.views.lod): every box accounted for
    import re
    shown = int(re.search(r"the ([\d,]+) boxes nearest the path", html).group(1).replace(",", ""))
    hidden = int(re.search(r"([\d,]+) other boxes \([0-9.]+ m cells\)", html).group(1).replace(",", ""))
    assert shown + hidden == 450_000 and 1_000 <= shown <= 10_000


def test_zero_thickness_blocks_are_drawn_with_area(tmp_path):
    import numpy as np

    from maps.format import parse_map
    from sim.views.mesh import surface

    m = parse_map("boundary 0 0 0 10 10 10\nblock 5 0 0 5 10 10\n", "wall.txt")
    quads = surface(m).quads
    assert len(quads) >= 2
    area = [np.linalg.norm(np.cross(q[1] - q[0], q[3] - q[0])) for q in quads]
    assert max(area) == pytest.approx(100.0, rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("limits", [["--v-max", "1e6"], ["--v-max", "1e4", "--a-max", "1"], ["--v-max", "3000"],
                                    ["--v-max", "50", "--a-max", "1e-3", "--j-max", "1e-3"]])
def test_extreme_limits_cost_about_what_stop_costs(tmp_path, limits):
    """They used to need 27 TiB, 5.6 GB, over 120 s or 88 s: the fillet's chords grew without bound."""
    import json

    r = run_sim("--map", "room", "--no-render", "--out", tmp_path / "o", *limits,
                prefix=("prlimit", "--as=3000000000"), timeout=120)
    assert r.returncode == 0, r.stderr
    e = json.loads((tmp_path / "o" / "report.json").read_text())["execution"]
    assert e["duration_s"] <= e["rest_to_rest_duration_s"] + 1e-9
    assert e["timing_s"] < 30


@pytest.mark.slow
def test_a_higher_v_max_does_not_stop_every_corner():
    """At 1e6 m/s every corner speed used to be a fraction >= 0.35 of v_max: none fitted, all
    stopped. Now the corners still blend, and the motion is faster than at the default v_max and
    no slower than at v_max 8 (where every corner of this path blends). The fastest plan may stop
    at a corner where stopping pays: on the maze's path, from v_max 16 up, one of 11."""
    import maps
    from planners.problem import Problem
    from planners.registry import make_planner
    from sim.motion.blend import time_blended
    from sim.motion.trajectory import Limits

    m = maps.load_map("maze")
    problem = Problem(m, *maps.scenario("maze"))
    path = make_planner("astar").solve(problem).path
    checker = problem.checker()
    default = time_blended(path, Limits(), checker.tree, checker.boundary)
    fast = time_blended(path, Limits(v_max=1e6), checker.tree, checker.boundary)
    eight = time_blended(path, Limits(v_max=8.0), checker.tree, checker.boundary)
    corners = len(path) - 2
    assert len(eight.blended) == corners
    assert fast.duration < default.duration and fast.duration <= eight.duration + 1e-9
    assert len(fast.blended) >= 0.8 * corners


@pytest.mark.slow
@pytest.mark.parametrize("name", ["room", "single_cube", "window"])
def test_raising_v_max_never_slows_the_motion(name):
    """maze took 36.2 s at v_max 3 and 38.2 s at 10: the corner speeds moved with v_max."""
    import maps
    from planners.problem import Problem
    from planners.registry import make_planner
    from sim.motion.blend import time_blended
    from sim.motion.trajectory import Limits

    m = maps.load_map(name)
    problem = Problem(m, *maps.scenario(name))
    path = make_planner("astar").solve(problem).path
    checker = problem.checker()
    durations = [time_blended(path, Limits(v_max=v), checker.tree, checker.boundary).duration
                 for v in (1.3, 2.0, 2.4, 3.0, 3.5, 4.2, 6.0, 10.0, 1e3)]
    assert all(b <= a * (1 + 1e-12) for a, b in zip(durations, durations[1:])), durations
    assert durations[-1] < durations[1]


def test_a_plan_played_slower_keeps_every_limit():
    """An off-grid v_max plays the plan of the grid speed above it slower: speeds scale by the
    pace, accelerations by its square, jerks by its cube, and the curve stays the same."""
    import dataclasses

    import numpy as np

    from planners.geometry.boxtree import build_tree
    from sim.motion.blend import time_blended
    from sim.motion.trajectory import Limits

    fast = Limits(v_max=4.0)
    pts = np.array([[-10, 0, 0], [0, 0, 0], [0, 10, 0], [10, 10, 0.0]])
    boxes = np.array([[-5, 1e-7, -1, -1e-7, 5, 1.0]])
    traj = time_blended(pts, fast, build_tree(boxes), np.array([-20, -20, -20, 20, 20, 20.0]))
    assert traj.pace == 1.0 and traj.blended
    pace = 0.75
    slow = dataclasses.replace(traj, pace=pace)
    assert slow.duration == pytest.approx(traj.duration / pace, rel=1e-12)
    t = np.linspace(0, slow.duration, 20001)
    pos, vel, acc = slow.states(t)
    assert np.allclose(pos, traj.positions(t * pace), atol=1e-12)
    assert np.linalg.norm(vel, axis=1).max() <= fast.v_max * pace * (1 + 1e-9)
    assert np.linalg.norm(vel, axis=1).max() > 0.95 * fast.v_max * pace
    assert np.linalg.norm(acc, axis=1).max() <= fast.a_max * pace ** 2 * (1 + 1e-9)
    jerk = np.linalg.norm(np.diff(acc, axis=0), axis=1) / np.diff(t)
    assert jerk.max() <= fast.j_max * pace ** 3 * (1 + 1e-6)
    assert np.all(slow.corridor_violation(t, pos) == 0)
    assert np.array_equal(slow.t0, traj.t0 / pace) and np.array_equal(pos[-1], pts[-1])


@pytest.mark.slow
def test_a_sample_limit_met_after_planning_is_exit_1_with_the_report(tmp_path):
    import json

    r = run_sim("--map", "maze", "--no-render", "--out", tmp_path / "o", "--control-period", "1e-5")
    assert r.returncode == 1 and "NOT EXECUTED" in r.stdout and "Traceback" not in r.stderr
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["status"] == "solved" and "use a longer period" in report["execution_refused"]


@pytest.mark.slow
@pytest.mark.first   # about a minute and a half of compiling: started at once, beside the rest
def test_an_empty_kernel_cache_is_not_plan_time(tmp_path):
    import json
    import os
    import subprocess
    import sys

    from cli import RUN_SIM, env
    r = subprocess.run([sys.executable, str(RUN_SIM), "--map", "room", "--no-render", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, env={**env(), "NUMBA_CACHE_DIR": str(tmp_path / "cache")},
                       timeout=900)
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "o" / "report.json").read_text())["plan_time_s"] < 1.0   # was 5.4 s of compiling
    assert os.listdir(tmp_path / "cache")
    assert "compiling the planning kernels" in r.stderr   # said only when it compiles (a warm run: no word)
