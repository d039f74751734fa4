"""Validating anyone's path (``scripts/validate.py --path``): the same pipeline as a planned run,
with the path read from a file instead of planned: load -> verify -> execute -> fly -> render
-> report. A valid path is executed as run_sim does; an invalid one only with
``execute_anyway`` (then rest-to-rest when no blend can be certified round its boxes), and is
drawn with its colliding segments in red."""
from __future__ import annotations

from sim.options import ValidateOptions
from sim.pipeline import finish, staged
from sim.stages.load import load_path_run
from sim.stages.plan import given


def validate(opts: ValidateOptions, progress=None) -> tuple[dict, int]:
    """``validate.py --path``: returns (report, exit status 0 valid or 1 invalid); raises BadInput."""
    say = progress or (lambda msg: None)
    loaded = load_path_run(opts, progress)
    staging = staged(loaded)
    with staging:
        return finish(loaded, given(loaded), staging, say, given=True)
