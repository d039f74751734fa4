"""The report stage: the stages' frozen results serialised once into the report JSON (the layout
of docs/INTERFACE.md: run_sim's, or validate.py's), the CSVs written, the set committed; and the
summaries the scripts print."""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass

import numpy as np

from sim.artifacts import OutputPlan, drawn
from sim.motion.flight import write_flight_csv
from sim.outputs import Staging, write_report_json
from sim.rows import PointRows
from sim.stages.execute import Executed
from sim.stages.fly import Flown, closest
from sim.stages.load import Loaded
from sim.stages.plan import Planned
from sim.stages.render import Rendered
from sim.stages.shorten import Shortened
from sim.stages.verify import Verified


@dataclass(frozen=True)
class Outcome:
    """What the stages after planning gave: each None when it did not run; ``refused``: why the
    execution (``NOT EXECUTED``) or the flight (``NOT FLOWN``) could not run."""

    verified: Verified | None = None
    executed: Executed | None = None
    flown: Flown | None = None
    rendered: Rendered | None = None
    refused: str = ""
    refused_what: str = ""
    shortened: Shortened | None = None


def passed(planned: Planned, out: Outcome, strict_rays: bool) -> bool:
    """Exit 0: a path that passed both checkers (with ``strict_rays``, no ray hit at all), was
    executed without a blocked step (when executed) and flown without failing (when flown)."""
    v = out.verified
    return (planned.ok and v is not None and v.valid and not (strict_rays and v.ray_hits)
            and not out.refused and (out.executed is None or out.executed.collisions == 0)
            and (out.flown is None or not out.flown.failed))


def write_motion(staging: Staging, executed: Executed, flown: Flown | None) -> None:
    """trajectory.csv (``t,x,y,z`` per control period, full double precision) and, for a
    flight, flight.csv."""
    r = executed.rollout
    with open(staging.path("trajectory.csv"), "w") as fh:
        fh.write("t,x,y,z\n")
        np.savetxt(fh, np.column_stack([r.times, r.positions]), fmt="%.17g", delimiter=",")
    if flown is not None:
        write_flight_csv(staging.path("flight.csv"), flown.result.rows)


def keep_log(planned: Planned, loaded: Loaded, staging: Staging) -> str | None:
    """A plug-in's output, staged as OUT/planner.log (up to 64 MB: copied, not read into
    memory); its final path, or None."""
    if planned.log is None or "planner.log" not in loaded.outputs.files:
        return None
    shutil.copyfile(planned.log, staging.path("planner.log"))
    return str(loaded.outputs.out / "planner.log")


def _execution(out: Outcome) -> dict | None:
    if out.executed is None:
        return None
    e = out.executed.report()
    if out.flown is not None:
        e["flight"] = out.flown.report()
    elif out.refused_what == "NOT FLOWN":
        e["flight"] = None
    return e


def run_report(loaded: Loaded, planned: Planned, out: Outcome, log: str | None) -> dict:
    """run_sim's report."""
    opts = loaded.opts
    report = {"map": loaded.map.name, "planner": planned.planner, "params": planned.params,
              "start": loaded.start.tolist(), "goal": loaded.goal.tolist()}
    if loaded.warnings:
        report["warnings"] = list(loaded.warnings)
    if loaded.foreign:
        report["planner_file"], _, report["planner_name"] = opts.planner.rpartition(":")
    report.update(planned.report())
    report["verification"] = out.verified.summary() if out.verified is not None else \
        {"segments": 0, "ray_hits": 0, "exact_ok": False}
    report["execution"] = _execution(out)
    report["renderer"], report["frames"] = "none", []
    if log is not None:
        report["planner_log"] = log
    if out.verified is not None and not out.verified.valid:
        report["status"] = "invalid"
        report["verdict"] = out.verified.verdict()
    elif out.refused:
        report["execution_refused"] = out.refused
        report["verdict"] = f"{out.refused_what}: {out.refused}"
    elif out.flown is not None:
        phrase = out.flown.verdict
        if out.flown.failed or passed(planned, out, strict_rays=True):
            report["verdict"] = phrase if out.flown.failed else f"OK: path found, verified, executed and {phrase}"
    if out.rendered is not None:
        report.update(out.rendered.report())
    return report


def path_report(loaded: Loaded, planned: Planned, out: Outcome) -> dict:
    """validate.py's report."""
    opts = loaded.opts
    report = {"map": loaded.map.name, "path_file": planned.path_file, "start": loaded.start.tolist(),
              "goal": loaded.goal.tolist(),
              "params": {"clearance": loaded.clearance, "goal_tolerance": opts.goal_tolerance_m,
                         "execution": opts.execution}, "path": PointRows(planned.path)}
    report.update(out.verified.report)
    report["verdict"] = out.verified.verdict()
    report["execution"] = _execution(out)
    if out.refused:
        report["execution_refused"] = out.refused
        report["verdict"] += f"; {out.refused_what}: {out.refused}"
    elif out.flown is not None:
        report["verdict"] += "; " + out.flown.verdict
    report["renderer"], report["frames"] = "none", []
    if out.rendered is not None:
        report.update(out.rendered.report())
    if opts.shorten is not None:
        report["shortened"] = out.shortened.report() if out.shortened is not None else None
    return report


def commit(report: dict, outputs: OutputPlan, staging: Staging) -> dict:
    """Write the report (standard JSON: no infinities) and move the staged set into place, the
    report last; the report with its path."""
    if outputs.report is not None:
        report["report_path"] = str(outputs.report)
        staged = staging.path("report.json") if outputs.report_in_out else staging.external(outputs.report)
        with open(staged, "w") as fh:
            write_report_json(report, fh)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        staging.commit(last=outputs.report)
    else:
        staging.commit()
    return report


# -- the summaries the scripts print ---------------------------------------------------------------

def seconds(t: float) -> str:
    """A duration with a unit that fits: 1.23 s, 12.3 ms, 45 us."""
    if t >= 1.0 or t == 0.0:
        return f"{t:.3f} s" if t < 100 else f"{t:.1f} s"
    if t >= 1e-3:
        return f"{t * 1e3:.3g} ms"
    return f"{t * 1e6:.3g} us"


def _search_line(st: dict) -> str:
    levels = st.get("level_spacings_m") or []
    parts = [f"{n} on the {s:g} m lattice" for s, n in zip(levels, st.get("level_expansions", []))]
    if st.get("alternative_expansions"):
        parts.append(f"{st['alternative_expansions']} on it shifted")
    if levels and st.get("edge_expansions"):   # A*'s are part of its count (Bi-RRT's lattice work is not)
        parts.append(f"{st['edge_expansions']} on the edge lattice")
    where = f" ({', '.join(parts)})" if parts else ""
    line = (f"  search: {st.get('expansions', 0)} expansions{where}, {st.get('nodes', 0)} nodes, "
            f"{st.get('collision_checks', 0)} collision checks; raw length {st.get('raw_length', 0):.3f} m")
    if st.get("taut_rounds"):
        line += (f"\n  taut: {st['taut_length_before']:.3f} -> {st['final_length']:.3f} m in {st['taut_rounds']} rounds, "
                 f"{st['bends_on_edges']} of {max(st['final_vertices'] - 2, 0)} bends on box edges, residual "
                 f"{st['taut_residual']:.1e}")
    return line


def _execution_lines(e: dict) -> list[str]:
    lines = [f"  execution ({e['mode']}): {e['duration_s']:.2f} s (rest-to-rest {e['rest_to_rest_duration_s']:.2f} s, "
             f"lower bound {e['lower_bound_s']:.2f} s), {e['samples']} samples, {e['collisions']} collisions, "
             f"min clearance {e['min_clearance']:.4f} m, max deviation {e['max_deviation']:.2e} m"]
    if e["mode"] == "blend":
        n = e["blended_corners"]
        lines.append(f"  blend: {n} corner{'' if n == 1 else 's'} passed without stopping in {e['corridor_boxes']} "
                     f"certified boxes, {e['fallback_corners']} fell back to a stop; corridor violation "
                     f"{e['max_corridor_violation']:.2g} m; timed in {seconds(e['timing_s'])}"
                     + (f" ({e['blend_note']})" if e.get("blend_note") else ""))
        if e.get("blend_corners_searched", n) < n:
            lines[-1] += f"; searched as the {_chords(e)}"
    return lines


def _chords(e: dict) -> str:
    m = e["blend_corners_searched"]
    return f"{m} corner{'' if m == 1 else 's'} of its chords (vertices within 0.1 m of a free chord are passed on it)"


def _flight_line(f: dict) -> str:
    asked = f" (asked {f['control_hz_asked']:g}: a whole number of physics steps)" if "control_hz_asked" in f else ""
    return (f"  flight ({f['vehicle']}, radius {f['radius_m']:g} m, {f['physics_hz']:g} Hz physics, "
            f"{f['control_hz']:.4g} Hz control{asked}): {f['duration_s']:.2f} s, tracking error max "
            f"{f['max_tracking_error_m'] * 1000:.2f} mm, RMS {f['rms_tracking_error_m'] * 1000:.2f} mm, max tilt "
            f"{f['max_tilt_deg']:.1f} deg, {f['saturated_fraction'] * 100:.1f} % saturated, {f['contacts']} "
            f"contacts, {f['exact_violations']} exact violations, {f.get('boundary_exits', 0)} steps outside "
            f"the boundary, {closest(f['min_distance_m'])}, tube {'ok' if f['tube_ok'] else 'EXCEEDED'}"
            + (f"; noisy sensing: estimation error max {f['max_estimation_error_m'] * 1000:.2f} mm, RMS "
               f"{f['rms_estimation_error_m'] * 1000:.2f} mm, attitude max {f['max_attitude_estimation_error_deg']:.2f} deg"
               if "max_estimation_error_m" in f else ""))


def rendered_line(report: dict, out_dir: str) -> str:
    """``rendered 40 frames (osmesa), rollout.gif, ... in OUT/`` from the pictures written."""
    written = list(report.get("animations", [])) + ["plot.png", "viewer.html"]
    a = report.get("animation")
    anims = ", ".join(n for n in drawn(written) if n in report.get("animations", []))
    pace = (f" ({a['seconds']:.1f} s of animation for {a['motion_s']:.1f} s of motion: {a['speedup']:.2g}x real "
            "time)") if a and anims else ""
    rest = [n for n in drawn(written) if n not in report.get("animations", [])]
    return (f"  rendered {len(report['frames'])} frames ({report['renderer']}), {anims}{pace}, {', '.join(rest)} "
            f"in {out_dir}/")


def run_summary(report: dict, status: int) -> str:
    """run_sim's printed summary."""
    lines = [f"{report['map']} / {report['planner']}: {report['status']}"
             + (f", length {report['length']:.3f} m" if report["status"] == "solved" else "")
             + f", planned in {seconds(report['plan_time_s'])}"]
    if report.get("message") and report.get("planner_file"):
        lines.append(f"  planner said: {report['message']}")
    lines.append(_search_line(report["stats"]))
    v = report["verification"]
    count = v.get("segment_count", v["segments"])
    if count:
        lines.append(f"  verification: {count} segments, {v['ray_hits']} ray hits, "
                     f"exact re-check {'ok' if v['exact_ok'] else 'FAILED'}")
    e = report.get("execution")
    if e:
        lines += _execution_lines(e)
    if (e or {}).get("flight"):
        lines.append(_flight_line(e["flight"]))
    if report["frames"]:
        lines.append(rendered_line(report, os.path.dirname(report["report_path"]) or "."))
    if "report_path" in report:
        lines.append(f"  report: {report['report_path']}")
    if report.get("planner_log"):
        lines.append(f"  planner output (stdout and stderr): {report['planner_log']}")
    lines.append("  verdict: " + run_verdict(report, status))
    return "\n".join(lines)


def run_verdict(report: dict, status: int) -> str:
    """The verdict line of a run: the report's, or what its status says."""
    if status == 0:
        return report.get("verdict") or "OK: path found, verified and executed without collision"
    verdict = report.get("verdict") or (f"{report['status'].upper()}: {report['message']}" if report.get("message")
                                        else "FAILED (see status, verification and execution above)")
    if report["verification"]["ray_hits"] and report.get("warnings"):
        verdict += (f"; {report['params']['clearance']:g} m clearance is below the ray validator's margin: "
                    "a path that close to a box is reported as a hit")
    return verdict


def shortened_line(report: dict) -> str:
    """``--shorten``'s line: how much shorter, how taut, where; or why not."""
    sh = report.get("shortened")
    if sh is None:
        first = report.get("first_collision")
        why = f" (first collision: segment {first})" if first is not None else ""
        return f"not shortened: the path is invalid{why}"
    return (f"shortened: {sh['length_before_m']:.3f} m; taut in its own corridor {sh['length_m']:.3f} m, "
            f"{100 * sh['shorter_by']:.1f} % shorter ({sh['vertices']} points, {sh['bends_on_edges']} bends on box "
            f"edges, residual {sh['residual']:.1e}): {sh['file']}")


def path_summary(report: dict) -> str:
    """validate.py's printed summary."""
    n = len(report["segments"])
    lines = [f"{report['map']} / {report['path_file']}: {n} segment{'s' if n != 1 else ''}, "
             f"{report['length']:.4f} m; clearance {report['params']['clearance']:g} m"]
    segments = report["segments"]   # a SegmentRecords
    bad = [segments[i] for i in np.flatnonzero(~segments.free_exact).tolist()]
    for s in bad[:5]:
        p = s["entry_point"]
        line = f" (map line {s['map_line']})" if s.get("map_line") else ""
        lines.append(f"  segment {s['index']}: enters block {s['block']}{line} at t = {s['entry_t']:.6g}, "
                     f"({p[0]:.6g}, {p[1]:.6g}, {p[2]:.6g}), {s['depth_m']:.3g} m deep; PyBullet: "
                     f"{'free (!)' if s['free_pybullet'] else 'blocked'}")
    if len(bad) > 5:
        lines.append(f"  ... {len(bad) - 5} more colliding segments (all in the report)")
    lines.append(f"  exact: {len(bad)} colliding; PyBullet rays: {report['ray_hits']} blocked")
    lines += [f"  warning: {w}" for w in report.get("warnings", [])[:3]]
    e = report.get("execution")
    if e:
        contact = f", first contact at {e['first_contact_s']:.2f} s" if e.get("first_contact_s") is not None else ""
        lines.append(f"  execution ({e['mode']}): {e['duration_s']:.2f} s, {e['samples']} samples, "
                     f"{e['collisions']} blocked steps{contact}, min clearance {e['min_clearance']:.4g} m")
        if e.get("blend_note"):
            lines.append(f"  blend: {e['blend_note']}")
        if e["mode"] == "blend" and e.get("blend_corners_searched", e["blended_corners"]) < e["blended_corners"]:
            lines.append(f"  blend: {e['blended_corners']} vertices passed without stopping, searched as the {_chords(e)}")
    if report["frames"]:
        lines.append(f"  rendered {len(report['frames'])} frames ({report['renderer']}), plot.png, viewer.html")
    if "shortened" in report:
        lines.append("  " + shortened_line(report))
    lines.append(f"  report: {report['report_path']}")
    verdict = report["verdict"]
    if report["valid"] and e and e["collisions"]:
        verdict = f"INVALID: the path is free, but its execution has {e['collisions']} blocked steps"
    lines.append("  " + verdict)
    return "\n".join(lines)
