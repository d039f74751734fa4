"""Pictures of maps of any size: boxes near the path drawn as boxes, the rest as grey cells, so
what a picture costs is bounded by its quads; a region full of small boxes is visibly drawn,
an empty one stays empty (in the frames, the plot and the viewer)."""
import json
import re

import numpy as np
import pytest

import maps
from maps.generate import split_map
from sim.views.lod import level_of_detail
from sim.views.mesh import surface
from sim.views.plot import MAX_PLOT_FACES, plot_map
from sim.views.render import FRAME_QUADS, OSMesaRenderer, RendererUnavailable
from sim.views.viewer import MAX_QUADS, write_viewer

BOUNDARY = np.array([0.0, 0, 0, 10, 10, 3])
PATH = np.array([[0.5, 9.5, 2.8], [9.5, 9.5, 2.8]])     # along the far edge, above everything


def _dust_on_the_left(n: int) -> maps.Map:
    """n 1 mm cubes filling x < 5 (the left half); the right half is empty."""
    lo = np.random.default_rng(n).uniform([0, 0, 0], [4.999, 9.999, 2.999], (n, 3))
    return maps.Map(boundary=BOUNDARY, blocks=np.hstack([lo, lo + 1e-3]), name=f"dust{n}")


def _cells_boxes(cells) -> np.ndarray:
    q = cells.quads
    return np.hstack([q.min(axis=1), q.max(axis=1)])


def _pixel(renderer, p) -> tuple[int, int]:
    """Where the point p lands in the renderer's image (row, column)."""
    clip = renderer._proj @ renderer._view @ np.append(p, 1.0)
    ndc = clip[:3] / clip[3]
    col = int((ndc[0] + 1) / 2 * renderer.width)
    row = int((1 - (ndc[1] + 1) / 2) * renderer.height)
    return row, col


@pytest.mark.parametrize("n", [10_000, pytest.param(1_000_000, marks=pytest.mark.slow)])
def test_a_full_region_is_drawn_and_an_empty_one_stays_empty(n, tmp_path):
    world = _dust_on_the_left(n)
    for quads in (FRAME_QUADS, MAX_PLOT_FACES):
        d = level_of_detail(world, PATH, quads)
        assert d.cells is not None and len(d.surface) <= quads and len(d.cells) <= quads
        # too many for the quads: the nearest drawn, the rest as cells; else all drawn, and
        # (each under a pixel) shown as cells too
        assert d.shown + d.hidden == n if 6 * n > quads else d.shown == d.hidden == n
        cells = _cells_boxes(d.cells)
        assert cells[:, 3].max() <= 5.0 + d.cell_m and cells[:, 0].min() == 0.0   # on the left only
        assert cells[:, 4].max() == pytest.approx(10.0) and cells[:, 1].min() == 0.0
    try:
        r = OSMesaRenderer(world, PATH)
    except RendererUnavailable as exc:
        pytest.skip(str(exc))
    try:
        img = r.frame(PATH[0]).astype(float)
        full, empty = img[_pixel(r, [2.5, 5.0, 1.5])], img[_pixel(r, [7.5, 5.0, 1.5])]
    finally:
        r.close()
    background = np.array([0.97, 0.97, 0.99]) * 255
    assert np.abs(empty - background).max() < 3            # nothing drawn where there is nothing
    assert np.abs(full - background).max() > 25             # the dust is seen
    plot_map(world, {"path": PATH}, tmp_path / "plot.png")
    write_viewer(tmp_path / "viewer.html", world, PATH, np.array([0.0, 1.0]), PATH, PATH[0], PATH[1], "dust")
    page = (tmp_path / "viewer.html").read_text()
    assert len(page) < 30e6
    traces = json.loads(re.search(r"var traces = (\[.*?\]), layout = ", page).group(1))
    cells = [t for t in traces if t.get("name", "").endswith("m cells)")]
    assert len(cells) == 1 and cells[0]["opacity"] < 1 and max(cells[0]["x"]) <= 5.0 + 10.0 / 64 + 1e-9
    assert sum(len(t["i"]) for t in traces if t["type"] == "mesh3d") <= 2 * 2 * MAX_QUADS


def test_a_map_that_fits_is_drawn_whole():
    """The bundled maps and a maze split into many boxes are drawn exactly (merged), no cells."""
    for name in maps.names():
        d = level_of_detail(maps.load_map(name), PATH, MAX_PLOT_FACES)
        assert d.cells is None and d.shown == len(maps.load_map(name).blocks)
    split = split_map(maps.load_map("maze"), 2)                 # 160 boxes, 960 faces before merging
    d = level_of_detail(split, PATH, 200)
    assert d.cells is None and len(d.surface) == len(surface(maps.load_map("maze"))) <= 200


def test_the_largest_boxes_and_those_near_the_path_are_drawn_as_boxes():
    rng = np.random.default_rng(3)
    lo = rng.uniform([0, 0, 0], [9.9, 9.9, 2.9], (20_000, 3))
    dust = np.hstack([lo, lo + 0.01])
    wall = np.array([[6.0, 0, 0, 6.2, 8, 3]])                # a wall far from the path
    world = maps.Map(boundary=BOUNDARY, blocks=np.vstack([dust, wall]))
    d = level_of_detail(world, PATH, 6_000)
    assert d.cells is not None and d.shown == 1_000
    drawn = _cells_boxes(d.surface)
    assert np.any(np.all(np.isclose(drawn[:, [0, 3]], [6.0, 6.2]), axis=1))       # the wall, as itself
    near = np.linalg.norm((dust[:, :3] + dust[:, 3:]) / 2 - [5.0, 9.5, 2.8], axis=1) < 0.3
    centres = (drawn[:, :3] + drawn[:, 3:]) / 2
    for c in ((dust[near, :3] + dust[near, 3:]) / 2):
        assert np.min(np.linalg.norm(centres - c, axis=1)) < 0.01     # every box by the path is drawn
