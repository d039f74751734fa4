"""Validating anyone's path: the exact verdict, PyBullet's independent one, execution, pictures.

``validation_report`` gives every segment a verdict from both checkers (``planners.geometry.exact``
against the closed boxes inflated by the clearance, and ``sim.world.World`` ray tests against
the boxes themselves); ``validate`` is ``scripts/validate.py --path``: it reads a map and a path
file, judges the path, executes a valid one as ``run_sim`` does (or an invalid one with
``execute_anyway``, reporting the first contact), renders it with its colliding segments in
red, and writes one run's set of outputs.

How the two verdicts combine: the exact one decides. PyBullet's must agree with it within its
documented margin (``VALIDATOR_MARGIN_M``): a segment the exact test finds touching a box must
be blocked for PyBullet too, and a segment PyBullet blocks must pass within the margin of a box.
A disagreement beyond that is a reason of its own (one of the two checkers is wrong), so the
path is not called valid.
"""
from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import maps
from planners.geometry.exact import judge_path
from planners.geometry.polyline import norms
from maps.pathfile import PathFileError, load_path
from sim.motion.trajectory import Limits, TrajectoryError, check_limits
from sim.outputs import OutputError, Staging, check_dir, check_distinct, check_file
from sim.run import (
    EXECUTION_MODES,
    MAX_SAMPLES,
    VIDEO_CHOICES,
    BadInput,
    ExecutionRefused,
    OutputPlan,
    _finish_report,
    animation_files,
    flight_setup,
    flight_verdict,
    fly_execution,
    render_outputs,
    resolved_clearance,
    write_trajectory_csv,
)

log = logging.getLogger(__name__)

PREVIEW_SAMPLES = 400   # robot positions along an unexecuted path, for frames and viewer


@dataclass
class ValidateOptions:
    """``scripts/validate.py --path``'s options (lengths in metres, times in seconds)."""

    map: str
    path: str
    start: tuple | None = None
    goal: tuple | None = None
    clearance: float | None = None     # None: 0, or for a quadrotor its radius + tracking margin
    goal_tolerance: float = 1e-6
    execution: str = "blend"
    execute: bool = True
    execute_anyway: bool = False
    render: bool = True
    out: str | None = None
    report: str | None = None
    video: str = "both"
    v_max: float = Limits.v_max
    a_max: float = Limits.a_max
    j_max: float = Limits.j_max
    period_s: float = 0.01
    robot: str = "point"               # as run_sim's --robot and the flight options after it
    vehicle: str | None = None
    wind: tuple = (0.0, 0.0, 0.0)
    gust: float = 0.0
    physics_hz: float = 1000.0
    control_hz: float = 200.0
    seed: int | None = None            # the gusts'
    extra: dict = field(default_factory=dict)


def validation_report(world, world_map, path: np.ndarray, start, goal, clearance: float = 0.0,
                      goal_tolerance: float = 1e-6, judgement=None) -> dict:
    """Both checkers' verdict on every segment of ``path`` (K, 3), and the whole path's.
    ``judgement``: the exact one (``planners.geometry.exact.judge_path`` with the same arguments) when
    the caller already has it, so it is not computed twice.

    Keys as in docs/INTERFACE.md ("Validation"): ``valid``, ``reasons``, ``length``,
    ``segments`` (one dict each), ``colliding_segments``, ``first_collision``,
    ``outside_boundary``, ``start_error_m``, ``goal_error_m``, plus ``ray_hits`` (segments
    PyBullet blocks) and ``warnings``."""
    from sim.world import VALIDATOR_MARGIN_M

    path = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    j = judgement if judgement is not None else judge_path(world_map, path, start, goal, clearance, goal_tolerance)
    p0, p1 = (path[:-1], path[1:]) if len(path) > 1 else (path, path)
    rays = world.segments_free(p0, p1)
    lines = world_map.lines
    segments = []
    reasons = list(j.reasons)
    warnings = []
    disagree = []
    for v, a, b, ray_free in zip(j.segments, p0, p1, rays):
        seg = {"index": v.index, "p0": a.tolist(), "p1": b.tolist(), "free_exact": v.free,
               "free_pybullet": bool(ray_free), "clearance_m": _num(v.clearance_m)}
        if not v.free:
            seg.update(block=v.block, map_line=int(lines[v.block]) or None, entry_point=v.entry_point,
                       entry_t=v.entry_t, depth_m=v.depth_m, penetration_m=v.penetration_m)
        touches_box = v.clearance_m == 0.0
        if touches_box and ray_free:
            disagree.append(f"segment {v.index}: the exact test finds it touching block {v.block}, PyBullet's rays "
                            "find it free")
        elif not ray_free and v.clearance_m > VALIDATOR_MARGIN_M:
            disagree.append(f"segment {v.index}: PyBullet's rays block it, yet it passes {v.clearance_m:.3g} m from "
                            f"every box (beyond their {VALIDATOR_MARGIN_M:g} m margin)")
        elif not ray_free and v.free:
            warnings.append(f"segment {v.index} passes {v.clearance_m:.3g} m from a box, inside PyBullet's "
                            f"{VALIDATOR_MARGIN_M:g} m ray margin: PyBullet blocks it, the exact test does not")
        segments.append(seg)
    if disagree:
        reasons.append("the checkers disagree: " + "; ".join(disagree[:3])
                       + (f" (and {len(disagree) - 3} more)" if len(disagree) > 3 else ""))
    return {"valid": not reasons, "reasons": reasons, "length": j.length, "segments": segments,
            "colliding_segments": len(j.colliding), "first_collision": j.first_collision,
            "outside_boundary": j.outside_boundary, "start_error_m": j.start_error_m,
            "goal_error_m": j.goal_error_m, "ray_hits": int((~rays).sum()), "warnings": warnings}


def _num(x: float):
    """A JSON-safe number: None for infinity (no box at all)."""
    return float(x) if math.isfinite(x) else None


def verdict_line(val: dict) -> str:
    """``VALID: ...`` or ``INVALID: <first reason>`` (one line)."""
    if val["valid"]:
        n = len(val["segments"])
        c = [s["clearance_m"] for s in val["segments"] if s["clearance_m"] is not None]
        near = f", closest {min(c):.4g} m to a box" if c else ""
        return f"VALID: {n} segment{'s' if n != 1 else ''}, {val['length']:.4f} m, free of every box{near}"
    return "INVALID: " + val["reasons"][0] + (f" (+{len(val['reasons']) - 1} more reasons)" if len(val["reasons"]) > 1
                                              else "")


def bad_segments(val: dict) -> tuple[np.ndarray, np.ndarray]:
    """(colliding segments (S, 2, 3), their entry points (S, 3)) of a validation report."""
    bad = [s for s in val["segments"] if not s["free_exact"]]
    segs = np.array([[s["p0"], s["p1"]] for s in bad], dtype=float).reshape(-1, 2, 3)
    entries = np.array([s["entry_point"] for s in bad], dtype=float).reshape(-1, 3)
    return segs, entries


def preview(path: np.ndarray, v_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and positions along ``path`` at constant speed ``v_max``: a picture of an
    unexecuted path, not a motion."""
    path = np.asarray(path, dtype=float).reshape(-1, 3)
    if len(path) == 1:
        return np.zeros(1), path.copy()
    s = np.concatenate([[0.0], np.cumsum(norms(np.diff(path, axis=0)))])
    q = np.linspace(0.0, s[-1], PREVIEW_SAMPLES)
    pos = np.column_stack([np.interp(q, s, path[:, i]) for i in range(3)])
    return q / max(v_max, 1e-9), pos


def _prepare(opts: ValidateOptions):
    try:
        world_map = maps.load_map(opts.map)
    except maps.MapError as exc:
        raise BadInput(str(exc)) from None
    try:
        path = load_path(opts.path)
    except PathFileError as exc:
        raise BadInput(str(exc)) from None
    if (opts.start is None) != (opts.goal is None):
        raise BadInput("give both --start and --goal, or neither")
    if opts.start is not None:
        start, goal = np.array(opts.start, float), np.array(opts.goal, float)
    elif opts.map in maps.names():
        start, goal = maps.scenario(opts.map)
    else:
        start, goal = path[0].copy(), path[-1].copy()
    if opts.clearance is not None and not (math.isfinite(opts.clearance) and opts.clearance >= 0):
        raise BadInput(f"--clearance must be a finite number >= 0 m, got {opts.clearance}")
    setup = flight_setup(opts)   # also with --no-execute: a quadrotor's clearance is its own
    opts = dataclasses.replace(opts, clearance=resolved_clearance(opts, setup, point_default=0.0))
    for name, value in (("--clearance", opts.clearance), ("--goal-tolerance", opts.goal_tolerance)):
        if not (math.isfinite(value) and value >= 0):
            raise BadInput(f"{name} must be a finite number >= 0 m, got {value}")
    if not all(math.isfinite(v) for v in (*start, *goal)):
        raise BadInput("--start and --goal must be finite")
    if opts.execution not in EXECUTION_MODES:
        raise BadInput(f"--execution must be one of {', '.join(EXECUTION_MODES)}, got {opts.execution!r}")
    if opts.video not in VIDEO_CHOICES:
        raise BadInput(f"--video must be one of {', '.join(VIDEO_CHOICES)}, got {opts.video!r}")
    if not (math.isfinite(opts.period_s) and opts.period_s > 0):
        raise BadInput(f"--control-period must be > 0 s, got {opts.period_s}")
    limits = Limits(opts.v_max, opts.a_max, opts.j_max)
    try:
        check_limits(limits, path[0], path[-1], opts.period_s, MAX_SAMPLES)
    except (ValueError, TrajectoryError) as exc:
        raise BadInput(str(exc)) from None
    out = Path(opts.out) if opts.out else Path("runs") / f"validate-{world_map.name}-{Path(opts.path).stem}"
    report = Path(opts.report) if opts.report else out / "report.json"
    try:
        check_dir(out, "output directory (--out)")
        flying = opts.execute and opts.robot == "quadrotor"
        for name in ["trajectory.csv"] + (["flight.csv"] if flying else []) + \
                (["plot.png", "viewer.html"] + animation_files(opts.video) if opts.render else []):
            check_file(out / name)
        check_file(report, "report (--report)" if opts.report else "report")
        written = {"report (--report)" if opts.report else "report": report, "trajectory CSV": out / "trajectory.csv"}
        if flying:
            written["flight CSV"] = out / "flight.csv"
        if opts.render:
            written.update({name: out / name for name in ["plot.png", "viewer.html"] + animation_files(opts.video)})
        check_distinct(written, {"map file": opts.map, "path file": opts.path})
    except OutputError as exc:
        raise BadInput(str(exc)) from None
    return opts, world_map, path, start, goal, limits, out, report, setup


def validate(opts: ValidateOptions, progress=None) -> tuple[dict, int]:
    """``validate.py --path``: returns (report, exit status 0 valid or 1 invalid); raises BadInput."""
    from sim.world import World

    opts, world_map, path, start, goal, limits, out, report_path, setup = _prepare(opts)
    progress = progress or (lambda msg: None)
    report = {"map": world_map.name, "path_file": str(opts.path), "start": start.tolist(), "goal": goal.tolist(),
              "params": {"clearance": opts.clearance, "goal_tolerance": opts.goal_tolerance,
                         "execution": opts.execution}, "path": path.tolist()}
    staging = Staging(out, inputs=(opts.map, opts.path, opts.vehicle),
                      externals=(report_path,) if opts.report else ())
    with staging, World(world_map, progress) as world:
        progress(f"checking {max(len(path) - 1, 1)} segments exactly and with PyBullet ray tests ...")
        val = validation_report(world, world_map, path, start, goal, opts.clearance, opts.goal_tolerance)
        report.update(val)
        report["verdict"] = verdict_line(val)
        report["execution"] = None
        ok = val["valid"]
        run_it = opts.execute and (ok or opts.execute_anyway)
        flight = None
        times, positions = preview(path, limits.v_max)
        if run_it:
            progress(f"timing the path with ruckig ({opts.execution}) and executing it ...")
            try:
                rollout, info = _execute(opts, world, world_map, path, limits, valid=ok)
            except ExecutionRefused as exc:
                report["execution_refused"] = str(exc)
                report["verdict"] += f"; NOT EXECUTED: {exc}"
                ok, run_it = False, False
            else:
                report["execution"] = {**rollout.report(), **info}
                report["execution"]["first_contact_s"] = (float(rollout.blocked_times.min())
                                                          if len(rollout.blocked_times) else None)
                ok = ok and rollout.collisions == 0
                write_trajectory_csv(staging.path("trajectory.csv"), rollout.times, rollout.positions)
                times, positions = rollout.times, rollout.positions
                try:
                    flight = fly_execution(setup, world_map, opts.clearance, rollout, report, staging, progress)
                except ExecutionRefused as exc:
                    report["execution_refused"] = str(exc)
                    report["verdict"] += f"; NOT FLOWN: {exc}"
                    flight, ok = None, False
                if flight is not None:
                    ok = ok and not flight.failed
                    report["verdict"] += "; " + flight_verdict(flight.report)
        report["renderer"], report["frames"] = "none", []
        if opts.render:
            segs, entries = bad_segments(val)
            report.update(render_outputs(world, world_map, start, goal, path, times, positions, staging, progress,
                                         opts.video, bad_segments=segs, marks=entries, executed=run_it,
                                         flight=flight))
        return _finish_report(report, OutputPlan(out, report_path, report_in_out=not opts.report), staging, ok)


def _execute(opts: ValidateOptions, world, world_map, path, limits, valid: bool):
    """Time and execute the path as run_sim does; an invalid one (``--execute-anyway``) is run
    rest-to-rest when no blend can be certified around its boxes."""
    from planners.collision import BoxChecker
    from sim.run import _time_and_execute

    checker = BoxChecker(world_map, opts.clearance)   # a single point is timed rest-to-rest there
    try:
        rollout, info = _time_and_execute(opts, world, checker, path, limits)
        mode = opts.execution
    except (BadInput, TrajectoryError, ValueError):
        if valid or opts.execution == "stop":
            raise
        rollout, info = _time_and_execute(dataclasses.replace(opts, execution="stop"), world, checker, path, limits)
        mode = "stop"
    return rollout, {"mode": mode, **info}
