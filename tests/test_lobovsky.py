"""The Lobovsky et al. (2014) scene's gauges against reference values, and its data's units."""

import numpy as np
import pytest

from tmps import data
from tmps.app import scene
from tmps.state import Kind


def _layout():
    sc = scene.load("lobovsky")
    cfg = sc.config("ci")
    return sc, cfg, sc.build(cfg)


def test_level_probes_read_the_column_and_the_dry_floor():
    # at the start the column (0..0.6 m) stands under H1 (x = 0.3 m) at its full height and the
    # other probes (0.865 m on) stand on dry floor: the strip's water volume over its area is H
    # exactly, and 0
    sc, cfg, lay = _layout()
    d = cfg.numerics.spacing
    g = sc.module.gauges(lay.x, np.zeros(len(lay.x)), lay.kind, d, lay.extra["L"], cfg.scene.width_spacings)
    assert g["h1"] == pytest.approx(cfg.scene.column_height, rel=1e-12)
    assert g["h2"] == g["h3"] == g["h4"] == 0.0


def test_pressure_sensors_average_the_wall_and_water_at_their_height():
    # the column moved against the downstream wall and given rho g (H - z): each sensor reads the
    # mean over the particle rows within max(4.2 mm, d/2) of its centre, the wall layer's and the
    # water's alike: at d = 1 cm the rows at 5 mm (sensor 1, 3 mm), 15 mm (sensor 2), 25 and 35 mm
    # (sensor 3, 30 mm, midway) and 75 and 85 mm (sensor 4, 80 mm), so p = rho g (H - z_c) with z_c
    # the mean height of those rows
    sc, cfg, lay = _layout()
    d, H, L = cfg.numerics.spacing, cfg.scene.column_height, lay.extra["L"]
    x, kind = lay.x.copy(), lay.kind
    water = kind == Kind.FLUID
    x[water, 0] += L - cfg.scene.column_length
    rho, g = cfg.fluid.density, float(np.linalg.norm(cfg.physics.gravity))
    p = np.where(water | (kind == Kind.WALL), rho * g * np.clip(H - x[:, 2], 0, None), 0.0)
    got = sc.module.gauges(x, p, kind, d, L, cfg.scene.width_spacings)
    for k, z_c in enumerate((0.005, 0.015, 0.030, 0.080), 1):
        assert got[f"p{k}"] == pytest.approx(rho * g * (H - z_c), rel=1e-9), k
    assert got["h1"] == 0.0 and got["h4"] == pytest.approx(H, rel=1e-12)  # the column moved under H4


def test_the_data_are_in_the_papers_units():
    # p* = p / (rho g H), t* = t sqrt(g / H): the sensor-2 median peaks near p* = 1.5 at t* about
    # 2.4 (the paper's first impact), inside its own 2.5-97.5 % band; the levels start at h* = 1
    # under H1 and 0 under the others
    s = data.lobovsky_sensor2()
    k = int(np.argmax(np.where(s["t"] < 3.5, s["median"], -np.inf)))
    assert 2.2 < s["t"][k] < 2.6 and 1.0 < s["median"][k] < 2.5
    assert np.all(s["p2.5"] <= s["median"] + 1e-12) and np.all(s["median"] <= s["p97.5"] + 1e-12)
    lv = data.lobovsky_levels()
    assert lv["H1"][0] == 1.0 and lv["H2"][0] == lv["H3"][0] == lv["H4"][0] == 0.0
