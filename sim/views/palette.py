"""The colours of a run's pictures, one per thing shown, the same in frames, plot and viewer."""
from __future__ import annotations

PATH = (0.10, 0.35, 0.95)        # the planned (verified) path
EXECUTED = (0.95, 0.55, 0.05)    # the executed motion, or the flown one
REFERENCE = (0.58, 0.40, 0.74)   # the trajectory a flight tracks
VEHICLE = (0.15, 0.15, 0.15)     # a flown quadrotor's arms and rotor discs
ROBOT = (0.90, 0.10, 0.10)       # the robot now
BAD = (1.00, 0.00, 0.00)         # colliding segments
ENTRY = (0.55, 0.00, 0.00)       # where they enter a box
START = (0.17, 0.63, 0.17)
GOAL = (0.00, 0.55, 0.60)
ERROR = (0.58, 0.40, 0.74)       # a flight's tracking error against time

# what each named curve of a picture is drawn in
CURVES = {"path": PATH, "planned path": PATH, "executed": EXECUTED, "flown": EXECUTED, "reference": REFERENCE}


def hex_colour(rgb: tuple) -> str:
    """``#rrggbb`` of an (r, g, b) triple in 0..1."""
    return "#" + "".join(f"{round(255 * max(0.0, min(1.0, c))):02x}" for c in rgb)
