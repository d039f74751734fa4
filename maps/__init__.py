"""The world: the ECE276B box-map format, validation and the bundled maps.

    m = load_map("room")              # bundled name, or a path to a map file
    start, goal = scenario("room")    # the bundled start and goal
"""
from maps.format import Map, MapError, format_map, parse_map
from maps.bundled import load_map, names, scenario

__all__ = ["Map", "MapError", "format_map", "load_map", "parse_map", "names", "scenario"]
