"""Execute a timed polyline in a PyBullet world and check the executed motion."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.collision import distance_to_boxes, world_tree
from sim.trajectory import PolylineTrajectory, polyline_deviation
from sim.world import World


@dataclass
class Rollout:
    times: np.ndarray          # (T,) seconds
    positions: np.ndarray      # (T, 3) metres
    collisions: int            # sample-to-sample steps (or samples) PyBullet calls blocked
    min_clearance: float       # metres, smallest distance of any sample to any box
    max_deviation: float       # metres, largest distance of any sample from the polyline

    def report(self) -> dict:
        return {"duration_s": float(self.times[-1]) if len(self.times) else 0.0,
                "samples": int(len(self.times)), "collisions": int(self.collisions),
                "min_clearance": float(self.min_clearance), "max_deviation": float(self.max_deviation)}


def execute(world: World, trajectory: PolylineTrajectory, period_s: float = 0.01,
            robot_radius: float = 0.05) -> Rollout:
    """Drive a visual-only robot marker along ``trajectory`` every ``period_s`` seconds.

    Continuous check: the motion is checked at the samples and at every vertex of the polyline
    (the times where one straight segment ends and the next begins), and every step between
    consecutive check points is a PyBullet ray test plus point queries. Between two such points
    the motion runs along one straight segment, so the steps are the motion itself whatever the
    control period, and a wall thinner than one step is still caught.
    """
    times, positions = trajectory.sample(period_s)
    marker = world.add_marker(positions[0], radius=robot_radius)
    for p in positions:
        world.move_marker(marker, p)
    world.client.stepSimulation()
    check_times = np.union1d(times, np.concatenate([trajectory.t0, trajectory.t0 + trajectory.durations]))
    check_times = check_times[check_times <= times[-1]]
    checked = trajectory.positions(check_times)
    if len(checked) > 1:
        free = world.segments_free(checked[:-1], checked[1:])
    else:
        free = world.points_free(checked)
    clearance = distance_to_boxes(positions, world_tree(world.map))
    deviation = polyline_deviation(positions, trajectory.points)
    return Rollout(times, positions, int((~free).sum()), float(clearance.min()), float(deviation.max()))
