import numpy as np
import pytest

import maps
from sim.motion.rollout import execute
from sim.motion.trajectory import Limits, TrajectoryError, polyline_deviation, time_polyline
from sim.world import World


def test_random_polylines_stay_on_the_path():
    rng = np.random.default_rng(0)
    for _ in range(20):
        pts = rng.uniform(-5, 5, (rng.integers(2, 8), 3))
        pts[rng.integers(len(pts))] = pts[0]  # repeated points are fine
        limits = Limits(rng.uniform(0.5, 3), rng.uniform(0.5, 5), rng.uniform(1, 50))
        traj = time_polyline(pts, limits)
        t, p = traj.sample(0.01)
        assert polyline_deviation(p, pts).max() < 1e-9
        assert np.array_equal(p[0], pts[0]) and np.allclose(p[-1], pts[-1], atol=1e-9)
        if len(t) > 1:
            speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
            assert speed.max() <= limits.v_max * (1 + 1e-6)


@pytest.mark.parametrize("bad", [dict(v_max=0), dict(a_max=-1), dict(j_max=float("nan")), dict(v_max=float("inf"))])
def test_bad_limits(bad):
    with pytest.raises(TrajectoryError):
        Limits(**bad)


def test_thin_wall_between_samples_is_a_collision():
    # 6 mm wall; at 2 m/s with a 0.01 s period the robot jumps 0.02 m between samples
    m = maps.Map(boundary=[0, 0, 0, 4, 1, 1], blocks=[[2.012, 0, 0, 2.018, 1, 1]])
    traj = time_polyline(np.array([[0.5, 0.5, 0.5], [3.5, 0.5, 0.5]]), Limits(v_max=2.0, a_max=50, j_max=5000))
    t, p = traj.sample(0.01)
    assert not np.any((p[:, 0] >= 2.012) & (p[:, 0] <= 2.018)), "a sample landed in the wall; test is void"
    with World(m) as w:
        roll = execute(w, traj, 0.01)
    assert roll.collisions >= 1
    assert roll.max_deviation < 1e-9
