#!/usr/bin/env python3
"""Scale benchmark: maze split k x k x k (k = 1..32, 20 to 655,360 boxes) and random forests
(100 to 100,000 boxes). Writes DIR/scale.csv, DIR/scale.md and DIR/scale.png. Exit 2 on bad input."""
from __future__ import annotations

import csv
import io
import os
import shutil
import sys
import time
from pathlib import Path

os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sim.bench import scale  # noqa: E402
from sim.cli import Parser, count  # noqa: E402
from sim.outputs import OutputError, check_dir, check_distinct, check_file, write_atomic  # noqa: E402


def _end_to_end(args) -> int:
    """--end-to-end: the non-mergeable series, its table, and its section of --results-md."""
    try:
        out = check_dir(args.out, "output directory (--out)")
        if args.results_md:
            check_file(args.results_md, "results page (--results-md)")
    except OutputError as exc:
        sys.stderr.write(f"bench_scale: error: {exc}\n")
        return 2
    t0 = time.perf_counter()
    def say(msg: str) -> None:
        sys.stderr.write(f"[{time.perf_counter() - t0:6.1f}s] {msg}\n")

    rows = scale.end_to_end_rows(progress=say, repeats=args.repeats)
    table = scale.end_to_end_markdown(rows) + "\n" + LONG_PATHS + \
        scale.validate_markdown(scale.validate_rows(say, repeats=args.repeats))
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "end_to_end.md", table)
    if args.results_md:
        target = Path(args.results_md)
        kept = target.read_text().split(END_TO_END)[0].rstrip() + "\n\n" if target.exists() else "# Scale\n\n"
        write_atomic(target, kept + end_to_end_section(table, t0))
    print(table)
    return 0


def main(argv=None) -> int:
    p = Parser(prog="bench_scale", description=__doc__)
    p.add_argument("--out", default="runs/scale", help="output directory (default runs/scale)")
    p.add_argument("--quick", action="store_true", help="sizes up to 10,000 boxes only")
    p.add_argument("--results-md", help="also copy the table here (e.g. docs/SCALE.md) with the figure beside it")
    p.add_argument("--compare-splits", action="store_true",
                   help="instead: plan times of the maze and its 16- and 32-fold splits in one sitting, "
                        "interleaved (medians of 5 rounds; Bi-RRT seeds 0-4)")
    p.add_argument("--end-to-end", action="store_true",
                   help="instead: run_sim --no-render, A* and Bi-RRT, on worlds that cannot be merged (dust of "
                        "10^4, 10^5, 10^6 boxes; a voxelised noisy point cloud): each stage's seconds and the peak "
                        "RSS, each run in a process of its own; writes DIR/end_to_end.md")
    p.add_argument("--repeats", type=count(1, 20), default=3,
                   help="with --end-to-end: runs of each row, one after another; the table has their medians "
                        "(default 3)")
    args = p.parse_args(argv)
    if args.end_to_end:
        return _end_to_end(args)
    if args.compare_splits:
        t0 = time.perf_counter()
        rows = scale.compare_splits(progress=lambda msg: sys.stderr.write(f"[{time.perf_counter() - t0:6.1f}s] {msg}\n"))
        print(scale.compare_markdown(rows))
        return 0
    try:
        out = check_dir(args.out, "output directory (--out)")
        if args.results_md:   # before the sweep, not after it
            check_file(args.results_md, "results page (--results-md)")
            check_distinct({"results page (--results-md)": args.results_md,
                            **{name: out / name for name in ("scale.csv", "scale.md", "scale.png")}}, {})
    except OutputError as exc:
        sys.stderr.write(f"bench_scale: error: {exc}\n")
        return 2
    jobs = [(f, n) for f, n in scale.sizes() if not args.quick or n <= 10_000 and not (f == "maze" and n > 8)]
    t0 = time.perf_counter()
    rows = scale.run_all(jobs, lambda msg: sys.stderr.write(f"[{time.perf_counter() - t0:6.1f}s] {msg}\n"))
    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=scale.COLUMNS, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(out / "scale.csv", buf.getvalue())
    table = scale.markdown(rows)
    write_atomic(out / "scale.md", table)
    scale.figure(rows, out / "scale.png")
    if args.results_md:
        results_page(Path(args.results_md), out, table, t0)
    print(f"{len(rows)} sizes in {time.perf_counter() - t0:.0f} s; {out / 'scale.md'}, {out / 'scale.png'}")
    return 0


END_TO_END = "## End to end on worlds that cannot be merged"
LONG_PATHS = ("### Long path files\n\n`validate.py --no-render` (both checkers on every segment, the blended "
              "execution, the report with every segment's record) in a process of its own per file, on the room map; "
              "the path is 100 m of 1 mm steps, a zigzag along a diagonal (no two steps in line).\n\n")


def end_to_end_section(table: str, t0: float) -> str:
    return (f"{END_TO_END}\n\nGenerated by `python scripts/bench_scale.py {' '.join(sys.argv[1:])}` in "
            f"{time.perf_counter() - t0:.0f} s on this machine, in one sitting: `run_sim --no-render` in a process of "
            "its own per run, each row the medians of its runs (`--repeats`, default 3, one after another), on dust (random 1 mm cubes at millimetre coordinates in a 10 x 10 x 3 m room, none of which "
            "merge) and on a room scanned as a noisy point cloud and voxelised at 3 cm (neighbouring voxels merge "
            "into runs); the rows marked (pictures) run with every picture (40 frames, GIF, MP4, plot, viewer). "
            "Each stage runs from its progress line to the next one's (0.1 s resolution): `setup` is "
            "start-up before the first line; reading and indexing are said only for large maps, and a stage not "
            "said is counted in the one before it; `execute` runs to the rendering or the process's end (blend, "
            "rollout, report), `render` to the end. "
            "Peak RSS is the run's own (its VmHWM at exit).\n\n" + table + "\n")


def results_page(target: Path, out: Path, table: str, t0: float) -> None:
    """docs/SCALE.md: the table, the figure, and the same free space cut into more boxes."""
    (target.parent / "figures").mkdir(parents=True, exist_ok=True)
    shutil.copy(out / "scale.png", target.parent / "figures" / "scale.png")
    same = scale.compare_markdown(scale.compare_splits(
        progress=lambda msg: sys.stderr.write(f"[{time.perf_counter() - t0:6.1f}s] same free space: {msg}\n")))
    kept = target.read_text().split(END_TO_END, 1) if target.exists() else [""]
    end_to_end = END_TO_END + kept[1] if len(kept) == 2 else ""   # --end-to-end's section stays
    write_atomic(target, f"# Scale\n\nGenerated by `python scripts/bench_scale.py {' '.join(sys.argv[1:])}` "
                         f"in {time.perf_counter() - t0:.0f} s; each size in a process of its own.\n\n{table}\n"
                         "![scale](figures/scale.png)\n\n"
                         "## The same free space cut into more boxes\n\n"
                         "`--compare-splits`: the maze and its splits planned in one sitting, interleaved "
                         "(5 rounds; A* once and Bi-RRT seeds 0-4 per round), each problem's index built "
                         "first as run_sim does. The planners' checker merges boxes whose union is a box, so "
                         "a split map is planned on the maze's own 20 boxes: the same lattice, the same "
                         "path, the same cost.\n\n" + same + "\n" + ("\n" + end_to_end if end_to_end else ""))


if __name__ == "__main__":
    sys.exit(main())
