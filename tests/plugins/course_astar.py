"""A planner written the way the course's students write them: a weighted A* on a grid, edges
checked by sampling points (so a thin wall or a box corner can slip between samples), and a
path that ends within the course's 0.3162 m of the goal. Only NumPy and the standard library."""
import heapq

import numpy as np

from course_helpers import point_in_any_block   # a sibling module, as students split their code


class MyPlanner:
    def __init__(self, boundary, blocks, res=0.5, samples=4):
        self.boundary = boundary
        self.blocks = blocks
        self.res = res
        self.samples = samples

    def free(self, a, b):
        for t in np.linspace(0.0, 1.0, self.samples):
            if point_in_any_block(a + t * (b - a), self.blocks, self.boundary):
                return False
        return True

    def plan(self, start, goal):
        start, goal = np.asarray(start, float), np.asarray(goal, float)
        r = self.res
        moves = [np.array([i, j, k]) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)]
        key0 = tuple(np.zeros(3, int))
        g = {key0: 0.0}
        parent = {key0: None}
        heap = [(np.linalg.norm(goal - start), key0)]
        closed = set()
        while heap:
            _, k = heapq.heappop(heap)
            if k in closed:
                continue
            closed.add(k)
            p = start + r * np.array(k)
            if np.linalg.norm(p - goal) <= r and self.free(p, goal):
                path = [goal]
                while k is not None:
                    path.append(start + r * np.array(k))
                    k = parent[k]
                return np.array(path[::-1])
            for m in moves:
                nk = tuple(np.array(k) + m)
                q = start + r * np.array(nk)
                cost = g[k] + r * np.linalg.norm(m)
                if nk in closed or cost >= g.get(nk, np.inf) or not self.free(p, q):
                    continue
                g[nk] = cost
                parent[nk] = k
                heapq.heappush(heap, (cost + 1.5 * np.linalg.norm(goal - q), nk))
        return None


class Coarse(MyPlanner):
    """The same on a 1 m grid (quick enough for a whole suite in the tests)."""

    def __init__(self, boundary, blocks):
        super().__init__(boundary, blocks, res=1.0, samples=3)
