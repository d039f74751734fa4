"""scripts/bench_heldout.py writes its table: every kind and planner, lengths over the reference."""
import pytest

from cli import ROOT, run_here


@pytest.mark.slow
def test_the_held_out_table_has_every_kind_and_our_planners_at_the_reference(tmp_path):
    r = run_here(ROOT / "scripts" / "bench_heldout.py", "--seeds", "1", "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    rows = [line.strip("|").split("|") for line in (tmp_path / "heldout.md").read_text().splitlines()[2:]]
    cells = {(c[0].strip(), c[1].strip()): c for c in rows}
    for kind in ("thin_walls", "slit_walls", "bug_trap", "pillars", "shelves"):
        for planner in ("astar", "birrt"):
            c = cells[(kind, planner)]
            assert float(c[3]) <= 1.005 and c[8].strip().split("/")[0] == c[8].strip().split("/")[1]
        assert (kind, "astar_uniform") in cells
