"""Periodic deep spots along the centreline (the paper's Fig. 4: every 0.6-0.7 m) and the central third's shares.

:func:`centreline` bins the wear of the bed slots within ``band`` of the channel's centre
streamwise, ``dx`` a bin; :func:`spot_spacing` reads the spacing of the deep spots off the
profile's autocorrelation: the lag of its first peak after the first zero crossing (a periodic
profile of period P peaks at P; noise has no peak that stands above ``min_correlation``).
"""

from __future__ import annotations

import numpy as np

from tmps.bed.abrasion import CLASS_NAMES  # noqa: F401 (the order of the bed's per-class columns, for scenes)

#: an autocorrelation peak below this is read as no periodicity
MIN_CORRELATION = 0.1


def centreline(x0: np.ndarray, wear: np.ndarray, width: float, band: float, x_lo: float, x_hi: float,
               dx: float) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres, mean wear per bin) of the slots with |y - width/2| < band and x in [x_lo, x_hi)."""
    x, y = np.asarray(x0)[:, 0], np.asarray(x0)[:, 1]
    keep = (np.abs(y - 0.5 * width) < band) & (x >= x_lo) & (x < x_hi)
    edges = np.arange(x_lo, x_hi + 0.5 * dx, dx)
    k = np.clip(np.digitize(x[keep], edges) - 1, 0, len(edges) - 2)
    total = np.bincount(k, weights=np.asarray(wear)[keep], minlength=len(edges) - 1)
    count = np.bincount(k, minlength=len(edges) - 1)
    xc = 0.5 * (edges[:-1] + edges[1:])
    if not count.any():
        return xc, np.zeros(len(xc))
    full = count > 0  # a bin with no slot (dx finer than the slots) takes its neighbours' mean
    return xc, np.interp(xc, xc[full], total[full] / count[full])


def spot_spacing(profile: np.ndarray, dx: float, max_lag: float) -> dict:
    """The deep spots' spacing: {"spacing_m": lag of the first autocorrelation peak after its first
    zero crossing, or None; "correlation": the peak's value}. The profile's linear trend is taken
    out first (the wear may grow downstream)."""
    a = np.asarray(profile, float)
    if len(a) < 4 or not np.any(a):
        return {"spacing_m": None, "correlation": 0.0}
    i = np.arange(len(a))
    a = a - np.polyval(np.polyfit(i, a, 1), i)
    var = float(a @ a)
    if var <= 0:
        return {"spacing_m": None, "correlation": 0.0}
    lags = range(1, min(len(a) - 2, int(round(max_lag / dx))) + 1)
    n = len(a)
    r = np.array([float(a[:-k] @ a[k:]) / (n - k) / (var / n) for k in lags])  # unbiased: no taper on the peak
    below = np.nonzero(r < 0)[0]
    if len(below) == 0:
        return {"spacing_m": None, "correlation": 0.0}
    k0 = below[0]
    peaks = [k for k in range(k0 + 1, len(r) - 1) if r[k] >= r[k - 1] and r[k] >= r[k + 1] and r[k] > 0]
    if not peaks or r[peaks[0]] < MIN_CORRELATION:
        return {"spacing_m": None, "correlation": float(r[peaks[0]]) if peaks else 0.0}
    k = peaks[0]
    return {"spacing_m": (k + 1) * dx, "correlation": float(r[k])}


def central_shares(bed: dict, width: float, class_names=CLASS_NAMES) -> dict:
    """Per class, the share of its wear in the central third (|y - W/2| < W/6); and the share of all
    collisions there (the bed books collisions per slot for all classes together)."""
    y = np.asarray(bed["x0"])[:, 1]
    centre = np.abs(y - 0.5 * width) < width / 6
    wc = np.asarray(bed["wear_class"], float)
    out = {}
    for c, name in enumerate(class_names):
        tot = wc[:, c].sum()
        if tot > 0:
            out[str(name)] = float(wc[centre, c].sum() / tot)
    hits = np.asarray(bed["impacts"], float)
    return {"wear_share_by_class": out,
            "collision_share": float(hits[centre].sum() / hits.sum()) if hits.sum() > 0 else 0.0}
