r"""Reference values of the MPS operators from the full cubic lattice.

With the weight of eq. (5)

.. math:: w(r) = r_e / r - 1 \quad (r \le r_e), \qquad 0 \quad (r > r_e)

the reference number density and the Laplacian's lambda (eq. 9) are sums
over the lattice points j != 0 of a cubic lattice of spacing d:

.. math:: n^0 = \sum_j w(|r_j|), \qquad
          \lambda = \frac{\sum_j w(|r_j|)\,|r_j|^2}{\sum_j w(|r_j|)}

Both are computed in units of d (n0 is dimensionless, lambda in d^2).
"""

from __future__ import annotations

import math

import numpy as np


def weight(r, re):
    """Eq. (5): re/r - 1 inside re, 0 outside (and 0 at r = 0)."""
    r = np.asarray(r, dtype=float)
    out = np.zeros_like(r)
    m = (r > 0) & (r < re)
    out[m] = re / r[m] - 1.0
    return out


def lattice_offsets(radius: float) -> np.ndarray:
    """Integer lattice points j != 0 with |j| < radius, as an (m, 3) array."""
    k = int(math.ceil(radius))
    ax = np.arange(-k, k + 1)
    pts = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    r = np.linalg.norm(pts, axis=1)
    return pts[(r > 0) & (r < radius)]


def lattice_reference(re: float) -> tuple[float, float]:
    """(n0, lambda/d^2) for an effective radius ``re`` given in spacings."""
    pts = lattice_offsets(re)
    r = np.linalg.norm(pts, axis=1)
    w = weight(r, re)
    n0 = float(w.sum())
    lam = float((w * r * r).sum() / w.sum())
    return n0, lam
