"""The particles' host I/O: what `Particles.load` and `append` put in is what `to_numpy` gives back.

Both directions are one kernel each over numpy arrays (a field's own ``from_numpy`` / ``to_numpy``
compiled a kernel for each field), so every array must land in its own field, row for row.
"""

import numpy as np
import pytest

from tmps.state import GATHERED, Kind, Particles


def _arrays(m, rng, first_id=0):
    return {"x": rng.normal(size=(m, 3)), "v": rng.normal(size=(m, 3)), "p": rng.normal(size=m),
            "kind": rng.integers(0, 4, m).astype(np.int32), "id": np.arange(first_id, first_id + m, dtype=np.int32),
            "normal": rng.normal(size=(m, 3)), "body": rng.integers(-1, 5, m).astype(np.int32),
            "offset": rng.normal(size=(m, 3))}


def test_load_append_and_to_numpy_round_trip(precision):
    rng = np.random.default_rng(3)
    a, b = _arrays(7, rng), _arrays(4, rng, first_id=7)
    p = Particles(16)
    try:
        p.load(a["x"], a["kind"], v=a["v"], normal=a["normal"], pressure=a["p"], ids=a["id"], body=a["body"],
               offset=a["offset"])
        p.append(b["x"], b["kind"], b["id"], v=b["v"], normal=b["normal"], body=b["body"], offset=b["offset"])
        got = p.to_numpy(GATHERED)
        assert p.n == 11 and all(len(got[k]) == 11 for k in GATHERED)
        # float fields hold the input rounded to the run's precision (exact in f64); the appended
        # particles start at rest in pressure (append takes no pressure)
        fdt = np.float64 if precision == "f64" else np.float32
        for k in ("x", "v", "normal", "offset"):
            assert got[k].dtype == fdt
            np.testing.assert_array_equal(got[k], np.concatenate([a[k], b[k]]).astype(fdt))
        np.testing.assert_array_equal(got["p"], np.concatenate([a["p"], np.zeros(4)]).astype(fdt))
        for k in ("kind", "id", "body"):
            assert got[k].dtype == np.int32
            np.testing.assert_array_equal(got[k], np.concatenate([a[k], b[k]]))
        # load zeroes the capacity past its particles (append then writes only its own slots)
        assert not p.dyn.x.to_numpy()[11:].any() and not p.info.kind.to_numpy()[11:].any()
        # a name outside the gathered set comes from its field's own to_numpy
        assert p.to_numpy(("cell",))["cell"].shape == (11,)
    finally:
        p.destroy()


def test_defaults_and_capacity():
    p = Particles(4)
    try:
        p.load(np.zeros((2, 3)), np.array([Kind.FLUID, Kind.WALL], np.int32))
        got = p.to_numpy(("id", "body", "v"))
        # ids default to 0 .. m-1, bodies to -1 (no gravel), velocities to rest
        assert got["id"].tolist() == [0, 1] and got["body"].tolist() == [-1, -1] and not got["v"].any()
        with pytest.raises(ValueError, match="exceed the capacity 4"):
            p.append(np.zeros((3, 3)), np.zeros(3, np.int32), np.arange(3))
        with pytest.raises(ValueError, match="exceed the capacity 4"):
            p.load(np.zeros((5, 3)), np.zeros(5, np.int32))
        p.load(np.zeros((0, 3)), np.zeros(0, np.int32))  # an empty set is allowed, and reads back empty
        assert p.n == 0 and p.to_numpy(("x",))["x"].shape == (0, 3)
    finally:
        p.destroy()


def test_struct_members_travel_through_one_table_and_back(precision):
    # `tmps.parallel.hostio` packs every member of a struct field (scalars, vectors, matrices; float and
    # int32) into one float64 table: read must equal each member's own to_numpy, and a write of
    # what was read must give back the same bits, with the rows past m set to the fill
    import taichi as ti

    from tmps.parallel import hostio

    S = ti.types.struct(c=ti.types.vector(3, float), k=ti.i32, m=ti.types.matrix(3, 3, float), s=float)
    fb = ti.FieldsBuilder()
    a = S.field(layout=ti.Layout.SOA)
    fb.dense(ti.i, 6).place(a)
    tree = fb.finalize()
    try:
        rng = np.random.default_rng(5)
        a.c.from_numpy(rng.normal(size=(6, 3)))
        a.k.from_numpy(rng.integers(-2**31, 2**31 - 1, 6).astype(np.int32))  # the int32 range's ends
        a.m.from_numpy(rng.normal(size=(6, 3, 3)))
        a.s.from_numpy(rng.normal(size=6))
        own = {name: getattr(a, name).to_numpy() for name in ("c", "k", "m", "s")}
        members = hostio.members(a)
        got = hostio.read(members, 4)
        for name, ref in own.items():
            assert got[name].dtype == ref.dtype and got[name].shape == (4, *ref.shape[1:])
            np.testing.assert_array_equal(got[name], ref[:4])
        none = hostio.read(members, 0)  # no kernel, the same types and shapes
        assert all(none[name].dtype == own[name].dtype and none[name].shape == (0, *own[name].shape[1:])
                   for name in own)
        hostio.write(members, got, 0, 4, 6, fill={"k": -1})
        for name, ref in own.items():
            back = getattr(a, name).to_numpy()
            np.testing.assert_array_equal(back[:4], ref[:4])
            assert (back[4:] == (-1 if name == "k" else 0)).all()
    finally:
        tree.destroy()
