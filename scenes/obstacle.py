"""A water column collapsing onto a box obstacle: the README's scene-writing example.

Source: the dam break of Martin & Moyce (1952) with a block in the surge's path, as in the
obstacle cases of Koshizuka, Tamako & Oka (1995). Run time on 2 CPU cores: ``ci`` (400 water particles, 0.3 s) 15 s; ``fine`` (d = 5 mm) a few minutes.
"""

from dataclasses import dataclass

from tmps.api import Layout, geometry, param


@dataclass(frozen=True)
class Params:
    column: float = param(0.1, "m", 0.02, 10.0, doc="water column's length and height")
    tank: float = param(0.4, "m", 0.1, 50.0, doc="tank length")
    block_x: float = param(0.24, "m", 0.0, 50.0, doc="the block's upstream face")
    block: float = param(0.04, "m", 0.01, 10.0, doc="the block's length and height")


PRESETS = {"ci": {"numerics": {"spacing": 0.01}, "run": {"t_end": 0.3}},
           "fine": {"numerics": {"spacing": 0.005}, "run": {"t_end": 0.5}}}


def build(cfg) -> Layout:
    s, d = cfg.scene, cfg.numerics.spacing
    width = 4 * d  # quasi-2D, like the dam break
    walls = geometry.tank((s.tank, width, 2 * s.column), d)
    block = geometry.box_obstacle((s.block_x, 0.0, 0.0), (s.block_x + s.block, width, s.block), d)
    water = geometry.fluid_block((0.0, 0.0, 0.0), (s.column, width, s.column), d)
    x, kind, normal = geometry.assemble(walls, block, water)
    m = 4 * d
    return Layout(x=x, kind=kind, normal=normal, lo=(-m, -m, -m), hi=(s.tank + m, width + m, 2 * s.column + m))
