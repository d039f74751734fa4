"""The planning query, the result every planner returns, and its status."""
from __future__ import annotations

import enum
import math
import numbers
import time
from dataclasses import dataclass, field

import numpy as np

from maps.format import Map, MapError
from planners.collision import BoxChecker, segments_free
from planners.geometry.polyline import path_length


class Status(enum.Enum):
    """Why a planner stopped. Only SOLVED is success."""

    SOLVED = "solved"
    NO_PATH = "no_path"      # the search space was exhausted (resolution-complete planners)
    TIMEOUT = "timeout"      # the time limit or iteration budget ran out first
    INVALID = "invalid"      # a path failed the final exact re-check: never reported as solved
    ERROR = "error"          # an external planner raised or died (planners.external)
    MEMORY = "memory"        # an external planner exceeded its memory limit


class InvalidProblem(ValueError):
    """The query itself is unusable: bad start or goal, bad limits."""


class ResourceLimit(InvalidProblem):
    """The requested work would not fit (e.g. a grid too large for memory); refused up front."""


DEFAULT_CLEARANCE_M = 0.01
DEFAULT_TIME_LIMIT_S = 60.0


def check_number(value, name: str, unit: str = "", minimum: float | None = None, above: float | None = None,
                 maximum: float | None = None, integer: bool = False) -> float:
    """``value`` as a float (or int with ``integer``): a real number (numpy scalars too, never a
    bool), finite, ``>= minimum``, ``> above`` and ``<= maximum``. Raises InvalidProblem naming it."""
    unit_text = f" {unit}" if unit else ""
    kind = numbers.Integral if integer else numbers.Real
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, kind):
        raise InvalidProblem(f"{name} must be {'an integer' if integer else 'a number'}{unit_text and ' (' + unit + ')'}, "
                             f"got {value!r}")
    v = int(value) if integer else float(value)
    if not math.isfinite(v):
        raise InvalidProblem(f"{name} must be a finite number, got {value!r}")
    if (minimum is not None and v < minimum) or (above is not None and v <= above) or \
            (maximum is not None and v > maximum):
        bounds = [f">= {minimum:g}" if minimum is not None else "", f"> {above:g}" if above is not None else "",
                  f"<= {maximum:g}" if maximum is not None else ""]
        raise InvalidProblem(f"{name} must be {' and '.join(b for b in bounds if b)}{unit_text}, got {v:g}")
    return v


def _point(value, name: str) -> np.ndarray:
    if value is None:
        raise InvalidProblem(f"{name} is missing (got None); give 3 coordinates in metres")
    if isinstance(value, (str, bytes)):
        raise InvalidProblem(f"{name} must be 3 numbers, not the string {value!r}")
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise InvalidProblem(f"{name} must be 3 numbers, got {value!r}")
    p = arr.astype(float).reshape(-1)
    if p.shape != (3,):
        raise InvalidProblem(f"{name} needs 3 coordinates, got {p.size}")
    if not np.all(np.isfinite(p)):
        raise InvalidProblem(f"{name} {p.tolist()} is not finite")
    return p


def _as_map(value):
    if isinstance(value, Map):
        return value
    if value is None or not (hasattr(value, "boundary") and hasattr(value, "blocks")):
        raise InvalidProblem(f"the map must be a maps.Map (see maps.load_map), got {type(value).__name__}")
    try:
        return Map(boundary=value.boundary, blocks=value.blocks, colors=getattr(value, "colors", None),
                   name=getattr(value, "name", "map"))
    except MapError as exc:
        raise InvalidProblem(f"the map is not usable: {exc}") from None


@dataclass(frozen=True, eq=False)
class Problem:
    """Plan from ``start`` to ``goal`` (metres) in ``map`` keeping ``clearance`` metres from boxes.

    ``time_limit_s``: wall-clock budget for the whole plan, smoothing included.
    """

    map: object
    start: np.ndarray
    goal: np.ndarray
    clearance: float = DEFAULT_CLEARANCE_M
    time_limit_s: float = DEFAULT_TIME_LIMIT_S

    def __post_init__(self) -> None:
        object.__setattr__(self, "map", _as_map(self.map))
        for name in ("start", "goal"):
            p = _point(getattr(self, name), name)
            p.setflags(write=False)
            object.__setattr__(self, name, p)
        object.__setattr__(self, "clearance", check_number(self.clearance, "clearance", "m", minimum=0))
        object.__setattr__(self, "time_limit_s", check_number(self.time_limit_s, "time limit", "s", above=0))
        lo, hi = self.map.boundary[:3], self.map.boundary[3:]
        checker = BoxChecker(self.map, self.clearance)
        object.__setattr__(self, "_checker", checker)
        for name in ("start", "goal"):
            p = getattr(self, name)
            if np.any(p < lo) or np.any(p > hi):
                raise InvalidProblem(f"{name} {_fmt(p)} is outside the boundary {_fmt(lo)} .. {_fmt(hi)}")
            if not checker.point_free(p):
                touched = "inside or touching a box" if not segments_free(self.map, [p], [p])[0] else \
                    f"within the clearance of {self.clearance:g} m of a box"
                raise InvalidProblem(f"{name} {_fmt(p)} is {touched}")

    def build_index(self) -> None:
        """Build the checker's indexes now: the box tree of the inflated boxes (O(N), reusing the
        map's own split; boxes whose union is a box merged first) and their low-face orders (for
        the gap planes of Bi-RRT's lattice route); otherwise the first ``solve`` builds them
        inside its time limit."""
        self._checker.tree  # noqa: B018  (the property builds and caches it)
        self._checker.low_face_orders()

    def checker(self) -> BoxChecker:
        """The default collision check: the map's boxes inflated by the clearance (a fresh
        count each call; the box tree is built once, on first use, and shared)."""
        return self._checker.copy()


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:g}" for v in p) + ")"


@dataclass
class Stats:
    """What one plan cost: the report's ``stats`` (``as_dict``). Lengths in metres, times in
    seconds, the rest plain counts."""

    expansions: int = 0              # A*: cells popped; Bi-RRT: extend/connect iterations
    nodes: int = 0                   # A*: free lattice cells; Bi-RRT: vertices of both trees
    collision_checks: int = 0        # segment and point checks, smoothing included
    search_time_s: float = 0.0       # the search alone, before smoothing
    raw_length: float = 0.0          # m, the search's path before smoothing
    raw_vertices: int = 0
    shortcut_length: float = 0.0     # m, after the first shortcut pass
    final_length: float = 0.0        # m, the returned path
    final_vertices: int = 0
    smoothing_rounds: int = 0
    smoothing_checks: int = 0        # part of collision_checks
    smoothing_cut_short: bool = False  # the deadline stopped smoothing; the path is still valid
    taut_length_before: float = 0.0  # m, the smoothed path the taut stage started from
    taut_rounds: int = 0
    bends_on_edges: int = 0          # bends of the returned path resting on an edge of an inflated box
    taut_residual: float = 0.0       # largest first-order length decrease per metre moved at any bend (0: taut)
    rejected_path: bool = False      # the final exact re-check failed (status invalid)
    extra: dict = field(default_factory=dict)  # planner-specific, e.g. Bi-RRT's ``rerouted``

    @classmethod
    def from_dict(cls, d: dict) -> "Stats":
        """Known keys to fields, the rest to ``extra``."""
        names = {f for f in cls.__dataclass_fields__ if f != "extra"}
        st = cls(**{k: v for k, v in d.items() if k in names})
        st.extra.update({k: v for k, v in d.items() if k not in names})
        return st

    def as_dict(self) -> dict:
        """Flat JSON-ready dict: the fields, then ``extra``."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "extra"}
        out.update(self.extra)
        return {k: (float(v) if isinstance(v, np.floating) else int(v) if isinstance(v, np.integer)
                    else bool(v) if isinstance(v, np.bool_) else v) for k, v in out.items()}


@dataclass
class Result:
    """What every planner returns. ``path`` is (K, 3), start first and goal last, when solved.

    ``stats`` may be given as a dict (known keys become fields, the rest ``extra``).
    ``alternatives``: other free start-goal paths a search found (perhaps round other sides of
    the boxes); the pipeline smooths and tautens each too and returns the shortest."""

    status: Status
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    plan_time_s: float = 0.0
    stats: Stats = field(default_factory=Stats)
    alternatives: list = field(default_factory=list)

    def __post_init__(self) -> None:
        if isinstance(self.stats, dict):
            self.stats = Stats.from_dict(self.stats)

    @property
    def ok(self) -> bool:
        return self.status is Status.SOLVED

    @property
    def length(self) -> float:
        return path_length(self.path)


class Deadline:
    """A wall-clock budget started at construction."""

    def __init__(self, seconds: float):
        self.start = time.perf_counter()
        self.end = self.start + seconds

    def expired(self) -> bool:
        return time.perf_counter() >= self.end

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def remaining(self) -> float:
        """Seconds left (negative once expired)."""
        return self.end - time.perf_counter()
