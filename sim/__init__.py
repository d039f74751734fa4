"""PyBullet worlds, ruckig trajectories, rollouts and rendering."""
