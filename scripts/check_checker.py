#!/usr/bin/env python3
"""Test your segment-vs-box collision checker against the exact verdict on adversarial cases.

  check_checker.py FILE.py:FUNC [--signature segment-box|segment-boxes] [--returns collides|free]
                   [--cases N] [--seed S] [--report FILE]

FUNC(p0, p1, block) with block a length-9 row (segment-box), or FUNC(p0, p1, blocks) with (N, 9)
(segment-boxes); it runs in a child process. Exit 0 no false free, 1 some false free, 2 bad input.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from planners.foreign import SpecError, check_spec, effective_memory_limit  # noqa: E402
from planners.foreign.audit import AuditError, audit  # noqa: E402
from sim.cli import Parser  # noqa: E402
from sim.cli import byte_count as _bytes
from sim.cli import number as _number
from sim.outputs import OutputError, check_file, write_atomic  # noqa: E402


def parse_args(argv=None):
    p = Parser(prog="check_checker", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("function", help="FILE.py:FUNC or package.module:FUNC")
    p.add_argument("--signature", choices=("segment-box", "segment-boxes"), default="segment-box",
                   help="segment-box: FUNC(p0, p1, block), a length-9 row; segment-boxes: FUNC(p0, p1, blocks), (N, 9) "
                        "(default segment-box)")
    p.add_argument("--returns", choices=("collides", "free"), default=None,
                   help="what a true result means (default: 'free' when FUNC's name has 'free' in it, else 'collides')")
    p.add_argument("--cases", type=int, default=2000, help="about how many cases (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the generated cases (default 0)")
    p.add_argument("--time-limit", type=_number, default=120.0, help="for all the cases together, s (default 120)")
    p.add_argument("--memory-limit", type=_bytes, default=None, help="the child's, bytes (K/M/G; default 4G)")
    p.add_argument("--report", help="write the JSON report here")
    args = p.parse_args(argv)
    if not 1 <= args.cases <= 1_000_000:
        p.error(f"--cases must be from 1 to 1000000, got {args.cases}")
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    if args.time_limit <= 0:
        p.error("--time-limit must be > 0 s")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    returns = args.returns or ("free" if "free" in args.function.rpartition(":")[2].lower() else "collides")
    try:
        check_spec(args.function)
        memory, note = effective_memory_limit(args.memory_limit)
        if note:
            sys.stderr.write(f"check_checker: warning: {note}\n")
        if args.report:
            check_file(args.report, "report (--report)", make_parents=False)
            if os.path.realpath(args.report) == os.path.realpath(args.function.rpartition(":")[0]):
                raise SpecError(f"{args.report}: is the checker's own file; refusing to replace it with the report")
        report = audit(args.function, args.signature, returns, args.cases, args.seed, args.time_limit, memory)
    except (SpecError, AuditError, OutputError) as exc:
        sys.stderr.write(f"check_checker: error: {exc}\n")
        return 2
    print(text(report))
    if args.report:
        write_atomic(args.report, json.dumps(report, indent=1) + "\n")
    if report["false_free"]:
        return 1
    if "incomplete" in report:
        sys.stderr.write(f"check_checker: error: stopped after {report['cases']} of {report['cases_made']} cases "
                         f"({report['incomplete']}), none of them false free so far: raise --time-limit for a "
                         "verdict\n")
        return 2
    return 0


def text(report: dict) -> str:
    done = f" (stopped after {report['cases']} of {report['cases_made']}: {report['incomplete']})" \
        if "incomplete" in report else ""
    lines = [f"{report['function']} ({report['signature']}, true means {report['returns']}), seed {report['seed']}: "
             f"{report['cases']} cases{done}, {report['false_free']} false free (dangerous), "
             f"{report['false_blocked']} false blocked ({report['false_blocked_within_guard']} of them within 1e-9 m "
             f"of a box), {report['errors']} raised or returned no truth value", "",
             f"{'category':22} {'cases':>6} {'false free':>11} {'false blocked':>14}"]
    for cat, c in report["categories"].items():
        mark = "  <-- dangerous" if c["false_free"] else ""
        lines.append(f"{cat:22} {c['cases']:>6} {c['false_free']:>11} {c['false_blocked']:>14}{mark}")
    for cat, c in report["categories"].items():
        for ex in c["examples"]:
            lines.append(f"\n# {cat}: {ex['kind'].replace('_', ' ')}: it returned {ex['returned']}; {ex['where']}"
                         f"\n{ex['call']}")
    if report.get("hint"):
        lines.append(f"\nhint: {report['hint']}")
    verdict = "no false free" if not report["false_free"] else f"{report['false_free']} FALSE FREE"
    if "incomplete" in report:
        verdict += f" in the {report['cases']} cases answered before it was stopped"
    lines.append(f"\nverdict: {verdict}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
