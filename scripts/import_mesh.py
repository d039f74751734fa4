"""Import a mesh (STL, OBJ, PLY, glTF, ...) as a box map in the ECE276B format.

    python scripts/import_mesh.py MESH --pitch P --out MAP.txt [--margin M]

Exit 0 written, 2 bad input (one line on stderr).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from maps.format import format_map  # noqa: E402
from maps.mesh_import import DEFAULT_MAX_VOXELS, MeshImportError, import_mesh  # noqa: E402
from sim.outputs import OutputError, check_distinct, check_file, write_atomic  # noqa: E402


def _number(text: str) -> float:
    try:
        return float(text)   # NaN and infinity are refused, naming the option, where each is checked
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        sys.stderr.write(f"import_mesh: error: {message}\n")
        raise SystemExit(2)


def main(argv=None) -> int:
    p = _Parser(description=__doc__.splitlines()[0])
    p.add_argument("mesh", help="mesh file (anything trimesh reads: STL, OBJ, PLY, glTF/GLB, OFF, ...)")
    p.add_argument("--pitch", type=_number, required=True, help="voxel size in m")
    p.add_argument("--out", required=True, help="map file to write")
    p.add_argument("--margin", type=_number, default=1.0, help="free space around the mesh in the boundary, m (default 1)")
    p.add_argument("--max-voxels", type=_number, default=DEFAULT_MAX_VOXELS,
                   help=f"refuse grids larger than this (default {DEFAULT_MAX_VOXELS:.0e})")
    args = p.parse_args(argv)
    try:
        if not args.out.strip():
            raise OutputError("--out must not be an empty path")
        check_file(args.out, "map file (--out)", make_parents=False)
        check_distinct({"map file (--out)": args.out}, {"mesh": args.mesh})
        if not args.max_voxels >= 1:
            raise OutputError(f"--max-voxels must be at least 1, got {args.max_voxels:g}")
        t0 = time.perf_counter()
        world, rep = import_mesh(args.mesh, args.pitch, args.margin, args.max_voxels)
        write_atomic(args.out, format_map(world))
    except (MeshImportError, OutputError) as exc:
        print(f"import_mesh: error: {exc}", file=sys.stderr)
        return 2
    print(f"voxel grid {' x '.join(map(str, rep.grid_shape))} at {args.pitch:g} m: {rep.surface_voxels} voxels touch "
          f"the surface, {rep.voxels} after filling closed interiors")
    print(f"merged into {rep.boxes} boxes ({rep.voxels / max(rep.boxes, 1):.1f} voxels a box), exactly the voxels; "
          f"{rep.checked_points} points of the surface checked inside the written boxes")
    b = world.boundary
    print(f"wrote {args.out}: boundary {b[0]:.3g} {b[1]:.3g} {b[2]:.3g} .. {b[3]:.3g} {b[4]:.3g} {b[5]:.3g} m "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
