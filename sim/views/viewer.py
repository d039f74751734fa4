"""A self-contained interactive 3-D viewer of a run: ``viewer.html``.

Why plotly: its Python wheel ships plotly.js (WebGL 3-D meshes, orbit/zoom cameras), which is
inlined into the page, so the file opens from ``file://`` with no network and nothing fetched
from a CDN. The boxes are one merged mesh (the map's visible surface, ``sim.views.mesh.surface``:
shared faces dropped, coplanar faces merged), so a large map is one WebGL draw, not one
object per box; a map too large for a page draws the boxes nearest the path and grey cells
for the rest (``sim.views.lod``). The robot is moved by our own time slider and play button, which restyle one
marker trace; a readout shows the time and speed of the rollout sample.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from sim.views import palette
from sim.views.lod import Detail, level_of_detail
from sim.views.mesh import surface
from sim.views.palette import hex_colour

MAX_SLIDER_SAMPLES = 2000   # rollout samples the slider steps through (evenly picked)
MAX_CURVE_POINTS = 20000    # executed-curve points drawn
MAX_QUADS = 60_000          # box faces drawn as a mesh (about 10 MB of page), and about as many of cells
AXIS_PAD = 0.01             # the axes reach this fraction of the largest span beyond the boundary


def _box_traces(world_map, planned: np.ndarray, detail: Detail | None = None) -> list[dict]:
    """The boxes as ``detail`` draws them (``sim.views.lod``, made for MAX_QUADS quads round the
    planned path when not given): one mesh, and for a map too large for a page, the boxes
    nearest the path as a mesh and the others as translucent grey cells."""
    detail = detail if detail is not None else level_of_detail(world_map, planned, MAX_QUADS)
    mesh = _mesh_trace(world_map, detail.surface)
    if detail.cells is None:
        return [mesh]
    mesh["name"] = f"the {detail.shown:,} boxes nearest the path"
    cells = _mesh_trace(world_map, detail.cells)
    cells.update(name=f"{detail.hidden:,} other boxes ({detail.cell_m:.3g} m cells)", opacity=0.3)
    return [mesh, cells]


def _mesh_trace(world_map, surf=None) -> dict:
    surf = surface(world_map) if surf is None else surf
    if not len(surf):
        return {"type": "mesh3d", "x": [], "y": [], "z": [], "i": [], "j": [], "k": [], "name": "boxes"}
    verts = surf.quads.reshape(-1, 3)
    base = np.arange(len(surf)) * 4
    tri = np.concatenate([np.stack([base, base + 1, base + 2], 1), np.stack([base, base + 2, base + 3], 1)])
    colors = np.concatenate([surf.colors, surf.colors]).astype(int)
    paint = ({"color": "rgb({},{},{})".format(*colors[0])} if len(np.unique(colors, axis=0)) == 1
             else {"facecolor": [f"rgb({r},{g},{b})" for r, g, b in colors]})
    return {"type": "mesh3d", "x": _round(verts[:, 0]), "y": _round(verts[:, 1]), "z": _round(verts[:, 2]),
            "i": tri[:, 0].tolist(), "j": tri[:, 1].tolist(), "k": tri[:, 2].tolist(), **paint, "flatshading": True,
            "lighting": {"ambient": 0.6, "diffuse": 0.6, "specular": 0.05}, "name": "boxes",
            "hoverinfo": "skip", "showlegend": True}


def _round(a: np.ndarray) -> list:
    return [round(float(v), 6) for v in a]


def _line(points: np.ndarray, name: str, color: str, width: float, dash: str = "solid") -> dict:
    return {"type": "scatter3d", "mode": "lines", "name": name, "x": _round(points[:, 0]),
            "y": _round(points[:, 1]), "z": _round(points[:, 2]),
            "line": {"color": color, "width": width, "dash": dash}, "hoverinfo": "skip"}


def _marker(p: np.ndarray, name: str, color: str, size: float, symbol: str = "circle") -> dict:
    return {"type": "scatter3d", "mode": "markers", "name": name, "x": [float(p[0])], "y": [float(p[1])],
            "z": [float(p[2])], "marker": {"color": color, "size": size, "symbol": symbol}}


def write_viewer(path: Path, world_map, planned: np.ndarray, times: np.ndarray, positions: np.ndarray,
                 start: np.ndarray, goal: np.ndarray, title: str, bad_segments=None, marks=None,
                 shapes=None, reference=None, detail: Detail | None = None) -> None:
    """Write the viewer for a map, its planned path (K, 3) and the executed rollout (T,) / (T, 3).

    ``bad_segments`` (S, 2, 3) are drawn red (colliding segments), ``marks`` (P, 3) as red
    crosses; ``shapes(i)``, if given, gives sample i's polylines (a flown vehicle's arms and
    rotors), moved with the robot; ``reference`` (R, 3): the trajectory the flight tracked; ``detail``."""
    from plotly.offline import get_plotlyjs

    times = np.asarray(times, dtype=float)
    positions = np.asarray(positions, dtype=float)
    step = max(1, math.ceil(len(times) / MAX_SLIDER_SAMPLES))
    pick = np.unique(np.concatenate([np.arange(0, len(times), step), [len(times) - 1]]))
    speed = np.zeros(len(times))
    if len(times) > 1:
        speed[1:] = np.linalg.norm(np.diff(positions, axis=0), axis=1) / np.maximum(np.diff(times), 1e-12)
        speed[0] = 0.0
    curve = positions[:: max(1, math.ceil(len(positions) / MAX_CURVE_POINTS))]
    b = np.asarray(world_map.boundary, dtype=float)
    traces = [*_box_traces(world_map, planned, detail),
              _line(np.asarray(planned, float), "planned path", hex_colour(palette.PATH), 5, "dash"),
              _line(curve, "executed", hex_colour(palette.EXECUTED), 4),
              _marker(start, "start", hex_colour(palette.START), 6, "diamond"),
              _marker(goal, "goal", hex_colour(palette.GOAL), 6, "diamond")]
    if bad_segments is not None and len(bad_segments):
        segs = np.asarray(bad_segments, dtype=float).reshape(-1, 2, 3)
        # one trace, segments separated by gaps (null points)
        pts = np.concatenate([segs, np.full((len(segs), 1, 3), np.nan)], axis=1).reshape(-1, 3)
        trace = _line(np.nan_to_num(pts), "colliding segments", hex_colour(palette.BAD), 9)
        for axis, key in enumerate("xyz"):
            trace[key] = [None if np.isnan(v) else round(float(v), 6) for v in pts[:, axis]]
        traces.append(trace)
    if marks is not None and len(marks):
        m = np.asarray(marks, dtype=float).reshape(-1, 3)
        traces.append({"type": "scatter3d", "mode": "markers", "name": "enters a box", "x": _round(m[:, 0]),
                       "y": _round(m[:, 1]), "z": _round(m[:, 2]),
                       "marker": {"color": hex_colour(palette.ENTRY), "size": 6, "symbol": "x"}})
    if reference is not None:
        ref = np.asarray(reference, dtype=float)
        traces.append(_line(ref[:: max(1, math.ceil(len(ref) / MAX_CURVE_POINTS))], "reference",
                            hex_colour(palette.REFERENCE), 2, "dot"))
    vehicle = None
    if shapes is not None:
        outlines = [_gapped(shapes(int(i))) for i in pick]
        vehicle = {k: [_round_gaps(o[:, a]) for o in outlines] for a, k in enumerate("xyz")}
        traces.append({**_line(np.zeros((0, 3)), "vehicle", hex_colour(palette.VEHICLE), 5), "connectgaps": False,
                       **{k: vehicle[k][0] for k in "xyz"}})
    traces.append(_marker(positions[0], "robot", hex_colour(palette.ROBOT), 10 if shapes is None else 4))
    layout = {"title": {"text": title}, "margin": {"l": 0, "r": 0, "t": 40, "b": 0},
              "legend": {"x": 0, "y": 1},
              "scene": {"aspectmode": "manual", "camera": {"eye": {"x": 0.35, "y": -0.85, "z": 1.75}}, **_axes(b)}}
    data = {"t": _round(times[pick]), "x": _round(positions[pick, 0]), "y": _round(positions[pick, 1]),
            "z": _round(positions[pick, 2]), "v": _round(speed[pick])}
    if vehicle is not None:
        data["vehicle"] = vehicle
    html = _PAGE.format(title=_escape(title), plotly=get_plotlyjs(), traces=_script_json(traces),
                        layout=_script_json(layout), samples=_script_json(data), last=len(pick) - 1,
                        robot=len(traces) - 1)
    Path(path).write_text(html, encoding="utf-8")


def _axes(b: np.ndarray) -> dict:
    """The scene's axes for boundary ``b``: ranges a little wider than the boundary (a box face
    on it would fight the axis planes and grid for the same pixels: speckled edges), ticks
    fewer on a short axis so that its labels do not pile on each other."""
    span = np.maximum(b[3:] - b[:3], 1e-9)
    ratio = span / span.max()
    pad = AXIS_PAD * span.max()
    out = {"aspectratio": dict(zip("xyz", ratio.round(4).tolist()))}
    for k, name in enumerate("xyz"):
        axis = {"range": [b[k] - pad, b[k + 3] + pad], "title": f"{name} (m)",
                "nticks": int(np.clip(round(8 * ratio[k]), 2, 8))}
        if ratio[k] < 0.5:   # a short axis: its lowest label would sit on the corner the others' start at
            axis["tickvals"] = [float(f"{v:.3g}") for v in np.linspace(b[k], b[k + 3], 3)[1:]]
        out[f"{name}axis"] = axis
    return out


def _gapped(polylines) -> np.ndarray:
    """Polylines joined into one (N, 3) array with a NaN row between them (a gap in the line)."""
    out = []
    for line in polylines:
        out += [np.asarray(line, dtype=float), np.full((1, 3), np.nan)]
    return np.vstack(out) if out else np.zeros((0, 3))


def _round_gaps(a: np.ndarray) -> list:
    return [None if not np.isfinite(v) else round(float(v), 6) for v in a]


def _script_json(value) -> str:
    """JSON safe inside an inline <script>: ``<``, ``>`` and ``&`` as \\u escapes (a map named
    ``</script>.txt`` or ``<!--x.txt`` cannot end or comment out the script), standard JSON only."""
    text = json.dumps(value, allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
 body {{ margin: 0; font-family: sans-serif; }}
 #scene {{ width: 100vw; height: calc(100vh - 48px); }}
 #controls {{ height: 48px; display: flex; align-items: center; gap: 12px; padding: 0 12px; }}
 #time {{ flex: 1; }}
 #readout {{ font-variant-numeric: tabular-nums; min-width: 16em; }}
</style>
<script>{plotly}</script>
</head><body>
<div id="scene"></div>
<div id="controls">
 <button id="play" type="button">play</button>
 <input id="time" type="range" min="0" max="{last}" step="1" value="0" aria-label="rollout time">
 <span id="readout"></span>
</div>
<script>
(function () {{
  var traces = {traces}, layout = {layout}, s = {samples}, robot = {robot};
  var gd = document.getElementById("scene"), slider = document.getElementById("time");
  var readout = document.getElementById("readout"), button = document.getElementById("play");
  var timer = null;
  function show(i) {{
    Plotly.restyle(gd, {{x: [[s.x[i]]], y: [[s.y[i]]], z: [[s.z[i]]]}}, [robot]);
    if (s.vehicle) Plotly.restyle(gd, {{x: [s.vehicle.x[i]], y: [s.vehicle.y[i]], z: [s.vehicle.z[i]]}}, [robot - 1]);
    readout.textContent = "t = " + s.t[i].toFixed(2) + " s of " + s.t[s.t.length - 1].toFixed(2) +
                          " s, speed " + s.v[i].toFixed(2) + " m/s";
  }}
  function stop() {{ if (timer) {{ clearInterval(timer); timer = null; }} button.textContent = "play"; }}
  function play() {{
    if (timer) {{ stop(); return; }}
    if (+slider.value >= +slider.max) slider.value = 0;
    button.textContent = "pause";
    var t0 = performance.now() - 1000 * s.t[+slider.value];
    timer = setInterval(function () {{
      var now = (performance.now() - t0) / 1000, i = +slider.value;
      while (i < s.t.length - 1 && s.t[i + 1] <= now) i++;
      slider.value = i; show(i);
      if (i >= s.t.length - 1) stop();
    }}, 40);
  }}
  Plotly.newPlot(gd, traces, layout, {{responsive: true, displaylogo: false}}).then(function () {{ show(0); }});
  slider.addEventListener("input", function () {{ show(+slider.value); }});
  button.addEventListener("click", play);
}})();
</script>
</body></html>
"""
