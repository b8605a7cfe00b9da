"""Figures written offscreen: a matplotlib figure on the Agg canvas, saved atomically."""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from tmps.io.atomic import atomic_path


def figure(**kw) -> Figure:
    """A matplotlib figure on the Agg canvas (offscreen, no pyplot state)."""
    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path) -> None:
    """Save a matplotlib figure atomically (PNG)."""
    with atomic_path(path, keep_extension=True) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
