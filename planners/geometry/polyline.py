"""Lengths along polylines (metres), without overflow."""
from __future__ import annotations

import numpy as np


def norms(v) -> np.ndarray:
    """Euclidean norms of the rows of ``v`` (..., 3) without overflow: a 1e300 m coordinate has a
    1e300 m norm, not infinity (``np.linalg.norm`` squares first)."""
    v = np.asarray(v, dtype=float)
    return np.hypot(np.hypot(v[..., 0], v[..., 1]), v[..., 2])


def path_length(path) -> float:
    """Sum of segment lengths (metres) of a (K, 3) polyline."""
    path = np.asarray(path, dtype=float).reshape(-1, 3)
    return float(norms(np.diff(path, axis=0)).sum()) if len(path) > 1 else 0.0
