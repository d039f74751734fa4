"""scripts/bench_astar.py: the interleaved A* comparison and its before/after child."""
from __future__ import annotations

import pytest

from cli import ROOT, run

BENCH_ASTAR = ROOT / "scripts" / "bench_astar.py"


def test_rows_ratios_and_levels():
    from sim.bench import levels

    rows = levels.compare(["room", "single_cube"], rounds=2, planners=("astar", "astar_uniform"))
    assert [(r["map"], r["planner"]) for r in rows] == [("room", "astar"), ("room", "astar_uniform"),
                                                       ("single_cube", "astar"), ("single_cube", "astar_uniform")]
    for r in rows:
        assert r["status"] == "solved" and r["plan_s"] > 0 and r["length_m"] > 0
    ours = rows[0]
    assert ours["levels_m"] == pytest.approx([0.4]) and ours["expanded"][0] > 0
    assert ours["x_astar_uniform"] == pytest.approx(rows[0]["plan_s"] / rows[1]["plan_s"])
    assert rows[1]["levels_m"] == pytest.approx([0.1]) and "x_astar_uniform" not in rows[1]
    table = levels.markdown(rows)
    assert "| room | astar |" in table and "0.4: " in table and "time / astar_uniform" in table


@pytest.mark.slow
def test_a_baseline_checkout_plans_in_a_child_beside_ours(tmp_path):
    """This checkout as its own baseline: the child's A* gives the same lengths as ours."""
    out = tmp_path / "astar.md"
    r = run(BENCH_ASTAR, "--maps", "room", "--rounds", "1", "--baseline", ROOT, "--out", out, timeout=300)
    assert r.returncode == 0, r.stderr
    lines = {line.split("|")[2].strip(): line.split("|") for line in out.read_text().splitlines()
             if line.startswith("| room")}
    assert set(lines) >= {"astar", "astar_uniform", "baseline"}
    assert lines["baseline"][4].strip() == lines["astar"][4].strip()   # the same length
    assert "time / baseline" in out.read_text()
