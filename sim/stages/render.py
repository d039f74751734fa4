"""The render stage: frames, animations, a 3-D plot and the interactive viewer of a run, as a
frozen ``Rendered``. What is shown is a ``Scene``: the path, the motion (the rollout, a preview
along an unexecuted path, or the flown states with the vehicle drawn at its attitude), and a
path's colliding segments in red."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from planners.geometry.polyline import path_length, points_along
from sim.outputs import Staging
from sim.views.lod import Detail, level_of_detail
from sim.views.plot import plot_map
from sim.views.render import FRAME_QUADS, make_renderer
from sim.views.viewer import write_viewer

N_FRAMES = 40
VIDEO_FPS = 10
PREVIEW_SAMPLES = 400   # robot positions along an unexecuted path, for frames and viewer
VEHICLE_DRAWN_FRACTION = 0.06   # a flown vehicle is drawn at least this fraction of the map's diagonal across
BIG_SURFACE_BOXES = 10_000
REFERENCE_POINTS = 2000         # of a flight's reference, drawn in the frames


@dataclass(frozen=True)
class Scene:
    """What the pictures show (metres, seconds): the map, start and goal; ``path`` (drawn) and
    its real ``length``; the motion ``times`` (T,) / ``positions`` (T, 3) and whether it was
    ``executed`` (else a preview); colliding ``bad_segments`` (S, 2, 3) and their entry
    ``marks`` (S, 3); for a flight, the ``reference`` it tracked, its ``error`` panel data, the
    vehicle's ``shapes(i)`` at sample i, drawn ``vehicle_scale`` times its size."""

    map: object
    start: np.ndarray
    goal: np.ndarray
    path: np.ndarray
    length: float
    times: np.ndarray
    positions: np.ndarray
    executed: bool
    bad_segments: np.ndarray | None = None
    marks: np.ndarray | None = None
    reference: np.ndarray | None = None
    error: tuple | None = None
    shapes: Callable | None = None
    vehicle: str = ""
    vehicle_scale: float = 1.0


@dataclass(frozen=True)
class Rendered:
    """What was drawn: the renderer used, the frames, the animations, the viewer."""

    renderer: str
    frames: tuple
    animations: tuple
    animation: dict = field(default_factory=dict)

    def report(self) -> dict:
        return {"renderer": self.renderer, "frames": list(self.frames), "animations": list(self.animations),
                "viewer": "viewer.html", "animation": self.animation}


def drawable(points, boundary) -> np.ndarray:
    """``points`` (..., 3) clipped to the boundary grown by its diagonal (at least 1 m): a vertex
    at 1e300 m is drawn at the edge of the picture, not off every scale."""
    pts = np.asarray(points, dtype=float)
    lo, hi = np.asarray(boundary[:3], float), np.asarray(boundary[3:], float)
    reach = max(1.0, float(np.linalg.norm(hi - lo)))
    return np.clip(pts, lo - reach, hi + reach)


def preview(path: np.ndarray, v_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and positions along ``path`` at constant speed ``v_max``: a picture of an
    unexecuted path, not a motion."""
    q, pos = points_along(path, PREVIEW_SAMPLES)
    return q / max(v_max, 1e-9), pos


def make_scene(world_map, start, goal, path, v_max: float, rollout=None, bad=None, flight=None) -> Scene:
    """The scene of a run: the rollout (or a preview along the path at ``v_max`` when it was not
    executed), ``bad`` (colliding segments, entry points) drawn red, a flight's states instead
    of the rollout's."""
    times, positions = (rollout.times, rollout.positions) if rollout is not None else preview(path, v_max)
    b = world_map.boundary
    bad_segments, marks = (drawable(bad[0], b), drawable(bad[1], b)) if bad is not None else (None, None)
    scene = Scene(world_map, start, goal, drawable(path, b), path_length(path), times, drawable(positions, b),
                  rollout is not None, bad_segments, marks)
    return scene if flight is None else _flown(scene, flight)


def _flown(scene: Scene, flight) -> Scene:
    """The scene of a flight: its states (as many as the rollout's samples), the reference
    beside them, the vehicle drawn at its attitude, the tracking error panel."""
    step = max(1, int(round(len(flight.times) / max(len(scene.times), 1))))
    rows = np.arange(0, len(flight.times), step)
    positions, rotations, vehicle = flight.positions[rows], flight.rotations(rows), flight.vehicle
    b = scene.map.boundary
    span = float(np.linalg.norm(np.asarray(b[3:]) - b[:3]))
    scale = max(1.0, VEHICLE_DRAWN_FRACTION * span / (2 * vehicle.radius_m))
    f = flight.report
    bound = None if f.get("clearance_m") is None else f["clearance_m"] - f["radius_m"]
    return Scene(scene.map, scene.start, scene.goal, scene.path, scene.length, flight.times[rows], positions, True,
                 scene.bad_segments, scene.marks, reference=scene.positions,
                 error=(flight.times, flight.tracking_error, bound),
                 shapes=lambda i: vehicle.outline(rotations[i], positions[i], scale), vehicle=vehicle.name,
                 vehicle_scale=scale)


def render(world, scene: Scene, staging: Staging, files: tuple, progress) -> Rendered:
    """Draw ``scene`` into ``staging``: frames always, and of the other pictures those in
    ``files`` (the run's artifacts)."""
    if len(scene.map.blocks) > BIG_SURFACE_BOXES:
        progress(f"rendering: choosing what to draw of {len(scene.map.blocks)} boxes ...")
    detail = level_of_detail(scene.map, scene.path, FRAME_QUADS)
    if detail.cells is not None:
        progress(f"rendering: {detail.summary}")
    renderer, names, images, speedup = draw_frames(world, scene, staging, progress, detail)
    animations = tuple(name for name in ("rollout.gif", "rollout.mp4") if name in files)
    if "rollout.gif" in animations:
        write_gif(staging.path("rollout.gif"), images, VIDEO_FPS)
    if "rollout.mp4" in animations:
        progress("encoding rollout.mp4 (H.264) ...")
        write_mp4(staging.path("rollout.mp4"), [np.asarray(im.convert("RGB")) for im in images], VIDEO_FPS)
    progress("plotting the map, path and executed trajectory ...")
    draw_plot(scene, staging.path("plot.png"))
    progress("writing the interactive viewer ...")
    draw_viewer(scene, staging.path("viewer.html"), detail)
    return Rendered(renderer, tuple(names), animations,
                    {"frames": len(names), "fps": VIDEO_FPS, "seconds": len(names) / VIDEO_FPS,
                     "motion_s": float(scene.times[-1]), "speedup": speedup})


def write_gif(path: Path, images: list, fps: int, palette_frames: int = 6) -> None:
    """An endless GIF of ``images`` (RGB) at ``fps``, all frames on one palette made from a few of
    them: no colour flicker between frames, and a twelfth of the time of a palette per frame."""
    sample = images[:: max(1, len(images) // palette_frames)][:palette_frames]
    w, h = sample[0].size
    montage = Image.new("RGB", (w, h * len(sample)))
    for k, im in enumerate(sample):
        montage.paste(im.convert("RGB"), (0, k * h))
    palette = montage.quantize(255, method=Image.Quantize.MEDIANCUT)
    frames = [im.convert("RGB").quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:], duration=1000 // fps, loop=0)


def draw_frames(world, scene: Scene, staging: Staging, progress, detail: Detail | None = None):
    """N_FRAMES frames of the motion, captioned, into ``frames/``: (the renderer's name, the
    frames' names, the images, the animation's speed-up over real time)."""
    frames_dir = staging.subdir("frames")
    reference = None if scene.reference is None else scene.reference[:: max(1, len(scene.reference) // REFERENCE_POINTS)]
    renderer = make_renderer(world, scene.path, scene.bad_segments, scene.marks, reference, detail)
    picks = np.unique(np.linspace(0, len(scene.positions) - 1, N_FRAMES).round().astype(int))
    speedup = float(scene.times[-1]) / (len(picks) / VIDEO_FPS)
    how = f"  (animation {speedup:.2g}x real time)" if scene.executed else "  (preview, not a motion)"
    names, images = [], []
    try:
        for k, i in enumerate(picks):
            img = Image.fromarray(renderer.frame(scene.positions[i], scene.positions[: i + 1],
                                                 scene.shapes(i) if scene.shapes is not None else None))
            caption(img, f"t = {scene.times[i]:.2f} s of {scene.times[-1]:.2f} s{how}")
            img.save(frames_dir / f"{k:04d}.png")
            names.append(f"frames/{k:04d}.png")
            images.append(img)
            if k % 10 == 0:
                progress(f"rendering frame {k + 1}/{len(picks)} ({renderer.name})")
    finally:
        renderer.close()
    return renderer.name, names, images, speedup


def _verdict(scene: Scene) -> str:
    bad = len(scene.bad_segments) if scene.bad_segments is not None else 0
    return f", {bad} colliding segment{'' if bad == 1 else 's'}" if bad else ""


def draw_plot(scene: Scene, path: Path) -> None:
    """The 3-D plot: the path, the executed (or flown, with its reference) motion, an error panel."""
    shown = {"path": scene.path}
    if scene.error is not None:
        shown.update(reference=scene.reference, flown=scene.positions)
    elif scene.executed:
        shown["executed"] = scene.positions
    plot_map(scene.map, shown, path, title=f"{scene.map.name}: {scene.length:.2f} m{_verdict(scene)}",
             start=scene.start, goal=scene.goal, bad_segments=scene.bad_segments, marks=scene.marks, error=scene.error)


def draw_viewer(scene: Scene, path: Path, detail: Detail | None = None) -> None:
    """The interactive viewer (``sim.views.viewer``)."""
    t = scene.times[-1]
    motion = f"{t:.2f} s execution" if scene.executed else "not executed (preview along the path)"
    if scene.error is not None:
        motion = f"{t:.2f} s flight of the {scene.vehicle} (drawn {scene.vehicle_scale:.0f}x its size)"
    write_viewer(path, scene.map, scene.path, scene.times, scene.positions, scene.start, scene.goal,
                 f"{scene.map.name}: {scene.length:.2f} m path{_verdict(scene)}, {motion}", scene.bad_segments,
                 scene.marks, shapes=scene.shapes, reference=scene.reference, detail=detail)


def caption(img, text: str) -> None:
    """Write ``text`` in the top left corner of a PIL image, dark on a light band."""
    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=max(12, img.height // 32))
    box = draw.textbbox((8, 6), text, font=font)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(255, 255, 255))
    draw.text((8, 6), text, fill=(20, 20, 20), font=font)


def write_mp4(path: Path, frames: list, fps: int) -> None:
    """H.264 MP4 of RGB frames (H, W, 3) through imageio-ffmpeg, whose wheel ships ffmpeg (no
    system ffmpeg needed). Odd sizes are padded by one pixel (yuv420p needs even sizes)."""
    import imageio_ffmpeg

    h, w = frames[0].shape[:2]
    H, W = h + h % 2, w + w % 2
    writer = imageio_ffmpeg.write_frames(str(path), (W, H), fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                         pix_fmt_out="yuv420p", macro_block_size=1,
                                         output_params=["-movflags", "+faststart"], ffmpeg_log_level="error")
    writer.send(None)
    try:
        for f in frames:
            if (H, W) != (h, w):
                f = np.pad(f, ((0, H - h), (0, W - w), (0, 0)), mode="edge")
            writer.send(np.ascontiguousarray(f, dtype=np.uint8))
    finally:
        writer.close()
