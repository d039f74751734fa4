#!/usr/bin/env python3
"""Benchmark sweep over maps x planners x weights x resolutions x seeds, with peers side by side.

Writes DIR/results.csv (row by row), DIR/summary.md and figures DIR/*.png. Exit 2 on bad input.
"""
from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from tqdm import tqdm  # noqa: E402

import maps  # noqa: E402
from planners import registry  # noqa: E402
from planners.foreign import absolute_spec  # noqa: E402
from planners.peers import available  # noqa: E402
from planners.problem import DEFAULT_CLEARANCE_M, DEFAULT_TIME_LIMIT_S  # noqa: E402
from planners.registry import UnknownPlanner, entry  # noqa: E402
from sim import bench  # noqa: E402
from sim.bench.execution import execution_rows, execution_table  # noqa: E402
from sim.cli import Parser, check_scheduler, count, number, positive, scheduler_address  # noqa: E402
from sim.options import BadInput, RunOptions  # noqa: E402
from sim.outputs import OutputError, check_dir, check_distinct, check_file, write_atomic  # noqa: E402
from sim.stages.load import load_run  # noqa: E402


def _list(kind):
    def parse(text: str):
        items = [t.strip() for t in text.split(",") if t.strip()]
        if not items:
            raise argparse.ArgumentTypeError("empty list")
        if kind is float:
            try:
                values = [float(t) for t in items]
            except ValueError:
                raise argparse.ArgumentTypeError(f"{text!r} is not a list of numbers") from None
            if not all(math.isfinite(v) for v in values):
                raise argparse.ArgumentTypeError(f"{text!r} has a non-finite number")
            return values
        return items
    return parse


def parse_args(argv=None):
    bitstar_s = entry("ompl_bitstar").overrides["time_budget_s"]
    p = Parser(prog="benchmark", description=__doc__)
    p.add_argument("--maps", type=_list(str), default=None, help="comma list (default: the seven bundled maps)")
    p.add_argument("--planners", type=_list(str), default=["astar", "birrt"],
                   help="comma list of registered planners and your own as FILE.py:NAME (default astar,birrt)")
    p.add_argument("--weights", type=_list(float), default=[1.0, 2.0, 5.0],
                   help="A* weights, comma list (default 1,2,5)")
    p.add_argument("--resolutions", type=_list(float), default=[0.1],
                   help="A* lattice spacings in m, comma list (default 0.1)")
    p.add_argument("--runs", type=count(1, 100_000), default=5, help="seeds (and timing repeats) per configuration")
    p.add_argument("--peers", type=_list(str), default=None,
                   help="comma list of ompl,skimage (default: those installed); 'none' for none")
    cores = os.cpu_count() or 1
    p.add_argument("--jobs", type=count(1, cores), default=1,
                   help=f"local worker processes, at most the {cores} cores (default 1: timings stay clean)")
    p.add_argument("--scheduler", type=scheduler_address, default=None,
                   help="address of a Dask distributed scheduler, tcp://HOST:PORT")
    p.add_argument("--time-limit", type=positive, default=DEFAULT_TIME_LIMIT_S, help="planning budget per run, s")
    p.add_argument("--clearance", type=number, default=DEFAULT_CLEARANCE_M, help="distance kept from boxes, m")
    p.add_argument("--bitstar-time", type=positive, default=bitstar_s,
                   help=f"BIT* time budget in s (default {bitstar_s:g})")
    p.add_argument("--raw", action="store_true",
                   help="also run our planners without post-processing (astar_raw, birrt_raw)")
    p.add_argument("--no-execution", action="store_true",
                   help="skip the execution table (rest-to-rest vs blended timing of our planners' paths)")
    p.add_argument("--execution-seeds", type=count(1, 1000), default=5,
                   help="seeds 0 .. N-1 of the seeded planners in the execution table (default 5)")
    p.add_argument("--out", default="runs/benchmark",
                   help="output directory: results.csv, summary.md, figures (default runs/benchmark)")
    p.add_argument("--results-md", default=None, help="also write this Markdown results page (e.g. docs/RESULTS.md)")
    return p.parse_args(argv)


def validate(args):
    """Everything checked before any run: exit 2 with one line (SystemExit) otherwise."""
    for why in (_values(args), _problems(args), _outputs(args), _peers(args)):
        if why:
            raise SystemExit(_bad(why))
    if args.scheduler:
        if (problem := check_scheduler(args.scheduler)):
            raise SystemExit(_bad(problem))
        args.planners = [absolute_spec(p) if entry(p).external else p for p in args.planners]


def _values(args) -> str | None:
    args.maps = args.maps or maps.names()
    for m in args.maps:
        try:
            maps.load_map(m)
        except maps.MapError as exc:
            return str(exc)
        if m not in maps.names():
            return f"{m}: map files need a start and goal; the benchmark takes bundled maps"
    for pl in args.planners:
        try:
            entry(pl)
        except UnknownPlanner as exc:
            return str(exc)
    if any(w < 1 for w in args.weights):
        return "weights must be >= 1"
    if any(r <= 0 for r in args.resolutions):
        return "resolutions must be > 0"
    if args.runs < 1 or args.jobs < 1 or args.execution_seeds < 1:
        return "--runs, --jobs and --execution-seeds must be >= 1"
    if not (args.time_limit > 0 and args.bitstar_time > 0 and args.clearance >= 0):
        return "--time-limit and --bitstar-time must be > 0, --clearance >= 0"
    if not args.out.strip():
        return "--out must not be an empty path"
    return None


def _problems(args) -> str | None:
    """The same checks as run_sim's, for every map and planner, before any run."""
    for m in args.maps:
        for planner in args.planners:
            try:
                load_run(RunOptions(map=m, planner=planner, time_limit_s=args.time_limit, clearance=args.clearance,
                                    planner_options={"weight": min(args.weights), "resolution": min(args.resolutions)},
                                    render=False, execute=False, write_report=False))
            except BadInput as exc:
                return f"{m}: {exc}" if not str(exc).startswith(m) else str(exc)
    return None


def _outputs(args) -> str | None:
    try:
        out = check_dir(args.out, "output directory (--out)")
        for name in ("results.csv", "summary.md"):
            check_file(out / name)
        if args.results_md:
            check_file(args.results_md, "results page (--results-md)")
            check_distinct({"results page (--results-md)": args.results_md,
                            **{name: out / name for name in ("results.csv", "summary.md", "execution.md")}}, {})
    except OutputError as exc:
        return str(exc)
    return None


def _peers(args) -> str | None:
    have = available()
    if args.peers is None:
        args.peers = [p for p, ok in have.items() if ok]
    elif args.peers == ["none"]:
        args.peers = []
    for peer in args.peers:
        if peer not in have:
            return f"unknown peer {peer!r} (ompl, skimage)"
        if not have[peer]:
            return f"peer {peer} is not installed: pip install -e '.[peers]'"
    return None


def _bad(msg: str) -> int:
    sys.stderr.write(f"benchmark: error: {msg}\n")
    return 2


def make_executor(args):
    if args.scheduler:
        from distributed import Client  # the optional [cluster] package

        client = Client(args.scheduler)
        return client.get_executor(), client
    return ProcessPoolExecutor(max_workers=args.jobs, initializer=bench.worker_init), None


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _tables(args, rows, out: Path, t0: float) -> list:
    """summary.md, the figures, the execution table and the results page from the sweep's rows;
    returns the figures' paths."""
    summary = bench.summarize(rows)
    table = bench.summary_markdown(summary)
    write_atomic(out / "summary.md", f"# Benchmark summary\n\n{len(rows)} runs in {time.time() - t0:.0f} s on "
                                     f"{bench.machine_description()}.\n\n{table}")
    figs = bench.figures(rows, out)
    if not args.no_execution:
        ours = [p for p in args.planners if p in registry.bases()]
        sys.stderr.write(f"benchmark: execution table for {', '.join(ours)} ...\n")
        seeds = tuple(range(args.execution_seeds))
        exe = execution_table(execution_rows(args.maps, ours, seeds=seeds)) if ours else ""
        if exe:
            write_atomic(out / "execution.md", "# Execution: rest-to-rest vs blended\n\n" + exe + "\n")
            table += (f"\n## Execution: rest-to-rest vs blended (seeded planners: seeds 0-{seeds[-1]})\n\n"
                      + exe + "\n\ntoppra: the same blended geometry timed by toppra under v and a limits only "
                      "(no jerk limit), a reference; '-' where toppra is not installed or finds no parametrisation.\n")
    if args.results_md:
        bench.results_page(Path(args.results_md), "python scripts/benchmark.py " + " ".join(sys.argv[1:]), table, figs,
                           len(rows), time.time() - t0)
    return figs


def main(argv=None) -> int:
    args = parse_args(argv)
    signal.signal(signal.SIGTERM, _interrupt)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    validate(args)
    out = Path(args.out)
    jobs = bench.make_jobs(args.maps, args.planners, args.weights, args.resolutions, args.runs, args.peers,
                           args.time_limit, args.clearance, args.bitstar_time, raw=args.raw)
    sink = bench.CsvSink(out / "results.csv")
    executor, client = make_executor(args)
    bar = tqdm(total=len(jobs), unit="run", file=sys.stderr, dynamic_ncols=True)
    t0 = time.time()
    try:
        def progress(row):
            bar.set_postfix_str(f"{row['map']} {row['planner']} {row['status']}", refresh=False)
            bar.update(1)
        rows = bench.sweep(jobs, sink, executor, progress)
    except KeyboardInterrupt:
        bar.close()
        sink.close()
        sys.stderr.write(f"benchmark: interrupted; the finished runs are in {out / 'results.csv'}\n")
        executor.shutdown(wait=False, cancel_futures=True)
        return 130
    finally:
        bar.close()
        sink.close()
    executor.shutdown()
    if client is not None:
        client.close()
    try:
        figs = _tables(args, rows, out, t0)
    except KeyboardInterrupt:   # Ctrl-C while tables and figures are made: the rows stay
        sys.stderr.write(f"benchmark: interrupted after the sweep; all {len(rows)} runs are in {out / 'results.csv'}\n")
        return 130
    print(f"{len(rows)} runs; results in {out / 'results.csv'}, summary in {out / 'summary.md'}, "
          f"{len(figs)} figures in {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
