"""The registry is the one truth about planners: a new one needs one file and one entry."""
import json

import numpy as np
import pytest

from planners import registry
from planners.problem import InvalidProblem
from toy_planner import Straight, StraightParams


@pytest.fixture
def toy():
    registry.register(registry.Entry("straight", Straight, StraightParams, summary="toy"))
    yield "straight"
    registry.PLANNERS.pop("straight")


def test_a_registered_toy_planner_runs_the_whole_pipeline(tmp_path, toy):
    import json

    from sim.options import RunOptions
    from sim.run import run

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
    assert registry.variants(["astar"]) == ["astar_raw", "astar_uniform"]
    assert registry.variants(["astar", "birrt"]) == ["astar_raw", "astar_uniform", "birrt_raw", "birrt_one",
                                                     "birrt_nolead"]
    assert registry.owners("weight") == ["astar"]
    raw = registry.make_planner("birrt_raw")
    assert raw.name == "birrt_raw" and raw.params.roadmap_radius_m == 0 and not raw.params.smoothing.enabled
    assert registry.owners("alternative-points") == registry.owners("edge-points") == ["astar"]
    assert registry.make_planner("astar", weight=2.0, edge_points=0).describe() == {
        "weight": 2.0, "resolution": 0.1, "alternative_points": 20_000, "edge_points": 0}


@pytest.mark.slow
def test_an_option_of_another_planner_is_named_and_ignored(tmp_path):
    from cli import run_sim

    r = run_sim("--map", "room", "--planner", "birrt", "--weight", "3", "--no-render", "--out", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    assert "warning: --weight is an option of astar; birrt ignores it" in r.stderr
    r = run_sim("--map", "room", "--seed", "4", "--no-render", "--out", tmp_path / "o2")
    assert r.returncode == 0 and "--seed only matters for randomised planners (birrt" in r.stderr
    assert "astar ignores it" in r.stderr


needs_ompl = pytest.mark.skipif(not __import__("planners.peers", fromlist=["available"]).available()["ompl"],
                                reason="OMPL (the optional peers extra) is not installed")


@pytest.mark.slow
@needs_ompl
def test_run_sim_plans_verifies_and_executes_an_ompl_path(tmp_path):
    import json

    from cli import run_sim

    r = run_sim("--map", "room", "--planner", "ompl-rrtconnect", "--seed", "2", "--no-render", "--out", tmp_path / "o",
                process=True)   # OMPL seeds its process-wide RNG once
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert rep["planner"] == "ompl_rrtconnect" and rep["params"]["seed"] == 2 and rep["stats"]["seed_honoured"]
    assert rep["verification"]["ray_hits"] == 0 and rep["execution"]["collisions"] == 0


@pytest.mark.slow
@needs_ompl
def test_ompl_seed_column_means_what_it_says_whatever_the_order(tmp_path):
    from sim import bench

    jobs = [j for j in bench.make_jobs(["room"], [], [1.0], [0.1], 3, ["ompl"], 30.0, 0.01, 0.1)
            if j.planner == "ompl_rrtconnect"]
    rows = []
    for order in (jobs, jobs[::-1]):
        sink = bench.CsvSink(tmp_path / f"r{len(rows)}.csv")
        rows.append({r["seed"]: r["length"] for r in bench.sweep(order, sink, executor=None)})
        sink.close()
    assert rows[0] == rows[1]
    assert len(set(rows[0].values())) > 1  # different seeds, different paths


def test_a_missing_peer_package_is_one_clear_error(monkeypatch):
    import planners.peers

    monkeypatch.setattr(planners.peers, "available", lambda: {"ompl": False, "skimage": False})
    with pytest.raises(InvalidProblem, match="needs the optional package ompl: pip install"):
        registry.make_planner("ompl-rrtconnect")


def test_stats_are_typed_and_serialise_flat():
    from planners.problem import Result, Stats, Status

    st = Stats.from_dict({"expansions": np.int64(3), "collision_checks": 7, "rerouted": np.bool_(True)})
    assert st.expansions == 3 and st.collision_checks == 7 and st.extra == {"rerouted": True}
    d = st.as_dict()
    assert d["expansions"] == 3 and type(d["expansions"]) is int and d["rerouted"] is True
    assert json.loads(json.dumps(d)) == d
    assert Result(Status.NO_PATH, stats={"nodes": 5}).stats.nodes == 5
