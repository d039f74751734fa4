"""Flight table: the bundled maps' A* and Bi-RRT paths (blend) flown by the quadrotor in calm air,
and the largest steady wind each stays contact-free and inside its tube in.

    python scripts/bench_flight.py [--maps a,b] [--planners astar,birrt] [--seeds N] [--modes blend,stop]
                                   [--no-wind] [--out DIR]
"""
from __future__ import annotations

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import maps  # noqa: E402
from planners import registry  # noqa: E402
from sim.bench.flight import flight_rows, flight_summary, flight_table  # noqa: E402
from sim.cli import Parser, bundled_maps, count, names_list, our_planners  # noqa: E402
from sim.outputs import OutputError, check_dir, write_atomic  # noqa: E402


def main(argv=None) -> int:
    p = Parser(prog="bench_flight", description=__doc__.splitlines()[0])
    p.add_argument("--maps", type=bundled_maps, default=maps.names(),
                   help="comma list of bundled maps (default: all seven)")
    p.add_argument("--planners", type=our_planners, default=["astar", "birrt"],
                   help=f"comma list of our planners ({', '.join(registry.ours())})")
    p.add_argument("--seeds", type=count(1, 100), default=1, help="seeded planners with seeds 0 .. N-1 (default 1)")
    p.add_argument("--modes", type=names_list, default=["blend"], help="comma list of blend, stop (default blend)")
    p.add_argument("--no-wind", action="store_true", help="calm air only (skip the wind-margin search)")
    p.add_argument("--out", help="directory for flight.md and flight.json")
    args = p.parse_args(argv)
    try:
        if args.out:
            check_dir(args.out, "output directory (--out)")
    except OutputError as exc:
        print(f"bench_flight: error: {exc}", file=sys.stderr)
        return 2
    for mode in args.modes:
        if mode not in ("blend", "stop"):
            p.error(f"--modes: {mode!r} is not blend or stop")
    rows = flight_rows(args.maps, args.planners, seeds=tuple(range(args.seeds)), modes=tuple(args.modes),
                       margin=not args.no_wind, progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    table = flight_table(rows) + "\n\n" + flight_summary(rows)
    print(table)
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        write_atomic(os.path.join(args.out, "flight.md"), table + "\n")
        write_atomic(os.path.join(args.out, "flight.json"), json.dumps(rows, indent=2) + "\n")
    return 0 if all(r.get("tube_ok") and not r.get("contacts") for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
