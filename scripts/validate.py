#!/usr/bin/env python3
"""Validate anyone's path, or grade anyone's planner on a suite of problems.

  validate.py --map NAME_OR_FILE --path FILE [...]      one path: exit 0 valid, 1 invalid, 2 bad input
  validate.py --suite bundled|FILE.json --planner FILE.py:NAME [...]
                                                         exit 0 every problem valid, 1 otherwise
"""
from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
import time

os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from run_sim import _hard_exit  # noqa: E402
from sim.cli import Parser, add_flight_options, byte_count as _bytes, number as _number, scheduler_address  # noqa: E402


def parse_args(argv=None):
    from planners.problem import DEFAULT_CLEARANCE_M, DEFAULT_TIME_LIMIT_S
    from sim.run import EXECUTION_MODES, VIDEO_CHOICES
    from sim.motion.trajectory import Limits

    p = Parser(prog="validate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    one = p.add_argument_group("one path")
    one.add_argument("--map", help="bundled map name or map file")
    one.add_argument("--path", help="path file: CSV (header optional), whitespace text, .npy, or JSON "
                                    "(a list of triples, or an object with \"path\", e.g. a report.json)")
    one.add_argument("--start", nargs=3, type=_number, metavar=("X", "Y", "Z"),
                     help="default: the bundled scenario's, or the path's own first point for a map file")
    one.add_argument("--goal", nargs=3, type=_number, metavar=("X", "Y", "Z"),
                     help="default: the bundled scenario's, or the path's own last point for a map file")
    one.add_argument("--execution", choices=EXECUTION_MODES, default="blend", help="timing of a valid path")
    one.add_argument("--execute-anyway", action="store_true", help="execute an invalid path too (reports the first contact)")
    one.add_argument("--no-execute", action="store_true", help="judge only; no ruckig timing or rollout")
    one.add_argument("--no-render", action="store_true", help="skip frames, animations, viewer and plot")
    one.add_argument("--video", choices=VIDEO_CHOICES, default="both",
                     help="rollout animations: rollout.gif, rollout.mp4 (H.264) or both (default both)")
    one.add_argument("--report", help="report JSON path (default OUT/report.json)")
    one.add_argument("--v-max", type=_number, default=Limits.v_max, help="m/s")
    one.add_argument("--a-max", type=_number, default=Limits.a_max, help="m/s^2")
    one.add_argument("--j-max", type=_number, default=Limits.j_max, help="m/s^3")
    one.add_argument("--control-period", type=_number, default=0.01, help="s")
    add_flight_options(one)
    suite = p.add_argument_group("a planner on a suite")
    suite.add_argument("--suite", help="'bundled' (the seven maps) or a JSON list of {map, start, goal}")
    suite.add_argument("--planner", help="FILE.py:NAME or package.module:NAME (the course's interface)")
    suite.add_argument("--time-limit", type=_number, default=DEFAULT_TIME_LIMIT_S,
                       help=f"per problem, s (default {DEFAULT_TIME_LIMIT_S:g})")
    suite.add_argument("--memory-limit", type=_bytes, default=None, help="per problem, bytes (K/M/G; default 4G)")
    suite.add_argument("--seed", type=int, default=0, help="NumPy's global seed in the planner's process")
    suite.add_argument("--scheduler", type=scheduler_address, help="run the problems on a Dask scheduler, tcp://HOST:PORT")
    p.add_argument("--clearance", type=_number, default=None,
                   help=f"boxes are inflated by this, m (default 0 for --path: touching is a collision; "
                        f"{DEFAULT_CLEARANCE_M:g} for --suite, as for our planners; with --robot quadrotor the vehicle's "
                        f"radius plus its tracking margin)")
    p.add_argument("--goal-tolerance", type=_number, default=1e-6,
                   help="how far the last point may be from the goal, m (default 1e-6; the course's rule is 0.3162)")
    p.add_argument("--out", help="output directory (default runs/validate-<map>-<path>/ or runs/suite-<planner>/)")
    p.add_argument("-v", "--verbose", action="store_true", help="log what the library does (INFO level) on stderr")
    args = p.parse_args(argv)
    if (args.path is None) == (args.suite is None):
        p.error("give either --map and --path (one path) or --suite and --planner (a planner on a suite)")
    if args.suite is not None and (args.robot != "point" or args.vehicle or any(args.wind) or args.gust):
        p.error("--robot, --vehicle, --wind and --gust are for --path (a suite is judged by the point check)")
    if args.path is not None and args.map is None:
        p.error("--path needs --map")
    if args.suite is not None:
        if args.planner is None:
            p.error("--suite needs --planner FILE.py:NAME")
        if args.map is not None:
            p.error("--map is for --path; a suite names its own maps")
    elif args.planner is not None or args.scheduler is not None:
        p.error("--planner and --scheduler are for --suite (run_sim.py --planner runs a planner on one problem)")
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    t0 = time.perf_counter()

    def progress(msg: str) -> None:
        sys.stderr.write(f"[{time.perf_counter() - t0:6.1f}s] {msg}\n")
        sys.stderr.flush()

    stderr_fd = os.dup(2)

    def interrupted(signum, frame):
        _hard_exit(130, "validate: interrupted; no partial output was written\n", stderr_fd)

    signal.signal(signal.SIGTERM, interrupted)
    signal.signal(signal.SIGINT, interrupted)
    from planners.problem import InvalidProblem
    from sim.run import BadInput

    try:
        return _suite(args, progress) if args.suite else _one(args, progress)
    except (BadInput, InvalidProblem) as exc:
        sys.stderr.write(f"validate: error: {exc}\n")
        return 2
    except OSError as exc:   # e.g. a full disk while writing
        from run_sim import output_error

        sys.stderr.write(f"validate: error: {output_error(exc)}\n")
        return 1


def _one(args, progress) -> int:
    from sim.validate import ValidateOptions, validate

    opts = ValidateOptions(map=args.map, path=args.path, start=args.start, goal=args.goal,
                           clearance=args.clearance, robot=args.robot, vehicle=args.vehicle, wind=tuple(args.wind),
                           gust=args.gust, physics_hz=args.physics_rate, control_hz=args.control_rate,
                           seed=args.seed,
                           goal_tolerance=args.goal_tolerance, execution=args.execution,
                           execute=not args.no_execute, execute_anyway=args.execute_anyway,
                           render=not args.no_render, out=args.out, report=args.report, video=args.video,
                           v_max=args.v_max, a_max=args.a_max, j_max=args.j_max, period_s=args.control_period)
    report, code = validate(opts, progress)
    print(summary(report))
    return code


def summary(report: dict) -> str:
    n = len(report["segments"])
    lines = [f"{report['map']} / {report['path_file']}: {n} segment{'s' if n != 1 else ''}, "
             f"{report['length']:.4f} m; clearance {report['params']['clearance']:g} m"]
    bad = [s for s in report["segments"] if not s["free_exact"]]
    for s in bad[:5]:
        p = s["entry_point"]
        line = f" (map line {s['map_line']})" if s.get("map_line") else ""
        lines.append(f"  segment {s['index']}: enters block {s['block']}{line} at t = {s['entry_t']:.6g}, "
                     f"({p[0]:.6g}, {p[1]:.6g}, {p[2]:.6g}), {s['depth_m']:.3g} m deep; PyBullet: "
                     f"{'free (!)' if s['free_pybullet'] else 'blocked'}")
    if len(bad) > 5:
        lines.append(f"  ... {len(bad) - 5} more colliding segments (all in the report)")
    lines.append(f"  exact: {len(bad)} colliding; PyBullet rays: {report['ray_hits']} blocked")
    for w in report.get("warnings", [])[:3]:
        lines.append(f"  warning: {w}")
    e = report.get("execution")
    if e:
        contact = f", first contact at {e['first_contact_s']:.2f} s" if e.get("first_contact_s") is not None else ""
        lines.append(f"  execution ({e['mode']}): {e['duration_s']:.2f} s, {e['samples']} samples, "
                     f"{e['collisions']} blocked steps{contact}, min clearance {e['min_clearance']:.4g} m")
        if e.get("blend_note"):
            lines.append(f"  blend: {e['blend_note']}")
    if report["frames"]:
        lines.append(f"  rendered {len(report['frames'])} frames ({report['renderer']}), plot.png, viewer.html")
    lines.append(f"  report: {report['report_path']}")
    verdict = report["verdict"]
    if report["valid"] and e and e["collisions"]:
        verdict = f"INVALID: the path is free, but its execution has {e['collisions']} blocked steps"
    lines.append("  " + verdict)
    return "\n".join(lines)


def _suite(args, progress) -> int:
    from planners import registry
    from planners.problem import DEFAULT_CLEARANCE_M
    from sim.outputs import OutputError, check_dir
    from sim.run import BadInput
    from sim.suite import load_suite, run_suite, suite_table

    if not registry.entry(args.planner).external:   # raises UnknownPlanner for a bad spec
        raise BadInput(f"--planner {args.planner}: --suite grades a planner given as FILE.py:NAME")
    for name, v in (("--time-limit", args.time_limit), ("--goal-tolerance", args.goal_tolerance)):
        if not (math.isfinite(v) and v > 0 or (name == "--goal-tolerance" and v == 0)):
            raise BadInput(f"{name} must be > 0, got {v}")
    if args.clearance is not None and args.clearance < 0:
        raise BadInput(f"--clearance must be >= 0 m, got {args.clearance}")
    from planners.foreign import effective_memory_limit

    effective_memory_limit(args.memory_limit)   # a bad limit, or a ulimit -v too small: an InvalidProblem, exit 2
    problems = load_suite(args.suite)
    planner_stem = args.planner.rpartition(":")[0].rsplit("/", 1)[-1].removesuffix(".py")
    out = args.out or os.path.join("runs", f"suite-{planner_stem}-{args.planner.rpartition(':')[2]}")
    try:
        check_dir(out, "output directory (--out)")
    except OutputError as exc:
        raise BadInput(str(exc)) from None
    if args.scheduler:
        from sim.cli import check_scheduler

        problem = check_scheduler(args.scheduler)
        if problem:
            raise BadInput(problem)
    clearance = DEFAULT_CLEARANCE_M if args.clearance is None else args.clearance
    rows = run_suite(problems, args.planner, out, args.time_limit, clearance, args.goal_tolerance, args.memory_limit,
                     args.seed, args.scheduler, progress)
    table = suite_table(rows)
    from sim.outputs import write_atomic

    os.makedirs(out, exist_ok=True)
    write_atomic(os.path.join(out, "suite.md"), f"# {args.planner} on {args.suite}\n\n{table}\n")
    good = sum(r.get("exit") == 0 for r in rows)
    print(table)
    print(f"\n{good} of {len(rows)} problems valid; reports in {out}/<problem>/report.json, table in {out}/suite.md")
    return 0 if good == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
