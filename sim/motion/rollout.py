"""Execute a timed polyline in a PyBullet world and check the executed motion."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.collision import segments_free
from planners.geometry.boxtree import distance_to_boxes
from planners.geometry.world import world_tree
from sim.motion.trajectory import polyline_deviation, sample_times
from sim.world import World


@dataclass
class Rollout:
    times: np.ndarray          # (T,) seconds
    positions: np.ndarray      # (T, 3) metres
    collisions: int            # steps between check points that PyBullet rays or the exact test call blocked
    min_clearance: float       # metres, smallest distance of any sample to any box
    max_deviation: float       # metres, largest distance of any sample from the polyline
    blocked_times: np.ndarray  # (C,) start times (s) of the blocked steps
    max_speed: float = 0.0         # m/s, sampled norms
    max_acceleration: float = 0.0  # m/s^2
    max_jerk: float = 0.0          # m/s^3, from sample-to-sample acceleration differences
    executed_length_m: float = 0.0  # m, summed steps between the check points (the curve's chords)
    trajectory: object = None       # what was executed (for a flight of the same motion)

    def report(self) -> dict:
        return {"duration_s": float(self.times[-1]) if len(self.times) else 0.0,
                "samples": int(len(self.times)), "collisions": int(self.collisions),
                "min_clearance": float(self.min_clearance), "max_deviation": float(self.max_deviation),
                "max_speed": float(self.max_speed), "max_acceleration": float(self.max_acceleration),
                "max_jerk": float(self.max_jerk), "executed_length_m": float(self.executed_length_m)}


def execute(world: World, trajectory, period_s: float = 0.01, robot_radius: float = 0.05) -> Rollout:
    """Drive a visual-only robot marker along ``trajectory`` (a ``PolylineTrajectory`` or a
    ``sim.motion.blend.BlendedTrajectory``) every ``period_s`` seconds.

    The motion is checked at the samples and at every piece boundary (for rest-to-rest motion,
    the polyline's vertices), and every step between consecutive check points is a PyBullet ray
    test plus point queries and an exact closed-box test on the map. On a straight piece the
    steps are the motion itself whatever the period; on a blended corner they are chords of a
    curve whose certificate (its free chord boxes) is the proof, and these checks its
    independent test.
    """
    times = sample_times(trajectory.duration, period_s)
    positions, vel, acc = trajectory.states(times)
    marker = world.add_marker(positions[0], radius=robot_radius)
    world.trace_marker(marker, positions)
    world.client.stepSimulation()
    check_times = np.union1d(times, np.concatenate([trajectory.t0, trajectory.t0 + trajectory.durations]))
    check_times = check_times[check_times <= times[-1]]
    checked = trajectory.positions(check_times)
    if len(checked) > 1:
        free = world.segments_free(checked[:-1], checked[1:]) & segments_free(world.map, checked[:-1], checked[1:])
        blocked = check_times[:-1][~free]
    else:
        free = world.points_free(checked) & segments_free(world.map, checked, checked)
        blocked = check_times[~free]
    clearance = distance_to_boxes(positions, world_tree(world.map))
    deviation = polyline_deviation(positions, trajectory.points)
    dt = np.diff(times)
    jerk = np.linalg.norm(np.diff(acc, axis=0), axis=1) / dt if len(dt) else np.zeros(1)
    return Rollout(times, positions, int((~free).sum()), float(clearance.min()), float(deviation.max()), blocked,
                   float(np.linalg.norm(vel, axis=1).max()), float(np.linalg.norm(acc, axis=1).max()),
                   float(jerk.max()) if len(jerk) else 0.0,
                   float(np.linalg.norm(np.diff(checked, axis=0), axis=1).sum()), trajectory)
