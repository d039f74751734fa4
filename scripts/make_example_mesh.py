"""Write a small example mesh: a one-storey building with three rooms, doorways and a roof.

    python scripts/make_example_mesh.py OUT.stl

Start outside the front door at (-1, 4, 1) and go to the back room at (10, 6.5, 1).
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sim.outputs import OutputError, atomic_output, check_file  # noqa: E402


def building():
    """The building as one trimesh (overlapping boxes; the voxeliser does not need a union)."""
    import trimesh

    W, D, H, T = 12.0, 8.0, 3.0, 0.3          # footprint, height, wall thickness (m)
    door_w, door_h = 1.2, 2.2

    def slab(lo, hi):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        return trimesh.creation.box(extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2))

    parts = [slab([0, 0, -T], [W, D, 0]), slab([0, 0, H], [W, D, H + T])]          # floor and roof
    parts += [slab([0, 0, 0], [W, T, H]), slab([0, D - T, 0], [W, D, H]),          # long walls
              slab([W - T, 0, 0], [W, D, H])]                                       # back wall
    y0, y1 = 4 - door_w / 2, 4 + door_w / 2                                         # front door at y = 4
    parts += [slab([0, 0, 0], [T, y0, H]), slab([0, y1, 0], [T, D, H]), slab([0, y0, door_h], [T, y1, H])]
    # inner wall at x = 5 with a doorway at y = 2, and one at x = 8.5 with a doorway at y = 6.5
    for x, yd in ((5.0, 2.0), (8.5, 6.5)):
        a, b = yd - door_w / 2, yd + door_w / 2
        parts += [slab([x, 0, 0], [x + T, a, H]), slab([x, b, 0], [x + T, D, H]), slab([x, a, door_h], [x + T, b, H])]
    return trimesh.util.concatenate(parts)


FORMATS = ("stl", "obj", "ply", "glb", "off")   # what trimesh writes and import_mesh reads back


def main(argv=None) -> int:
    class _Parser(argparse.ArgumentParser):
        def error(self, message):  # one line, exit 2
            sys.stderr.write(f"make_example_mesh: error: {message}\n")
            raise SystemExit(2)

    p = _Parser(description=__doc__.strip().splitlines()[0])
    p.add_argument("out", help=f"mesh file to write ({', '.join('.' + f for f in FORMATS)})")
    args = p.parse_args(argv)
    kind = os.path.splitext(args.out)[1].lower().lstrip(".")
    try:
        if kind not in FORMATS:
            raise OutputError(f"{args.out}: unknown mesh format {'.' + kind if kind else '(no extension)'}; "
                              f"use one of {', '.join('.' + f for f in FORMATS)}")
        check_file(args.out, "mesh file", make_parents=False)
        mesh = building()
        with atomic_output(args.out) as tmp:   # an existing file is replaced whole, or not at all
            mesh.export(tmp, file_type=kind)
    except OutputError as exc:
        sys.stderr.write(f"make_example_mesh: error: {exc}\n")
        return 2
    print(f"wrote {args.out}: {len(mesh.faces)} triangles, bounds {mesh.bounds.round(2).tolist()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
