"""Mesh import: greedy merging is exact; bad meshes and pitches are one-line errors."""
import json

import numpy as np
import pytest

from cli import ROOT, run, run_here, run_sim
from maps.voxels import greedy_boxes, rasterize, to_metres

IMPORT = ROOT / "scripts" / "import_mesh.py"
EXAMPLE = ROOT / "scripts" / "make_example_mesh.py"


def _import(*args):
    return run(IMPORT, *args)


@pytest.mark.parametrize("density", [0.05, 0.5, 0.95])
def test_greedy_boxes_cover_exactly_the_voxels(density):
    rng = np.random.default_rng(int(density * 100))
    occ = rng.random((13, 9, 7)) < density
    boxes = greedy_boxes(occ)
    assert np.array_equal(rasterize(boxes, occ.shape), occ)       # none lost, none added, no overlap
    assert (np.prod(boxes[:, 3:] - boxes[:, :3], axis=1)).sum() == occ.sum()


def test_greedy_boxes_merge_blocky_shapes_into_few_boxes():
    occ = np.zeros((20, 20, 10), dtype=bool)
    occ[2:18, 2:18, 0:2] = True     # a slab
    occ[5:7, 2:18, 2:10] = True     # a wall on it
    boxes = greedy_boxes(occ)
    assert len(boxes) == 2 and np.array_equal(rasterize(boxes, occ.shape), occ)   # slab + wall: the fewest
    metric = to_metres(boxes, [1.0, 2.0, 3.0], 0.5)
    assert np.allclose(metric[:, :3].min(axis=0), [2.0, 3.0, 3.0])


@pytest.fixture(scope="module")
def building(tmp_path_factory):
    d = tmp_path_factory.mktemp("mesh")
    stl = d / "building.stl"
    r = run(EXAMPLE, stl)
    assert r.returncode == 0, r.stderr
    return stl


@pytest.mark.slow
def test_building_imports_covering_its_surface_and_the_boxes_are_exactly_the_voxels(building, tmp_path):
    import trimesh

    from maps import load_map
    from planners.collision import points_free

    out = tmp_path / "building.txt"
    r = _import(building, "--pitch", 0.25, "--out", out)
    assert r.returncode == 0, r.stderr
    assert "voxels touch the surface" in r.stdout and "points of the surface checked" in r.stdout
    import re
    touch, filled = map(int, re.search(r"(\d+) voxels touch the surface, (\d+) after filling", r.stdout).groups())
    assert touch <= filled
    m = load_map(str(out))
    mesh = trimesh.load(str(building), force="mesh")
    pts, _ = trimesh.sample.sample_surface(mesh, 20000, seed=0)
    assert not points_free(m, np.vstack([pts, mesh.vertices])).any()      # every surface point is inside a box
    assert len(m.blocks) < 100                                              # merged, not one box per voxel
    assert np.all(m.boundary[:3] < m.blocks[:, :3].min(axis=0)) and np.all(m.boundary[3:] > m.blocks[:, 3:].max(axis=0))
    # the doorways stay open: their middles are free
    assert points_free(m, [[0.15, 4.0, 1.0], [5.15, 2.0, 1.0], [8.65, 6.5, 1.0]]).all()


@pytest.mark.slow
def test_a_sloped_surface_is_covered_and_its_inside_is_solid(tmp_path):
    """An icosphere (every face sloped): the old importer's boxes let the surface stick out by
    up to 3.4 cm at a 0.5 m pitch and left points 1 mm inside the solid free."""
    import trimesh

    from maps import load_map
    from planners.collision import points_free

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=3.0)
    f = tmp_path / "sphere.stl"
    sphere.export(str(f))
    for pitch in (0.5, 0.37, 0.1):
        out = tmp_path / f"s{pitch}.txt"
        assert _import(f, "--pitch", pitch, "--out", out).returncode == 0
        m = load_map(str(out))
        pts, fi = trimesh.sample.sample_surface(sphere, 50000, seed=1)
        inner = pts - 0.001 * sphere.face_normals[fi]
        assert not points_free(m, pts).any() and not points_free(m, inner).any(), pitch


@pytest.mark.slow
def test_a_planned_path_goes_in_through_the_doors(building, tmp_path):
    import re

    mp = tmp_path / "building.txt"
    r = _import(building, "--pitch", 0.1, "--out", mp)
    assert r.returncode == 0
    touch, filled = map(int, re.search(r"(\d+) voxels touch the surface, (\d+) after filling", r.stdout).groups())
    assert touch < filled          # the walls' sealed insides are filled in (the report used to say equal counts)
    rep_path = tmp_path / "r.json"
    r = run_sim("--map", str(mp), "--start", "-1", "4", "1", "--goal", "10", "6.5", "1", "--no-render",
                "--report", str(rep_path), "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    rep = json.loads(rep_path.read_text())
    assert rep["status"] == "solved" and rep["verification"]["ray_hits"] == 0 and rep["execution"]["collisions"] == 0
    assert max(p[2] for p in rep["path"]) < 2.2      # under the door lintels (2.2 m), not over the roof


def test_a_point_cloud_is_not_a_mesh(tmp_path):
    import trimesh

    cloud = tmp_path / "cloud.ply"
    trimesh.PointCloud(np.random.default_rng(0).random((50, 3))).export(str(cloud))
    r = _import(cloud, "--pitch", 0.1, "--out", tmp_path / "m.txt")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "mesh" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("content, pitch, message", [
    (None, 0.1, "no such file"),
    (b"\x00\x01garbage\xff" * 50, 0.1, "not a readable mesh"),
    (b"# nothing\n", 0.1, "empty"),
    ("ok", 0, "--pitch must be"),
    ("ok", -1, "--pitch must be"),
    ("ok", "nan", "--pitch must be"),
    ("ok", 1e-5, "voxels (limit"),
    ("dir", 0.1, "not a regular file"),
    ("dev", 0.1, "not a regular file"),
    (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", 0.1, "face index 0"),
    (b"v 0 0 0\nv 1 0 0\nv 0 1 nan\nf 1 2 3\n", 0.1, "is not finite"),
    ("truncated", 0.1, "truncated or corrupt"),
    ("claims", 0.1, "header says 1000000000 triangles"),
    ("far", 0.1, "too large for a 0.1 m pitch"),
    ("gltf", 0.1, "a file it refers to is missing"),
])
def test_bad_meshes_and_pitches_are_one_line_errors(building, tmp_path, content, pitch, message):
    import struct

    import trimesh

    if content is None:
        mesh = tmp_path / "missing.stl"
    elif content == "ok":
        mesh = building
    elif content == "dir":
        mesh = tmp_path
    elif content == "dev":
        mesh = "/dev/zero"
    elif content == "truncated":
        mesh = tmp_path / "t.stl"
        mesh.write_bytes(building.read_bytes()[:-500])
    elif content == "claims":
        mesh = tmp_path / "c.stl"
        mesh.write_bytes(b"\0" * 80 + struct.pack("<I", 10 ** 9) + b"\0" * 100)
    elif content == "far":
        mesh = tmp_path / "far.stl"
        box = trimesh.creation.box(extents=[1, 1, 1])
        box.apply_translation([1e12, 0, 0])
        box.export(str(mesh))
    elif content == "gltf":
        mesh = tmp_path / "m.gltf"
        trimesh.creation.box(extents=[1, 1, 1]).export(str(mesh))
        for extra in tmp_path.glob("*.bin"):
            extra.unlink()
        if not any("uri" in line for line in mesh.read_text().splitlines()):
            pytest.skip("this trimesh embeds the glTF buffer")
    else:
        mesh = tmp_path / ("bad.obj" if content.startswith((b"#", b"v")) else "bad.stl")
        mesh.write_bytes(content)
    out = tmp_path / "m.txt"
    r = run_here(IMPORT, mesh, "--pitch", pitch, "--out", out)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in r.stderr, r.stderr
    assert not out.exists()


def test_what_cannot_be_written_faithfully_is_refused(building, monkeypatch, tmp_path):
    from maps import mesh_import

    monkeypatch.setattr(mesh_import, "MAX_MAP_BYTES", 1000)
    with pytest.raises(mesh_import.MeshImportError, match="over the 0 MiB a map file may have"):
        mesh_import.import_mesh(building, 0.25)
    monkeypatch.undo()
    monkeypatch.setattr(mesh_import, "_available_memory", lambda: 1e3)
    with pytest.raises(mesh_import.MeshImportError, match="more than this machine has free"):
        mesh_import.import_mesh(building, 0.25)
