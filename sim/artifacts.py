"""Every file a run writes into its output directory, declared once: its name, what it is,
which stage writes it and when a run writes it.

The up-front checks (``check_outputs``), the staging and its stale-file cleanup
(``sim.outputs.Staging`` is given ``names()``) and the summary line all read this list, so a
new output is one ``Artifact`` here and its writer in the stage named.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from sim.outputs import OutputError, check_dir, check_distinct, check_file


@dataclass(frozen=True)
class Artifact:
    """``name`` in the output directory (a directory when ``directory``); ``what`` it is, for
    messages; ``stage`` the stage module that writes it (``sim.stages.<stage>``); ``wanted(opts,
    foreign)`` whether a run with these options writes it (``foreign``: the planner is someone
    else's code); ``drawn``: a picture (listed in the summary's "rendered" line)."""

    name: str
    what: str
    stage: str
    wanted: Callable[[object, bool], bool]
    directory: bool = False
    drawn: bool = False


def _video(kind: str):
    return lambda o, foreign: o.render and o.video in (kind, "both")


ARTIFACTS = (
    Artifact("report.json", "report", "report", lambda o, foreign: o.write_report and not o.report),
    Artifact("trajectory.csv", "trajectory CSV", "execute", lambda o, foreign: o.execute and o.write_report),
    Artifact("flight.csv", "flight CSV", "fly",
             lambda o, foreign: o.execute and o.write_report and o.robot == "quadrotor"),
    Artifact("frames", "frames directory", "render", lambda o, foreign: o.render, directory=True, drawn=True),
    Artifact("rollout.gif", "rollout GIF", "render", _video("gif"), drawn=True),
    Artifact("rollout.mp4", "rollout MP4", "render", _video("mp4"), drawn=True),
    Artifact("plot.png", "plot", "render", lambda o, foreign: o.render, drawn=True),
    Artifact("viewer.html", "viewer", "render", lambda o, foreign: o.render, drawn=True),
    Artifact("planner.log", "planner log", "plan", lambda o, foreign: foreign and (o.write_report or o.render)),
)


def names() -> tuple[str, ...]:
    """The files a run may write into its output directory (not its directories)."""
    return tuple(a.name for a in ARTIFACTS if not a.directory)


def directories() -> tuple[str, ...]:
    """The directories a run may write into its output directory."""
    return tuple(a.name for a in ARTIFACTS if a.directory)


def wanted(opts, foreign: bool = False) -> list[Artifact]:
    """The artifacts a run with ``opts`` writes."""
    return [a for a in ARTIFACTS if a.wanted(opts, foreign)]


def drawn(written: list[str]) -> list[str]:
    """Of the files ``written``, the pictures, in the list's order (for the summary line)."""
    return [a.name for a in ARTIFACTS if a.drawn and not a.directory and a.name in written]


@dataclass(frozen=True)
class OutputPlan:
    """Where a run writes: ``out`` (directory), ``report`` (file, None: none), ``report_in_out``
    (it is ``out/report.json``), ``files`` (the artifacts' names this run writes), ``shorten``
    (``validate.py --shorten``'s CSV, None: none)."""

    out: Path
    report: Path | None
    report_in_out: bool
    files: tuple
    shorten: Path | None = None


def check_outputs(opts, out: Path, inputs: dict, foreign: bool = False) -> OutputPlan:
    """Check every path the run will write, before any work: raises OutputError (one line).

    ``inputs``: description -> path of the run's input files, none of which an output may be."""
    shorten = getattr(opts, "shorten", None)
    for flag, value in (("--out", opts.out), ("--report", opts.report), ("--shorten", shorten)):
        if value is not None and not str(value).strip():
            raise OutputError(f"{flag} must not be an empty path")
    report = (Path(opts.report) if opts.report else out / "report.json") if opts.write_report else None
    mine = wanted(opts, foreign)
    if mine:
        check_dir(out, "output directory (--out)")
    for a in mine:
        (check_dir if a.directory else check_file)(out / a.name, a.what if a.directory else "output file")
    written = {}
    if shorten is not None:
        check_file(Path(shorten), "shortened path (--shorten)")
        written["shortened path (--shorten)"] = Path(shorten)
    if report is not None:
        what = "report (--report)" if opts.report else "report"
        check_file(report, what)
        written = {what: report, **written,
                   **{a.what: out / a.name for a in mine if not a.directory and a.name != "report.json"}}
    if written:
        check_distinct(written, inputs)
    return OutputPlan(out, report, report is not None and not opts.report,
                      tuple(a.name for a in mine if not a.directory), Path(shorten) if shorten is not None else None)
