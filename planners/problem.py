"""The planning query, the result every planner returns, and its status."""
from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field

import numpy as np

from planners.collision import BoxChecker, segments_free


class Status(enum.Enum):
    """Why a planner stopped. Only SOLVED is success."""

    SOLVED = "solved"
    NO_PATH = "no_path"      # the search space was exhausted (resolution-complete planners)
    TIMEOUT = "timeout"      # the time limit or iteration budget ran out first


class InvalidProblem(ValueError):
    """The query itself is unusable: bad start or goal, bad limits."""


class ResourceLimit(InvalidProblem):
    """The requested work would not fit (e.g. a grid too large for memory); refused up front."""


DEFAULT_CLEARANCE_M = 0.01


@dataclass(frozen=True, eq=False)
class Problem:
    """Plan from ``start`` to ``goal`` (metres) in ``map`` keeping ``clearance`` metres from boxes.

    ``time_limit_s``: wall-clock budget for the whole plan, smoothing included.
    """

    map: object
    start: np.ndarray
    goal: np.ndarray
    clearance: float = DEFAULT_CLEARANCE_M
    time_limit_s: float = 60.0

    def __post_init__(self) -> None:
        for name in ("start", "goal"):
            p = np.array(getattr(self, name), dtype=float).reshape(-1)
            if p.shape != (3,):
                raise InvalidProblem(f"{name} needs 3 coordinates, got {p.size}")
            if not np.all(np.isfinite(p)):
                raise InvalidProblem(f"{name} {p.tolist()} is not finite")
            p.setflags(write=False)
            object.__setattr__(self, name, p)
        if not (isinstance(self.clearance, (int, float)) and math.isfinite(self.clearance) and self.clearance >= 0):
            raise InvalidProblem(f"clearance must be a finite number >= 0 m, got {self.clearance}")
        if not (isinstance(self.time_limit_s, (int, float)) and self.time_limit_s > 0):
            raise InvalidProblem(f"time limit must be > 0 s, got {self.time_limit_s}")
        lo, hi = self.map.boundary[:3], self.map.boundary[3:]
        checker = BoxChecker(self.map, self.clearance)
        for name in ("start", "goal"):
            p = getattr(self, name)
            if np.any(p < lo) or np.any(p > hi):
                raise InvalidProblem(f"{name} {_fmt(p)} is outside the boundary {_fmt(lo)} .. {_fmt(hi)}")
            if not checker.point_free(p):
                touched = "inside or touching a box" if not segments_free(self.map, [p], [p])[0] else \
                    f"within the clearance of {self.clearance:g} m of a box"
                raise InvalidProblem(f"{name} {_fmt(p)} is {touched}")

    def checker(self) -> BoxChecker:
        """The default collision check: the map's boxes inflated by the clearance."""
        return BoxChecker(self.map, self.clearance)


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:g}" for v in p) + ")"


@dataclass
class Result:
    """What every planner returns. ``path`` is (K, 3), start first and goal last, when solved."""

    status: Status
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    plan_time_s: float = 0.0
    stats: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status is Status.SOLVED

    @property
    def length(self) -> float:
        return path_length(self.path)


def path_length(path) -> float:
    """Sum of segment lengths (metres) of a (K, 3) polyline."""
    path = np.asarray(path, dtype=float).reshape(-1, 3)
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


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
