"""Regression tests for what a hostile but ordinary user broke (outputs, memory, limits, API)."""
from __future__ import annotations

import json
import os
import signal
import stat
import subprocess

import numpy as np
import pytest

import maps
from cli import BENCHMARK, RUN_SIM, assert_bad_input, error_lines, interrupt_when, run_here, run_sim
from fakes import ConstantChecker
from planners.problem import InvalidProblem, Problem
from planners.registry import make_planner

FAST = ("--map", "room", "--no-render")


# ----------------------------------------------------------------------------------------
# 1. outputs never destroy what is not theirs


def _mknod(path, major, minor):
    try:
        os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(major, minor))
    except (PermissionError, OSError) as exc:
        pytest.skip(f"cannot make a device node here ({exc}); the check needs root or CAP_MKNOD")


@pytest.mark.slow
@pytest.mark.parametrize("minor,name", [(7, "full"), (3, "null")])
def test_report_onto_a_device_node_is_refused_and_the_node_survives(tmp_path, minor, name):
    node = tmp_path / name
    _mknod(node, 1, minor)
    r = run_sim(*FAST, "--out", tmp_path / "o", "--report", node)
    assert_bad_input(r, "not a regular file")
    assert "character device" in r.stderr
    assert stat.S_ISCHR(os.stat(node).st_mode)
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_report_through_a_symlink_replaces_its_target_and_keeps_the_link(tmp_path):
    target = tmp_path / "target.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    r = run_sim(*FAST, "--out", tmp_path / "o", "--report", link)
    assert r.returncode == 0, r.stderr
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert json.loads(target.read_text())["status"] == "solved"


def test_symlink_to_a_device_is_refused(tmp_path):
    node = tmp_path / "dev"
    _mknod(node, 1, 3)
    link = tmp_path / "link.json"
    link.symlink_to(node)
    assert_bad_input(run_here(RUN_SIM, *FAST, "--out", tmp_path / "o", "--report", link), "not a regular file")


@pytest.mark.slow
@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_new_outputs_follow_the_umask(tmp_path, umask, mode):
    out = tmp_path / "o"
    r = run_sim("--map", "room", "--out", out, umask=umask)
    assert r.returncode == 0, r.stderr
    for name in ("report.json", "rollout.gif", "plot.png", "frames/0000.png"):
        assert stat.S_IMODE(os.stat(out / name).st_mode) == mode, name


@pytest.mark.slow
def test_a_replaced_report_keeps_its_mode(tmp_path):
    report = tmp_path / "r.json"
    report.write_text("{}")
    os.chmod(report, 0o640)
    assert run_sim(*FAST, "--out", tmp_path / "o", "--report", report).returncode == 0
    assert stat.S_IMODE(os.stat(report).st_mode) == 0o640
    assert json.loads(report.read_text())["status"] == "solved"


# ----------------------------------------------------------------------------------------
# 2. output paths are checked before the work


@pytest.fixture
def read_only_dir(tmp_path):
    mnt = tmp_path / "ro"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a read-only tmpfs here: {r.stderr.decode().strip()}")
    yield mnt
    subprocess.run(["umount", str(mnt)], capture_output=True)


def test_bad_output_paths_exit_2_before_planning(tmp_path, read_only_dir):
    existing_file = tmp_path / "file"
    existing_file.write_text("keep me")
    existing_dir = tmp_path / "dir"
    existing_dir.mkdir()
    cases = [
        (["--out", "/proc/boxplan-test"], "cannot write"),
        (["--out", existing_file], "not a directory"),
        (["--out", tmp_path / "o", "--report", existing_dir], "not a regular file"),
        (["--out", read_only_dir / "o"], "Read-only file system"),
        (["--out", tmp_path / "o2", "--report", read_only_dir / "r.json"], "Read-only file system"),
        (["--out", ""], "must not be an empty path"),
        (["--out", tmp_path / "o3", "--report", ""], "must not be an empty path"),
    ]
    for args, needle in cases:
        r = run_here(RUN_SIM, "--map", "room", *args)
        assert_bad_input(r, needle)
        assert "planning" not in r.stderr
    assert existing_file.read_text() == "keep me"
    # rendering included: a frames path that is a file is refused up front too
    out = tmp_path / "o4"
    out.mkdir()
    (out / "frames").write_text("not a directory")
    assert_bad_input(run_here(RUN_SIM, "--map", "room", "--out", out), "not a directory")


@pytest.mark.slow
def test_benchmark_bad_out_exits_2(tmp_path, read_only_dir):
    existing_file = tmp_path / "file"
    existing_file.write_text("x")
    for out, needle in [("/proc/boxplan-test", "cannot write"), (existing_file, "not a directory"),
                        (read_only_dir / "b", "Read-only file system"), ("", "empty path")]:
        r = run_here(BENCHMARK, "--maps", "room", "--planners", "astar", "--peers", "none", "--runs", "1", "--out", out)
        assert_bad_input(r, needle)


# ----------------------------------------------------------------------------------------
# 3. Bi-RRT memory and time are bounded by the tree, not the boundary


def _box_world(tmp_path, extent: str, blocks: str = "block 5 5 0 6 6 3\n") -> str:
    path = tmp_path / f"w{extent}.txt"
    path.write_text(f"boundary 0 0 0 {extent} 10 3\n{blocks}")
    return str(path)


@pytest.mark.slow
@pytest.mark.parametrize("extent", ["1e9", "1e15"])
def test_birrt_in_a_huge_boundary_stays_small_and_on_time(tmp_path, extent):
    cage = "".join(f"block {b}\n" for b in ["2 2 0 3 2.1 3", "2 2.9 0 3 3 3", "2 2 0 2.1 3 3", "2.9 2 0 3 3 3"])
    world = _box_world(tmp_path, extent, cage)  # the goal is caged: Bi-RRT runs its whole limit
    r = run_sim("--map", world, "--start", "1", "1", "1", "--goal", "2.5", "2.5", "1", "--planner", "birrt",
                "--time-limit", "3", "--no-render", "--out", tmp_path / "o",
                prefix=("prlimit", "--as=4000000000"), timeout=120)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["status"] == "timeout" and report["plan_time_s"] < 3.5


def test_birrt_in_a_1e308_boundary_is_refused_with_its_size(tmp_path):
    r = run_here(RUN_SIM, "--map", _box_world(tmp_path, "1e308"), "--start", "1", "1", "1", "--goal", "9", "9", "1",
                "--planner", "birrt", "--out", tmp_path / "o")
    assert_bad_input(r, "1e+308 m across")


# ----------------------------------------------------------------------------------------
# 4. huge box counts: limit covers the set-up, progress, signals


@pytest.fixture(scope="module")
def many_boxes(tmp_path_factory):
    """200,000 tiny blocks scattered over a 100 x 100 x 10 m world."""
    rng = np.random.default_rng(1)
    lo = rng.uniform([0, 0, 0], [99.9, 99.9, 9.9], (200_000, 3))
    lo = lo[np.linalg.norm(lo - [1, 1, 1], axis=1) > 0.5]
    lo = lo[np.linalg.norm(lo - [95, 95, 5], axis=1) > 0.5]
    path = tmp_path_factory.mktemp("many") / "many.txt"
    with open(path, "w") as fh:
        fh.write("boundary 0 0 0 100 100 10\n")
        np.savetxt(fh, np.hstack([lo, lo + 0.02]), fmt="block %.4f %.4f %.4f %.4f %.4f %.4f")
    return str(path)


@pytest.mark.slow
def test_many_boxes_time_limit_covers_the_set_up(tmp_path, many_boxes):
    for planner in ("astar", "birrt"):
        r = run_sim("--map", many_boxes, "--start", "1", "1", "1", "--goal", "95", "95", "5", "--planner", planner,
                    "--time-limit", "1", "--resolution", "0.2", "--no-render", "--out", tmp_path / planner,
                    timeout=300, process=True)   # the set-up of a fresh process is the point
        assert r.returncode in (0, 1) and "Traceback" not in r.stderr, r.stderr
        report = json.loads((tmp_path / planner / "report.json").read_text())
        assert report["plan_time_s"] < 1.6, (planner, report["plan_time_s"])


@pytest.mark.slow
@pytest.mark.parametrize("stage", ["planning with", "building the PyBullet world", "rendering frame 1/"])
def test_sigterm_ends_the_run_within_a_second_at_any_stage(tmp_path, many_boxes, stage):
    code, stderr, seconds = interrupt_when(
        ["--map", many_boxes, "--start", 1, 1, 1, "--goal", 95, 95, 5, "--resolution", "0.2", "--out",
         tmp_path / "o"], stage, sig=signal.SIGTERM)
    assert code == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert seconds < 1.5, (stage, seconds)
    assert not (tmp_path / "o" / "report.json").exists()


@pytest.mark.slow
def test_every_long_stage_says_what_it_does(tmp_path, many_boxes):
    r = run_sim("--map", many_boxes, "--start", 1, 1, 1, "--goal", 95, 95, 5, "--resolution", "0.2",
                "--no-render", "--out", tmp_path / "o", timeout=300)
    assert r.returncode == 0, r.stderr
    for needle in ("reading map", "planning with astar", "building the PyBullet world", "verifying",
                   "timing the path"):
        assert needle in r.stderr, needle


# ----------------------------------------------------------------------------------------
# 5. overflow in the lattice size


@pytest.mark.slow
def test_lattice_overflow_is_refused_with_its_size(tmp_path):
    assert_bad_input(run_here(RUN_SIM, "--map", "room", "--resolution", "1e-300", "--out", tmp_path / "o"), "cells")
    r = run_here(RUN_SIM, "--map", _box_world(tmp_path, "1e308"), "--start", "1", "1", "1", "--goal", "9", "9", "1",
                "--out", tmp_path / "o")
    assert_bad_input(r, "cells")


# ----------------------------------------------------------------------------------------
# 6. an interrupted render leaves the previous run's whole set


@pytest.mark.slow
def test_interrupted_render_keeps_the_old_set(tmp_path):
    out = tmp_path / "o"
    first = run_sim("--map", "room", "--out", out)
    assert first.returncode == 0, first.stderr
    old = json.loads((out / "report.json").read_text())
    before = {p.name: p.stat().st_mtime_ns for p in (out / "frames").iterdir()}
    code, stderr, _ = interrupt_when(["--map", "room", "--planner", "birrt", "--out", out], "rendering frame 11/")
    assert code == 130, stderr
    report = json.loads((out / "report.json").read_text())
    assert report == old
    frames = sorted(p.name for p in (out / "frames").iterdir())
    assert frames == sorted(os.path.basename(f) for f in old["frames"])
    assert {p.name: p.stat().st_mtime_ns for p in (out / "frames").iterdir()} == before
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


# ----------------------------------------------------------------------------------------
# 7. the benchmark's invalid input is exit 2


def test_benchmark_invalid_problem_exits_2():
    r = run_here(BENCHMARK, "--maps", "room", "--planners", "astar", "--clearance", "100", "--peers", "none", "--runs", "1",
                  "--out", "/tmp/boxplan-never-written")
    assert_bad_input(r, "clearance")


# ----------------------------------------------------------------------------------------
# 8. the smaller ones


def test_map_with_a_utf8_bom_is_read():
    m = maps.parse_map("\ufeffboundary 0 0 0 1 1 1\nblock 0.2 0.2 0.2 0.4 0.4 0.4\n")
    assert m.boundary.tolist() == [0, 0, 0, 1, 1, 1] and m.blocks.tolist() == [[0.2, 0.2, 0.2, 0.4, 0.4, 0.4]]


@pytest.mark.slow
@pytest.mark.parametrize("args,needle", [
    (["--weight", "1e308"], "weight"),
    (["--v-max", "1e-12"], "--v-max"),
    (["--v-max", "1e308"], "--v-max"),
    (["--j-max", "1e-300"], "--j-max"),
    (["--v-max", "1e-5"], "--v-max"),
])
def test_limits_are_refused_before_planning_naming_the_limit(tmp_path, args, needle):
    r = run_here(RUN_SIM, *FAST, *args, "--out", tmp_path / "o")
    assert_bad_input(r, needle)
    assert "planning" not in r.stderr and "RuntimeWarning" not in r.stderr
    assert not error_lines(r)[0].rstrip().endswith(":")


def test_ruckig_reason_is_a_whole_sentence():
    from sim.motion.trajectory import Limits, TrajectoryError, time_polyline

    with pytest.raises(TrajectoryError) as info:
        time_polyline(np.array([[0.0, 0, 0], [1e10, 0, 0]]), Limits())  # ruckig fails on this one
    msg = str(info.value)
    assert "\n" not in msg and "input:" not in msg and "--v-max 2" in msg


def test_small_clearance_is_warned_about_up_front(tmp_path):
    r = run_sim(*FAST, "--clearance", "0", "--out", tmp_path / "o")
    assert "below the ray validator's 0.001 m margin" in r.stderr
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["warnings"]
    if r.returncode != 0:
        assert "below the ray validator's margin" in r.stdout


def test_a_long_control_period_checks_the_motion_not_the_chord(tmp_path):
    r = run_sim(*FAST, "--control-period", "1e6", "--out", tmp_path / "o")
    assert r.returncode == 0, r.stdout + r.stderr
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["execution"]["collisions"] == 0 and report["execution"]["samples"] == 2


def test_sub_millisecond_plans_print_a_unit_that_fits(tmp_path):
    r = run_sim("--map", "single_cube", "--planner", "birrt", "--no-render", "--out", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    first = r.stdout.splitlines()[0]
    assert "planned in 0.000 s" not in first and (" ms" in first or " us" in first), first


# ----------------------------------------------------------------------------------------
# 9. the Python API keeps to its documented errors


ROOM = maps.load_map("room")
START, GOAL = maps.scenario("room")


@pytest.mark.parametrize("make,error,needle", [
    (lambda: Problem(ROOM, "1 2 3", GOAL), InvalidProblem, "string"),
    (lambda: Problem({}, START, GOAL), InvalidProblem, "maps.Map"),
    (lambda: Problem(None, START, GOAL), InvalidProblem, "maps.Map"),
    (lambda: Problem(object(), START, GOAL), InvalidProblem, "maps.Map"),
    (lambda: Problem(ROOM, None, GOAL), InvalidProblem, "missing"),
    (lambda: Problem(ROOM, START, GOAL, clearance=True), InvalidProblem, "clearance"),
    (lambda: Problem(ROOM, START, GOAL, clearance="0.1"), InvalidProblem, "clearance"),
    (lambda: Problem(ROOM, START, GOAL, time_limit_s=float("inf")), InvalidProblem, "finite"),
    (lambda: maps.Map(boundary=[0, 0, 0, 1, 1, 1], blocks=[1, 2, 3]), maps.MapError, "6 numbers"),
    (lambda: maps.Map(boundary=[0, 0, 0, 1, 1, 1], blocks="abc"), maps.MapError, "string"),
    (lambda: maps.Map(boundary=[0, 0, 0, 1, 1, 1], blocks=[[0, 0, 0, 1, 1, 1]], colors=[1, 2]),
     maps.MapError, "colour"),
    (lambda: make_planner("astar", resolution_m="0.1"), InvalidProblem, "resolution"),
    (lambda: make_planner("astar", weight=True), InvalidProblem, "weight"),
    (lambda: make_planner("birrt", step_m=np.nan), InvalidProblem, "step"),
])
def test_api_errors_are_named(make, error, needle):
    with pytest.raises(error) as info:
        make()
    assert type(info.value) is error and needle in str(info.value)


def test_api_accepts_numpy_scalars():
    problem = Problem(ROOM, START, GOAL, clearance=np.float32(0.1), time_limit_s=np.int64(5))
    assert problem.clearance == pytest.approx(0.1) and isinstance(problem.clearance, float)
    planner = make_planner("astar", weight=np.float64(2.0), resolution_m=np.float32(0.25))
    assert planner.solve(problem).ok


def test_map_like_objects_are_validated_as_maps():
    class Like:
        boundary = [0, 0, 0, 10, 10, 3]
        blocks = [[4, 4, 0, 5, 5, 3]]

    problem = Problem(Like(), [1, 1, 1], [9, 9, 1])
    assert isinstance(problem.map, maps.Map) and problem.map.blocks.shape == (1, 6)

    class Bad(Like):
        blocks = [[5, 5, 0, 4, 4, 3]]  # min > max

    with pytest.raises(InvalidProblem, match="min > max"):
        Problem(Bad(), [1, 1, 1], [9, 9, 1])


# ----------------------------------------------------------------------------------------
# honest statuses


def LyingChecker(m):
    """Calls every segment free and knows no boxes: a planner given it walks through walls."""
    return ConstantChecker(m.boundary, free=True)


@pytest.mark.parametrize("name", ["astar", "birrt"])
def test_a_path_through_a_wall_is_invalid_not_solved(name, caplog):
    from planners.problem import Status

    problem = Problem(ROOM, START, GOAL, time_limit_s=10)
    result = make_planner(name).solve(problem, checker=LyingChecker(ROOM), rng=np.random.default_rng(0))
    assert result.status is Status.INVALID and not result.ok and len(result.path) == 0
    assert result.stats.rejected_path
    assert any("fails the exact re-check" in r.message for r in caplog.records)


def test_smoothing_cut_short_by_the_deadline_keeps_the_path():
    from planners.pipeline import finish
    from planners.problem import Deadline, Status
    from planners.smoothing import SmoothingParams

    problem = Problem(ROOM, START, GOAL, time_limit_s=10)
    checker = problem.checker()
    raw = make_planner("astar").search(problem, checker, None, Deadline(10))
    assert raw.ok
    expired = Deadline(0.0)
    result = finish(problem, checker, raw, expired, SmoothingParams())
    assert result.status is Status.SOLVED and result.stats.smoothing_cut_short
    assert np.array_equal(result.path, raw.path)
    assert collision_free(result.path)


def collision_free(path) -> bool:
    from planners.collision import segments_free

    return bool(segments_free(ROOM, path[:-1], path[1:]).all())


def test_the_report_is_committed_last_whatever_the_path_spelling(tmp_path, monkeypatch):
    import sim.outputs
    from sim.outputs import Staging

    monkeypatch.chdir(tmp_path)
    staging = Staging(tmp_path / "o")
    for name in ("report.json", "a.gif", "z.png"):
        staging.path(name).write_text(name)
    order = []
    real = os.replace
    monkeypatch.setattr(sim.outputs.os, "replace", lambda a, b: (order.append(os.path.basename(b)), real(a, b)))
    staging.commit(last=type(tmp_path)("o/report.json"))   # relative, as --out o gives it
    assert order[-1] == "report.json" and sorted(order) == ["a.gif", "report.json", "z.png"]
