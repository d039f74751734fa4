"""The load stage: every input read and checked before any work, into one frozen ``Loaded``.

``load_run`` (run_sim.py, suites, the benchmark) reads the map, the problem and the planner;
``load_path_run`` (validate.py --path) reads the map and someone's path. Both check every
option (``sim.options.check_options``), the robot's setup, the trajectory limits and every
output path (``sim.artifacts.check_outputs``). Bad input is a ``BadInput`` with one line.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import maps
from maps.pathfile import PathFileError, load_path
from planners import registry
from planners.foreign import SpecError, check_memory_limit, effective_memory_limit
from planners.geometry.world import world_tree
from planners.problem import DEFAULT_CLEARANCE_M, InvalidProblem, Problem
from sim.artifacts import OutputPlan, check_outputs
from sim.motion.trajectory import Limits, TrajectoryError, check_limits
from sim.options import BadInput, CommonOptions, RunOptions, ValidateOptions, check_options
from sim.outputs import OutputError
from sim.robots import BadRobot, FlightSetup, robot_kind
from sim.world import VALIDATOR_MARGIN_M

MAX_SAMPLES = 2_000_000   # rollout samples; about 100 bytes each across the checks
BIG_MAP_BYTES = 1_000_000
BIG_INDEX_BOXES = 100_000


@dataclass(frozen=True)
class Loaded:
    """A run's checked inputs (metres, seconds). ``problem`` and ``planner`` for a planned run,
    ``path`` (K, 3) for a given one; ``flight``: the robot's setup (None: the point robot);
    ``warnings``: one line each, said before the work and kept in the report."""

    opts: CommonOptions
    map: maps.Map
    start: np.ndarray
    goal: np.ndarray
    clearance: float
    limits: Limits
    flight: FlightSetup | None
    outputs: OutputPlan
    warnings: tuple = ()
    problem: Problem | None = None
    planner: object = None
    path: np.ndarray | None = None

    @property
    def foreign(self) -> bool:
        """The planner is someone else's code (``FILE.py:NAME``)."""
        return self.problem is not None and registry.entry(self.opts.planner).external


def read_map(name: str, progress=None) -> maps.Map:
    """A bundled map or a map file (a progress line for a large one); BadInput."""
    try:
        size = os.path.getsize(name) if name not in maps.names() and os.path.isfile(name) else 0
        if progress is not None and size > BIG_MAP_BYTES:
            progress(f"reading map {name} ({size / 1e6:.0f} MB) ...")
        return maps.load_map(name)
    except maps.MapError as exc:
        raise BadInput(str(exc)) from None


def start_goal(opts: CommonOptions, path: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``--start``/``--goal``, or the bundled scenario's, or a given path's own ends."""
    if (opts.start is None) != (opts.goal is None):
        raise BadInput("give both --start and --goal, or neither")
    if opts.start is not None:
        return np.array(opts.start, float), np.array(opts.goal, float)
    if opts.map in maps.names():
        return maps.scenario(opts.map)
    if path is not None:
        return path[0].copy(), path[-1].copy()
    raise BadInput(f"{opts.map}: a map file needs --start X Y Z and --goal X Y Z")


def robot_setup(opts: CommonOptions, default_clearance: float) -> tuple[FlightSetup | None, float]:
    """(the robot's setup, the clearance its paths keep): checked also when nothing is flown,
    since a quadrotor's clearance is its own."""
    try:
        kind = robot_kind(opts.robot)
        setup = kind.setup(opts)
        return setup, kind.clearance(opts, setup, default_clearance)
    except BadRobot as exc:
        raise BadInput(str(exc)) from None


def limits_for(opts: CommonOptions, start, goal) -> Limits:
    """The trajectory limits, refused before any work when ruckig cannot time this problem."""
    try:
        limits = Limits(opts.v_max, opts.a_max, opts.j_max)
        if opts.execute:
            check_limits(limits, start, goal, opts.period_s, MAX_SAMPLES)
    except (ValueError, TrajectoryError) as exc:
        raise BadInput(str(exc)) from None
    return limits


def outputs_for(opts: CommonOptions, default_out: str, inputs: dict, foreign: bool = False) -> OutputPlan:
    out = Path(opts.out) if opts.out else Path("runs") / re.sub(r"[^\w.-]+", "_", default_out)
    try:
        return check_outputs(opts, out, inputs, foreign)
    except OutputError as exc:
        raise BadInput(str(exc)) from None


def load_run(opts: RunOptions, progress=None) -> Loaded:
    """A planned run's inputs, checked (BadInput), and the map's and the problem's box indices
    built (set-up timed outside the planner, as the peers' set-up is)."""
    check_options(opts)
    world_map = read_map(opts.map, progress)
    start, goal = start_goal(opts)
    flight, clearance = robot_setup(opts, DEFAULT_CLEARANCE_M)
    if progress is not None and len(world_map.blocks) > BIG_INDEX_BOXES:
        progress(f"indexing {len(world_map.blocks)} boxes ...")   # the problem merges them and builds the trees
    try:
        problem = Problem(world_map, start, goal, clearance=clearance, time_limit_s=opts.time_limit_s)
    except InvalidProblem as exc:
        raise BadInput(str(exc) + (" (--clearance)" if "clearance of" in str(exc) else "")) from None
    planner, warnings = _planner(opts, problem)
    limits = limits_for(opts, problem.start, problem.goal)
    foreign = registry.entry(opts.planner).external
    outputs = outputs_for(opts, f"{world_map.name}-{planner.name}", {"map file": opts.map}, foreign)
    world_tree(world_map)
    problem.build_index()
    warnings += [w for w in (clearance_warning(problem.clearance), memory_warning(opts)) if w]
    return Loaded(opts, world_map, problem.start, problem.goal, problem.clearance, limits, flight, outputs,
                  tuple(warnings), problem=problem, planner=planner)


def _planner(opts: RunOptions, problem: Problem):
    """The planner named by ``opts`` with its options, preflighted; and the warnings for options
    it does not take."""
    try:
        fields_, ignored = registry.parameters(opts.planner, opts.planner_options, opts)
        e = registry.entry(opts.planner)
        for flag in ignored:
            if not registry.owners(flag):
                raise BadInput(f"--{flag} is for a planner given as FILE.py:NAME (run in a child process)")
        if "memory_limit_bytes" in fields_:
            check_memory_limit(fields_["memory_limit_bytes"])
        planner = registry.make_planner(opts.planner, **fields_, **opts.extra)
        planner.preflight(problem)
    except (SpecError, InvalidProblem) as exc:
        raise BadInput(str(exc)) from None
    warnings = [f"warning: --{flag} is an option of {', '.join(registry.owners(flag))}; {opts.planner} ignores it"
                for flag in ignored]
    if opts.seed is not None and not e.seeded:
        seeded = [n for n in registry.names() if registry.entry(n).seeded and not registry.entry(n).overrides]
        warnings.append(f"warning: --seed only matters for randomised planners ({', '.join(seeded)}); "
                        f"{opts.planner} ignores it")
    return planner, warnings


def load_path_run(opts: ValidateOptions, progress=None) -> Loaded:
    """A given path's inputs, checked (BadInput): the map, the path file, start and goal (by
    default the scenario's, or the path's own ends for a map file), clearance (default 0)."""
    check_options(opts)
    world_map = read_map(opts.map, progress)
    try:
        path = load_path(opts.path)
    except PathFileError as exc:
        raise BadInput(str(exc)) from None
    start, goal = start_goal(opts, path)
    if not all(math.isfinite(v) for v in (*start, *goal)):
        raise BadInput("--start and --goal must be finite")
    flight, clearance = robot_setup(opts, 0.0)
    limits = limits_for(opts, path[0], path[-1])
    inputs = {"map file": opts.map, "path file": opts.path}
    outputs = outputs_for(opts, f"validate-{world_map.name}-{Path(opts.path).stem}", inputs)
    return Loaded(opts, world_map, np.asarray(start, float), np.asarray(goal, float), clearance, limits, flight,
                  outputs, path=path)


def clearance_warning(clearance: float) -> str | None:
    """A one-line warning when the clearance is below the ray validator's margin, else None."""
    if clearance >= VALIDATOR_MARGIN_M:
        return None
    return (f"warning: --clearance {clearance:g} m is below the ray validator's {VALIDATOR_MARGIN_M:g} m "
            f"margin: a path passing closer than that to a box will fail verification")


def memory_warning(opts: RunOptions) -> str | None:
    """A one-line warning when a plugged-in planner gets less memory than asked for (the shell's
    ``ulimit -v`` is lower), else None."""
    if not registry.entry(opts.planner).external:
        return None
    note = effective_memory_limit(opts.planner_options.get("memory-limit"))[1]
    return f"warning: {note}" if note else None
