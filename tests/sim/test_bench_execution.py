"""The execution table: blend against stop and the toppra reference on the same geometry."""
import importlib.util

from sim.bench.execution import execution_rows, execution_table


def test_execution_rows_and_table_on_the_single_cube():
    rows = execution_rows(["single_cube"], ["astar", "birrt"], seeds=(0, 1))
    assert [(r["planner"], r["seed"]) for r in rows] == [("astar", 0), ("birrt", 0), ("birrt", 1)]
    for r in rows:
        assert r["free"] and r["blended"] == r["corners"] == 1
        assert r["lower_bound_s"] < r["blend_s"] < r["stop_s"]
        if importlib.util.find_spec("toppra") is None:
            assert r["toppra_s"] is None
        else:   # v and a only on the same geometry: never slower than our jerk-limited timing, and
            # near the v/a bound over the length (its acceleration polytope is a little loose)
            assert 0.95 * r["lower_bound_s"] <= r["toppra_s"] <= r["blend_s"] * 1.01
    table = execution_table(rows)
    assert table.count("**all**") == 3 and "toppra" in table
