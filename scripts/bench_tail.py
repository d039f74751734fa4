"""Bi-RRT's length distribution over many seeds against OMPL's RRTConnect, in one sitting.

    python scripts/bench_tail.py [--seeds 40] [--maps a,b] [--planners birrt,birrt_nolead,birrt_one] [--out FILE.md]

Per map and planner: median, p90 and worst length over the best known length, the median plan
time, and its ratio to OMPL RRTConnect's bare first solution measured in the same run. OMPL's
runs are consecutive runs in this one process (its global RNG is seeded once, so they are
distinct random runs, not the seeds 0..N-1).
"""
from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

BEST_KNOWN_M = {"single_cube": 7.8706, "maze": 70.156, "flappy_bird": 24.270, "monza": 72.552, "window": 24.052,
                "tower": 26.535, "room": 10.485}   # the shortest lengths known for the bundled scenarios


def main(argv=None) -> int:
    import numpy as np

    import maps
    from planners.peers import available
    from planners.problem import Problem
    from planners.registry import make_planner
    from planners.warmup import warm_up
    from sim.bench.tables import markdown_table
    from sim.outputs import write_atomic

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=40)
    p.add_argument("--maps", default=",".join(maps.names()))
    p.add_argument("--planners", default="birrt,birrt_nolead,birrt_one")
    p.add_argument("--out")
    args = p.parse_args(argv)
    warm_up()
    peers = ["ompl_rrtconnect", "ompl_rrtconnect_simplify"] if available().get("ompl") else []
    rows = []
    for name in args.maps.split(","):
        problem = Problem(maps.load_map(name), *maps.scenario(name))
        problem.build_index()
        stats = {}
        for planner in args.planners.split(",") + peers:
            pl = make_planner(planner)
            lengths, times = [], []
            for seed in range(args.seeds):
                r = pl.solve(problem, rng=np.random.default_rng(seed))
                lengths.append(r.length / BEST_KNOWN_M[name] if r.ok else np.inf)
                times.append(r.plan_time_s)
            stats[planner] = (np.array(lengths), float(np.median(times)))
            print(f"{name} {planner}: p90 {np.percentile(lengths, 90):.3f}, worst {max(lengths):.3f}, "
                  f"median {stats[planner][1] * 1e3:.1f} ms", file=sys.stderr, flush=True)
        ref = stats.get("ompl_rrtconnect", (None, float("nan")))[1]
        for planner, (ls, t) in stats.items():
            rows.append([name, planner, f"{np.median(ls):.3f}", f"{np.percentile(ls, 90):.3f}", f"{ls.max():.3f}",
                         f"{int((ls > 1.10).sum())}/{len(ls)}", f"{t * 1e3:.2f}", f"{t / ref:.2f}"])
    table = markdown_table(["map", "planner", "median / best", "p90 / best", "worst / best", "seeds > 1.10",
                            "median plan ms", "time / OMPL RRTConnect"], rows)
    print(table)
    if args.out:
        write_atomic(args.out, table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
