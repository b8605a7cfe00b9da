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
