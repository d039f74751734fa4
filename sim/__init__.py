"""PyBullet worlds, ruckig trajectories, rollouts and rendering.

Public modules: ``options``, ``run``, ``validate``, ``pipeline``, ``robots``, ``artifacts``,
``world``, ``suite``, ``cli``, ``outputs``; subpackages ``stages``, ``motion``, ``views``, ``bench``.
"""

__all__ = ["options", "run", "validate", "pipeline", "robots", "artifacts", "world", "suite",
           "cli", "outputs", "stages", "motion", "views", "bench"]
