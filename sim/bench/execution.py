"""The execution table: rest-to-rest against blended timing of each planner's path per map,
with toppra timing the same blended geometry under v and a limits only, as a reference."""
from __future__ import annotations

import itertools
import logging
import math

import numpy as np

import maps
from planners import registry
from planners.collision import segments_free
from planners.geometry.polyline import path_length
from planners.problem import DEFAULT_CLEARANCE_M, Problem
from sim.bench.tables import markdown_table
from sim.motion.blend import BlendParams, _vertex_reach, _visit_length, time_blended
from sim.motion.flight import fly
from sim.motion.trajectory import Limits, TrajectoryError, lower_bound_s, ruckig_move
from sim.motion.vehicle import CRAZYFLIE
from sim.stages.execute import corners_only

log = logging.getLogger(__name__)

TOPPRA_SAMPLES = (1200, 600, 300)   # points of the blended curve the toppra spline passes through,
                                    # tried in turn (its solver is sometimes badly conditioned on one)
TOPPRA_GRID = 2000        # toppra's grid points along the path


def execution_rows(map_names: list[str], planner_names: list[str], limits: Limits = Limits(), seeds=(0,),
                   progress=None, robot: str = "point") -> list[dict]:
    """One row per map, planner and seed (one seed for a deterministic planner): stop and blend
    durations (s), the lower bound, blend compute time, corners blended, toppra's reference
    time (None without toppra); every blended motion re-checked exactly at 5 ms steps. With
    ``robot`` "quadrotor" the paths keep the Crazyflie's default clearance and each blend is
    also flown (``flight_*`` fields)."""
    flying = robot == "quadrotor"
    clearance = CRAZYFLIE.radius_m + CRAZYFLIE.tracking_margin_m if flying else DEFAULT_CLEARANCE_M
    rows = []
    for name in map_names:
        m = maps.load_map(name)
        problem = Problem(m, *maps.scenario(name), clearance=clearance)
        for planner in planner_names:
            for seed in (seeds if registry.entry(planner).seeded else seeds[:1]):
                if progress:
                    progress(f"{name} / {planner} / seed {seed}")
                result = registry.make_planner(planner).solve(problem, rng=np.random.default_rng(seed))
                if not result.ok:
                    continue
                checker = problem.checker()
                blend = time_blended(result.path, limits, checker.tree, checker.boundary)
                ts, pos = blend.sample(0.005)
                free = bool(np.all(segments_free(m, pos[:-1], pos[1:])))
                rows.append({"map": name, "planner": planner, "seed": seed, "stop_s": blend.rest_to_rest_s,
                             "blend_s": blend.duration, "lower_bound_s": lower_bound_s(result.length, limits),
                             "compute_s": blend.compute_s, "corners": len(result.path) - 2,
                             "blended": len(blend.blended),
                             "toppra_s": toppra_duration(blend, limits),
                             "free": free and float(blend.corridor_violation(ts, pos).max()) == 0.0})
                if flying:
                    f = fly(m, blend, clearance_m=clearance).report
                    rows[-1].update({"flight_error_mm": f["max_tracking_error_m"] * 1e3,
                                     "flight_contacts": f["contacts"] + f["exact_violations"],
                                     "flight_tube_ok": f["tube_ok"]})
                    rows[-1]["free"] = rows[-1]["free"] and f["contacts"] == 0 and f["exact_violations"] == 0
    return rows


def toppra_duration(trajectory, limits: Limits) -> float | None:
    """toppra's time-optimal duration (s) along the geometry of ``trajectory`` under |v| <= v_max
    and |a| <= a_max (no jerk limit), or None when toppra is not installed or fails.

    The velocity norm is exact (per-axis limits from the path's direction at each point); the
    acceleration norm is approximated from outside by the 26 lattice directions (|a| may reach
    about 1.1 a_max), so this reference is, if anything, optimistic."""
    try:
        import toppra
        import toppra.algorithm
        import toppra.constraint
    except ImportError:
        return None
    toppra.setup_logging("ERROR")
    for samples in TOPPRA_SAMPLES:
        duration = _toppra_once(toppra, trajectory, limits, samples)
        if duration is not None:
            return duration
    log.warning("toppra found no parametrisation of this path")
    return None


def _toppra_once(toppra, trajectory, limits: Limits, samples: int) -> float | None:
    s = np.linspace(0.0, trajectory.duration, samples)       # the path parameter: our time
    path = toppra.SplineInterpolator(s, trajectory.positions(s))

    def vlim(x):
        # per axis v |p'_i| / |p'|: the largest axis (>= 1/sqrt3 of the norm) binds, exactly the
        # norm; the floor only keeps the small axes well conditioned and never binds
        d = np.abs(path(x, 1))
        n = float(np.linalg.norm(d))
        lim = limits.v_max * np.maximum(d / n, 0.1) if n > 1e-12 else np.full(3, 1e3)
        return np.stack([-lim, lim], axis=1)

    dirs = np.array([d for d in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(d)])
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    constraints = [toppra.constraint.JointVelocityConstraintVarying(vlim),
                   toppra.constraint.SecondOrderConstraint(lambda q, qd, qdd: qdd, lambda q: dirs,
                                                           lambda q: np.full(len(dirs), limits.a_max), dof=3)]
    try:
        solver = toppra.algorithm.TOPPRA(constraints, path, gridpoints=np.linspace(0.0, trajectory.duration, TOPPRA_GRID),
                                         parametrizer="ParametrizeConstAccel")
        out = solver.compute_trajectory(0, 0)
    except Exception as exc:   # toppra raises assorted errors on hard paths; it is only a reference
        log.debug("toppra failed on this path: %s", exc)
        return None
    return None if out is None else float(out.duration)


def execution_table(rows: list[dict]) -> str:
    """Markdown: per row, and in total per planner and seed, stop / blend / lower bound and the
    ratios (the total's label names its worst map)."""
    header = ["map", "planner", "seed", "stop s", "blend s", "toppra s (v, a only)", "lower bound s", "stop / bound",
              "blend / bound", "corners blended", "blend compute s", "certified and free"]

    def tp(x):
        return "-" if x is None else f"{x:.2f}"

    body = [[r["map"], r["planner"], str(r["seed"]), f"{r['stop_s']:.2f}", f"{r['blend_s']:.2f}", tp(r["toppra_s"]),
             f"{r['lower_bound_s']:.2f}", f"{r['stop_s'] / r['lower_bound_s']:.3f}",
             f"{r['blend_s'] / r['lower_bound_s']:.3f}", f"{r['blended']}/{r['corners']}", f"{r['compute_s']:.3f}",
             "yes" if r["free"] else "NO"] for r in rows]
    if any("flight_error_mm" in r for r in rows):
        header = header + ["flight max error mm", "flight contacts", "flight tube"]
        for line, r in zip(body, rows):
            line += [f"{r['flight_error_mm']:.2f}", str(r["flight_contacts"]), "ok" if r["flight_tube_ok"] else "EXCEEDED"]
    for planner, seed in dict.fromkeys((r["planner"], r["seed"]) for r in rows):
        sel = [r for r in rows if r["planner"] == planner and r["seed"] == seed]
        stop, blend, bound = (sum(r[k] for r in sel) for k in ("stop_s", "blend_s", "lower_bound_s"))
        toppra = None if any(r["toppra_s"] is None for r in sel) else sum(r["toppra_s"] for r in sel)
        worst = max(sel, key=lambda r: r["blend_s"] / r["lower_bound_s"])
        body.append([f"**all** (worst {worst['map']}: {worst['blend_s'] / worst['lower_bound_s']:.3f})", planner,
                     str(seed), f"{stop:.1f}", f"{blend:.1f}", tp(toppra), f"{bound:.1f}",
                     f"{stop / bound:.3f}", f"**{blend / bound:.3f}**",
                     f"{sum(r['blended'] for r in sel)}/{sum(r['corners'] for r in sel)}",
                     f"max {max(r['compute_s'] for r in sel):.3f}", "yes" if all(r["free"] for r in sel) else "NO"]
                    + ([f"max {max(r['flight_error_mm'] for r in sel):.2f}", str(sum(r["flight_contacts"] for r in sel)),
                        "ok" if all(r["flight_tube_ok"] for r in sel) else "EXCEEDED"] if len(header) > 12 else []))
    return markdown_table(header, body)


SWEPT_LIMITS = ("v_max", "a_max", "j_max")


def _astar_corners(name: str):
    """(A*'s path on bundled map ``name`` without its collinear vertices, the problem's checker)."""
    m = maps.load_map(name)
    problem = Problem(m, *maps.scenario(name))
    checker = problem.checker()
    return corners_only(registry.make_planner("astar").solve(problem).path, checker, m)[0], checker


def limit_sweep(map_names: list[str], limit: str, values: list[float], limits: Limits = Limits(),
                progress=None) -> str:
    """Markdown: each map's A* path blended with ``limit`` (one of ``SWEPT_LIMITS``) at each of
    ``values`` (the other limits as ``limits``): the duration (s) and the blend's compute time;
    a duration above the one to its left (a higher limit giving a slower motion) is marked."""
    import dataclasses
    import time

    header = ["map"] + [f"{limit} {v:g}" for v in values]
    body = []
    for name in map_names:
        path, checker = _astar_corners(name)
        cells, best = [name], float("inf")
        for v in values:
            if progress:
                progress(f"{name}: {limit} {v:g}")
            t0 = time.perf_counter()
            d = time_blended(path, dataclasses.replace(limits, **{limit: v}), checker.tree, checker.boundary).duration
            slower = " **slower**" if d > best * (1 + 1e-12) else ""
            best = min(best, d)
            cells.append(f"{d:.2f} s ({time.perf_counter() - t0:.2f} s){slower}")
        body.append(cells)
    return markdown_table(header, body)


def plane_bound_counts(map_names: list[str], limits: Limits = Limits(), per_octave: int = 2,
                       octaves: int = 40) -> str:
    """Markdown: why the v_max ladder's pruning does not extend to a_max and j_max. Per map, the
    A* path's blend at ``limits`` (duration, ladder searches) and how many points of the plane
    of plan families (the lengths v^2/a and a^3/j^2, ``per_octave`` per octave over +-``octaves``)
    played under ``limits`` have both bounds the ladder prunes by below that duration (the
    rest-to-rest time, ruckig under all three limits, over the straight start-goal line and
    over the gaps between the balls every motion passes): the plans an exact monotone search in
    all limits could not skip."""
    body = []
    for name in map_names:
        path, checker = _astar_corners(name)
        blend = time_blended(path, limits, checker.tree, checker.boundary)
        dist = float(np.linalg.norm(path[-1] - path[0]))
        count = 0
        for i, k in itertools.product(range(-octaves * per_octave, octaves * per_octave), repeat=2):
            l1, l2 = 2.0 ** (i / per_octave), 2.0 ** (k / per_octave)     # v^2/a and a^3/j^2, m
            a = l2 ** (1 / 3)
            v, j = math.sqrt(l1 * a), 1.0
            p = min(limits.v_max / v, math.sqrt(limits.a_max / a), (limits.j_max / j) ** (1 / 3))
            try:
                played = Limits(p * v, p * p * a, p ** 3 * j)
            except TrajectoryError:   # outside the supported range: not a plan the blend could use
                continue
            if dist > 0 and ruckig_move([0.0], [dist], played).duration < blend.duration:
                gaps = _visit_length(blend.points, _vertex_reach(blend.points, played, BlendParams(), frozenset()))
                count += lower_bound_s(gaps, played) < blend.duration
        body.append([name, f"{dist:.2f}", f"{blend.duration:.2f}", str(blend.searches), str(count)])
    return markdown_table(["map", "start-goal m", "blend s", "ladder searches", "plane points not pruned"], body)


def helix(n: int, step_m: float = 0.02, radius_m: float = 3.0, pitch_m: float = 1.0) -> np.ndarray:
    """n points every ``step_m`` of arc along a helix round the z axis, from z = 0.5 m (a user's
    smooth curve, densely sampled)."""
    s = np.arange(n) * step_m
    th = s / math.hypot(2 * math.pi * radius_m, pitch_m) * 2 * math.pi
    return np.c_[radius_m * np.cos(th), radius_m * np.sin(th), 0.5 + pitch_m * th / (2 * math.pi)]


def _helix_world(pts: np.ndarray) -> maps.Map:
    """A pillar inside the helix (its corners 0.17 m from the curve) in a boundary round it."""
    top = float(pts[:, 2].max()) + 0.5
    return maps.Map(boundary=np.array([-4.0, -4, 0, 4, 4, top]), blocks=np.array([[-2.0, -2, 0, 2, 2, top]]))


def long_paths() -> list[tuple[str, np.ndarray, maps.Map]]:
    """(name, polyline, world): dense smooth curves and a wiggle, each free in its world."""
    out = []
    for n, step in ((2000, 0.02), (20000, 0.02), (100000, 0.02), (100000, 0.0004)):
        pts = helix(n, step)
        out.append((f"helix {n:,} every {step * 100:g} cm", pts, _helix_world(pts)))
    wiggle = np.array([1.0, 1.0, 1.0]) + np.linspace(0, 1, 20000)[:, None] * np.array([8.0, 0.0, 0.0])
    wiggle[1:-1:2, 1] += 1e-3
    out.append(("1 mm zigzag, 20,000", wiggle, maps.Map(boundary=np.array([0.0, 0, 0, 10, 2, 2]),
                                                         blocks=np.array([[0.0, 1.5, 0, 10, 2, 2]]))))
    return out


def long_path_rows(limits: Limits = Limits(), progress=None) -> list[dict]:
    """Per long path: its vertices, the corners the blend searched (its chords'), the blended
    duration against the polyline's lower bound, the timing's compute time and the ladder's
    searches; every motion checked free of the boxes (exact, at the samples and between them)."""
    rows = []
    for name, pts, world in long_paths():
        if progress:
            progress(f"blending {name} ...")
        checker = Problem(world, pts[0], pts[-1], clearance=0.0).checker()
        b = time_blended(pts, limits, checker.tree, checker.boundary)
        t, pos = b.sample(0.01)
        bound = lower_bound_s(path_length(pts), limits)
        rows.append({"path": name, "vertices": len(pts), "corners": len(b.searched) - 2, "stopped": len(b.stopped),
                     "duration_s": b.duration, "bound_s": bound, "compute_s": b.compute_s, "searches": b.searches,
                     "free": bool(segments_free(world, pos[:-1], pos[1:]).all()
                                  and b.corridor_violation(t, pos).max() == 0)})
    return rows


def long_path_table(rows: list[dict]) -> str:
    body = [[r["path"], f"{r['vertices']:,}", str(r["corners"]), str(r["stopped"]), f"{r['duration_s']:.2f}",
             f"{r['bound_s']:.2f}", f"{r['duration_s'] / r['bound_s']:.3f}", f"{r['compute_s']:.2f}",
             str(r["searches"]), "yes" if r["free"] else "NO"] for r in rows]
    return markdown_table(["path", "vertices", "corners searched", "stops", "blend s", "lower bound s", "ratio",
                           "timing s", "ladder searches", "free, certified"], body)
