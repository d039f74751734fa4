"""Compile (or load from numba's on-disk cache) every kernel before anything is timed."""
from __future__ import annotations

import functools

import numpy as np


@functools.lru_cache(maxsize=None)
def warm_up() -> None:
    """Solve two tiny problems with each planner once per process; later plans time only planning."""
    import maps
    from planners.astar import AStar, AStarParams
    from planners.birrt import BiRRT
    from planners.problem import Problem

    tiny = maps.Map(boundary=[0, 0, 0, 2, 2, 2], blocks=[[0.9, -1, -1, 1.1, 1.5, 3]], name="warmup")
    problem = Problem(tiny, [0.2, 0.2, 1.0], [1.8, 0.2, 1.0], clearance=0.01, time_limit_s=30)
    AStar(AStarParams(resolution_m=0.25)).solve(problem)
    BiRRT().solve(problem, rng=np.random.default_rng(0))
    # the tiny world leaves some kernels to compile on the first real map (measured: 5 s of the
    # room's first plan_time_s with an empty cache); one default plan on the room covers them
    room = Problem(maps.load_map("room"), *maps.scenario("room"))
    AStar(AStarParams()).solve(room)
    BiRRT().solve(room, rng=np.random.default_rng(0))
