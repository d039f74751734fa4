"""Benchmark jobs: one run of one planner on one map with one seed (and weight, resolution),
and the sweep that runs them on an executor.

Every planner, ours and the peers, runs through ``sim.run.run`` (the code path of
``run_sim.py``, without execution and rendering), with the same problem, the same
inflated-box checker and the same verification.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

from planners import registry
from planners.problem import DEFAULT_CLEARANCE_M, DEFAULT_TIME_LIMIT_S
from planners.warmup import warm_up
from sim.bench.sink import COLUMNS, CsvSink
from sim.options import RunOptions
from sim.run import run

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Job:
    map: str
    planner: str
    weight: float | None
    resolution_m: float | None
    seed: int
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    clearance: float = DEFAULT_CLEARANCE_M
    bitstar_time_s: float = 2.0


def make_jobs(maps_: list[str], planners_: list[str], weights: list[float], resolutions: list[float],
              runs: int, peers: list[str], time_limit: float, clearance: float, bitstar_time: float,
              raw: bool = False) -> list[Job]:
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

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    warm_up()


def run_job(job: Job) -> dict:
    """One benchmark row (a dict keyed by COLUMNS). Runs in a worker process."""
    warm_up()
    row = {k: "" for k in COLUMNS}
    row.update(map=job.map, planner=job.planner, seed=job.seed,
               weight="" if job.weight is None else job.weight,
               resolution="" if job.resolution_m is None else job.resolution_m)
    e = registry.entry(job.planner)
    extra = {"time_budget_s": job.bitstar_time_s} if "time_budget_s" in e.overrides else {}
    opts = RunOptions(map=job.map, planner=job.planner,
                      planner_options={"weight": job.weight, "resolution": job.resolution_m},
                      seed=job.seed if e.seeded else None, time_limit_s=job.time_limit_s, clearance=job.clearance,
                      render=False, execute=False, write_report=False, extra=extra)
    report, status = run(opts)
    st = report["stats"]
    row.update(status=report["status"], length=report["length"] if report["status"] == "solved" else "",
               plan_time_s=report["plan_time_s"], expansions=st.get("expansions", 0), nodes=st.get("nodes", 0),
               collision_checks=st.get("collision_checks", 0), verified=status == 0,
               search_time_s=st.get("search_time_s", ""), raw_length=st.get("raw_length", ""))
    row["_path"] = report["path"]  # for the figures; not a CSV column
    return row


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
