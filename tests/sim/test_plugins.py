"""run_sim.py --planner FILE.py:NAME: someone else's planner in a child process. Every kind of
misbehaviour is a status within its limit, never a crash or a hang of ours."""
import json
import time

import numpy as np
import pytest

from cli import ROOT, RUN_SIM, assert_bad_input, run_here, run_sim

PLUGINS = ROOT / "tests" / "plugins"


def plugin(name: str) -> str:
    module, _, obj = name.partition(":")
    return f"{PLUGINS / module}.py:{obj}"


def sim(tmp_path, planner, *args, map_="single_cube", timeout=120):
    out = tmp_path / "out"
    t0 = time.perf_counter()
    r = run_sim("--map", map_, "--planner", planner, "--no-render", "--out", out, *args, timeout=timeout)
    wall = time.perf_counter() - t0
    report = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else None
    return r, report, wall, out


@pytest.mark.slow
def test_a_course_class_with_a_colliding_path_is_invalid_with_the_first_collision_named(tmp_path):
    r, report, _, out = sim(tmp_path, plugin("straight:StraightLine"))
    assert r.returncode == 1 and report["status"] == "invalid"
    assert report["planner"] == plugin("straight:StraightLine") and report["planner_name"] == "StraightLine"
    v = report["verification"]
    assert v["first_collision"] == 0 and v["segments"][0]["block"] == 0 and v["segments"][0]["map_line"] == 2
    assert "INVALID: segment 0 of 1 enters block 0 (map line 2)" in r.stdout
    assert report["execution"] is None and (out / "planner.log").exists()


@pytest.mark.slow
def test_a_function_planner_with_a_valid_path_is_solved_and_executed(tmp_path):
    r, report, _, _ = sim(tmp_path, plugin("straight:over_the_top"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert report["status"] == "solved" and report["execution"]["collisions"] == 0
    assert report["stats"]["raw_vertices"] == 4    # taken as it is: no smoothing of ours


@pytest.mark.slow
def test_sibling_modules_import_and_the_clearance_judges_it(tmp_path):
    r, report, _, _ = sim(tmp_path, plugin("course_astar:MyPlanner"), map_="window")
    assert r.returncode == 0 and report["status"] == "solved", r.stdout
    r, report, _, _ = sim(tmp_path, plugin("course_astar:MyPlanner"), map_="single_cube")
    assert report["status"] == "invalid" and "clearance zone only" in r.stdout     # sampled edges cut the corner


@pytest.mark.slow
def test_a_module_spec_resolves_from_the_working_directory(tmp_path):
    import subprocess
    import sys

    from cli import RUN_SIM, env
    r = subprocess.run([sys.executable, str(RUN_SIM), "--map", "single_cube", "--planner", "straight:over_the_top",
                        "--no-render", "--out", str(tmp_path / "o")], cwd=PLUGINS, capture_output=True, text=True,
                       env=env(), timeout=120)
    assert r.returncode == 0, r.stderr


@pytest.mark.slow
def test_an_exception_is_status_error_with_its_last_line_and_the_traceback_in_the_log(tmp_path):
    r, report, _, out = sim(tmp_path, plugin("misbehaving:Raises"))
    assert r.returncode == 1 and report["status"] == "error"
    assert "ValueError: the heap is empty (while planning)" in r.stdout
    log = (out / "planner.log").read_text()
    assert "Traceback" in log and "misbehaving.py" in log


@pytest.mark.slow
@pytest.mark.parametrize("name", ["misbehaving:Hangs", "misbehaving:SpinsInC"])
def test_a_hang_is_killed_at_the_time_limit(tmp_path, name):
    r, report, wall, _ = sim(tmp_path, plugin(name), "--time-limit", "2")
    assert r.returncode == 1 and report["status"] == "timeout"
    assert "time limit" in r.stdout
    assert wall < 2 + 8, wall      # the limit, plus both processes' start-up and the kill


@pytest.mark.slow
def test_unbounded_allocation_is_status_memory(tmp_path):
    r, report, wall, _ = sim(tmp_path, plugin("misbehaving:Hog"), "--memory-limit", "1G", "--time-limit", "30")
    assert r.returncode == 1 and report["status"] == "memory", r.stdout
    assert wall < 30


@pytest.mark.slow
def test_a_megabyte_of_output_goes_to_the_log(tmp_path):
    r, report, _, out = sim(tmp_path, plugin("misbehaving:Chatty"))
    assert r.returncode == 0 and report["status"] == "solved"
    assert (out / "planner.log").stat().st_size >= 1024 ** 2
    assert len(r.stdout) < 10_000 and len(r.stderr) < 10_000


@pytest.mark.slow
@pytest.mark.parametrize("name, status, needle", [
    ("misbehaving:Exits", "error", "exited with status 3"),
    ("misbehaving:Segfaults", "error", "died of signal SIGSEGV"),
    ("misbehaving:NeedsMissingModule", "error", "No module named 'pqdict_not_installed_here'"),
    ("misbehaving:ReturnsNothing", "no_path", "returned None"),
    ("misbehaving:ReturnsGarbage", "error", "plan() returned str, not an array of numbers"),
    ("misbehaving:ReturnsNaN", "error", "point 1 is not finite"),
    ("misbehaving:ReturnsTooManyPoints", "error", "150000 points is more than the 100000 a path may have"),
])
def test_other_failures_are_statuses(tmp_path, name, status, needle):
    r, report, _, out = sim(tmp_path, plugin(name))
    assert r.returncode == 1 and report["status"] == status, r.stdout + r.stderr
    assert needle in r.stdout, r.stdout
    assert report["message"] and "Traceback" not in r.stderr    # our outputs whole, our process fine
    assert (out / "planner.log").exists()


@pytest.mark.slow
@pytest.mark.parametrize("spec, needle", [
    ("misbehaving:WrongConstructor", "does not fit its constructor"),
    ("misbehaving:wrong_arity", "does not take (boundary, blocks, start, goal)"),
    ("straight:NOT_A_PLANNER", "found a int, not a planner"),
    ("straight:Missing", "has no 'Missing'"),
    ("nonexistent:Planner", "no such file"),
])
def test_no_such_planner_is_bad_input(tmp_path, spec, needle):
    r = run_here(RUN_SIM, "--map", "single_cube", "--planner", plugin(spec), "--no-render", "--out", tmp_path / "o")
    assert_bad_input(r, needle)
    assert not (tmp_path / "o" / "report.json").exists()


@pytest.mark.slow
def test_plan_time_is_the_plan_call_alone(tmp_path):
    r, report, wall, _ = sim(tmp_path, plugin("slow_import:over_the_top"))
    assert r.returncode == 0
    assert report["plan_time_s"] < 0.1 < 1.5 < wall


@pytest.mark.slow
def test_numpy_global_seed_makes_runs_repeatable(tmp_path):
    paths = []
    for seed in (3, 3, 4):
        r, report, _, _ = sim(tmp_path, plugin("misbehaving:UsesGlobalRandom"), "--seed", str(seed))
        assert r.returncode == 0
        assert report["params"]["seed"] == seed
        paths.append(np.array(report["path"]))
    assert np.array_equal(paths[0], paths[1]) and not np.array_equal(paths[0], paths[2])


@pytest.mark.slow
def test_the_benchmark_puts_a_users_planner_beside_ours(tmp_path):
    from cli import benchmark
    r = benchmark("--maps", "single_cube,room", "--planners", f"astar,{plugin('straight:over_the_top')}", "--runs", "2",
                  "--weights", "1", "--peers", "none", "--no-execution", "--out", tmp_path / "b")
    assert r.returncode == 0, r.stderr
    import csv
    rows = list(csv.DictReader(open(tmp_path / "b" / "results.csv")))
    mine = [row for row in rows if row["planner"].endswith("straight.py:over_the_top")]
    assert sorted((row["map"], row["seed"], row["status"]) for row in mine) == [
        ("room", "0", "invalid"), ("room", "1", "invalid"), ("single_cube", "0", "solved"), ("single_cube", "1", "solved")]
    assert "straight.py:over_the_top" in (tmp_path / "b" / "summary.md").read_text()
