"""Benchmarks: sweeps of maps x planners x weights x resolutions x seeds with the peers side by
side (``jobs``, ``sink``, ``summary``, ``figures``), and the scale sweep (``scale``).

``scripts/benchmark.py`` and ``scripts/bench_scale.py`` are thin layers over these modules.
"""
from sim.bench.figures import figures
from sim.bench.jobs import Job, fresh_process_executor, make_jobs, run_job, sweep, worker_init
from sim.bench.sink import COLUMNS, CsvSink, read_rows
from sim.bench.summary import machine_description, results_page, summarize, summary_markdown

__all__ = ["COLUMNS", "CsvSink", "Job", "figures", "fresh_process_executor", "machine_description", "make_jobs",
           "read_rows", "results_page", "run_job", "summarize", "summary_markdown", "sweep", "worker_init"]
