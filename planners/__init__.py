"""Search and geometry: exact collision checks, weighted A*, Bi-RRT and path smoothing.

This package never imports PyBullet; it depends only on ``maps``.

Public modules: ``problem`` (the query and the result), ``registry`` (the planners by name),
``collision`` (the checker a planner is given), ``pipeline`` (the base class and the re-check),
``params``, ``astar``, ``birrt``, ``smoothing``, ``peers``, ``external``, ``warmup``; ``geometry``
and ``foreign`` are subpackages. ``heap``, ``nearest`` and ``corridor`` are internal.
"""

__all__ = ["problem", "registry", "collision", "pipeline", "params", "astar", "birrt",
           "smoothing", "peers", "external", "warmup", "geometry", "foreign"]
