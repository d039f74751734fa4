"""The registry is the one truth about planners: a new one needs one file and one entry."""
import numpy as np
import pytest

from planners import registry
from planners.problem import InvalidProblem
from toy_planner import Straight, StraightParams


@pytest.fixture
def toy():
    registry.register(registry.Entry("straight", Straight, StraightParams, options={}, summary="toy"))
    yield "straight"
    registry.PLANNERS.pop("straight")


def test_a_registered_toy_planner_runs_the_whole_pipeline(tmp_path, toy):
    import json

    from sim.run import RunOptions, run

    world = tmp_path / "wall.txt"
    world.write_text("boundary 0 0 0 10 10 10\nblock 4 4 0 6 6 3\n")
    report, status = run(RunOptions(map=str(world), start=(1, 5, 1), goal=(9, 5, 1), planner=toy,
                                    out=str(tmp_path / "o"), render=False, extra={"detour_m": 4.0}))
    assert status == 0 and report["planner"] == "straight" and report["params"]["detour"] == 4.0
    assert len(report["path"]) == 3
    saved = json.loads((tmp_path / "o" / "report.json").read_text())
    assert saved["status"] == "solved" and saved["verification"]["ray_hits"] == 0
    assert saved["execution"]["collisions"] == 0


def test_a_registered_toy_planner_is_benchmarked_and_drawn(tmp_path, toy):
    from sim import bench

    jobs = bench.make_jobs(["single_cube", "room"], ["astar", toy], [1.0], [0.1], 1, [], 30.0, 0.01, 1.0)
    assert {j.planner for j in jobs} == {"astar", "straight"}
    rows = [bench.run_job(j) for j in jobs]
    toy_rows = [r for r in rows if r["planner"] == "straight"]
    assert len(toy_rows) == 2 and all(r["status"] in ("solved", "no_path") for r in toy_rows)
    summary = bench.summarize(rows)
    assert any(s["planner"] == "straight" for s in summary)
    figs = bench.figures(rows, tmp_path)
    assert (tmp_path / "planners.png") in figs


def test_make_planner_refuses_unknown_options():
    with pytest.raises(InvalidProblem, match="birrt has no option weight"):
        registry.make_planner("birrt", weight=3.0)
    with pytest.raises(registry.UnknownPlanner, match="unknown planner"):
        registry.make_planner("dijkstra")


def test_variants_and_owners():
    assert registry.variants(["astar"]) == ["astar_raw"]
    assert registry.variants(["astar", "birrt"]) == ["astar_raw", "birrt_raw"]
    assert registry.owners("weight") == ["astar"]
    raw = registry.make_planner("birrt_raw")
    assert raw.name == "birrt_raw" and raw.params.roadmap_radius_m == 0 and not raw.params.smoothing.enabled
    assert registry.make_planner("astar", weight=2.0).describe() == {"weight": 2.0, "resolution": 0.1}


def test_an_option_of_another_planner_is_named_and_ignored(tmp_path):
    from cli import run_sim

    r = run_sim("--map", "room", "--planner", "birrt", "--weight", "3", "--no-render", "--out", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    assert "warning: --weight is an option of astar; birrt ignores it" in r.stderr
    r = run_sim("--map", "room", "--seed", "4", "--no-render", "--out", tmp_path / "o2")
    assert r.returncode == 0 and "--seed only matters for randomised planners (birrt)" in r.stderr
