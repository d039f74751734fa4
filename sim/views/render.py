"""Offscreen rendering of a map, a path and the robot: OSMesa first, PyBullet's TinyRenderer as fallback.

The OSMesa renderer uses PyOpenGL's fixed-function pipeline in a software context
(``PYOPENGL_PLATFORM=osmesa``, Debian's ``libosmesa6``); no window, display or GPU is needed.
"""
from __future__ import annotations

import logging
import math
import os

import numpy as np

from sim.views import palette
from sim.views.lod import Detail, level_of_detail
from sim.world import SCALE

log = logging.getLogger(__name__)

WIDTH, HEIGHT = 640, 480
FRAME_QUADS = 60_000    # quads of boxes a frame draws, and about as many of cells (``sim.views.lod``)
CELL_ALPHA = 0.35       # the cells standing for the boxes not drawn are this opaque


class RendererUnavailable(RuntimeError):
    """No usable OSMesa (library or PyOpenGL support missing)."""


def _look_at(eye, target, up):
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, up)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def _perspective(fovy_deg, aspect, near, far):
    f = 1.0 / math.tan(math.radians(fovy_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2 * far * near / (near - far)
    m[3, 2] = -1
    return m


def camera_for(boundary: np.ndarray, fovy_deg: float = 40.0):
    """Eye, target and up (metres) that frame the whole boundary from an oblique view."""
    lo, hi = boundary[:3], boundary[3:]
    centre = (lo + hi) / 2
    radius = max(np.linalg.norm(hi - lo) / 2, 1e-3)
    direction = np.array([-0.45, -0.6, 0.95])
    direction /= np.linalg.norm(direction)
    dist = radius / math.sin(math.radians(fovy_deg) / 2) * 1.02
    return centre + direction * dist, centre, np.array([0.0, 0.0, 1.0]), dist, radius


class OSMesaRenderer:
    """Software OpenGL renderer; ``frame(robot, trail)`` returns an (H, W, 3) uint8 image."""

    name = "osmesa"

    def __init__(self, world_map, path, width: int = WIDTH, height: int = HEIGHT, bad_segments=None, marks=None,
                 reference=None, detail: Detail | None = None):
        """``reference`` (R, 3): a curve drawn thin in every frame (a flight's reference trajectory);
        ``detail``: the boxes as drawn (``sim.views.lod``; made here for FRAME_QUADS when not given)."""
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
        if os.environ["PYOPENGL_PLATFORM"] != "osmesa":
            raise RendererUnavailable(f"PYOPENGL_PLATFORM is {os.environ['PYOPENGL_PLATFORM']!r}, not osmesa")
        try:
            from OpenGL import GL, arrays, osmesa
            self._ctx = osmesa.OSMesaCreateContextAttribs(
                [osmesa.OSMESA_FORMAT, osmesa.OSMESA_RGBA, osmesa.OSMESA_DEPTH_BITS, 24,
                 osmesa.OSMESA_PROFILE, osmesa.OSMESA_COMPAT_PROFILE, 0], None)
        except Exception as exc:  # ImportError, missing libOSMesa, missing symbol
            raise RendererUnavailable(f"OSMesa unavailable: {exc}") from None
        if not self._ctx:
            raise RendererUnavailable("OSMesaCreateContextAttribs returned no context")
        self.GL, self._osmesa = GL, osmesa
        self.width, self.height = width, height
        self._buf = arrays.GLubyteArray.zeros((height, width, 4))
        if not osmesa.OSMesaMakeCurrent(self._ctx, self._buf, GL.GL_UNSIGNED_BYTE, width, height):
            raise RendererUnavailable("OSMesaMakeCurrent failed")
        self.map = world_map
        self.path = np.asarray(path, dtype=float).reshape(-1, 3)
        self.bad = np.zeros((0, 2, 3)) if bad_segments is None else np.asarray(bad_segments, float).reshape(-1, 2, 3)
        self.marks = np.zeros((0, 3)) if marks is None else np.asarray(marks, float).reshape(-1, 3)
        self.reference = None if reference is None else np.asarray(reference, float).reshape(-1, 3)
        self.detail = detail if detail is not None else level_of_detail(world_map, self.path, FRAME_QUADS)
        eye, target, up, dist, radius = camera_for(world_map.boundary)
        self._view = _look_at(eye, target, up)
        self._proj = _perspective(40.0, width / height, max(dist - 3 * radius, dist * 0.01), dist + 3 * radius)
        self._robot_radius = radius * 0.02
        self._setup()

    def _setup(self) -> None:
        GL = self.GL
        GL.glViewport(0, 0, self.width, self.height)
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glEnable(GL.GL_LIGHTING)
        GL.glEnable(GL.GL_LIGHT0)
        GL.glEnable(GL.GL_COLOR_MATERIAL)
        GL.glColorMaterial(GL.GL_FRONT_AND_BACK, GL.GL_AMBIENT_AND_DIFFUSE)
        GL.glEnable(GL.GL_NORMALIZE)
        GL.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, [0.35, 0.35, 0.35, 1.0])
        GL.glLightfv(GL.GL_LIGHT0, GL.GL_DIFFUSE, [0.75, 0.75, 0.75, 1.0])
        GL.glShadeModel(GL.GL_FLAT)
        GL.glMatrixMode(GL.GL_PROJECTION)
        GL.glLoadMatrixd(self._proj.T.reshape(-1))
        GL.glMatrixMode(GL.GL_MODELVIEW)
        GL.glLoadMatrixd(self._view.T.reshape(-1))
        # light fixed in world space, from above and behind the camera
        GL.glLightfv(GL.GL_LIGHT0, GL.GL_POSITION, [-0.3, -0.5, 1.0, 0.0])
        self._scene = GL.glGenLists(1)
        GL.glNewList(self._scene, GL.GL_COMPILE)
        self._draw_static()
        GL.glEndList()

    def _box(self, lo, hi) -> None:
        GL = self.GL
        x0, y0, z0 = lo
        x1, y1, z1 = hi
        faces = [((1, 0, 0), [(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)]),
                 ((-1, 0, 0), [(x0, y0, z0), (x0, y0, z1), (x0, y1, z1), (x0, y1, z0)]),
                 ((0, 1, 0), [(x0, y1, z0), (x0, y1, z1), (x1, y1, z1), (x1, y1, z0)]),
                 ((0, -1, 0), [(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)]),
                 ((0, 0, 1), [(x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]),
                 ((0, 0, -1), [(x0, y0, z0), (x0, y1, z0), (x1, y1, z0), (x1, y0, z0)])]
        GL.glBegin(GL.GL_QUADS)
        for normal, quad in faces:
            GL.glNormal3d(*normal)
            for v in quad:
                GL.glVertex3d(*v)
        GL.glEnd()

    def _quads(self, mesh, alpha: float = 1.0) -> None:
        """A ``sim.views.mesh.Surface`` as one vertex array (a large map costs one call, not one
        per box); translucent below alpha 1, without writing depth (what lies behind shows)."""
        GL = self.GL
        if not len(mesh):
            return
        verts = np.ascontiguousarray(mesh.quads.reshape(-1, 3), dtype=np.float32)
        normals = np.ascontiguousarray(np.repeat(mesh.normals, 4, axis=0), dtype=np.float32)
        rgba = np.column_stack([np.clip(mesh.colors, 0, 255) / 255.0, np.full(len(mesh), alpha)])
        colors = np.ascontiguousarray(np.repeat(rgba, 4, axis=0), dtype=np.float32)
        if alpha < 1.0:
            GL.glEnable(GL.GL_BLEND)
            GL.glBlendFunc(GL.GL_SRC_ALPHA, GL.GL_ONE_MINUS_SRC_ALPHA)
            GL.glDepthMask(GL.GL_FALSE)
        for state in (GL.GL_VERTEX_ARRAY, GL.GL_NORMAL_ARRAY, GL.GL_COLOR_ARRAY):
            GL.glEnableClientState(state)
        GL.glVertexPointer(3, GL.GL_FLOAT, 0, verts)
        GL.glNormalPointer(GL.GL_FLOAT, 0, normals)
        GL.glColorPointer(4, GL.GL_FLOAT, 0, colors)
        GL.glDrawArrays(GL.GL_QUADS, 0, len(verts))
        for state in (GL.GL_VERTEX_ARRAY, GL.GL_NORMAL_ARRAY, GL.GL_COLOR_ARRAY):
            GL.glDisableClientState(state)
        if alpha < 1.0:
            GL.glDepthMask(GL.GL_TRUE)
            GL.glDisable(GL.GL_BLEND)

    def _draw_static(self) -> None:
        """The map as ``self.detail`` draws it (``sim.views.lod``): the boxes' visible surface
        (``sim.views.mesh``: shared faces dropped, coplanar ones merged), then the cells standing
        for the rest, translucent."""
        GL = self.GL
        self._quads(self.detail.surface)
        if self.detail.cells is not None:
            self._quads(self.detail.cells, CELL_ALPHA)
        GL.glDisable(GL.GL_LIGHTING)
        lo, hi = self.map.boundary[:3], self.map.boundary[3:]
        GL.glColor3d(0.2, 0.2, 0.2)
        GL.glLineWidth(1.0)
        GL.glBegin(GL.GL_LINES)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        for i in range(8):
            for j in range(i + 1, 8):
                if np.sum(corners[i] != corners[j]) == 1:
                    GL.glVertex3d(*corners[i])
                    GL.glVertex3d(*corners[j])
        GL.glEnd()
        GL.glEnable(GL.GL_LIGHTING)

    def _polyline(self, pts, rgb, width) -> None:
        GL = self.GL
        if len(pts) < 2:
            return
        GL.glColor3d(*rgb)
        GL.glLineWidth(width)
        vertices = np.ascontiguousarray(pts, dtype=np.float64).reshape(-1, 3)
        GL.glEnableClientState(GL.GL_VERTEX_ARRAY)   # one call for the strip: a 20,000-point path
        GL.glVertexPointer(3, GL.GL_DOUBLE, 0, vertices)   # took 0.4 s a frame vertex by vertex
        GL.glDrawArrays(GL.GL_LINE_STRIP, 0, len(vertices))
        GL.glDisableClientState(GL.GL_VERTEX_ARRAY)

    def frame(self, robot, trail=None, shapes=None) -> np.ndarray:
        """The scene with the robot at ``robot``, the ``trail`` behind it and ``shapes``
        (polylines, e.g. a vehicle's arms and rotors) drawn over it."""
        GL = self.GL
        GL.glClearColor(0.97, 0.97, 0.99, 1.0)
        GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
        GL.glCallList(self._scene)
        # path, trail and robot are drawn over the walls so they are never hidden
        GL.glDisable(GL.GL_DEPTH_TEST)
        GL.glDisable(GL.GL_LIGHTING)
        self._polyline(self.path, palette.PATH, 2.0)
        if self.reference is not None:
            self._polyline(self.reference, palette.REFERENCE, 1.5)
        if trail is not None and len(trail) > 1:
            self._polyline(trail, palette.EXECUTED, 3.0)
        for p, q in self.bad:
            self._polyline([p, q], palette.BAD, 5.0)
        for shape in shapes or ():
            self._polyline(shape, palette.VEHICLE, 3.0)
        GL.glEnable(GL.GL_LIGHTING)
        GL.glColor3d(*palette.ROBOT)
        r = self._robot_radius * (0.4 if shapes else 1.0)
        self._box(np.asarray(robot) - r, np.asarray(robot) + r)
        GL.glColor3d(*palette.ENTRY)
        for m in self.marks:
            self._box(m - 0.7 * r, m + 0.7 * r)
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glFinish()
        img = np.asarray(self._buf, dtype=np.uint8).reshape(self.height, self.width, 4)
        return img[::-1, :, :3].copy()

    def close(self) -> None:
        if getattr(self, "_ctx", None):
            self._osmesa.OSMesaDestroyContext(self._ctx)
            self._ctx = None


class TinyRenderer:
    """PyBullet's CPU TinyRenderer through the World's own client (fallback)."""

    name = "tiny"

    def __init__(self, world, path, width: int = WIDTH, height: int = HEIGHT, bad_segments=None, marks=None,
                 reference=None):
        import pybullet
        self.world, self.width, self.height = world, width, height
        self._pb = pybullet
        eye, target, up, dist, radius = camera_for(world.map.boundary)
        c = world.client
        self._view = c.computeViewMatrix((eye * SCALE).tolist(), (target * SCALE).tolist(), up.tolist())
        self._proj = c.computeProjectionMatrixFOV(40.0, width / height, max(dist - 3 * radius, 0.01) * SCALE,
                                                  (dist + 3 * radius) * SCALE)
        self._robot = world.add_marker(path[0], radius=radius * 0.02)
        path = np.asarray(path, dtype=float).reshape(-1, 3)
        world.load_near(path[:-1], path[1:])  # large maps: only the boxes along the path are drawn
        for m in (() if marks is None else np.asarray(marks, float).reshape(-1, 3)):
            world.add_marker(m, radius=radius * 0.015, rgba=(*palette.BAD, 1.0))  # lines are not drawn here

    def frame(self, robot, trail=None, shapes=None) -> np.ndarray:
        """As OSMesaRenderer.frame; lines are not drawn here, so ``shapes`` are left out."""
        self.world.move_marker(self._robot, robot)
        _, _, rgba, _, _ = self.world.client.getCameraImage(
            self.width, self.height, self._view, self._proj, renderer=self._pb.ER_TINY_RENDERER)
        return np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3].copy()

    def close(self) -> None:
        pass


def make_renderer(world, path, bad_segments=None, marks=None, reference=None, detail: Detail | None = None):
    """OSMesa when it works, else TinyRenderer with one warning. ``bad_segments`` (S, 2, 3) are
    drawn red, ``marks`` (P, 3) as small red cubes (colliding segments and their entry points),
    ``reference`` (R, 3) as a thin curve (OSMesa only: TinyRenderer draws no lines); ``detail``
    the boxes as OSMesa draws them (``sim.views.lod``)."""
    try:
        return OSMesaRenderer(world.map, path, bad_segments=bad_segments, marks=marks, reference=reference,
                              detail=detail)
    except RendererUnavailable as exc:
        log.warning("%s; falling back to PyBullet's TinyRenderer", exc)
        return TinyRenderer(world, path, bad_segments=bad_segments, marks=marks, reference=reference)
