"""Course-interface planners for the tests: the straight line, as a class and as a function."""
import numpy as np


class StraightLine:
    def __init__(self, boundary, blocks):
        self.boundary, self.blocks = boundary, blocks

    def plan(self, start, goal):
        return np.vstack([start, goal])


def straight(boundary, blocks, start, goal):
    return [list(start), list(goal)]


def over_the_top(boundary, blocks, start, goal):
    """Up to just under the ceiling, across, and down: free on maps whose boxes leave the top open."""
    top = boundary[0, 5] - 0.05
    return np.array([start, [start[0], start[1], top], [goal[0], goal[1], top], goal])


NOT_A_PLANNER = 42
