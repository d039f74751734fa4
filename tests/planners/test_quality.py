"""Path length against the best known lengths the issues give for the seed maps.

Deterministic (fixed seeds), so these are regression tests of quality, not of timing.
"""
import numpy as np
import pytest

import maps
from planners import collision
from planners.problem import Problem
from planners.registry import make_planner

BEST_KNOWN_M = {"single_cube": 7.87, "maze": 70.16, "flappy_bird": 24.27, "monza": 72.55,
                "window": 24.05, "tower": 26.54, "room": 10.49}


@pytest.mark.parametrize("name", maps.names())
def test_birrt_median_length_over_seeds_0_to_4(name):
    m, (s, g) = maps.load_map(name), maps.scenario(name)
    lengths = []
    for seed in range(5):
        res = make_planner("birrt").solve(Problem(m, s, g), rng=np.random.default_rng(seed))
        assert res.ok
        assert np.all(collision.segments_free(m, res.path[:-1], res.path[1:]))
        lengths.append(res.length)
    assert np.median(lengths) <= 1.05 * BEST_KNOWN_M[name]


@pytest.mark.parametrize("name", maps.names())
def test_astar_default_length(name):
    m, (s, g) = maps.load_map(name), maps.scenario(name)
    res = make_planner("astar").solve(Problem(m, s, g))
    assert res.ok
    # measured 1.0003-1.0057 x; a lattice path smoothed this far bends only on box edges
    assert res.length <= 1.01 * BEST_KNOWN_M[name]
