"""The one place that knows the planners: name -> what to build and how it is driven.

Adding a planner: write its module (a ``Planner`` subclass and a frozen parameter dataclass)
and add one ``Entry`` below; ``run_sim.py --planner``, the benchmark and its figures pick it up.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

from planners.astar import AStar, AStarParams
from planners.birrt import BiRRT, BiRRTParams
from planners.external import ExternalParams, ExternalPlanner
from planners.foreign import SpecError, check_spec, is_spec
from planners.params import CliParam, cli_params
from planners.peers import MCPParams, OMPLParams, OMPLPlanner, SkimageMCP
from planners.problem import InvalidProblem
from planners.smoothing import SmoothingParams

NO_SMOOTHING = SmoothingParams(enabled=False)


@dataclass(frozen=True)
class Entry:
    """One registered planner.

    ``sweep``: the parameter fields a benchmark sweep varies (weights, resolutions);
    ``seeded``: randomised, so the run's seed matters (and is reported);
    ``overrides``: parameter values that make this entry a variant of ``planner``'s defaults
    (e.g. with post-processing off, for like-for-like comparisons with peers);
    ``peer``: another project's planner, from the optional package of that name;
    ``fresh_process``: keeps process-global state (OMPL's RNG), so the benchmark runs each job
    in a new process for its seed to mean what it says;
    ``external``: someone else's planner (``FILE.py:NAME``), run in a child process
    (``planners.external``): its path is judged as it is, never smoothed;
    ``from_run``: parameter fields set from the run's own options of the same meaning
    (param field -> options field, e.g. the plug-in's seed). The command-line options a planner
    takes are the ``planners.params.cli`` fields of its parameter dataclass (``options``).
    """

    name: str
    planner: type
    params: type
    sweep: tuple = ()
    seeded: bool = False
    overrides: dict = field(default_factory=dict)
    summary: str = ""
    peer: str = ""
    fresh_process: bool = False
    external: bool = False
    from_run: tuple = ()

    @property
    def options(self) -> dict[str, str]:
        """Its command-line options: flag (without dashes) -> parameter field."""
        return {flag: name for flag, (name, _cli, _default) in cli_params(self.params).items()
                if name not in self.overrides}


_ENTRIES = [
    Entry("astar", AStar, AStarParams, sweep=("weight", "resolution_m"), summary="weighted A* on a 26-connected lattice"),
    Entry("birrt", BiRRT, BiRRTParams, seeded=True, summary="bidirectional RRT (RRT-Connect) with re-route"),
    Entry("astar_raw", AStar, AStarParams, sweep=("weight", "resolution_m"), overrides={"smoothing": NO_SMOOTHING},
          summary="A* without smoothing"),
    Entry("astar_uniform", AStar, AStarParams, sweep=("weight", "resolution_m"), overrides={"coarse_factor": 1},
          summary="A* on the even lattice at --resolution alone (no coarser lattices first)"),
    Entry("birrt_raw", BiRRT, BiRRTParams, seeded=True, overrides={"smoothing": NO_SMOOTHING, "roadmap_radius_m": 0.0},
          summary="plain RRT-Connect: no re-route, no smoothing"),
    Entry("birrt_one", BiRRT, BiRRTParams, seeded=True, overrides={"searches": 1, "lead_cells": 0},
          summary="Bi-RRT re-routing through its first search only, no lattice route (bad seeds go the long way)"),
    Entry("birrt_nolead", BiRRT, BiRRTParams, seeded=True, overrides={"lead_cells": 0},
          summary="Bi-RRT with independent searches instead of the lattice route (the schedule before it)"),
    Entry("ompl_rrtconnect", OMPLPlanner, OMPLParams, seeded=True, peer="ompl", fresh_process=True,
          summary="OMPL's RRTConnect, first solution"),
    Entry("ompl_rrtconnect_simplify", OMPLPlanner, OMPLParams, seeded=True, peer="ompl", fresh_process=True,
          overrides={"simplify": True}, summary="OMPL's RRTConnect and its path simplifier"),
    Entry("ompl_bitstar", OMPLPlanner, OMPLParams, seeded=True, peer="ompl", fresh_process=True,
          overrides={"algorithm": "BITstar", "time_budget_s": 2.0}, summary="OMPL's BIT*, a fixed time budget"),
    Entry("skimage_mcp", SkimageMCP, MCPParams, peer="skimage",
          summary="scikit-image's MCP_Geometric on our voxel grid"),
]
PLANNERS: dict[str, Entry] = {e.name: e for e in _ENTRIES}


class UnknownPlanner(InvalidProblem):
    """A planner name that is not registered."""


def register(e: Entry) -> None:
    """Add (or replace) a planner; it then shows up wherever planners are listed."""
    PLANNERS[e.name] = e


def names() -> list[str]:
    """Every registered planner, in registration order."""
    return list(PLANNERS)


def entry(name: str) -> Entry:
    """The entry of ``name`` (``ompl-rrtconnect`` and ``ompl_rrtconnect`` are the same name), or
    of a user's planner given as ``FILE.py:NAME`` / ``package.module:NAME`` (not registered:
    checked, and made on the fly)."""
    if is_spec(name):
        try:
            spec = check_spec(name)
        except SpecError as exc:
            raise UnknownPlanner(str(exc)) from None
        return Entry(spec, ExternalPlanner, ExternalParams, seeded=True, external=True,
                     from_run=(("seed", "seed"), ("goal_tolerance_m", "goal_tolerance_m")),
                     overrides={"spec": spec}, summary=f"the user's planner {spec} (run in a child process)")
    key = str(name).replace("-", "_")
    if key not in PLANNERS:
        raise UnknownPlanner(f"unknown planner {name!r} (choose from {', '.join(PLANNERS)})")
    return PLANNERS[key]


def peers(package: str | None = None) -> list[str]:
    """The registered peers (of one optional package, if given)."""
    return [e.name for e in PLANNERS.values() if e.peer and (package is None or e.peer == package)]


def ours() -> list[str]:
    """Our own planners (no peers), variants included."""
    return [e.name for e in PLANNERS.values() if not e.peer]


def bases() -> list[str]:
    """Our own planners without their variants: each planner class once, at its defaults."""
    return [e.name for e in PLANNERS.values() if not e.peer and not e.overrides]


def base_of(name: str) -> str:
    """The planner of ours that ``name`` (one of ours) is a variant of; itself when it is none."""
    planner = entry(name).planner
    return next(b for b in bases() if PLANNERS[b].planner is planner)


def variants(names_: list[str]) -> list[str]:
    """The registered variants (same planner class, other defaults) of our planners named."""
    chosen = [entry(n) for n in names_]
    return [e.name for e in PLANNERS.values() if e.overrides and not e.peer and e.name not in names_
            and any(c.planner is e.planner and not c.overrides for c in chosen)]


def planner_flags() -> dict[str, tuple[str, CliParam, object]]:
    """Every planner's command-line option, ours, the peers' and a plug-in's: flag (without
    dashes) -> (parameter field, its CliParam, its default), the first declaration of each."""
    out: dict = {}
    for params in [e.params for e in PLANNERS.values()] + [ExternalParams]:
        for flag, value in cli_params(params).items():
            out.setdefault(flag, value)
    return out


def owners(option: str) -> list[str]:
    """The registered planners that take command-line ``option`` (variants left out)."""
    return [e.name for e in PLANNERS.values() if option in e.options and not e.overrides]


def parameters(name: str, flags: dict, run=None) -> tuple[dict, list[str]]:
    """(the parameter fields of planner ``name`` set by command-line ``flags`` (flag -> value,
    None: not given) and by the run's options ``run``, the flags given that it does not take)."""
    e = entry(name)
    fields_ = {e.options[f]: v for f, v in flags.items() if v is not None and f in e.options}
    fields_.update({param: getattr(run, attr) for param, attr in e.from_run
                    if run is not None and getattr(run, attr) is not None})
    return fields_, [f for f, v in flags.items() if v is not None and f not in e.options]


def make_planner(name: str, **options):
    """A planner by name; ``options`` are fields of its parameter dataclass (anything else is
    refused with an ``InvalidProblem`` naming the fields it has)."""
    e = entry(name)
    allowed = {f.name for f in fields(e.params)}
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise InvalidProblem(f"{name} has no option {', '.join(unknown)} (its options: {', '.join(sorted(allowed))})")
    planner = e.planner(e.params(**{**e.overrides, **options}))
    planner.name = e.name
    return planner
