import numpy as np
import pytest

import maps
from planners import collision
from reference import segment_box_distance
from segments import adversarial_segments
from sim.world import World

MARGIN_M = 1e-3


@pytest.mark.parametrize("name", maps.names())
def test_ray_validator_never_frees_a_collision(name):
    m = maps.load_map(name)
    rng = np.random.default_rng(100 + len(name))
    p0, p1 = adversarial_segments(m, 4000, rng)
    exact = collision.segments_free(m, p0, p1)
    with World(m) as w:
        rays = w.segments_free(p0, p1)
    assert not np.any(rays & ~exact), "PyBullet called a colliding segment free"
    over = np.flatnonzero(exact & ~rays)
    if len(over):
        d = segment_box_distance(p0[over], p1[over], m.blocks)
        assert d.max() <= MARGIN_M, f"blocked a segment {d.max():.2e} m from every box"


def test_near_corner_segments_within_margin():
    m = maps.Map(boundary=[-5, -5, -5, 5, 5, 5], blocks=[[0, 0, 0, 1, 1, 1]])
    rng = np.random.default_rng(1)
    n = 6000
    corner = rng.integers(0, 2, (n, 3)).astype(float)
    inward = np.where(corner > 0.5, -1.0, 1.0) / np.sqrt(3)
    target = corner + inward * rng.uniform(-3e-3, 3e-3, n)[:, None]
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    p0 = target - u * rng.uniform(0.1, 2, n)[:, None]
    p1 = target + u * rng.uniform(0.1, 2, n)[:, None]
    exact = collision.segments_free(m, p0, p1)
    with World(m) as w:
        rays = w.segments_free(p0, p1)
    assert not np.any(rays & ~exact)
    over = np.flatnonzero(exact & ~rays)
    assert segment_box_distance(p0[over], p1[over], m.blocks).max() <= MARGIN_M
    assert exact.sum() > 1000 and (~exact).sum() > 1000


def test_world_owns_and_closes_its_client():
    m = maps.load_map("single_cube")
    w = World(m)
    assert len(w.box_ids) == 1
    assert w.client.getNumBodies() == 2  # the box and the point-query probe
    w.close()
    w.close()  # idempotent
    with World(m) as a, World(m) as b:
        assert a.client_id != b.client_id


def test_many_boxes_are_separate_bodies():
    rng = np.random.default_rng(3)
    c = rng.uniform(0, 9, (40, 3))
    m = maps.Map(boundary=[0, 0, 0, 10, 10, 10], blocks=np.hstack([c, c + 0.5]))
    with World(m) as w:
        assert len(w.box_ids) == 40
        centres = c + 0.25
        assert not np.any(w.points_free(centres))


def test_large_ray_batches_are_chunked():
    m = maps.load_map("room")
    rng = np.random.default_rng(4)
    p0 = rng.uniform(m.boundary[:3], m.boundary[3:], (16384 + 5, 3))
    p1 = rng.uniform(m.boundary[:3], m.boundary[3:], p0.shape)
    with World(m) as w:
        rays = w.segments_free(p0, p1)
    exact = collision.segments_free(m, p0, p1)
    assert rays.shape == (len(p0),)
    assert not np.any(rays & ~exact)
    assert (rays == exact).mean() > 0.99


@pytest.mark.slow
@pytest.mark.parametrize("name", ["maze", "tower"])
def test_lazy_world_keeps_the_guarantees_on_a_large_map(name, monkeypatch):
    """Beyond EAGER_BOXES the world loads only boxes near the queries: same guarantees, and the
    same answers as a world that holds every box."""
    import sim.world
    from maps.generate import split_map

    m = split_map(maps.load_map(name), 8)          # 10,240-10,752 boxes: lazy
    assert len(m.blocks) > sim.world.EAGER_BOXES
    rng = np.random.default_rng(7)
    p0, p1 = adversarial_segments(m, 3000, rng)
    exact = collision.segments_free(m, p0, p1)
    with World(m) as lazy:
        rays = lazy.segments_free(p0, p1)
        loaded = int(lazy._loaded.sum())
    assert not np.any(rays & ~exact), "PyBullet called a colliding segment free"
    over = np.flatnonzero(exact & ~rays)
    if len(over):
        assert segment_box_distance(p0[over], p1[over], m.blocks).max() <= MARGIN_M
    with World(m) as lazy:  # no segments: no answers, no bodies
        assert lazy.segments_free(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)
        assert lazy.points_free(np.zeros((0, 3))).shape == (0,) and not lazy._loaded.any()
    # a short segment loads a small part of the map
    with World(m) as lazy:
        lazy.segments_free(p0[:1], p0[:1] + 0.1)
        assert int(lazy._loaded.sum()) < len(m.blocks) / 10
    assert loaded <= len(m.blocks)
    monkeypatch.setattr(sim.world, "EAGER_BOXES", len(m.blocks))
    with World(m) as eager:
        assert int(eager._loaded.sum()) == len(m.blocks)
        assert np.array_equal(eager.segments_free(p0, p1), rays)


def test_lazy_loading_finds_exactly_the_boxes_near_a_query():
    """The column index of a lazy world gives the same boxes as comparing every box's bounds,
    for boxes of very different sizes (a few long ones among many small ones)."""
    import sim.world

    rng = np.random.default_rng(11)
    lo = rng.uniform(0, 9, (sim.world.EAGER_BOXES + 3000, 3))
    size = rng.exponential(0.05, lo.shape)
    size[:20, 0] = 8.0                      # long bars: their xmin lies far left of the query
    m = maps.Map(boundary=[0, 0, 0, 10, 10, 10], blocks=np.hstack([lo, lo + size]))
    reach = 2 * sim.world.VALIDATOR_MARGIN_M
    with World(m) as w:
        for _ in range(200):
            a = rng.uniform(0, 10, 3)
            b = a + rng.exponential(0.4, 3)
            want = np.flatnonzero(np.all(m.blocks[:, :3] <= b + reach, axis=1)
                                  & np.all(m.blocks[:, 3:] >= a - reach, axis=1))
            assert np.array_equal(np.sort(w._near(a, b)), want)
