import numpy as np
import pytest

import maps
from maps.generate import split_map
from sim.views.mesh import surface


def _quad_set(s):
    return sorted(map(tuple, np.round(s.quads.reshape(len(s), -1), 9)))


@pytest.mark.parametrize("k", [2, 4, 16])
def test_a_split_maze_has_the_surface_of_the_maze(k):
    plain = surface(maps.load_map("maze"))
    assert _quad_set(surface(split_map(maps.load_map("maze"), k))) == _quad_set(plain)


@pytest.mark.parametrize("name", maps.names())
def test_splitting_costs_at_most_a_few_times_the_quads(name):
    """Where blocks overlap (tower, room) pieces inside another block break the merged runs,
    so the count grows with k, but about linearly: 8^3 = 512 times the boxes, under 3x the quads."""
    plain = surface(maps.load_map(name))
    split = surface(split_map(maps.load_map(name), 8))
    assert len(split) <= 3 * len(plain)


def test_faces_point_outward_and_cover_the_box():
    m = maps.Map(boundary=[0, 0, 0, 10, 10, 10], blocks=[[1, 2, 3, 4, 6, 8]], colors=[[10, 20, 30]])
    s = surface(m)
    assert len(s) == 6 and np.all(s.colors == [10, 20, 30])
    n = np.cross(s.quads[:, 1] - s.quads[:, 0], s.quads[:, 2] - s.quads[:, 0])
    assert np.allclose(n / np.linalg.norm(n, axis=1)[:, None], s.normals)
    centre = s.quads.mean(axis=1)
    assert np.all(np.sum((centre - [2.5, 4, 5.5]) * s.normals, axis=1) > 0)   # outward
    area = np.linalg.norm(n, axis=1).sum()
    assert area == pytest.approx(2 * (3 * 4 + 3 * 5 + 4 * 5))


def test_two_touching_boxes_lose_their_shared_face_only():
    m = maps.Map(boundary=[0, 0, 0, 10, 10, 10], blocks=[[0, 0, 0, 1, 1, 1], [1, 0, 0, 2, 1, 1]])
    s = surface(m)
    assert len(s) == 6  # merged into the surface of the 2 x 1 x 1 box
    different = maps.Map(boundary=[0, 0, 0, 10, 10, 10], blocks=[[0, 0, 0, 1, 1, 1], [1, 0, 0, 2, 1, 1]],
                         colors=[[255, 0, 0], [0, 0, 255]])
    assert len(surface(different)) == 10  # shared face gone, colours kept apart


def test_viewer_of_the_81920_box_maze_is_one_mesh_as_small_as_the_maze(tmp_path):
    import json
    import re

    from maps.generate import split_map
    from sim.views.viewer import write_viewer

    sizes = {}
    for name, m in (("maze", maps.load_map("maze")), ("split", split_map(maps.load_map("maze"), 16))):
        s, g = maps.scenario("maze")
        t = np.linspace(0, 30, 3001)
        out = tmp_path / f"{name}.html"
        write_viewer(out, m, np.array([s, g]), t, s + (g - s) * (t / 30)[:, None], s, g, name)
        sizes[name] = out.stat().st_size
        traces = json.loads(re.search(r"var traces = (\[.*?\]), layout", out.read_text(), re.S).group(1))
        assert sum(tr["type"] == "mesh3d" for tr in traces) == 1
    assert len(split_map(maps.load_map("maze"), 16).blocks) == 81920
    assert sizes["split"] < 50e6 and sizes["split"] <= 1.05 * sizes["maze"]
