"""A planner whose module takes 1.5 s to import: that is not plan time."""
import time

import numpy as np

time.sleep(1.5)


def over_the_top(boundary, blocks, start, goal):
    top = boundary[0, 5] - 0.05
    return np.array([start, [start[0], start[1], top], [goal[0], goal[1], top], goal])
