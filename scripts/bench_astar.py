"""A* coarse to fine against the single-resolution search (astar_uniform) and scikit-image's MCP, in one sitting.

    python scripts/bench_astar.py [--maps a,b] [--rounds 5] [--baseline DIR] [--out FILE.md]

Every round plans each map once with each planner, interleaved; the table gives medians, the
lattices the default searched with the cells it expanded on each, and time and length ratios.
``--baseline DIR``: also run the default A* of another checkout of this project (for example
``git worktree add /tmp/before REV``) in a child process, interleaved, for a before/after.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import maps  # noqa: E402
from planners.peers import available  # noqa: E402
from sim.bench import levels  # noqa: E402
from sim.cli import Parser, bundled_maps, count  # noqa: E402
from sim.outputs import OutputError, check_file, write_atomic  # noqa: E402


def main(argv=None) -> int:
    p = Parser(prog="bench_astar", description=__doc__.splitlines()[0])
    p.add_argument("--maps", type=bundled_maps, default=maps.names(),
                   help="comma list of bundled maps (default: all seven)")
    p.add_argument("--rounds", type=count(1, 1000), default=5, help="rounds (default 5)")
    p.add_argument("--baseline", help="another checkout of this project whose default A* runs beside ours")
    p.add_argument("--out", help="also write the table here")
    args = p.parse_args(argv)
    baseline = None
    if args.baseline is not None:
        baseline = Path(args.baseline)
        if not (baseline / "planners" / "astar.py").is_file():
            print(f"bench_astar: error: --baseline {args.baseline}: not a checkout of this project "
                  "(no planners/astar.py)", file=sys.stderr)
            return 2
    try:
        if args.out:
            check_file(args.out, "output file (--out)", make_parents=False)
    except OutputError as exc:
        print(f"bench_astar: error: {exc}", file=sys.stderr)
        return 2
    planners = levels.PLANNERS if available().get("skimage") else tuple(q for q in levels.PLANNERS
                                                                      if q != "skimage_mcp")
    rows = levels.compare(args.maps, args.rounds, planners, baseline,
                          progress=lambda msg: print(f"bench_astar: {msg}", file=sys.stderr, flush=True))
    table = levels.markdown(rows)
    print(table)
    if args.out:
        write_atomic(args.out, table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
