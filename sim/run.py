"""The plan -> verify -> execute -> render pipeline behind ``scripts/run_sim.py`` and the benchmark."""
from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import maps
from planners.collision import segments_free
from planners.problem import DEFAULT_CLEARANCE_M, InvalidProblem, Problem, Result
from planners.registry import make_planner
from sim.trajectory import Limits, TrajectoryError

log = logging.getLogger(__name__)

N_FRAMES = 40
MAX_SAMPLES = 2_000_000   # rollout samples; about 100 bytes each across the checks


class BadInput(ValueError):
    """Unusable input (map, start/goal, options): exit status 2, one line, no report."""


@dataclass
class RunOptions:
    map: str
    start: tuple | None = None
    goal: tuple | None = None
    planner: str = "astar"
    weight: float = 1.0
    resolution: float = 0.1
    seed: int = 0
    time_limit: float = 60.0
    clearance: float = DEFAULT_CLEARANCE_M
    out: str | None = None
    report: str | None = None
    render: bool = True
    execute: bool = True
    write_report: bool = True
    v_max: float = 2.0
    a_max: float = 2.0
    j_max: float = 10.0
    period: float = 0.01
    extra: dict = field(default_factory=dict)


@contextlib.contextmanager
def atomic_output(path: Path):
    """Yield a temporary path beside ``path``; renamed onto it only when the block succeeds.

    Whatever writes the file (json, Pillow, matplotlib), ``path`` is never left half-written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: never half-written."""
    with atomic_output(path) as tmp:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())


def prepare(opts: RunOptions):
    """Validate everything up front; returns (map, problem, planner, limits) or raises BadInput."""
    try:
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
    if not (math.isfinite(opts.time_limit) and opts.time_limit > 0):
        raise BadInput(f"--time-limit must be > 0 s, got {opts.time_limit}")
    try:
        problem = Problem(world_map, start, goal, clearance=opts.clearance, time_limit_s=opts.time_limit)
    except InvalidProblem as exc:
        msg = str(exc)
        if "clearance of" in msg:
            msg += " (--clearance)"
        raise BadInput(msg) from None
    try:
        planner = make_planner(opts.planner, weight=opts.weight, resolution_m=opts.resolution, **opts.extra)
        limits = Limits(opts.v_max, opts.a_max, opts.j_max)
        planner.preflight(problem)
    except (ValueError, TrajectoryError) as exc:
        raise BadInput(str(exc)) from None
    if not (isinstance(opts.seed, int) and 0 <= opts.seed < 2**63):
        raise BadInput(f"--seed must be an integer >= 0, got {opts.seed}")
    if not (math.isfinite(opts.period) and opts.period > 0):
        raise BadInput(f"--control-period must be > 0 s, got {opts.period}")
    return world_map, problem, planner, limits


def plan(problem: Problem, planner, seed: int, progress=None, label: str = "planning ...",
         every_s: float = 5.0) -> Result:
    """Plan after warming up the compiled kernels, so ``plan_time_s`` is planning alone.

    ``progress`` hears "still planning" every ``every_s`` seconds of a long plan (the compiled
    kernels release the GIL, so a timer thread can speak while they run).
    """
    import threading
    import time

    from planners.warmup import warm_up

    if progress is not None and warm_up.cache_info().currsize == 0:
        progress("loading the compiled kernels (the very first run compiles them, about 10 s) ...")
    warm_up()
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


def verify_path(world_map, path: np.ndarray) -> dict:
    """``verify`` in a World of its own (for paths planned elsewhere, e.g. by a peer)."""
    from sim.world import World

    with World(world_map) as world:
        return verify(world, world_map, np.asarray(path, dtype=float).reshape(-1, 3))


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
    """
    world_map, problem, planner, limits = prepare(opts)
    heartbeat = progress
    progress = progress or (lambda msg: None)
    out = Path(opts.out) if opts.out else Path("runs") / f"{world_map.name}-{planner.name}"
    params = dict(planner.describe())
    if planner.name == "birrt":
        params["seed"] = opts.seed
    params["clearance"] = problem.clearance
    params["time_limit_s"] = problem.time_limit_s
    report = {"map": world_map.name, "planner": planner.name, "params": params,
              "start": problem.start.tolist(), "goal": problem.goal.tolist()}
    result = plan(problem, planner, opts.seed, heartbeat, f"planning with {planner.name} on {world_map.name} ...")
    report.update({"status": result.status.value, "path": result.path.tolist(), "length": result.length,
                   "plan_time_s": result.plan_time_s, "stats": _jsonable(result.stats)})
    ok = result.ok
    report["verification"] = {"segments": 0, "ray_hits": 0, "exact_ok": False}
    report["execution"] = None
    report["renderer"] = "none"
    report["frames"] = []
    if result.ok:
        from sim.rollout import execute
        from sim.trajectory import time_polyline
        from sim.world import World

        with World(world_map) as world:
            progress(f"verifying {len(result.path) - 1} segments with PyBullet ray tests ...")
            report["verification"] = verify(world, world_map, result.path)
            ok = ok and report["verification"]["ray_hits"] == 0 and report["verification"]["exact_ok"]
            if not opts.execute:
                return _finish_report(report, opts, out, ok)
            progress("timing the path with ruckig and executing it ...")
            try:
                trajectory = time_polyline(result.path, limits)
            except TrajectoryError as exc:  # limits ruckig refuses for this path
                raise BadInput(str(exc)) from None
            samples = trajectory.duration / opts.period
            if samples > MAX_SAMPLES:
                raise BadInput(f"a {trajectory.duration:.1f} s trajectory at --control-period {opts.period:g} s "
                               f"would need {samples:.3g} samples (limit {MAX_SAMPLES:.0e}); use a longer period")
            rollout = execute(world, trajectory, opts.period)
            report["execution"] = rollout.report()
            ok = ok and rollout.collisions == 0
            if opts.render:
                report["renderer"], report["frames"] = render_outputs(world, world_map, problem, result, rollout,
                                                                      out, progress)
    return _finish_report(report, opts, out, ok)


def _finish_report(report: dict, opts: RunOptions, out: Path, ok: bool) -> tuple[dict, int]:
    if opts.write_report:
        report_path = Path(opts.report) if opts.report else out / "report.json"
        report["report_path"] = str(report_path)
        write_atomic(report_path, json.dumps(report, indent=2) + "\n")
    return report, 0 if ok else 1


def render_outputs(world, world_map, problem, result, rollout, out: Path, progress):
    """Frames (PNG), an animation (GIF) and a 3-D plot; returns (renderer name, frame paths)."""
    from PIL import Image

    from sim.plot import plot_map
    from sim.render import make_renderer

    frames_dir = out / "frames"
    frames_dir.mkdir(parents=True, exist_ok=True)
    for old in frames_dir.glob("*.png"):
        old.unlink()
    renderer = make_renderer(world, result.path)
    picks = np.unique(np.linspace(0, len(rollout.positions) - 1, N_FRAMES).round().astype(int))
    names, images = [], []
    try:
        for k, i in enumerate(picks):
            img = Image.fromarray(renderer.frame(rollout.positions[i], rollout.positions[: i + 1]))
            name = f"frames/{k:04d}.png"
            img.save(out / name)
            names.append(name)
            images.append(img.convert("P", palette=Image.Palette.ADAPTIVE))
            if k % 10 == 0:
                progress(f"rendering frame {k + 1}/{len(picks)} ({renderer.name})")
    finally:
        renderer.close()
    with atomic_output(out / "rollout.gif") as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=100, loop=0)
    with atomic_output(out / "plot.png") as tmp:
        plot_map(world_map, {"path": result.path, "executed": rollout.positions}, tmp,
                 title=f"{world_map.name}: {result.length:.2f} m", start=problem.start, goal=problem.goal)
    return renderer.name, names


def _jsonable(d: dict) -> dict:
    return {k: (float(v) if isinstance(v, (np.floating,)) else int(v) if isinstance(v, np.integer) else v)
            for k, v in d.items()}
