"""The benchmark's summary: medians, spreads and ratios per configuration, as Markdown."""
from __future__ import annotations

import math
import os
import platform
import shutil
import time
from pathlib import Path

import numpy as np

import maps as maps_pkg
from planners import registry
from sim.bench.tables import cell, markdown_table
from sim.outputs import write_atomic


def as_number(v) -> float:
    """A CSV cell as a float (NaN when it is empty or not a number)."""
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
            best[r["map"]] = min(best.get(r["map"], math.inf), as_number(r["length"]))
    med_time = {k: float(np.median([as_number(r["plan_time_s"]) for r in v])) for k, v in by_key.items()}
    order = {m: i for i, m in enumerate(maps_pkg.names())}
    out = []
    for key in sorted(by_key, key=lambda k: (order.get(k[0], len(order)), k[0], k[1] not in registry.ours(),
                                             k[1], k[2], k[3])):
        group = by_key[key]
        solved = [r for r in group if r["status"] == "solved"]
        times = np.array([as_number(r["plan_time_s"]) for r in group])
        lengths = np.array([as_number(r["length"]) for r in solved]) if solved else np.array([math.nan])
        row = {"map": key[0], "planner": key[1], "weight": key[2], "resolution": key[3], "runs": len(group),
               "success": len(solved) / len(group),
               "time_med": float(np.median(times)), "time_iqr": float(np.subtract(*np.percentile(times, [75, 25]))),
               "length_med": float(np.median(lengths)),
               "length_iqr": float(np.subtract(*np.percentile(lengths, [75, 25]))) if solved else math.nan,
               "vs_best": float(np.median(lengths)) / best[key[0]] if key[0] in best and solved else math.nan,
               # the tail a user with one seed meets: unsolved runs count as infinitely long
               "p90_vs_best": _tail(group, best.get(key[0]), 90),
               "worst_vs_best": _tail(group, best.get(key[0]), 100),
               "verified": sum(str(r["verified"]) == "True" for r in group)}
        for peer in ("ompl_rrtconnect", "skimage_mcp"):  # the reference peers of the time ratios
            res = key[3] if peer == "skimage_mcp" else ""
            pk = (key[0], peer, "", res)
            ours = key[1] in registry.ours() or registry.is_spec(key[1])
            row[f"time_vs_{peer}"] = (row["time_med"] / med_time[pk]) if pk in med_time and ours else math.nan
        out.append(row)
    return out


def _tail(group: list[dict], best: float | None, q: float) -> float:
    if not best:
        return math.nan
    ratios = [as_number(r["length"]) / best if r["status"] == "solved" else math.inf for r in group]
    # "higher": a run's own value (never an interpolation, which inf would turn into nan)
    return float(np.percentile(ratios, q, method="higher")) if ratios else math.nan


def summary_markdown(summary: list[dict]) -> str:
    header = ["map", "planner", "w", "r", "runs", "success", "plan time s (median ± IQR)", "length m (median ± IQR)",
              "length / best", "p90", "worst", "verified", "time / OMPL RRTConnect", "time / skimage MCP"]
    body = [[s["map"], s["planner"], s["weight"] or "–", s["resolution"] or "–", str(s["runs"]), f"{s['success']:.0%}",
             f"{cell(s['time_med'], '.4f')} ± {cell(s['time_iqr'], '.4f')}",
             f"{cell(s['length_med'], '.3f')} ± {cell(s['length_iqr'], '.3f')}", cell(s["vs_best"], ".4f"),
             cell(s["p90_vs_best"], ".3f"), cell(s["worst_vs_best"], ".3f"),
             f"{s['verified']}/{s['runs']}", cell(s["time_vs_ompl_rrtconnect"], ".2f"),
             cell(s["time_vs_skimage_mcp"], ".2f")] for s in summary]
    notes = ("\nlength / best: median length over the shortest verified length any planner found on that map; "
             "p90 and worst: the 90th percentile and the largest of that ratio over the runs (seeds), an unsolved "
             "run counting as infinite: what one seed can give. "
             "time / peer: our median plan time (search and smoothing) over the peer's median in the same sweep "
             "(below 1 is faster). astar_raw and birrt_raw are ours with smoothing (and the Bi-RRT re-route) off, the like-for-like rows for peers without post-processing. ompl_rrtconnect is OMPL's RRT-Connect alone, _simplify adds its path "
             "simplifier, ompl_bitstar runs a fixed time budget; skimage_mcp times MCP_Geometric's search on "
             "our lattice's voxel grid (it checks cells, not edges, so its paths can clip corners: see verified).\n")
    return markdown_table(header, body) + notes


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


HAND_WRITTEN = "<!-- hand-written notes below: kept when the page is regenerated -->"


def results_page(path: Path, command: str, table: str, figs: list[Path], n_rows: int, seconds: float) -> None:
    """A Markdown results page (e.g. docs/RESULTS.md): the command, the table, the figures
    copied into a ``figures/`` folder beside it. Anything after the ``HAND_WRITTEN`` marker
    line of an existing page (notes on how the defaults were chosen) is kept."""
    fig_dir = Path(path).parent / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    links = []
    for f in figs:
        shutil.copy(f, fig_dir / f.name)
        links.append(f"![{f.stem}](figures/{f.name})")
    text = (f"# Results\n\nGenerated by `{command}` on {machine_description()}: {n_rows} runs in {seconds:.0f} s.\n"
            f"Every number below comes from that one sweep.\n\n{table}\n" + "\n\n".join(links) + "\n")
    old = Path(path).read_text(encoding="utf-8") if Path(path).is_file() else ""
    if HAND_WRITTEN in old:
        text += "\n" + old[old.index(HAND_WRITTEN):]
    write_atomic(path, text)
