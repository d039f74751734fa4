#!/usr/bin/env python3
"""Peak memory (resident set) of one plan: ``measure_memory.py --map maze --resolution 0.1``.

Reports the process's peak RSS after imports and kernel warm-up, and after planning; the
difference is what the plan itself added at its peak.
"""
from __future__ import annotations

import argparse
import resource
import sys


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--map", default="maze")
    p.add_argument("--planner", default="astar")
    p.add_argument("--weight", type=float, default=1.0)
    p.add_argument("--resolution", type=float, default=0.1)
    args = p.parse_args()
    import maps
    from planners.problem import Problem
    from planners.registry import make_planner
    from planners.warmup import warm_up

    warm_up()
    m = maps.load_map(args.map)
    start, goal = maps.scenario(args.map)
    planner = make_planner(args.planner, weight=args.weight, resolution_m=args.resolution)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    result = planner.solve(Problem(m, start, goal))
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{args.map} {args.planner} w={args.weight} r={args.resolution}: {result.status.value}, "
          f"{result.plan_time_s:.3f} s; peak RSS {before:.0f} MB before planning, {after:.0f} MB after "
          f"(+{after - before:.0f} MB for the plan)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
