"""Mesh import: greedy merging is exact; bad meshes and pitches are one-line errors."""
import json
import subprocess
import sys

import numpy as np
import pytest

from cli import ROOT, run_sim
from maps.voxels import greedy_boxes, rasterize, to_metres

IMPORT = str(ROOT / "scripts" / "import_mesh.py")
EXAMPLE = str(ROOT / "scripts" / "make_example_mesh.py")


def _import(*args):
    return subprocess.run([sys.executable, IMPORT, *map(str, args)], capture_output=True, text=True, timeout=300)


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
    r = subprocess.run([sys.executable, EXAMPLE, str(stl)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return stl


def test_building_imports_and_the_boxes_are_exactly_the_voxels(building, tmp_path):
    import trimesh

    from maps import load_map

    out = tmp_path / "building.txt"
    r = _import(building, "--pitch", 0.25, "--out", out)
    assert r.returncode == 0, r.stderr
    assert "surface voxels" in r.stdout and "merged into" in r.stdout
    m = load_map(str(out))
    # independent check: every voxel centre of trimesh's filled grid is inside exactly one box
    # iff it is occupied
    vg = trimesh.load(str(building), force="mesh").voxelized(0.25).fill()
    occ = np.asarray(vg.matrix, dtype=bool)
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in occ.shape], indexing="ij"), axis=-1).reshape(-1, 3)
    centres = vg.transform[:3, 3] + idx * 0.25
    inside = np.zeros(len(centres), dtype=int)
    for b in m.blocks:
        inside += np.all((centres > b[:3]) & (centres < b[3:]), axis=1)
    assert np.array_equal(inside, occ.reshape(-1).astype(int))
    assert len(m.blocks) < occ.sum() / 100          # merged, not one box per voxel
    assert np.all(m.boundary[:3] < m.blocks[:, :3].min(axis=0)) and np.all(m.boundary[3:] > m.blocks[:, 3:].max(axis=0))


def test_a_planned_path_goes_in_through_the_doors(building, tmp_path):
    mp = tmp_path / "building.txt"
    assert _import(building, "--pitch", 0.1, "--out", mp).returncode == 0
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
])
def test_bad_meshes_and_pitches_are_one_line_errors(building, tmp_path, content, pitch, message):
    if content is None:
        mesh = tmp_path / "missing.stl"
    elif content == "ok":
        mesh = building
    else:
        mesh = tmp_path / ("bad.obj" if content.startswith(b"#") else "bad.stl")
        mesh.write_bytes(content)
    out = tmp_path / "m.txt"
    r = _import(mesh, "--pitch", pitch, "--out", out)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in r.stderr, r.stderr
    assert not out.exists()
