"""A run's options, each declared once: its flag, default, unit, check and help text.

Every option is a dataclass field whose metadata is an ``Option``: ``sim.cli.add_options``
turns the fields into command-line flags, ``from_args`` builds the dataclass back from parsed
arguments, and ``check_options`` refuses a bad value with one line naming the flag, whether
the options came from the command line or from Python. ``RunOptions`` (run_sim.py, the
benchmark, suites) and ``ValidateOptions`` (validate.py --path) share ``CommonOptions``.
A planner's own options (``--weight``, ``--resolution``, ...) are declared in its parameter
dataclass (``planners.params.cli``) and arrive in ``RunOptions.planner_options``.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field

from planners.problem import DEFAULT_CLEARANCE_M, DEFAULT_TIME_LIMIT_S
from sim.motion.flight import FlightParams
from sim.motion.sensing import SENSING_KINDS
from sim.motion.trajectory import Limits
from sim.motion.vehicle import CRAZYFLIE
from sim.robots import ROBOTS as ROBOT_KINDS

EXECUTION_MODES = ("blend", "stop")
ROBOTS = tuple(ROBOT_KINDS)
VIDEO_CHOICES = ("gif", "mp4", "both")
YAW_MODES = ("fixed", "follow")
DEFAULT_PERIOD_S = 0.01   # rollout sampling (control) period


class BadInput(ValueError):
    """Unusable input (map, start/goal, options): exit status 2, one line, no report."""


@dataclass(frozen=True)
class Option:
    """How a field is given on the command line: ``flag``; ``kind`` the argument's parser
    (number, count, text, bytes, point: three numbers, flag: on/off, choice: one of
    ``choices``); ``check`` a test of the value, returning why it is refused or None; ``cli``
    False: Python only (set by the scripts, not a flag)."""

    flag: str
    help: str
    kind: str = "number"
    choices: tuple = ()
    metavar: tuple | str | None = None
    check: object = None
    cli: bool = True


def option(default, flag: str, help: str, **kw) -> dataclasses.Field:
    """A dataclass field declared as the option ``flag``."""
    factory = {"default_factory": (lambda v=default: type(v)(v))} if isinstance(default, (dict, list)) else \
        {"default": default}
    return field(metadata={"option": Option(flag, help, **kw)}, **factory)


def options_of(cls) -> list[tuple[str, Option, object]]:
    """(field name, its Option, its default) of every option field of a dataclass."""
    out = []
    for f in dataclasses.fields(cls):
        opt = f.metadata.get("option")
        if opt is not None:
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            out.append((f.name, opt, default))
    return out


# -- checks: each returns why a value is refused, or None ----------------------------------

def _real(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def positive(unit: str):
    return lambda v: None if _real(v) and v > 0 else f"must be > 0 {unit}, got {v}".replace("  ", " ")


def at_least_zero(unit: str):
    return lambda v: None if _real(v) and v >= 0 else f"must be a finite number >= 0 {unit}, got {v}"


def optional(check):
    return lambda v: None if v is None else check(v)


def seed_check(v):
    ok = isinstance(v, numbers.Integral) and not isinstance(v, bool) and 0 <= int(v) < 2 ** 63
    return None if ok else f"must be an integer >= 0, got {v}"


def choice_check(choices):
    return lambda v: None if v in choices else f"must be one of {', '.join(choices)}, got {v!r}"


def point_check(v):
    if v is None:
        return None
    try:
        ok = len(v) == 3 and all(_real(x) for x in v)
    except TypeError:
        ok = False
    return None if ok else f"must be 3 finite numbers, got {v!r}"


def wind_check(v):
    return point_check(v) if v is not None else "must be 3 finite numbers"


@dataclass
class CommonOptions:
    """What every run of the pipeline takes (lengths in metres, times in seconds)."""

    map: str = option("", "--map", "bundled map name or path to a map file", kind="text", cli=False)
    start: tuple | None = option(None, "--start", "start point, m (default: the bundled map's; a map file needs it)",
                                 kind="point", metavar=("X", "Y", "Z"), check=point_check)
    goal: tuple | None = option(None, "--goal", "goal point, m (default: the bundled map's; a map file needs it)",
                                kind="point", metavar=("X", "Y", "Z"), check=point_check)
    clearance: float | None = option(None, "--clearance", "distance kept from boxes, m", check=optional(at_least_zero("m")))
    goal_tolerance_m: float = option(1e-6, "--goal-tolerance",
                                     "how far the path may end from the goal, m (default 1e-6; the course's rule is "
                                     "0.3162)", check=at_least_zero("m"))
    execution: str = option("blend", "--execution",
                            "blend: pass corners without stopping where a certified blend is faster; stop: rest-to-rest "
                            "at every vertex (default blend)", kind="choice", choices=EXECUTION_MODES,
                            check=choice_check(EXECUTION_MODES))
    v_max: float = option(Limits.v_max, "--v-max", f"speed limit, m/s (default {Limits.v_max:g})")
    a_max: float = option(Limits.a_max, "--a-max", f"acceleration limit, m/s^2 (default {Limits.a_max:g})")
    j_max: float = option(Limits.j_max, "--j-max", f"jerk limit, m/s^3 (default {Limits.j_max:g})")
    period_s: float = option(DEFAULT_PERIOD_S, "--control-period",
                             f"rollout sampling period, s (default {DEFAULT_PERIOD_S:g})", check=positive("s"))
    video: str = option("both", "--video", "rollout animations: rollout.gif, rollout.mp4 (H.264) or both (default both)",
                        kind="choice", choices=VIDEO_CHOICES, check=choice_check(VIDEO_CHOICES))
    robot: str = option("point", "--robot", "point: the kinematic check; quadrotor: also fly the trajectory with a "
                        "simulated quadrotor in PyBullet's physics (default point)", kind="choice", choices=ROBOTS,
                        check=choice_check(ROBOTS))
    vehicle: str | None = option(None, "--vehicle", "quadrotor parameters, a JSON file of sim.motion.vehicle.Vehicle "
                                 "fields (default: the Crazyflie 2.x)", kind="text")
    wind: tuple = option((0.0, 0.0, 0.0), "--wind", "constant wind, m/s (default 0 0 0)", kind="point",
                         metavar=("VX", "VY", "VZ"), check=wind_check)
    gust: float = option(0.0, "--gust", "turbulence RMS per axis, m/s (seeded by --seed; default 0)")
    wind_ramp_s: float = option(0.0, "--wind-ramp", "seconds over which --wind and --gust rise linearly from calm "
                                "(default 0: full strength from the start)")
    sensing: str = option("ideal", "--sensing", "ideal: the controller reads the true state; noisy: an estimate from "
                          "simulated IMU and motion-capture fixes (seeded by --seed; default ideal)", kind="choice",
                          choices=SENSING_KINDS, check=choice_check(SENSING_KINDS))
    yaw: str = option("fixed", "--yaw", "fixed: the heading stays 0; follow: the vehicle turns to face its direction of "
                      "travel (quadrotor only; default fixed)", kind="choice", choices=YAW_MODES,
                      check=choice_check(YAW_MODES))
    ground_effect: bool = option(False, "--ground-effect", "rotors near a surface below them give more thrust (the "
                                 "model gym-pybullet-drones uses; quadrotor only)", kind="on")
    quadratic_drag: bool = option(False, "--quadratic-drag", "add the body's parasitic drag, quadratic in airspeed "
                                  "(the vehicle's quadratic_drag_n_per_m2_s2; quadrotor only)", kind="on")
    physics_hz: float = option(FlightParams.physics_hz, "--physics-rate",
                               f"physics steps per second, >= 500 (default {FlightParams.physics_hz:g})")
    control_hz: float = option(FlightParams.control_hz, "--control-rate",
                               f"controller updates per second, >= 100 (default {FlightParams.control_hz:g})")
    out: str | None = option(None, "--out", "output directory", kind="text")
    report: str | None = option(None, "--report", "report JSON path (default OUT/report.json)", kind="text")
    render: bool = option(True, "--no-render", "skip frames, animations, viewer and plot", kind="off")
    execute: bool = True           # False: plan and verify only (the benchmark)
    write_report: bool = True      # False: no report.json or trajectory.csv (the benchmark)
    seed: int | None = option(None, "--seed", "random seed: of randomised planners (Bi-RRT) and the gusts (default 0)",
                              kind="count", check=optional(seed_check))
    extra: dict = field(default_factory=dict)   # more planner parameter fields by name (Python only)


@dataclass
class RunOptions(CommonOptions):
    """``run_sim.py``'s options: the problem and the planner; ``planner_options`` holds the
    planner's own flags (``{"weight": 2.0}``), declared in its parameter dataclass."""

    planner: str = option("astar", "--planner", "", kind="text", cli=False)
    time_limit_s: float = option(DEFAULT_TIME_LIMIT_S, "--time-limit",
                                 f"planning budget, s (default {DEFAULT_TIME_LIMIT_S:g})", check=positive("s"))
    planner_options: dict = field(default_factory=dict)


@dataclass
class ValidateOptions(CommonOptions):
    """``validate.py --path``'s options: someone's path instead of a planner."""

    path: str = option("", "--path", "path file: CSV (header optional), whitespace text, .npy, or JSON (a list of "
                       "triples, or an object with \"path\", e.g. a report.json)", kind="text", cli=False)
    execute_anyway: bool = option(False, "--execute-anyway", "execute an invalid path too (reports the first contact)",
                                  kind="on")
    shorten: str | None = option(None, "--shorten", "write the path, taut in its own corridor (deformed continuously, "
                                 "kept free at --clearance), to this CSV (x,y,z); with --suite: this file name in "
                                 "each problem's folder", kind="text")


CLEARANCE_HELP = {
    "run": f"distance kept from boxes, m (default {DEFAULT_CLEARANCE_M:g}; with --robot quadrotor the vehicle's radius "
           f"plus {CRAZYFLIE.tracking_margin_m:g} m, {CRAZYFLIE.radius_m + CRAZYFLIE.tracking_margin_m:g} m for the "
           "Crazyflie)",
    "validate": f"boxes are inflated by this, m (default 0 for --path: touching is a collision; {DEFAULT_CLEARANCE_M:g} "
                "for --suite, as for our planners; with --robot quadrotor the vehicle's radius plus its tracking margin)",
}


def check_options(opts: CommonOptions) -> None:
    """Refuse the first option whose value its check refuses: BadInput naming the flag."""
    for name, opt, _default in options_of(type(opts)):
        if opt.check is not None:
            why = opt.check(getattr(opts, name))
            if why:
                raise BadInput(f"{opt.flag} {why}")


def from_args(cls, args, **more):
    """``cls`` from parsed arguments: every option field whose flag was added to the parser."""
    kw = {}
    for name, opt, _default in options_of(cls):
        dest = opt.flag.lstrip("-").replace("-", "_")
        if hasattr(args, dest):
            value = getattr(args, dest)
            if opt.kind == "off":
                value = not value
            elif opt.kind == "point" and value is not None:
                value = tuple(value)
            kw[name] = value
    kw.update(more)
    return cls(**kw)
