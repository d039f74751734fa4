"""scripts/bench_tail.py: bad input is one line and exit 2; the held-out worlds table is written."""
from __future__ import annotations

import pytest

from cli import ROOT, error_lines, run, run_here

BENCH_TAIL = ROOT / "scripts" / "bench_tail.py"


@pytest.mark.slow
def test_bad_arguments_are_one_line_and_exit_2(tmp_path):
    for args in (["--seeds", "0"], ["--worlds", "-1"], ["--door-min", "1", "--door-max", "0.5"],
                 ["--planners", "nope"], ["--maps", "nowhere"], ["--worlds", "1", "--out", tmp_path]):
        r = run_here(BENCH_TAIL, *args)
        assert r.returncode == 2, (args, r.stderr)
        lines = error_lines(r)
        assert len(lines) == 1 and lines[0].startswith("bench_tail: error:"), (args, r.stderr)


def test_worlds_table(tmp_path):
    out = tmp_path / "worlds.md"
    r = run(BENCH_TAIL, "--worlds", "1", "--seeds", "2", "--planners", "birrt,birrt_one", "--out", out, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = [line for line in out.read_text().splitlines() if line.startswith("| birrt")]
    assert [row.split("|")[1].strip() for row in rows] == ["birrt", "birrt_one"]
    assert all(row.split("|")[5].strip().endswith("/2") for row in rows)   # runs > 1.10 out of 2
