"""The benchmark's figures, one function each; ``figures`` makes every one the rows allow."""
from __future__ import annotations

from pathlib import Path

import numpy as np

import maps
from planners import registry
from planners.geometry.polyline import path_length
from sim.bench.summary import as_number
from sim.views.plot import plot_map


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _map_order(rows: list[dict]) -> list[str]:
    order = {m: i for i, m in enumerate(maps.names())}
    return sorted({r["map"] for r in rows}, key=lambda m: (order.get(m, len(order)), m))


def _solved(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r["status"] == "solved"]


def weights_figure(rows: list[dict], path: Path) -> bool:
    """Length and plan time against the weight, per map, for the planners with a weight sweep."""
    weighted = [n for n in registry.bases() if "weight" in registry.entry(n).sweep]
    sweep = [r for r in _solved(rows) if r["planner"] in weighted]
    if not sweep:
        return False
    plt = _plt()
    fig, (ax_l, ax_t) = plt.subplots(1, 2, figsize=(11, 4.2))
    for m in _map_order(rows):
        rs = [r for r in sweep if r["map"] == m]
        for res in sorted({r["resolution"] for r in rs}, key=float):
            ws = sorted({as_number(r["weight"]) for r in rs if r["resolution"] == res})
            at = [[r for r in rs if as_number(r["weight"]) == w and r["resolution"] == res] for w in ws]
            lengths = [np.median([as_number(r["length"]) for r in group]) for group in at]
            times = [np.median([as_number(r["plan_time_s"]) for r in group]) for group in at]
            ax_l.plot(ws, np.array(lengths) / min(lengths), "o-", label=f"{m} r={res}")
            ax_t.plot(ws, times, "o-", label=f"{m} r={res}")
    ax_l.set(xlabel="weight w", ylabel="length / shortest over weights", title="Weighted A*: path length")
    ax_t.set(xlabel="weight w", ylabel="plan time [s]", yscale="log", title="Weighted A*: plan time")
    ax_t.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def planners_figure(rows: list[dict], path: Path) -> bool:
    """Median plan time and length / best per map, every planner side by side (each at its
    smallest weight where it has one)."""
    planners_ = [p for p in registry.names() if any(r["planner"] == p for r in rows)]
    planners_ += sorted({r["planner"] for r in rows if registry.is_spec(r["planner"])})  # users' FILE.py:NAME
    if not planners_:
        return False
    solved = _solved(rows)
    map_names = _map_order(rows)
    best = np.array([min([as_number(r["length"]) for r in solved if r["map"] == m] or [np.nan]) for m in map_names])
    plt = _plt()
    fig, (ax_t, ax_l) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    width = 0.8 / len(planners_)
    for i, pl in enumerate(planners_):
        weights = [as_number(x["weight"]) for x in solved if x["planner"] == pl]
        times, lengths = [], []
        for m in map_names:
            rs = [r for r in solved if r["map"] == m and r["planner"] == pl
                  and (r["weight"] == "" or as_number(r["weight"]) == min(weights))]
            times.append(np.median([as_number(r["plan_time_s"]) for r in rs]) if rs else np.nan)
            lengths.append(np.median([as_number(r["length"]) for r in rs]) if rs else np.nan)
        x = np.arange(len(map_names)) + i * width
        ax_t.bar(x, times, width, label=pl)
        ax_l.bar(x, np.array(lengths) / best, width, label=pl)
    ax_t.set(yscale="log", ylabel="median plan time [s]", title="Planners per map (A* at its smallest weight)")
    ax_l.set(ylabel="median length / best")
    ax_l.set_ylim(0.95, None)
    ax_l.set_xticks(np.arange(len(map_names)) + 0.4 - width / 2)
    ax_l.set_xticklabels(map_names)
    ax_t.legend(fontsize=8, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def path_figure(rows: list[dict], map_name: str, path: Path) -> bool:
    """A 3-D plot of one map with a path of each of our planners (smallest weight, first seed)."""
    paths = {}
    for pl in registry.bases():
        rs = [r for r in _solved(rows) if r["map"] == map_name and r["planner"] == pl and r.get("_path")]
        if rs:
            r = min(rs, key=lambda r: (as_number(r["weight"]) if r["weight"] != "" else 0, int(r["seed"])))
            paths[pl] = np.array(r["_path"])
    if not paths:
        return False
    start, goal = maps.scenario(map_name) if map_name in maps.names() else (None, None)
    title = f"{Path(map_name).stem}: " + ", ".join(
        f"{k} {path_length(v):.2f} m" for k, v in paths.items())
    plot_map(maps.load_map(map_name), paths, path, title=title, start=start, goal=goal)
    return True


def figures(rows: list[dict], out: Path) -> list[Path]:
    """Every figure the rows allow, into ``out``; returns their paths."""
    out = Path(out)
    made = []
    for name, draw in (("weights.png", weights_figure), ("planners.png", planners_figure)):
        if draw(rows, out / name):
            made.append(out / name)
    for m in _map_order(rows):
        p = out / f"paths_{Path(m).stem}.png"
        if path_figure(rows, m, p):
            made.append(p)
    return made
