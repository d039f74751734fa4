#!/usr/bin/env python3
"""Plan, verify, execute and render one problem headless. Exit 0 ok, 1 failed, 2 bad input."""
from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import time

os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")


sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sim.cli import Parser, add_flight_options, byte_count as _bytes, number as _number  # noqa: E402


def parse_args(argv=None):
    # the defaults live in the dataclasses; the help texts quote them
    from planners import registry
    from planners.astar import AStarParams
    from planners.problem import DEFAULT_CLEARANCE_M, DEFAULT_TIME_LIMIT_S
    from sim.run import DEFAULT_PERIOD_S, EXECUTION_MODES, VIDEO_CHOICES, RunOptions
    from sim.motion.trajectory import Limits
    from sim.motion.vehicle import CRAZYFLIE

    p = Parser(prog="run_sim", description=__doc__)
    p.add_argument("--map", required=True, help="bundled map name or path to a map file")
    p.add_argument("--start", nargs=3, type=_number, metavar=("X", "Y", "Z"),
                   help="start point, m (default: the bundled map's; a map file needs it)")
    p.add_argument("--goal", nargs=3, type=_number, metavar=("X", "Y", "Z"),
                   help="goal point, m (default: the bundled map's; a map file needs it)")
    p.add_argument("--planner", default="astar",
                   help="one of " + ", ".join(registry.names()) + " (default astar), or your own planner as "
                        "FILE.py:NAME or package.module:NAME (the course's interface; run in a child process)")
    p.add_argument("--weight", type=_number, help=f"A* heuristic weight w >= 1 (default {AStarParams.weight:g})")
    p.add_argument("--resolution", type=_number,
                   help=f"A* lattice spacing in m (default {AStarParams.resolution_m:g})")
    p.add_argument("--seed", type=int, help="random seed of the randomised planners (Bi-RRT; default 0)")
    p.add_argument("--time-limit", type=_number, default=DEFAULT_TIME_LIMIT_S,
                   help=f"planning budget in s (default {DEFAULT_TIME_LIMIT_S:g})")
    p.add_argument("--clearance", type=_number, default=None,
                   help=f"distance kept from boxes in m (default {DEFAULT_CLEARANCE_M:g}; with --robot quadrotor "
                        f"the vehicle's radius plus {CRAZYFLIE.tracking_margin_m:g} m, "
                        f"{CRAZYFLIE.radius_m + CRAZYFLIE.tracking_margin_m:g} m for the Crazyflie)")
    p.add_argument("--v-max", type=_number, default=Limits.v_max, help=f"speed limit, m/s (default {Limits.v_max:g})")
    p.add_argument("--a-max", type=_number, default=Limits.a_max,
                   help=f"acceleration limit, m/s^2 (default {Limits.a_max:g})")
    p.add_argument("--j-max", type=_number, default=Limits.j_max, help=f"jerk limit, m/s^3 (default {Limits.j_max:g})")
    p.add_argument("--control-period", type=_number, default=DEFAULT_PERIOD_S,
                   help=f"rollout sampling period in s (default {DEFAULT_PERIOD_S:g})")
    p.add_argument("--execution", choices=EXECUTION_MODES, default=RunOptions.execution,
                   help="blend: pass corners without stopping where a certified blend is faster; "
                        f"stop: rest-to-rest at every vertex (default {RunOptions.execution})")
    p.add_argument("--video", choices=VIDEO_CHOICES, default=RunOptions.video,
                   help=f"rollout animations: rollout.gif, rollout.mp4 (H.264) or both (default {RunOptions.video})")
    p.add_argument("--goal-tolerance", type=_number, default=RunOptions.goal_tolerance_m,
                   help="how far the path may end from the goal, m (default %(default)g; the course's rule is 0.3162)")
    p.add_argument("--memory-limit", type=_bytes, default=None,
                   help="memory limit of a FILE.py:NAME planner's child process, bytes (K, M, G suffixes; "
                        "default 4G)")
    add_flight_options(p)
    p.add_argument("--out", help="output directory (default runs/<map>-<planner>/)")
    p.add_argument("--report", help="report JSON path (default OUT/report.json)")
    p.add_argument("--no-render", action="store_true", help="skip frames, animation and plot")
    p.add_argument("-v", "--verbose", action="store_true", help="log what the library does (INFO level) on stderr")
    return p.parse_args(argv)


def _interrupt(signum, frame):
    """SIGTERM ends the run like Ctrl-C."""
    raise KeyboardInterrupt


def _hard_exit(code: int, message: str, stderr_fd: int) -> None:
    """Leave now, whatever the worker is doing: staged outputs removed, the previous set intact.

    ``stderr_fd`` is a copy of the original stderr: the worker may have pointed fd 2 at
    /dev/null for a moment (PyBullet's start-up chatter is silenced that way)."""
    from sim.outputs import Staging

    Staging.discard_all()
    with contextlib.suppress(OSError):
        os.write(stderr_fd, message.encode())
    os._exit(code)


def main(argv=None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    signal.signal(signal.SIGTERM, _interrupt)
    t0 = time.perf_counter()

    def progress(msg: str) -> None:
        sys.stderr.write(f"[{time.perf_counter() - t0:6.1f}s] {msg}\n")
        sys.stderr.flush()

    outcome: dict = {}

    def work() -> None:
        # the pipeline runs here so that the main thread stays free to obey a signal at once
        # (the compiled kernels release the GIL; a long one would otherwise delay Ctrl-C)
        try:
            outcome["result"] = _run(args, progress)
        except BaseException as exc:  # handed to the main thread
            outcome["error"] = exc

    worker = threading.Thread(target=work, name="run_sim", daemon=True)
    stderr_fd = os.dup(2)
    try:
        worker.start()
        while worker.is_alive():
            worker.join(0.1)
    except KeyboardInterrupt:
        _hard_exit(130, "run_sim: interrupted; no partial output was written\n", stderr_fd)
    error = outcome.get("error")
    if error is not None:
        raise error
    code, text = outcome["result"]
    if text:
        print(text)
    return code


def _run(args, progress) -> tuple[int, str]:
    from sim.run import BadInput, RunOptions, run

    opts = RunOptions(map=args.map, start=args.start, goal=args.goal, planner=args.planner,
                      weight=args.weight, resolution_m=args.resolution, seed=args.seed,
                      time_limit_s=args.time_limit, clearance=args.clearance, out=args.out,
                      report=args.report, render=not args.no_render,
                      v_max=args.v_max, a_max=args.a_max, j_max=args.j_max, period_s=args.control_period,
                      execution=args.execution, video=args.video, goal_tolerance_m=args.goal_tolerance,
                      memory_limit_bytes=args.memory_limit, robot=args.robot, vehicle=args.vehicle,
                      wind=tuple(args.wind), gust=args.gust, physics_hz=args.physics_rate,
                      control_hz=args.control_rate)
    try:
        report, status = run(opts, progress)
    except BadInput as exc:
        sys.stderr.write(f"run_sim: error: {exc}\n")
        return 2, ""
    except OSError as exc:   # e.g. a full disk while writing: the earlier outputs are as they were
        sys.stderr.write(f"run_sim: error: {output_error(exc)}\n")
        return 1, ""
    return status, summary(report, status)


def output_error(exc: OSError) -> str:
    """One line for an output that could not be written."""
    where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
    return (f"cannot write the outputs: {exc.strerror or exc}{where}; nothing of this run was kept and the "
            "earlier outputs are as they were")


def seconds(t: float) -> str:
    """A duration with a unit that fits: 1.23 s, 12.3 ms, 45 us."""
    if t >= 1.0 or t == 0.0:
        return f"{t:.3f} s" if t < 100 else f"{t:.1f} s"
    if t >= 1e-3:
        return f"{t * 1e3:.3g} ms"
    return f"{t * 1e6:.3g} us"


def summary(report: dict, status: int) -> str:
    from sim.run import closest

    lines = [f"{report['map']} / {report['planner']}: {report['status']}"
             + (f", length {report['length']:.3f} m" if report["status"] == "solved" else "")
             + f", planned in {seconds(report['plan_time_s'])}"]
    st = report["stats"]
    if report.get("message") and report.get("planner_file"):
        lines.append(f"  planner said: {report['message']}")
    levels = st.get("level_spacings_m") or []
    where = (" (" + ", ".join(f"{n} on the {s:g} m lattice" for s, n in zip(levels, st.get("level_expansions", [])))
             + ")") if levels else ""
    lines.append(f"  search: {st.get('expansions', 0)} expansions{where}, {st.get('nodes', 0)} nodes, "
                 f"{st.get('collision_checks', 0)} collision checks; raw length {st.get('raw_length', 0):.3f} m")
    v = report["verification"]
    count = v.get("segment_count", v["segments"])
    if count:
        lines.append(f"  verification: {count} segments, {v['ray_hits']} ray hits, "
                     f"exact re-check {'ok' if v['exact_ok'] else 'FAILED'}")
    e = report.get("execution")
    if e:
        lines.append(f"  execution ({e['mode']}): {e['duration_s']:.2f} s (rest-to-rest {e['rest_to_rest_duration_s']:.2f} s, "
                     f"lower bound {e['lower_bound_s']:.2f} s), {e['samples']} samples, {e['collisions']} collisions, "
                     f"min clearance {e['min_clearance']:.4f} m, max deviation {e['max_deviation']:.2e} m")
        if e["mode"] == "blend":
            n = e["blended_corners"]
            lines.append(f"  blend: {n} corner{'' if n == 1 else 's'} passed without stopping in {e['corridor_boxes']} "
                         f"certified boxes, {e['fallback_corners']} fell back to a stop; corridor violation "
                         f"{e['max_corridor_violation']:.2g} m; timed in {seconds(e['timing_s'])}"
                         + (f" ({e['blend_note']})" if e.get("blend_note") else ""))
    f = (e or {}).get("flight")
    if f:
        asked = f" (asked {f['control_hz_asked']:g}: a whole number of physics steps)" if "control_hz_asked" in f else ""
        lines.append(f"  flight ({f['vehicle']}, radius {f['radius_m']:g} m, {f['physics_hz']:g} Hz physics, "
                     f"{f['control_hz']:.4g} Hz control{asked}): {f['duration_s']:.2f} s, tracking error max "
                     f"{f['max_tracking_error_m'] * 1000:.2f} mm, RMS {f['rms_tracking_error_m'] * 1000:.2f} mm, max tilt "
                     f"{f['max_tilt_deg']:.1f} deg, {f['saturated_fraction'] * 100:.1f} % saturated, {f['contacts']} "
                     f"contacts, {f['exact_violations']} exact violations, {f.get('boundary_exits', 0)} steps outside "
                     f"the boundary, {closest(f['min_distance_m'])}, tube {'ok' if f['tube_ok'] else 'EXCEEDED'}")
    if report["frames"]:
        out = os.path.dirname(report["report_path"]) or "."
        anims = ", ".join(report.get("animations", []))
        a = report.get("animation")
        pace = (f" ({a['seconds']:.1f} s of animation for {a['motion_s']:.1f} s of motion: {a['speedup']:.2g}x real "
                "time)") if a and anims else ""
        lines.append(f"  rendered {len(report['frames'])} frames ({report['renderer']}), {anims}{pace}, plot.png, "
                     f"viewer.html in {out}/")
    if "report_path" in report:
        lines.append(f"  report: {report['report_path']}")
    if report.get("planner_log"):
        lines.append(f"  planner output (stdout and stderr): {report['planner_log']}")
    verdict = ((report.get("verdict") or "OK: path found, verified and executed without collision") if status == 0
               else report.get("verdict") or (f"{report['status'].upper()}: {report['message']}" if report.get("message")
                                              else "FAILED (see status, verification and execution above)"))
    if status != 0 and v["ray_hits"] and report.get("warnings"):
        verdict += f"; {report['params']['clearance']:g} m clearance is below the ray validator's margin: " \
                   "a path that close to a box is reported as a hit"
    lines.append("  verdict: " + verdict)
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
