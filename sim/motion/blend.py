"""Blended execution: a jerk-limited motion through a verified polyline that stops at no
corner it need not, every piece certified inside free space.

Why the corners move: our paths are shortest paths, so every bend hugs a box on the inside
of the turn and a curve cut through the corner has no room. The motion takes each bend the
way a racing line does: its vertex moves out (along the outer bisector, or sideways along
either segment's outward normal, which widens a hairpin) by a little more than the depth of
the curve that will round it, and a clothoid-arc-clothoid fillet (``sim.motion.fillet``) rounds the
moved vertex at a constant speed. The segments between moved vertices are re-verified
exactly (the slab test against the boxes inflated by the clearance); along them the robot
runs 1-D ruckig moves between the corner speeds.

Certificates, per piece:
- a straight stays on its verified (possibly moved) segment: its 1-D position extrema lie in
  the segment's parameter range;
- a fillet lies in its chord boxes (``sim.motion.fillet``), each proved free by an exact box-vs-box
  test; merged along the curve while their union stays free, then grown face by face into the
  free space (``planners.corridor.grow_box``), they are the corridor the report counts.

Limits are norms, exactly: a straight moves along one line; a fillet has constant speed, so
|v| = s, |a| = s^2 kappa and |j| = s^3 sqrt(kappa'^2 + kappa^4), each within its limit.

The search, in two stages: a dynamic programme over the chain of vertices chooses each
vertex's move and speed, estimating each fillet as if its neighbours moved alike (the bend
keeps its directions) and each straight by the closed-form time of a jerk-limited speed
change (ruckig's own answer to ~1e-10 s here); then, on the chosen polyline, an exact
programme over the corner speeds alone (a grid, then half a step either side of each choice)
places every fillet between its actual neighbours, certifies it and times the straights with
ruckig. The estimate is redone once with the chosen
neighbours and the better result kept. The whole search runs at each speed of a fixed grid (2^(k/2) m/s: the one at or above v_max,
played slower, and those below it, until no motion at that speed could beat the best found:
every one passes within a known distance of each vertex, so it is at least as long as the
gaps between those balls, each fillet kept no deeper than its vertex's cap so that the
distance is known; and never below ``ladder_floor``) and keeps the fastest; as the grid
and its floor do not move with v_max, raising v_max never slows the motion.

Dense polylines: before the search, vertices that lie within ``BlendParams.chord_tol_m`` of a
free chord over them are passed as part of it (``planners.smoothing.coarsen``, decided by the
polyline and the boxes alone, so the same at any limits): a path sampled every few
centimetres along a smooth curve is searched as the corners of its chords, and flown at about
the speed its curvature allows; the work is then per chord corner, not per vertex, and there
is no cap on either. A stop at the original vertex is always an option, and
the result is checked against stopping everywhere, so it is never slower than rest-to-rest.
Only community ruckig's offline ``calculate`` is used (never ``intermediate_positions``,
which needs the cloud).
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace

import numba
import numpy as np

from planners.collision import segments_free_tree
from planners.corridor import CorridorParams, grow_box, outside_distance
from planners.smoothing import coarsen
from sim.motion.fillet import (
    MAX_TURN_RAD,
    MIN_TURN_RAD,
    Fillet,
    certified_boxes,
    certified_free,
    fitting_speed,
    merged_boxes,
    place,
    placed,
    turn_angle,
)
from sim.motion.trajectory import (
    LIMIT_RANGE,
    Limits,
    TrajectoryError,
    grouped,
    line_states,
    lower_bound_s,
    ruckig_move,
    sample_times,
    time_polyline,
)

log = logging.getLogger(__name__)

EXTREMA_TOL_M = 1e-12        # round-off allowed in a straight's 1-D extrema (times its length)


@dataclass(frozen=True)
class BlendParams:
    """The search grid. ``speed_fractions``: corner speeds (of v_max) tried with vertex moves;
    ``exact_speed_fractions``: corner speeds tried on the chosen polyline; a vertex moves by
    its fillet's depth plus ``gap_m`` plus each of ``extra_offsets_m`` (m), at most
    ``max_offset_m``; ``rounds``: estimate passes (see the module docstring); ``corridor``:
    how far the reported corridor boxes grow round the certificates; ``chord_tol_m``: a
    vertex within this of a free chord over its neighbours is passed as part of that chord
    (``planners.smoothing.coarsen``), so a dense polyline along a smooth curve is searched as
    the few corners of its chords (0: every vertex is a corner)."""

    speed_fractions: tuple = (1.0, 0.8, 0.65, 0.5, 0.35)
    exact_speed_fractions: tuple = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2)
    gap_m: float = 0.02
    extra_offsets_m: tuple = (0.0, 0.25, 0.5, 0.75)
    max_offset_m: float = 2.0
    rounds: int = 2
    corridor: CorridorParams = field(default_factory=CorridorParams)
    chord_tol_m: float = 0.1


@dataclass
class Piece:
    """One certified piece starting at ``t0`` for ``duration`` seconds: ``kind`` 'line' (at
    ``origin + direction * (offset + s(t))``, s from the 1-D ruckig ``traj``, on a verified
    segment of ``length`` m) or 'curve' (a ``sim.motion.fillet.FilletMotion`` in world coordinates,
    inside its chord ``boxes``). ``corners``: the polyline vertices whose blend this piece is
    part of (a curve's vertex; a line's moved end vertices)."""

    kind: str
    t0: float
    duration: float
    traj: object
    origin: np.ndarray | None = None       # line only
    direction: np.ndarray | None = None    # line only, unit (3,)
    offset: float = 0.0
    length: float = 0.0
    boxes: np.ndarray | None = None        # curve only
    corners: tuple = ()


@dataclass
class BlendedTrajectory:
    """A timed motion through ``points`` (the verified polyline) made of certified pieces.

    Offers what the rollout needs of a trajectory: ``duration``, ``t0`` / ``durations`` (piece
    boundaries, checked by the rollout), ``sample``, ``positions`` and ``states``."""

    points: np.ndarray
    pieces: list
    corridor: list                    # free boxes (6,): each fillet's certificate boxes, grown face by face
    blended: list                     # polyline vertex indices passed without stopping
    stopped: list                     # interior vertices where the robot stops
    rest_to_rest_s: float             # the stop-everywhere duration on the same polyline
    vertices: np.ndarray | None = None   # the polyline actually followed (moved vertices)
    compute_s: float = 0.0
    pace: float = 1.0                 # the pieces play at this fraction (<= 1) of their planned speed
    searches: int = 0                 # speeds of the ladder searched (``speed_ladder``)
    note: str = ""                    # why no corner was searched, when none was
    searched: np.ndarray | None = None   # indices of the points the search took as corners (the chords' ends)

    @property
    def t0(self) -> np.ndarray:
        return np.array([p.t0 for p in self.pieces]) / self.pace

    @property
    def durations(self) -> np.ndarray:
        return np.array([p.duration for p in self.pieces]) / self.pace

    @property
    def duration(self) -> float:
        return float(self.pieces[-1].t0 + self.pieces[-1].duration) / self.pace if self.pieces else 0.0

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
        planned = t * self.pace          # slowed by pace: v scales by pace, a by pace^2
        for i, sel in grouped(self.piece_of(t)):
            piece = self.pieces[i]
            local = np.clip(planned[sel] - piece.t0, 0.0, piece.duration)
            if piece.kind == "curve":
                pos[sel], vel[sel], acc[sel] = piece.traj.states(local)
                continue
            q = line_states(piece.traj, local)
            pos[sel] = piece.origin + (q[:, :1] + piece.offset) * piece.direction
            vel[sel] = q[:, 1:2] * piece.direction
            acc[sel] = q[:, 2:3] * piece.direction
        vel *= self.pace
        acc *= self.pace ** 2
        pos[t <= 0.0] = self.points[0]
        pos[t >= self.duration] = self.points[-1]
        return pos, vel, acc

    def corridor_violation(self, times, positions) -> np.ndarray:
        """How far (m) each sample lies outside its piece's certificate region: the segment's
        parameter range for a line (exact, in its own parameter), the nearest chord box for a
        curve."""
        t = np.asarray(times, dtype=float)
        out = np.zeros(len(t))
        for i, sel in grouped(self.piece_of(t)):
            piece = self.pieces[i]
            if piece.kind == "curve":
                out[sel] = np.min([outside_distance(positions[sel], b) for b in piece.boxes], axis=0)
            else:
                local = np.clip(t[sel] * self.pace - piece.t0, 0.0, piece.duration)
                s = line_states(piece.traj, local)[:, 0] + piece.offset
                tol = EXTREMA_TOL_M * max(1.0, piece.length)   # the round-off its certificate allows
                out[sel] = np.maximum(np.maximum(-s - tol, s - piece.length - tol), 0.0)
        return out


PROGRESS_CORNERS = 200      # a search of at least this many corners is announced (it takes seconds)


def time_blended(points, limits: Limits, tree, boundary, params: BlendParams = BlendParams(),
                 force_stop: frozenset = frozenset(), progress=None) -> BlendedTrajectory:
    """Blended motion through ``points`` (K, 3), every piece certified free against ``tree``
    (the map's boxes inflated by the clearance) inside ``boundary``; the vertices in
    ``force_stop`` are stopped at, unmoved. Never slower than ``time_polyline``. ``progress``
    (a callable taking a line) hears of each search of a long polyline."""
    t_begin = time.perf_counter()
    pts = _distinct(np.asarray(points, dtype=float).reshape(-1, 3))
    if len(pts) < 2:
        raise TrajectoryError("a blended motion needs at least two distinct points")
    boundary = np.asarray(boundary, dtype=float)
    stopping = time_polyline(pts, limits)
    rest = stopping.duration
    fixed = np.zeros(len(pts), dtype=bool)
    fixed[[k for k in force_stop if 0 < k < len(pts) - 1]] = True
    keep = coarsen(pts, boundary, tree, params.chord_tol_m, fixed)   # decided by the polyline alone
    w = pts[keep]
    stops = frozenset(np.flatnonzero(fixed[keep]).tolist())
    chain, pace, searches, note = None, 1.0, 0, ""
    reach = _reach_speed(w, limits, params)
    floor = ladder_floor(reach)
    if limits.v_max < floor:
        note = (f"v_max {limits.v_max:g} m/s is below the blend's floor for this path, {floor:.3g} m/s, "
                "where a stop costs next to nothing; it stops at every corner")
        log.info("blend: %s", note)
    elif not frozenset(range(1, len(w) - 1)) <= stops:
        for v in speed_ladder(limits, reach):
            p = 1.0 if v <= limits.v_max else limits.v_max / v
            at_v = replace(limits, v_max=v)
            if chain is not None and lower_bound_s(_visit_length(w, _vertex_reach(w, at_v, params, stops)),
                                                   at_v) / p >= chain.duration / pace:
                break          # no motion at this or any lower speed can beat the best found (exact pruning)
            if progress is not None and len(w) - 2 >= PROGRESS_CORNERS:
                progress(f"blend: searching {len(w) - 2} corners at {v:.3g} m/s (speed {searches + 1} of the ladder) ...")
            found = _search(w, at_v, tree, boundary, params, stops)
            searches += 1
            if chain is None or found.duration / p < chain.duration / pace:
                chain, pace = found, p
    chords = stopping if len(w) == len(pts) else time_polyline(w, limits)   # stops at the chords' corners only
    if chain is None or chain.duration / pace > chords.duration * (1 + 1e-12):
        if chain is not None:
            log.info("blend: the blended timing is slower than rest-to-rest; stopping at every corner")
        chain, pace = _stops(chords), 1.0    # rest-to-rest at the limits themselves
    if chain.duration > rest * (1 + 1e-12):
        chain, w, keep = _stops(stopping), pts, np.arange(len(pts))
    out = _trajectory(w, chain, rest, tree, boundary, params.corridor, keep, len(pts))
    out.points, out.searched = pts, keep
    out.pace, out.searches, out.note = pace, searches, note
    out.compute_s = time.perf_counter() - t_begin
    return out


LADDER_PER_OCTAVE = 2        # the speed grid: the blend plans at v_max = 2**(k / LADDER_PER_OCTAVE) m/s
LADDER_OCTAVES = 8           # ... down to reach / 2**LADDER_OCTAVES at the lowest (``ladder_floor``)


def ladder_floor(reach: float) -> float:
    """The slowest speed (m/s) the blend plans at: ``LADDER_OCTAVES`` octaves below ``reach``
    (a speed no blended motion through the path can exceed; the path and a, j set it, not
    v_max), and never below what Limits take. Below it a stop costs next to nothing against
    the cruise, and a v_max under it stops at every corner: the floor does not move with
    v_max, so raising v_max still never slows the motion."""
    return max(LIMIT_RANGE[0], reach * 2.0 ** -LADDER_OCTAVES)


def speed_ladder(limits: Limits, reach: float) -> list[float]:
    """The v_max values (m/s, descending) the blend plans at: the grid speed at or just above
    ``min(v_max, reach)`` (``reach`` itself when that is lower: no motion on the path goes
    faster), then every grid speed below it down to ``ladder_floor(reach)``. A plan above v_max is played slower (all speeds
    by v_max / its speed, accelerations by the square, jerks by the cube), so each is feasible.
    The grid does not move with v_max, which makes raising v_max never slow the motion: every
    plan a lower v_max could pick is offered again, at the same or a faster pace."""
    def grid(k: int) -> float:
        return 2.0 ** (k / LADDER_PER_OCTAVE)

    floor = ladder_floor(reach)
    cap = max(min(limits.v_max, reach), floor)
    top = math.ceil(math.log2(cap) * LADDER_PER_OCTAVE - 1e-9)
    first = max(min(grid(top), reach), floor)
    bottom = math.ceil(math.log2(floor) * LADDER_PER_OCTAVE - 1e-9)
    return [first] + [grid(k) for k in range(top - 1, bottom - 1, -1) if grid(k) < first * (1 - 1e-9)]


def _reach_speed(pts: np.ndarray, limits: Limits, params: BlendParams) -> float:
    """A speed (m/s) no blended motion through ``pts`` can exceed: the peak of a rest-to-rest
    move, under a and j, over the longest curve the moves can make (each moved vertex
    lengthens its two segments by at most ``max_offset_m``)."""
    length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) + 2 * params.max_offset_m * max(len(pts) - 2, 0)
    lo, hi = 0.0, max(limits.v_max, 1.0)
    while float(hi * _speed_change(np.array(hi), limits)) < length:
        hi *= 2.0
    for _ in range(60):                    # the rest-to-rest distance hi * t(hi) grows with the peak
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if float(mid * _speed_change(np.array(mid), limits)) < length else (lo, mid)
    return hi


TURN_MARGIN_RAD = 1.0   # a fillet may turn this much more than its vertex's bend (moved neighbours), no deeper


def _vertex_reach(pts: np.ndarray, limits: Limits, params: BlendParams, force_stop) -> np.ndarray:
    """How close (m) every blended motion the search makes through ``pts`` at speeds up to
    ``limits.v_max`` passes to each vertex: 0 at the ends and the forced stops; elsewhere the
    largest move the search makes there (its fillet's depth plus ``gap_m`` and the largest
    extra, at most ``max_offset_m``; none where the bend is not rounded) plus the deepest fillet
    the search keeps there (``_depth_caps``: it passes through that fillet's midpoint)."""
    turns = _turns(pts)
    out = _depth_caps(pts, limits, force_stop, turns)
    for k in np.flatnonzero(out):
        if MIN_TURN_RAD < turns[k] < MAX_TURN_RAD:
            depth = Fillet.make(float(turns[k]), limits.v_max, limits).depth_m
            out[k] += min(params.max_offset_m, depth + params.gap_m + max(params.extra_offsets_m, default=0.0))
    return out


def _turns(pts: np.ndarray) -> np.ndarray:
    """The bend (rad) at each vertex of a polyline of distinct points; 0 at its ends."""
    out = np.zeros(len(pts))
    for k in range(1, len(pts) - 1):
        u_in, u_out = pts[k] - pts[k - 1], pts[k + 1] - pts[k]
        out[k] = turn_angle(u_in / np.linalg.norm(u_in), u_out / np.linalg.norm(u_out))
    return out


def _depth_caps(pts: np.ndarray, limits: Limits, force_stop, turns: np.ndarray | None = None) -> np.ndarray:
    """The deepest fillet (m) the search keeps at each vertex at speeds up to ``limits.v_max``:
    the one for its bend plus ``TURN_MARGIN_RAD`` at v_max (the sharpest blended turn where the
    bend itself is not rounded); 0 at the ends and the forced stops. Fillets grow with their
    turn and speed, so the cap bounds every fillet the search could keep there. ``turns``:
    ``_turns(pts)`` when the caller has them."""
    out = np.zeros(len(pts))
    for k, turn in enumerate(_turns(pts) if turns is None else turns):
        if 0 < k < len(pts) - 1 and k not in force_stop:
            bend = turn + TURN_MARGIN_RAD if MIN_TURN_RAD < turn < MAX_TURN_RAD else MAX_TURN_RAD
            out[k] = Fillet.make(float(min(bend, MAX_TURN_RAD)), limits.v_max, limits).depth_m
    return out


def _visit_length(pts: np.ndarray, radii: np.ndarray) -> float:
    """A lower bound (m) on the length of any curve from ``pts[0]`` to ``pts[-1]`` that passes
    within ``radii[k]`` of every ``pts[k]`` in order: the best, over chains of vertices from the
    first to the last, of the gaps between their balls (a dynamic programme, O(K^2))."""
    best = np.full(len(pts), -np.inf)
    best[0] = 0.0
    for k in range(1, len(pts)):
        gap = np.linalg.norm(pts[:k] - pts[k], axis=1) - radii[:k] - radii[k]
        best[k] = float(np.max(best[:k] + np.maximum(gap, 0.0)))
    return float(best[-1])


@dataclass
class _Option:
    """A way through a vertex: its (moved) ``vertex``, ``speed`` m/s (0: a stop there), the
    fillet's ``tangent`` (m from the vertex to its ends) and ``duration`` (s), and, once
    placed exactly, the fillet ``motion`` and its certificate ``boxes``."""

    speed: float
    vertex: np.ndarray
    tangent: float = 0.0
    duration: float = 0.0
    motion: object = None
    boxes: np.ndarray | None = None


@dataclass
class _Chain:
    """The chosen option of every vertex and the 1-D move of every straight (None: length 0)."""

    opts: list
    lines: list

    @property
    def duration(self) -> float:
        return sum(m.duration for m in self.lines if m is not None) + sum(o.duration for o in self.opts)


def _search(pts, limits, tree, boundary, params: BlendParams, force_stop) -> _Chain:
    """The chosen option of every vertex (see the module docstring for the two stages)."""
    K = len(pts)
    opts = [[_Option(0.0, pts[k])] if k in (0, K - 1) or k in force_stop else
            _estimated_options(pts, k, limits, tree, boundary, params) for k in range(K)]
    caps = _depth_caps(pts, limits, force_stop)
    best, frees = None, {}     # the rounds move no option's vertex: their segments are checked once
    for rnd in range(params.rounds):
        choice = _dp(opts, limits, tree, boundary, exact=False, frees=frees)
        w = np.array([opts[k][choice[k]].vertex for k in range(K)])
        chain = _timed_on(w, limits, tree, boundary, params, caps)
        if best is None or chain.duration < best.duration:
            best = chain
        if rnd + 1 < params.rounds:
            opts = [[_reestimated(o, w[k - 1], w[k + 1], limits) for o in opts[k]] if 0 < k < K - 1 else opts[k]
                    for k in range(K)]
    return best


def _stops(stopping) -> _Chain:
    """The chain that stops at every vertex of ``stopping`` (``time_polyline`` of distinct
    points), unmoved, with its rest-to-rest moves: what the search gives when every vertex is
    a forced stop, without searching. A segment too short for a float norm has no move there."""
    pts = stopping.points
    moves = iter([traj for *_, traj in stopping.segments])
    return _Chain([_Option(0.0, p) for p in pts],
                  [next(moves) if float(np.linalg.norm(b - a)) > 0.0 else None for a, b in zip(pts[:-1], pts[1:])])


def _estimated_options(pts, k, limits, tree, boundary, params: BlendParams) -> list[_Option]:
    """Vertex k's options: the stop, and per corner speed a fillet round the vertex unmoved or
    moved by the fillet's depth plus the gap (plus each extra) along the outer bisector or
    either segment's outward normal; each estimated with the bend's own directions and kept
    only if that estimate is certified free."""
    out = [_Option(0.0, pts[k])]
    u_in = (pts[k] - pts[k - 1]) / np.linalg.norm(pts[k] - pts[k - 1])
    u_out = (pts[k + 1] - pts[k]) / np.linalg.norm(pts[k + 1] - pts[k])
    turn = turn_angle(u_in, u_out)
    outer = u_in - u_out
    if not MIN_TURN_RAD < turn < MAX_TURN_RAD or np.linalg.norm(outer) < 1e-9:
        return out
    n_in = -(u_out - (u_out @ u_in) * u_in)
    n_out = u_in - (u_in @ u_out) * u_out
    dirs = [d / np.linalg.norm(d) for d in (outer, n_in, n_out)]
    reach = min(np.linalg.norm(pts[k] - pts[k - 1]), np.linalg.norm(pts[k + 1] - pts[k])) + 2 * params.max_offset_m
    for s in corner_speeds(params.speed_fractions, turn, reach, limits):
        fillet = Fillet.make(turn, s, limits)
        if fillet.tangent_m > reach:   # cannot fit between its neighbours however the vertex moves
            continue
        for delta in dict.fromkeys([0.0] + [fillet.depth_m + params.gap_m + e for e in params.extra_offsets_m]):
            if delta > params.max_offset_m:
                continue
            for d in (dirs[:1] if delta == 0.0 else dirs):
                v = pts[k] + delta * d
                if certified_free(placed(fillet, v, u_in, u_out), tree, boundary):
                    out.append(_Option(s, v, fillet.tangent_m, fillet.duration))
    return out


def corner_speeds(fractions, turn: float, reach_m: float, limits: Limits) -> list[float]:
    """Corner speeds to try (m/s): ``fractions`` of v_max; or, when the fillet of even the
    smallest of them would not fit within ``reach_m`` of the vertex, the same fractions of the
    fastest speed whose fillet fits (``sim.motion.fillet.fitting_speed``). So a corner's speeds do not
    shrink to none when v_max grows past what the corner can use: raising v_max does not turn a
    blended corner into a stop."""
    low = min(fractions) * limits.v_max
    if Fillet.make(turn, low, limits).tangent_m <= reach_m:
        return [f * limits.v_max for f in fractions]
    fit = fitting_speed(turn, reach_m, limits)
    return [f * fit for f in fractions if f * fit > 0.0]


def _reestimated(o: _Option, prev: np.ndarray, nxt: np.ndarray, limits: Limits) -> _Option:
    """``o`` with its fillet's tangent and duration for the turn between ``prev`` and ``nxt``."""
    if o.speed == 0.0 or np.array_equal(o.vertex, prev) or np.array_equal(o.vertex, nxt):
        return o
    u_in, u_out = o.vertex - prev, nxt - o.vertex
    turn = turn_angle(u_in / np.linalg.norm(u_in), u_out / np.linalg.norm(u_out))
    if not MIN_TURN_RAD < turn < MAX_TURN_RAD:
        return o
    fillet = Fillet.make(turn, o.speed, limits)
    return _Option(o.speed, o.vertex, fillet.tangent_m, fillet.duration)


def _timed_on(w: np.ndarray, limits: Limits, tree, boundary, params: BlendParams, caps: np.ndarray) -> _Chain:
    """The fastest options along the (moved, verified) polyline ``w`` over the corner speeds
    alone: every fillet placed between its actual neighbours, fitted to its segments, no deeper
    than its vertex's cap (``caps``, m; 0: a stop) and certified; the straights timed by ruckig.
    A second pass adds the speeds half a grid step either side of each chosen one."""
    K = len(w)
    movable = [0 < k < K - 1 and caps[k] > 0 for k in range(K)]

    def option(k: int, speed: float) -> _Option | None:
        motion = place(speed, w[k - 1], w[k], w[k + 1], limits)
        if motion is not None and motion.fillet.depth_m > caps[k]:
            return None        # the pruning's bound (``_vertex_reach``) counts on it
        boxes = None if motion is None else certified_boxes(motion, tree, boundary)
        return None if boxes is None else _Option(speed, w[k], motion.fillet.tangent_m, motion.duration, motion, boxes)

    def speeds(k: int) -> list[float]:
        u_in, u_out = w[k] - w[k - 1], w[k + 1] - w[k]
        l_in, l_out = float(np.linalg.norm(u_in)), float(np.linalg.norm(u_out))
        if l_in == 0.0 or l_out == 0.0:
            return [f * limits.v_max for f in params.exact_speed_fractions]
        turn = turn_angle(u_in / l_in, u_out / l_out)
        if not MIN_TURN_RAD < turn < MAX_TURN_RAD:
            return []
        return corner_speeds(params.exact_speed_fractions, turn, min(l_in, l_out), limits)

    opts = [[_Option(0.0, w[k])] + ([o for sp in speeds(k) if (o := option(k, sp)) is not None] if movable[k] else [])
            for k in range(K)]
    moves: dict = {}       # the straights ruckig timed, shared by both passes and the result
    choice = _dp(opts, limits, tree, boundary, exact=True, moves=moves)
    fr = sorted(params.exact_speed_fractions)
    half = min(b - a for a, b in zip(fr, fr[1:])) / 2 * limits.v_max if len(fr) > 1 else 0.0
    if half > 0:
        for k in range(K):
            s = opts[k][choice[k]].speed
            if not movable[k]:
                continue
            for speed in (s - half, s + half) if s > 0 else (fr[0] * limits.v_max - half,):
                if 0 < speed <= limits.v_max and (o := option(k, speed)) is not None:
                    opts[k].append(o)
        choice = _dp(opts, limits, tree, boundary, exact=True, moves=moves)
    chosen = [opts[k][choice[k]] for k in range(K)]
    lines = [moves[id(a), id(b)] for a, b in zip(chosen[:-1], chosen[1:])]
    return _Chain(chosen, [None if m == "none" else m for m in lines])


def _dp(opts, limits, tree, boundary, exact: bool, moves: dict | None = None, frees: dict | None = None) -> list[int]:
    """The index of each vertex's option in the fastest chain (by the options' tangents and
    durations); ``exact``, ``moves`` and ``frees`` as for ``_pair_costs``. Raises TrajectoryError when no
    chain is feasible (cannot happen while the stops at the verified vertices are options)."""
    K = len(opts)
    best = np.zeros(1)
    back = []
    for k in range(K - 1):
        total = best[:, None] + _pair_costs(opts[k], opts[k + 1], limits, tree, boundary, exact, moves, frees)
        back.append(np.argmin(total, axis=0))
        best = total[back[-1], np.arange(total.shape[1])]
    if not np.isfinite(best[0]):
        raise TrajectoryError("no timing found for this path (even rest-to-rest failed)")
    choice = [0] * K
    for k in range(K - 1, 0, -1):
        choice[k - 1] = int(back[k - 1][choice[k]])
    return choice


def _pair_costs(A: list, B: list, limits, tree, boundary, exact: bool, moves: dict | None = None,
                frees: dict | None = None) -> np.ndarray:
    """Time (s) from each option of a vertex to each of the next one's (the straight plus the
    next fillet); inf where the segment between them is blocked or the straight infeasible.
    ``exact``: the straights timed by ruckig (``_line``, kept in ``moves`` by the options'
    ids when given), else by ``_straight_estimate``. ``frees``: the segments' verdicts between
    the two vertex sets, kept by their coordinates, when given."""
    va = np.array([o.vertex for o in A])
    vb = np.array([o.vertex for o in B])
    # many options share a vertex (every speed of an unmoved one): each segment checked once
    ua, ia = np.unique(va, axis=0, return_inverse=True)
    ub, ib = np.unique(vb, axis=0, return_inverse=True)
    key = ua.tobytes(), ub.tobytes()
    free = None if frees is None else frees.get(key)
    if free is None:
        free = segments_free_tree(boundary, tree, np.repeat(ua, len(ub), axis=0),
                                  np.tile(ub, (len(ua), 1))).reshape(len(ua), len(ub))
        if frees is not None:
            frees[key] = free
    free = free[np.ix_(ia.ravel(), ib.ravel())]
    length = np.linalg.norm(vb[None, :, :] - va[:, None, :], axis=2) \
        - np.array([o.tangent for o in A])[:, None] - np.array([o.tangent for o in B])[None, :]
    v0 = np.repeat(np.array([o.speed for o in A])[:, None], len(B), axis=1)
    v1 = np.repeat(np.array([o.speed for o in B])[None, :], len(A), axis=0)
    after = np.array([o.duration for o in B])[None, :]
    if not exact:
        return np.where(free, _straight_estimate(length, v0, v1, limits), np.inf) + after
    moves = {} if moves is None else moves
    cost = np.full((len(A), len(B)), np.inf)
    for i, j in zip(*np.nonzero(free)):
        key = id(A[i]), id(B[j])
        if key not in moves:
            moves[key] = _line(float(length[i, j]), float(v0[i, j]), float(v1[i, j]), limits)
        move = moves[key]
        if move is not None:
            cost[i, j] = (0.0 if move == "none" else move.duration) + after[0, j]
    return cost


def _line(length: float, v0: float, v1: float, limits: Limits):
    """The 1-D ruckig move over ``length`` m from v0 to v1 (m/s) staying in [0, length];
    'none' for a zero-length straight between equal speeds; None when infeasible."""
    if length < 1e-12:
        return "none" if abs(v0 - v1) < 1e-12 and length >= -1e-12 and v0 > 0 else None
    try:
        traj = ruckig_move([0.0], [length], limits, v0=[v0], v1=[v1])
    except TrajectoryError:
        return None
    ext = traj.position_extrema[0]
    tol = EXTREMA_TOL_M * max(1.0, length)
    return traj if ext.min >= -tol and ext.max <= length + tol else None


def _speed_change(dv: np.ndarray, limits: Limits) -> np.ndarray:
    """Time (s) of a jerk-limited speed change by ``dv`` m/s, from and to zero acceleration."""
    a, j = limits.a_max, limits.j_max
    return np.where(dv >= a * a / j, dv / a + a / j, 2.0 * np.sqrt(np.maximum(dv, 0.0) / j))


def _straight_estimate(length, v0, v1, limits: Limits) -> np.ndarray:
    """Time (s) of a 1-D jerk-limited straight of ``length`` m from v0 to v1 (arrays of one
    shape): speed up to a peak, cruise, slow down (each change symmetric, so it covers its mean
    speed times its duration); inf when even the direct change does not fit."""
    length, v0, v1 = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (length, v0, v1)))
    out = np.empty(length.shape)
    _estimate_kernel(length.ravel(), v0.ravel(), v1.ravel(), float(limits.a_max), float(limits.j_max),
                     float(limits.v_max), out.reshape(-1))
    return out


@numba.njit(cache=True, nogil=True)
def _change(dv: float, a: float, j: float) -> float:
    return dv / a + a / j if dv >= a * a / j else 2.0 * math.sqrt(max(dv, 0.0) / j)


@numba.njit(cache=True, nogil=True)
def _covered(vp: float, s0: float, s1: float, a: float, j: float) -> float:
    """Distance (m) covered speeding from s0 up to the peak vp and down to s1 (each change
    symmetric: its mean speed times its duration)."""
    return (s0 + vp) / 2 * _change(vp - s0, a, j) + (vp + s1) / 2 * _change(vp - s1, a, j)


@numba.njit(cache=True, nogil=True)
def _estimate_kernel(length, v0, v1, a, j, v_max, out):
    """``_straight_estimate`` element by element (the matrices of every option pair: compiled,
    as they are the search's inner loop)."""
    for i in range(length.shape[0]):
        L, s0, s1 = length[i], v0[i], v1[i]
        lo = max(s0, s1)
        if _covered(lo, s0, s1, a, j) > L + 1e-12:
            out[i] = math.inf
            continue
        lo_, hi_ = lo, v_max
        if _covered(hi_, s0, s1, a, j) <= L:
            lo_ = hi_
        for _ in range(30):                # bisection on the peak speed (the distance grows with it)
            mid = (lo_ + hi_) / 2
            if _covered(mid, s0, s1, a, j) <= L:
                lo_ = mid
            else:
                hi_ = mid
        cruise = max(L - _covered(lo_, s0, s1, a, j), 0.0)
        out[i] = _change(lo_ - s0, a, j) + _change(lo_ - s1, a, j) + (cruise / lo_ if lo_ > 0 else 0.0)


def _trajectory(pts: np.ndarray, chain: _Chain, rest: float, tree, boundary,
                corridor: CorridorParams, index: np.ndarray, total: int) -> BlendedTrajectory:
    """The pieces of a chain through ``pts``, back to back from t = 0; each fillet's chord boxes
    merged where their union stays free, and each merged box grown face by face for the
    corridor. ``pts[k]`` is vertex ``index[k]`` of the ``total`` the caller numbers (those
    between are passed on chords): the corners, blended and stopped vertices are in its numbers."""
    K = len(pts)
    pieces, free_boxes, t = [], [], 0.0
    moved = {k for k in range(K) if not np.array_equal(chain.opts[k].vertex, pts[k])}
    for k in range(K - 1):
        a, b, move = chain.opts[k], chain.opts[k + 1], chain.lines[k]
        seg = b.vertex - a.vertex
        length = float(np.linalg.norm(seg))
        if move is not None:
            pieces.append(Piece("line", t, move.duration, move, a.vertex.copy(), seg / length, offset=a.tangent,
                                length=length, corners=tuple(int(index[c]) for c in sorted({k, k + 1} & moved))))
            t += move.duration
        if b.motion is not None:
            boxes = merged_boxes(b.boxes, tree, boundary)
            pieces.append(Piece("curve", t, b.motion.duration, b.motion, boxes=boxes,
                                corners=(int(index[k + 1]),)))
            for box in boxes:
                grown = grow_box(tree, boundary, box, corridor)
                free_boxes.append(box if grown is None else grown)
            t += b.motion.duration
    stopped = [int(index[k]) for k in range(1, K - 1) if chain.opts[k].motion is None]
    blended = sorted(set(range(1, total - 1)) - set(stopped))
    return BlendedTrajectory(pts, pieces, free_boxes, blended, stopped, rest,
                             vertices=np.array([o.vertex for o in chain.opts]))


def _distinct(pts: np.ndarray) -> np.ndarray:
    """The polyline without repeated consecutive vertices."""
    if len(pts) < 2:
        return pts
    keep = np.concatenate([[True], np.any(np.diff(pts, axis=0) != 0, axis=1)])
    return pts[keep]
