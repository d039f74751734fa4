"""Every script answers bad command-line input with one line on stderr and exit 2, within a few
seconds, and never a traceback."""
import time

import pytest

from cli import ROOT, assert_bad_input, run

S = ROOT / "scripts"
PLUGIN = f"{ROOT / 'tests' / 'plugins' / 'straight.py'}:StraightLine"

CASES = [
    ("run_sim.py", ["--map", "room", "--v-max", "nan"], "not a finite number"),
    ("run_sim.py", ["--map", "room", "--memory-limit", "-3"], "not a positive byte count"),
    ("run_sim.py", ["--map", "room", "--memory-limit", "1G"], "--memory-limit is for a planner given as FILE.py:NAME"),
    ("run_sim.py", ["--map", "room", "--planner", PLUGIN, "--memory-limit", "1M"], "--memory-limit must be"),
    ("run_sim.py", ["--map", "room", "--goal-tolerance", "-1"], "--goal-tolerance must be"),
    ("run_sim.py", ["--map", "room", "--planner", "x.py:"], "expected FILE.py:NAME"),
    ("run_sim.py", ["--map", "room", "--planner", "no such:thing"], "neither a .py file nor a dotted module"),
    ("benchmark.py", ["--jobs", "1000"], "--jobs"),
    ("benchmark.py", ["--jobs", "0"], "--jobs"),
    ("benchmark.py", ["--bitstar-time", "inf"], "not a finite number"),
    ("benchmark.py", ["--scheduler", "tcp://127.0.0.1:1"], "cannot connect"),
    ("benchmark.py", ["--scheduler", "nowhere"], "expected tcp://HOST:PORT"),
    ("benchmark.py", ["--runs", "-1"], "--runs"),
    ("benchmark.py", ["--planners", "astar,nope.py:X"], "nope.py: no such file"),
    ("bench_execution.py", ["--robot", "blimp"], "--robot"),
    ("bench_execution.py", ["--sweep-v-max", "2,x"], "expected numbers"),
    ("bench_execution.py", ["--sweep-v-max", "2,-1"], "must be > 0"),
    ("bench_execution.py", ["--sweep-a-max", "2,1e7"], "outside the supported range"),
    ("bench_execution.py", ["--sweep-j-max", "nan"], "expected numbers"),
    ("bench_execution.py", ["--sweep-v-max", "2", "--sweep-a-max", "2"], "not allowed with"),
    ("bench_flight.py", ["--maps", "nowhere"], "unknown map 'nowhere'"),
    ("bench_flight.py", ["--planners", "dijkstra"], "is not one of our planners"),
    ("bench_flight.py", ["--seeds", "0"], "--seeds"),
    ("bench_flight.py", ["--modes", "hover"], "is not blend or stop"),
    ("bench_flight.py", ["--out", "/proc/x"], "bench_flight: error"),
    ("validate.py", ["--suite", "bundled", "--planner", PLUGIN, "--robot", "quadrotor"], "are for --path"),
    ("bench_execution.py", ["--maps", "nowhere"], "unknown map 'nowhere'"),
    ("bench_execution.py", ["--maps", ","], "names nothing"),
    ("bench_execution.py", ["--planners", "dijkstra"], "is not one of our planners"),
    ("bench_execution.py", ["--seeds", "0"], "--seeds"),
    ("measure_memory.py", ["--map", "nowhere"], "invalid choice"),
    ("measure_memory.py", ["--planner", "birrt", "--weight", "2"], "birrt takes no --weight"),
    ("measure_memory.py", ["--planner", "dijkstra"], "unknown planner"),
    ("measure_memory.py", ["--resolution", "-1"], "is not > 0"),
    ("measure_memory.py", ["--weight", "0.5"], "weight"),
    ("plot_blend.py", ["--seed", "-1", "--out", "x.png"], "--seed"),
    ("plot_blend.py", ["--map", "nowhere", "--out", "x.png"], "invalid choice"),
    ("viewer_screenshot.py", ["{notviewer}", "x.png"], "not a viewer.html"),
    ("viewer_screenshot.py", ["{notviewer}", "x.png", "--at", "nan"], "not a finite number"),
    ("viewer_screenshot.py", ["{notviewer}", "x.png", "--at", "2"], "--at must be from 0 to 1"),
    ("make_example_mesh.py", ["/proc/x.stl"], "cannot write in /proc"),
    ("bench_scale.py", ["--results-md", "/proc/nope.md"], "cannot write in /proc"),
    ("bench_scale.py", ["--out", "d", "--results-md", "d/scale.md"], "scale.md would replace the results page"),
    ("benchmark.py", ["--out", "d", "--results-md", "d/summary.md", "--maps", "room"], "summary.md would replace the results page"),
    ("bench_tail.py", ["--seeds", "0"], "--seeds"),
    ("bench_tail.py", ["--door-min", "nan"], "not a finite number"),
    ("bench_astar.py", ["--maps", "room,nowhere"], "unknown map 'nowhere'"),
    ("bench_astar.py", ["--rounds", "0"], "--rounds"),
    ("bench_astar.py", ["--baseline", "{notviewer}"], "not a checkout of this project"),
    ("bench_astar.py", ["--out", "/proc/x.md"], "bench_astar: error"),
    ("bench_nn.py", ["--map", "nowhere"], "nowhere"),
    ("bench_nn.py", ["--steps", "-5"], "--steps"),
    ("bench_validate.py", ["--maps", "nowhere"], "is not a bundled map"),
    ("bench_validate.py", ["--seeds", "0"], "--seeds must be"),
    ("import_mesh.py", ["m.stl", "--pitch", "x", "--out", "m.txt"], "not a number"),
    ("validate.py", ["--map", "room", "--path", "{notviewer}", "--v-max", "inf"], "not a finite number"),
    ("check_checker.py", ["{plugin}", "--memory-limit", "12"], "--memory-limit must be"),
    ("check_checker.py", ["{checker}", "--report", "{checkerfile}"], "the checker's own file"),
]


@pytest.mark.parametrize("script, args, needle", CASES, ids=[f"{c[0]}:{' '.join(c[1])[:40]}" for c in CASES])
def test_bad_input_is_one_line_and_exit_2(tmp_path, script, args, needle):
    (tmp_path / "page.html").write_text("<html><body>hello</body></html>")
    import shutil

    shutil.copy(ROOT / "tests" / "plugins" / "checkers.py", tmp_path / "mine.py")
    names = {"notviewer": tmp_path / "page.html", "plugin": PLUGIN, "checker": f"{tmp_path / 'mine.py'}:correct",
             "checkerfile": tmp_path / "mine.py"}
    t0 = time.perf_counter()
    r = run(S / script, *[a.format(**names) for a in args], cwd=tmp_path, timeout=60)
    assert_bad_input(r, needle)
    assert time.perf_counter() - t0 < 30


def test_bench_scale_children_ignore_a_maps_folder_in_the_working_directory(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "__init__.py").write_text("raise ImportError('the wrong maps package')\n")
    from sim.bench import scale
    import os
    old = os.getcwd()
    try:
        os.chdir(tmp_path)
        rows = scale.run_all([("forest", 100)])
    finally:
        os.chdir(old)
    assert rows and rows[0]["boxes"] == 100
