"""Finish a frame (time stamp, legend) with matplotlib's Agg canvas, offscreen, at exact pixel size."""

from __future__ import annotations

import numpy as np


def stamp(image: np.ndarray, text: str, wear_top: float = 0.0, cmap: str = "viridis") -> np.ndarray:
    """``image`` (h, w, 3 uint8) with ``text`` in its top-left corner, same size; with ``wear_top`` > 0
    a colour bar of the bed's wear depth (0 .. wear_top, in mm) along the bottom right, below the scene
    (the views frame the scene with a margin)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    h, w = image.shape[:2]
    dpi = 100
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.imshow(image, interpolation="nearest")
    ax.set_axis_off()
    ax.text(0.012, 0.975, text, transform=ax.transAxes, va="top", ha="left", fontsize=max(8, h // 45),
            family="monospace", color="black",
            bbox=dict(boxstyle="round,pad=0.25", facecolor="white", edgecolor="none", alpha=0.8))
    if wear_top > 0:
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        cax = fig.add_axes((0.62, 0.075, 0.3, 0.022))
        bar = fig.colorbar(ScalarMappable(Normalize(0.0, 1e3 * wear_top), cmap), cax=cax, orientation="horizontal")
        bar.ax.tick_params(labelsize=max(6, h // 70), pad=1)
        cax.set_title("bed wear (mm)", fontsize=max(6, h // 60), pad=2)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
