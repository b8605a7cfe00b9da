"""The wear footprint of eqs. 13-14 on a flat bed (kernels of tmps.abrasion, no flow)."""

import numpy as np
import pytest

from tmps import abrasion
from tmps.bodies import Bodies
from tmps.state import Kind, Particles

D = 0.01
M = 11  # an 11 x 11 surface, one wall and one dummy layer beneath


def _bed():
    ax = (np.arange(M) - M // 2) * D
    gx, gy = np.meshgrid(ax, ax, indexing="ij")
    top = np.stack([gx.ravel(), gy.ravel(), np.full(M * M, -0.5 * D)], 1)
    below = top - [0, 0, D]
    x = np.concatenate([top, below])
    kind = np.concatenate([np.full(M * M, Kind.WALL), np.full(M * M, Kind.DUMMY)]).astype(np.int32)
    normal = np.tile([0.0, 0.0, 1.0], (len(x), 1))
    surf, slot = abrasion.columns(x, kind, normal, np.arange(len(x)) < M * M, D)
    return x, kind, normal, surf, slot


def _hit(impulses, cls=8):
    """One step of impacts: gravel k hits surface particle ``centre`` with impulse impulses[k]."""
    x, kind, normal, surf, slot = _bed()
    parts = Particles(len(x))
    parts.load(x, kind, normal=normal)
    bed = abrasion.Bed(surf, x[surf], normal[surf], slot)
    bodies = Bodies(len(impulses))
    centre = (M * M) // 2
    for k, J in enumerate(impulses):
        bodies.info.alive[k] = 1
        bodies.info.cls[k] = cls
        bodies.log.hit[k] = centre
        bodies.log.impulse[k] = J
    bodies.used = len(impulses)
    bed.apply(parts, bodies, 2.0, 3.1 * D, D)
    out = bed.to_numpy()
    out["particles"] = parts.to_numpy(("x",))["x"]
    out["x_start"], out["surf"], out["centre"] = x, surf, centre
    for obj in (bed, bodies, parts):
        obj.destroy()
    return out


def test_single_impact_footprint_follows_eq_14():
    J = 0.05  # kg m/s
    out = _hit([J])
    peak = 2.0 * J * D  # eq. 13: alpha_abr M |u' - u| d
    r = np.linalg.norm(out["x0"] - out["x0"][out["centre"]], axis=1) / D
    expect = np.where(r <= 3.1, peak * np.exp(-0.5 * r * r), 0.0)
    # the footprint is eq. 14 to round-off, including the cut-off: r = 3 d is in, r = sqrt(10) d out
    assert np.allclose(out["wear"], expect, rtol=1e-12, atol=1e-18)
    assert out["wear"][np.argmin(np.abs(r - 3.0))] > 0 and out["wear"][np.argmin(np.abs(r - np.sqrt(10)))] == 0
    assert out["wear"].argmax() == out["centre"]
    # the worn volume is the sum of the slots' wear times their area d^2
    vol = D * D * out["wear"].sum()
    assert vol == pytest.approx(D * D * expect.sum(), rel=1e-12)


def test_double_impulse_doubles_the_wear_and_classes_sum_to_total():
    one, two = _hit([0.05]), _hit([0.10])
    # eq. 13 is linear in M (u' - u): twice the mass at the same speed, twice the depth
    assert two["wear"].max() == pytest.approx(2 * one["wear"].max(), rel=1e-12)
    both = _hit([0.05, 0.05], cls=32)
    assert np.allclose(both["wear_class"].sum(axis=1), both["wear"], rtol=1e-12)
    assert both["class_impacts"][abrasion.CLASS_INDEX[32]] == 2
    assert both["class_impulse"][abrasion.CLASS_INDEX[32]] == pytest.approx(0.1)


def test_no_impact_no_wear():
    out = _hit([0.0])
    assert not out["wear"].any() and np.array_equal(out["particles"], out["x_start"])


def test_columns_move_together_and_keep_their_spacing():
    out = _hit([0.05])
    x0, x1 = out["x_start"], out["particles"]
    n = M * M
    # each column (surface particle and the dummy beneath) moved down by its slot's wear ...
    assert np.allclose(x0[:n, 2] - x1[:n, 2], out["wear"], rtol=1e-12, atol=1e-18)
    assert np.allclose(x0[n:, 2] - x1[n:, 2], out["wear"], rtol=1e-12, atol=1e-18)
    # ... so the layer spacing is still exactly d and nothing moved sideways
    assert np.allclose(x1[:n, 2] - x1[n:, 2], D, rtol=0, atol=1e-15)
    assert np.array_equal(x0[:, :2], x1[:, :2])
