r"""The impulse-based bed wear model (the paper's section 2(3), eqs. 13-14).

The erodible bed is a set of surface wall particles ("slots"), each the top
of a column of wall and dummy particles beneath it (same position in the
bed's plane, deeper along the normal). When gravel k hits the bed (a wall
repulsion of :mod:`tmps.bodies` acting on it), the touched wall particle
nearest its centroid, i, wears by

.. math::
   \Delta z_i = \alpha_{abr}\, M_k\, |u'_k - u_k|\, d \qquad (13)

(M_k |u' - u| is the impulse of the repulsion, normal to the wall; the
paper writes the vertical components, which are the normal ones on a flat
bed), and every surface particle j within :math:`r_{eabr}` = 3.1 d of it by

.. math::
   \Delta z_j = \Delta z_i\, \exp\!\left(-\frac{(r_{ij}/d)^2}{2}\right), \quad r_{ij} \le r_{eabr} \qquad (14)

measured between the surface particles' positions. A slot's whole column
moves down along the slot's normal by its wear, so the wall never thins
and the layers keep their spacing. ``alpha_abr`` absorbs the units of
eq. 13 (the paper's 2.0 compresses 20 h of abrasion into 10 s).

The wear of every slot is also booked per gravel class (index
:data:`CLASS_INDEX`, other shapes under ``other``), with the impulse and
the impact count per class.
"""

import numpy as np
import taichi as ti

#: gravel class (solid particles) -> column of the per-class arrays; anything else -> "other"
CLASS_INDEX = {1: 0, 8: 1, 32: 2, 81: 3}
CLASS_NAMES = ("1", "8", "32", "81", "other")
NCLASS = len(CLASS_NAMES)


@ti.func
def class_index(cls):
    """Column of gravel class ``cls`` in the per-class arrays (:data:`CLASS_INDEX`, else "other")."""
    k = NCLASS - 1
    for c, idx in ti.static(tuple(CLASS_INDEX.items())):
        if cls == c:
            k = idx
    return k


class Bed:
    """The erodible bed of one simulation, in its own SNode tree.

    ``surface_ids``: stable ids of the surface wall particles (one slot each);
    ``column_ids``: for every particle id of a column member (surface included),
    its slot (-1: not erodible); ``x``, ``normal``: the slots' positions and
    outward normals at the start.
    """

    def __init__(self, surface_ids: np.ndarray, x: np.ndarray, normal: np.ndarray, column_of_id: np.ndarray):
        self.slots = len(surface_ids)
        self.id_range = len(column_of_id)
        fb = ti.FieldsBuilder()
        vec3 = ti.types.vector(3, float)
        self.x = vec3.field()
        self.x0 = vec3.field()
        self.normal = vec3.field()
        self.wear = ti.field(float)
        self.dwear = ti.field(float)
        self.impacts = ti.field(ti.i32)
        self.wear_class = ti.field(float)
        self.class_impulse = ti.field(float)   # sum of impulses per class (kg m/s)
        self.class_impacts = ti.field(ti.i32)  # impacts per class
        self.column_of = ti.field(ti.i32)
        self.surface_id = ti.field(ti.i32)
        fb.dense(ti.i, max(1, self.slots)).place(self.x, self.x0, self.normal, self.wear, self.dwear,
                                                 self.impacts, self.surface_id)
        fb.dense(ti.ij, (max(1, self.slots), NCLASS)).place(self.wear_class)
        fb.dense(ti.i, NCLASS).place(self.class_impulse, self.class_impacts)
        fb.dense(ti.i, max(1, self.id_range)).place(self.column_of)
        self._tree = fb.finalize()
        if self.slots:
            self.x.from_numpy(np.asarray(x, float))
            self.x0.from_numpy(np.asarray(x, float))
            self.normal.from_numpy(np.asarray(normal, float))
            self.surface_id.from_numpy(np.asarray(surface_ids, np.int32))
        self.column_of.from_numpy(np.asarray(column_of_id, np.int32))

    def apply(self, particles, bodies, alpha_abr: float, r_abr: float, d: float) -> None:
        """This step's impacts (the bodies' repulsion log) wear the bed; the columns follow."""
        wear(bodies.used, self.slots, self.id_range, particles.info, bodies.info, bodies.log, self.x, self.wear,
             self.dwear, self.impacts, self.wear_class, self.class_impulse, self.class_impacts, self.column_of,
             alpha_abr, r_abr, d)
        move_columns(particles.n, self.slots, self.id_range, particles.dyn, particles.info, self.x, self.normal,
                     self.dwear, self.column_of)

    def to_numpy(self) -> dict[str, np.ndarray]:
        return {"x": self.x.to_numpy(), "x0": self.x0.to_numpy(), "normal": self.normal.to_numpy(),
                "wear": self.wear.to_numpy(), "impacts": self.impacts.to_numpy(),
                "wear_class": self.wear_class.to_numpy(), "class_impulse": self.class_impulse.to_numpy(),
                "class_impacts": self.class_impacts.to_numpy(), "surface_id": self.surface_id.to_numpy()}

    def load(self, a: dict) -> None:
        for name in ("x", "x0", "normal", "wear", "impacts", "wear_class", "class_impulse", "class_impacts",
                     "surface_id"):
            getattr(self, name).from_numpy(a[name])

    def destroy(self) -> None:
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None


def columns(x: np.ndarray, kind: np.ndarray, normal: np.ndarray, erodible: np.ndarray, d: float):
    """Slots and columns of an erodible bed from a scene's particles (numpy).

    ``erodible``: mask of the wall particles (kind WALL) that form the erodible surface.
    Every wall or dummy particle that lies behind a surface particle along its normal (within
    d/2 sideways) joins that column. Returns (surface indices, column slot per particle, -1 elsewhere).
    """
    from .state import Kind

    surf = np.nonzero(erodible & (kind == Kind.WALL))[0]
    slot = np.full(len(x), -1, np.int32)
    walls = np.nonzero((kind == Kind.WALL) | (kind == Kind.DUMMY))[0]
    xw = x[walls]
    for start in range(0, len(surf), 16):  # 16 surface particles against all walls at a time
        s = surf[start:start + 16]
        r = xw[None, :, :] - x[s][:, None, :]
        depth = -np.einsum("swk,sk->sw", r, normal[s])
        side2 = np.einsum("swk,swk->sw", r, r) - depth * depth
        member = (depth > -0.01 * d) & (side2 < 0.25 * d * d)
        has = member.any(axis=0)
        first = start + np.argmax(member, axis=0)  # the first surface particle that claims it
        take = has & (slot[walls] < 0)
        slot[walls[take]] = first[take]
    return surf, slot


@ti.kernel
def wear(nbodies: ti.i32, slots: ti.i32, id_range: ti.i32, pinfo: ti.template(), binfo: ti.template(),
         log: ti.template(), x: ti.template(), wear_: ti.template(), dwear: ti.template(),
         impacts: ti.template(), wear_class: ti.template(), class_impulse: ti.template(),
         class_impacts: ti.template(), column_of: ti.template(), alpha_abr: float, r_abr: float, d: float):
    """Eqs. 13-14 for every gravel whose wall repulsion acted this step on an erodible slot."""
    for b in range(nbodies):
        j = log[b].hit
        if binfo[b].alive == 1 and log[b].impulse > 0.0 and j >= 0:
            pid = pinfo[j].id
            col = -1
            if pid < id_range:
                col = column_of[pid]
            if col >= 0:
                k = class_index(binfo[b].cls)
                dz = alpha_abr * log[b].impulse * d
                impacts[col] += 1
                class_impulse[k] += log[b].impulse
                class_impacts[k] += 1
                for s in range(slots):
                    r = (x[s] - x[col]).norm()
                    if r <= r_abr:
                        dw = dz * ti.exp(-0.5 * (r / d) ** 2)
                        wear_[s] += dw
                        dwear[s] += dw
                        wear_class[s, k] += dw


@ti.kernel
def move_columns(n: ti.i32, slots: ti.i32, id_range: ti.i32, dyn: ti.template(), pinfo: ti.template(),
                 x: ti.template(), normal: ti.template(), dwear: ti.template(), column_of: ti.template()):
    """Every column member moves down its slot's normal by the slot's new wear."""
    for i in range(n):
        pid = pinfo[i].id
        if pid < id_range:
            col = column_of[pid]
            if col >= 0:
                dyn[i].x -= dwear[col] * normal[col]
    for s in range(slots):
        x[s] -= dwear[s] * normal[s]
        dwear[s] = 0.0
