#!/usr/bin/env python3
"""What validation catches: OMPL's RRTConnect set up the way most users set it up (a state
validity checker only: its default motion validator samples each motion) on the bundled maps,
seeds 0 .. N-1, raw and after its simplifier, every path judged by validate's two checkers.

  bench_validate.py [--maps a,b] [--seeds N] [--out DIR]

Writes DIR/paths/*.npy (the paths, each from a fresh process, as OMPL's RNG is process-wide)
and DIR/validate.md (the table, also printed). Needs the optional OMPL (pip install -e '.[peers]').
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

import maps  # noqa: E402
from planners.peers import available, ompl_as_usually_set_up  # noqa: E402
from sim.cli import Parser  # noqa: E402
from sim.outputs import OutputError, check_dir, write_atomic  # noqa: E402
from sim.stages.verify import verify  # noqa: E402
from sim.world import World  # noqa: E402


def _one(map_name: str, seed: int, simplify: bool, out: str) -> int:
    m = maps.load_map(map_name)
    s, g = maps.scenario(map_name)
    path = ompl_as_usually_set_up(m, s, g, seed=seed, simplify=simplify)
    if path is not None:
        np.save(out, path)
    return 0


def parse_args(argv=None):
    p = Parser(prog="bench_validate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--maps", default=None, help="comma list (default: the seven bundled maps)")
    p.add_argument("--seeds", type=int, default=10, help="OMPL seeds per map (default 10)")
    p.add_argument("--out", default="runs/bench_validate", help="output directory (default runs/bench_validate)")
    p.add_argument("--one", nargs=4, metavar=("MAP", "SEED", "SIMPLIFY", "FILE"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.one:
        return args
    if not available().get("ompl"):
        p.error("needs OMPL: pip install -e '.[peers]'")
    args.names = [n for n in (args.maps or ",".join(maps.names())).split(",") if n]
    for n in args.names:
        if n not in maps.names():
            p.error(f"{n!r} is not a bundled map ({', '.join(maps.names())})")
    if not 1 <= args.seeds <= 1000:
        p.error("--seeds must be from 1 to 1000")
    try:
        args.out = check_dir(args.out, "output directory (--out)")
    except OutputError as exc:
        p.error(str(exc))
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.one:
        return _one(args.one[0], int(args.one[1]), args.one[2] == "1", args.one[3])
    out = args.out
    (out / "paths").mkdir(parents=True, exist_ok=True)
    rows = [judged(n, args.seeds, out) for n in args.names]
    table = summary_table(rows)
    write_atomic(out / "validate.md", f"# OMPL RRTConnect with a state validity checker only, seeds 0-{args.seeds - 1}\n\n"
                                      f"{table}\n")
    print(table)
    return 0


def judged(n: str, seeds: int, out) -> dict:
    """One map's row: for OMPL's raw and simplified paths (each from a fresh process, as its RNG is
    process-wide), (invalid, paths, median depth of the first collision, median validation time)."""
    m = maps.load_map(n)
    s, g = maps.scenario(n)
    row = {"map": n}
    with World(m) as world:
        for kind, flag in (("raw", "0"), ("simplified", "1")):
            invalid, paths, depths, times = 0, 0, [], []
            for seed in range(seeds):
                f = out / "paths" / f"{n}-{kind}-{seed}.npy"
                if f.exists():
                    f.unlink()
                subprocess.run([sys.executable, __file__, "--one", n, str(seed), flag, str(f)], check=True,
                               stdout=subprocess.DEVNULL)
                if not f.exists():
                    continue
                path = np.load(f)
                t0 = time.perf_counter()
                val = verify(world, m, path, s, g).report
                times.append(time.perf_counter() - t0)
                paths += 1
                if not val["valid"]:
                    invalid += 1
                    if val["first_collision"] is not None:
                        depths.append(val["segments"][val["first_collision"]]["depth_m"])
            row[kind] = (invalid, paths, float(np.median(depths)) if depths else None,
                         float(np.median(times)) if times else None)
            sys.stderr.write(f"bench_validate: {n} {kind}: {invalid} of {paths} paths touch or cross a box\n")
    return row


def summary_table(rows: list[dict]) -> str:
    lines = ["| map | raw: touch or cross a box | median depth of the first collision, m | "
             "simplified: touch or cross a box | validation, median ms a path |", "| --- | --- | --- | --- | --- |"]
    for r in rows:
        (ri, rn, rd, rt), (si, sn) = r["raw"], r["simplified"][:2]
        lines.append(f"| {r['map']} | {ri} of {rn} | {'–' if rd is None else f'{rd:.3g}'} | {si} of {sn} | "
                     f"{'–' if rt is None else f'{rt * 1e3:.2f}'} |")
    total = {k: [sum(r[k][0] for r in rows), sum(r[k][1] for r in rows)] for k in ("raw", "simplified")}
    lines.append(f"| all | {total['raw'][0]} of {total['raw'][1]} | | {total['simplified'][0]} of "
                 f"{total['simplified'][1]} | |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
