#!/usr/bin/env python3
"""Plan, verify, execute and render one problem headless. Exit 0 ok, 1 failed, 2 bad input."""
from __future__ import annotations

import os
import sys

os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from planners import registry  # noqa: E402
from sim import cli  # noqa: E402
from sim.options import CLEARANCE_HELP, RunOptions, from_args  # noqa: E402
from sim.run import run  # noqa: E402
from sim.stages.report import run_summary  # noqa: E402


def parse_args(argv=None):
    p = cli.Parser(prog="run_sim", description=__doc__)
    p.add_argument("--map", required=True, help="bundled map name or path to a map file")
    p.add_argument("--planner", default="astar",
                   help="one of " + ", ".join(registry.names()) + " (default astar), or your own planner as "
                        "FILE.py:NAME or package.module:NAME (the course's interface; run in a child process)")
    cli.add_planner_options(p)
    cli.add_options(p, RunOptions, helps={"clearance": CLEARANCE_HELP["run"],
                                          "out": "output directory (default runs/<map>-<planner>/)"})
    cli.add_verbose(p)
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    opts = from_args(RunOptions, args, map=args.map, planner=args.planner, planner_options=cli.planner_options(args))
    code, text = cli.run_script("run_sim", lambda progress: _run(opts, progress), verbose=args.verbose)
    if text:
        print(text)
    return code


def _run(opts: RunOptions, progress) -> tuple[int, str]:
    report, status = run(opts, progress)
    return status, run_summary(report, status)


if __name__ == "__main__":
    cli.leave(main())
