"""Fake collision checkers for the tests: they answer the same whatever they are asked."""
import numpy as np


class ConstantChecker:
    """A checker that calls every segment and point free (``free``) or blocked, counting checks;
    it knows the map's boundary and, with ``boxes`` from ``inner``, a real checker's boxes and tree."""

    def __init__(self, boundary, free: bool, inner=None):
        self.boundary = np.asarray(boundary, dtype=float)
        self.boxes = inner.boxes if inner is not None else np.zeros((0, 6))
        if inner is not None:
            self.tree, self.clearance = inner.tree, inner.clearance
        self.free, self.checks = free, 0

    def segments_free(self, p0, p1):
        self.checks += len(np.atleast_2d(p0))
        return np.full(len(np.atleast_2d(p0)), self.free, dtype=bool)

    def segment_free(self, a, b):
        self.checks += 1
        return self.free

    def point_free(self, p):
        return self.free
