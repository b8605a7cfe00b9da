"""Orthographic views of the paper's Fig. 3: from above, from the side, the centre section;
and ``bed``: the erodible bed alone from above, coloured by wear depth.

A view is an orthonormal frame (right, up, forward into the screen) and the
slab of particles it draws; the camera frames the scene's box automatically.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tmps.state import Kind

VIEWS = ("top", "side", "section", "bed")
SCENE_VIEWS = VIEWS[:3]  # --view all

#: colours (RGB 0..1) and radii (in spacings) by particle kind
STYLE = {
    int(Kind.FLUID): ((0.23, 0.49, 0.93), 0.30),   # water blue, drawn small so gravel shows
    int(Kind.WALL): ((0.62, 0.62, 0.60), 0.55),
    int(Kind.SOLID): ((0.55, 0.33, 0.13), 0.60),   # gravel brown
}
BED = 100  # the bed view's own style: its particles drawn just touching, so a worn one is not hidden
STYLE[BED] = ((0.62, 0.62, 0.60), 0.50)
BACKGROUND = (1.0, 1.0, 1.0)
WEAR_CMAP = "viridis"  # the bed's surface particles by wear depth, 0 .. the run's largest


def colours(frame: dict, keep: np.ndarray, wear_top: float) -> np.ndarray:
    """RGB (0..1) of the kept particles: by kind (:data:`STYLE`), the bed surface by wear depth."""
    kind = frame["kind"][keep]
    rgb = np.array([STYLE[int(k)][0] for k in kind], np.float32).reshape(-1, 3)
    wear = frame.get("wear")
    if wear is not None and wear_top > 0:
        from matplotlib import colormaps

        w = wear[keep]
        on = np.isfinite(w)
        rgb[on] = colormaps[WEAR_CMAP](np.clip(w[on] / wear_top, 0.0, 1.0))[:, :3]
    return rgb


@dataclass
class View:
    name: str
    right: np.ndarray
    up: np.ndarray
    forward: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    d: float

    def select(self, frame: dict) -> np.ndarray:
        """Mask of the particles this view draws."""
        x, kind = frame["x"], frame["kind"]
        if self.name == "bed":
            return np.isfinite(frame["wear"]) if "wear" in frame else np.zeros(len(x), bool)
        keep = np.isin(kind, list(STYLE))
        if self.name in ("side", "section"):
            # never the side walls in front of the water: walls only in the middle half of the width
            y0, y1 = self.lo[1], self.hi[1]
            mid = (x[:, 1] > y0 + 0.25 * (y1 - y0)) & (x[:, 1] < y1 - 0.25 * (y1 - y0))
            keep &= (kind != Kind.WALL) | mid
        if self.name == "section":
            yc = 0.5 * (self.lo[1] + self.hi[1])
            keep &= np.abs(x[:, 1] - yc) < self.d  # a slab two particles thick
        return keep

    def gravel_in_front(self, x: np.ndarray, kind: np.ndarray) -> np.ndarray:
        """Positions to draw: in the ``top`` and ``side`` views the gravel's particles are moved
        toward the camera by the box's depth (the projection is orthographic, so they stay where
        they are on the image), so the gravel shows through the water as in the paper's Fig. 3;
        the ``section`` view keeps true depth."""
        if self.name not in ("top", "side"):
            return x
        x = np.array(x, float, copy=True)
        solid = kind == Kind.SOLID
        x[solid] -= (abs(float((self.hi - self.lo) @ self.forward)) + 2 * self.d) * self.forward
        return x

    def extent(self, margin: float = 0.04):
        """(u0, u1, v0, v1) of the scene box in view coordinates, with a margin."""
        corners = np.array([[a, b, c] for a in (self.lo[0], self.hi[0]) for b in (self.lo[1], self.hi[1])
                            for c in (self.lo[2], self.hi[2])])
        u, v = corners @ self.right, corners @ self.up
        du, dv = u.max() - u.min(), v.max() - v.min()
        return (u.min() - margin * du, u.max() + margin * du, v.min() - margin * dv, v.max() + margin * dv)


def make(name: str, lo, hi, d: float) -> View:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ex, ey, ez = np.eye(3)
    if name in ("top", "bed"):
        return View(name, ex, ey, -ez, lo, hi, d)
    if name in ("side", "section"):
        return View(name, ex, ez, ey, lo, hi, d)
    raise ValueError(f"view {name!r}: expected one of {', '.join(VIEWS)}")


def fit_size(view: View, width: int, height: int) -> tuple[float, float, float, float]:
    """The view extent grown to the image's aspect ratio (so pixels are square)."""
    u0, u1, v0, v1 = view.extent()
    du, dv = u1 - u0, v1 - v0
    aspect = width / height
    if du / dv > aspect:
        grow = du / aspect - dv
        v0, v1 = v0 - grow / 2, v1 + grow / 2
    else:
        grow = dv * aspect - du
        u0, u1 = u0 - grow / 2, u1 + grow / 2
    return u0, u1, v0, v1
