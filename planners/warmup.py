"""Compile (or load from numba's on-disk cache) every kernel before anything is timed."""
from __future__ import annotations

import functools

import numpy as np

import maps
from planners import registry
from planners.problem import Problem


@functools.lru_cache(maxsize=None)
def warm_up() -> None:
    """Solve two small problems with each of our planners (the registry's, variants aside: they
    run the same kernels) once per process; later plans time only planning."""
    tiny = maps.Map(boundary=[0, 0, 0, 2, 2, 2], blocks=[[0.9, -1, -1, 1.1, 1.5, 3]], name="warmup")
    # the tiny world leaves some kernels to compile on the first real map (measured: 5 s of the
    # room's first plan_time_s with an empty cache); one default plan on the room covers them
    room = Problem(maps.load_map("room"), *maps.scenario("room"))
    for name in registry.ours():
        if registry.entry(name).overrides:
            continue
        small = {"resolution_m": 0.25} if "resolution_m" in registry.entry(name).options.values() else {}
        registry.make_planner(name, **small).solve(Problem(tiny, [0.2, 0.2, 1.0], [1.8, 0.2, 1.0], clearance=0.01,
                                                           time_limit_s=30), rng=np.random.default_rng(0))
        registry.make_planner(name).solve(room, rng=np.random.default_rng(0))
