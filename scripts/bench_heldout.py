#!/usr/bin/env python3
"""Held-out benchmark: A*, astar_uniform, Bi-RRT and OMPL RRTConnect + simplify on generated
worlds (thin walls, slits, bug traps, pillars, shelves), lengths against a reference shortest
path. Prints the table and writes DIR/heldout.md. Exit 2 on bad input."""
from __future__ import annotations

import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sim.bench import heldout  # noqa: E402
from sim.cli import Parser  # noqa: E402
from sim.outputs import OutputError, check_dir, write_atomic  # noqa: E402


def main(argv=None) -> int:
    p = Parser(prog="bench_heldout", description=__doc__)
    p.add_argument("--out", default="runs/heldout", help="output directory (default runs/heldout)")
    p.add_argument("--seeds", type=int, default=4, help="worlds of each kind (seeds 0..N-1; default 4)")
    args = p.parse_args(argv)
    if not 1 <= args.seeds <= 100:
        p.error(f"--seeds must be 1-100, got {args.seeds}")
    try:
        out = check_dir(args.out, "output directory (--out)")
    except OutputError as exc:
        p.error(str(exc))
    t0 = time.perf_counter()
    rows = heldout.measure(args.seeds, progress=lambda msg: sys.stderr.write(f"[{time.perf_counter() - t0:6.1f}s] "
                                                                             f"{msg}\n"))
    table = heldout.summary_table(rows)
    os.makedirs(out, exist_ok=True)
    write_atomic(os.path.join(out, "heldout.md"), table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
