"""Clothoid-arc-clothoid fillets: the curves a blended motion takes its corners on.

A fillet is planar and symmetric, traversed at a constant speed s, so the limits hold as
norms, exactly: |v| = s, |a| = s^2 kappa <= a_max and |j| = s^3 sqrt(kappa'^2 + kappa^4) <=
j_max (kappa' the curvature's rate per metre along the clothoids). Its acceleration is 0 at
both ends, where it meets straight 1-D moves that end with acceleration 0: the acceleration
is continuous along the whole motion.

Certificate: a fillet lies in its chord boxes, each chord's bounding box widened by the
sagitta bound kappa_max h^2 / 8 of a curve of curvature at most kappa_max over arc length h;
every box is proved free by an exact box-vs-box test against the boxes inflated by the
clearance.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from planners.corridor import boxes_all_free
from sim.motion.trajectory import Limits

SAFETY = 1.0 - 1e-9            # fillets use the limits times this, against round-off
MAX_TURN_RAD = math.radians(170.0)   # sharper bends (near reversals) are stopped at
MIN_TURN_RAD = 1e-9
CHORD_STEPS_M = (0.2, 0.05, 0.0125)  # chord lengths of a certificate, tried in turn
MAX_CHORDS = 4096   # a fillet needing more chords is not certified (that corner stops): bounded cost at any limits


def _fresnel(x):
    """scipy's Fresnel integrals (S, C), imported on first use: a run that blends no corner (bad
    input, --execution stop, --help) does not pay the 0.12 s scipy.special takes to import."""
    from scipy.special import fresnel

    return fresnel(x)


@dataclass(frozen=True)
class Fillet:
    """A planar clothoid-arc-clothoid turning by ``turn`` rad at constant ``speed`` m/s, in its
    own frame: starting at the origin heading +x, turning toward +y. ``rate`` is the clothoids'
    curvature change per metre (1/m^2), ``kappa`` the arc's curvature (1/m)."""

    turn: float
    speed: float
    rate: float
    kappa: float
    clothoid_m: float
    arc_m: float

    @staticmethod
    @lru_cache(maxsize=4096)
    def make(turn: float, speed: float, limits: Limits) -> "Fillet":
        """The tightest fillet for ``speed`` under the limits (norms, exact)."""
        a, j = limits.a_max * SAFETY, limits.j_max * SAFETY
        js = j / speed ** 3
        # |j| = s^3 sqrt(rate^2 + kappa^4) <= j needs kappa^2 < j / s^3; at low speeds keep
        # kappa^2 at half of that so the clothoids keep most of the jerk (rate >= 0.87 j / s^3)
        kappa = min(a / speed ** 2, math.sqrt(js) * 0.7)
        rate = math.sqrt(js * js - kappa ** 4)
        lc = kappa / rate
        if kappa * lc >= turn:            # two clothoids alone turn far enough
            lc = math.sqrt(turn / rate)
            return Fillet(turn, speed, rate, rate * lc, lc, 0.0)
        return Fillet(turn, speed, rate, kappa, lc, (turn - kappa * lc) / kappa)

    @property
    def length(self) -> float:
        return 2.0 * self.clothoid_m + self.arc_m

    @property
    def duration(self) -> float:
        return self.length / self.speed

    def _first_half(self, sig: np.ndarray):
        """Position (M, 2), heading (M,) and curvature (M,) at arc lengths 0 <= sig <= length/2."""
        sig = np.asarray(sig, dtype=float)
        scale = math.sqrt(math.pi / self.rate)
        on_c = sig <= self.clothoid_m
        sc = np.minimum(sig, self.clothoid_m)
        s_, c_ = _fresnel(sc / scale)
        pos = np.stack([scale * c_, scale * s_], axis=-1)
        head = self.rate * sc * sc / 2.0
        curv = self.rate * sc
        if self.arc_m > 0.0 and not np.all(on_c):
            s1, c1 = _fresnel(self.clothoid_m / scale)
            p1 = np.array([scale * c1, scale * s1])
            h1 = self.rate * self.clothoid_m ** 2 / 2.0
            centre = p1 + np.array([-math.sin(h1), math.cos(h1)]) / self.kappa
            h = h1 + self.kappa * (sig - self.clothoid_m)
            arc = centre - np.stack([-np.sin(h), np.cos(h)], axis=-1) / self.kappa
            pos = np.where(on_c[:, None], pos, arc)
            head = np.where(on_c, head, h)
            curv = np.where(on_c, curv, self.kappa)
        return pos, head, curv

    def local(self, sig):
        """Position (M, 2), unit tangent (M, 2) and normal acceleration factor kappa * normal
        (M, 2) at arc lengths ``sig`` (m) in [0, length]."""
        sig = np.clip(np.asarray(sig, dtype=float).reshape(-1), 0.0, self.length)
        half = self.length / 2.0
        mirror = sig > half
        p, h, k = self._first_half(np.where(mirror, self.length - sig, sig))
        tan = np.stack([np.cos(h), np.sin(h)], axis=-1)
        nor = np.stack([-np.sin(h), np.cos(h)], axis=-1) * k[:, None]
        if np.any(mirror):
            mid, _, _ = self._first_half(np.array([half]))
            d = np.array([-math.sin(self.turn / 2), math.cos(self.turn / 2)])   # the symmetry axis
            R = 2.0 * np.outer(d, d) - np.eye(2)
            pm = mid[0] + (p - mid[0]) @ R.T
            p = np.where(mirror[:, None], pm, p)
            tan = np.where(mirror[:, None], -(tan @ R.T), tan)
            nor = np.where(mirror[:, None], nor @ R.T, nor)
        return p, tan, nor

    @cached_property
    def _mid(self) -> tuple[float, float]:
        """The midpoint (m, own frame), in scalar arithmetic: the fillet's tangent and depth,
        asked of every option the blend weighs, need nothing else."""
        scale = math.sqrt(math.pi / self.rate)
        s1, c1 = (float(v) for v in _fresnel(self.clothoid_m / scale))
        x, y = scale * c1, scale * s1
        if self.arc_m > 0.0:
            h1 = self.rate * self.clothoid_m ** 2 / 2.0
            h = h1 + self.kappa * self.arc_m / 2.0
            x += (math.sin(h) - math.sin(h1)) / self.kappa
            y += (math.cos(h1) - math.cos(h)) / self.kappa
        return x, y

    @cached_property
    def tangent_m(self) -> float:
        """Distance from the fillet's ends to the vertex (where its end tangents meet)."""
        # the end is the start (the origin) mirrored across the symmetry axis d through the midpoint
        x, y = self._mid
        dy = math.cos(self.turn / 2)
        end_y = 2.0 * y - 2.0 * dy * (-math.sin(self.turn / 2) * x + dy * y)
        return end_y / math.sin(self.turn)

    @cached_property
    def depth_m(self) -> float:
        """Distance from the vertex to the fillet's midpoint (how far it cuts inside)."""
        x, y = self._mid
        return math.hypot(x - self.tangent_m, y)


class FilletMotion:
    """A fillet placed in the world: starts at ``start`` along ``e1``, turning toward ``e2``,
    at constant speed. Offers ruckig's ``duration`` and ``at_time`` (world position, velocity,
    acceleration, 3 each)."""

    def __init__(self, fillet: Fillet, start: np.ndarray, e1: np.ndarray, e2: np.ndarray):
        self.fillet, self.start, self.frame = fillet, start, np.stack([e1, e2])
        self.duration = fillet.duration

    def states(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.clip(np.asarray(times, dtype=float).reshape(-1), 0.0, self.duration)
        p, tan, nor = self.fillet.local(t * self.fillet.speed)
        s = self.fillet.speed
        return self.start + p @ self.frame, s * tan @ self.frame, s * s * nor @ self.frame

    def at_time(self, t: float):
        p, v, a = self.states([t])
        return list(p[0]), list(v[0]), list(a[0])

    def chord_count(self, step_m: float) -> int:
        """How many chords ``chord_boxes(step_m)`` has."""
        # kappa h <= 1 keeps every chord's piece within its sagitta of the chord (the bound
        # needs kappa h < pi / 2)
        return max(2, math.ceil(self.fillet.length / step_m), math.ceil(self.fillet.length * self.fillet.kappa))

    def chord_boxes(self, step_m: float) -> np.ndarray:
        """Boxes (n, 6) whose union provably holds the curve: chords of at most ``step_m`` arc
        length, each one's bounding box widened by the sagitta bound kappa_max h^2 / 8."""
        n = self.chord_count(step_m)
        h = self.fillet.length / n
        p = self.start + _chord_points(self.fillet, n) @ self.frame
        sag = self.fillet.kappa * h * h / 8.0 + 1e-9 * max(1.0, float(np.abs(p).max()))
        lo = np.minimum(p[:-1], p[1:]) - sag
        hi = np.maximum(p[:-1], p[1:]) + sag
        return np.concatenate([lo, hi], axis=1)


@lru_cache(maxsize=4096)
def _chord_points(fillet: Fillet, n: int) -> np.ndarray:
    """The fillet's points (n + 1, 2) at n + 1 equal arc-length steps, in its own frame."""
    return fillet.local(np.linspace(0.0, fillet.length, n + 1))[0]


def certified_boxes(motion: FilletMotion, tree, boundary) -> np.ndarray | None:
    """The chord boxes of the coarsest step that are all free, or None (at once when a point of
    the curve itself lies in a box: no finer step can help then; and for a fillet that would
    need more than MAX_CHORDS chords, whatever the limits made it)."""
    for i, step in enumerate(CHORD_STEPS_M):
        if motion.chord_count(step) > MAX_CHORDS:
            return None
        boxes = motion.chord_boxes(step)
        if boxes_all_free(tree, boundary, boxes):
            return boxes
        if i == 0:   # the chords' end points are on the curve
            pts = motion.start + _chord_points(motion.fillet, len(boxes)) @ motion.frame
            if not boxes_all_free(tree, boundary, np.concatenate([pts, pts], axis=1)):
                return None
    return None


def certified_free(motion: FilletMotion, tree, boundary) -> bool:
    """Whether the fillet is certified free: at once when the box round its triangle is free (its
    two ends and its vertex: the convex curve lies in that triangle), else by its chord boxes
    (``certified_boxes``). For a yes or no; the chord boxes are the certificate to keep."""
    f = motion.fillet
    vertex = motion.start + f.tangent_m * motion.frame[0]
    end = vertex + f.tangent_m * (math.cos(f.turn) * motion.frame[0] + math.sin(f.turn) * motion.frame[1])
    tri = np.stack([motion.start, vertex, end])
    pad = 1e-9 * max(1.0, float(np.abs(tri).max()))
    if boxes_all_free(tree, boundary, np.concatenate([tri.min(axis=0) - pad, tri.max(axis=0) + pad])[None, :]):
        return True
    return certified_boxes(motion, tree, boundary) is not None


def merged_boxes(boxes: np.ndarray, tree, boundary) -> np.ndarray:
    """Consecutive boxes (n, 6) merged into their bounding box while that stays free: fewer,
    larger boxes holding the same curve (a corridor to report and draw)."""
    out, cur = [], boxes[0].copy()
    for b in boxes[1:]:
        union = np.concatenate([np.minimum(cur[:3], b[:3]), np.maximum(cur[3:], b[3:])])
        if boxes_all_free(tree, boundary, union[None, :]):
            cur = union
        else:
            out.append(cur)
            cur = b.copy()
    out.append(cur)
    return np.array(out)


def place(speed: float, prev: np.ndarray, vertex: np.ndarray, nxt: np.ndarray,
          limits: Limits) -> FilletMotion | None:
    """The tightest fillet for ``speed`` (m/s) round ``vertex`` between the segments from
    ``prev`` and to ``nxt``, or None when the turn is too slight or too sharp or the fillet's
    ends would leave the segments."""
    u_in, u_out = vertex - prev, nxt - vertex
    l_in, l_out = float(np.linalg.norm(u_in)), float(np.linalg.norm(u_out))
    u_in, u_out = u_in / l_in, u_out / l_out
    turn = turn_angle(u_in, u_out)
    if not MIN_TURN_RAD < turn < MAX_TURN_RAD:
        return None
    fillet = Fillet.make(turn, speed, limits)
    if fillet.tangent_m > l_in or fillet.tangent_m > l_out:
        return None
    return placed(fillet, vertex, u_in, u_out)


def placed(fillet: Fillet, vertex: np.ndarray, u_in: np.ndarray, u_out: np.ndarray) -> FilletMotion:
    """``fillet`` round ``vertex`` from the unit direction ``u_in`` to ``u_out`` (whose angle is
    the fillet's turn), its ends on the two lines through the vertex."""
    perp = u_out - (u_out @ u_in) * u_in
    return FilletMotion(fillet, vertex - fillet.tangent_m * u_in, u_in, perp / np.linalg.norm(perp))


def fitting_speed(turn: float, reach_m: float, limits: Limits) -> float:
    """The highest speed (m/s, at most v_max) whose fillet for ``turn`` has its ends within
    ``reach_m`` of the vertex (bisection: the fillet grows with its speed). A corner none of
    whose v_max-fraction fillets fits is tried at fractions of this (``sim.motion.blend.corner_speeds``)."""
    if Fillet.make(turn, limits.v_max, limits).tangent_m <= reach_m:
        return limits.v_max
    lo, hi = 0.0, limits.v_max
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if mid <= 0.0 or Fillet.make(turn, mid, limits).tangent_m <= reach_m:
            lo = mid
        else:
            hi = mid
    return lo


def turn_angle(u_in: np.ndarray, u_out: np.ndarray) -> float:
    """Angle (rad) between two unit directions."""
    return float(math.acos(max(-1.0, min(1.0, float(u_in @ u_out)))))
