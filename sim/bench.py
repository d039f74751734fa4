"""Benchmark sweeps: maps x planners x weights x resolutions x seeds, peers side by side.

Every run of our planners goes through ``sim.run.run`` (the code path of ``run_sim.py``,
without execution and rendering); peers get the same problem, the same inflated-box checker
and the same verification.
"""
from __future__ import annotations

import csv
import io
import logging
import math
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.tables import cell, markdown_table

log = logging.getLogger(__name__)

COLUMNS = ["map", "planner", "weight", "resolution", "seed", "status", "length", "plan_time_s",
           "expansions", "nodes", "collision_checks", "verified", "search_time_s", "raw_length"]


@dataclass(frozen=True)
class Job:
    map: str
    planner: str
    weight: float | None
    resolution: float | None
    seed: int
    time_limit: float = 60.0
    clearance: float = 0.01
    bitstar_time: float = 2.0


def make_jobs(maps_: list[str], planners_: list[str], weights: list[float], resolutions: list[float],
              runs: int, peers: list[str], time_limit: float, clearance: float, bitstar_time: float,
              raw: bool = False) -> list[Job]:
    from planners import registry

    jobs = []
    if raw:  # our planners with their post-processing off, like for like with the peers
        planners_ = list(planners_) + registry.variants(planners_)
    for m in maps_:
        for seed in range(runs):
            for planner in planners_:
                if registry.entry(planner).sweep:
                    for w in weights:
                        for r in resolutions:
                            jobs.append(Job(m, planner, w, r, seed, time_limit, clearance))
                else:
                    jobs.append(Job(m, planner, None, None, seed, time_limit, clearance))
            for peer in peers:
                for name in registry.peers(peer):
                    res = min(resolutions) if "resolution" in registry.entry(name).options else None
                    jobs.append(Job(m, name, None, res, seed, time_limit, clearance, bitstar_time))
    return jobs


def worker_init() -> None:
    """Pool workers leave Ctrl-C to the parent (which cancels the sweep) and warm up the kernels."""
    import signal

    from planners.warmup import warm_up

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    warm_up()


def run_job(job: Job) -> dict:
    """One benchmark row (a dict keyed by COLUMNS). Runs in a worker process."""
    from planners.warmup import warm_up
    from sim.run import RunOptions, run

    warm_up()
    row = {k: "" for k in COLUMNS}
    row.update(map=job.map, planner=job.planner, seed=job.seed,
               weight="" if job.weight is None else job.weight,
               resolution="" if job.resolution is None else job.resolution)
    from planners import registry

    e = registry.entry(job.planner)
    extra = {"time_budget_s": job.bitstar_time} if "time_budget_s" in e.overrides else {}
    opts = RunOptions(map=job.map, planner=job.planner, weight=job.weight, resolution=job.resolution,
                      seed=job.seed if e.seeded else None, time_limit=job.time_limit, clearance=job.clearance,
                      render=False, execute=False, write_report=False, extra=extra)
    report, status = run(opts)
    st = report["stats"]
    row.update(status=report["status"], length=report["length"] if report["status"] == "solved" else "",
               plan_time_s=report["plan_time_s"], expansions=st.get("expansions", 0), nodes=st.get("nodes", 0),
               collision_checks=st.get("collision_checks", 0), verified=status == 0,
               search_time_s=st.get("search_time_s", ""), raw_length=st.get("raw_length", ""))
    row["_path"] = report["path"]  # for the figures; not a CSV column
    return row


class CsvSink:
    """results.csv written row by row, each row one write, so an interrupted sweep keeps whole rows."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "w", newline="")
        self._write_line(COLUMNS)

    def _write_line(self, values) -> None:
        buf = io.StringIO()
        csv.writer(buf).writerow(values)
        self._fh.write(buf.getvalue())
        self._fh.flush()

    def add(self, row: dict) -> None:
        self._write_line([_fmt(row[c]) for c in COLUMNS])

    def close(self) -> None:
        self._fh.close()


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def read_rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def fresh_process_executor():
    """One process per job, for planners with process-global state (OMPL's RNG)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                               initializer=worker_init, max_tasks_per_child=1)


def sweep(jobs: list[Job], sink: CsvSink, executor, progress=None, fresh=None) -> list[dict]:
    """Run ``jobs`` on a concurrent.futures-style ``executor``; the jobs of planners that need a
    fresh process each (``Entry.fresh_process``) run afterwards on ``fresh`` (made when needed),
    so the two groups never share the machine. Rows go to ``sink`` as they finish."""
    from planners import registry

    later = [j for j in jobs if registry.entry(j.planner).fresh_process]
    rows = _run_on(executor, [j for j in jobs if j not in later], sink, progress)
    if later:
        own = fresh is None
        fresh = fresh if fresh is not None else fresh_process_executor()
        try:
            rows += _run_on(fresh, later, sink, progress)
        finally:
            if own:
                fresh.shutdown(wait=False, cancel_futures=True)
    return rows


def _run_on(executor, jobs: list[Job], sink: CsvSink, progress) -> list[dict]:
    from concurrent.futures import as_completed

    futures = {executor.submit(run_job, job): job for job in jobs}
    rows = []
    try:
        for fut in as_completed(futures):
            job = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # a crashed run is a row too, not a lost sweep
                log.error("run %s failed: %s", job, exc)
                row = {k: "" for k in COLUMNS}
                row.update(map=job.map, planner=job.planner, seed=job.seed, status=f"error: {exc}"[:80],
                           verified=False)
            sink.add(row)
            rows.append(row)
            if progress is not None:
                progress(row)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
    return rows


# ----------------------------------------------------------------------------------------
# summary


def _num(v):
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x


def _config_key(row: dict) -> tuple:
    return (row["map"], row["planner"], str(row["weight"]), str(row["resolution"]))


def summarize(rows: list[dict]) -> list[dict]:
    """Per map and configuration: success, medians and spreads, ratios to best and to peers."""
    by_key: dict[tuple, list[dict]] = {}
    for r in rows:
        by_key.setdefault(_config_key(r), []).append(r)
    best = {}
    for r in rows:
        if r["status"] == "solved" and str(r["verified"]) == "True":
            best[r["map"]] = min(best.get(r["map"], math.inf), _num(r["length"]))
    med_time = {k: float(np.median([_num(r["plan_time_s"]) for r in v])) for k, v in by_key.items()}
    import maps as maps_pkg

    from planners import registry

    order = {m: i for i, m in enumerate(maps_pkg.names())}
    out = []
    for key in sorted(by_key, key=lambda k: (order.get(k[0], len(order)), k[0], k[1] not in registry.ours(),
                                             k[1], k[2], k[3])):
        group = by_key[key]
        solved = [r for r in group if r["status"] == "solved"]
        times = np.array([_num(r["plan_time_s"]) for r in group])
        lengths = np.array([_num(r["length"]) for r in solved]) if solved else np.array([math.nan])
        row = {"map": key[0], "planner": key[1], "weight": key[2], "resolution": key[3], "runs": len(group),
               "success": len(solved) / len(group),
               "time_med": float(np.median(times)), "time_iqr": float(np.subtract(*np.percentile(times, [75, 25]))),
               "length_med": float(np.median(lengths)),
               "length_iqr": float(np.subtract(*np.percentile(lengths, [75, 25]))) if solved else math.nan,
               "vs_best": float(np.median(lengths)) / best[key[0]] if key[0] in best and solved else math.nan,
               "verified": sum(str(r["verified"]) == "True" for r in group)}
        for peer in ("ompl_rrtconnect", "skimage_mcp"):  # the reference peers of the time ratios
            res = key[3] if peer == "skimage_mcp" else ""
            pk = (key[0], peer, "", res)
            ours = key[1] in registry.ours()
            row[f"time_vs_{peer}"] = (row["time_med"] / med_time[pk]) if pk in med_time and ours else math.nan
        out.append(row)
    return out


def summary_markdown(summary: list[dict]) -> str:
    header = ["map", "planner", "w", "r", "runs", "success", "plan time s (median ± IQR)", "length m (median ± IQR)",
              "length / best", "verified", "time / OMPL RRTConnect", "time / skimage MCP"]
    body = [[s["map"], s["planner"], s["weight"] or "–", s["resolution"] or "–", str(s["runs"]), f"{s['success']:.0%}",
             f"{cell(s['time_med'], '.4f')} ± {cell(s['time_iqr'], '.4f')}",
             f"{cell(s['length_med'], '.3f')} ± {cell(s['length_iqr'], '.3f')}", cell(s["vs_best"], ".4f"),
             f"{s['verified']}/{s['runs']}", cell(s["time_vs_ompl_rrtconnect"], ".2f"),
             cell(s["time_vs_skimage_mcp"], ".2f")] for s in summary]
    notes = ("\nlength / best: median length over the shortest verified length any planner found on that map. "
             "time / peer: our median plan time (search and smoothing) over the peer's median in the same sweep "
             "(below 1 is faster). astar_raw and birrt_raw are ours with smoothing (and the Bi-RRT re-route) off, the like-for-like rows for peers without post-processing. ompl_rrtconnect is OMPL's RRT-Connect alone, _simplify adds its path "
             "simplifier, ompl_bitstar runs a fixed time budget; skimage_mcp times MCP_Geometric's search on "
             "our lattice's voxel grid (it checks cells, not edges, so its paths can clip corners: see verified).\n")
    return markdown_table(header, body) + notes


# ----------------------------------------------------------------------------------------
# figures


def figures(rows: list[dict], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import maps as maps_pkg
    from sim.plot import plot_map

    from planners import registry

    out = Path(out)
    made = []
    solved = [r for r in rows if r["status"] == "solved"]
    ours = [n for n in registry.ours() if not registry.entry(n).overrides]
    weighted = [n for n in ours if "weight" in registry.entry(n).sweep]
    order = {m: i for i, m in enumerate(maps_pkg.names())}
    map_names = sorted({r["map"] for r in rows}, key=lambda m: (order.get(m, len(order)), m))
    # 1. length and plan time against weight, per map (A*)
    astar = [r for r in solved if r["planner"] in weighted]
    if astar:
        fig, (ax_l, ax_t) = plt.subplots(1, 2, figsize=(11, 4.2))
        for m in map_names:
            rs = [r for r in astar if r["map"] == m]
            for res in sorted({r["resolution"] for r in rs}, key=float):
                ws = sorted({_num(r["weight"]) for r in rs if r["resolution"] == res})
                if not ws:
                    continue
                L = [np.median([_num(r["length"]) for r in rs if _num(r["weight"]) == w and r["resolution"] == res]) for w in ws]
                T = [np.median([_num(r["plan_time_s"]) for r in rs if _num(r["weight"]) == w and r["resolution"] == res]) for w in ws]
                label = f"{m} r={res}"
                ax_l.plot(ws, np.array(L) / min(L), "o-", label=label)
                ax_t.plot(ws, T, "o-", label=label)
        ax_l.set_xlabel("weight w")
        ax_l.set_ylabel("length / shortest over weights")
        ax_t.set_xlabel("weight w")
        ax_t.set_ylabel("plan time [s]")
        ax_t.set_yscale("log")
        ax_l.set_title("Weighted A*: path length")
        ax_t.set_title("Weighted A*: plan time")
        ax_t.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        p = out / "weights.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        made.append(p)
    # 2. planners side by side per map
    planners_ = [p for p in registry.names() if any(r["planner"] == p for r in rows)]
    if planners_:
        fig, (ax_t, ax_l) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
        width = 0.8 / len(planners_)
        for i, pl in enumerate(planners_):
            T, L = [], []
            for m in map_names:
                rs = [r for r in solved if r["map"] == m and r["planner"] == pl
                      and (r["weight"] == "" or _num(r["weight"]) == min(_num(x["weight"]) for x in solved
                                                                         if x["planner"] == pl))]
                T.append(np.median([_num(r["plan_time_s"]) for r in rs]) if rs else np.nan)
                L.append(np.median([_num(r["length"]) for r in rs]) if rs else np.nan)
            x = np.arange(len(map_names)) + i * width
            ax_t.bar(x, T, width, label=pl)
            best = [min([_num(r["length"]) for r in solved if r["map"] == m] or [np.nan]) for m in map_names]
            ax_l.bar(x, np.array(L) / np.array(best), width, label=pl)
        ax_t.set_yscale("log")
        ax_t.set_ylabel("median plan time [s]")
        ax_l.set_ylabel("median length / best")
        ax_l.set_ylim(0.95, None)
        ax_l.set_xticks(np.arange(len(map_names)) + 0.4 - width / 2)
        ax_l.set_xticklabels(map_names)
        ax_t.legend(fontsize=8, ncol=3)
        ax_t.set_title("Planners per map (A* at its smallest weight)")
        fig.tight_layout()
        p = out / "planners.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        made.append(p)
    # 3. one 3-D plot per map with a path of each of our planners
    for m in map_names:
        paths = {}
        for pl in ours:
            rs = [r for r in solved if r["map"] == m and r["planner"] == pl]
            rs = [r for r in rs if r.get("_path")]
            if rs:
                r = min(rs, key=lambda r: (_num(r["weight"]) if r["weight"] != "" else 0, int(r["seed"])))
                paths[pl] = np.array(r["_path"])
        if paths:
            world_map = maps_pkg.load_map(m)
            start, goal = (maps_pkg.scenario(m) if m in maps_pkg.names() else (None, None))
            p = out / f"paths_{Path(m).stem}.png"
            plot_map(world_map, paths, p, title=f"{Path(m).stem}: " + ", ".join(
                f"{k} {float(np.linalg.norm(np.diff(v, axis=0), axis=1).sum()):.2f} m" for k, v in paths.items()),
                start=start, goal=goal)
            made.append(p)
    return made


def machine_description() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (f"{platform.system()} {platform.release()}, {cpu}, {os.cpu_count()} cores, "
            f"Python {platform.python_version()}, {time.strftime('%Y-%m-%d %H:%M %Z')}")

