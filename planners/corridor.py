"""Exact tests of points and boxes against axis-aligned boxes: the certificates of a blended
motion's corridor (``sim.blend``)."""
from __future__ import annotations

import numpy as np


def box_free(boxes: np.ndarray, lo, hi) -> bool:
    """True when the closed box [lo, hi] meets none of ``boxes`` (N, 6), all closed."""
    return boxes_free(boxes, np.concatenate([lo, hi])[None, :])


def boxes_free(obstacles: np.ndarray, boxes: np.ndarray) -> bool:
    """True when none of the closed ``boxes`` (M, 6) meets any closed ``obstacles`` (N, 6)."""
    if not len(obstacles) or not len(boxes):
        return True
    meet = np.all(obstacles[None, :, :3] <= boxes[:, None, 3:], axis=2) & \
        np.all(obstacles[None, :, 3:] >= boxes[:, None, :3], axis=2)
    return not bool(meet.any())


def outside_distance(points, box) -> np.ndarray:
    """Distance (m) of each of (M, 3) points outside the closed ``box`` (6,); 0 inside."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    gap = np.maximum(np.maximum(box[:3] - pts, pts - box[3:]), 0.0)
    return np.linalg.norm(gap, axis=1)
