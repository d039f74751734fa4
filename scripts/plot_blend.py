"""Plot one map's blended execution in 2-D: boxes, verified path, moved vertices, executed
curve coloured by speed.

    python scripts/plot_blend.py --map flappy_bird --view xz --out blend_flappy_bird.png
"""
from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import maps  # noqa: E402
from planners import registry  # noqa: E402
from planners.problem import Problem  # noqa: E402
from sim.cli import Parser, count  # noqa: E402
from sim.motion.blend import time_blended  # noqa: E402
from sim.motion.trajectory import Limits, lower_bound_s  # noqa: E402
from sim.outputs import OutputError, atomic_output, check_file  # noqa: E402
from sim.views.plot import plot_blend  # noqa: E402


def main(argv=None) -> int:
    import numpy as np

    p = Parser(prog="plot_blend", description=__doc__.splitlines()[0])
    p.add_argument("--map", default="flappy_bird", choices=maps.names(), help="bundled map (default flappy_bird)")
    p.add_argument("--planner", default="astar", choices=registry.ours(),
                   help="which of our planners plans the path (default astar)")
    p.add_argument("--view", default="xy", choices=["xy", "xz", "yz"], help="the plane drawn (default xy, a top view)")
    p.add_argument("--seed", type=count(0, 2 ** 63 - 1), default=0, help="seed of a randomised planner (default 0)")
    p.add_argument("--out", required=True, help="PNG file to write")
    args = p.parse_args(argv)
    try:
        check_file(args.out, "plot", make_parents=False)
    except OutputError as exc:
        print(f"plot_blend: error: {exc}", file=sys.stderr)
        return 2
    m = maps.load_map(args.map)
    problem = Problem(m, *maps.scenario(args.map))
    result = registry.make_planner(args.planner).solve(problem, rng=np.random.default_rng(args.seed))
    if not result.ok:
        print(f"plot_blend: {args.planner} found no path on {args.map} ({result.status.value})", file=sys.stderr)
        return 1
    checker = problem.checker()
    limits = Limits()
    blend = time_blended(result.path, limits, checker.tree, checker.boundary)
    bound = lower_bound_s(result.length, limits)
    title = (f"{args.map}: blend {blend.duration:.2f} s, stop {blend.rest_to_rest_s:.2f} s, "
             f"lower bound {bound:.2f} s ({blend.duration / bound:.3f}x)")
    with atomic_output(args.out) as tmp:
        plot_blend(m, blend, tmp, view=args.view, title=title)
    print(f"{args.out}: {title}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
