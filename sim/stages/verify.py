"""The verify stage: both checkers' verdict on every segment of a path, as a frozen ``Verified``.

The exact verdict (``planners.geometry.exact`` against the closed boxes inflated by the
clearance) decides. PyBullet's ray tests (``sim.world.World``, against the boxes themselves)
must agree with it within their documented margin (``VALIDATOR_MARGIN_M``): a segment the
exact test finds touching a box must be blocked for PyBullet too, and a segment PyBullet
blocks must pass within the margin of a box. A disagreement beyond that is a reason of its
own (one of the two checkers is wrong), so the path is not called valid.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.geometry.exact import judge_path
from sim.rows import SegmentRecords
from sim.world import VALIDATOR_MARGIN_M


@dataclass(frozen=True)
class Verified:
    """The validation report of a path (``report``: keys as in docs/INTERFACE.md, "Validation":
    ``valid``, ``reasons``, ``length``, ``segments``, ``colliding_segments``,
    ``first_collision``, ``outside_boundary``, ``start_error_m``, ``goal_error_m``,
    ``ray_hits``, ``warnings``)."""

    report: dict

    @property
    def valid(self) -> bool:
        return self.report["valid"]

    @property
    def ray_hits(self) -> int:
        return self.report["ray_hits"]

    def summary(self) -> dict:
        """run_sim's ``verification``: the counts, and for a path that fails, the validation
        report's fields too (``segments`` is then the list)."""
        val = self.report
        out = {"segments": len(val["segments"]), "ray_hits": val["ray_hits"],
               "exact_ok": val["colliding_segments"] == 0 and not val["outside_boundary"]}
        if not val["valid"]:
            out.update({k: val[k] for k in ("segments", "first_collision", "outside_boundary", "start_error_m",
                                            "goal_error_m", "reasons", "colliding_segments")})
            out["segment_count"] = len(val["segments"])
        return out

    def verdict(self) -> str:
        """``VALID: ...`` or ``INVALID: <first reason>`` (one line)."""
        val = self.report
        if val["valid"]:
            n = len(val["segments"])
            c = val["segments"].finite_clearances()
            near = f", closest {float(c.min()):.4g} m to a box" if len(c) else ""
            return f"VALID: {n} segment{'s' if n != 1 else ''}, {val['length']:.4f} m, free of every box{near}"
        more = f" (+{len(val['reasons']) - 1} more reasons)" if len(val["reasons"]) > 1 else ""
        return "INVALID: " + val["reasons"][0] + more

    def bad_segments(self) -> tuple[np.ndarray, np.ndarray]:
        """(colliding segments (S, 2, 3), their entry points (S, 3))."""
        records = self.report["segments"]
        bad = np.flatnonzero(~records.free_exact)
        segs = np.stack([records.p0[bad], records.p1[bad]], axis=1).reshape(-1, 2, 3)
        entries = np.array([records.extra[i]["entry_point"] for i in bad.tolist()], dtype=float).reshape(-1, 3)
        return segs, entries


def verify(world, world_map, path: np.ndarray, start, goal, clearance: float = 0.0, goal_tolerance: float = 1e-6,
           judgement=None) -> Verified:
    """Both checkers' verdict on every segment of ``path`` (K, 3), and the whole path's.
    ``judgement``: the exact one (``judge_path`` with the same arguments) when the caller
    already has it, so it is not computed twice."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    j = judgement if judgement is not None else judge_path(world_map, path, start, goal, clearance, goal_tolerance)
    p0, p1 = (path[:-1], path[1:]) if len(path) > 1 else (path, path)
    rays = world.segments_free(p0, p1)
    clearance = np.array([v.clearance_m for v in j.segments], dtype=np.float64)
    free = np.array([v.free for v in j.segments], dtype=bool)
    warnings, disagree = [], []
    for i in np.flatnonzero((clearance == 0.0) | ~rays).tolist():   # the few segments a checker blocks
        v, ray_free = j.segments[i], bool(rays[i])
        if v.clearance_m == 0.0 and ray_free:
            disagree.append(f"segment {v.index}: the exact test finds it touching block {v.block}, PyBullet's rays "
                            "find it free")
        elif not ray_free and v.clearance_m > VALIDATOR_MARGIN_M:
            disagree.append(f"segment {v.index}: PyBullet's rays block it, yet it passes {v.clearance_m:.3g} m from "
                            f"every box (beyond their {VALIDATOR_MARGIN_M:g} m margin)")
        elif not ray_free and v.free:
            warnings.append(f"segment {v.index} passes {v.clearance_m:.3g} m from a box, inside PyBullet's "
                            f"{VALIDATOR_MARGIN_M:g} m ray margin: PyBullet blocks it, the exact test does not")
    extra = {i: _collision(j.segments[i], world_map.lines) for i in np.flatnonzero(~free).tolist()}
    segments = SegmentRecords([v.index for v in j.segments], p0, p1, free, rays, clearance, extra)
    reasons = list(j.reasons)
    if disagree:
        reasons.append("the checkers disagree: " + "; ".join(disagree[:3])
                       + (f" (and {len(disagree) - 3} more)" if len(disagree) > 3 else ""))
    return Verified({"valid": not reasons, "reasons": reasons, "length": j.length, "segments": segments,
                     "colliding_segments": len(j.colliding), "first_collision": j.first_collision,
                     "outside_boundary": j.outside_boundary, "start_error_m": j.start_error_m,
                     "goal_error_m": j.goal_error_m, "ray_hits": int((~rays).sum()), "warnings": warnings})


def _collision(v, lines) -> dict:
    """A colliding segment's further fields of the report."""
    return dict(block=v.block, map_line=int(lines[v.block]) or None, entry_point=v.entry_point,
                entry_t=v.entry_t, depth_m=v.depth_m, penetration_m=v.penetration_m)
