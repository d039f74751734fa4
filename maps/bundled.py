"""The seven bundled ECE276B maps and their start/goal scenarios."""
from __future__ import annotations

import os
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from maps.format import Map, MapError, parse_map, read_map_file

SCENARIOS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "single_cube": ((2.3, 2.3, 1.3), (7.0, 7.0, 5.5)),
    "maze": ((0.0, 0.0, 1.0), (12.0, 12.0, 5.0)),
    "flappy_bird": ((0.5, 2.5, 5.5), (19.0, 2.5, 5.5)),
    "monza": ((0.5, 1.0, 4.9), (3.8, 1.0, 0.1)),
    "window": ((0.2, -4.9, 0.2), (6.0, 18.0, 3.0)),
    "tower": ((2.5, 4.0, 0.5), (4.0, 2.5, 19.5)),
    "room": ((1.0, 5.0, 1.5), (9.0, 7.0, 1.5)),
}


# The shortest path lengths known for the scenarios (m, at the default 0.01 m clearance), the
# yardstick of the benchmarks and of validate.py --suite.
BEST_KNOWN_M = {"single_cube": 7.8706, "maze": 70.156, "flappy_bird": 24.270, "monza": 72.552, "window": 24.052,
                "tower": 26.535, "room": 10.485}


def names() -> list[str]:
    """The bundled map names."""
    return list(SCENARIOS)


def scenario(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Bundled (start, goal), each an (3,) array in metres."""
    if name not in SCENARIOS:
        raise MapError(f"{name}: no bundled scenario (bundled maps: {', '.join(SCENARIOS)})")
    start, goal = SCENARIOS[name]
    return np.array(start, dtype=float), np.array(goal, dtype=float)


@lru_cache(maxsize=None)
def load_bundled(name: str) -> Map:
    text = resources.files("maps").joinpath("data", f"{name}.txt").read_text(encoding="utf-8")
    return parse_map(text, source=f"{name}.txt", name=name)


def load_map(name_or_path: str | os.PathLike) -> Map:
    """A bundled map by name (see ``maps.names()``) or a map file by path."""
    key = str(name_or_path)
    if key in SCENARIOS:
        return load_bundled(key)
    path = Path(key)
    if path.exists() or os.sep in key or key.endswith(".txt"):
        return read_map_file(path)
    raise MapError(f"{key}: neither a bundled map ({', '.join(names())}) nor an existing file")
