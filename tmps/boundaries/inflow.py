r"""Inflow by a soluble moving wall, and outflow by deletion (the paper's section 3).

The soluble moving wall is a block of ``layers`` particle layers (the front
one wall particles, in the pressure solve; the rest dummies) filling the
inflow section upstream of the plane x = ``x_in``. It advances at the inflow
velocity U, so the water in front of it is pushed in at U (the wall's
velocity enters the viscous and divergence terms like any wall's, and the
no-penetration guard reflects relative to it). Layer k sits at

.. math::
   x_k = x_{in} - (k + \tfrac12) d + \varphi, \qquad 0 \le k < \text{layers},

with the phase :math:`\varphi` growing by U dt. When the front layer passes
x_in (:math:`\varphi \ge d/2`) it dissolves: its particles turn into water
moving at U, a new layer is added at the back, and :math:`\varphi` drops by
d. One layer of m particles per d / U seconds is the discharge

.. math::
   Q = m\, d^2\, U,

so U = Q / (m d^2) for the section's m particles: Q is delivered exactly,
layer by layer (the tests count the particles crossing a section).

Outflow: water particles and gravel (by centre) inside the sink boxes are
deleted and the arrays compacted (:meth:`tmps.simulation.Simulation.remove_in`).
The books (water and solid particles in and out, gravel in and out) close
exactly: stored now = stored at the start + in - out.
"""


from dataclasses import dataclass

import numpy as np
import taichi as ti

from tmps.state import Kind

WALL, DUMMY, FLUID = int(Kind.WALL), int(Kind.DUMMY), int(Kind.FLUID)


@dataclass
class InflowSpec:
    """The moving wall of a scene: the section (y, z of one layer's particles), the plane x_in
    where it dissolves, its layer count and the discharge Q it delivers (m^3/s)."""

    section: np.ndarray
    x_in: float
    discharge: float
    layers: int = 3

    def __post_init__(self):
        self.section = np.asarray(self.section, float).reshape(-1, 2)
        if len(self.section) == 0:
            raise ValueError("inflow: the section has no particles")

    def velocity(self, d: float) -> float:
        """U = Q / (m d^2)."""
        return self.discharge / (len(self.section) * d * d)

    def layer(self, x: float, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Positions and kinds of one layer at streamwise ``x`` (k = 0: the front, wall particles)."""
        m = len(self.section)
        pos = np.column_stack([np.full(m, x), self.section])
        return pos, np.full(m, WALL if k == 0 else DUMMY, np.int32)

    def particles(self, d: float):
        """The block at phase 0: (x, kind, normal, v) for the scene's initial layout."""
        parts = [self.layer(self.x_in - (k + 0.5) * d, k) for k in range(self.layers)]
        x = np.concatenate([p for p, _ in parts])
        kind = np.concatenate([k for _, k in parts])
        normal = np.tile([1.0, 0.0, 0.0], (len(x), 1))
        v = np.tile([self.velocity(d), 0.0, 0.0], (len(x), 1))
        return x, kind, normal, v


class Inflow:
    """The moving wall of one simulation (host state: the phase and the books)."""

    def __init__(self, spec: InflowSpec, d: float):
        self.spec = spec
        self.d = d
        self.u = spec.velocity(d)
        self.phase = 0.0
        self.dissolved = 0  # water particles delivered
        ys, zs = spec.section[:, 0], spec.section[:, 1]
        self.lo = np.array([spec.x_in - (spec.layers + 1.5) * d, ys.min() - 0.25 * d, zs.min() - 0.25 * d])
        self.hi = np.array([spec.x_in + d, ys.max() + 0.25 * d, zs.max() + 0.25 * d])

    def advance(self, sim, dt: float) -> int:
        """Move the block by U dt; dissolve the front layer past x_in, add one at the back.
        Returns the number of water particles created."""
        p, d, spec = sim.particles, self.d, self.spec
        self.phase += self.u * dt
        made, walled = (int(c) for c in move_wall(p.n, p.dyn, p.info, self.lo, self.hi, spec.x_in,
                                                  self.u * dt, self.u, d))
        if made or walled:
            p.touch()  # a dummy that became wall (or water) needs a neighbour row
        if made:
            self.phase -= d
            pos, kind = spec.layer(spec.x_in - (spec.layers - 0.5) * d + self.phase, spec.layers - 1)
            ids = np.arange(sim.next_id, sim.next_id + len(pos))
            p.append(pos, kind, ids, v=np.tile([self.u, 0.0, 0.0], (len(pos), 1)),
                     normal=np.tile([1.0, 0.0, 0.0], (len(pos), 1)))
            sim.next_id += len(pos)
            self.dissolved += made
        return made

    def state(self) -> dict:
        return {"phase": self.phase, "dissolved": self.dissolved}

    def load(self, state: dict) -> None:
        self.phase, self.dissolved = float(state["phase"]), int(state["dissolved"])


@ti.kernel
def move_wall(n: ti.i32, dyn: ti.template(), info: ti.template(), lo: ti.types.vector(3, float),
              hi: ti.types.vector(3, float), x_in: float, dx: float, u: float, d: float) -> ti.types.vector(2, ti.i32):
    """The wall particles of the block (normal +x, inside [lo, hi]) move by dx; those past x_in turn
    into water at velocity (u, 0, 0); the new front layer becomes wall particles. Returns the counts
    (turned to water, dummies turned to wall)."""
    made = 0
    walled = 0
    for i in range(n):
        k = info[i].kind
        x = dyn[i].x
        if (k == WALL or k == DUMMY) and info[i].normal[0] == 1.0 and (x >= lo).all() and (x <= hi).all():
            x[0] += dx
            dyn[i].x = x
            dyn[i].v = ti.Vector([u, 0.0, 0.0])
            if x[0] >= x_in - 1e-9 * d:
                info[i].kind = FLUID
                info[i].normal = ti.Vector([0.0, 0.0, 0.0])
                made += 1
            elif x[0] > x_in - d and k == DUMMY:
                info[i].kind = WALL
                walled += 1
    return ti.Vector([made, walled])


@ti.kernel
def crossings(n: ti.i32, dyn: ti.template(), info: ti.template(), x_s: float, dt: float) -> ti.i32:
    """Net count of water particles that crossed the section x = x_s downstream in the last step
    (the step moved each by dt times its new velocity: x^{k+1} = x^k + dt u^{k+1} in the MPS update)."""
    net = 0
    for i in range(n):
        if info[i].kind == FLUID:
            x1 = dyn[i].x[0]
            x0 = x1 - dt * dyn[i].v[0]
            if x0 < x_s <= x1:
                net += 1
            elif x1 < x_s <= x0:
                net -= 1
    return net
