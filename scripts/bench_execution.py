"""Execution table: rest-to-rest vs blended timing of each planner's path on the bundled maps.

    python scripts/bench_execution.py [--maps a,b] [--planners astar,birrt] [--seeds 5] [--robot point|quadrotor]
                                      [--sweep-v-max V1,V2,...] [--out FILE.md]
"""
from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main(argv=None) -> int:
    import maps
    from planners import registry
    from sim.bench.execution import execution_rows, execution_table
    from sim.cli import Parser, bundled_maps, count, names_list, our_planners
    from sim.outputs import OutputError, check_file, write_atomic

    p = Parser(prog="bench_execution", description=__doc__.splitlines()[0])
    p.add_argument("--maps", type=bundled_maps, default=maps.names())
    p.add_argument("--planners", type=our_planners, default=["astar", "birrt"],
                   help=f"comma list of our planners ({', '.join(registry.ours())})")
    p.add_argument("--seeds", type=count(1, 1000), default=1, help="run seeded planners with seeds 0 .. N-1 (default 1)")
    p.add_argument("--robot", choices=["point", "quadrotor"], default="point",
                   help="quadrotor: the paths keep the Crazyflie's clearance and each blend is also flown")
    p.add_argument("--sweep-v-max", type=names_list, default=None, metavar="V1,V2,...",
                   help="instead: each map's A* path blended at these v_max (m/s), durations and compute times")
    p.add_argument("--out", help="also write the table to this Markdown file")
    args = p.parse_args(argv)
    try:
        if args.out:
            check_file(args.out, "table")
    except OutputError as exc:
        print(f"bench_execution: error: {exc}", file=sys.stderr)
        return 2
    if args.sweep_v_max is not None:
        from sim.bench.execution import v_max_sweep
        from sim.cli import number

        try:
            speeds = [number(v) for v in args.sweep_v_max]
        except argparse.ArgumentTypeError:
            p.error(f"--sweep-v-max: expected numbers, got {','.join(args.sweep_v_max)}")
        if any(not v > 0 for v in speeds):
            p.error("--sweep-v-max: every speed must be > 0")
        table = v_max_sweep(args.maps, speeds, progress=lambda msg: print(msg, file=sys.stderr, flush=True))
        print(table)
        if args.out:
            write_atomic(args.out, table + "\n")
        return 0
    rows = execution_rows(args.maps, args.planners, seeds=tuple(range(args.seeds)),
                          progress=lambda msg: print(msg, file=sys.stderr, flush=True), robot=args.robot)
    table = execution_table(rows)
    print(table)
    if args.out:
        write_atomic(args.out, table + "\n")
    return 0 if all(r["free"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
