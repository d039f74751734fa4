"""Held-out benchmark: our planners and a peer on generated worlds unlike the bundled seven
(``maps.generate.HELD_OUT``: thin walls, slits, a bug trap, a forest of pillars, shelves), each
length against the reference shortest path at the same clearance (``sim.bench.reference``)."""
from __future__ import annotations

import numpy as np

from maps.generate import HELD_OUT
from planners import peers, registry
from planners.problem import DEFAULT_CLEARANCE_M, Problem
from planners.warmup import warm_up
from sim.bench.reference import reference_shortest
from sim.bench.tables import cell, markdown_table

PLANNERS = ("astar", "astar_uniform", "birrt", "ompl_rrtconnect_simplify")
SEEDED_RUNS = 5   # seeds 0-4 of a randomised planner, per world
TOLERANCE = 1.005   # a world's median length over the reference above this counts as a miss


def available_planners() -> list[str]:
    have = peers.available()
    return [p for p in PLANNERS if not registry.entry(p).peer or have.get(registry.entry(p).peer, False)]


def measure(seeds: int = 4, planners=None, progress=None) -> list[dict]:
    """One row per (kind, world seed, planner): reference length (m), median length / reference,
    worst run / reference, median plan time (s), solved runs of all."""
    planners = list(planners or available_planners())
    for name in planners:
        warm_up(name)
    rows = []
    for kind, make in HELD_OUT.items():
        for seed in range(seeds):
            m, a, b = make(np.random.default_rng(seed))
            ref, _ = reference_shortest(m, a, b, clearance=DEFAULT_CLEARANCE_M, spacing=0.1)
            if progress is not None:
                progress(f"{kind} {seed}: reference {ref:.3f} m")
            problem = Problem(m, a, b)
            for name in planners:
                runs = range(SEEDED_RUNS) if registry.entry(name).seeded else range(1)
                lengths, times, solved = [], [], 0
                for s in runs:
                    r = registry.make_planner(name).solve(problem, rng=np.random.default_rng(s))
                    solved += r.ok
                    lengths.append(r.length if r.ok else np.inf)
                    times.append(r.plan_time_s)
                rows.append({"kind": kind, "world": seed, "planner": name, "reference_m": ref,
                             "ratio": float(np.median(lengths)) / ref, "worst": max(lengths) / ref,
                             "time_s": float(np.median(times)), "solved": f"{solved}/{len(lengths)}"})
    return rows


def summary_table(rows: list[dict]) -> str:
    """Per kind and planner, over the worlds: median and worst of the median length / reference,
    how many worlds are above ``TOLERANCE``, the worst single run, the median plan time, the
    runs solved."""
    header = ["kind", "planner", "worlds", "length / reference (median)", "worst world", f"worlds > {TOLERANCE}",
              "worst run", "plan time s (median)", "solved"]
    out = []
    kinds = list(dict.fromkeys(r["kind"] for r in rows))
    names = list(dict.fromkeys(r["planner"] for r in rows))
    for kind in kinds:
        for name in names:
            mine = [r for r in rows if r["kind"] == kind and r["planner"] == name]
            ratios = [r["ratio"] for r in mine]
            solved = sum(int(r["solved"].split("/")[0]) for r in mine)
            total = sum(int(r["solved"].split("/")[1]) for r in mine)
            out.append([kind, name, str(len(mine)), cell(float(np.median(ratios)), ".4f"), cell(max(ratios), ".4f"),
                        str(sum(q > TOLERANCE for q in ratios)), cell(max(r["worst"] for r in mine), ".4f"),
                        cell(float(np.median([r["time_s"] for r in mine])), ".4f"), f"{solved}/{total}"])
    return markdown_table(header, out)
