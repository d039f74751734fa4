"""The geometry the planners stand on: exact segment-box kernels, the box tree and its grid,
box merging, lattices, polyline lengths, and the exact verdict on anyone's path.

``kernels`` (a segment against one closed box), ``grid`` and ``boxtree`` (the broad phase),
``merge`` (boxes whose union is a box), ``world`` (what a map carries, computed once),
``lattice`` (even lattices and gap planes), ``polyline`` (lengths), ``exact`` (verdicts exact on
the doubles, rational arithmetic near the boundary). Nothing here knows a planner.
"""

__all__ = ["kernels", "grid", "boxtree", "merge", "world", "lattice", "polyline", "exact"]
