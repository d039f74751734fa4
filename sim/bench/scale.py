"""Scale benchmark: how each link of the chain costs as the box count grows.

Two families: the maze with every block split k x k x k (the same free space at every k, so
A* must return the same length) and a random forest at constant density whose area grows with
the count (there plan time may grow with the area; the checker's throughput should not).
Each size runs in a process of its own (``measure``), so its peak RSS is its own.
"""
from __future__ import annotations

import json
import math
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import maps
from maps.generate import random_forest, split_map
from planners.collision import BoxChecker, segments_free
from planners.geometry.world import world_tree
from planners.problem import Problem
from planners.registry import make_planner
from planners.warmup import warm_up
from sim.bench.tables import cell, markdown_table
from sim.motion.rollout import execute
from sim.motion.trajectory import Limits, time_polyline
from sim.world import World

MAZE_SPLITS = (1, 2, 4, 8, 16, 32)
FOREST_SIZES = (100, 1000, 10_000, 100_000)
FOREST_RESOLUTION_M = 1.0   # A* lattice on the forests (their area reaches 1.4 km x 1.4 km)
BIRRT_SEEDS = 3
COLUMNS = ["family", "size", "boxes", "parse_s", "astar_plan_s", "astar_length", "birrt_plan_s", "birrt_length",
           "checks_per_s", "pybullet_build_s", "pybullet_check_s", "rollout_check_s", "peak_rss_mb", "verified"]


def _world(family: str, size: int):
    if family == "maze":
        m = split_map(maps.load_map("maze"), size)
        start, goal = maps.scenario("maze")
        return m, start, goal, 0.1
    m = random_forest(size, np.random.default_rng(size))
    side = m.boundary[3]
    return m, np.array([0.5, 0.5, 0.5]), np.array([side - 0.5, side - 0.5, 0.5]), FOREST_RESOLUTION_M


def _free_point(m, p, rng):
    """p, or the nearest of random nudges of it, that keeps 0.05 m from every box."""
    checker = BoxChecker(m, 0.05)
    q = np.array(p, dtype=float)
    while not checker.point_free(q):
        q = np.clip(p + rng.normal(0, 1.0, 3), m.boundary[:3] + 0.1, m.boundary[3:] - 0.1)
    return q


def _throughput(checker, m, rng, count: int = 100_000) -> float:
    """Checks per second of 1 m segments whose ends are free."""
    lo, hi = m.boundary[:3], m.boundary[3:]
    a = rng.uniform(lo, hi, (count * 2, 3))
    d = rng.normal(size=a.shape)
    b = np.clip(a + d / np.linalg.norm(d, axis=1)[:, None], lo, hi)
    free = checker.segments_free(a, a) & checker.segments_free(b, b)
    a, b = a[free][:count], b[free][:count]
    checker.segments_free(a[:100], b[:100])
    t = time.perf_counter()
    checker.segments_free(a, b)
    return len(a) / (time.perf_counter() - t)


def measure(family: str, size: int) -> dict:
    """One row: parse, plan (A*, Bi-RRT median), checker throughput, PyBullet, peak RSS."""
    warm_up()
    m, start, goal, resolution = _world(family, size)
    rng = np.random.default_rng(0)
    start, goal = _free_point(m, start, rng), _free_point(m, goal, rng)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "world.txt"
        path.write_text(maps.format_map(m))
        t = time.perf_counter()
        m = maps.load_map(str(path))
        parse_s = time.perf_counter() - t
    world_tree(m)
    row = {"family": family, "size": size, "boxes": len(m.blocks), "parse_s": parse_s}
    problem = Problem(m, start, goal, time_limit_s=120)
    astar = make_planner("astar", resolution_m=resolution).solve(problem)
    row.update(astar_plan_s=astar.plan_time_s, astar_length=astar.length if astar.ok else math.nan)
    runs = [make_planner("birrt").solve(Problem(m, start, goal, time_limit_s=120), rng=np.random.default_rng(s))
            for s in range(BIRRT_SEEDS)]
    row.update(birrt_plan_s=float(np.median([r.plan_time_s for r in runs])),
               birrt_length=float(np.median([r.length for r in runs if r.ok])) if any(r.ok for r in runs) else math.nan)
    row["checks_per_s"] = _throughput(problem.checker(), m, rng)
    best = astar if astar.ok else next((r for r in runs if r.ok), None)
    row["verified"] = False
    if best is not None:
        t = time.perf_counter()
        with World(m) as world:
            row["pybullet_build_s"] = time.perf_counter() - t
            t = time.perf_counter()
            exact_ok = bool(segments_free(m, best.path[:-1], best.path[1:]).all())
            ray_hits = int((~world.segments_free(best.path[:-1], best.path[1:])).sum())
            row["pybullet_check_s"] = time.perf_counter() - t
            trajectory = time_polyline(best.path, Limits())
            t = time.perf_counter()
            rollout = execute(world, trajectory, 0.01)
            row["rollout_check_s"] = time.perf_counter() - t
            row["verified"] = exact_ok and ray_hits == 0 and rollout.collisions == 0
    row["peak_rss_mb"] = own_peak_mb()
    return row


def own_peak_mb() -> float:
    """This process's own peak RSS (MB): its memory's high-water mark (VmHWM), which begins at
    its exec; ``getrusage``'s ru_maxrss also holds the size of the process it was forked from."""
    try:
        with open("/proc/self/status") as f:
            return float(next(line.split()[1] for line in f if line.startswith("VmHWM"))) / 1024.0
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def sizes() -> list[tuple[str, int]]:
    return [("maze", k) for k in MAZE_SPLITS] + [("forest", n) for n in FOREST_SIZES]


def run_all(jobs: list[tuple[str, int]], progress=None) -> list[dict]:
    """Each size in a fresh interpreter (its own peak RSS); rows in order."""
    rows = []
    for family, size in jobs:
        if progress is not None:
            progress(f"{family} {size} ...")
        # run from the project's root: a maps/ or sim/ folder in the caller's directory must not shadow ours
        r = subprocess.run([sys.executable, "-c", "import json, sys; from sim.bench.scale import measure; "
                            f"print(json.dumps(measure({family!r}, {size})))"], capture_output=True, text=True,
                           cwd=Path(__file__).resolve().parents[2])
        if r.returncode != 0:
            raise RuntimeError(f"{family} {size} failed: {r.stderr.strip().splitlines()[-1] if r.stderr else r.returncode}")
        rows.append(json.loads(r.stdout.strip().splitlines()[-1]))
    return rows


def slope(rows: list[dict], family: str, key: str) -> float:
    """Fitted exponent of ``key`` against the box count (log-log least squares)."""
    pts = [(r["boxes"], r[key]) for r in rows if r["family"] == family and r.get(key) and r[key] > 0]
    if len(pts) < 2:
        return math.nan
    x, y = np.log10([p[0] for p in pts]), np.log10([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


TIMES = [("parse_s", "parse"), ("astar_plan_s", "A* plan"), ("birrt_plan_s", "Bi-RRT plan (median)"),
         ("pybullet_build_s", "PyBullet build"), ("pybullet_check_s", "PyBullet path check"),
         ("rollout_check_s", "rollout check")]


def markdown(rows: list[dict]) -> str:
    header = ["family", "size", "boxes", "parse s", "A* plan s", "A* length m", "Bi-RRT plan s", "Bi-RRT length m",
              "checks/s", "PyBullet build s", "path check s", "rollout check s", "peak RSS MB", "verified"]
    keys = [("parse_s", ".3g"), ("astar_plan_s", ".3g"), ("astar_length", ".3f"), ("birrt_plan_s", ".3g"),
            ("birrt_length", ".3f"), ("checks_per_s", ".3g"), ("pybullet_build_s", ".3g"),
            ("pybullet_check_s", ".3g"), ("rollout_check_s", ".3g"), ("peak_rss_mb", ".0f")]
    body = [[r["family"], str(r["size"]), str(r["boxes"])] + [cell(r.get(k), spec) for k, spec in keys]
            + [str(r["verified"])] for r in rows]
    slopes = ["", "Fitted log-log slopes against the box count (0 = independent of it, 1 = linear):", ""]
    for family in ("maze", "forest"):
        parts = [f"{label} {slope(rows, family, key):.2f}" for key, label in TIMES + [("checks_per_s", "checks/s")]]
        slopes.append(f"- {family}: " + ", ".join(parts))
    return markdown_table(header, body) + "\n".join(slopes) + "\n"


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    for ax, family in zip(axes, ("maze", "forest")):
        rs = [r for r in rows if r["family"] == family]
        n = [r["boxes"] for r in rs]
        for key, label in TIMES:
            y = [r.get(key) for r in rs]
            if any(v for v in y):
                ax.loglog(n, y, "o-", label=f"{label} (slope {slope(rows, family, key):.2f})")
        ax2 = ax.twinx()
        ax2.semilogx(n, [r["checks_per_s"] for r in rs], "k--", label="checks/s (right)")
        ax2.set_ylabel("checker throughput [checks/s]")
        ax2.set_ylim(0, None)
        ax.set_xlabel("boxes")
        ax.set_ylabel("seconds")
        ax.set_title("maze split k x k x k (same free space)" if family == "maze"
                     else "random forest (constant density)")
        ax.legend(fontsize=7, loc="upper left")
        ax2.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def compare_splits(splits=(1, 16, 32), rounds: int = 5, seeds: int = 5, progress=None) -> list[dict]:
    """Plan times in one sitting on the maze and its splits (the same free space): every round
    plans each map with A* once and Bi-RRT with seeds 0..seeds-1, the maps interleaved so that
    the machine's load falls on all of them alike; each map's problem index is built first,
    outside the plan time, as run_sim does. One row per map: medians (s), lengths (m) and the
    ratios to the first map."""
    warm_up()
    start, goal = np.array([0.0, 0.0, 1.0]), np.array([12.0, 12.0, 5.0])
    base = maps.load_map("maze")
    problems = {}
    for k in splits:
        m = base if k == 1 else split_map(base, k)
        problems[k] = Problem(m, start, goal, time_limit_s=120)
        problems[k].build_index()
    times = {k: {"astar": [], "birrt": []} for k in splits}
    lengths = {k: {"astar": [], "birrt": []} for k in splits}
    for rnd in range(rounds):
        if progress:
            progress(f"round {rnd + 1} of {rounds}")
        for k in splits:
            r = make_planner("astar").solve(problems[k])
            times[k]["astar"].append(r.plan_time_s)
            lengths[k]["astar"].append(r.length)
            for s in range(seeds):
                r = make_planner("birrt").solve(problems[k], rng=np.random.default_rng(s))
                times[k]["birrt"].append(r.plan_time_s)
                lengths[k]["birrt"].append(r.length)
    rows = []
    for k in splits:
        row = {"split": k, "boxes": len(problems[k].map.blocks)}
        for name in ("astar", "birrt"):
            row[f"{name}_s"] = float(np.median(times[k][name]))
            row[f"{name}_length"] = float(np.median(lengths[k][name]))
            row[f"{name}_ratio"] = row[f"{name}_s"] / float(np.median(times[splits[0]][name]))
        rows.append(row)
    return rows


def compare_markdown(rows: list[dict]) -> str:
    lines = ["| maze split | boxes | A* plan s (median) | A* length m | x maze | Bi-RRT plan s (median) | "
             "Bi-RRT length m (median) | x maze |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['split']}x{r['split']}x{r['split']} | {r['boxes']:,} | {r['astar_s']:.4f} | "
                     f"{r['astar_length']:.3f} | {r['astar_ratio']:.2f} | {r['birrt_s']:.4f} | {r['birrt_length']:.3f} | "
                     f"{r['birrt_ratio']:.2f} |")
    return "\n".join(lines)


# -- end to end on worlds that cannot be merged --------------------------------------------------

DUST_SIZES = (10_000, 100_000, 1_000_000)
# run_sim's progress lines, in order: each stage runs from its line to the next one's
STAGES = (("reading map", "read"), ("indexing", "index"), ("planning with", "plan"),
          ("building the PyBullet world", "world"), ("verifying", "verify"), ("timing the path", "execute"),
          ("rendering", "render"))
RENDERED_SIZES = (10_000, 1_000_000)   # dust also run with the pictures (frames, GIF, MP4, plot, viewer)
_STAMP = re.compile(r"^\[\s*([0-9.]+)s\] (.*)$")


def dust(count: int, rng: np.random.Generator) -> tuple[maps.Map, np.ndarray, np.ndarray]:
    """``count`` 1 mm cubes at millimetre coordinates in a 10 x 10 x 3 m room (no two merge:
    a voxel map of a noisy point cloud without its surfaces), start and goal in opposite corners
    (the few cubes within 5 cm of them left out)."""
    start, goal = np.array([0.5, 0.5, 1.5]), np.array([9.5, 9.5, 1.5])
    lo = np.round(rng.uniform([0, 0, 0], [9.999, 9.999, 2.999], (count, 3)), 3)
    clear = (np.linalg.norm(lo - start, axis=1) > 0.05) & (np.linalg.norm(lo - goal, axis=1) > 0.05)
    m = maps.Map([0, 0, 0, 10, 10, 3], np.hstack([lo, np.round(lo + 0.001, 3)])[clear], name=f"dust{count}")
    return m, start, goal


def point_cloud(rng: np.random.Generator, voxel_m: float = 0.03, noise_m: float = 0.01,
                points: int = 2_000_000) -> tuple[maps.Map, np.ndarray, np.ndarray]:
    """A 10 x 10 x 3 m room scanned as a noisy point cloud (walls, floor, ten pillars; Gaussian
    noise ``noise_m``) and voxelised at ``voxel_m``: one box per occupied voxel, as a mapping
    pipeline writes them (neighbours share faces, so the checker merges runs of them)."""
    u = rng.random((points, 2))
    side = rng.integers(0, 6, points)   # 0-3 walls, 4 floor, 5 pillars
    p = np.zeros((points, 3))
    p[:, 2] = u[:, 1] * 3.0
    p[side == 0, 0], p[side == 0, 1] = 0.05, u[side == 0, 0] * 10
    p[side == 1, 0], p[side == 1, 1] = 9.95, u[side == 1, 0] * 10
    p[side == 2, 1], p[side == 2, 0] = 0.05, u[side == 2, 0] * 10
    p[side == 3, 1], p[side == 3, 0] = 9.95, u[side == 3, 0] * 10
    p[side == 4, :2], p[side == 4, 2] = u[side == 4] * 10, 0.05
    centres = rng.uniform(2, 8, (10, 2))
    k = np.flatnonzero(side == 5)
    ang = rng.random(len(k)) * 2 * np.pi
    p[k, :2] = centres[rng.integers(0, 10, len(k))] + 0.15 * np.column_stack([np.cos(ang), np.sin(ang)])
    p += rng.normal(0, noise_m, p.shape)
    cells = np.unique(np.floor(np.clip(p, 0, [9.999, 9.999, 2.999]) / voxel_m).astype(np.int64), axis=0)
    lo = np.round(cells * voxel_m, 6)
    m = maps.Map([0, 0, 0, 10, 10, 3], np.hstack([lo, np.round(lo + voxel_m, 6)]), name="point_cloud")
    return m, np.array([1.0, 1.0, 1.5]), np.array([9.0, 9.0, 1.5])


# The child's own peak: wait4's ru_maxrss would count the parent's pages too (the child is forked
# from this process, whose size at that moment the kernel keeps as the child's maximum), so the
# script runs under a wrapper that reads its own high-water mark (``own_peak_mb``) at exit.
_PEAK_MARK = "@@peak-rss-mb "
_WRAPPER = ("import atexit, runpy, sys\n"
            "def _peak():\n"
            "    from sim.bench.scale import own_peak_mb\n"
            f"    sys.stderr.write('\\n{_PEAK_MARK}%r\\n' % own_peak_mb())\n"
            "atexit.register(_peak)\n"
            "sys.argv = sys.argv[1:]\n"
            "runpy.run_path(sys.argv[0], run_name='__main__')\n")


def _child(script: Path, args: list, cwd: Path) -> tuple[float, float, int, str]:
    """Run the Python ``script`` with ``args`` in a process of its own: (wall s, its own peak
    RSS MB, exit, stderr without the peak's line)."""
    with tempfile.TemporaryFile("w+") as err:
        t = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", _WRAPPER, str(script), *map(str, args)],
                              stdout=subprocess.DEVNULL, stderr=err, cwd=cwd)
        wall = time.perf_counter() - t
        err.seek(0)
        text = err.read()
    peaks = [line[len(_PEAK_MARK):] for line in text.splitlines() if line.startswith(_PEAK_MARK)]
    rss = float(peaks[-1]) if peaks else float("nan")
    return wall, rss, proc.returncode, "\n".join(line for line in text.splitlines() if not line.startswith(_PEAK_MARK))


def end_to_end(world: maps.Map, start, goal, planner: str, render: bool = False) -> dict:
    """``run_sim --no-render`` (or with every picture, ``render``) on ``world`` in a process of
    its own: its stages' seconds (from its progress lines, 0.1 s resolution), the whole run's,
    its own peak RSS (MB, ``_child``), plan time, exit."""
    root = Path(__file__).resolve().parents[2]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{world.name}.txt"
        path.write_text(maps.format_map(world))
        args = ["--map", path, "--planner", planner, "--start", *start, "--goal", *goal, "--out", Path(tmp) / "o"]
        wall, rss, code, err = _child(root / "scripts" / "run_sim.py", args + ([] if render else ["--no-render"]), root)
        stamps = [(float(mt[1]), mt[2]) for line in err.splitlines() if (mt := _STAMP.match(line))]
        report_file = Path(tmp) / "o" / "report.json"
        report = json.loads(report_file.read_text()) if report_file.exists() else {}
    row = {"world": world.name + (" (pictures)" if render else ""), "boxes": len(world.blocks), "planner": planner,
           "total_s": wall, "peak_rss_mb": rss, "exit": code, "plan_time_s": report.get("plan_time_s")}
    starts = {}
    for seconds, text in stamps:
        for prefix, key in STAGES:
            if text.startswith(prefix) and key not in starts:
                starts[key] = seconds
    # before the first line: start-up, and reading and indexing when they were too quick to be said
    marks = [("setup", 0.0)] + sorted(starts.items(), key=lambda kv: kv[1]) + [("end", wall)]
    for (key, s0), (_next, s1) in zip(marks[:-1], marks[1:]):
        row[f"{key}_s"] = s1 - s0
    return row


LONG_PATH_POINTS = 100_000


def zigzag_path(points: int = LONG_PATH_POINTS) -> np.ndarray:
    """``points`` points across the room map from (1, 5, 1.5) to (1.5, 5.5, 1.5), each 1 mm above
    or on the diagonal in turn: 100 m of 1 mm steps, none of which lines up with the next (no
    collinear run to drop), every segment free."""
    t = np.linspace(0.0, 1.0, points)
    p = np.column_stack([1.0 + 0.5 * t, 5.0 + 0.5 * t, np.full(points, 1.5)])
    p[1:-1:2, 2] += 1e-3
    return p


def validate_rows(progress=None, points: int = LONG_PATH_POINTS, repeats: int = 1) -> list[dict]:
    """``validate.py --no-render`` (execution included) on the room map with ``zigzag_path`` as
    a CSV, a JSON and a .npy file, each in a process of its own (``repeats`` times, medians):
    wall s, peak RSS MB, exit."""
    root = Path(__file__).resolve().parents[2]
    pts = zigzag_path(points)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        files = {"csv": Path(tmp) / "path.csv", "json": Path(tmp) / "path.json", "npy": Path(tmp) / "path.npy"}
        np.savetxt(files["csv"], pts, delimiter=",", fmt="%.17g")
        files["json"].write_text(json.dumps(pts.tolist()))
        np.save(files["npy"], pts)
        for kind, f in files.items():
            if progress is not None:
                progress(f"validating a {len(pts):,}-point {kind} path on the room ...")
            args = ["--map", "room", "--path", f, "--start", *pts[0].tolist(), "--goal", *pts[-1].tolist(),
                    "--no-render", "--out", Path(tmp) / f"o_{kind}"]
            runs = []
            for _ in range(repeats):
                wall, rss, code, _err = _child(root / "scripts" / "validate.py", args, root)
                runs.append({"file": f"{len(pts):,} points, .{kind} ({f.stat().st_size / 2**20:.1f} MB)",
                             "total_s": wall, "peak_rss_mb": rss, "exit": code})
            rows.append(median_row(runs))
    return rows


def validate_markdown(rows: list[dict]) -> str:
    return markdown_table(["path file (room, 1 mm zigzag)", "total s", "peak RSS MB", "exit"],
                          [[r["file"], cell(r["total_s"], ".2f"), cell(r["peak_rss_mb"], ".0f"), str(r["exit"])]
                           for r in rows])


def median_row(runs: list[dict]) -> dict:
    """One row from repeated runs of one configuration: each number the median of its runs (a
    stage a run did not say counts as missing there), the rest from the first; ``runs`` and
    ``exit`` (the worst) added."""
    row = dict(runs[0])
    for key, value in runs[0].items():
        if isinstance(value, float) or key.endswith("_s"):
            values = [r[key] for r in runs if isinstance(r.get(key), (int, float))]
            row[key] = float(np.median(values)) if values else value
    row["exit"] = max(r["exit"] for r in runs)
    row["runs"] = len(runs)
    return row


def end_to_end_rows(planners=("astar", "birrt"), progress=None, repeats: int = 1) -> list[dict]:
    """The non-mergeable series: dust of each DUST_SIZES (those of RENDERED_SIZES also with the
    pictures, A* only), and the voxelised point cloud; each configuration run ``repeats``
    times in a row, its medians (``median_row``)."""
    worlds = [(*dust(n, np.random.default_rng(n)), n in RENDERED_SIZES) for n in DUST_SIZES]
    worlds.append((*point_cloud(np.random.default_rng(7)), False))
    rows = []
    for world, start, goal, pictures in worlds:
        configs = [(planner, False) for planner in planners] + ([("astar", True)] if pictures else [])
        for planner, render in configs:
            if progress is not None:
                what = "rendering every picture" if render else f"{len(world.blocks):,} boxes"
                progress(f"{world.name} with {planner} ({what}), {repeats} run{'s' if repeats > 1 else ''} ...")
            rows.append(median_row([end_to_end(world, start, goal, planner, render=render) for _ in range(repeats)]))
    return rows


def end_to_end_markdown(rows: list[dict]) -> str:
    keys = ["setup"] + [key for _prefix, key in STAGES]
    header = ["world", "boxes", "planner"] + [f"{k} s" for k in keys] + ["total s", "peak RSS MB", "plan time s", "exit"]
    body = [[r["world"], f"{r['boxes']:,}", r["planner"]] + [cell(r.get(f"{k}_s"), ".2f") for k in keys]
            + [cell(r["total_s"], ".1f"), cell(r["peak_rss_mb"], ".0f"), cell(r["plan_time_s"], ".3g"), str(r["exit"])]
            for r in rows]
    return markdown_table(header, body)
