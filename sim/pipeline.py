"""The stages after the path, in order, for a planned run (``sim.run``) and a given path
(``sim.validate``) alike: verify -> execute -> fly -> render -> report.

``staged(loaded)`` opens the run's staging before planning (it notes what stands at each output
path then, before a plugged-in planner could plant anything there); ``finish`` runs the stages
on the path and commits the set. The difference between the two kinds of run is what they ask
of the verdict (a planned path must also have no ray hit at all) and whether an invalid path is
executed (``validate.py --execute-anyway``).
"""
from __future__ import annotations

import dataclasses

from sim.artifacts import directories, names
from sim.outputs import Staging
from sim.stages.execute import ExecutionRefused, run_execution
from sim.stages.fly import fly_stage
from sim.stages.load import Loaded
from sim.stages.plan import Planned, discard_log
from sim.stages.render import make_scene, render
from sim.stages.report import Outcome, commit, keep_log, passed, path_report, run_report, write_motion
from sim.stages.shorten import shorten_stage
from sim.stages.verify import verify
from sim.world import World


def staged(loaded: Loaded) -> Staging:
    """The run's staging, made before any work (what stands at each output path is noted now)."""
    o = loaded.outputs
    externals = (() if o.report_in_out or o.report is None else (o.report,)) + \
        ((o.shorten,) if o.shorten is not None else ())
    inputs = (loaded.opts.map, getattr(loaded.opts, "path", None), loaded.opts.vehicle)
    return Staging(o.out, names=names(), dirs=directories(), inputs=inputs, externals=externals)


def finish(loaded: Loaded, planned: Planned, staging: Staging, progress, given: bool = False) -> tuple[dict, int]:
    """Verify, execute, fly, render and report ``planned`` (a planner's result, or with ``given``
    someone's path): (the report, exit status 0 or 1)."""
    opts = loaded.opts
    try:
        log = keep_log(planned, loaded, staging)
        out = _stages(loaded, planned, staging, progress, execute_invalid=given and opts.execute_anyway) \
            if planned.has_path else Outcome()
        if given and loaded.outputs.shorten is not None and out.verified is not None and out.verified.valid:
            progress(f"shortening the path in its own corridor ({len(planned.path)} points) ...")
            out = dataclasses.replace(out, shortened=shorten_stage(
                loaded.map, planned.path, loaded.start, loaded.goal, loaded.clearance, opts.goal_tolerance_m,
                str(loaded.outputs.shorten), staging))
        report = path_report(loaded, planned, out) if given else run_report(loaded, planned, out, log)
        return commit(report, loaded.outputs, staging), 0 if passed(planned, out, strict_rays=not given) else 1
    finally:
        discard_log(planned.log)


def _stages(loaded: Loaded, planned: Planned, staging: Staging, progress, execute_invalid: bool) -> Outcome:
    opts, m = loaded.opts, loaded.map
    progress(f"building the PyBullet world ({len(m.blocks)} boxes; large maps load the boxes near the path only) ...")
    with World(m, progress) as world:
        progress(f"verifying {max(len(planned.path) - 1, 1)} segments exactly and with PyBullet ray tests ...")
        verified = verify(world, m, planned.path, loaded.start, loaded.goal, loaded.clearance, opts.goal_tolerance_m,
                          judgement=planned.judgement)
        executed = flown = None
        refused = refused_what = ""
        if opts.execute and (verified.valid or execute_invalid):
            progress(f"timing the path with ruckig ({opts.execution}) and executing it ...")
            try:
                executed = run_execution(world, m, planned.path, loaded.clearance, loaded.limits, opts.execution,
                                         opts.period_s, valid=verified.valid, progress=progress)
            except ExecutionRefused as exc:
                refused, refused_what = str(exc), "NOT EXECUTED"
            else:
                try:
                    flown = fly_stage(loaded.flight, m, loaded.clearance, executed, progress)
                except ExecutionRefused as exc:
                    refused, refused_what = str(exc), "NOT FLOWN"
                if opts.write_report:
                    write_motion(staging, executed, flown)
        rendered = None
        if opts.render:
            scene = make_scene(m, loaded.start, loaded.goal, planned.path, loaded.limits.v_max,
                               executed.rollout if executed is not None else None,
                               None if verified.valid else verified.bad_segments(),
                               flown.result if flown is not None else None)
            rendered = render(world, scene, staging, loaded.outputs.files, progress)
    return Outcome(verified, executed, flown, rendered, refused, refused_what)
