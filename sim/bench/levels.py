"""A* coarse to fine against the single-resolution search and a compiled peer, in one sitting.

Every round plans each bundled map once with each planner, the planners interleaved so that the
machine's load falls on all alike; medians over the rounds. ``baseline``: another checkout of
this project (e.g. ``git worktree add /tmp/old REV``) whose default A* plans the same problems
in a child process, interleaved with ours, so "before" and "after" are measured together.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

import maps
from planners.problem import Problem
from planners.registry import make_planner
from planners.warmup import warm_up
from sim.bench.tables import markdown_table

PLANNERS = ("astar", "astar_uniform", "skimage_mcp")

# the child that plans with the baseline checkout's own code: one map name per line in, one
# JSON line out ({"time": plan_time_s, "length": m, "status": ...})
_CHILD = """
import json, sys
import maps
from planners.problem import Problem
from planners.registry import make_planner
from planners.warmup import warm_up
warm_up()
problems = {}
print("ready", flush=True)
for line in sys.stdin:
    name = line.strip()
    if name not in problems:
        s, g = maps.scenario(name)
        problems[name] = Problem(maps.load_map(name), s, g)
        problems[name].build_index()
    r = make_planner("astar").solve(problems[name])
    print(json.dumps({"time": r.plan_time_s, "length": r.length, "status": r.status.value}), flush=True)
"""


class Baseline:
    """A child process planning with another checkout's default A*."""

    def __init__(self, root: Path):
        self.proc = subprocess.Popen([sys.executable, "-c", _CHILD], cwd=str(root), stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env={"PYTHONPATH": str(root), "PATH": ""})
        if self.proc.stdout.readline().strip() != "ready":
            raise RuntimeError(f"the baseline in {root} did not start")

    def plan(self, name: str) -> dict:
        self.proc.stdin.write(name + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


def compare(names: list[str], rounds: int = 5, planners=PLANNERS, baseline: Path | None = None,
            progress=None) -> list[dict]:
    """One row per map and planner: median plan time (s), length (m), the lattices searched and
    cells expanded per lattice (ours), and the time ratios to the single-resolution search and
    to the peer (and to the baseline's A*, if given), all from the same rounds."""
    warm_up()
    problems = {}
    for name in names:
        s, g = maps.scenario(name)
        problems[name] = Problem(maps.load_map(name), s, g)
        problems[name].build_index()
    base = Baseline(baseline) if baseline is not None else None
    columns = tuple(planners) + (("baseline",) if base is not None else ())
    runs = {(n, p): [] for n in names for p in columns}
    try:
        for rnd in range(rounds):
            if progress:
                progress(f"round {rnd + 1} of {rounds}")
            for name in names:
                for planner in planners:
                    r = make_planner(planner).solve(problems[name])
                    runs[name, planner].append((r.plan_time_s, r.length, r.status.value, r.stats.extra))
                if base is not None:
                    b = base.plan(name)
                    runs[name, "baseline"].append((b["time"], b["length"], b["status"], {}))
    finally:
        if base is not None:
            base.close()
    rows = []
    for name in names:
        med = {p: float(np.median([t for t, *_ in runs[name, p]])) for p in columns}
        for p in columns:
            t, length, status, extra = runs[name, p][-1]
            row = {"map": name, "planner": p, "status": status, "plan_s": med[p], "length_m": length,
                   "levels_m": extra.get("level_spacings_m", []), "expanded": extra.get("level_expansions", [])}
            for ref in ("astar_uniform", "skimage_mcp", "baseline"):
                if ref in med and ref != p:
                    row[f"x_{ref}"] = med[p] / med[ref]
                    row[f"len_{ref}"] = length / runs[name, ref][-1][1]
            rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    """The comparison as a Markdown table."""
    refs = [r for r in ("baseline", "astar_uniform", "skimage_mcp") if any(f"x_{r}" in row for row in rows)]
    head = ["map", "planner", "plan ms (median)", "length m", "lattices m: cells expanded"]
    for ref in refs:
        head += [f"time / {ref}", f"length / {ref}"]
    body = []
    for r in rows:
        levels = ", ".join(f"{s:g}: {n:,}" for s, n in zip(r["levels_m"], r["expanded"])) or "–"
        line = [r["map"], r["planner"], f"{r['plan_s'] * 1e3:.2f}", f"{r['length_m']:.3f}", levels]
        for ref in refs:
            line += [f"{r[f'x_{ref}']:.3f}" if f"x_{ref}" in r else "–",
                     f"{r[f'len_{ref}']:.5f}" if f"len_{ref}" in r else "–"]
        body.append(line)
    return markdown_table(head, body)
