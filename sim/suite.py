"""Grading a user's planner on a suite of problems (``scripts/validate.py --suite``).

A suite is ``bundled`` (the seven maps with their scenarios) or a JSON file: a list (or an
object with ``"problems"``) of ``{"map": NAME_OR_FILE, "start": [x, y, z], "goal": [x, y, z],
"name": optional}``; relative map paths are taken from the JSON file's folder. Each problem is
one ``sim.run.run`` of the planner (each in its own child process), executed but not rendered,
its report in ``OUT/<name>/report.json``. The problems run one after another, or on a Dask
cluster (``scheduler``), where each is one task.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import maps
from maps.bundled import BEST_KNOWN_M
from maps.files import UserFileError, parse_json, read_user_text
from planners import registry
from planners.foreign import absolute_spec, effective_memory_limit, wait_time
from planners.problem import DEFAULT_CLEARANCE_M
from sim.cli import check_scheduler
from sim.options import BadInput, RunOptions
from sim.outputs import OutputError, check_dir, write_atomic
from sim.run import run
from sim.stages.shorten import ShortenFailed, checked_shorten, csv_text

MAX_SUITE_BYTES = 16 * 1024 ** 2
EXECUTION_ALLOWANCE_S = 600.0   # verifying and executing one problem's path, beyond its planning


@dataclass(frozen=True)
class SuiteProblem:
    name: str
    map: str
    start: tuple | None   # None: the bundled scenario
    goal: tuple | None


def load_suite(which: str) -> list[SuiteProblem]:
    """The problems of ``bundled`` or of a suite JSON file; raises BadInput (one line)."""
    if which == "bundled":
        return [SuiteProblem(n, n, None, None) for n in maps.names()]
    p = Path(which)
    if not p.exists() and not p.is_symlink():
        raise BadInput(f"{which}: no such suite file (or say --suite bundled)")
    try:
        doc = parse_json(read_user_text(p, MAX_SUITE_BYTES, "suite file"), which)
    except UserFileError as exc:
        raise BadInput(str(exc)) from None
    items = doc.get("problems") if isinstance(doc, dict) else doc
    if not isinstance(items, list) or not items:
        raise BadInput(f"{which}: a suite is a non-empty list of {{\"map\", \"start\", \"goal\"}} objects")
    out, seen = [], set()
    for k, item in enumerate(items):
        if not isinstance(item, dict) or "map" not in item:
            raise BadInput(f"{which}: problem {k} needs a \"map\"")
        if not isinstance(item["map"], str) or not item["map"].strip():
            raise BadInput(f"{which}: problem {k}: \"map\" must be a bundled map's name or a map file's path")
        m = item["map"]
        if m not in maps.names():   # absolute: a worker may run in another directory
            m = os.path.abspath(p.parent / m)
        start, goal = item.get("start"), item.get("goal")
        for key, v in (("start", start), ("goal", goal)):
            if v is not None and not (isinstance(v, list) and len(v) == 3
                                      and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                              and math.isfinite(x) for x in v)):
                raise BadInput(f"{which}: problem {k}: {key} must be 3 finite numbers")
        if (start is None) != (goal is None) or (start is None and m not in maps.names()):
            raise BadInput(f"{which}: problem {k}: give both start and goal (only bundled maps have defaults)")
        name = safe_name(item.get("name") or Path(m).stem, f"problem-{k}")
        base, i = name, 2
        while name in seen:
            name, i = f"{base}-{i}", i + 1
        seen.add(name)
        out.append(SuiteProblem(name, m, tuple(start) if start else None, tuple(goal) if goal else None))
    return out


def safe_name(value, fallback: str) -> str:
    """A problem's name as one directory name inside the suite's output: letters, digits, ``_``,
    ``-`` and ``.``, not starting with a dot (so never ``.`` or ``..``), at most 100 characters."""
    name = re.sub(r"[^\w.-]+", "_", str(value))[:100].lstrip(".")
    return name or fallback


def run_problem(problem: SuiteProblem, planner: str, out_dir: str, time_limit_s: float, clearance: float,
                goal_tolerance_m: float, memory_limit_bytes: int | None, seed: int, shorten: str | None = None) -> dict:
    """One problem: a row of the suite's table (runs wherever it is called: here or a Dask worker);
    ``shorten``: a valid path is also written taut in its own corridor as this CSV in the
    problem's folder (``shortened``: its length, m)."""
    opts = RunOptions(map=problem.map, start=problem.start, goal=problem.goal, planner=planner, seed=seed,
                      time_limit_s=time_limit_s, clearance=clearance, goal_tolerance_m=goal_tolerance_m,
                      planner_options={"memory-limit": memory_limit_bytes}, out=str(Path(out_dir) / problem.name),
                      render=False)
    row = {"problem": problem.name, "map": problem.map}
    try:
        report, code = run(opts)
    except BadInput as exc:
        row.update(status="bad input", verdict=str(exc), exit=2)
        return row
    e = report.get("execution") or {}
    verdict = report.get("verdict") or (f"{report['status']}: {report['message']}" if report.get("message") else "")
    if code == 0:
        verdict = "valid, executed without collision"
    elif report["status"] == "solved" and e.get("collisions"):
        verdict = f"execution: {e['collisions']} blocked steps"
    best = BEST_KNOWN_M.get(problem.map) if problem.start is None else None
    row.update(status=report["status"], verdict=verdict, exit=code,
               length=report["length"] if len(report.get("path", [])) else None,
               best=best, plan_time_s=report["plan_time_s"], executed_s=e.get("duration_s"),
               report=report.get("report_path"))
    if shorten is not None:
        row["shortened"] = _shortened(problem, report, opts, shorten) if code == 0 else None
    return row


def _shortened(problem: SuiteProblem, report: dict, opts: RunOptions, name: str) -> float | None:
    """A valid problem's path, taut in its own corridor, as ``name`` in its folder: its length (m)."""
    path = np.asarray(report["path"], dtype=float)
    try:
        short, st = checked_shorten(maps.load_map(problem.map), path, path[0], path[-1], opts.clearance,
                                    opts.goal_tolerance_m)
    except ShortenFailed:
        return None   # never happens; a path we cannot re-check is not written
    write_atomic(Path(opts.out) / name, csv_text(short))
    return st["length_after_m"]


def run_suite(problems: list[SuiteProblem], planner: str, out_dir: str, time_limit_s: float, clearance: float,
              goal_tolerance_m: float, memory_limit_bytes: int | None, seed: int = 0, scheduler: str | None = None,
              progress=None, shorten: str | None = None) -> list[dict]:
    """Every problem's row, in the suite's order; on a Dask scheduler when ``scheduler`` is given."""
    args = (planner, str(Path(out_dir).resolve()), time_limit_s, clearance, goal_tolerance_m, memory_limit_bytes, seed,
            shorten)
    if scheduler is None:
        rows = []
        for p in problems:
            if progress is not None:
                progress(f"{p.name}: planning with {planner} ...")
            rows.append(run_problem(p, *args))
        return rows
    from distributed import Client, as_completed  # the optional [cluster] package

    args = (absolute_spec(planner),) + args[1:]   # the workers may run elsewhere in the file system
    each_s = wait_time(time_limit_s) + EXECUTION_ALLOWANCE_S   # the longest one problem can take
    done: dict = {}
    with Client(scheduler, timeout=10) as client:
        threads = max(1, sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values()))
        stall_s = each_s * math.ceil(len(problems) / threads)
        futures = {client.submit(run_problem, p, *args, pure=False): p for p in problems}
        pending = as_completed(futures, timeout=stall_s)
        try:
            for fut in pending:
                p = futures[fut]
                try:
                    row = fut.result()
                except Exception as exc:  # noqa: BLE001 - a task that died on its worker is its row, not our crash
                    row = {"problem": p.name, "map": p.map, "status": "error", "exit": 1,
                           "verdict": f"the task failed on its worker: {type(exc).__name__}: {str(exc)[:120]}"}
                done[p.name] = row
                if progress is not None:
                    progress(f"{row['problem']}: {row['status']}")
        except TimeoutError:   # the suite took longer than its problems can: workers gone or stuck
            for fut, p in futures.items():
                if p.name not in done:
                    fut.cancel()
                    done[p.name] = {"problem": p.name, "map": p.map, "status": "error", "exit": 1,
                                    "verdict": f"no worker finished it within {stall_s:.0f} s"}
    return [done[p.name] for p in problems]


VERDICT_CHARS = 110   # a verdict's width in the table (the whole of it is in the problem's report)


def clip_words(text: str, width: int) -> str:
    """``text`` cut at a word boundary to at most ``width`` characters, "…" marking the cut."""
    if len(text) <= width:
        return text
    cut = text.rfind(" ", 0, width - 1)
    return text[:cut if cut > width // 2 else width - 1].rstrip(" ,;") + "…"


def suite_table(rows: list[dict]) -> str:
    """A Markdown table of the suite's rows."""
    def num(v, fmt):
        return "–" if v is None else format(v, fmt)

    short = any("shortened" in r for r in rows)
    extra = " shortened m |" if short else ""
    head = f"| problem | status | verdict | length m | × best known | plan time s | executed s |{extra}\n" \
           + "| --- " * (7 + short) + "|"
    lines = [head]
    for r in rows:
        ratio = r["length"] / r["best"] if r.get("length") and r.get("best") and r["status"] == "solved" else None
        verdict = clip_words(str(r.get("verdict", "")).replace("|", "/"), VERDICT_CHARS)
        lines.append(f"| {r['problem']} | {r['status']} | {verdict} | {num(r.get('length'), '.3f')} | "
                     f"{num(ratio, '.3f')} | {num(r.get('plan_time_s'), '.4f')} | {num(r.get('executed_s'), '.2f')} |"
                     + (f" {num(r.get('shortened'), '.3f')} |" if short else ""))
    return "\n".join(lines)


@dataclass(frozen=True)
class SuiteRun:
    """``validate.py --suite``: the suite (``bundled`` or a file), the planner (``FILE.py:NAME``),
    the output directory (None: ``runs/suite-<planner>``) and each problem's limits."""

    suite: str
    planner: str
    out: str | None = None
    time_limit_s: float = 60.0
    clearance: float | None = None
    goal_tolerance_m: float = 1e-6
    memory_limit_bytes: int | None = None
    seed: int = 0
    scheduler: str | None = None
    shorten: str | None = None


def grade(s: SuiteRun, progress=None) -> tuple[int, str]:
    """Run the planner on every problem of the suite: (exit status 0 when every problem is
    valid, else 1; the table and where the reports are). Checks everything first (BadInput)."""
    if not registry.entry(s.planner).external:   # raises UnknownPlanner for a bad spec
        raise BadInput(f"--planner {s.planner}: --suite grades a planner given as FILE.py:NAME")
    if not (math.isfinite(s.time_limit_s) and s.time_limit_s > 0):
        raise BadInput(f"--time-limit must be > 0, got {s.time_limit_s}")
    if not (math.isfinite(s.goal_tolerance_m) and s.goal_tolerance_m >= 0):
        raise BadInput(f"--goal-tolerance must be >= 0 m, got {s.goal_tolerance_m}")
    if s.clearance is not None and s.clearance < 0:
        raise BadInput(f"--clearance must be >= 0 m, got {s.clearance}")
    effective_memory_limit(s.memory_limit_bytes)   # a bad limit, or a ulimit -v too small: InvalidProblem
    if s.shorten is not None and (safe_name(s.shorten, "") != s.shorten or s.shorten in ("report.json",
                                                                                         "trajectory.csv")):
        raise BadInput(f"--shorten {s.shorten!r}: with --suite, a file name for each problem's folder "
                       "(letters, digits, _ - .; not report.json or trajectory.csv)")
    problems = load_suite(s.suite)
    stem = s.planner.rpartition(":")[0].rsplit("/", 1)[-1].removesuffix(".py")
    out = s.out or os.path.join("runs", f"suite-{stem}-{s.planner.rpartition(':')[2]}")
    try:
        check_dir(out, "output directory (--out)")
    except OutputError as exc:
        raise BadInput(str(exc)) from None
    if s.scheduler and (problem := check_scheduler(s.scheduler)):
        raise BadInput(problem)
    clearance = DEFAULT_CLEARANCE_M if s.clearance is None else s.clearance
    rows = run_suite(problems, s.planner, out, s.time_limit_s, clearance, s.goal_tolerance_m, s.memory_limit_bytes,
                     s.seed, s.scheduler, progress, s.shorten)
    table = suite_table(rows)
    os.makedirs(out, exist_ok=True)
    write_atomic(os.path.join(out, "suite.md"), f"# {s.planner} on {s.suite}\n\n{table}\n")
    good = sum(r.get("exit") == 0 for r in rows)
    text = f"{table}\n\n{good} of {len(rows)} problems valid; reports in {out}/<problem>/report.json, table in {out}/suite.md"
    return (0 if good == len(rows) else 1), text

