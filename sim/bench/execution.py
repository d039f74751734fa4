"""The execution table: rest-to-rest against blended timing of each planner's path per map."""
from __future__ import annotations

import time

import numpy as np

import maps
from planners import registry
from planners.problem import Problem
from sim.bench.tables import markdown_table
from sim.blend import time_blended
from sim.trajectory import Limits, lower_bound_s, time_polyline


def execution_rows(map_names: list[str], planner_names: list[str], limits: Limits = Limits(), seed: int = 0,
                   progress=None) -> list[dict]:
    """One row per map and planner: stop and blend durations (s), the lower bound, blend
    compute time, corners blended; every blended motion re-checked exactly at 5 ms steps."""
    from planners.collision import segments_free

    rows = []
    for name in map_names:
        m = maps.load_map(name)
        problem = Problem(m, *maps.scenario(name))
        for planner in planner_names:
            if progress:
                progress(f"{name} / {planner}")
            result = registry.make_planner(planner).solve(problem, rng=np.random.default_rng(seed))
            if not result.ok:
                continue
            checker = problem.checker()
            t0 = time.perf_counter()
            blend = time_blended(result.path, limits, checker.tree, checker.boundary)
            compute = time.perf_counter() - t0
            ts, pos = blend.sample(0.005)
            free = bool(np.all(segments_free(m, pos[:-1], pos[1:])))
            rows.append({"map": name, "planner": planner, "stop_s": time_polyline(result.path, limits).duration,
                         "blend_s": blend.duration, "lower_bound_s": lower_bound_s(result.length, limits),
                         "compute_s": compute, "corners": len(result.path) - 2, "blended": len(blend.blended),
                         "free": free and float(blend.corridor_violation(ts, pos).max()) == 0.0})
    return rows


def execution_table(rows: list[dict]) -> str:
    """Markdown: per row and in total, stop / blend / lower bound and the ratios."""
    header = ["map", "planner", "stop s", "blend s", "lower bound s", "stop / bound", "blend / bound",
              "corners blended", "blend compute s", "certified and free"]
    body = [[r["map"], r["planner"], f"{r['stop_s']:.2f}", f"{r['blend_s']:.2f}", f"{r['lower_bound_s']:.2f}",
             f"{r['stop_s'] / r['lower_bound_s']:.3f}", f"{r['blend_s'] / r['lower_bound_s']:.3f}",
             f"{r['blended']}/{r['corners']}", f"{r['compute_s']:.3f}", "yes" if r["free"] else "NO"] for r in rows]
    for planner in dict.fromkeys(r["planner"] for r in rows):
        sel = [r for r in rows if r["planner"] == planner]
        stop, blend, bound = (sum(r[k] for r in sel) for k in ("stop_s", "blend_s", "lower_bound_s"))
        body.append(["**all**", planner, f"{stop:.1f}", f"{blend:.1f}", f"{bound:.1f}", f"{stop / bound:.3f}",
                     f"{blend / bound:.3f}", f"{sum(r['blended'] for r in sel)}/{sum(r['corners'] for r in sel)}",
                     f"{sum(r['compute_s'] for r in sel):.2f}", "yes" if all(r["free"] for r in sel) else "NO"])
    return markdown_table(header, body)
