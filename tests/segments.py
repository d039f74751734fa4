"""Random and adversarial segment families over a map, for the differential tests."""
import numpy as np


def adversarial_segments(m, n, rng):
    """``n`` segments (p0, p1), about half of them from hand-picked hard families."""
    lo, hi = m.boundary[:3], m.boundary[3:]
    blocks = m.blocks if len(m.blocks) else np.array([np.r_[(lo + hi) / 2, (lo + hi) / 2]])
    fams = []
    k = n // 10

    def box_points(count, on="corner"):
        b = blocks[rng.integers(len(blocks), size=count)]
        pick = rng.integers(0, 2, size=(count, 3)).astype(bool)
        pts = np.where(pick, b[:, 3:], b[:, :3])
        if on == "face":  # on a face: one coordinate at a face, the others inside the face
            inner = b[:, :3] + rng.uniform(0, 1, (count, 3)) * (b[:, 3:] - b[:, :3])
            axis = rng.integers(3, size=count)
            keep = np.eye(3, dtype=bool)[axis]
            pts = np.where(keep, pts, inner)
        elif on == "edge":
            inner = b[:, :3] + rng.uniform(0, 1, (count, 3)) * (b[:, 3:] - b[:, :3])
            axis = rng.integers(3, size=count)
            free = np.eye(3, dtype=bool)[axis]
            pts = np.where(free, inner, pts)
        return pts

    uniform = lambda c: rng.uniform(lo, hi, (c, 3))
    # 1. uniform long segments, 2. short segments
    fams.append((uniform(3 * k), uniform(3 * k)))
    a = uniform(2 * k)
    fams.append((a, a + rng.normal(0, 0.3, a.shape)))
    # 3. zero-length segments at corners, on faces, and random points
    for on in ("corner", "face"):
        p = box_points(k // 3, on)
        fams.append((p, p.copy()))
    p = uniform(k // 3)
    fams.append((p, p.copy()))
    # 4. endpoints exactly on faces, edges and corners, other end random
    for on in ("face", "edge", "corner"):
        p = box_points(k // 3, on)
        fams.append((p, uniform(len(p))))
    # 5. axis-parallel segments in a face plane or along an edge line of some box
    for on in ("face", "edge"):
        p = box_points(k // 2, on)
        q = p.copy()
        axis = rng.integers(3, size=len(p))
        q[np.arange(len(p)), axis] += rng.normal(0, 2, len(p))
        fams.append((p, q))
    # 6. segments through (or just past) a corner or edge point: p = x - v, q = x + v
    for on in ("corner", "edge"):
        x = box_points(k // 2, on)
        v = rng.normal(0, 1, x.shape)
        v[: len(v) // 2] = np.round(v[: len(v) // 2] * 4) / 4  # dyadic: passes exactly through x
        fams.append((x - v, x + v))
    p0 = np.vstack([f[0] for f in fams])
    p1 = np.vstack([f[1] for f in fams])
    rest = n - len(p0)
    if rest > 0:
        p0 = np.vstack([p0, uniform(rest)])
        p1 = np.vstack([p1, uniform(rest)])
    return p0[:n], p1[:n]
