"""Execution table: rest-to-rest vs blended timing of each planner's path on the bundled maps.

    python scripts/bench_execution.py [--maps a,b] [--planners astar,birrt] [--seeds 5] [--robot point|quadrotor]
                                      [--sweep-v-max | --sweep-a-max | --sweep-j-max V1,V2,... | --plane-counts | --long-paths]
                                      [--out FILE.md]
"""
from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


import maps  # noqa: E402
from planners import registry  # noqa: E402
from sim.bench.execution import (  # noqa: E402
    SWEPT_LIMITS,
    execution_rows,
    execution_table,
    limit_sweep,
    long_path_rows,
    long_path_table,
    plane_bound_counts,
)
from sim.cli import Parser, bundled_maps, count, names_list, number, our_planners  # noqa: E402
from sim.motion.trajectory import Limits, TrajectoryError  # noqa: E402
from sim.outputs import OutputError, check_file, write_atomic  # noqa: E402


def parse_args(argv=None):
    p = Parser(prog="bench_execution", description=__doc__.splitlines()[0])
    p.add_argument("--maps", type=bundled_maps, default=maps.names(),
                   help="comma list of bundled maps (default: all seven)")
    p.add_argument("--planners", type=our_planners, default=["astar", "birrt"],
                   help=f"comma list of our planners ({', '.join(registry.ours())})")
    p.add_argument("--seeds", type=count(1, 1000), default=1,
                   help="run seeded planners with seeds 0 .. N-1 (default 1)")
    p.add_argument("--robot", choices=["point", "quadrotor"], default="point",
                   help="quadrotor: the paths keep the Crazyflie's clearance and each blend is also flown")
    sweep = p.add_mutually_exclusive_group()
    for name, unit in (("v_max", "m/s"), ("a_max", "m/s^2"), ("j_max", "m/s^3")):
        sweep.add_argument(f"--sweep-{name.replace('_', '-')}", dest=f"sweep_{name}", type=names_list, default=None,
                           metavar="V1,V2,...", help=f"instead: each map's A* path blended at these {name} ({unit}; "
                           "in ascending order), the other limits at their defaults: durations and compute times")
    sweep.add_argument("--long-paths", action="store_true",
                       help="instead: dense helices (2,000 to 100,000 vertices) and a 1 mm zigzag blended: "
                       "corners searched, duration against the lower bound, compute time")
    sweep.add_argument("--plane-counts", action="store_true",
                       help="instead: how many plan families a search monotone in all three limits could not "
                       "prune, per map (docs/RESULTS.md, 'Raising a_max or j_max')")
    p.add_argument("--out", help="also write the table to this Markdown file")
    args = p.parse_args(argv)
    try:
        if args.out:
            check_file(args.out, "table", make_parents=False)
    except OutputError as exc:
        p.error(str(exc))
    args.swept = next((name for name in SWEPT_LIMITS if getattr(args, f"sweep_{name}") is not None), None)
    if args.swept is not None:
        args.values = _swept_values(p, args.swept, getattr(args, f"sweep_{args.swept}"))
    return args


def _swept_values(p, swept: str, text: list) -> list[float]:
    """The values of a --sweep-* option, ascending, each a limit ruckig can time (else one line, exit 2)."""
    flag = f"--sweep-{swept.replace('_', '-')}"
    try:
        values = sorted(number(v) for v in text)
    except argparse.ArgumentTypeError:
        p.error(f"{flag}: expected numbers, got {','.join(text)}")
    if any(not v > 0 for v in values):
        p.error(f"{flag}: every value must be > 0")
    try:
        for v in values:
            Limits(**{swept: v})
    except TrajectoryError as exc:
        p.error(f"{flag}: {exc}")
    return values


def main(argv=None) -> int:
    args = parse_args(argv)

    def progress(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    status = 0
    if args.plane_counts:
        table = plane_bound_counts(args.maps)
    elif args.long_paths:
        rows = long_path_rows(progress=progress)
        table = long_path_table(rows)
        status = 0 if all(r["free"] for r in rows) else 1
    elif args.swept is not None:
        table = limit_sweep(args.maps, args.swept, args.values, progress=progress)
    else:
        rows = execution_rows(args.maps, args.planners, seeds=tuple(range(args.seeds)), progress=progress,
                              robot=args.robot)
        table = execution_table(rows)
        status = 0 if all(r["free"] for r in rows) else 1
    print(table)
    if args.out:
        write_atomic(args.out, table + "\n")
    return status


if __name__ == "__main__":
    sys.exit(main())
