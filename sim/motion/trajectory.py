"""Jerk-limited time parameterisation of a verified polyline with ruckig.

Each segment is a rest-to-rest 1-DoF ruckig profile along the segment's arc length, mapped
to 3-D on that segment, so the executed motion never leaves the verified segments (the
deviation is floating-point round-off). Only ``Ruckig.calculate`` is used, offline; the
community ruckig's ``intermediate_positions`` (a cloud API) is never touched.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import ruckig

from sim.rows import Rows


class TrajectoryError(ValueError):
    """Invalid limits or a polyline ruckig cannot time."""


DEVIATION_PAIRS = 1 << 21   # (sample, polyline piece) pairs measured at once: about 150 MB of work arrays
LIMIT_RANGE = (1e-6, 1e6)   # each of v, a, j (SI units); ruckig's profiles fail far outside it
_UNITS = {"v_max": "m/s", "a_max": "m/s^2", "j_max": "m/s^3"}


@dataclass(frozen=True)
class Limits:
    """Path-tangential limits: ``v_max`` m/s, ``a_max`` m/s^2, ``j_max`` m/s^3."""

    v_max: float = 2.0
    a_max: float = 2.0
    j_max: float = 10.0

    def __post_init__(self) -> None:
        lo, hi = LIMIT_RANGE
        for name in ("v_max", "a_max", "j_max"):
            v = getattr(self, name)
            flag = "--" + name.replace("_", "-")
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
                raise TrajectoryError(f"{flag} must be a finite number > 0, got {v}")
            if not lo <= v <= hi:
                raise TrajectoryError(f"{flag} {v:g} {_UNITS[name]} is outside the supported range {lo:g} .. {hi:g}")


def sample_times(total_s: float, period_s: float) -> np.ndarray:
    """0, period, 2 period, ... up to ``total_s`` seconds, and ``total_s`` itself last."""
    if not (math.isfinite(period_s) and period_s > 0):
        raise TrajectoryError(f"control period must be > 0 s, got {period_s}")
    n = int(math.floor(total_s / period_s + 1e-9)) + 1
    times = np.arange(n) * period_s
    return np.append(times, total_s) if times[-1] < total_s else times


class Segments(Rows):
    """The moving segments of a timed polyline, as (a, b, length, ruckig trajectory) tuples made
    when asked from arrays: a 100,000-point path's take 5 MB, not 40 (its moves are shared
    by the segments of one length)."""

    def __init__(self, starts: np.ndarray, ends: np.ndarray, lengths: np.ndarray, moves: list, move_of: np.ndarray):
        self.starts, self.ends, self.lengths, self.moves, self.move_of = starts, ends, lengths, moves, move_of

    def __len__(self) -> int:
        return len(self.lengths)

    def item(self, i: int) -> tuple:
        return self.starts[i].copy(), self.ends[i].copy(), float(self.lengths[i]), self.moves[self.move_of[i]]


@dataclass
class PolylineTrajectory:
    """A timed polyline: segment i runs from ``t0[i]`` for ``durations[i]`` seconds."""

    points: np.ndarray          # (K, 3) the polyline
    t0: np.ndarray              # (S,) start time of each moving segment
    durations: np.ndarray       # (S,)
    segments: Segments          # (a, b, length, ruckig.Trajectory) per moving segment

    @property
    def duration(self) -> float:
        return float(self.t0[-1] + self.durations[-1]) if len(self.t0) else 0.0

    def sample(self, period_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Times (T,) and positions (T, 3) every ``period_s`` seconds, the final rest included."""
        times = sample_times(self.duration, period_s)
        return times, self.positions(times)

    def states(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations (T, 3) at ``times`` (s)."""
        times = np.asarray(times, dtype=float)
        pos, vel, acc = (np.zeros((len(times), 3)) for _ in range(3))
        if not self.segments:
            pos[:] = self.points[0]
            return pos, vel, acc
        which = np.clip(np.searchsorted(self.t0, times, side="right") - 1, 0, len(self.segments) - 1)
        for i, sel in grouped(which):
            a, b, length, traj = self.segments[i]
            local = np.clip(times[sel] - self.t0[i], 0.0, self.durations[i])
            q = line_states(traj, local)
            u = (b - a) / length
            pos[sel] = a + np.clip(q[:, :1] / length, 0.0, 1.0) * (b - a)
            vel[sel], acc[sel] = q[:, 1:2] * u, q[:, 2:] * u
        return pos, vel, acc

    def positions(self, times: np.ndarray) -> np.ndarray:
        """Positions (T, 3) at ``times`` (s)."""
        return self.states(times)[0]


def grouped(which: np.ndarray):
    """(value, indices where ``which`` has it) for each value present: one stable sort, not a
    pass over all samples per piece (a path of 20,000 vertices has 20,000 pieces)."""
    order = np.argsort(which, kind="stable")
    for sel in np.split(order, np.flatnonzero(np.diff(which[order])) + 1):
        if len(sel):
            yield int(which[sel[0]]), sel


def line_states(traj, times) -> np.ndarray:
    """Position, velocity and acceleration (T, 3) of a one-axis ruckig trajectory at ``times`` (s)."""
    return np.array([[x[0] for x in traj.at_time(float(t))] for t in times], dtype=float).reshape(len(times), 3)


def time_polyline(points, limits: Limits = Limits()) -> PolylineTrajectory:
    """Rest-to-rest jerk-limited motion through every vertex of ``points`` (K, 3)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if not len(pts) or not np.all(np.isfinite(pts)):
        raise TrajectoryError("polyline must be a non-empty (K, 3) array of finite numbers")
    d = np.diff(pts, axis=0)
    # summed in the order np.linalg.norm(b - a) sums them: the same doubles
    lengths = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
    moving = lengths > 0.0
    distinct, first, move_of = np.unique(lengths[moving], return_index=True, return_inverse=True)
    moves: list = [None] * len(distinct)   # one ruckig move per distinct length (a dense path repeats a few)
    for k in np.argsort(first, kind="stable").tolist():   # in the path's order: its first bad segment is named
        length = float(distinct[k])
        try:
            moves[k] = ruckig_move([0.0], [length], limits)
        except TrajectoryError as exc:
            raise TrajectoryError(f"ruckig could not time a {length:.3g} m segment with "
                                  f"{_limits_text(limits)}: {exc}") from None
    move_of = move_of.reshape(-1)
    durations = np.array([m.duration for m in moves], dtype=float)[move_of] if moves else np.zeros(0)
    t0 = np.zeros(len(durations))
    t0[1:] = np.cumsum(durations[:-1])   # the running clock (accumulate adds in order, as the motion runs)
    segments = Segments(pts[:-1][moving], pts[1:][moving], lengths[moving], moves, move_of)
    return PolylineTrajectory(pts, t0, durations, segments)


def ruckig_move(start, end, limits: Limits, v0=None, v1=None):
    """A time-optimal state-to-state move of len(start) degrees of freedom, each within the
    limits, from velocity ``v0`` to ``v1`` (default 0) with zero end accelerations. Only the
    offline ``Ruckig.calculate``. Raises TrajectoryError with ruckig's reason (it sometimes
    raises instead of returning an error code)."""
    k = len(start)
    zero = [0.0] * k
    inp = ruckig.InputParameter(k)
    inp.current_position, inp.target_position = list(start), list(end)
    inp.current_velocity = zero if v0 is None else list(v0)
    inp.target_velocity = zero if v1 is None else list(v1)
    inp.current_acceleration = zero
    inp.target_acceleration = zero
    inp.max_velocity = [limits.v_max] * k
    inp.max_acceleration = [limits.a_max] * k
    inp.max_jerk = [limits.j_max] * k
    traj = ruckig.Trajectory(k)
    try:
        result = ruckig.Ruckig(k).calculate(inp, traj)
    except (ruckig.RuckigError, ValueError, RuntimeError) as exc:
        raise TrajectoryError(_ruckig_reason(exc)) from None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise TrajectoryError(f"ruckig returned {result}")
    return traj


def _limits_text(limits: Limits) -> str:
    return f"--v-max {limits.v_max:g}, --a-max {limits.a_max:g}, --j-max {limits.j_max:g}"


def _ruckig_reason(exc: Exception) -> str:
    """ruckig's message is its first line followed by a dump of the input: keep the first line."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    first = lines[0] if lines else type(exc).__name__
    first = first.replace("[ruckig]", "").strip()
    if first.endswith("input:"):
        first = first[: -len("input:")].rstrip(" ,")
    return first + " (its profile equations have no solution for these limits)"


def check_limits(limits: Limits, start, goal, period_s: float, max_samples: float) -> None:
    """Refuse, before planning, limits that cannot time this problem's motions.

    Times rest-to-rest moves of 1 um and of the straight start-goal distance (a path's segments
    are rarely outside that range; one that ruckig still refuses is reported after planning),
    and refuses a control period that would need more than ``max_samples`` samples even for the
    straight line. Raises TrajectoryError.
    """
    straight = float(np.linalg.norm(np.asarray(goal, float) - np.asarray(start, float)))
    for length in sorted({1e-6, max(straight, 1e-6)}):
        time_polyline(np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0]]), limits)
    fastest = straight / limits.v_max
    if fastest / period_s > max_samples:
        raise TrajectoryError(f"even the straight line from start to goal takes {fastest:.3g} s at --v-max "
                              f"{limits.v_max:g}: at --control-period {period_s:g} s that is more than "
                              f"{max_samples:.0e} samples; use a longer period or a higher --v-max")


def lower_bound_s(length_m: float, limits: Limits) -> float:
    """The fastest rest-to-rest motion over ``length_m`` metres under the v and a limits alone
    (no jerk limit, no corners): no motion of that length can be faster."""
    if length_m <= 0:
        return 0.0
    if length_m >= limits.v_max ** 2 / limits.a_max:
        return length_m / limits.v_max + limits.v_max / limits.a_max
    return 2.0 * math.sqrt(length_m / limits.a_max)


def _segment_distances(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) of points ``p`` to segments a-b, broadcast over the leading axes: samples
    (T, 3) to one segment, or one sample (3,) to segments (M, 3)."""
    ab = b - a
    denom = np.einsum("...i,...i->...", ab, ab)
    t = np.clip(np.einsum("...i,...i->...", p - a, ab) / np.where(denom > 0, denom, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def _batches(counts: np.ndarray, limit: int) -> list[tuple[int, int]]:
    """Consecutive [start, end) ranges whose ``counts`` sum to at most ``limit`` (one item at
    least), so that a sample far from a long polyline cannot make the pairs exhaust memory."""
    csum = np.cumsum(counts)
    out, start = [], 0
    while start < len(counts):
        base = int(csum[start - 1]) if start else 0
        end = max(int(np.searchsorted(csum, base + limit, side="right")), start + 1)
        out.append((start, end))
        start = end
    return out


def polyline_deviation(samples: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) of each sample (T, 3) to the nearest point of the polyline (K, 3), exact.

    Long polylines are cut into pieces of at most a few times the mean segment length and
    indexed by their midpoints (``scipy.spatial.cKDTree``): the nearest midpoint bounds the
    distance from above, and only pieces whose midpoint lies within that bound plus half a
    piece can be nearer, so the cost follows the samples, not samples x segments."""
    samples = np.asarray(samples, dtype=float).reshape(-1, 3)
    poly = np.asarray(polyline, dtype=float).reshape(-1, 3)
    if len(poly) == 1:
        return np.linalg.norm(samples - poly[0], axis=1)
    if len(poly) <= 64:
        best = np.full(len(samples), np.inf)
        for a, b in zip(poly[:-1], poly[1:]):
            best = np.minimum(best, _segment_distances(samples, a, b))
        return best
    from scipy.spatial import cKDTree

    seg = np.diff(poly, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    piece = max(2.0 * float(lengths.mean()), 1e-12)
    cuts = np.maximum(np.ceil(lengths / piece).astype(np.int64), 1)
    owner = np.repeat(np.arange(len(seg)), cuts)
    first = np.cumsum(cuts) - cuts
    frac = np.arange(len(owner)) - first[owner]
    a = poly[owner] + seg[owner] * (frac / cuts[owner])[:, None]
    b = poly[owner] + seg[owner] * ((frac + 1) / cuts[owner])[:, None]
    mids = (a + b) / 2
    half = float(np.max(np.linalg.norm(b - a, axis=1))) / 2
    tree = cKDTree(mids)
    upper, _ = tree.query(samples)
    reach = upper + half * (1 + 1e-9) + 1e-12
    counts = np.asarray(tree.query_ball_point(samples, reach, return_length=True), dtype=np.int64)
    out = np.empty(len(samples))
    for start, end in _batches(counts, DEVIATION_PAIRS):
        near = tree.query_ball_point(samples[start:end], reach[start:end], return_sorted=False)
        n = counts[start:end]
        idx = np.fromiter(itertools.chain.from_iterable(near), dtype=np.int64, count=int(n.sum()))
        d = _segment_distances(samples[np.repeat(np.arange(start, end), n)], a[idx], b[idx])
        out[start:end] = np.minimum.reduceat(d, np.cumsum(n) - n)   # every sample has a piece in reach
    return out
