#!/usr/bin/env python3
"""Validate anyone's path, or grade anyone's planner on a suite of problems.

  validate.py --map NAME_OR_FILE --path FILE [...]      one path: exit 0 valid, 1 invalid, 2 bad input
  validate.py --suite bundled|FILE.json --planner FILE.py:NAME [...]
                                                         exit 0 every problem valid, 1 otherwise
"""
from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from planners.problem import DEFAULT_TIME_LIMIT_S  # noqa: E402
from sim import cli  # noqa: E402
from sim.options import CLEARANCE_HELP, ValidateOptions, from_args, options_of  # noqa: E402
from sim.stages.report import path_summary  # noqa: E402
from sim.suite import SuiteRun, grade  # noqa: E402
from sim.validate import validate  # noqa: E402

SHARED = ("clearance", "goal_tolerance_m", "out", "seed", "shorten")   # options of both forms, given at the top


def parse_args(argv=None):
    p = cli.Parser(prog="validate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    one = p.add_argument_group("one path")
    one.add_argument("--map", help="bundled map name or map file")
    one.add_argument("--path", help=ValidateOptions.__dataclass_fields__["path"].metadata["option"].help)
    one.add_argument("--no-execute", action="store_true", help="judge only; no ruckig timing or rollout")
    cli.add_options(one, ValidateOptions, skip=SHARED,
                    helps={"start": "default: the bundled scenario's, or the path's own first point for a map file",
                           "goal": "default: the bundled scenario's, or the path's own last point for a map file"})
    suite = p.add_argument_group("a planner on a suite")
    suite.add_argument("--suite", help="'bundled' (the seven maps) or a JSON list of {map, start, goal}")
    suite.add_argument("--planner", help="FILE.py:NAME or package.module:NAME (the course's interface)")
    suite.add_argument("--time-limit", type=cli.number, default=DEFAULT_TIME_LIMIT_S,
                       help=f"per problem, s (default {DEFAULT_TIME_LIMIT_S:g})")
    suite.add_argument("--memory-limit", type=cli.byte_count, default=None,
                       help="per problem, bytes, for the planner and everything it starts (K/M/G; default 4G)")
    suite.add_argument("--scheduler", type=cli.scheduler_address,
                       help="run the problems on a Dask scheduler, tcp://HOST:PORT")
    cli.add_options(p, ValidateOptions, skip=[n for n, _o, _d in options_of(ValidateOptions) if n not in SHARED],
                    helps={"clearance": CLEARANCE_HELP["validate"],
                           "out": "output directory (default runs/validate-<map>-<path>/ or runs/suite-<planner>/)",
                           "seed": "NumPy's global seed in the planner's process (--suite), the gusts' (--path); "
                                   "default 0"},
                    defaults={"seed": 0})
    cli.add_verbose(p)
    args = p.parse_args(argv)
    _check_form(p, args)
    return args


def _check_form(p, args) -> None:
    """One form or the other, with only its own options."""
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


def main(argv=None) -> int:
    args = parse_args(argv)
    work = _suite(args) if args.suite else _one(args)
    code, text = cli.run_script("validate", work, verbose=args.verbose)
    if text:
        print(text)
    return code


def _one(args):
    opts = from_args(ValidateOptions, args, map=args.map, path=args.path, execute=not args.no_execute)

    def work(progress):
        report, code = validate(opts, progress)
        return code, path_summary(report)
    return work


def _suite(args):
    run = SuiteRun(args.suite, args.planner, args.out, args.time_limit, args.clearance, args.goal_tolerance,
                   args.memory_limit, args.seed, args.scheduler, args.shorten)
    return lambda progress: grade(run, progress)


if __name__ == "__main__":
    cli.leave(main())
