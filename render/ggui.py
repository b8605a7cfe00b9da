"""GGUI backend: ``ti.ui.Window(show_window=False)`` renders the particles as shaded spheres.

Needs a Vulkan driver (on a CPU machine: Debian's ``mesa-vulkan-drivers``,
lavapipe). The camera is orthographic and frames the same extent as the
splatter, so both backends draw the same picture.
"""

from __future__ import annotations

import numpy as np
import taichi as ti

from .buffers import PointBuffers
from .views import BACKGROUND, STYLE, fit_size


class GGUIRenderer:
    name = "ggui"

    def __init__(self, width: int, height: int):
        self.w, self.h = width, height
        self.window = ti.ui.Window("tmps render", (width, height), show_window=False, vsync=False)
        self.canvas = self.window.get_canvas()
        self.scene = self.window.get_scene()
        self.camera = ti.ui.Camera()
        self.buf = PointBuffers(pos=3, col=3)

    def draw(self, view, x: np.ndarray, kind: np.ndarray, rgb: np.ndarray | None = None) -> np.ndarray:
        """As :meth:`render.splat.Splatter.draw`."""
        u0, u1, v0, v1 = fit_size(view, self.w, self.h)
        centre = 0.5 * (view.lo + view.hi)
        cam = self.camera
        # a distant perspective camera with a narrow field of view: orthographic to 0.1 %
        # (Taichi 1.7's Orthogonal mode does not reach the rendered scene)
        span = float(np.linalg.norm(view.hi - view.lo)) + 10 * view.d
        dist = 500.0 * span
        centre_uv = 0.5 * (u0 + u1) * view.right + 0.5 * (v0 + v1) * view.up
        target = centre_uv + (centre @ view.forward) * view.forward
        eye = target - view.forward * dist
        cam.position(*eye)
        cam.lookat(*target)
        cam.up(*view.up)
        cam.fov(float(np.degrees(2.0 * np.arctan(0.5 * (v1 - v0) / dist))))
        cam.z_near(dist - span)
        cam.z_far(dist + span)
        order = np.argsort(kind, kind="stable")
        xs, ks = x[order], kind[order]
        if rgb is None:
            rgb = np.array([STYLE[int(k)][0] for k in kind], np.float32).reshape(-1, 3)
        cs = np.asarray(rgb, np.float32).reshape(-1, 3)[order]
        n = len(xs)
        buf = self.buf
        buf.ensure(max(n, 1))
        pos = np.zeros((buf.capacity, 3), np.float32)
        col = np.zeros((buf.capacity, 3), np.float32)
        pos[:n] = xs
        col[:n] = cs
        buf.pos.from_numpy(pos)
        buf.col.from_numpy(col)
        self.canvas.set_background_color(BACKGROUND)
        sc = self.scene
        sc.set_camera(cam)
        sc.ambient_light((0.75, 0.75, 0.75))
        sc.point_light(pos=tuple(eye + view.up * dist), color=(0.5, 0.5, 0.5))
        start = 0
        for k in np.unique(ks):
            count = int(np.sum(ks == k))
            sc.particles(buf.pos, radius=float(STYLE[int(k)][1] * view.d), per_vertex_color=buf.col,
                         index_offset=start, index_count=count)
            start += count
        self.canvas.scene(sc)
        img = self.window.get_image_buffer_as_numpy()  # (w, h, 4), y up
        img = np.flip(img.transpose(1, 0, 2), axis=0)[..., :3]
        return (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)

    def close(self):
        self.buf.destroy()
        self.window.destroy()
