import csv
import os
import re
import subprocess
import sys

import pytest

from sim import bench

from cli import ROOT, run_here


@pytest.mark.slow
def test_benchmark_cli_writes_csv_summary_and_figures(tmp_path):
    out = tmp_path / "b"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark.py"), "--maps", "single_cube,room",
                        "--planners", "astar,birrt", "--weights", "1,2", "--runs", "2", "--peers", "none",
                        "--execution-seeds", "2", "--out", str(out)], capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, MESA_SHADER_CACHE_DISABLE="true"))
    assert r.returncode == 0, r.stderr
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[:12] == ["map", "planner", "weight", "resolution", "seed", "status", "length",
                                  "plan_time_s", "expansions", "nodes", "collision_checks", "verified"]
    assert len(rows) == 2 * 2 * (2 + 1)
    assert all(row["status"] == "solved" and row["verified"] == "True" for row in rows)
    summary = (out / "summary.md").read_text()
    assert "| room | astar | 1.0 | 0.1 | 2 | 100% |" in summary
    for name in ("weights.png", "planners.png", "paths_room.png", "paths_single_cube.png"):
        assert (out / name).stat().st_size > 10_000
    assert "p90" in summary and "worst" in summary
    execution = (out / "execution.md").read_text()
    assert "| room | astar | 0 |" in execution and "| room | birrt | 1 |" in execution and "| NO |" not in execution
    totals = re.findall(r"\| \*\*all\*\* \(worst (\w+): [\d.]+\) \| (\w+) \| (\d) \|", execution)
    assert [t[1:] for t in totals] == [("astar", "0"), ("birrt", "0"), ("birrt", "1")]


@pytest.mark.slow
def test_benchmark_bad_input_exit_2(tmp_path):
    for args in (["--planners", "dijkstra"], ["--weights", "0.5"], ["--maps", "nope"], ["--runs", "0"]):
        r = run_here(ROOT / "scripts" / "benchmark.py", *args, "--out", tmp_path)   # refused before any pool
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def _key(rows, digits=9):
    return sorted((r["map"], r["planner"], float(r["weight"] or 0), int(r["seed"]), r["status"],
                   round(float(r["length"]), digits)) for r in rows)


@pytest.mark.slow
def test_dask_cluster_rows_match_local_run(tmp_path):
    distributed = pytest.importorskip("distributed")
    jobs = bench.make_jobs(["room"], ["astar", "birrt"], [1.0], [0.1], 2, [], 60.0, 0.01, 1.0)
    from concurrent.futures import ProcessPoolExecutor

    from planners.warmup import warm_up
    with ProcessPoolExecutor(1, initializer=warm_up) as ex:
        local = bench.sweep(jobs, bench.CsvSink(tmp_path / "local.csv"), ex)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote = bench.sweep(jobs, bench.CsvSink(tmp_path / "dask.csv"), client.get_executor())
    assert len(local) == len(remote) == 4
    assert _key(local) == _key(remote)
    from_csv = _key(bench.read_rows(tmp_path / "dask.csv"))
    for a, b in zip(from_csv, _key(remote)):
        assert a[:5] == b[:5] and a[5] == pytest.approx(b[5], rel=1e-5)  # the CSV keeps 6 digits


@pytest.mark.slow
def test_interrupted_sweep_keeps_whole_rows(tmp_path):
    import signal
    import time
    out = tmp_path / "b"
    proc = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "benchmark.py"), "--maps", "room,single_cube",
                             "--planners", "astar,birrt", "--weights", "1,2,5", "--runs", "20", "--peers", "none",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    csv_path = out / "results.csv"
    deadline = time.time() + 120
    while time.time() < deadline:
        time.sleep(0.3)
        if csv_path.exists() and len(csv_path.read_text().splitlines()) >= 4:
            break
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr
    with open(csv_path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) >= 3
    assert all(len(r) == len(bench.COLUMNS) and r["status"] and r["verified"] in ("True", "False") for r in rows)


@pytest.mark.slow
def test_an_interrupt_after_the_sweep_keeps_every_row_and_says_so(tmp_path):
    """Ctrl-C while the execution table is made: exit 130, one line, every row kept, no traceback."""
    import signal
    import time
    out, err = tmp_path / "b", tmp_path / "stderr"
    with open(err, "w") as fh:
        proc = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "benchmark.py"), "--maps", "single_cube",
                                 "--planners", "astar", "--runs", "2", "--peers", "none", "--out", str(out)],
                                stdout=subprocess.DEVNULL, stderr=fh, text=True)
        deadline = time.time() + 120
        while time.time() < deadline and "execution table" not in err.read_text() and proc.poll() is None:
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=120)
    text = err.read_text()
    assert proc.returncode == 130, text
    rows = bench.read_rows(out / "results.csv")
    assert len(rows) == 6 and all(r["status"] == "solved" for r in rows)   # 2 runs at each default weight
    assert "interrupted after the sweep; all 6 runs are in" in text and "Traceback" not in text


def test_results_page_keeps_the_hand_written_notes(tmp_path):
    from sim.bench.summary import HAND_WRITTEN, results_page

    page = tmp_path / "RESULTS.md"
    results_page(page, "cmd one", "| a |\n|---|\n| 1 |", [], 1, 1.0)
    page.write_text(page.read_text() + "\n" + HAND_WRITTEN + "\n## Notes\nstep 2 m was fastest\n")
    results_page(page, "cmd two", "| b |\n|---|\n| 2 |", [], 1, 1.0)
    text = page.read_text()
    assert "cmd two" in text and "cmd one" not in text and "| 2 |" in text
    assert text.count(HAND_WRITTEN) == 1 and text.endswith("step 2 m was fastest\n")
