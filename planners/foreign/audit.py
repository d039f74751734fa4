"""Testing someone's segment-versus-box checker against the exact verdict (``check_checker.py``).

``make_cases`` builds a seeded suite of adversarial cases by category (touching a face, an
edge, a corner; lying in a face's plane; parallel to a face at 0 and 1e-12; inside; zero
length; endpoints on the surface; a 1e-3 m thick box; 1e6 m and 1e-9 m segments; boxes whose
decimal coordinates float32 rounds inwards; random segments near random boxes). Touching
cases use dyadic coordinates, so that they touch exactly, not within round-off. The truth of
every case comes from ``planners.geometry.exact`` (exact on the doubles given, no guard).

``audit`` runs the user's function on every case in a child process (``planners.external``)
and counts, per category, the **false free** (it says free; the segment touches or crosses a
box: dangerous) and the **false blocked** (it says blocked; the segment is free), with up to
three examples each, re-run once more in a fresh child to make sure they are really misjudged.
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from planners.foreign import DEFAULT_MEMORY_LIMIT_BYTES, SpecError, run_child
from planners.foreign.answer import text_field
from planners.geometry.exact import depth, exact_interval, hits, segment_box_distance

GUARD_M = 1e-9                 # planners.collision's documented over-blocking band
SIGNATURES = ("segment-box", "segment-boxes")
MAX_EXAMPLES = 3
CATEGORIES = ("face_touch", "edge_touch", "corner_touch", "in_face_plane", "parallel_offset", "near_parallel",
              "inside", "zero_length", "endpoint_on_surface", "thin_box", "long_segment", "short_segment",
              "float32_box", "random")


@dataclass
class Cases:
    """Segments ``p0``/``p1`` (M, 3), each with the boxes ``boxes[first[i]:first[i+1]]`` (rows of
    9: xmin ymin zmin xmax ymax zmax r g b), its category and its exact truth (True: collides)."""

    p0: np.ndarray
    p1: np.ndarray
    boxes: np.ndarray
    first: np.ndarray
    category: list
    truth: np.ndarray = field(default=None)      # type: ignore[assignment]
    near: np.ndarray = field(default=None)       # type: ignore[assignment]  free, but within GUARD_M

    def case_boxes(self, i: int) -> np.ndarray:
        return self.boxes[self.first[i]:self.first[i + 1]]


def _dyadic_box(rng) -> np.ndarray:
    lo = rng.integers(-16, 16, 3) / 8.0
    size = rng.integers(1, 24, 3) / 8.0
    return np.concatenate([lo, lo + size])


def _face_point(rng, box, axis, side) -> np.ndarray:
    lo, hi = box[:3], box[3:]
    p = lo + (hi - lo) * (rng.integers(1, 8, 3) / 8.0)
    p[axis] = hi[axis] if side else lo[axis]
    return p


def _outward(axis, side) -> np.ndarray:
    n = np.zeros(3)
    n[axis] = 1.0 if side else -1.0
    return n


def _others(axis: int) -> list[int]:
    return [k for k in range(3) if k != axis]


def _face_touch(rng, box, axis, side, n):
    """From outside to a point on a face (or just short of it: free)."""
    p1 = _face_point(rng, box, axis, side)
    p0 = p1 + n * rng.integers(1, 16) / 8.0 + rng.integers(-4, 5, 3) / 64.0 * (1 - np.abs(n))
    if rng.random() < 0.3:
        p1 = p1 + n * 2.0 ** -30
    return p0, p1, box


def _edge_touch(rng, box, axis, side, n):
    """Through a point of an edge, from outside to outside (or 2^-32 m off it)."""
    lo, hi = box[:3], box[3:]
    a, b = _others(axis)
    e = lo + (hi - lo) * (rng.integers(1, 8, 3) / 8.0)
    sa, sb = bool(rng.integers(2)), bool(rng.integers(2))
    e[a], e[b] = (hi[a] if sa else lo[a]), (hi[b] if sb else lo[b])
    w = np.zeros(3)
    w[axis] = rng.integers(-2, 3) / 4.0
    w[a], w[b] = (1.0 if sa else -1.0), -(1.0 if sb else -1.0)
    off = 0.0 if rng.random() < 0.7 else 2.0 ** -32
    shift = np.zeros(3)
    shift[a] = off * (1 if sa else -1)
    shift[b] = off * (1 if sb else -1)
    return e + w / 2 + shift, e - w / 2 + shift, box


def _corner_touch(rng, box, axis, side, n):
    """Through a corner, from outside to outside (or 2^-32 m off it)."""
    s = rng.integers(0, 2, 3).astype(bool)
    c = np.where(s, box[3:], box[:3])
    sign = np.where(s, 1.0, -1.0)
    w = sign * np.roll([1.0, -1.0, -1.0], axis)   # outwards along one axis for t > 0, another for t < 0
    off = 0.0 if rng.random() < 0.7 else 2.0 ** -32
    return c + w / 4 + sign * off, c - w / 4 + sign * off, box


def _in_face_plane(rng, box, axis, side, n):
    """Lying in a face's plane, over the face or beside it."""
    p0, p1 = _face_point(rng, box, axis, side), _face_point(rng, box, axis, side)
    if rng.random() < 0.4:
        t = _others(axis)[int(rng.integers(2))]
        p0[t] = box[t + 3] + rng.integers(1, 8) / 8.0
        p1[t] = box[t + 3] + rng.integers(1, 8) / 8.0
    return p0 - (p1 - p0) * rng.integers(0, 3) / 2.0, p1, box


def _across_face(rng, box, axis, side):
    """Two face points stretched across the box along another axis."""
    p0, p1 = _face_point(rng, box, axis, side), _face_point(rng, box, axis, side)
    t = _others(axis)[int(rng.integers(2))]
    p0[t], p1[t] = box[t] - 0.5, box[t + 3] + 0.5
    return p0, p1


def _parallel_offset(rng, box, axis, side, n):
    """Parallel to a face at 0 or 1e-12 in or out."""
    p0, p1 = _across_face(rng, box, axis, side)
    off = rng.choice([0.0, 1e-12, -1e-12])
    p0[axis] += n[axis] * off
    p1[axis] += n[axis] * off
    return p0, p1, box


def _near_parallel(rng, box, axis, side, n):
    """Moves by < 1e-6 across a face plane while crossing the box: starts just outside, ends just inside."""
    p0, p1 = _across_face(rng, box, axis, side)
    d = float(rng.choice([1e-12, 1e-9, 3e-7]))
    p0[axis] += n[axis] * d * 0.5
    p1[axis] -= n[axis] * d * 0.5
    return p0, p1, box


def _inside(rng, box, axis, side, n):
    lo, hi = box[:3], box[3:]
    return lo + (hi - lo) * rng.uniform(0.05, 0.95, 3), lo + (hi - lo) * rng.uniform(0.05, 0.95, 3), box


def _zero_length(rng, box, axis, side, n):
    """A point: inside, on the surface or outside."""
    lo, hi = box[:3], box[3:]
    kind = int(rng.integers(3))
    p0 = (lo + (hi - lo) * rng.uniform(0.1, 0.9, 3) if kind == 0 else
          _face_point(rng, box, axis, side) if kind == 1 else hi + rng.uniform(0.01, 1.0, 3))
    return p0, p0.copy(), box


def _endpoint_on_surface(rng, box, axis, side, n):
    """One end on a face, an edge or a corner; the other anywhere."""
    p0 = _face_point(rng, box, axis, side)
    if rng.random() < 0.5:
        k = (axis + 1) % 3
        p0[k] = box[k + 3] if rng.random() < 0.5 else box[k]
    p1 = p0 + rng.integers(-8, 9, 3) / 8.0
    if not np.any(p1 != p0):
        p1 = p0 + n
    return p0, p1, box


def _thin_box(rng, box, axis, side, n):
    """A 1e-3 m plate, crossed or just missed."""
    box[axis + 3] = box[axis] + 1e-3
    lo, hi = box[:3], box[3:]
    p0 = lo + (hi - lo) * rng.uniform(0.1, 0.9, 3)
    p1 = p0.copy()
    p0[axis], p1[axis] = lo[axis] - rng.uniform(0.01, 1), hi[axis] + rng.uniform(0.01, 1)
    if rng.random() < 0.3:
        t = (axis + 1) % 3
        p0[t] = p1[t] = hi[t] + 1e-6
    return p0, p1, box


def _long_segment(rng, box, axis, side, n):
    """1e6 m long, crossing or passing just by."""
    lo, hi = box[:3], box[3:]
    c = lo + (hi - lo) * rng.uniform(0.1, 0.9, 3)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    if rng.random() < 0.4:
        c = hi + 1e-3 * rng.uniform(0.5, 1.0)
    return c - 5e5 * u, c + 5e5 * u, box


def _short_segment(rng, box, axis, side, n):
    """1e-9 m across a face, or just outside it."""
    p = _face_point(rng, box, axis, side)
    inside = rng.random() < 0.6
    return p + n * (0.5e-9 if inside else 1.5e-9), p - n * (0.5e-9 if inside else -0.5e-9), box


def _float32_box(rng, box, axis, side, n):
    """Decimal faces float32 moves inwards: touched or crossed by less than the rounding."""
    for _ in range(100):
        lo = np.round(rng.uniform(-5, 5, 3), 1)
        hi = lo + np.round(rng.uniform(0.2, 3, 3), 1)
        f_lo = np.float32(lo).astype(float) > lo
        f_hi = np.float32(hi).astype(float) < hi
        choices = [(k, False) for k in range(3) if f_lo[k]] + [(k, True) for k in range(3) if f_hi[k]]
        if choices:
            break
    box = np.concatenate([lo, hi])
    axis, side = choices[int(rng.integers(len(choices)))]
    n = _outward(axis, side)
    face = hi[axis] if side else lo[axis]
    shift = abs(float(np.float32(face)) - face)
    p1 = lo + (hi - lo) * rng.uniform(0.2, 0.8, 3)
    p1[axis] = face - n[axis] * shift * rng.choice([0.0, 0.25, 0.5])
    return p1 + n * rng.uniform(0.1, 1.0), p1, box


def _random(rng, box, axis, side, n):
    """Random segments near a random box."""
    box = np.concatenate([rng.uniform(-2, 2, 3), np.zeros(3)])
    box[3:] = box[:3] + rng.uniform(0.01, 2, 3)
    lo, hi = box[:3], box[3:]
    return rng.uniform(lo - 1, hi + 1), rng.uniform(lo - 1, hi + 1), box


GENERATORS = {"face_touch": _face_touch, "edge_touch": _edge_touch, "corner_touch": _corner_touch,
              "in_face_plane": _in_face_plane, "parallel_offset": _parallel_offset, "near_parallel": _near_parallel,
              "inside": _inside, "zero_length": _zero_length, "endpoint_on_surface": _endpoint_on_surface,
              "thin_box": _thin_box, "long_segment": _long_segment, "short_segment": _short_segment,
              "float32_box": _float32_box, "random": _random}


def _gen_case(cat: str, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One case of category ``cat``: (p0, p1, box), drawn from ``rng`` (a dyadic box, an axis
    and a side first, whatever the category, so that every seed gives the same suite)."""
    box = _dyadic_box(rng)
    axis, side = int(rng.integers(3)), bool(rng.integers(2))
    p0, p1, box = GENERATORS[cat](rng, box, axis, side, _outward(axis, side))
    return np.asarray(p0, float), np.asarray(p1, float), np.asarray(box, float)


def make_cases(n: int = 2000, seed: int = 0, signature: str = "segment-box") -> Cases:
    """About ``n`` cases spread over the categories (at least 8 each), seeded. With
    ``segment-boxes`` each case also holds 0-3 other random boxes (the truth is over all)."""
    rng = np.random.default_rng(seed)
    per = max(8, n // len(CATEGORIES))
    p0s, p1s, boxes, first, cats = [], [], [], [0], []
    for cat in CATEGORIES:
        for _ in range(per):
            a, b, box = _gen_case(cat, rng)
            these = [box]
            if signature == "segment-boxes":
                for _k in range(int(rng.integers(0, 4))):
                    lo = rng.uniform(-6, 6, 3)
                    these.append(np.concatenate([lo, lo + rng.uniform(0.05, 1.5, 3)]))
                order = rng.permutation(len(these))
                these = [these[k] for k in order]
            p0s.append(a)
            p1s.append(b)
            for bx in these:
                boxes.append(np.concatenate([bx, [120.0, 120.0, 120.0]]))
            first.append(len(boxes))
            cats.append(cat)
    cases = Cases(np.array(p0s), np.array(p1s), np.array(boxes), np.array(first, dtype=np.int64), cats)
    truth = np.zeros(len(p0s), dtype=bool)
    near = np.zeros(len(p0s), dtype=bool)
    for i in range(len(p0s)):
        bx = cases.case_boxes(i)[:, :6]
        truth[i] = hits(cases.p0[i], cases.p1[i], bx)[0].any()
        near[i] = not truth[i] and hits(cases.p0[i], cases.p1[i], bx, GUARD_M)[0].any()
    cases.truth, cases.near = truth, near
    return cases


def interleaved(categories: list) -> np.ndarray:
    """Case indices taking the categories in turn, so that a checker stopped early has still
    been asked something of every category."""
    by_cat: dict = {}
    for i, c in enumerate(categories):
        by_cat.setdefault(c, []).append(i)
    queues = list(by_cat.values())
    order = [q[k] for k in range(max(map(len, queues), default=0)) for q in queues if k < len(q)]
    return np.asarray(order, dtype=np.int64)


def _request(cases: Cases, signature: str, seed: int, idx: np.ndarray) -> dict:
    rows = [cases.case_boxes(i) for i in idx]
    first = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.int64)
    return {"mode": np.asarray("checker"), "signature": np.asarray(signature), "seed": np.asarray(seed),
            "p0": cases.p0[idx], "p1": cases.p1[idx], "boxes": np.vstack(rows), "first": first}


ANSWERS = (-2, -1, 0, 1)   # no truth value, raised, false, true (see planners/foreign/child.py)
UNASKED = -3               # a case the checker was stopped before


def _valid_answers(a, n: int) -> bool:
    return a is not None and a.dtype == np.int8 and a.ndim == 1 and len(a) <= n and bool(np.isin(a, ANSWERS).all())


@dataclass(frozen=True)
class Answers:
    """A checker's answer to each case asked (``UNASKED`` where it was stopped first), what it
    said when it raised, why it stopped early (or ""), and its parameter names."""

    values: np.ndarray
    errors: str
    stopped: str
    parameters: tuple


def _run(spec, cases, signature, seed, time_limit_s, memory_limit, log_path, index=None) -> Answers:
    """Ask the checker every case (or those of ``index``), in interleaved order."""
    idx = interleaved(cases.category) if index is None else np.asarray(index, dtype=np.int64)
    n = len(idx)
    out = run_child(spec, _request(cases, signature, seed, idx), time_limit_s, memory_limit, log_path,
                    partial_limit=n)
    if out.status == "interface":
        raise SpecError(out.message)
    got, stopped = None, ""
    if out.status == "solved":
        got = out.arrays.get("answers")
        if not _valid_answers(got, n) or len(got) != n:
            raise AuditError(f"{spec}: its answer is malformed (not one int8 answer a case)")
    elif out.partial is not None and len(out.partial) and _valid_answers(out.partial, n):
        got, stopped = out.partial, f"{out.status}: {out.message}"
    else:
        raise AuditError(f"{spec}: {out.status}: {out.message}")
    values = np.full(len(cases.p0) if index is None else n, UNASKED, dtype=np.int8)
    where = idx if index is None else np.arange(n)
    values[where[:len(got)]] = got
    params = out.fields.get("parameters") if isinstance(out.fields.get("parameters"), list) else []
    return Answers(values, text_field(out.fields, "message"), stopped,
                   tuple(str(p)[:40] for p in params[:3] if isinstance(p, str)))


class AuditError(RuntimeError):
    """The checker could not be audited (it died, hung, or raised on every case): bad input."""


def signature_hint(func: str, signature: str, parameters: tuple) -> str:
    """A hint that ``--signature segment-boxes`` is meant, or ""."""
    if signature != "segment-box" or len(parameters) < 3:
        return ""
    third = parameters[2].lower()
    if third.endswith("s") and any(w in third for w in ("block", "box", "obstacle", "rect", "aabb", "cube")):
        return (f"{func}'s third parameter is named {parameters[2]!r}: if it takes all the blocks as an (N, 9) array, "
                "pass --signature segment-boxes")
    return ""


def describe_case(p0, p1, boxes: np.ndarray, truth: bool) -> str:
    """Where a case's segment meets its first box (which face, edge or corner, at which point and
    parameter, how deep), or how far it passes from the boxes."""
    boxes6 = np.asarray(boxes, dtype=np.float64).reshape(-1, 9)[:, :6]
    a, b = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    if not truth:
        gap = float(segment_box_distance(a, b, boxes6).min()) if len(boxes6) else math.inf
        return f"the segment is free: it passes {gap:.3g} m from the nearest box"
    hit, entry = hits(a, b, boxes6)
    k = int(np.flatnonzero(hit)[np.argmin(entry[hit])])
    lo, hi = boxes6[k, :3], boxes6[k, 3:]
    t_in, t_out = exact_interval(a, b, lo, hi)
    at = [Fraction(float(a[i])) + t_in * (Fraction(float(b[i])) - Fraction(float(a[i]))) for i in range(3)]
    faces = [f"{'-' if v == Fraction(float(lo[i])) else '+'}{'xyz'[i]}" for i, v in enumerate(at)
             if v == Fraction(float(lo[i])) or v == Fraction(float(hi[i]))]
    box = "the box" if len(boxes6) == 1 else f"box {k} (of {len(boxes6)})"
    owner = "the box's" if len(boxes6) == 1 else f"box {k}'s (of {len(boxes6)})"
    where = {0: f"starts inside {box}", 1: f"meets {owner} {faces[0] if faces else ''} face",
             2: f"meets {owner} edge between its {' and '.join(faces)} faces",
             3: f"meets {owner} corner ({', '.join(faces)})"}[min(len(faces), 3)]
    point = "(" + ", ".join(f"{float(v):.17g}" for v in at) + ")"
    span = f", and is inside it up to t = {float(t_out):.6g}, {depth(a, b, boxes6[k], float(t_in)):.3g} m deep" \
        if t_out > t_in else ", touching it at that one point"
    return f"the segment {where} at {point}, t = {float(t_in):.6g}{span}"


def call_text(func: str, p0, p1, boxes, signature: str) -> str:
    """A Python call that reproduces one case (exact doubles, via repr)."""
    def arr(a):
        return "np.array(" + repr([float(v) for v in np.ravel(a)]) + ")"
    arg = arr(boxes[0]) if signature == "segment-box" else \
        "np.array(" + repr([[float(v) for v in row] for row in boxes]) + ")"
    return f"{func}({arr(p0)}, {arr(p1)}, {arg})"


def audit(spec: str, signature: str = "segment-box", returns: str = "collides", n: int = 2000, seed: int = 0,
          time_limit_s: float = 120.0, memory_limit_bytes: int = DEFAULT_MEMORY_LIMIT_BYTES,
          log_path: str | None = None) -> dict:
    """The report of ``check_checker.py`` (see docs/INTERFACE.md); raises SpecError or AuditError.

    A checker stopped by its time or memory limit is reported on the cases it answered
    (``report["incomplete"]`` says why it stopped); one that answered nothing is an AuditError."""
    if signature not in SIGNATURES:
        raise SpecError(f"--signature must be one of {', '.join(SIGNATURES)}, got {signature!r}")
    if returns not in ("collides", "free"):
        raise SpecError(f"--returns must be collides or free, got {returns!r}")
    cases = make_cases(n, seed, signature)
    own_log = log_path is None
    if own_log:
        fd, log_path = tempfile.mkstemp(prefix="boxplan-checker-", suffix=".log")
        os.close(fd)
    func = spec.rpartition(":")[2]
    try:
        got = _run(spec, cases, signature, seed, time_limit_s, memory_limit_bytes, log_path)
        values = got.values
        asked = values != UNASKED
        if not asked.any():
            raise AuditError(f"{spec}: {got.stopped} before answering any case")
        if np.all(values[asked] < 0):
            hint = signature_hint(func, signature, got.parameters)
            raise AuditError(f"{spec} raised or returned no truth value on every one of the {int(asked.sum())} cases"
                             + (f" (first: {got.errors.split('; ')[0]})" if got.errors else "")
                             + (f"; {hint}" if hint else ""))
        said_collides = (values == 1) if returns == "collides" else (values == 0)
        answered = values >= 0
        found = {"false_free": answered & cases.truth & ~said_collides,
                 "false_blocked": answered & ~cases.truth & said_collides}
        picks = _examples(cases, found)
        confirmed = _confirm(spec, cases, signature, seed, time_limit_s, memory_limit_bytes, log_path, picks, values)
    finally:
        if own_log:
            os.unlink(log_path)
    report = {"function": spec, "signature": signature, "returns": returns, "seed": seed,
              "cases": int(asked.sum()), "cases_made": int(len(values)),
              "false_free": int(found["false_free"].sum()), "false_blocked": int(found["false_blocked"].sum()),
              "false_blocked_within_guard": int((found["false_blocked"] & cases.near).sum()),
              "errors": int(((values < 0) & asked).sum()), "categories": {}}
    if got.stopped:
        report["incomplete"] = got.stopped
    if hint := signature_hint(func, signature, got.parameters):
        report["hint"] = hint
    for cat in CATEGORIES:
        report["categories"][cat] = _category(cat, cases, found, asked, values, picks, confirmed, func, signature)
    if got.errors:
        report["error_examples"] = got.errors
    return report


def _examples(cases: Cases, found: dict) -> dict:
    """Up to MAX_EXAMPLES of each finding in each category, the simplest first."""
    picks = {}
    for kind, mask in found.items():
        for cat in CATEGORIES:
            idx = [i for i in np.flatnonzero(mask) if cases.category[i] == cat]
            idx.sort(key=lambda i: (len(cases.case_boxes(i)), float(np.linalg.norm(cases.p1[i] - cases.p0[i]))))
            picks[(kind, cat)] = idx[:MAX_EXAMPLES]
    return picks


def _confirm(spec, cases, signature, seed, time_limit_s, memory_limit, log_path, picks, values) -> set:
    """The examples a second, fresh run on them alone misjudges again."""
    chosen = sorted({i for v in picks.values() for i in v})
    if not chosen:
        return set()
    again = _run(spec, cases, signature, seed, time_limit_s, memory_limit, log_path, chosen).values
    return {i for i, a in zip(chosen, again) if a == values[i]}


def _category(cat, cases, found, asked, values, picks, confirmed, func, signature) -> dict:
    """One category's counts and confirmed examples."""
    in_cat = np.array([c == cat for c in cases.category]) & asked
    false_free, false_blocked = found["false_free"], found["false_blocked"]
    entry = {"cases": int(in_cat.sum()), "false_free": int((false_free & in_cat).sum()),
             "false_blocked": int((false_blocked & in_cat).sum()),
             "false_blocked_within_guard": int((false_blocked & in_cat & cases.near).sum()),
             "errors": int(((values < 0) & in_cat).sum()), "examples": []}
    for kind in ("false_free", "false_blocked"):
        for i in picks[(kind, cat)]:
            if i not in confirmed:
                continue
            bx = cases.case_boxes(i)
            ex = {"kind": kind, "p0": cases.p0[i].tolist(), "p1": cases.p1[i].tolist(),
                  "returned": bool(values[i]), "truth": "collides" if cases.truth[i] else "free",
                  "where": describe_case(cases.p0[i], cases.p1[i], bx, bool(cases.truth[i])),
                  "call": call_text(func, cases.p0[i], cases.p1[i], bx, signature)}
            ex["block" if signature == "segment-box" else "blocks"] = bx[0].tolist() if signature == "segment-box" \
                else bx.tolist()
            entry["examples"].append(ex)
    return entry
