"""Matplotlib 3-D plots of a map with paths (headless, Agg backend)."""
from __future__ import annotations

import numpy as np

from sim.views import palette
from sim.views.lod import Detail, level_of_detail
from sim.views.mesh import drawn_blocks

MAX_PLOT_FACES = 20_000  # quads of boxes a plot draws (and about as many of cells): matplotlib's 3-D polygons are slow


def _pyplot():
    """matplotlib's pyplot on the Agg backend, imported on first use: a run that draws no plot
    (``--no-render``, ``--help``) does not pay the 0.4-0.9 s it takes to import."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plain(text: str) -> str:
    """Text matplotlib shows as it is: a ``$`` (e.g. in a map's file name) would start mathtext."""
    return str(text).replace("$", r"\$")


def plot_map(world_map, paths: dict, path_file, title: str = "", start=None, goal=None,
             bad_segments=None, marks=None, error=None, detail: Detail | None = None) -> None:
    """Save a 3-D plot of the boxes and each named (K, 3) path in ``paths`` to ``path_file``.

    ``bad_segments`` (S, 2, 3): segments drawn thick and red (colliding ones); ``marks`` (P, 3):
    points marked with a red cross (where they enter a box); ``error``: (times s, tracking
    error m, its bound m or None) of a flight, drawn in a panel below.

    The boxes are drawn as ``detail`` says (``sim.views.lod``, made for MAX_PLOT_FACES quads
    round the first path when not given): their visible surface (``sim.views.mesh``), and for a
    map too large for that, the boxes nearest the path so and the rest as grey cells."""
    plt = _pyplot()
    if error is None:
        fig = plt.figure(figsize=(8, 7))
        ax = fig.add_subplot(projection="3d")
    else:
        fig = plt.figure(figsize=(8, 9))
        grid = fig.add_gridspec(2, 1, height_ratios=[4, 1])
        ax = fig.add_subplot(grid[0], projection="3d")
        _error_panel(fig.add_subplot(grid[1]), *error)
    if detail is None:
        first = next((np.asarray(p).reshape(-1, 3) for p in paths.values() if len(np.asarray(p).reshape(-1, 3))),
                     np.asarray(world_map.boundary, dtype=float).reshape(2, 3).mean(axis=0, keepdims=True))
        detail = level_of_detail(world_map, first, MAX_PLOT_FACES)
    _draw_boxes(ax, detail)
    styles = ["-", "--", ":", "-."]
    for k, (label, path) in enumerate(paths.items()):
        path = np.asarray(path).reshape(-1, 3)
        if len(path):
            ax.plot(path[:, 0], path[:, 1], path[:, 2], styles[k % 4], lw=2, label=label,
                    color=palette.CURVES.get(label))
    if bad_segments is not None and len(bad_segments):
        for k, (p, q) in enumerate(np.asarray(bad_segments, dtype=float).reshape(-1, 2, 3)):
            ax.plot(*np.column_stack([p, q]), "-", color=palette.BAD, lw=3.5,
                    label="colliding segment" if k == 0 else None)
    if marks is not None and len(marks):
        m = np.asarray(marks, dtype=float).reshape(-1, 3)
        ax.scatter(m[:, 0], m[:, 1], m[:, 2], marker="x", color=palette.ENTRY, s=70, linewidths=2.5, depthshade=False,
                   label="enters a box")
    if start is not None:
        ax.scatter(*start, color=palette.START, s=40, label="start")
    if goal is not None:
        ax.scatter(*goal, color=palette.GOAL, s=40, label="goal")
    _frame_axes(ax, world_map.boundary)
    ax.set_title(plain(title))
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path_file, dpi=110, format="png")
    plt.close(fig)


def _draw_boxes(ax, detail: Detail) -> None:
    """The boxes' visible surface, translucent, and the cells standing for the boxes not drawn,
    fainter. The curves are drawn over the boxes (not depth-sorted among them): a path or a
    colliding segment inside a box, or behind a wall, must still be seen."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.computed_zorder = False
    for mesh, alpha, edge in ((detail.surface, 0.25, (0.3, 0.3, 0.3, 0.3)), (detail.cells, 0.12, (0.4, 0.4, 0.4, 0.15))):
        if mesh is not None and len(mesh):
            rgba = np.column_stack([np.clip(mesh.colors / 255.0, 0, 1), np.full(len(mesh), alpha)])
            ax.add_collection3d(Poly3DCollection(list(mesh.quads), facecolors=rgba, edgecolors=edge, linewidths=0.3))


def _frame_axes(ax, boundary) -> None:
    """Axes over the boundary, true to scale, labelled in metres."""
    lo, hi = boundary[:3], boundary[3:]
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(np.maximum(hi - lo, 1e-6))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def _error_panel(ax, times, error, bound) -> None:
    """Tracking error (mm) against time, and the tube's bound (clearance - radius)."""
    ax.plot(times, np.asarray(error) * 1e3, lw=1.2, color=palette.ERROR, label="tracking error")
    if bound is not None:
        ax.axhline(bound * 1e3, color="tab:red", ls="--", lw=1, label="tube (clearance - radius)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("error [mm]")
    ax.set_xlim(times[0], times[-1])
    ax.set_ylim(bottom=0)
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)


def plot_blend(world_map, blend, path_file, view: str = "xy", title: str = "") -> None:
    """Save a 2-D projection (``view``: two of x, y, z) of a ``sim.motion.blend.BlendedTrajectory``: the
    boxes, the verified polyline, the polyline actually followed (moved vertices) and the
    executed curve coloured by speed, with the corners it stops at marked."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle

    plt = _pyplot()
    axes = ["xyz".index(c) for c in view]
    fig, ax = plt.subplots(figsize=(9, 5))
    for b in drawn_blocks(world_map):
        lo, hi = b[axes], b[[a + 3 for a in axes]]
        ax.add_patch(Rectangle(lo, *(hi - lo), facecolor=(0.6, 0.6, 0.6, 0.35), edgecolor=(0.3, 0.3, 0.3, 0.5), lw=0.5))
    pts = np.asarray(blend.points)
    ax.plot(pts[:, axes[0]], pts[:, axes[1]], "-", color="tab:blue", lw=1, label="verified path")
    if blend.vertices is not None and not np.array_equal(blend.vertices, pts):
        w = blend.vertices
        ax.plot(w[:, axes[0]], w[:, axes[1]], ":", color="tab:purple", lw=1, label="moved vertices")
    t = np.linspace(0.0, blend.duration, 2000)
    pos, vel, _ = blend.states(t)
    seg = np.stack([pos[:-1][:, axes], pos[1:][:, axes]], axis=1)
    lines = LineCollection(seg, array=np.linalg.norm(vel[:-1], axis=1), cmap="viridis", lw=2.5)
    ax.add_collection(lines)
    fig.colorbar(lines, ax=ax, label="speed [m/s]", shrink=0.7)
    if blend.stopped:
        s = pts[blend.stopped]
        ax.scatter(s[:, axes[0]], s[:, axes[1]], color="red", s=25, zorder=5, label="stops")
    lo, hi = world_map.boundary[axes], world_map.boundary[[a + 3 for a in axes]]
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel(f"{view[0]} [m]")
    ax.set_ylabel(f"{view[1]} [m]")
    ax.set_title(plain(title))
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path_file, dpi=110, format="png")
    plt.close(fig)
