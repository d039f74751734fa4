"""The shorten stage (``validate.py --shorten OUT.csv``): someone's valid path, taut in its own
corridor (``planners.taut.shorten_path``), re-checked exactly and written as CSV, as a frozen
``Shortened``. An invalid path is not shortened."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.geometry.exact import judge_path
from planners.taut import shorten_path
from sim.outputs import Staging


class ShortenFailed(RuntimeError):
    """The shortened path failed its exact re-check (a bug of ours): nothing is written."""


@dataclass(frozen=True)
class Shortened:
    """``path`` (K, 3); lengths in m; ``residual``: the largest first-order length decrease per
    metre moved left at any bend (0: taut); ``file``: where it was written."""

    path: np.ndarray
    length_before_m: float
    length_m: float
    residual: float
    bends_on_edges: int
    rounds: int
    file: str

    def report(self) -> dict:
        return {"length_before_m": self.length_before_m, "length_m": self.length_m,
                "shorter_by": 1.0 - self.length_m / self.length_before_m if self.length_before_m > 0 else 0.0,
                "residual": self.residual, "bends_on_edges": self.bends_on_edges, "rounds": self.rounds,
                "vertices": int(len(self.path)), "file": self.file, "path": self.path.tolist()}


def csv_text(path: np.ndarray) -> str:
    """``x,y,z`` with a header, each number in full precision (it reads back bit for bit)."""
    return "x,y,z\n" + "".join(",".join(repr(float(v)) for v in row) + "\n" for row in path)


def checked_shorten(world_map, path: np.ndarray, start, goal, clearance: float,
                    goal_tolerance_m: float) -> tuple[np.ndarray, dict]:
    """``shorten_path`` of a valid ``path`` at ``clearance`` (m), re-checked exactly as any path
    we report: (path, its statistics); raises ShortenFailed."""
    short, st = shorten_path(world_map, path, clearance)
    check = judge_path(world_map, short, start, goal, clearance, goal_tolerance_m)
    if not check.valid:
        raise ShortenFailed(f"the shortened path failed its exact re-check ({check.reasons[0]}); not written")
    return short, st


def shorten_stage(world_map, path: np.ndarray, start, goal, clearance: float, goal_tolerance_m: float,
                  target: str, staging: Staging) -> Shortened:
    """Shorten a valid ``path`` at ``clearance`` (m) and stage it for ``target``; raises ShortenFailed."""
    short, st = checked_shorten(world_map, path, start, goal, clearance, goal_tolerance_m)
    with open(staging.external(target), "w") as fh:
        fh.write(csv_text(short))
    return Shortened(short, st["length_before_m"], st["length_after_m"], st["residual"], st["bends_on_edges"],
                     st["rounds"], str(target))
