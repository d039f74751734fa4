"""Planners that misbehave, for the tests of the child process: each is the course's interface."""
import sys
import time

import numpy as np


class Raises:
    def __init__(self, boundary, blocks):
        pass

    def plan(self, start, goal):
        raise ValueError("the heap is empty")


class Hangs:
    def __init__(self, boundary, blocks):
        pass

    def plan(self, start, goal):
        while True:
            time.sleep(0.01)


class SpinsInC:
    """Busy in one long NumPy call: no Python-level interruption point."""

    def __init__(self, boundary, blocks):
        pass

    def plan(self, start, goal):
        a = np.random.default_rng(0).random((3000, 3000))
        while True:
            a = a @ a
            a /= np.abs(a).max()


class Hog:
    """Allocates without bound, a block at a time (each touched, so it is really used)."""

    def __init__(self, boundary, blocks):
        self.keep = []

    def plan(self, start, goal):
        while True:
            self.keep.append(np.ones(64 * 1024 ** 2 // 8))


class Chatty:
    """Prints a megabyte to stdout and stderr, then returns the way over the top."""

    def __init__(self, boundary, blocks):
        self.top = boundary[0, 5] - 0.05

    def plan(self, start, goal):
        line = "x" * 1023 + "\n"
        sys.stdout.write(line * 1024)
        sys.stderr.write(line * 64)
        return np.array([start, [start[0], start[1], self.top], [goal[0], goal[1], self.top], goal])


class Exits:
    def __init__(self, boundary, blocks):
        pass

    def plan(self, start, goal):
        import os
        os._exit(3)


class NeedsMissingModule:
    def __init__(self, boundary, blocks):
        import pqdict_not_installed_here  # noqa: F401  (students import pqdict, rtree, pyrr ...)

    def plan(self, start, goal):
        return None


class ReturnsNothing:
    def __init__(self, boundary, blocks):
        pass

    def plan(self, start, goal):
        return None


class ReturnsGarbage:
    def __init__(self, boundary, blocks):
        pass

    def plan(self, start, goal):
        return "north, then east"


class ReturnsNaN:
    def __init__(self, boundary, blocks):
        pass

    def plan(self, start, goal):
        return np.array([start, [np.nan, 0, 0], goal])


class WrongConstructor:
    def __init__(self, boundary):
        pass

    def plan(self, start, goal):
        return None


def wrong_arity(boundary, blocks):
    return None


class UsesGlobalRandom:
    """The straight line with a via point drawn from NumPy's global random state."""

    def __init__(self, boundary, blocks):
        self.boundary = boundary

    def plan(self, start, goal):
        top = self.boundary[0, 5] - 0.05
        x = np.random.uniform(0, 1e-3)
        return np.array([start, [start[0] + x, start[1], top], [goal[0], goal[1], top], goal])


class Segfaults:
    """Dies of SIGSEGV inside C code."""

    def __init__(self, boundary, blocks):
        pass

    def plan(self, start, goal):
        import ctypes
        return ctypes.string_at(0)


class ReturnsTooManyPoints:
    """A path of 150,000 points, each one on the straight line: more than a path may have."""

    def __init__(self, boundary, blocks):
        pass

    def plan(self, start, goal):
        t = np.linspace(0.0, 1.0, 150_000)[:, None]
        return np.asarray(start) + t * (np.asarray(goal) - np.asarray(start))
