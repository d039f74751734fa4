"""The plan -> verify -> execute -> render pipeline behind ``scripts/run_sim.py`` and the benchmark."""
from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import numbers
import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import maps
from planners import registry
from planners.collision import segments_free
from planners.foreign import SpecError, check_memory_limit, effective_memory_limit
from planners.geometry.polyline import path_length
from planners.geometry.world import world_tree
from planners.problem import DEFAULT_CLEARANCE_M, DEFAULT_TIME_LIMIT_S, InvalidProblem, Problem, Result, Status
from sim.motion.trajectory import Limits, TrajectoryError, check_limits
from sim.outputs import OutputError, Staging, check_dir, check_distinct, check_file, json_safe

log = logging.getLogger(__name__)

N_FRAMES = 40
DEFAULT_PERIOD_S = 0.01   # rollout sampling (control) period
EXECUTION_MODES = ("blend", "stop")
ROBOTS = ("point", "quadrotor")
VIDEO_CHOICES = ("gif", "mp4", "both")
VIDEO_FPS = 10
MAX_BLEND_ROUNDS = 4      # a corner whose blend fails the rollout checks stops; then the rest is re-timed
MAX_SAMPLES = 2_000_000   # rollout samples; about 100 bytes each across the checks
COMPILE_NOTICE_S = 3.0   # warming up longer than this means numba is compiling: say so
VEHICLE_DRAWN_FRACTION = 0.06   # a flown vehicle is drawn at least this fraction of the map's diagonal across


class BadInput(ValueError):
    """Unusable input (map, start/goal, options): exit status 2, one line, no report."""


class ExecutionRefused(RuntimeError):
    """The planned path cannot be executed under the options (too many samples): exit 1, the
    report written with the reason."""


@dataclass
class RunOptions:
    map: str
    start: tuple | None = None
    goal: tuple | None = None
    planner: str = "astar"
    weight: float | None = None       # A*'s; None: the planner's default
    resolution_m: float | None = None  # A*'s lattice spacing
    seed: int | None = None           # randomised planners'; None: 0
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    clearance: float | None = None    # None: DEFAULT_CLEARANCE_M, or for a quadrotor its radius + tracking margin
    out: str | None = None
    report: str | None = None
    render: bool = True
    execute: bool = True
    write_report: bool = True
    v_max: float = Limits.v_max
    a_max: float = Limits.a_max
    j_max: float = Limits.j_max
    period_s: float = DEFAULT_PERIOD_S  # control period
    execution: str = "blend"           # blend | stop (see sim.motion.blend)
    video: str = "both"                # gif | mp4 | both: the rollout animations written
    goal_tolerance_m: float = 1e-6     # how far the path's last point may be from the goal
    memory_limit_bytes: int | None = None  # a user's planner's (FILE.py:NAME) child process limit
    robot: str = "point"               # point: kinematic check; quadrotor: also flown in PyBullet's physics
    vehicle: str | None = None         # JSON file of sim.motion.vehicle.Vehicle fields; None: the Crazyflie 2.x
    wind: tuple = (0.0, 0.0, 0.0)      # m/s, constant
    gust: float = 0.0                  # m/s, RMS turbulence per axis (sim.motion.wind)
    physics_hz: float = 1000.0
    control_hz: float = 200.0
    extra: dict = field(default_factory=dict)


FLIGHT_OPTIONS = (("--vehicle", "vehicle"), ("--wind", "wind"), ("--gust", "gust"), ("--physics-rate", "physics_hz"),
                  ("--control-rate", "control_hz"))


@dataclass(frozen=True)
class FlightSetup:
    """What a quadrotor flight needs, checked before planning."""

    vehicle: object
    params: object
    wind: object


def flight_setup(opts) -> FlightSetup | None:
    """The flight's vehicle, rates and wind for ``--robot quadrotor`` (None for the point
    robot); raises BadInput with one line. ``opts`` needs the RunOptions flight fields."""
    robot = getattr(opts, "robot", "point")
    if robot not in ROBOTS:
        raise BadInput(f"--robot must be one of {', '.join(ROBOTS)}, got {robot!r}")
    if robot == "point":
        given = [flag for flag, attr in FLIGHT_OPTIONS if getattr(opts, attr) != getattr(RunOptions, attr, None)
                 and not (attr == "wind" and tuple(opts.wind) == RunOptions.wind)]
        if given:
            raise BadInput(f"{', '.join(given)} {'is' if len(given) == 1 else 'are'} for --robot quadrotor: the point "
                           "robot has no vehicle, wind or physics rates")
        return None
    from sim.motion.flight import FlightError, FlightParams
    from sim.motion.vehicle import CRAZYFLIE, VehicleError, load_vehicle
    from sim.motion.wind import Wind

    try:
        vehicle = load_vehicle(opts.vehicle) if opts.vehicle is not None else CRAZYFLIE
        params = FlightParams(physics_hz=opts.physics_hz, control_hz=opts.control_hz)
        wind = Wind(tuple(opts.wind), opts.gust, 0 if opts.seed is None else opts.seed)
    except (VehicleError, FlightError, ValueError) as exc:
        raise BadInput(str(exc)) from None
    return FlightSetup(vehicle, params, wind)


def resolved_clearance(opts, setup: FlightSetup | None, point_default: float = DEFAULT_CLEARANCE_M) -> float:
    """``--clearance``, or its default: ``point_default`` for the point robot, the vehicle's
    radius plus its tracking margin for a quadrotor. Raises BadInput when a quadrotor's
    clearance is below its radius."""
    if setup is None:
        return point_default if opts.clearance is None else opts.clearance
    v = setup.vehicle
    if opts.clearance is None:
        return v.radius_m + v.tracking_margin_m
    if isinstance(opts.clearance, (int, float)) and opts.clearance < v.radius_m:
        raise BadInput(f"--clearance {opts.clearance:g} m is below the {v.name} vehicle's collision radius "
                       f"{v.radius_m:g} m: a quadrotor needs at least that (default {v.radius_m + v.tracking_margin_m:g} m,"
                       f" radius + {v.tracking_margin_m:g} m tracking margin)")
    return opts.clearance


@dataclass(frozen=True)
class OutputPlan:
    """Where a run writes: ``out`` (directory), ``report`` (file); checked before any work."""

    out: Path
    report: Path | None
    report_in_out: bool


def plan_outputs(opts: RunOptions, map_name: str, planner_name: str) -> OutputPlan:
    """Check every output path a run will write, before planning; raises BadInput (one line)."""
    for flag, value in (("--out", opts.out), ("--report", opts.report)):
        if value is not None and not str(value).strip():
            raise BadInput(f"{flag} must not be an empty path")
    out = Path(opts.out) if opts.out else Path("runs") / re.sub(r"[^\w.-]+", "_", f"{map_name}-{planner_name}")
    report = (Path(opts.report) if opts.report else out / "report.json") if opts.write_report else None
    report_in_out = report is not None and not opts.report
    try:
        if opts.render or report_in_out or (opts.execute and opts.write_report):
            check_dir(out, "output directory (--out)")
        flying = opts.execute and getattr(opts, "robot", "point") == "quadrotor"
        if opts.execute and opts.write_report:
            check_file(out / "trajectory.csv")
            if flying:
                check_file(out / "flight.csv")
        if opts.render:
            check_dir(out / "frames", "frames directory")
            for name in ["plot.png", "viewer.html"] + animation_files(opts.video):
                check_file(out / name)
        if report is not None:
            check_file(report, "report (--report)" if opts.report else "report")
            written = {"report (--report)" if opts.report else "report": report, "planner log": out / "planner.log"}
            if opts.execute:
                written["trajectory CSV"] = out / "trajectory.csv"
            if flying:
                written["flight CSV"] = out / "flight.csv"
            if opts.render:
                written.update({"plot": out / "plot.png", "viewer": out / "viewer.html"})
                written.update({name: out / name for name in animation_files(opts.video)})
            check_distinct(written, {"map file": opts.map})
    except OutputError as exc:
        raise BadInput(str(exc)) from None
    return OutputPlan(out, report, report_in_out)


def animation_files(video: str) -> list[str]:
    """The rollout animations ``--video`` asks for."""
    return [name for name, kinds in (("rollout.gif", ("gif", "both")), ("rollout.mp4", ("mp4", "both")))
            if video in kinds]


def _seed_ok(seed) -> bool:
    return isinstance(seed, numbers.Integral) and not isinstance(seed, bool) and 0 <= int(seed) < 2**63


def prepare(opts: RunOptions, progress=None):
    """Validate everything up front; returns (map, problem, planner, limits, outputs, flight setup
    or None) or raises BadInput."""
    try:
        size = os.path.getsize(opts.map) if opts.map not in maps.names() and os.path.isfile(opts.map) else 0
        if progress is not None and size > 1_000_000:
            progress(f"reading map {opts.map} ({size / 1e6:.0f} MB) ...")
        world_map = maps.load_map(opts.map)
    except maps.MapError as exc:
        raise BadInput(str(exc)) from None
    if (opts.start is None) != (opts.goal is None):
        raise BadInput("give both --start and --goal, or neither")
    if opts.start is None:
        if opts.map not in maps.names():
            raise BadInput(f"{opts.map}: a map file needs --start X Y Z and --goal X Y Z")
        start, goal = maps.scenario(opts.map)
    else:
        start, goal = np.array(opts.start, float), np.array(opts.goal, float)
    if not (math.isfinite(opts.time_limit_s) and opts.time_limit_s > 0):
        raise BadInput(f"--time-limit must be > 0 s, got {opts.time_limit_s}")
    setup = flight_setup(opts)   # also without execution: a quadrotor's clearance is its own
    try:
        problem = Problem(world_map, start, goal, clearance=resolved_clearance(opts, setup),
                          time_limit_s=opts.time_limit_s)
    except InvalidProblem as exc:
        msg = str(exc)
        if "clearance of" in msg:
            msg += " (--clearance)"
        raise BadInput(msg) from None
    if opts.seed is not None and not _seed_ok(opts.seed):
        raise BadInput(f"--seed must be an integer >= 0, got {opts.seed}")
    if not (math.isfinite(opts.period_s) and opts.period_s > 0):
        raise BadInput(f"--control-period must be > 0 s, got {opts.period_s}")
    if not (math.isfinite(opts.goal_tolerance_m) and opts.goal_tolerance_m >= 0):
        raise BadInput(f"--goal-tolerance must be a finite number >= 0 m, got {opts.goal_tolerance_m}")
    if opts.memory_limit_bytes is not None:
        try:
            check_memory_limit(opts.memory_limit_bytes)
        except SpecError as exc:
            raise BadInput(str(exc)) from None
    if opts.video not in VIDEO_CHOICES:
        raise BadInput(f"--video must be one of {', '.join(VIDEO_CHOICES)}, got {opts.video!r}")
    if opts.execution not in EXECUTION_MODES:
        raise BadInput(f"--execution must be one of {', '.join(EXECUTION_MODES)}, got {opts.execution!r}")
    try:
        if opts.memory_limit_bytes is not None and not registry.entry(opts.planner).external:
            raise BadInput("--memory-limit is for a planner given as FILE.py:NAME (run in a child process)")
        planner = registry.make_planner(opts.planner, **planner_options(opts), **opts.extra)
        planner.preflight(problem)
        limits = Limits(opts.v_max, opts.a_max, opts.j_max)
        if opts.execute:
            check_limits(limits, problem.start, problem.goal, opts.period_s, MAX_SAMPLES)
    except (ValueError, TrajectoryError) as exc:
        raise BadInput(str(exc)) from None
    outputs = plan_outputs(opts, world_map.name, planner.name)
    # only now that all input is known good: the map's box tree, then the problem's (its boxes
    # inflated by the clearance), set-up timed outside the planner as the peers' set-up is
    if progress is not None and len(world_map.blocks) > 100_000:
        progress(f"indexing {len(world_map.blocks)} boxes ...")
    world_tree(world_map)
    problem.build_index()
    return world_map, problem, planner, limits, outputs, setup


def planner_options(opts: RunOptions) -> dict:
    """The parameter fields set by the command-line options that belong to ``opts.planner``."""
    e = registry.entry(opts.planner)
    return {attr: getattr(opts, attr) for attr in e.options.values() if getattr(opts, attr) is not None}


def ignored_options(opts: RunOptions) -> list[str]:
    """One line for each given option that ``opts.planner`` does not take (it is ignored)."""
    e = registry.entry(opts.planner)
    lines = []
    for option, attr in registry.planner_options().items():
        if getattr(opts, attr) is not None and option not in e.options:
            lines.append(f"warning: --{option} is an option of {', '.join(registry.owners(option))}; "
                         f"{opts.planner} ignores it")
    if opts.seed is not None and not e.seeded:
        seeded = [n for n in registry.names() if registry.entry(n).seeded and not registry.entry(n).overrides]
        lines.append(f"warning: --seed only matters for randomised planners ({', '.join(seeded)}); "
                     f"{opts.planner} ignores it")
    return lines


def memory_warning(opts: RunOptions) -> str | None:
    """A one-line warning when a plugged-in planner gets less memory than asked for (the shell's
    ``ulimit -v`` is lower), else None."""
    if not registry.entry(opts.planner).external:
        return None
    note = effective_memory_limit(opts.memory_limit_bytes)[1]
    return f"warning: {note}" if note else None


def clearance_warning(problem: Problem) -> str | None:
    """A one-line warning when the clearance is below the ray validator's margin, else None."""
    from sim.world import VALIDATOR_MARGIN_M

    if problem.clearance >= VALIDATOR_MARGIN_M:
        return None
    return (f"warning: --clearance {problem.clearance:g} m is below the ray validator's {VALIDATOR_MARGIN_M:g} m "
            f"margin: a path passing closer than that to a box will fail verification")


def plan(problem: Problem, planner, seed: int, progress=None, label: str = "planning ...",
         every_s: float = 5.0) -> Result:
    """Plan after warming up the compiled kernels, so ``plan_time_s`` is planning alone.

    ``progress`` hears "still planning" every ``every_s`` seconds of a long plan (the compiled
    kernels release the GIL, so a timer thread can speak while they run).
    """
    import threading
    import time

    from planners.warmup import warm_up

    # loading the cached kernels takes a second; only a cache that is empty or stale takes longer
    slow = threading.Timer(COMPILE_NOTICE_S, lambda: progress("compiling the planning kernels (the first run after "
                                                              "an install or a change: one to two minutes) ..."))
    if progress is not None and warm_up.cache_info().currsize == 0:
        slow.start()
    try:
        warm_up()
    finally:
        slow.cancel()
    if progress is not None:
        progress(label)
    done = threading.Event()
    t0 = time.perf_counter()

    def tick() -> None:
        while not done.wait(every_s):
            progress(f"still planning ({time.perf_counter() - t0:.0f} s of {problem.time_limit_s:g} s allowed)")

    ticker = threading.Thread(target=tick, daemon=True) if progress is not None else None
    if ticker is not None:
        ticker.start()
    try:
        return planner.solve(problem, rng=np.random.default_rng(seed))
    except InvalidProblem as exc:  # e.g. a grid that would not fit in memory
        raise BadInput(str(exc)) from None
    finally:
        done.set()


def verification_fields(val: dict) -> dict:
    """The report's ``verification`` from a validation report (``sim.validate``): counts, and
    for a path that fails, the validation report's fields too (``segments`` is then the list)."""
    out = {"segments": len(val["segments"]), "ray_hits": val["ray_hits"],
           "exact_ok": val["colliding_segments"] == 0 and not val["outside_boundary"]}
    if not val["valid"]:
        out.update({k: val[k] for k in ("segments", "first_collision", "outside_boundary", "start_error_m",
                                        "goal_error_m", "reasons", "colliding_segments")})
        out["segment_count"] = len(val["segments"])
    return out


def verify(world, world_map, path: np.ndarray) -> dict:
    """Re-check every segment exactly and with PyBullet ray tests."""
    if len(path) < 2:
        return {"segments": 0, "ray_hits": 0, "exact_ok": False}
    exact = segments_free(world_map, path[:-1], path[1:])
    rays = world.segments_free(path[:-1], path[1:])
    return {"segments": int(len(path) - 1), "ray_hits": int((~rays).sum()), "exact_ok": bool(exact.all())}


def run(opts: RunOptions, progress=None) -> tuple[dict, int]:
    """Run the whole pipeline; returns (report, exit status 0 or 1). Raises BadInput.

    ``progress(message)``, if given, hears what stage is running (and a heartbeat while planning).
    Every output is staged and moved into place together at the end (``sim.outputs.Staging``).
    """
    world_map, problem, planner, limits, outputs, setup = prepare(opts, progress)
    heartbeat = progress
    progress = progress or (lambda msg: None)
    warnings = ignored_options(opts) + [w for w in [clearance_warning(problem), memory_warning(opts)] if w]
    for warning in warnings:
        progress(warning)
    seed = opts.seed if opts.seed is not None else 0
    params = dict(planner.describe())
    if registry.entry(opts.planner).seeded:
        params["seed"] = seed
    params["clearance"] = problem.clearance
    params["time_limit_s"] = problem.time_limit_s
    report = {"map": world_map.name, "planner": planner.name, "params": params,
              "start": problem.start.tolist(), "goal": problem.goal.tolist()}
    if warnings:
        report["warnings"] = warnings
    external = registry.entry(opts.planner).external
    log_tmp = None
    if external:   # the child's output, kept as OUT/planner.log
        fd, log_tmp = tempfile.mkstemp(prefix="boxplan-planner-", suffix=".log")
        os.close(fd)
        planner.params = dataclasses.replace(planner.params, log_path=log_tmp)
        report["planner_file"], _, report["planner_name"] = opts.planner.rpartition(":")
    # what stands at each output path now, before a plugged-in planner could plant anything there
    staging = Staging(outputs.out, inputs=(opts.map, opts.vehicle),
                      externals=() if outputs.report_in_out or outputs.report is None else (outputs.report,))
    try:
        result = plan(problem, planner, seed, heartbeat, f"planning with {planner.name} on {world_map.name} ...")
        stats = result.stats.as_dict()
        stats.pop("judgement", None)
        report.update({"status": result.status.value, "path": result.path.tolist(), "length": result.length,
                       "plan_time_s": result.plan_time_s, "stats": stats})
        if stats.get("message"):   # why a planner gave up, or what a plugged-in one said
            report["message"] = stats["message"]
        ok = result.ok
        report["verification"] = {"segments": 0, "ray_hits": 0, "exact_ok": False}
        report["execution"] = None
        report["renderer"] = "none"
        report["frames"] = []
        with staging:
            if log_tmp is not None and (opts.write_report or opts.render):
                shutil.copyfile(log_tmp, staging.path("planner.log"))   # up to 64 MB: not read into memory
                report["planner_log"] = str(outputs.out / "planner.log")
            if len(result.path) and result.status in (Status.SOLVED, Status.INVALID):
                ok = _verify_execute_render(opts, world_map, problem, result, limits, setup, report, staging,
                                            progress)
            return _finish_report(report, outputs, staging, ok)
    finally:
        staging.discard()
        if log_tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(log_tmp)


def _verify_execute_render(opts: RunOptions, world_map, problem, result, limits, setup: FlightSetup | None,
                           report: dict, staging: Staging, progress) -> bool:
    from sim.world import World

    progress(f"building the PyBullet world ({len(world_map.blocks)} boxes; large maps load the boxes "
             f"near the path only) ...")
    from sim.validate import bad_segments, preview, validation_report, verdict_line

    with World(world_map, progress) as world:
        progress(f"verifying {len(result.path) - 1} segments exactly and with PyBullet ray tests ...")
        # a plugged-in planner's path was judged exactly in ExternalPlanner.solve, with these same arguments
        val = validation_report(world, world_map, result.path, problem.start, problem.goal, problem.clearance,
                                opts.goal_tolerance_m, judgement=result.stats.extra.get("judgement"))
        report["verification"] = verification_fields(val)
        ok = report["verification"]["ray_hits"] == 0 and val["valid"] and result.ok
        if not val["valid"]:
            report["status"] = Status.INVALID.value
            report["verdict"] = verdict_line(val)
            if opts.render:
                segs, entries = bad_segments(val)
                times, positions = preview(result.path, limits.v_max)
                report.update(render_outputs(world, world_map, problem.start, problem.goal, result.path, times,
                                             positions, staging, progress, opts.video, bad_segments=segs,
                                             marks=entries, executed=False))
            return False
        if not opts.execute:
            return ok
        progress(f"timing the path with ruckig ({opts.execution}) and executing it ...")
        try:
            rollout, info = _time_and_execute(opts, world, problem.checker(), result.path, limits)
        except ExecutionRefused as exc:
            report["execution_refused"] = str(exc)
            report["verdict"] = f"NOT EXECUTED: {exc}"
            return False
        report["execution"] = {"mode": opts.execution, **rollout.report(), **info}
        ok = ok and rollout.collisions == 0
        if opts.write_report:
            write_trajectory_csv(staging.path("trajectory.csv"), rollout.times, rollout.positions)
        try:
            flight = fly_execution(setup, world_map, problem.clearance, rollout, report,
                                   staging if opts.write_report else None, progress)
        except ExecutionRefused as exc:
            report["execution_refused"] = str(exc)
            return False
        ok = ok and (flight is None or not flight.failed)
        if flight is not None and (ok or flight.failed):
            phrase = flight_verdict(flight.report)
            report["verdict"] = phrase if flight.failed else f"OK: path found, verified, executed and {phrase}"
        if opts.render:
            report.update(render_outputs(world, world_map, problem.start, problem.goal, result.path, rollout.times,
                                         rollout.positions, staging, progress, opts.video, flight=flight))
    return ok


def flight_verdict(f: dict) -> str:
    """One line: did the flight touch a box (TOUCHED) or leave the boundary (LEFT THE BOUNDARY),
    and how close it came."""
    if f["contacts"] or f["exact_violations"]:
        first = f"first at {f['first_contact_s']:.3f} s, " if f["first_contact_s"] is not None else ""
        return (f"TOUCHED: the {f['vehicle']} flight touched a box ({f['contacts']} PyBullet contact steps, {first}"
                f"{f['exact_violations']} exact-test violations)")
    if f.get("boundary_exits"):
        at = ", ".join(f"{v:.3g}" for v in f["first_boundary_exit_at"])
        return (f"LEFT THE BOUNDARY: the {f['vehicle']} flight left the map's boundary at {f['first_boundary_exit_s']:.3f} s"
                f" at ({at}), up to {f['max_outside_boundary_m'] * 1000:.1f} mm beyond it ({f['boundary_exits']} steps "
                f"outside); {closest(f['min_distance_m'])}")
    tube = "inside its certified tube" if f["tube_ok"] else "OUTSIDE its certified tube (tracking error + radius > clearance)"
    return (f"flown by the {f['vehicle']} without touching anything; {closest(f['min_distance_m'])}, max tracking "
            f"error {f['max_tracking_error_m'] * 1000:.1f} mm, {tube}")


def closest(distance_m: float | None) -> str:
    """How close the vehicle came to a box, in words (no box near at all: said so)."""
    if distance_m is None or not math.isfinite(distance_m):
        return "no box anywhere near its flight"
    return f"closest {distance_m * 1000:.1f} mm to a box"


def fly_execution(setup: FlightSetup | None, world_map, clearance_m: float, rollout, report: dict,
                  staging: Staging | None, progress):
    """For ``--robot quadrotor`` (``setup`` from ``flight_setup``; None: the point robot, nothing
    to do): fly the executed trajectory in PyBullet's physics, put ``execution.flight`` in the
    report and write flight.csv into ``staging`` (None: no file); the FlightResult, or None."""
    if setup is None:
        return None
    from sim.motion.flight import FlightError, fly, write_flight_csv

    progress(f"flying the {rollout.times[-1]:.1f} s trajectory with the {setup.vehicle.name} quadrotor in PyBullet's "
             f"physics ({setup.params.physics_hz:g} Hz physics, {setup.params.control_hz:g} Hz control) ...")
    try:
        result = fly(world_map, rollout.trajectory, setup.vehicle, setup.params, setup.wind,
                     clearance_m=clearance_m, progress=progress)
    except FlightError as exc:
        report["execution"]["flight"] = None
        report["verdict"] = f"NOT FLOWN: {exc}"
        raise ExecutionRefused(str(exc)) from None
    report["execution"]["flight"] = result.report
    if staging is not None:
        write_flight_csv(staging.path("flight.csv"), result.rows)
    return result


def _time_and_execute(opts, world, checker, path: np.ndarray, limits: Limits):
    """Time ``path`` (rest-to-rest, or blended through certified fillets inside ``checker``'s
    boxes) and execute it; a blended corner whose steps fail the rollout's checks falls back to
    an unmoved stop. ``opts`` needs ``execution`` and ``period_s``."""
    from sim.motion.blend import time_blended
    from sim.motion.rollout import execute
    from sim.motion.trajectory import lower_bound_s, time_polyline

    path, dropped = corners_only(path, checker, world.map)

    def timed(force_stop):
        try:
            if opts.execution == "stop" or len(path) < 2:   # a single point (start == goal): nothing to blend
                return time_polyline(path, limits)
            return time_blended(path, limits, checker.tree, checker.boundary, force_stop=frozenset(force_stop))
        except TrajectoryError as exc:  # limits ruckig refuses for this path
            raise BadInput(str(exc)) from None

    t0 = time.perf_counter()
    force_stop: set[int] = set()
    for _round in range(MAX_BLEND_ROUNDS + 1):
        trajectory = timed(force_stop)
        samples = trajectory.duration / opts.period_s
        if samples > MAX_SAMPLES:   # known only now that the path is planned and timed
            raise ExecutionRefused(f"a {trajectory.duration:.1f} s trajectory at --control-period {opts.period_s:g} s "
                                   f"would need {samples:.3g} samples (limit {MAX_SAMPLES:.0e}); use a longer period")
        rollout = execute(world, trajectory, opts.period_s)
        failed = _blended_corners_at(trajectory, rollout.blocked_times) - force_stop
        if not failed:
            break
        log.warning("blended corners %s failed the rollout checks; stopping there instead", sorted(failed))
        force_stop |= failed
    info = {"rest_to_rest_duration_s": float(getattr(trajectory, "rest_to_rest_s", trajectory.duration)),
            "lower_bound_s": lower_bound_s(path_length(path), limits),
            "corridor_boxes": len(getattr(trajectory, "corridor", [])),
            "blended_corners": len(getattr(trajectory, "blended", [])),
            "fallback_corners": len(force_stop),
            "blend_searches": int(getattr(trajectory, "searches", 0)),
            "blend_note": getattr(trajectory, "note", ""),
            "collinear_vertices_dropped": dropped,
            "timing_s": time.perf_counter() - t0}
    if hasattr(trajectory, "corridor_violation"):
        info["max_corridor_violation"] = float(trajectory.corridor_violation(rollout.times, rollout.positions).max())
    else:
        info["max_corridor_violation"] = 0.0   # the verified polyline itself is the corridor
    return rollout, info


def corners_only(path: np.ndarray, checker, world_map) -> tuple[np.ndarray, int]:
    """(the path without repeated points and without vertices it goes straight on through, how
    many were dropped). Such vertices are not corners: stopping or blending there only slows the
    motion. The shorter polyline covers the same points; it is used only when it passes the
    same exact checks (the checker's inflated boxes and the map's), else the path is kept."""
    p = np.asarray(path, dtype=float).reshape(-1, 3)
    distinct = p[np.concatenate([[True], np.any(p[1:] != p[:-1], axis=1)])]
    keep = [0]
    for i in range(1, len(distinct) - 1):
        d1, d2 = distinct[i] - distinct[keep[-1]], distinct[i + 1] - distinct[i]
        n1, n2 = np.linalg.norm(d1), np.linalg.norm(d2)
        if np.linalg.norm(np.cross(d1, d2)) <= 1e-12 * n1 * n2 and np.dot(d1, d2) > 0:
            continue
        keep.append(i)
    if len(distinct) > 1:
        keep.append(len(distinct) - 1)
    q = distinct[keep]
    if len(q) == len(p):
        return p, 0
    if len(q) > 1 and not (checker.segments_free(q[:-1], q[1:]).all() and segments_free(world_map, q[:-1], q[1:]).all()):
        return p, 0
    return q, len(p) - len(q)


def _blended_corners_at(trajectory, times: np.ndarray) -> set[int]:
    """The corners whose blend (a fillet, or a straight on a moved vertex) contains any of ``times``."""
    if not hasattr(trajectory, "pieces") or not len(times):
        return set()
    return {k for i in set(trajectory.piece_of(times).tolist()) for k in trajectory.pieces[i].corners}


def _finish_report(report: dict, outputs: OutputPlan, staging: Staging, ok: bool) -> tuple[dict, int]:
    if outputs.report is not None:
        report["report_path"] = str(outputs.report)
        staged = staging.path("report.json") if outputs.report_in_out else staging.external(outputs.report)
        with open(staged, "w") as fh:
            fh.write(json.dumps(json_safe(report), indent=2, allow_nan=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        staging.commit(last=outputs.report)
    else:
        staging.commit()
    return report, 0 if ok else 1


def write_trajectory_csv(path: Path, times: np.ndarray, positions: np.ndarray) -> None:
    """``t,x,y,z`` per control period (seconds, metres) in full double precision (``%.17g``)."""
    with open(path, "w") as fh:
        fh.write("t,x,y,z\n")
        np.savetxt(fh, np.column_stack([times, positions]), fmt="%.17g", delimiter=",")


def render_outputs(world, world_map, start, goal, path, times, positions, staging: Staging, progress,
                   video: str = "both", bad_segments=None, marks=None, executed: bool = True, flight=None):
    """Frames (PNG), animations (GIF and/or H.264 MP4, ``video``), a 3-D plot and the
    interactive viewer (``sim.views.viewer``) of ``path`` and the motion ``times`` (T,) / ``positions``
    (T, 3), staged; ``bad_segments`` (S, 2, 3) and ``marks`` (P, 3) are drawn red (colliding
    segments, entry points); ``executed`` False: the motion is a preview along the path, not a
    rollout; ``flight`` (a ``sim.motion.flight.FlightResult``): the flown motion is shown instead,
    the vehicle drawn at its attitude (enlarged to be seen), the reference beside it and the
    tracking error in a panel of the plot. Returns the report's fields for them: ``renderer``,
    ``frames``, ``animations``, ``viewer``."""
    from PIL import Image

    from sim.views.plot import plot_map
    from sim.views.render import make_renderer
    from sim.views.viewer import write_viewer

    length = path_length(path)
    path, positions = drawable(path, world_map.boundary), drawable(positions, world_map.boundary)
    if bad_segments is not None:
        bad_segments, marks = drawable(bad_segments, world_map.boundary), drawable(marks, world_map.boundary)
    frames_dir = staging.subdir("frames")
    if len(world_map.blocks) > 10_000:
        progress(f"rendering: merging the faces of {len(world_map.blocks)} boxes into one surface ...")
    reference = shapes = None
    if flight is not None:
        step = max(1, int(round(len(flight.times) / max(len(times), 1))))
        rows = np.arange(0, len(flight.times), step)
        reference, times, positions = positions, flight.times[rows], flight.positions[rows]
        rotations = flight.rotations(rows)
        vehicle = flight.vehicle
        span = float(np.linalg.norm(np.asarray(world_map.boundary[3:]) - world_map.boundary[:3]))
        scale = max(1.0, VEHICLE_DRAWN_FRACTION * span / (2 * vehicle.radius_m))

        def shapes(i: int) -> list:
            return vehicle.outline(rotations[i], positions[i], scale)
    renderer = make_renderer(world, path, bad_segments, marks,
                             None if reference is None else reference[:: max(1, len(reference) // 2000)])
    picks = np.unique(np.linspace(0, len(positions) - 1, N_FRAMES).round().astype(int))
    names, images, rgb = [], [], []
    try:
        speedup = float(times[-1]) / (len(picks) / VIDEO_FPS)
        for k, i in enumerate(picks):
            img = Image.fromarray(renderer.frame(positions[i], positions[: i + 1],
                                                 shapes(i) if shapes is not None else None))
            caption(img, f"t = {times[i]:.2f} s of {times[-1]:.2f} s" + (f"  (animation {speedup:.2g}x real time)"
                                                                         if executed else "  (preview, not a motion)"))
            rgb.append(np.ascontiguousarray(np.asarray(img.convert("RGB"))))
            img.save(frames_dir / f"{k:04d}.png")
            names.append(f"frames/{k:04d}.png")
            images.append(img.convert("P", palette=Image.Palette.ADAPTIVE))
            if k % 10 == 0:
                progress(f"rendering frame {k + 1}/{len(picks)} ({renderer.name})")
    finally:
        renderer.close()
    if "rollout.gif" in animation_files(video):
        images[0].save(staging.path("rollout.gif"), format="GIF", save_all=True, append_images=images[1:],
                       duration=1000 // VIDEO_FPS, loop=0)
    if "rollout.mp4" in animation_files(video):
        progress("encoding rollout.mp4 (H.264) ...")
        write_mp4(staging.path("rollout.mp4"), rgb, VIDEO_FPS)
    progress("plotting the map, path and executed trajectory ...")
    shown = {"path": path, "executed": positions} if executed else {"path": path}
    error = None
    if flight is not None:
        shown = {"path": path, "reference": reference, "flown": positions}
        f = flight.report
        bound = None if f.get("clearance_m") is None else f["clearance_m"] - f["radius_m"]
        error = (flight.times, flight.tracking_error, bound)
    bad = len(bad_segments) if bad_segments is not None else 0
    verdict = f", {bad} colliding segment{'' if bad == 1 else 's'}" if bad else ""
    plot_map(world_map, shown, staging.path("plot.png"), title=f"{world_map.name}: {length:.2f} m{verdict}",
             start=start, goal=goal, bad_segments=bad_segments, marks=marks, error=error)
    progress("writing the interactive viewer ...")
    motion = f"{times[-1]:.2f} s execution" if executed else "not executed (preview along the path)"
    if flight is not None:
        motion = f"{times[-1]:.2f} s flight of the {flight.vehicle.name} (drawn {scale:.0f}x its size)"
    write_viewer(staging.path("viewer.html"), world_map, path, times, positions, start, goal,
                 f"{world_map.name}: {length:.2f} m path{verdict}, {motion}", bad_segments, marks,
                 shapes=shapes, reference=reference)
    return {"renderer": renderer.name, "frames": names, "animations": animation_files(video), "viewer": "viewer.html",
            "animation": {"frames": len(names), "fps": VIDEO_FPS, "seconds": len(names) / VIDEO_FPS,
                          "motion_s": float(times[-1]), "speedup": speedup}}


def caption(img, text: str) -> None:
    """Write ``text`` in the top left corner of a PIL image, dark on a light band."""
    from PIL import ImageDraw, ImageFont

    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=max(12, img.height // 32))
    box = draw.textbbox((8, 6), text, font=font)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(255, 255, 255))
    draw.text((8, 6), text, fill=(20, 20, 20), font=font)


def drawable(points, boundary) -> np.ndarray:
    """``points`` (..., 3) clipped to the boundary grown by its diagonal (at least 1 m): a vertex
    at 1e300 m is drawn at the edge of the picture, not off every scale."""
    pts = np.asarray(points, dtype=float)
    lo, hi = np.asarray(boundary[:3], float), np.asarray(boundary[3:], float)
    reach = max(1.0, float(np.linalg.norm(hi - lo)))
    return np.clip(pts, lo - reach, hi + reach)


def write_mp4(path: Path, frames: list, fps: int) -> None:
    """H.264 MP4 of RGB frames (H, W, 3) through imageio-ffmpeg, whose wheel ships ffmpeg (no
    system ffmpeg needed). Odd sizes are padded by one pixel (yuv420p needs even sizes)."""
    import imageio_ffmpeg

    h, w = frames[0].shape[:2]
    H, W = h + h % 2, w + w % 2
    writer = imageio_ffmpeg.write_frames(str(path), (W, H), fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                         pix_fmt_out="yuv420p", macro_block_size=1, output_params=["-movflags", "+faststart"],
                                         ffmpeg_log_level="error")
    writer.send(None)
    try:
        for f in frames:
            if (H, W) != (h, w):
                f = np.pad(f, ((0, H - h), (0, W - w), (0, 0)), mode="edge")
            writer.send(np.ascontiguousarray(f, dtype=np.uint8))
    finally:
        writer.close()

