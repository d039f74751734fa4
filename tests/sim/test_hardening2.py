"""Hardening, round two: outputs never replace inputs; start == goal; collinear vertices are not corners."""
import shutil

from cli import ROOT, assert_bad_input, run, run_sim

VALIDATE = ROOT / "scripts" / "validate.py"


def test_run_sim_report_never_replaces_the_map_or_another_output(tmp_path):
    m = tmp_path / "mymap.txt"
    shutil.copy(ROOT / "maps" / "data" / "room.txt", m)
    before = m.read_bytes()
    r = run_sim("--map", m, "--start", "1", "5", "1.5", "--goal", "9", "7", "1.5", "--report", m, "--no-render")
    assert_bad_input(r, "would replace the map file")
    assert m.read_bytes() == before
    out = tmp_path / "out"
    assert_bad_input(run_sim("--map", "room", "--out", out, "--report", out / "trajectory.csv", "--no-render"),
                     "would replace the report")
    assert_bad_input(run_sim("--map", "room", "--out", out, "--report", out / "viewer.html"), "would replace the report")
    assert not out.exists() or not any(out.iterdir())


def test_validate_report_never_replaces_the_map_the_path_or_another_output(tmp_path):
    m = tmp_path / "mymap.txt"
    shutil.copy(ROOT / "maps" / "data" / "room.txt", m)
    p = tmp_path / "p.txt"
    p.write_text("1 5 1.5\n9 7 1.5\n")
    for report, needle in ((m, "the map file"), (p, "the path file"), (tmp_path / "o" / "trajectory.csv", "the report")):
        r = run(VALIDATE, "--map", m, "--path", p, "--out", tmp_path / "o", "--report", report)
        assert_bad_input(r, needle)
    assert p.read_text() == "1 5 1.5\n9 7 1.5\n"


def test_start_equal_to_goal_succeeds_in_both_modes(tmp_path):
    for mode in ("blend", "stop"):
        r = run_sim("--map", "room", "--start", "1", "5", "1.5", "--goal", "1", "5", "1.5", "--execution", mode,
                    "--out", tmp_path / mode, "--video", "gif")
        assert r.returncode == 0, r.stderr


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
