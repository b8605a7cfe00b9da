"""Pure-Taichi point splatter with a depth buffer: the fallback where no Vulkan driver exists.

Each particle is a disc of its kind's radius. Pass 1 writes, per covered
pixel, ``atomic_min`` of a 64-bit key (quantised depth << 24 | particle
index); pass 2 turns each pixel's winning key into a colour shaded by
depth. Integer atomics are order-independent, so an input renders to the
same image every time, on any number of threads.
"""


import numpy as np
import taichi as ti

from .buffers import PointBuffers
from .views import BACKGROUND, STYLE, fit_size

DEPTH_LEVELS = 1 << 30
INDEX_BITS = 24
EMPTY = (1 << 62)


@ti.kernel
def _clear(key: ti.template()):
    for i, j in key:
        key[i, j] = ti.i64(EMPTY)


@ti.kernel
def _splat(n: ti.i32, px: ti.template(), key: ti.template(), w: ti.i32, h: ti.i32):
    for i in range(n):
        cx, cy, r, dq = px[i][0], px[i][1], px[i][2], ti.cast(px[i][3], ti.i64)
        k = (dq << ti.i64(INDEX_BITS)) | ti.cast(i, ti.i64)
        rr = ti.cast(ti.ceil(r), ti.i32)
        x0, y0 = ti.cast(ti.floor(cx), ti.i32), ti.cast(ti.floor(cy), ti.i32)
        for dx, dy in ti.ndrange((-rr, rr + 1), (-rr, rr + 1)):
            x, y = x0 + dx, y0 + dy
            if 0 <= x < w and 0 <= y < h:
                ox, oy = x + 0.5 - cx, y + 0.5 - cy
                if ox * ox + oy * oy <= r * r:
                    ti.atomic_min(key[x, y], k)


@ti.kernel
def _resolve(key: ti.template(), colour: ti.template(), image: ti.template(), bg: ti.types.vector(3, ti.f32)):
    for x, y in key:
        k = key[x, y]
        c = bg
        if k != ti.i64(EMPTY):
            i = ti.cast(k & ti.i64((1 << INDEX_BITS) - 1), ti.i32)
            depth = ti.cast(k >> ti.i64(INDEX_BITS), ti.f32) / DEPTH_LEVELS
            c = ti.cast(colour[i] * (1.0 - 0.35 * depth), ti.f32)
        image[x, y] = c


class Splatter:
    name = "splat"

    def __init__(self, width: int, height: int):
        self.w, self.h = width, height
        self.buf = PointBuffers(px=4, colour=3)
        fb = ti.FieldsBuilder()
        self.key = ti.field(ti.i64)
        self.image = ti.Vector.field(3, ti.f32)
        fb.dense(ti.ij, (width, height)).place(self.key, self.image)
        self._img_tree = fb.finalize()

    def draw(self, view, x: np.ndarray, kind: np.ndarray, rgb: np.ndarray | None = None) -> np.ndarray:
        """An (h, w, 3) uint8 image of particles ``x`` (metres) of ``kind`` in ``view``, coloured by kind
        or by ``rgb`` (0..1) per particle."""
        u0, u1, v0, v1 = fit_size(view, self.w, self.h)
        scale = self.w / (u1 - u0)
        u, v, depth = x @ view.right, x @ view.up, x @ view.forward
        dlo, dhi = view.lo @ view.forward, view.hi @ view.forward
        dlo, dhi = min(dlo, dhi), max(dlo, dhi)
        dn = np.clip((depth - dlo) / max(dhi - dlo, 1e-12), 0.0, 1.0 - 1e-9)
        if rgb is None:
            rgb = np.array([STYLE[int(k)][0] for k in kind], dtype=np.float32).reshape(-1, 3)
        rad = np.array([STYLE[int(k)][1] for k in kind], dtype=np.float32) * view.d * scale
        n = len(x)
        buf = self.buf
        buf.ensure(max(n, 1), limit=1 << INDEX_BITS)
        px = np.zeros((buf.capacity, 4), np.float32)
        px[:n, 0] = (u - u0) * scale
        px[:n, 1] = (v1 - v) * scale
        px[:n, 2] = np.maximum(rad, 0.75)
        px[:n, 3] = np.floor(dn * DEPTH_LEVELS)
        col = np.zeros((buf.capacity, 3), np.float32)
        col[:n] = rgb
        buf.px.from_numpy(px)
        buf.colour.from_numpy(col)
        _clear(self.key)
        _splat(n, buf.px, self.key, self.w, self.h)
        _resolve(self.key, buf.colour, self.image, ti.Vector(BACKGROUND, ti.f32))
        img = self.image.to_numpy()  # (w, h, 3)
        return (np.clip(img.transpose(1, 0, 2), 0, 1) * 255 + 0.5).astype(np.uint8)

    def close(self):
        self.buf.destroy()
        if self._img_tree is not None:
            self._img_tree.destroy()
            self._img_tree = None
