"""Matplotlib 3-D plots of a map with paths (headless, Agg backend)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402


def _box_faces(b):
    x0, y0, z0, x1, y1, z1 = b
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    idx = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
    return [v[i] for i in idx]


def plot_map(world_map, paths: dict, path_file, title: str = "", start=None, goal=None) -> None:
    """Save a 3-D plot of the boxes and each named (K, 3) path in ``paths`` to ``path_file``."""
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    faces, colors = [], []
    for box, rgb in zip(world_map.blocks, world_map.colors):
        f = _box_faces(box)
        faces.extend(f)
        colors.extend([(*np.clip(rgb / 255.0, 0, 1), 0.25)] * len(f))
    if faces:
        ax.add_collection3d(Poly3DCollection(faces, facecolors=colors, edgecolors=(0.3, 0.3, 0.3, 0.3),
                                             linewidths=0.3))
    styles = ["-", "--", ":", "-."]
    for k, (label, path) in enumerate(paths.items()):
        path = np.asarray(path).reshape(-1, 3)
        if len(path):
            ax.plot(path[:, 0], path[:, 1], path[:, 2], styles[k % 4], lw=2, label=label)
    if start is not None:
        ax.scatter(*start, color="green", s=40, label="start")
    if goal is not None:
        ax.scatter(*goal, color="red", s=40, label="goal")
    lo, hi = world_map.boundary[:3], world_map.boundary[3:]
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(np.maximum(hi - lo, 1e-6))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path_file, dpi=110, format="png")
    plt.close(fig)
