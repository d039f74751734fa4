"""Multirotor frames: where the rotors sit and which way they spin, by name.

A frame is one module in this package defining ``FRAME = Frame(name, layout)``: ``layout(arm_m)``
gives the rotors' positions (N, 3) in the body frame (x forward, z up, metres) and their spin
signs (N,) (+1: the rotor's reaction torque is +z, seen from above it turns clockwise). Every
module here is found by itself (``frames()``), so a new frame (a + quadrotor, a hexarotor) is
one new file, and a vehicle JSON naming it (``"frame": "hexa_x"``).
"""
from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Frame:
    """``name``; ``layout(arm_m)`` -> (rotor positions (N, 3) m, spin signs (N,))."""

    name: str
    layout: Callable[[float], tuple[np.ndarray, np.ndarray]]
    summary: str = ""


def ring(count: int, first_deg: float, arm_m: float) -> np.ndarray:
    """``count`` rotor positions (count, 3) evenly round a circle of radius ``arm_m`` in the body
    x-y plane, the first at ``first_deg`` from body x, counter-clockwise seen from above."""
    angles = np.radians(first_deg) + np.arange(count) * 2.0 * np.pi / count
    return np.column_stack([arm_m * np.cos(angles), arm_m * np.sin(angles), np.zeros(count)])


def alternating(count: int) -> np.ndarray:
    """Spin signs +1, -1, +1, ... round the ring (neighbours turn opposite ways)."""
    return np.array([1.0 if i % 2 == 0 else -1.0 for i in range(count)])


@lru_cache(maxsize=None)
def frames() -> dict[str, Frame]:
    """Every frame in this package, by name."""
    out = {}
    for info in pkgutil.iter_modules(__path__):
        module = importlib.import_module(f"{__name__}.{info.name}")
        frame = getattr(module, "FRAME", None)
        if isinstance(frame, Frame):
            out[frame.name] = frame
    return out
