"""The fly stage: a flown robot (``sim.robots``) flies the executed trajectory in PyBullet's
physics, as a frozen ``Flown``; the point robot has nothing to fly (None)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from sim.motion.flight import SATURATION_MOMENT_S, FlightError, FlightResult, fly
from sim.robots import FlightSetup
from sim.stages.execute import Executed, ExecutionRefused


@dataclass(frozen=True)
class Flown:
    """The flight: ``result`` (flown states, report), its one-line ``verdict``."""

    result: FlightResult

    @property
    def failed(self) -> bool:
        return self.result.failed

    def report(self) -> dict:
        return self.result.report

    @property
    def verdict(self) -> str:
        return flight_verdict(self.result.report)


def fly_stage(setup: FlightSetup | None, world_map, clearance_m: float, executed: Executed, progress) -> Flown | None:
    """Fly the executed trajectory (None for the point robot); ExecutionRefused when the flight
    cannot be flown under its settings (too many physics steps)."""
    if setup is None:
        return None
    rollout = executed.rollout
    progress(f"flying the {rollout.times[-1]:.1f} s trajectory with the {setup.vehicle.name} quadrotor in PyBullet's "
             f"physics ({setup.params.physics_hz:g} Hz physics, {setup.params.control_hz:g} Hz control) ...")
    try:
        result = fly(world_map, rollout.trajectory, setup.vehicle, setup.params, setup.wind,
                     clearance_m=clearance_m, progress=progress, sensing=setup.sensing, seed=setup.seed)
    except FlightError as exc:
        raise ExecutionRefused(str(exc)) from None
    return Flown(result)


def flight_verdict(f: dict) -> str:
    """One line: did the flight touch a box (TOUCHED), leave the boundary (LEFT THE BOUNDARY),
    leave its certified tube (LEFT ITS TUBE) or saturate its motors (SATURATED), and how close it
    came."""
    if f["contacts"] or f["exact_violations"]:
        first = f"first at {f['first_contact_s']:.3f} s, " if f["first_contact_s"] is not None else ""
        return (f"TOUCHED: the {f['vehicle']} flight touched a box ({f['contacts']} PyBullet contact steps, {first}"
                f"{f['exact_violations']} exact-test violations)")
    if f.get("boundary_exits"):
        at = ", ".join(f"{v:.3g}" for v in f["first_boundary_exit_at"])
        return (f"LEFT THE BOUNDARY: the {f['vehicle']} flight left the map's boundary at {f['first_boundary_exit_s']:.3f} s"
                f" at ({at}), up to {f['max_outside_boundary_m'] * 1000:.1f} mm beyond it ({f['boundary_exits']} steps "
                f"outside); {closest(f['min_distance_m'])}")
    if f.get("failure") == "tube":
        at = ", ".join(f"{v:.3g}" for v in f["tube_exit_at"])
        return (f"LEFT ITS TUBE: the {f['vehicle']} flight's tracking error passed the {f['tube_m'] * 1000:.1f} mm its "
                f"certified tube allows (clearance - radius) at {f['tube_exit_s']:.3f} s at ({at}), by up to "
                f"{f['tube_excess_m'] * 1000:.1f} mm (max {f['max_tracking_error_m'] * 1000:.1f} mm); it touched "
                f"nothing, {closest(f['min_distance_m'])}")
    if f.get("failure") == "saturation":
        return (f"SATURATED: the {f['vehicle']}'s motors were saturated for {f['longest_saturation_s']:.3f} s from "
                f"{f['longest_saturation_from_s']:.3f} s (more than the {SATURATION_MOMENT_S:g} s allowed; "
                f"{f['saturated_fraction'] * 100:.1f} % of control steps): the trajectory asks more than the vehicle "
                f"can give; {closest(f['min_distance_m'])}")
    return (f"flown by the {f['vehicle']} without touching anything; {closest(f['min_distance_m'])}, max tracking "
            f"error {f['max_tracking_error_m'] * 1000:.1f} mm, inside its certified tube")


def closest(distance_m: float | None) -> str:
    """How close the vehicle came to a box, in words (no box near at all: said so)."""
    if distance_m is None or not math.isfinite(distance_m):
        return "no box anywhere near its flight"
    return f"closest {distance_m * 1000:.1f} mm to a box"
