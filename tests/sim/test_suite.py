"""validate.py --suite: a course-style planner graded on the bundled maps, locally and on a Dask
scheduler started here, and on a suite file of one's own."""
import json

import pytest

from cli import ROOT, run, run_here

VALIDATE = ROOT / "scripts" / "validate.py"
PLANNER = f"{ROOT / 'tests' / 'plugins' / 'course_astar.py'}:Coarse"


def _rows(out):
    rows = {}
    for line in (out / "suite.md").read_text().splitlines()[4:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells
    return rows


def _expected(out):
    """Each problem's status from its own report, against the table."""
    return {d.name: json.loads((d / "report.json").read_text())["status"] for d in out.iterdir() if d.is_dir()}


@pytest.mark.slow
def test_bundled_suite_locally_and_on_dask(tmp_path):
    local = tmp_path / "local"
    r = run(VALIDATE, "--suite", "bundled", "--planner", PLANNER, "--out", local, timeout=600)
    assert r.returncode == 1, r.stderr      # this planner's sampled edges cut corners on some maps
    rows = _rows(local)
    assert list(rows) == ["single_cube", "maze", "flappy_bird", "monza", "window", "tower", "room"]
    statuses = _expected(local)
    assert {k: v[1] for k, v in rows.items()} == statuses
    assert "solved" in statuses.values() and "invalid" in statuses.values()
    for name, cells in rows.items():
        if cells[1] == "solved":
            assert cells[2] == "valid, executed without collision" and float(cells[6]) > 0
            assert float(cells[4]) >= 1.0      # no valid path is shorter than the best known
        if cells[1] == "invalid":
            assert cells[2].startswith("INVALID: segment")
    assert f"{sum(s == 'solved' for s in statuses.values())} of 7 problems valid" in r.stdout

    # on the scheduler: one solved and one invalid problem of the same suite, as a suite file of
    # the bundled names (what is compared is the rows, not the seven maps again)
    distributed = pytest.importorskip("distributed")
    picked = [next(k for k, v in statuses.items() if v == status) for status in ("solved", "invalid")]
    suite = tmp_path / "two.json"
    suite.write_text(json.dumps({"problems": [{"map": k, "name": k} for k in picked]}))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = tmp_path / "dask"
        r2 = run(VALIDATE, "--suite", suite, "--planner", PLANNER, "--out", remote,
                 "--scheduler", cluster.scheduler_address, timeout=600, process=True)
    assert r2.returncode == 1, r2.stderr
    a, b = _rows(local), _rows(remote)
    assert list(b) == picked
    assert {k: (a[k][1], a[k][2], a[k][3]) for k in picked} == {k: (v[1], v[2], v[3]) for k, v in b.items()}


@pytest.mark.slow
def test_a_suite_file_of_ones_own(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "box.txt").write_text("boundary 0 0 0 10 10 10\nblock 4 4 0 6 6 6\n")
    suite = tmp_path / "suite.json"
    suite.write_text(json.dumps({"problems": [
        {"map": "maps/box.txt", "start": [1, 1, 1], "goal": [9, 9, 1], "name": "over the box"},
        {"map": "room", "name": "room"},
    ]}))
    out = tmp_path / "out"
    r = run(VALIDATE, "--suite", suite, "--planner", f"{ROOT / 'tests' / 'plugins' / 'straight.py'}:over_the_top",
            "--out", out, "--clearance", "0")
    rows = _rows(out)
    assert list(rows) == ["over_the_box", "room"]
    assert rows["over_the_box"][1] == "solved" and rows["over_the_box"][4] == "–"   # no best known for it
    assert rows["room"][1] == "invalid"
    assert r.returncode == 1
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([{"map": "maps/box.txt"}]))
    r = run(VALIDATE, "--suite", bad, "--planner", f"{ROOT / 'tests' / 'plugins' / 'straight.py'}:over_the_top")
    assert r.returncode == 2 and "give both start and goal" in r.stderr


def test_a_suite_with_shorten_gives_each_valid_problem_its_taut_length(tmp_path):
    """Over the top of a post standing on the floor is the same corridor as round its side:
    shortened, the path goes round the side, and the table says how long it became."""
    (tmp_path / "box.txt").write_text("boundary 0 0 0 10 10 10\nblock 4 4 0 6 6 6\n")
    suite = tmp_path / "suite.json"
    suite.write_text(json.dumps([{"map": "box.txt", "start": [1, 1, 1], "goal": [9, 8, 1], "name": "post"},
                                 {"map": "room", "name": "room"}]))
    out = tmp_path / "out"
    r = run_here(VALIDATE, "--suite", suite, "--planner", f"{ROOT / 'tests' / 'plugins' / 'straight.py'}:over_the_top",
                 "--out", out, "--clearance", "0", "--shorten", "taut.csv")
    assert r.returncode == 1   # the room's straight line is invalid
    rows = _rows(out)
    report = json.loads((out / "post" / "report.json").read_text())
    short = [[float(v) for v in line.split(",")] for line in (out / "post" / "taut.csv").read_text().splitlines()[1:]]
    taut = sum(((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 + (b[2] - a[2]) ** 2) ** 0.5 for a, b in zip(short, short[1:]))
    assert float(rows["post"][7]) == pytest.approx(taut, abs=5e-4) and taut < report["length"] / 2
    assert rows["room"][7] == "–" and not (out / "room" / "taut.csv").exists()
    bad = run_here(VALIDATE, "--suite", suite, "--planner", f"{ROOT / 'tests' / 'plugins' / 'straight.py'}:over_the_top",
                   "--out", out, "--shorten", "../taut.csv")
    assert bad.returncode == 2 and "a file name for each problem's folder" in bad.stderr
