"""A planner written as a newcomer would: one file, then one registry line (see the test)."""
from dataclasses import dataclass

import numpy as np

from planners.pipeline import Planner
from planners.problem import Result, Stats, Status
from planners.smoothing import SmoothingParams


@dataclass(frozen=True)
class StraightParams:
    """``detour_m``: how far above the straight line the one via point sits (metres)."""

    detour_m: float = 0.0
    smoothing: SmoothingParams = SmoothingParams(enabled=False)


class Straight(Planner):
    """The straight line, or one via point above its middle; ``no_path`` when both are blocked."""

    name = "straight"
    reported = {"detour": "detour_m"}

    def search(self, problem, checker, rng, deadline):
        s, g = problem.start, problem.goal
        mid = (s + g) / 2 + [0, 0, self.params.detour_m]
        for path in (np.array([s, g]), np.array([s, mid, g])):
            if checker.segments_free(path[:-1], path[1:]).all():
                return Result(Status.SOLVED, path, stats=Stats(collision_checks=checker.checks))
        return Result(Status.NO_PATH, stats=Stats(collision_checks=checker.checks))
