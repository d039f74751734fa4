"""The sibling module of course_astar.py."""
import numpy as np


def point_in_any_block(p, blocks, boundary):
    b = boundary[0]
    if np.any(p < b[:3]) or np.any(p > b[3:6]):
        return True
    return bool(np.any(np.all((p >= blocks[:, :3]) & (p <= blocks[:, 3:6]), axis=1)))
