"""Flight table: each bundled map's path flown by the quadrotor in calm air (with the true
state, with noisy sensing, and with ground effect and quadratic drag), and the largest steady
wind in which no flight fails (``scripts/bench_flight.py``)."""
from __future__ import annotations

import math
import time

import numpy as np

import maps
from planners import registry
from planners.problem import Problem
from sim.motion.blend import time_blended
from sim.motion.flight import FlightParams, fly
from sim.motion.sensing import SensorModel
from sim.motion.trajectory import Limits, time_polyline
from sim.motion.vehicle import CRAZYFLIE, Vehicle
from sim.motion.wind import Wind
from sim.stages.execute import corners_only

WIND_STEP_M_S = 0.25
WIND_CAP_M_S = 20.0
DIRECTIONS = 8


def _ok(report: dict) -> bool:
    """A flight that passes: no contact, no exact violation, inside its tube, and no failure
    of any kind (boundary, saturation)."""
    return report["contacts"] == 0 and report["exact_violations"] == 0 and report["tube_ok"] \
        and report.get("failure") is None


def wind_margin(world_map, trajectory, clearance: float, vehicle: Vehicle = CRAZYFLIE,
                params: FlightParams = FlightParams(), cap: float = WIND_CAP_M_S) -> tuple[float, float | None]:
    """(the largest steady horizontal wind, to WIND_STEP_M_S and at most ``cap``, from which none
    of DIRECTIONS headings makes the flight fail (touch a box, leave its tube or the boundary,
    saturate); the worst heading (degrees, the wind's direction of travel: the largest tracking
    error of all headings) one step stronger, or None at the cap). Bisection on the grid,
    taking a wind that fails to fail when stronger; at each speed the headings with the largest
    errors so far are flown first and the first failure ends it; at the failing speed found,
    every heading is flown to name the worst."""
    headings = [360.0 * i / DIRECTIONS for i in range(DIRECTIONS)]
    worst: dict[float, float] = {h: 0.0 for h in headings}

    def flown(speed: float, h: float) -> dict:
        rad = math.radians(h)
        return fly(world_map, trajectory, vehicle, params, Wind((speed * math.cos(rad), speed * math.sin(rad), 0.0)),
                   clearance_m=clearance).report

    def failing(speed: float) -> float | None:
        for h in sorted(headings, key=lambda h: -worst[h]):
            r = flown(speed, h)
            worst[h] = max(worst[h], r["max_tracking_error_m"])
            if not _ok(r):
                return h
        return None

    def worst_heading(speed: float) -> float:
        errors = {h: flown(speed, h)["max_tracking_error_m"] for h in headings}
        return max(errors, key=lambda h: errors[h])

    lo, hi = 0, int(round(cap / WIND_STEP_M_S))       # in grid steps: lo holds, hi fails
    failed = {hi: failing(hi * WIND_STEP_M_S)}
    if failed[hi] is None:
        return hi * WIND_STEP_M_S, None
    while hi - lo > 1:
        mid = (lo + hi) // 2
        failed[mid] = failing(mid * WIND_STEP_M_S)
        lo, hi = (mid, hi) if failed[mid] is None else (lo, mid)
    return lo * WIND_STEP_M_S, worst_heading(hi * WIND_STEP_M_S)


def flight_rows(names, planners=("astar", "birrt"), seeds=(0,), modes=("blend",), margin: bool = True,
                progress=None) -> list[dict]:
    """One row per map, planner, seed (seeded planners only) and execution mode: calm-air
    flight figures and (``margin``) the wind margin, for the first seed's blend."""
    clearance = CRAZYFLIE.radius_m + CRAZYFLIE.tracking_margin_m
    rows = []
    for name in names:
        m = maps.load_map(name)
        problem = Problem(m, *maps.scenario(name), clearance=clearance)
        checker = problem.checker()
        for planner, seed, mode in ((p, s, md) for p in planners
                                    for s in (seeds if registry.entry(p).seeded else seeds[:1]) for md in modes):
            result = registry.make_planner(planner).solve(problem, rng=np.random.default_rng(seed))
            if not result.ok:
                rows.append({"map": name, "planner": planner, "seed": seed, "mode": mode,
                             "status": result.status.value})
                continue
            path, _ = corners_only(result.path, checker, m)
            traj = (time_blended(path, Limits(), checker.tree, checker.boundary) if mode == "blend"
                    else time_polyline(path, Limits()))
            t0 = time.perf_counter()
            calm = fly(m, traj, clearance_m=clearance).report
            wall = time.perf_counter() - t0
            noisy = fly(m, traj, clearance_m=clearance, sensing=SensorModel(), seed=seed).report
            aero = fly(m, traj, clearance_m=clearance,
                       params=FlightParams(ground_effect=True, quadratic_drag=True)).report
            row = {"map": name, "planner": planner, "seed": seed, "mode": mode, "status": "solved",
                   "duration_s": calm["duration_s"],
                   "wall_s": wall, "max_error_mm": calm["max_tracking_error_m"] * 1e3,
                   "rms_error_mm": calm["rms_tracking_error_m"] * 1e3, "max_tilt_deg": calm["max_tilt_deg"],
                   "contacts": calm["contacts"], "exact_violations": calm["exact_violations"],
                   "tube_ok": calm["tube_ok"], "min_distance_mm": calm["min_distance_m"] * 1e3,
                   "noisy_max_error_mm": noisy["max_tracking_error_m"] * 1e3,
                   "noisy_estimate_mm": noisy["max_estimation_error_m"] * 1e3, "noisy_ok": _ok(noisy),
                   "aero_max_error_mm": aero["max_tracking_error_m"] * 1e3, "aero_ok": _ok(aero)}
            if margin and mode == modes[0] and seed == seeds[0]:
                row["wind_margin_m_s"], row["failing_heading_deg"] = wind_margin(m, traj, clearance)
            rows.append(row)
            if progress is not None:
                progress(f"{name} / {planner} / seed {seed} / {mode}: flown {calm['duration_s']:.1f} s in {wall:.1f} s wall, max error "
                         f"{row['max_error_mm']:.2f} mm" + (f", wind margin {row['wind_margin_m_s']:g} m/s"
                                                           if "wind_margin_m_s" in row else ""))
    return rows


def flight_table(rows: list[dict]) -> str:
    """Markdown."""
    head = ("| map | planner | seed | mode | flown s | wall s | max error mm | RMS mm | max tilt deg | closest mm | "
            "contacts | tube | noisy sensing: max error / estimate mm | ground effect + quadratic drag: max error mm "
            "| wind margin m/s |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        if r["status"] != "solved":
            lines.append(f"| {r['map']} | {r['planner']} | {r['seed']} | {r['mode']} | {r['status']} | | | | | | | | | | |")
            continue
        wind = f"{r['wind_margin_m_s']:g}" + (f" (+0.25 fails; worst from {r['failing_heading_deg']:g} deg)"
                                              if r.get("failing_heading_deg") is not None else "") \
            if "wind_margin_m_s" in r else "-"
        lines.append(f"| {r['map']} | {r['planner']} | {r['seed']} | {r['mode']} | {r['duration_s']:.2f} | {r['wall_s']:.2f} | "
                     f"{r['max_error_mm']:.2f} | {r['rms_error_mm']:.2f} | {r['max_tilt_deg']:.1f} | "
                     f"{r['min_distance_mm']:.1f} | {r['contacts']} | {'ok' if r['tube_ok'] else 'EXCEEDED'} | "
                     f"{r['noisy_max_error_mm']:.2f} / {r['noisy_estimate_mm']:.2f}{'' if r['noisy_ok'] else ' FAILED'} | "
                     f"{r['aero_max_error_mm']:.2f}{'' if r['aero_ok'] else ' FAILED'} | {wind} |")
    return "\n".join(lines)


def flight_summary(rows: list[dict]) -> str:
    """Markdown: per map, the flights, how many stayed clean, and the worst tracking error."""
    lines = ["| map | flights | contact-free, no exact violation, in tube | worst max error mm | worst RMS mm |",
             "|---|---|---|---|---|"]
    for name in dict.fromkeys(r["map"] for r in rows):
        sel = [r for r in rows if r["map"] == name and r["status"] == "solved"]
        clean = sum(r["contacts"] == 0 and r["exact_violations"] == 0 and r["tube_ok"] for r in sel)
        lines.append(f"| {name} | {len(sel)} | {clean} | {max(r['max_error_mm'] for r in sel):.2f} | "
                     f"{max(r['rms_error_mm'] for r in sel):.2f} |")
    return "\n".join(lines)
