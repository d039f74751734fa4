#!/usr/bin/env python3
"""Peak memory (resident set) of one plan: ``measure_memory.py --map maze --resolution 0.1``.

Reports the process's peak RSS after imports and kernel warm-up, and after planning; the
difference is what the plan itself added at its peak.
"""
from __future__ import annotations

import os
import resource
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import maps  # noqa: E402
from planners import registry  # noqa: E402
from planners.problem import InvalidProblem, Problem  # noqa: E402
from planners.warmup import warm_up  # noqa: E402
from sim.cli import Parser, bad_input, number, positive  # noqa: E402


def main(argv=None) -> int:
    p = Parser(prog="measure_memory", description=__doc__)
    p.add_argument("--map", default="maze", choices=maps.names(), help="bundled map (default maze)")
    p.add_argument("--planner", default="astar", help=f"one of {', '.join(registry.ours())}")
    p.add_argument("--weight", type=number, default=None, help="A*'s weight (its default when not given)")
    p.add_argument("--resolution", type=positive, default=None, help="A*'s lattice spacing, m")
    args = p.parse_args(argv)
    try:
        e = registry.entry(args.planner)
        given = {"weight": args.weight, "resolution": args.resolution}
        options = {e.options[k]: v for k, v in given.items() if v is not None and k in e.options}
        ignored = [k for k, v in given.items() if v is not None and k not in e.options]
        if ignored:
            p.error(f"{args.planner} takes no --{', --'.join(ignored)}")
        planner = registry.make_planner(args.planner, **options)
    except InvalidProblem as exc:
        return bad_input("measure_memory", str(exc))
    warm_up()
    m = maps.load_map(args.map)
    start, goal = maps.scenario(args.map)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    result = planner.solve(Problem(m, start, goal))
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{args.map} {args.planner} {planner.describe()}: {result.status.value}, "
          f"{result.plan_time_s:.3f} s; peak RSS {before:.0f} MB before planning, {after:.0f} MB after "
          f"(+{after - before:.0f} MB for the plan)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
