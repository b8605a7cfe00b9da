r"""The bed wear by gravel collisions (the paper's section 2(3), eqs. 13-14; or Sklar & Dietrich's energy).

The erodible bed is a set of surface wall particles ("slots"), each the top
of a column of wall and dummy particles beneath it (same position in the
bed's plane, deeper along the normal). Once per collision of gravel k with
the bed (:func:`tmps.solids.bodies.repel`: from its first touch, approaching,
to the end of its rebound), at the wall particle i it began on, the bed wears
(``abrasion.model = impulse``, the paper's model) by

.. math::
   \Delta z_i = \alpha_{abr}\, M_k\, |u'_k - u_k|\, d \qquad (13)

(M_k |u' - u| the impulse of the collision's repulsion, normal to the wall;
the paper writes the vertical components, which are the normal ones on a flat
bed; alpha_abr in s/(kg m) with the impulse in kg m/s and d in m), and every
surface particle j within :math:`r_{eabr}` = 3.1 d of it by

.. math::
   \Delta z_j = \Delta z_i\, \exp\!\left(-\frac{(r_{ij}/d)^2}{2}\right), \quad r_{ij} \le r_{eabr} \qquad (14)

measured between the surface particles' positions. With ``abrasion.model =
energy`` (Sklar & Dietrich 2004) the collision erodes the volume
F (1/2) M_k u_n^2 / eps_v, eps_v = k_v sigma_T^2 / (2 Y), u_n its initial
normal velocity and F the time factor, spread with eq. 14's shape. Steps of
resting or rolling contact between collisions do not wear. A slot's whole
column moves down along the slot's initial normal n0 by its wear, so the wall
never thins and the layers keep their spacing.

The local frame follows the worn surface x0 - w n0: its normal is

.. math::
   n = \frac{n_0 + \nabla_t w}{|n_0 + \nabla_t w|}

with the tangential gradient of the wear w fitted by least squares over the
slots within ``frame_radius`` (exact for a linear w, and at the bed's edge);
every member of the column takes it, so the repulsion and the wall guard
push along the worn surface.

A column is the slot's surface wall particle and every wall or dummy
particle below it along n0 (deeper than d/2, within d/2 sideways), found
through the neighbour list (so it reaches max(re) + skin deep: the default
wall of one wall and two dummy layers is 2 d deep). A slot's partners, the
slots within the footprint (:func:`slot_partners`), are found once from the
slots' positions alone, so the footprint's 3.1 d does not set the
neighbour list's radius.

The wear of every slot is also booked per gravel class (index
:data:`CLASS_INDEX`, other shapes under ``other``), with the impulse and
the impact count per class.
"""

import numpy as np
import taichi as ti

from tmps import backend
from tmps.bed.mesh import oriented_faces, quality
from tmps.parallel import hostio
from tmps.state import Kind

WALL, DUMMY = int(Kind.WALL), int(Kind.DUMMY)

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



#: most slots within the wear footprint of one slot (29 on a square lattice at 3.1 d)
MAX_PARTNERS = 64
#: the wear models (``abrasion.model``), a compile-time switch of :func:`wear`
IMPULSE, ENERGY = 0, 1
MODELS = {"impulse": IMPULSE, "energy": ENERGY}
NO_CLAIM = (1 << 63) - 1  # no surface particle lies above this wall particle


class Bed:
    """The erodible bed of one simulation, in its own SNode tree.

    ``surface_ids``: stable ids of the erodible surface wall particles (one slot each);
    ``id_range``: ids below it may belong to a column (the scene's initial particles);
    ``uv``: integer lattice coordinates of the slots in the bed's surface, for the mesh.
    Positions, normals and columns are gathered from ``particles`` by :meth:`attach`.
    """

    def __init__(self, surface_ids: np.ndarray, id_range: int, uv: np.ndarray):
        self.slots = len(surface_ids)
        self.id_range = int(id_range)
        self.uv = np.asarray(uv, np.int64).reshape(self.slots, 2)
        fb = ti.FieldsBuilder()
        vec3 = ti.types.vector(3, float)
        self.x, self.x0, self.n0, self.normal = (vec3.field() for _ in range(4))
        self.wear = ti.field(float)
        self.dwear = ti.field(float)
        self.impacts = ti.field(ti.i32)
        self.members = ti.field(ti.i32)         # column length, surface particle included
        self.room = ti.field(float)             # wear that takes the column's deepest member to the box
        self.npartners = ti.field(ti.i32)
        self.partners = ti.field(ti.i32)        # slots within r_eabr (itself included)
        self.wear_class = ti.types.vector(NCLASS, float).field()  # the wear by gravel class
        self.class_impulse = ti.field(float)   # sum of impulses per class (kg m/s)
        self.class_impacts = ti.field(ti.i32)  # impacts per class: steps of contact
        self.class_contacts = ti.field(ti.i32)  # contact events per class: runs of steps in touch
        self.column_of = ti.field(ti.i32)
        self.surface_id = ti.field(ti.i32)
        s = max(1, self.slots)
        fb.dense(ti.i, s).place(self.x, self.x0, self.n0, self.normal, self.wear, self.dwear, self.impacts,
                                self.members, self.room, self.npartners, self.surface_id, self.wear_class)
        fb.dense(ti.ij, (s, MAX_PARTNERS)).place(self.partners)
        fb.dense(ti.i, NCLASS).place(self.class_impulse, self.class_impacts, self.class_contacts)
        fb.dense(ti.i, max(1, self.id_range)).place(self.column_of)
        self._tree = fb.finalize()
        # host I/O through `tmps.parallel.hostio`: one kernel for each tuple and direction
        self._slot_io = tuple((name, getattr(self, name)) for name in self.SLOT_STATE)
        self._class_io = tuple((name, getattr(self, name)) for name in self.CLASS_STATE)
        self._restore_io = tuple((name, getattr(self, name)) for name in self.RESTORED)
        self._room_io = (("wear", self.wear), ("room", self.room))  # the guards' reads
        if self.slots:
            ids = np.asarray(surface_ids, np.int64)
            if ids.min() < 0 or ids.max() >= self.id_range:
                raise ValueError("bed: surface ids outside the scene's particle ids")
            self.surface_id.from_numpy(ids.astype(np.int32))

    def attach(self, particles, neighbors, radius: float, d: float) -> None:
        """Gather the slots' positions and normals and claim the columns, from the particles and a
        fresh neighbour list; then list each slot's partners within ``radius`` (the wear footprint
        and the frame's fit) from the slots' positions (:func:`slot_partners`)."""
        fb = ti.FieldsBuilder()
        claim = ti.field(ti.i64)
        fb.dense(ti.i, max(1, self.id_range)).place(claim)
        tree = fb.finalize()
        gather(particles.n, self.slots, self.id_range, particles.dyn, particles.info, neighbors.rows,
               self.column_of, self.surface_id, self.x, self.x0, self.n0, self.normal,
               self.members, claim, d)
        tree.destroy()
        if not self.slots:
            return
        count, table = slot_partners(hostio.read(self._slot_io, self.slots)["x0"], radius)
        if count.max() > MAX_PARTNERS:
            raise ValueError(f"bed: a slot has {count.max()} surface particles within {radius / d:.2f} d, more "
                             f"than {MAX_PARTNERS}: is the erodible surface more than one layer thick?")
        full = np.full((self.slots, MAX_PARTNERS), -1, np.int32)
        full[:, :table.shape[1]] = table
        self.partners.from_numpy(full)
        self.npartners.from_numpy(count.astype(np.int32))

    def set_room(self, lo, hi, d: float) -> None:
        """How far each column may wear before its deepest member leaves the box [lo, hi]: the distance
        from the slot along -n0 to the box, less the column's depth (members - 1) d."""
        a = hostio.read(self._slot_io, self.slots)
        x, n0, members = a["x0"], a["n0"], a["members"]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(-n0 < 0, (np.asarray(lo) - x) / -n0, np.where(-n0 > 0, (np.asarray(hi) - x) / -n0, np.inf))
        room = t.min(axis=1) - (members - 1) * d
        full = np.zeros(max(1, self.slots))
        full[:self.slots] = room
        self.room.from_numpy(full)

    def deepest(self) -> float:
        """The largest wear of a slot (m; 0 with no slots)."""
        return float(hostio.read(self._room_io, self.slots)["wear"].max(initial=0.0))

    def worn_through(self) -> tuple[int, float]:
        """(slot, wear - room) of the column worn furthest past its room (-1 when none is)."""
        if not self.slots:
            return -1, 0.0
        a = hostio.read(self._room_io, self.slots)
        over = a["wear"] - a["room"]
        k = int(np.argmax(over))
        return (k, float(over[k])) if over[k] > 0 else (-1, 0.0)

    def apply(self, particles, bodies, ab, d: float) -> int:
        """The collisions that closed this step (the bodies' repulsion log) wear the bed by the
        config's ``abrasion`` section ``ab`` (:func:`wear`), the frames follow the worn surface,
        the columns move; returns the number of collisions on the bed."""
        hits = int(wear(bodies.used, self.id_range, particles.info, bodies.info, bodies.log, self.x, self.wear,
                        self.dwear, self.impacts, self.wear_class, self.class_impulse, self.class_impacts,
                        self.class_contacts, self.column_of, self.partners, self.npartners, MODELS[ab.model],
                        ab.alpha, ab.time_factor / volumetric_energy(ab), ab.radius * d, d))
        frame_radius = ab.frame_radius * d
        if hits:
            reframe(self.slots, self.x0, self.n0, self.normal, self.wear, self.partners, self.npartners,
                    frame_radius)
            move_columns(particles.n, self.slots, self.id_range, particles.dyn, particles.info, self.x, self.n0,
                         self.normal, self.dwear, self.column_of)
        return hits

    #: per-slot state (checkpoints, frames, meshes), the per-class books, what :meth:`load` restores
    SLOT_STATE = ("x", "x0", "n0", "normal", "wear", "impacts", "members", "wear_class", "surface_id")
    CLASS_STATE = ("class_impulse", "class_impacts", "class_contacts")
    RESTORED = ("x", "x0", "n0", "normal", "wear", "impacts", "wear_class")

    def to_numpy(self) -> dict[str, np.ndarray]:
        """The bed's state by name: the slots' arrays (``wear_class`` of shape (slots, NCLASS)), the
        per-class books (NCLASS each), and ``uv``; one kernel for each of the two groups."""
        out = hostio.read(self._slot_io, self.slots)
        out.update(hostio.read(self._class_io, NCLASS))
        out["uv"] = self.uv
        return out

    def load(self, a: dict) -> None:
        """Restore the state :meth:`to_numpy` gave (after :meth:`attach`; partners and columns are
        geometry, found again)."""
        hostio.write(self._restore_io, a, 0, self.slots, self.slots)
        books = dict(a)
        books.setdefault("class_contacts", np.zeros(NCLASS, np.int32))  # a checkpoint written without contact books
        hostio.write(self._class_io, books, 0, NCLASS, NCLASS)

    def destroy(self) -> None:
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None


def volumetric_energy(ab) -> float:
    """eps_v = k_v sigma_T^2 / (2 Y) (J/m^3): the kinetic energy an eroded unit volume of the bed
    takes (Sklar & Dietrich 2004, eq. 3), from the ``abrasion`` section's material."""
    return ab.abrasion_coefficient * ab.tensile_strength ** 2 / (2.0 * ab.youngs_modulus)


def bed_summary(bed: dict, d: float) -> dict:
    """run.json's account of a bed state (:meth:`Bed.to_numpy`): worn volume (sum of wear times the
    slot area d^2), deepest point, collisions, and per gravel class its impacts (steps of contact),
    contacts (collisions: eq. 13's events, the paper's Fig. 7 count, each wearing once), the impulse
    of its collisions and its wear share."""
    wear_ = np.asarray(bed["wear"], float)
    if len(wear_) == 0:
        return {"slots": 0}
    vol = float(wear_.sum() * d * d)
    k = int(np.argmax(wear_))
    per_class = {}
    for c, name in enumerate(CLASS_NAMES):
        n = int(bed["class_impacts"][c])
        m = int(bed["class_contacts"][c]) if "class_contacts" in bed else 0  # bed files without contact books: 0
        v = float(np.asarray(bed["wear_class"])[:, c].sum() * d * d)
        if n or v:
            J = float(bed["class_impulse"][c])
            per_class[name] = {"impacts": n, "contacts": m, "impulse_sum": J,
                               "mean_impulse": J / n if n else 0.0,
                               "mean_impulse_per_contact": J / m if m else 0.0,
                               "worn_volume": v, "wear_share": v / vol if vol > 0 else 0.0}
    f = oriented_faces(bed["uv"], np.asarray(bed["x0"], float), np.asarray(bed["n0"], float))
    return {"slots": len(wear_), "worn_volume": vol, "max_wear": float(wear_[k]), "max_wear_d": float(wear_[k] / d),
            "max_wear_at": np.asarray(bed["x0"])[k].tolist(), "collisions": int(np.sum(bed["impacts"])),
            "classes": per_class, "mesh": quality(np.asarray(bed["x"], float), f, np.asarray(bed["n0"], float))}


def lattice_uv(x: np.ndarray, normal: np.ndarray, d: float) -> np.ndarray:
    """Integer surface coordinates of bed slots on a plane lattice: positions projected on the plane
    normal to the mean normal, in spacings. Slots of a curved bed need the scene's own ``bed_uv``."""
    n = np.asarray(normal, float).mean(axis=0)
    n /= np.linalg.norm(n)
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    rel = np.asarray(x, float) - np.asarray(x, float).min(axis=0)
    uv = np.round(np.stack([rel @ e1, rel @ e2], 1) / d).astype(np.int64)
    return uv - uv.min(axis=0)


def slot_partners(x: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Each slot's partners: the slots within ``radius`` of it (|x_t - x_s| <= radius), itself
    first, then in index order. Binned in cells of ``radius`` and searched in the 27 cells around
    each slot's own (numpy over the slots; the loop is over the 27 cell offsets). Returns
    ``(count, table)``: ``table[s, :count[s]]`` the partners of slot s, -1 beyond."""
    x = np.asarray(x, float).reshape(-1, 3)
    n = len(x)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros((0, 1), np.int64)
    cell = np.floor((x - x.min(axis=0)) / radius).astype(np.int64)
    dims = cell.max(axis=0) + 1
    key = lambda c: (c[:, 0] * dims[1] + c[:, 1]) * dims[2] + c[:, 2]
    own = key(cell)
    order = np.argsort(own, kind="stable")
    sorted_keys = own[order]
    found_i, found_j = [], []
    for off in np.ndindex(3, 3, 3):
        c = cell + np.asarray(off) - 1
        inside = np.all((c >= 0) & (c < dims), axis=1)
        k = key(c)
        lo = np.searchsorted(sorted_keys, k, "left")
        cnt = np.where(inside, np.searchsorted(sorted_keys, k, "right") - lo, 0)
        i = np.repeat(np.arange(n), cnt)
        within = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)  # 0.. cnt-1 in each run
        j = order[np.repeat(lo, cnt) + within]
        near = np.einsum("ij,ij->i", x[j] - x[i], x[j] - x[i]) <= radius * radius
        found_i.append(i[near])
        found_j.append(j[near])
    i, j = np.concatenate(found_i), np.concatenate(found_j)
    o = np.lexsort((j, j != i, i))  # by slot, itself first, then by partner index
    i, j = i[o], j[o]
    count = np.bincount(i, minlength=n)
    table = np.full((n, max(1, int(count.max()))), -1, np.int64)
    table[i, np.arange(len(i)) - np.repeat(np.cumsum(count) - count, count)] = j
    return count, table


@ti.func
def _is_slot(pid, id_range, column_of, surface_id):
    """Slot of the surface particle with id ``pid``, -1 when it is not one."""
    s = -1
    if pid < id_range:
        c = column_of[pid]
        if c >= 0 and surface_id[c] == pid:
            s = c
    return s


@ti.kernel
def gather(n: ti.i32, slots: ti.i32, id_range: ti.i32, dyn: ti.template(), info: ti.template(),
           rows: ti.template(), column_of: ti.template(),
           surface_id: ti.template(),
           x: ti.template(), x0: ti.template(), n0: ti.template(), normal: ti.template(), members: ti.template(),
           claim: ti.template(), d: float):
    """Slots from their surface particles (``column_of`` maps a surface particle's id to its slot);
    then every wall or dummy particle joins the column of the surface particle it lies under (the
    most central one). Every table is set from scratch here, so no host writes (each a kernel of its
    own to compile) come before it."""
    for pid in range(id_range):
        column_of[pid] = -1
        claim[pid] = ti.i64(NO_CLAIM)
    for s in range(slots):
        column_of[surface_id[s]] = s
        members[s] = 0
    for i in range(n):
        s = _is_slot(info[i].id, id_range, column_of, surface_id)
        if s >= 0:
            x[s] = dyn[i].x
            x0[s] = dyn[i].x
            n0[s] = info[i].normal
            normal[s] = info[i].normal
            members[s] += 1
    for i in range(n):  # each surface particle bids for the wall and dummy particles beneath it
        s = _is_slot(info[i].id, id_range, column_of, surface_id)
        if s >= 0:
            for q in range(rows.start[i], rows.end[i]):
                j = rows.j[q]
                kind = info[j].kind
                pid = info[j].id
                if pid < id_range and (kind == WALL or kind == DUMMY) and \
                        _is_slot(pid, id_range, column_of, surface_id) < 0:
                    r = dyn[j].x - dyn[i].x
                    depth = -r.dot(info[i].normal)
                    side2 = r.dot(r) - depth * depth
                    if depth > 0.5 * d and side2 < 0.25 * d * d:  # the most central bid wins
                        key = (ti.cast(side2 / (0.25 * d * d) * (1 << 30), ti.i64) << 32) | ti.cast(s, ti.i64)
                        ti.atomic_min(claim[pid], key)
    for pid in range(id_range):
        if claim[pid] != ti.i64(NO_CLAIM):
            s = ti.cast(claim[pid] & ti.i64(0xFFFFFFFF), ti.i32)
            column_of[pid] = s
            members[s] += 1


@ti.kernel
def wear(nbodies: ti.i32, id_range: ti.i32, pinfo: ti.template(), binfo: ti.template(), log: ti.template(),
         x: ti.template(), wear_: ti.template(), dwear: ti.template(), impacts: ti.template(),
         wear_class: ti.template(), class_impulse: ti.template(), class_impacts: ti.template(),
         class_contacts: ti.template(), column_of: ti.template(), partners: ti.template(), npartners: ti.template(),
         model: ti.template(), alpha_abr: float, inv_eps_v: float, r_abr: float, d: float) -> ti.i32:
    """Eqs. 13-14 for every gravel whose collision with an erodible column closed this step, at the
    column it began on: the impulse model's peak depth alpha_abr J d (J = M |u' - u| over the
    collision), or the energy model's volume (1/2) M u_n^2 / eps_v spread by eq. 14's footprint
    (``inv_eps_v``: F / eps_v, the time factor over the volumetric energy). Also books, per class,
    every step the repulsion acted on an erodible column (``class_impacts``).

    On the CPU the gravels are taken one after another, so the wear sums of a column two gravels
    hit in one step, and the class impulse sums, add in a fixed order (few gravels hit a step)."""
    hits = 0
    ti.loop_config(serialize=ti.static(backend.is_cpu()))
    for b in range(nbodies):
        if binfo[b].alive == 1:
            k = class_index(binfo[b].cls)
            j = log[b].hit
            if log[b].impulse > 0.0 and j >= 0:  # a step of contact on the bed
                pid = pinfo[j].id
                if pid < id_range and column_of[pid] >= 0:
                    class_impacts[k] += 1
            col = -1
            if log[b].closed == 1 and log[b].event_hit >= 0 and log[b].event_hit < id_range:
                col = column_of[log[b].event_hit]
            if col >= 0:
                hits += 1
                J = log[b].event_impulse
                impacts[col] += 1
                class_impulse[k] += J
                class_contacts[k] += 1
                dz = alpha_abr * J * d                                  # eq. 13 (impulse)
                if ti.static(model == ENERGY):
                    footprint = 0.0
                    for p in range(ti.min(npartners[col], MAX_PARTNERS)):
                        r = (x[partners[col, p]] - x[col]).norm()
                        if r <= r_abr:
                            footprint += ti.exp(-0.5 * (r / d) ** 2)
                    volume = 0.5 * binfo[b].mass * log[b].event_un ** 2 * inv_eps_v  # Sklar & Dietrich
                    dz = volume / (d * d * footprint)
                for p in range(ti.min(npartners[col], MAX_PARTNERS)):
                    s = partners[col, p]
                    r = (x[s] - x[col]).norm()
                    if r <= r_abr:
                        dw = dz * ti.exp(-0.5 * (r / d) ** 2)          # eq. 14
                        wear_[s] += dw
                        dwear[s] += dw
                        for c in ti.static(range(NCLASS)):  # the class's component (static index)
                            if c == k:
                                wear_class[s][c] += dw
    return hits


@ti.kernel
def reframe(slots: ti.i32, x0: ti.template(), n0: ti.template(), normal: ti.template(), wear_: ti.template(),
            partners: ti.template(), npartners: ti.template(), frame_radius: float):
    """n = (n0 + grad_t w) / |...|: the least-squares tangential gradient of the wear over the partners
    within ``frame_radius``: (G + |t|^2/2 n0 n0^T) g = b with G = sum t t^T, b = sum (w_j - w_i) t, t the
    tangential offsets; fewer than two non-collinear partners leave n = n0."""
    for s in range(slots):
        a = n0[s]
        G = ti.Matrix.zero(float, 3, 3)
        sum2 = 0.0
        rhs = ti.Vector([0.0, 0.0, 0.0], dt=float)
        for p in range(ti.min(npartners[s], MAX_PARTNERS)):
            t = partners[s, p]
            r = x0[t] - x0[s]
            r -= r.dot(a) * a
            if t != s and r.norm() <= frame_radius:
                G += r.outer_product(r)
                sum2 += r.dot(r)
                rhs += (wear_[t] - wear_[s]) * r
        G += 0.5 * sum2 * a.outer_product(a)
        g = ti.Vector([0.0, 0.0, 0.0], dt=float)
        if sum2 > 0.0 and G.determinant() > 1e-3 * (sum2 / 3.0) ** 3:
            g = G.inverse() @ rhs
            g -= g.dot(a) * a
        normal[s] = (a + g).normalized()


@ti.kernel
def move_columns(n: ti.i32, slots: ti.i32, id_range: ti.i32, dyn: ti.template(), info: ti.template(),
                 x: ti.template(), n0: ti.template(), normal: ti.template(), dwear: ti.template(),
                 column_of: ti.template()):
    """Every column member moves down its slot's n0 by the slot's new wear and takes its normal."""
    for i in range(n):
        pid = info[i].id
        if pid < id_range:
            col = column_of[pid]
            if col >= 0:
                dyn[i].x -= dwear[col] * n0[col]
                info[i].normal = normal[col]
    for s in range(slots):
        x[s] -= dwear[s] * n0[s]
        dwear[s] = 0.0
