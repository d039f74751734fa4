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
from cli import ROOT, assert_bad_input, env, run, run_sim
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
                    hostile("Everything"), "--memory-limit", "1.5G", "--no-render", "--out", out, timeout=300)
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


@pytest.mark.parametrize("name", ["DoubleForks"])
def test_a_setsid_grandchild_is_ended_and_cannot_rewrite_the_report(tmp_path, containment, name):
    out, mark = tmp_path / "out", tmp_path / "mark"
    mark.mkdir()
    os.environ.update(HOSTILE_OUT=str(out), HOSTILE_MARK=str(mark))
    try:
        r = run_sim("--map", "single_cube", "--planner", hostile(name), "--no-render", "--out", out)
    finally:
        os.environ.pop("HOSTILE_OUT")
        os.environ.pop("HOSTILE_MARK")
    assert r.returncode == 1
    assert "still ran when it was done: ended" in json.loads((out / "report.json").read_text())["message"]
    time.sleep(1.5)
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "invalid" and not any(m.name.startswith("rewrote") for m in mark.iterdir())
    assert survivors(mark) == []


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


def test_a_clock_turned_back_cannot_make_a_negative_plan_time():
    result, wall = solve(hostile("TurnsClockBack"))
    assert result.status is Status.SOLVED and 0.0 <= result.plan_time_s <= wall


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


def test_a_suite_of_forged_answers_still_gives_its_table(tmp_path, monkeypatch):
    monkeypatch.setenv("HOSTILE_ANSWER", "banana")
    suite = tmp_path / "suite.json"
    suite.write_text(json.dumps([{"map": "single_cube"}, {"map": "room"}]))
    r = run(VALIDATE, "--suite", suite, "--planner", hostile("WritesItsOwnAnswer"), "--out", tmp_path / "o")
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    table = (tmp_path / "o" / "suite.md").read_text()
    assert table.count("| error |") == 2 and "status 'banana'" in table
