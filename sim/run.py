"""A planned run, from options to report: load -> plan -> verify -> execute -> fly -> render ->
report (``sim.stages``; the stages after planning in ``sim.pipeline``). Behind
``scripts/run_sim.py``, suites and the benchmark."""
from __future__ import annotations

from planners.warmup import start_warm_up
from sim.options import RunOptions
from sim.pipeline import finish, staged
from sim.stages.load import load_run
from sim.stages.plan import plan


def run(opts: RunOptions, progress=None) -> tuple[dict, int]:
    """Run the whole pipeline; returns (report, exit status 0 or 1). Raises BadInput.

    ``progress(message)``, if given, hears what stage is running (and a heartbeat while
    planning). Every output is staged and moved into place together at the end."""
    say = progress or (lambda msg: None)
    start_warm_up(opts.planner)   # the plan stage waits for it; the map is read and indexed meanwhile
    loaded = load_run(opts, progress)
    for warning in loaded.warnings:
        say(warning)
    staging = staged(loaded)
    with staging:
        planned = plan(loaded, progress)
        return finish(loaded, planned, staging, say)
