"""The one place that knows the planners: name -> (planner class, parameter class)."""
from __future__ import annotations

from dataclasses import fields

from planners.astar import AStar, AStarParams
from planners.birrt import BiRRT, BiRRTParams

PLANNERS = {
    "astar": (AStar, AStarParams),
    "birrt": (BiRRT, BiRRTParams),
}


class UnknownPlanner(ValueError):
    pass


def names() -> list[str]:
    return list(PLANNERS)


def make_planner(name: str, **options):
    """A planner by name; ``options`` are fields of its parameter dataclass (others ignored)."""
    if name not in PLANNERS:
        raise UnknownPlanner(f"unknown planner {name!r} (choose from {', '.join(PLANNERS)})")
    cls, params_cls = PLANNERS[name]
    allowed = {f.name for f in fields(params_cls)}
    return cls(params_cls(**{k: v for k, v in options.items() if k in allowed and v is not None}))
