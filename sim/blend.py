"""Blended execution: jerk-limited motion through a verified polyline that stops at no corner
it need not, every piece certified inside free space.

Why the motion swings wide: our paths are shortest paths, so every bend hugs a box on the
inside of the turn and a blend that cuts the corner has no room. Instead the robot keeps a
speed ``s`` into the corner and takes it on the outside, with ruckig state-to-state moves:
either one loop from the vertex back to it (out past the vertex, back onto the next segment),
or two moves from ``d`` before the vertex to ``d`` after it through an apex (at the vertex,
or out on the outer bisector) with an acceleration toward the inside, like a racing line. A
single box round both ends of a corner would hold the inside of the turn, hence two moves
and two boxes. Between corners the robot runs along the verified segments with 1-D ruckig
moves between the chosen corner speeds.

Certificates, per piece:
- a straight piece stays on its verified segment: its 1-D position extrema lie in [0, length];
- a corner move lies in its certificate box (``enclosure``: exact states on a fine grid plus the
  jerk bound, not ruckig's ``position_extrema``, which misreport some profiles), proved free
  by an exact box-vs-box test against the boxes inflated by the clearance. The corridor
  reported is each certificate box grown face by face into the free space
  (``planners.corridor.grow_box``).

Limits are norms: straight pieces move along a line, so the tangential limits are the norms;
a corner move is timed in a frame of k orthonormal axes (two or three world axes, or the
turn's plane) with per-axis limits v, a, j / sqrt(k), so |v| <= v_max, |a| <= a_max and
|j| <= j_max there too.

The corner speeds and distances are chosen by dynamic programming over the corners (a chain:
exact over the candidate grid); s = 0 at a corner is the rest-to-rest stop, always feasible,
so the result is never slower than stopping everywhere. Only community ruckig's offline
``calculate`` is used (never ``intermediate_positions``, which needs the cloud).
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from planners.collision import boxes_overlapping
from planners.corridor import CorridorParams, box_free, grow_box, outside_distance
from sim.trajectory import Limits, TrajectoryError, ruckig_move, sample_times, time_polyline

log = logging.getLogger(__name__)

SPEED_FRACTIONS = (0.2, 0.45, 0.7, 0.9)             # corner speeds tried, of v_max
BLEND_DISTANCES_M = (0.0, 0.1, 0.25, 0.5, 1.0)       # loop start/end distances from the vertex tried
EXTREMA_TOL_M = 1e-12                                # round-off allowed in a 1-D piece's extrema
CERT_TOL_M = 1e-12                                   # ... and around a screening box (times the coordinates' scale)
ENCLOSURE_INTERVALS = (64, 1024, 8192)               # steps of a certificate, tried in turn (slack J h^3 / 6: 5 um, 1 nm, 2 pm for 1 s)


@dataclass(frozen=True)
class BlendParams:
    """Candidate grid of the corner search and how corner boxes grow."""

    speed_fractions: tuple = SPEED_FRACTIONS
    distances_m: tuple = BLEND_DISTANCES_M
    # the apex of a two-move corner: at the vertex or out along the outer bisector (m), its speed
    # (of the corner speed) and its acceleration toward the inside (of a_max / sqrt(k)). A finer
    # grid bought under 1 % on the bundled maps at 2-3x the time (measured; see docs/RESULTS.md)
    apex_distances_m: tuple = (0.0, 0.3)
    apex_speed_fractions: tuple = (1.0, 0.6)
    apex_accelerations: tuple = (0.0, 1.0)
    corridor: CorridorParams = field(default_factory=CorridorParams)


@dataclass
class _Option:
    """One way through a vertex: entered and left at ``speed`` (m/s), ``dist`` (m) from it, by
    ``moves`` [(trajectory, box), ...] timed in the frame ``axes`` (None: a stop)."""

    speed: float
    dist: float
    moves: list | None = None
    duration: float = 0.0
    axes: np.ndarray | None = None
    certified: bool = False


@dataclass
class Piece:
    """One certified piece: ``kind`` 'line' (along ``origin + u * (offset + s(t))``) or 'loop'
    (``origin + e1 x(t) + e2 y(t)``), starting at ``t0`` for ``duration`` seconds."""

    kind: str
    t0: float
    duration: float
    traj: object
    origin: np.ndarray
    axes: np.ndarray                 # (1, 3) for a line, (2, 3) for a loop
    offset: float = 0.0              # line: where s = 0 sits along the segment (m)
    length: float = 0.0              # line: the segment's length (m)
    box: np.ndarray | None = None    # loop: its certified corner box (6,)
    corner: int = -1                 # loop: the polyline vertex it blends


@dataclass
class BlendedTrajectory:
    """A timed motion through ``points`` (the verified polyline) made of certified pieces.

    Offers what the rollout needs of a trajectory: ``duration``, ``t0`` / ``durations`` (piece
    boundaries, checked by the rollout), ``sample`` and ``positions``."""

    points: np.ndarray
    pieces: list
    corridor: list                    # free boxes (6,) grown around each corner move's certificate box
    blended: list                     # polyline vertex indices passed without stopping
    stopped: list                     # interior vertices where the robot stops
    rest_to_rest_s: float             # the stop-everywhere duration on the same polyline
    compute_s: float = 0.0

    @property
    def t0(self) -> np.ndarray:
        return np.array([p.t0 for p in self.pieces])

    @property
    def durations(self) -> np.ndarray:
        return np.array([p.duration for p in self.pieces])

    @property
    def duration(self) -> float:
        return float(self.pieces[-1].t0 + self.pieces[-1].duration) if self.pieces else 0.0

    def sample(self, period_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Times (T,) every ``period_s`` seconds, the end included, and positions (T, 3)."""
        times = sample_times(self.duration, period_s)
        return times, self.positions(times)

    def positions(self, times) -> np.ndarray:
        """Positions (T, 3); exactly the polyline's first point at t <= 0 and its last at the end."""
        return self.states(times)[0]

    def piece_of(self, times) -> np.ndarray:
        """Index of the piece each time falls in."""
        t = np.asarray(times, dtype=float)
        if not self.pieces:
            return np.zeros(len(t), dtype=int)
        return np.clip(np.searchsorted(self.t0, t, side="right") - 1, 0, len(self.pieces) - 1)

    def states(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations (T, 3) at ``times`` (s); the positions are
        exactly the polyline's first point at t <= 0 and its last at the end."""
        t = np.asarray(times, dtype=float).reshape(-1)
        pos, vel, acc = (np.zeros((len(t), 3)) for _ in range(3))
        if not self.pieces:
            pos[:] = self.points[0]
            return pos, vel, acc
        which = self.piece_of(t)
        for i, piece in enumerate(self.pieces):
            sel = np.flatnonzero(which == i)
            if not len(sel):
                continue
            local = np.clip(t[sel] - piece.t0, 0.0, piece.duration)
            q = np.array([np.concatenate(piece.traj.at_time(float(x))) for x in local])
            k = piece.axes.shape[0]
            x, v, a = q[:, :k], q[:, k:2 * k], q[:, 2 * k:]
            if piece.kind == "line":
                x = x + piece.offset
            pos[sel] = piece.origin + x @ piece.axes
            vel[sel] = v @ piece.axes
            acc[sel] = a @ piece.axes
        pos[t <= 0.0] = self.points[0]
        pos[t >= self.duration] = self.points[-1]
        return pos, vel, acc

    def corridor_violation(self, times, positions) -> np.ndarray:
        """How far (m) each sample lies outside its piece's certificate region: the segment's
        parameter range for a line (exact, in its own parameter), the corner box for a loop."""
        t = np.asarray(times, dtype=float)
        out = np.zeros(len(t))
        which = self.piece_of(t)
        for i, piece in enumerate(self.pieces):
            sel = np.flatnonzero(which == i)
            if not len(sel):
                continue
            if piece.kind == "loop":
                out[sel] = outside_distance(positions[sel], piece.box)
            else:
                local = np.clip(t[sel] - piece.t0, 0.0, piece.duration)
                s = np.array([piece.traj.at_time(float(x))[0][0] for x in local]) + piece.offset
                tol = EXTREMA_TOL_M * max(1.0, piece.length)   # the round-off its certificate allows
                out[sel] = np.maximum(np.maximum(-s - tol, s - piece.length - tol), 0.0)
        return out


# ----------------------------------------------------------------------------------------
# ruckig moves


def _line_move(length: float, v0: float, v1: float, limits: Limits):
    """1-D move over ``length`` m from speed v0 to v1 (m/s), or None when ruckig cannot time it
    or its position extrema leave [0, length] (it would leave the verified segment)."""
    if length <= 0.0:
        return None
    try:
        traj = ruckig_move([0.0], [length], limits, v0=[v0], v1=[v1])
    except TrajectoryError:
        return None
    ext = traj.position_extrema[0]
    tol = EXTREMA_TOL_M * max(1.0, length)
    if ext.min < -tol or ext.max > length + tol:
        return None
    return traj


def _frame_move(start, v0, end, v1, limits: Limits, a0=None, a1=None):
    """A k-DoF move (k = len(start)) with per-axis limits = norm limits / sqrt(k), or None.
    End accelerations default to 0."""
    r = 1.0 / math.sqrt(len(start))
    a0 = np.zeros(len(start)) if a0 is None else a0
    a1 = np.zeros(len(start)) if a1 is None else a1
    if max(np.abs(v0).max(), np.abs(v1).max()) > limits.v_max * r or \
            max(np.abs(a0).max(), np.abs(a1).max()) > limits.a_max * r:
        return None
    try:
        return ruckig_move(start, end, limits, v0=v0, v1=v1, a0=a0, a1=a1, scale=r)
    except TrajectoryError:
        return None


def corner_frames(u_in: np.ndarray, u_out: np.ndarray) -> list[np.ndarray]:
    """Orthonormal axes (k, 3) a corner's moves may be timed in: the two world axes of its
    coordinate plane when the turn lies in one (its certificate is then exact), else all three
    world axes; plus the turn's own plane (e1 = u_in, e2 toward u_out), whose limits are less
    strict (/sqrt2) but whose certificate box is looser when the plane is oblique."""
    frames = []
    flat = [i for i in range(3) if abs(u_in[i]) < 1e-12 and abs(u_out[i]) < 1e-12]
    frames.append(np.eye(3)[[i for i in range(3) if i != flat[0]]] if flat else np.eye(3))
    perp = u_out - (u_out @ u_in) * u_in
    n = float(np.linalg.norm(perp))
    if n > 1e-9 and not flat:
        frames.append(np.stack([u_in, perp / n]))
    return frames


def _screened_move(vertex, axes, start, v0, end, v1, tree, boundary, limits, a0=None, a1=None):
    """A move in a corner's frame (coordinates relative to the vertex) and its screening box
    (6,), or None: the world bounding box of ruckig's per-axis extrema must lie in the boundary
    and meet no (inflated) box. Fast but not a proof (the extrema can be wrong): the moves the
    search keeps are certified afterwards by ``_certify``."""
    traj = _frame_move(start, v0, end, v1, limits, a0, a1)
    if traj is None:
        return None
    ext = traj.position_extrema
    bounds = [(e.min, e.max) for e in ext]
    corners = np.array(np.meshgrid(*bounds, indexing="ij")).reshape(len(bounds), -1).T
    world = vertex + corners @ axes
    tol = CERT_TOL_M * max(1.0, float(np.abs(vertex).max()))
    lo, hi = world.min(axis=0) - tol, world.max(axis=0) + tol
    if np.any(lo < boundary[:3]) or np.any(hi > boundary[3:]):
        return None
    if not box_free(boxes_overlapping(tree, lo, hi), lo, hi):
        return None
    return traj, np.concatenate([lo, hi])


def _corner_options(vertex, axes, u_in, u_out, speed, dist, tree, boundary, limits, params):
    """The fastest certified way round one corner entered and left at ``speed`` (m/s), ``dist``
    (m) before and after the vertex, in the frame ``axes``: a list of (trajectory, box) moves,
    or None.

    With ``dist`` 0, one loop out and back on the outside. Otherwise two moves chained through
    an apex on the outer bisector (moving along the inner bisector's direction, accelerating
    toward the inside of the turn as a car does through a bend): a single box round both ends
    would hold the inside of the turn, where the box the path hugs is."""
    fin, fout = axes @ u_in, axes @ u_out
    a, b = -dist * fin, dist * fout
    v_in, v_out = speed * fin, speed * fout
    if dist == 0.0:
        found = _screened_move(vertex, axes, a, v_in, b, v_out, tree, boundary, limits)
        return None if found is None else [found]
    outer, tangent = fin - fout, fin + fout
    if np.linalg.norm(outer) < 1e-9 or np.linalg.norm(tangent) < 1e-9:
        return None
    outer, tangent = outer / np.linalg.norm(outer), tangent / np.linalg.norm(tangent)
    best, best_t = None, np.inf
    a_axis = limits.a_max / math.sqrt(len(axes))
    for r in params.apex_distances_m:
        for f in params.apex_speed_fractions:
            for c in params.apex_accelerations:
                apex, v_apex, a_apex = r * outer, f * speed * tangent, -c * a_axis * outer
                first = _screened_move(vertex, axes, a, v_in, apex, v_apex, tree, boundary, limits, a1=a_apex)
                if first is None or first[0].duration >= best_t:
                    continue
                second = _screened_move(vertex, axes, apex, v_apex, b, v_out, tree, boundary, limits, a0=a_apex)
                if second is None:
                    continue
                t = first[0].duration + second[0].duration
                if t < best_t:
                    best, best_t = [first, second], t
    return best


def enclosure(traj, axes: np.ndarray, origin: np.ndarray, jerk_axis: float, intervals: int = 64):
    """A box (6,) that provably holds the world path ``origin + x(t) @ axes`` of a ruckig move.

    Does not trust ``position_extrema`` (community ruckig 0.19 misreports them for some
    profiles with non-zero end accelerations: found here, 4.5 mm off). Instead, on each of
    ``intervals`` equal steps h the exact state (p, v, a) at its start and the jerk limit J
    bound the motion: |x(t0 + s) - (p + v s + a s^2/2)| <= J s^3 / 6, and the quadratic's range on
    [0, h] is exact. World axis w has jerk at most J * sum_k |axes[k, w]|.
    """
    T = float(traj.duration)
    if T <= 0.0:
        x = np.asarray(traj.at_time(0.0)[0]) @ axes + origin
        return np.concatenate([x, x])
    h = T / intervals
    ts = np.arange(intervals) * h
    st = np.array([np.concatenate(traj.at_time(float(t))) for t in ts])
    k = axes.shape[0]
    p, v, a = st[:, :k] @ axes + origin, st[:, k:2 * k] @ axes, st[:, 2 * k:] @ axes
    end = np.asarray(traj.at_time(T)[0]) @ axes + origin
    slack = jerk_axis * np.abs(axes).sum(axis=0) * h ** 3 / 6.0
    q_h = p + v * h + a * h * h / 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(a != 0.0, -v / a, -1.0)
    inside = (tau > 0.0) & (tau < h)
    q_t = np.where(inside, p + v * tau + a * tau * tau / 2.0, p)
    lo = np.minimum(np.minimum(p, q_h), q_t).min(axis=0) - slack
    hi = np.maximum(np.maximum(p, q_h), q_t).max(axis=0) + slack
    return np.concatenate([np.minimum(lo, end), np.maximum(hi, end)])


def _enclose(traj, axes, origin, jerk_axis: float, fits):
    """The ``enclosure`` of a move, from the coarsest step count whose box satisfies ``fits``
    (finer steps shrink the slack, h^3, near a hugged box); None when none does."""
    for intervals in ENCLOSURE_INTERVALS:
        box = enclosure(traj, axes, origin, jerk_axis, intervals)
        if fits(box):
            return box
    return None


def _certify(moves, axes, vertex, tree, boundary, limits) -> list | None:
    """The moves of a chosen corner with their certificate boxes from ``enclosure``; None when
    any box leaves the boundary or meets an (inflated) box."""
    def free(box):
        return bool(np.all(box[:3] >= boundary[:3]) and np.all(box[3:] <= boundary[3:])
                    and box_free(boxes_overlapping(tree, box[:3], box[3:]), box[:3], box[3:]))

    out = []
    for traj, _screen_box in moves:
        box = _enclose(traj, axes, vertex, limits.j_max / math.sqrt(axes.shape[0]), free)
        if box is None:
            return None
        out.append((traj, box))
    return out


# ----------------------------------------------------------------------------------------
# the corner search


def time_blended(points, limits: Limits, tree, boundary, params: BlendParams = BlendParams(),
                 force_stop: frozenset = frozenset()) -> BlendedTrajectory:
    """Blended motion through ``points`` (K, 3), every piece certified free against ``tree``
    (the map's boxes inflated by the clearance) inside ``boundary``; the vertices in
    ``force_stop`` are stopped at. Never slower than ``time_polyline``."""
    t_begin = time.perf_counter()
    pts = _distinct(np.asarray(points, dtype=float).reshape(-1, 3))
    boundary = np.asarray(boundary, dtype=float)
    rest = time_polyline(pts, limits).duration
    if len(pts) < 2:
        raise TrajectoryError("a blended motion needs at least two distinct points")
    seg = np.diff(pts, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    dirs = seg / lengths[:, None]
    K = len(pts)
    cands: list[list[_Option]] = [[_Option(0.0, 0.0)] for _ in range(K)]   # a stop is always one
    for k in range(1, K - 1):
        if k in force_stop or dirs[k - 1] @ dirs[k] < -1 + 1e-9:   # a reversal: stop there
            continue
        for d in params.distances_m:
            if 2 * d > min(lengths[k - 1], lengths[k]):
                continue
            for f in params.speed_fractions:
                best = None
                for axes in corner_frames(dirs[k - 1], dirs[k]):
                    found = _corner_options(pts[k], axes, dirs[k - 1], dirs[k], f * limits.v_max, d, tree, boundary,
                                            limits, params)
                    if found is not None:
                        t = sum(tr.duration for tr, _ in found)
                        if best is None or t < best.duration:
                            best = _Option(f * limits.v_max, d, found, t, axes)
                if best is not None:
                    cands[k].append(best)
    lines: dict[tuple, object] = {}
    while True:
        choice = _best_chain(cands, lengths, limits, lines)
        # certify the chosen corners exactly; a failed candidate is dropped and the chain re-solved
        failed = False
        for k in range(1, K - 1):
            option = cands[k][choice[k]]
            if option.moves is None or option.certified:
                continue
            certified = _certify(option.moves, option.axes, pts[k], tree, boundary, limits)
            if certified is None:
                log.info("blend: corner %d candidate (%.2f m/s, %.2f m) failed its certificate; dropped", k,
                         option.speed, option.dist)
                del cands[k][choice[k]]
                failed = True
            else:
                option.moves, option.certified = certified, True
        if not failed:
            break
    pieces, t = [], 0.0
    blended, stopped, used = [], [], []
    for k in range(K - 1):
        a, b = cands[k][choice[k]], cands[k + 1][choice[k + 1]]
        move = lines[_line_key(k, a, b)]
        pieces.append(Piece("line", t, move.duration, move, pts[k].copy(), dirs[k][None, :],
                            offset=a.dist, length=float(lengths[k])))
        t += move.duration
        if k + 1 < K - 1:
            if b.moves is None:
                stopped.append(k + 1)
                continue
            for traj, box in b.moves:
                pieces.append(Piece("loop", t, traj.duration, traj, pts[k + 1].copy(), b.axes, box=box,
                                    corner=k + 1))
                # the corridor: the certificate box grown face by face into the free space around it
                grown = grow_box(tree, boundary, box, params.corridor)
                used.append(grown if grown is not None else box)
                t += traj.duration
            blended.append(k + 1)
    out = BlendedTrajectory(pts, pieces, used, blended, stopped, rest, time.perf_counter() - t_begin)
    if out.duration > rest * (1 + 1e-12) and not set(range(1, K - 1)) <= set(force_stop):
        # cannot happen beyond round-off (stopping everywhere is a candidate); keep the promise regardless
        log.warning("blended timing %.6f s is slower than rest-to-rest %.6f s; stopping at every corner",
                    out.duration, rest)
        return time_blended(pts, limits, tree, boundary, params, frozenset(range(1, K - 1)))
    return out


def _best_chain(cands: list, lengths: np.ndarray, limits: Limits, lines: dict) -> list:
    """Dynamic programme over the vertices: the index of each vertex's candidate in the fastest
    chain. ``lines`` caches the straight moves by ``_line_key``; None = infeasible."""
    K = len(cands)
    best_t = [np.array([0.0])]
    back: list[np.ndarray] = [np.array([-1])]
    for k in range(1, K):
        costs = np.full(len(cands[k]), np.inf)
        arg = np.full(len(cands[k]), -1)
        for c, after in enumerate(cands[k]):
            for b, before in enumerate(cands[k - 1]):
                if not np.isfinite(best_t[k - 1][b]):
                    continue
                key = _line_key(k - 1, before, after)
                if key not in lines:
                    lines[key] = _line_move(lengths[k - 1] - before.dist - after.dist, before.speed, after.speed,
                                            limits)
                move = lines[key]
                if move is None:
                    continue
                total = best_t[k - 1][b] + move.duration + after.duration
                if total < costs[c]:
                    costs[c], arg[c] = total, b
        best_t.append(costs)
        back.append(arg)
    if not np.isfinite(best_t[-1][0]):
        raise TrajectoryError("no timing found for this path (even rest-to-rest failed)")
    choice = [0] * K
    for k in range(K - 1, 0, -1):
        choice[k - 1] = int(back[k][choice[k]])
    return choice


def _line_key(segment: int, before: _Option, after: _Option) -> tuple:
    """A straight move is fixed by its segment and the speeds and distances at its two ends."""
    return segment, before.speed, before.dist, after.speed, after.dist


def _distinct(pts: np.ndarray) -> np.ndarray:
    """The polyline without repeated consecutive vertices."""
    if len(pts) < 2:
        return pts
    keep = np.concatenate([[True], np.any(np.diff(pts, axis=0) != 0, axis=1)])
    return pts[keep]
