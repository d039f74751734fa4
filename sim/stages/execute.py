"""The execute stage: time the path with ruckig (rest-to-rest, or blended through certified
fillets) and roll it out in the PyBullet world, as a frozen ``Executed``.

A blended corner whose steps fail the rollout's checks falls back to an unmoved stop and the
rest is re-timed (at most ``MAX_BLEND_ROUNDS`` times). A path the blend cannot be certified
round (an invalid one, executed anyway) is timed rest-to-rest instead.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from planners.collision import BoxChecker, segments_free
from planners.geometry.polyline import path_length, turning_vertices
from sim.motion.blend import time_blended
from sim.motion.rollout import Rollout, execute
from sim.motion.trajectory import Limits, TrajectoryError, lower_bound_s, time_polyline
from sim.options import BadInput
from sim.stages.load import MAX_SAMPLES

log = logging.getLogger(__name__)

MAX_BLEND_ROUNDS = 4      # a corner whose blend fails the rollout checks stops; then the rest is re-timed


class ExecutionRefused(RuntimeError):
    """The path cannot be executed under the options (too many samples, a flight too long):
    a failed execution, with the reason in the report."""


@dataclass(frozen=True)
class Executed:
    """The executed motion: ``rollout`` (samples and their checks), ``info`` (timing: the
    report's execution fields beyond the rollout's own), ``mode`` (blend or stop, as run)."""

    rollout: Rollout
    info: dict
    mode: str

    @property
    def collisions(self) -> int:
        return self.rollout.collisions

    def report(self) -> dict:
        r = self.rollout
        return {"mode": self.mode, **r.report(), **self.info,
                "first_contact_s": float(r.blocked_times.min()) if len(r.blocked_times) else None}


def run_execution(world, world_map, path: np.ndarray, clearance: float, limits: Limits, mode: str, period_s: float,
                  valid: bool = True, progress=None) -> Executed:
    """Time and execute ``path`` as ``mode`` asks; an invalid path (executed anyway) is run
    rest-to-rest when no blend can be certified round its boxes. ``progress`` hears of long searches."""
    checker = BoxChecker(world_map, clearance)
    try:
        rollout, info = time_and_execute(world, checker, path, limits, mode, period_s, progress)
    except (BadInput, TrajectoryError, ValueError):
        if valid or mode == "stop":
            raise
        rollout, info = time_and_execute(world, checker, path, limits, "stop", period_s, progress)
        mode = "stop"
    return Executed(rollout, info, mode)


def time_and_execute(world, checker, path: np.ndarray, limits: Limits, mode: str, period_s: float, progress=None):
    """(the rollout, the timing fields) of ``path`` timed as ``mode`` inside ``checker``'s
    boxes; blended corners whose steps fail the rollout's checks fall back to unmoved stops."""
    path, dropped = corners_only(path, checker, world.map)
    t0 = time.perf_counter()
    force_stop: set[int] = set()
    for _round in range(MAX_BLEND_ROUNDS + 1):
        trajectory = _timed(path, limits, checker, mode, force_stop, progress)
        samples = trajectory.duration / period_s
        if samples > MAX_SAMPLES:   # known only now that the path is planned and timed
            raise ExecutionRefused(f"a {trajectory.duration:.1f} s trajectory at --control-period {period_s:g} s "
                                   f"would need {samples:.3g} samples (limit {MAX_SAMPLES:.0e}); use a longer period")
        rollout = execute(world, trajectory, period_s)
        failed = blended_corners_at(trajectory, rollout.blocked_times) - force_stop
        if not failed:
            break
        log.warning("blended corners %s failed the rollout checks; stopping there instead", sorted(failed))
        force_stop |= failed
    searched = getattr(trajectory, "searched", None)    # the blend's corners (a rest-to-rest timing: every vertex)
    info = {"rest_to_rest_duration_s": float(getattr(trajectory, "rest_to_rest_s", trajectory.duration)),
            "lower_bound_s": lower_bound_s(path_length(path), limits),
            "corridor_boxes": len(getattr(trajectory, "corridor", [])),
            "blended_corners": len(getattr(trajectory, "blended", [])),
            "fallback_corners": len(force_stop),
            "blend_searches": int(getattr(trajectory, "searches", 0)),
            "blend_corners_searched": max(len(path if searched is None else searched) - 2, 0),
            "blend_note": getattr(trajectory, "note", ""),
            "collinear_vertices_dropped": dropped,
            "timing_s": time.perf_counter() - t0,
            # the verified polyline itself is the corridor of a rest-to-rest motion
            "max_corridor_violation": float(trajectory.corridor_violation(rollout.times, rollout.positions).max())
            if hasattr(trajectory, "corridor_violation") else 0.0}
    return rollout, info


def _timed(path: np.ndarray, limits: Limits, checker, mode: str, force_stop: set, progress=None):
    try:
        if mode == "stop" or len(path) < 2:   # a single point (start == goal): nothing to blend
            return time_polyline(path, limits)
        return time_blended(path, limits, checker.tree, checker.boundary, force_stop=frozenset(force_stop),
                            progress=progress)
    except TrajectoryError as exc:  # limits ruckig refuses for this path
        raise BadInput(str(exc)) from None


def corners_only(path: np.ndarray, checker, world_map) -> tuple[np.ndarray, int]:
    """(the path without repeated points and without vertices it goes straight on through, how
    many were dropped). Such vertices are not corners: stopping or blending there only slows the
    motion. The shorter polyline covers the same points; it is used only when it passes the
    same exact checks (the checker's inflated boxes and the map's), else the path is kept."""
    p = np.asarray(path, dtype=float).reshape(-1, 3)
    distinct = p[np.concatenate([[True], np.any(p[1:] != p[:-1], axis=1)])]
    q = distinct[turning_vertices(distinct)]
    if len(q) == len(p):
        return p, 0
    if len(q) > 1 and not (checker.segments_free(q[:-1], q[1:]).all() and segments_free(world_map, q[:-1], q[1:]).all()):
        return p, 0
    return q, len(p) - len(q)


def blended_corners_at(trajectory, times: np.ndarray) -> set[int]:
    """The corners whose blend (a fillet, or a straight on a moved vertex) contains any of ``times``."""
    if not hasattr(trajectory, "pieces") or not len(times):
        return set()
    return {k for i in set(trajectory.piece_of(times).tolist()) for k in trajectory.pieces[i].corners}
