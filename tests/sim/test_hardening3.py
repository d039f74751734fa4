"""Hardening, round three: someone else's code cannot outlive its limits, fool the verdict or
change files outside the run; every file a user names is read with guards."""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import maps
from cli import ROOT, RUN_SIM, assert_bad_input, run, run_here, run_sim
from planners.problem import Problem, Status
from planners.registry import make_planner

HOSTILE = ROOT / "tests" / "plugins" / "hostile.py"
VALIDATE = ROOT / "scripts" / "validate.py"
CHECK = ROOT / "scripts" / "check_checker.py"
CUBE = maps.load_map("single_cube")


def hostile(name: str) -> str:
    return f"{HOSTILE}:{name}"


def survivors(mark: Path) -> list[str]:
    """The marks still locked: a process that left one still lives (locks die with them)."""
    import fcntl

    held = []
    for m in mark.iterdir():
        fd = os.open(m, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            held.append(m.name)
        finally:
            os.close(fd)
    return held


def digest(root: Path, skip: Path) -> dict:
    """Every file under ``root`` outside ``skip``: its bytes' hash (links: where they point)."""
    out = {}
    for p in sorted(root.rglob("*")):
        if skip in p.parents or p == skip:
            continue
        if p.is_symlink():
            out[str(p)] = "-> " + os.readlink(p)
        elif p.is_file():
            out[str(p)] = hashlib.sha1(p.read_bytes()).hexdigest()
    return out


@pytest.fixture(params=["1", "0"], ids=["pid-namespace", "subreaper"])
def containment(request, monkeypatch):
    """Both ways of finding everything a child starts: a fresh PID namespace, and the
    subreaper's scan alone (machines that allow no namespace)."""
    monkeypatch.setenv("BOXPLAN_PID_NAMESPACE", request.param)
    return request.param


@pytest.mark.slow
def test_a_planner_that_escapes_every_way_leaves_nothing_behind(tmp_path, containment):
    """Double fork + setsid() daemon, links planted from OUT to files outside it, memory hogs
    forked: status memory, nothing it started survives, nothing outside OUT changes (not even
    a second after the run, when its daemon meant to write)."""
    world = tmp_path / "world"
    world.mkdir()
    (world / "map.txt").write_text((ROOT / "maps" / "data" / "single_cube.txt").read_text())
    (world / "sentinel.txt").write_text("untouched\n")
    out, mark = world / "out", tmp_path / "mark"
    mark.mkdir()
    before = digest(world, out)
    os.environ.update(HOSTILE_OUT=str(out), HOSTILE_TARGET=str(world / "map.txt"),
                      HOSTILE_SENTINEL=str(world / "sentinel.txt"), HOSTILE_MARK=str(mark))
    try:
        r = run_sim("--map", world / "map.txt", "--start", 2.3, 2.3, 1.3, "--goal", 7, 7, 5.5, "--planner",
                    hostile("Everything"), "--memory-limit", "1.5G", "--no-render", "--out", out, timeout=300,
                    process=True)
    finally:
        for k in ("HOSTILE_OUT", "HOSTILE_TARGET", "HOSTILE_SENTINEL", "HOSTILE_MARK"):
            os.environ.pop(k)
    report = json.loads((out / "report.json").read_text())
    assert r.returncode == 1 and report["status"] == "memory", r.stdout + r.stderr
    assert not (out / "report.json").is_symlink() and not (out / "trajectory.csv").is_symlink()
    assert any(m.name.startswith("daemon") for m in mark.iterdir()) and any(m.name.startswith("hog") for m in mark.iterdir())
    time.sleep(2.0)   # the daemon would have written by now
    assert not any(m.name.startswith("wrote") for m in mark.iterdir())
    assert digest(world, out) == before
    assert json.loads((out / "report.json").read_text())["status"] == "memory"
    assert survivors(mark) == []


@pytest.mark.slow
@pytest.mark.parametrize("name", ["DoubleForks"])
def test_a_setsid_grandchild_is_ended_and_cannot_rewrite_the_report(tmp_path, containment, name):
    out, mark = tmp_path / "out", tmp_path / "mark"
    mark.mkdir()
    os.environ.update(HOSTILE_OUT=str(out), HOSTILE_MARK=str(mark))
    try:
        r = run_sim("--map", "single_cube", "--planner", hostile(name), "--no-render", "--out", out, process=True)
    finally:
        os.environ.pop("HOSTILE_OUT")
        os.environ.pop("HOSTILE_MARK")
    assert r.returncode == 1
    assert "still ran when it was done: ended" in json.loads((out / "report.json").read_text())["message"]
    time.sleep(1.5)
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "invalid" and not any(m.name.startswith("rewrote") for m in mark.iterdir())
    assert survivors(mark) == []


@pytest.mark.slow
def test_the_benchmark_ends_what_a_planner_left_running_too(tmp_path, monkeypatch):
    from cli import benchmark

    mark = tmp_path / "mark"
    mark.mkdir()
    monkeypatch.setenv("HOSTILE_MARK", str(mark))
    r = benchmark("--maps", "single_cube", "--planners", hostile("DoubleForks"), "--runs", "1", "--peers", "none",
                  "--no-execution", "--out", tmp_path / "b")
    assert r.returncode == 0 and "invalid" in (tmp_path / "b" / "results.csv").read_text(), r.stderr
    assert [m for m in mark.iterdir() if m.name.startswith("daemon")] and survivors(mark) == []


def solve(spec: str, time_limit_s: float = 20.0, **params):
    start, goal = maps.scenario("single_cube")
    problem = Problem(CUBE, start, goal, clearance=0.01, time_limit_s=time_limit_s)
    t0 = time.perf_counter()
    result = make_planner(spec, **params).solve(problem)
    return result, time.perf_counter() - t0


@pytest.mark.parametrize("name", ["ThreadSpins", "HangsInDel"])
def test_a_planner_that_returned_is_done_whatever_it_left_running(name):
    result, wall = solve(hostile(name), time_limit_s=30.0)
    assert result.status is Status.SOLVED and wall < 15.0, (result.status, result.stats.extra, wall)


@pytest.mark.slow
def test_a_ulimit_below_the_memory_limit_is_clamped_to_with_one_line(tmp_path):
    """Under a shell's ulimit -v of 3 GiB (the default --memory-limit is 4 GiB) a plug-in still
    runs: its child gets the limit in force, and one warning line says so."""
    out = tmp_path / "o"
    r = run_sim("--map", "single_cube", "--planner", f"{STRAIGHT}:over_the_top", "--no-render", "--out", out,
                prefix=("prlimit", f"--as={3 * 1024 ** 3}"), timeout=120)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    notes = [line for line in r.stderr.splitlines() if "address-space limit in force" in line]
    assert len(notes) == 1 and "the default memory limit" in notes[0] and "the child gets 3 GiB" in notes[0], notes
    assert json.loads((out / "report.json").read_text())["status"] == "solved"


def test_the_memory_limit_follows_the_ulimit_in_force(monkeypatch):
    from planners.foreign import spec

    monkeypatch.setattr(spec, "address_space_in_force", lambda: 2 * 1024 ** 3)
    limit, note = spec.effective_memory_limit(3 * 1024 ** 3)
    assert limit == 2 * 1024 ** 3 and "--memory-limit 3 GiB" in note and "the child gets 2 GiB" in note
    assert spec.effective_memory_limit(1024 ** 3) == (1024 ** 3, None)      # below the limit in force: as asked
    monkeypatch.setattr(spec, "address_space_in_force", lambda: 100 * 1024 ** 2)
    with pytest.raises(spec.SpecError, match="ulimit -v.* is 100 MiB, below the 256 MiB .*raise it"):
        spec.effective_memory_limit()


def test_a_clock_turned_back_cannot_make_a_negative_plan_time():
    result, wall = solve(hostile("TurnsClockBack"))
    assert result.status is Status.SOLVED and 0.0 <= result.plan_time_s <= wall


@pytest.mark.slow
@pytest.mark.parametrize("kind, needle", [
    ("banana", "status 'banana'"), ("no-path", "holds no path"), ("huge-shape", "impossible shape"),
    ("strings", "type '<U3'"), ("wrong-shape", "not (K, 3)"), ("npz-bomb", "does not start as an answer does"),
])
def test_an_answer_the_planner_forged_is_its_error(monkeypatch, kind, needle):
    monkeypatch.setenv("HOSTILE_ANSWER", kind)
    result, _ = solve(hostile("WritesItsOwnAnswer"))
    assert result.status is Status.ERROR and needle in result.stats.extra["message"], result.stats.extra


@pytest.mark.parametrize("kind", ["string-times", "negative-time"])
def test_times_in_a_forged_answer_are_clamped_to_what_was_measured(monkeypatch, kind):
    monkeypatch.setenv("HOSTILE_ANSWER", kind)
    result, wall = solve(hostile("WritesItsOwnAnswer"))
    assert result.status is Status.NO_PATH and 0.0 <= result.plan_time_s <= wall
    assert 0.0 <= result.stats.extra["setup_time_s"] <= wall


@pytest.mark.slow
def test_a_suite_of_forged_answers_still_gives_its_table(tmp_path, monkeypatch):
    monkeypatch.setenv("HOSTILE_ANSWER", "banana")
    suite = tmp_path / "suite.json"
    suite.write_text(json.dumps([{"map": "single_cube"}, {"map": "room"}]))
    r = run(VALIDATE, "--suite", suite, "--planner", hostile("WritesItsOwnAnswer"), "--out", tmp_path / "o", process=True)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    table = (tmp_path / "o" / "suite.md").read_text()
    assert table.count("| error |") == 2 and "status 'banana'" in table


# -- files outside the run ----------------------------------------------------------------------

STRAIGHT = ROOT / "tests" / "plugins" / "straight.py"


@pytest.mark.slow
def test_a_suite_problem_named_dot_dot_stays_inside_out(tmp_path):
    from sim.suite import load_suite

    suite = tmp_path / "suite.json"
    suite.write_text(json.dumps([{"map": "single_cube", "name": ".."}, {"map": "single_cube", "name": "."},
                                 {"map": "single_cube", "name": "../../etc"}, {"map": "single_cube", "name": "/abs"}]))
    names = [p.name for p in load_suite(str(suite))]
    assert all(n and not n.startswith(".") and "/" not in n for n in names), names
    one = tmp_path / "one.json"
    one.write_text(json.dumps([{"map": "single_cube", "name": ".."}]))
    (tmp_path / "runs").mkdir()
    out = tmp_path / "runs" / "o"
    before = sorted(p.name for p in tmp_path.iterdir())
    r = run(VALIDATE, "--suite", one, "--planner", f"{STRAIGHT}:over_the_top", "--out", out)
    assert r.returncode == 0, r.stdout + r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["o"]
    assert (out / "problem-0" / "report.json").exists() and (out / "suite.md").exists()


def planting(tmp_path, monkeypatch, name: str, *args):
    """Run the planter ``name`` on a copy of single_cube in its own directory, pointed at that
    map: (run_sim's result, the output directory, the map file, the map's bytes before)."""
    world = tmp_path / "w"
    world.mkdir()
    (world / "map.txt").write_text((ROOT / "maps" / "data" / "single_cube.txt").read_text())
    out = world / "out"
    monkeypatch.setenv("HOSTILE_OUT", str(out))
    monkeypatch.setenv("HOSTILE_TARGET", str(world / "map.txt"))
    keep = (world / "map.txt").read_bytes()
    r = run_sim("--map", world / "map.txt", "--start", 2.3, 2.3, 1.3, "--goal", 7, 7, 5.5, "--planner",
                hostile(name), "--out", out, *args, process=True)
    return r, out, world / "map.txt", keep


@pytest.mark.slow
def test_a_directory_planted_at_an_output_is_one_line_and_the_map_stays(tmp_path, monkeypatch):
    r, out, map_file, keep = planting(tmp_path, monkeypatch, "PlantsDirectory", "--no-render")
    lines = [line for line in r.stderr.splitlines() if "error" in line]
    assert r.returncode == 1 and "Traceback" not in r.stderr and len(lines) == 1, r.stderr
    assert "a directory took the place of this output" in lines[0] and "trajectory.csv" in lines[0]
    assert map_file.read_bytes() == keep


@pytest.mark.slow
def test_planted_links_and_fifos_are_replaced_not_followed(tmp_path, monkeypatch):
    r, out, map_file, keep = planting(tmp_path, monkeypatch, "PlantsLinks", "--video", "gif")
    assert r.returncode == 0, r.stdout + r.stderr
    assert map_file.read_bytes() == keep
    for name in ("report.json", "plot.png", "trajectory.csv"):
        assert (out / name).is_file() and not (out / name).is_symlink(), name
    assert json.loads((out / "report.json").read_text())["status"] == "solved"


@pytest.mark.slow
def test_validate_never_removes_its_own_input(tmp_path):
    out = tmp_path / "o"
    assert run_sim("--map", "room", "--no-render", "--out", out).returncode == 0
    path = out / "flight.csv"           # a name validate writes only when flying
    path.write_text((out / "trajectory.csv").read_text())
    r = run(VALIDATE, "--map", "room", "--path", path, "--out", out, "--no-render", "--clearance", "0.01")
    assert r.returncode == 0, r.stdout + r.stderr
    assert path.exists() and path.read_text().startswith("t,x,y,z")


# -- files the user names ------------------------------------------------------------------------

DEEP = "[" * 100_000 + "]" * 100_000


@pytest.mark.slow
@pytest.mark.parametrize("text, needle", [
    (DEEP, "nested too deeply"), ('{"a": 1, "a": 2}', "appears twice"), ("[" + "9" * 400 + "]", "400 characters"),
    ("[" + "9" * 5000 + "]", "5000 characters"), ("[1e400]", "too large for a double"), ("[NaN]", "NaN"),
])
def test_suite_and_vehicle_json_are_strict(tmp_path, text, needle):
    f = tmp_path / "x.json"
    f.write_text(text)
    assert_bad_input(run_here(VALIDATE, "--suite", f, "--planner", f"{STRAIGHT}:over_the_top", "--out", tmp_path / "o"),
                     needle)
    assert_bad_input(run_here(RUN_SIM, "--map", "room", "--robot", "quadrotor", "--vehicle", f, "--no-render",
                             "--out", tmp_path / "o"), needle)


@pytest.mark.slow
@pytest.mark.parametrize("text, needle", [(DEEP, "nested too deeply"), ('{"path": [], "path": [[1, 5, 1.5]]}',
                                                                         "appears twice"),
                                          ("[[" + "9" * 5000 + ", 1, 1]]", "5000 characters")])
def test_path_json_is_strict(tmp_path, text, needle):
    f = tmp_path / "p.json"
    f.write_text(text)
    assert_bad_input(run_here(VALIDATE, "--map", "room", "--path", f, "--out", tmp_path / "o"), needle)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["fifo", "zero"])
def test_a_fifo_or_dev_zero_is_refused_at_once(tmp_path, kind):
    f = tmp_path / "f.json"
    if kind == "fifo":
        os.mkfifo(f)
    else:
        f = Path("/dev/zero")
    # processes of their own: a regression that blocks on the FIFO fails on its timeout, not hangs the suite
    for r in (run(VALIDATE, "--suite", f, "--planner", f"{STRAIGHT}:over_the_top", "--out", tmp_path / "o",
                  timeout=60, process=True),
              run_sim("--map", "room", "--robot", "quadrotor", "--vehicle", f, "--out", tmp_path / "o", timeout=60,
                      process=True),
              run(VALIDATE, "--map", "room", "--path", f, "--out", tmp_path / "o", timeout=60, process=True),
              run_sim("--map", f, "--start", 1, 1, 1, "--goal", 2, 2, 2, "--out", tmp_path / "o", timeout=60,
                      process=True)):
        assert_bad_input(r, "not a regular file")


def test_a_huge_text_path_is_refused_while_counted(tmp_path):
    f = tmp_path / "big.csv"
    row = "1.2345678901234567,5.0000000000000001,1.5000000000000002\n"
    f.write_text(row * (30 * 1024 ** 2 // len(row)))          # 30 MB, 540,000 points
    t0 = time.perf_counter()
    r = run(VALIDATE, "--map", "room", "--path", f, "--out", tmp_path / "o",
            prefix=("prlimit", f"--as={3 * 1024 ** 3}"))
    assert_bad_input(r, "more than the 100000 a path may have")
    assert time.perf_counter() - t0 < 15.0


@pytest.mark.slow
def test_a_bad_number_in_the_first_row_is_not_a_header(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("4,4,1x\n1,5,1.5\n9,7,1.5\n")
    assert_bad_input(run_here(VALIDATE, "--map", "room", "--path", f, "--out", tmp_path / "o"), "p.csv:1: '1x'")
    f.write_text("x,y,z\n1,5,1.5\n9,7,1.5\n")               # a real header still is one
    r = run(VALIDATE, "--map", "room", "--path", f, "--out", tmp_path / "o", "--no-render", "--no-execute")
    assert r.returncode == 1 and "INVALID" in r.stdout


@pytest.mark.slow
def test_a_vertex_at_1e300_is_outside_the_boundary_not_bad_input(tmp_path):
    f = tmp_path / "p.json"
    f.write_text("[[1, 5, 1.5], [1e300, 5, 1.5], [9, 7, 1.5]]")
    r = run(VALIDATE, "--map", "room", "--path", f, "--out", tmp_path / "o")
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["valid"] is False and report["outside_boundary"] == [1]
    assert any("outside the boundary" in why for why in report["reasons"])
    assert report["length"] > 1e300


# -- verdicts ----------------------------------------------------------------------------------------

@pytest.mark.slow
def test_a_quadrotor_judged_without_flying_keeps_its_clearance(tmp_path):
    out = tmp_path / "o"
    assert run_sim("--map", "room", "--no-render", "--out", out).returncode == 0     # a 0.01 m clearance path
    path = out / "report.json"
    r = run(VALIDATE, "--map", "room", "--path", path, "--robot", "quadrotor", "--no-execute", "--no-render",
            "--out", tmp_path / "v")
    report = json.loads((tmp_path / "v" / "report.json").read_text())
    assert report["params"]["clearance"] == pytest.approx(0.115) and r.returncode == 1 and not report["valid"]
    assert_bad_input(run_here(VALIDATE, "--map", "room", "--path", path, "--robot", "quadrotor", "--no-execute",
                         "--clearance", "0.001", "--out", tmp_path / "v"), "collision radius")
    heavy = tmp_path / "neg.json"
    heavy.write_text('{"mass_kg": -1}')
    assert_bad_input(run_here(VALIDATE, "--map", "room", "--path", path, "--robot", "quadrotor", "--no-execute",
                         "--vehicle", heavy, "--out", tmp_path / "v"), "mass_kg must be > 0")


@pytest.mark.slow
@pytest.mark.parametrize("flag", [["--vehicle", "x.json"], ["--gust", "1"], ["--wind", "1", "0", "0"],
                                  ["--control-rate", "300"], ["--wind-ramp", "2"]])
def test_flight_options_with_the_point_robot_are_refused(tmp_path, flag):
    assert_bad_input(run_here(RUN_SIM, "--map", "room", "--no-render", "--out", tmp_path / "o", *flag),
                     "is for --robot quadrotor")


@pytest.mark.slow
def test_a_flight_that_leaves_the_boundary_says_so_and_fails(tmp_path):
    """A path along the boundary's floor with no box at all: the hovering vehicle sags below it."""
    m = tmp_path / "flat.txt"
    m.write_text("boundary 0 0 0 6 6 3\n")
    r = run_sim("--map", m, "--start", 1, 1, 0, "--goal", 4, 1, 0, "--robot", "quadrotor", "--no-render",
                "--out", tmp_path / "o")
    f = json.loads((tmp_path / "o" / "report.json").read_text())["execution"]["flight"]
    assert r.returncode == 1 and "LEFT THE BOUNDARY" in r.stdout, r.stdout
    assert f["failure"] == "boundary" and f["boundary_exits"] > 0 and f["contacts"] == 0
    assert "touched a box" not in r.stdout and "no box anywhere near" in r.stdout and "inf mm" not in r.stdout


@pytest.mark.slow
def test_the_report_gives_the_control_rate_that_ran(tmp_path):
    r = run_sim("--map", "single_cube", "--robot", "quadrotor", "--control-rate", "300", "--no-render",
                "--out", tmp_path / "o")
    assert r.returncode == 0, r.stdout + r.stderr
    f = json.loads((tmp_path / "o" / "report.json").read_text())["execution"]["flight"]
    assert f["control_hz"] == pytest.approx(1000 / 3) and f["control_hz_asked"] == 300
    assert "333.3 Hz control (asked 300" in r.stdout


# -- the checker audit ---------------------------------------------------------------------------------

CHECKERS = ROOT / "tests" / "plugins" / "checkers.py"


def audit(name, *args, timeout=300):
    return run(CHECK, f"{CHECKERS}:{name}", *args, timeout=timeout)


@pytest.mark.slow
def test_none_and_a_raising_bool_are_no_truth_value(tmp_path):
    for name in ("returns_none_on_touch", "bool_raises"):
        r = audit(name, "--cases", "300", "--report", tmp_path / f"{name}.json")
        rep = json.loads((tmp_path / f"{name}.json").read_text())
        assert r.returncode == 0 and rep["errors"] > 0 and rep["false_free"] == 0, (name, r.stdout, r.stderr)
        assert rep["cases"] == rep["cases_made"]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["short", "missing", "string"])
def test_a_forged_checker_answer_is_one_line(monkeypatch, kind):
    monkeypatch.setenv("FORGE", kind)
    assert_bad_input(audit("forges_answers", "--cases", "100"), {"string": "type '<U1'"}.get(kind, "malformed"))


@pytest.mark.slow
def test_a_slow_checker_is_reported_on_the_cases_it_answered(tmp_path):
    r = audit("slow", "--time-limit", "3", "--report", tmp_path / "r.json")
    rep = json.loads((tmp_path / "r.json").read_text())
    assert r.returncode == 2 and "stopped after" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert 10 < rep["cases"] < rep["cases_made"] and "time limit" in rep["incomplete"]
    assert all(c["cases"] > 0 for c in rep["categories"].values())   # interleaved: every category asked
    assert "categor" in r.stdout and "stopped after" in r.stdout


def test_examples_say_where_the_segment_meets_the_box(tmp_path):
    r = audit("eps_parallel", "--report", tmp_path / "r.json")
    assert r.returncode == 1
    ex = [e for c in json.loads((tmp_path / "r.json").read_text())["categories"].values() for e in c["examples"]]
    assert ex and all("the segment" in e["where"] for e in ex)
    assert any("face" in e["where"] and "deep" in e["where"] for e in ex) and " face" in r.stdout


def test_a_segment_boxes_function_gets_a_hint_of_the_flag():
    r = audit("takes_all_blocks", "--cases", "100")
    assert "--signature segment-boxes" in r.stdout + r.stderr


# -- schedulers ------------------------------------------------------------------------------------------

SERVER = """
import socket, sys
s = socket.socket(); s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
s.bind(("127.0.0.1", 0)); s.listen(8); print(s.getsockname()[1], flush=True)
keep = []
while True:
    c, _ = s.accept(); keep.append(c)
    if sys.argv[1] == "garbage":
        c.sendall(b"\\xff" * 64 + b"garbage" * 100)
"""


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["silent", "garbage"])
def test_a_port_that_is_no_scheduler_is_one_line_soon(tmp_path, mode):
    """Garbage may make Dask's client raise at once or wait for bytes that never come: either is
    one line within the handshake's 5 s (plus starting Python)."""
    pytest.importorskip("distributed")
    server = subprocess.Popen([sys.executable, "-c", SERVER, mode], stdout=subprocess.PIPE, text=True)
    try:
        port = int(server.stdout.readline())
        t0 = time.perf_counter()
        r = run(VALIDATE, "--suite", "bundled", "--planner", f"{STRAIGHT}:over_the_top", "--scheduler",
                f"tcp://127.0.0.1:{port}", "--out", tmp_path / "o", timeout=120, process=True)
        assert_bad_input(r, f"--scheduler tcp://127.0.0.1:{port}")
        assert "gives no Dask answer" in r.stderr or "not a Dask scheduler" in r.stderr, r.stderr
        assert time.perf_counter() - t0 < 40.0
    finally:
        server.kill()


@pytest.mark.slow
def test_a_scheduler_with_no_workers_is_one_line(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, dashboard_address=None) as cluster:
        r = run(VALIDATE, "--suite", "bundled", "--planner", f"{STRAIGHT}:over_the_top", "--scheduler",
                cluster.scheduler_address, "--out", tmp_path / "o", timeout=180, process=True)
    assert_bad_input(r, "has no workers")


def test_suite_map_paths_are_absolute_for_workers_elsewhere(tmp_path):
    from sim.suite import load_suite

    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "box.txt").write_text("boundary 0 0 0 10 10 10\n")
    (tmp_path / "s.json").write_text(json.dumps([{"map": "maps/box.txt", "start": [1, 1, 1], "goal": [2, 2, 2]}]))
    cwd = os.getcwd()
    try:
        os.chdir(tmp_path)
        problem = load_suite("s.json")[0]
    finally:
        os.chdir(cwd)
    assert os.path.isabs(problem.map) and Path(problem.map).exists()


# -- what a newcomer trips on --------------------------------------------------------------------------


@pytest.mark.slow
def test_setup_waits_for_another_apt_and_says_so(tmp_path):
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "apt-get").write_text(f"""#!/bin/bash
n=$(cat {tmp_path}/count 2>/dev/null || echo 0); echo $((n+1)) > {tmp_path}/count
if [ "$n" -lt 2 ]; then echo "E: Could not get lock /var/lib/dpkg/lock-frontend. It is held by process 42 (apt)"; exit 100; fi
[[ " $* " == *" broken "* ]] && {{ echo "E: Unable to locate package broken"; exit 100; }}
echo "done $*"
""")
    (fake / "apt-get").chmod(0o755)
    script = f"set -euo pipefail; . {ROOT}/scripts/setup_apt.sh; apt_run \"$@\""
    environ = dict(os.environ, PATH=f"{fake}:{os.environ['PATH']}", APT_LOCK_POLL_S="1")
    r = subprocess.run(["bash", "-c", script, "x", "update"], capture_output=True, text=True, env=environ, timeout=60)
    assert r.returncode == 0 and "waiting for it to finish" in r.stderr and "Could not get lock" not in r.stderr
    r = subprocess.run(["bash", "-c", script, "x", "broken"], capture_output=True, text=True, env=environ, timeout=60)
    assert r.returncode != 0 and "Unable to locate package broken" in r.stderr and "failed" in r.stderr


def test_a_warm_run_does_not_say_it_compiles(tmp_path):
    r = run_sim("--map", "single_cube", "--no-render", "--out", tmp_path / "o", process=True)   # a fresh process
    assert r.returncode == 0 and "compil" not in r.stderr, r.stderr


def test_suite_verdicts_are_cut_between_words():
    from sim.suite import clip_words, suite_table

    text = "INVALID: segment 2 of 6 enters block 0 (map line 2) at (4.49, 4.49, 3.49), t = 0.19, 0.01 m deep " \
           "(its 0.01 m clearance zone only)"
    cut = clip_words(text, 110)
    assert len(cut) <= 110 and cut.endswith("…") and text.startswith(cut[:-1]) and text[len(cut) - 1] == " "
    row = {"problem": "p", "status": "invalid", "verdict": text, "length": None, "plan_time_s": 0.1}
    assert cut in suite_table([row])


def test_execute_anyway_without_pictures_leaves_no_frames_directory(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("1,5,1.5\n9,7,1.5\n")
    r = run(VALIDATE, "--map", "room", "--path", f, "--execute-anyway", "--no-render", "--out", tmp_path / "o")
    assert r.returncode == 1 and not (tmp_path / "o" / "frames").exists()


@pytest.mark.slow
def test_the_animation_says_how_fast_it_plays(tmp_path):
    r = run_sim("--map", "single_cube", "--out", tmp_path / "o", "--video", "gif")
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    a = report["animation"]
    assert a["frames"] == 40 and a["fps"] == 10 and a["speedup"] == pytest.approx(a["motion_s"] / 4.0)
    assert f"{a['speedup']:.2g}x real time" in r.stdout


def test_the_pictures_share_one_palette_and_the_viewer_axes_do_not_pile():
    from sim.views import palette, render, viewer

    axes = viewer._axes(np.array([0.0, 0.0, 0.0, 10.0, 10.0, 3.0]))
    assert axes["zaxis"]["tickvals"] == [1.5, 3.0] and "tickvals" not in axes["xaxis"]
    assert axes["xaxis"]["range"][0] < 0.0 and axes["zaxis"]["range"][1] > 3.0   # faces off the axis planes
    assert palette.CURVES["executed"] == palette.EXECUTED and render.palette is palette
    html_colour = palette.hex_colour(palette.EXECUTED)
    assert html_colour == "#f28c0d"
    source = Path(viewer.__file__).read_text()
    assert '"executed", hex_colour(palette.EXECUTED)' in source


def test_every_option_of_every_script_says_what_it_is():
    import re

    for script in sorted((ROOT / "scripts").glob("*.py")):
        r = run_here(script, "--help")
        assert r.returncode == 0 and r.stdout.startswith("usage:"), (script, r.stderr)
        lines = r.stdout.splitlines()
        for i, line in enumerate(lines):
            m = re.match(r"^  (-\S.*?)(\s{2,}(\S.*))?$", line)
            if not m or m.group(3):
                continue
            following = lines[i + 1] if i + 1 < len(lines) else ""
            assert re.match(r"^\s{6,}[^\s-]", following), f"{script.name}: {m.group(1)} has no help text"


def test_an_example_mesh_into_a_missing_directory_is_refused(tmp_path):
    target = tmp_path / "no" / "such" / "x.stl"
    assert_bad_input(run(ROOT / "scripts" / "make_example_mesh.py", target), "no such directory")
    assert not (tmp_path / "no").exists()
