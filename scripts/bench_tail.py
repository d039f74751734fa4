"""Bi-RRT's length distribution over many seeds against OMPL's RRTConnect, in one sitting.

    python scripts/bench_tail.py [--seeds 40] [--maps a,b] [--planners birrt,birrt_nolead,birrt_one] [--out FILE.md]
    python scripts/bench_tail.py --worlds 12 [--seeds 10] [--door-min 0.5] [--door-max 1.5]

Per map and planner: median, p90 and worst length over the best known length, the median plan
time, and its ratio to OMPL RRTConnect's bare first solution measured in the same run. OMPL's
runs are consecutive runs in this one process (its global RNG is seeded once, so they are
distinct random runs, not the seeds 0..N-1).

With ``--worlds N``: instead of the bundled maps, N random walled worlds (``maps.generate.
walled_world``, from a fixed stream, with random start and goal at least 15 m apart by A*),
each planner over seeds 0..--seeds-1, lengths over A*'s (default parameters) on that world:
worlds none of the defaults were tuned on.
"""
from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

import maps  # noqa: E402
from maps.bundled import BEST_KNOWN_M  # noqa: E402  (the shortest lengths known for the bundled scenarios)
from maps.generate import walled_world  # noqa: E402
from planners.peers import available  # noqa: E402
from planners.problem import InvalidProblem, Problem  # noqa: E402
from planners.registry import entry, make_planner  # noqa: E402
from planners.warmup import warm_up  # noqa: E402
from sim.bench.tables import markdown_table  # noqa: E402
from sim.cli import Parser, count, positive  # noqa: E402
from sim.outputs import OutputError, check_file, write_atomic  # noqa: E402


def parse_args(argv=None):
    p = Parser(prog="bench_tail", description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=count(1, 100_000), help="seeds per map (default 40) or per world (default 10)")
    p.add_argument("--maps", default=",".join(maps.names()), help="comma list of bundled maps (default: all seven)")
    p.add_argument("--planners", default="birrt,birrt_nolead,birrt_one",
                   help="comma list of our Bi-RRT variants (default birrt,birrt_nolead,birrt_one)")
    p.add_argument("--out", help="also write the tables to this Markdown file")
    p.add_argument("--worlds", type=count(0, 10_000), default=0,
                   help="random walled worlds instead of the bundled maps")
    p.add_argument("--door-min", type=positive, default=0.5, help="narrowest door of the walled worlds, m")
    p.add_argument("--door-max", type=positive, default=1.5, help="widest door of the walled worlds, m")
    args = p.parse_args(argv)
    if args.seeds is None:
        args.seeds = 10 if args.worlds else 40
    return args


def refused(args) -> str | None:
    """Why the arguments cannot run (checked before any benchmark time is spent), or None."""
    if args.seeds < 1 or args.worlds < 0 or not 0 < args.door_min <= args.door_max:
        return "need --seeds >= 1, --worlds >= 0 and 0 < --door-min <= --door-max"
    try:
        for name in args.planners.split(","):
            entry(name)
        unknown = [n for n in args.maps.split(",") if n not in maps.names()]
        if unknown and not args.worlds:
            raise ValueError(f"unknown map {unknown[0]!r} (bundled: {', '.join(maps.names())})")
        if args.out:
            check_file(args.out, "output file (--out)", make_parents=False)
    except (ValueError, OutputError) as exc:
        return str(exc)
    return None


def main(argv=None) -> int:
    args = parse_args(argv)
    if (why := refused(args)) is not None:
        print(f"bench_tail: error: {why}", file=sys.stderr)
        return 2
    warm_up()
    table = worlds(args) if args.worlds else bundled(args)
    print(table)
    if args.out:
        write_atomic(args.out, table + "\n")
    return 0


def bundled(args) -> str:
    """The bundled maps' table: per map and planner, lengths over the best known, plan times
    against OMPL RRTConnect's in the same run."""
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
    return markdown_table(["map", "planner", "median / best", "p90 / best", "worst / best", "seeds > 1.10",
                           "median plan ms", "time / OMPL RRTConnect"], rows)


def worlds(args) -> str:
    """The ``--worlds`` table: per planner, lengths over A*'s on random walled worlds."""
    rng = np.random.default_rng(123)
    names = args.planners.split(",")
    ratios = {n: [] for n in names}
    times = {n: [] for n in names}
    made = 0
    while made < args.worlds:
        m = walled_world(rng, door_min_m=args.door_min, door_max_m=args.door_max)
        lo, hi = m.boundary[:3] + 0.3, m.boundary[3:6] - 0.3   # start and goal 0.3 m inside the boundary
        start, goal = rng.uniform(lo, hi, 3), rng.uniform(lo, hi, 3)
        try:
            problem = Problem(m, start, goal, time_limit_s=10)
        except InvalidProblem:
            continue
        problem.build_index()
        ref = make_planner("astar").solve(problem)
        if not ref.ok or ref.length < 15:
            continue
        made += 1
        for name in names:
            pl = make_planner(name)
            for seed in range(args.seeds):
                r = pl.solve(problem, rng=np.random.default_rng(seed))
                ratios[name].append(r.length / ref.length if r.ok else np.inf)
                times[name].append(r.plan_time_s)
        worst = ", ".join(f"{n} worst {max(ratios[n][-args.seeds:]):.3f}" for n in names)
        print(f"world {made}/{args.worlds}: {worst}", file=sys.stderr, flush=True)
    rows = []
    for name in names:
        ls = np.array(ratios[name])
        rows.append([name, f"{np.median(ls):.3f}", f"{np.percentile(ls, 90):.3f}", f"{ls.max():.3f}",
                     f"{int((ls > 1.10).sum())}/{len(ls)}", f"{np.median(times[name]) * 1e3:.2f}"])
    return markdown_table(["planner", "median / A*", "p90 / A*", "worst / A*", "runs > 1.10", "median plan ms"], rows)


if __name__ == "__main__":
    sys.exit(main())
