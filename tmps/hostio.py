"""Host reads and writes of a struct field's members, one kernel each way.

A field's own ``to_numpy`` / ``from_numpy`` compiles a kernel for that field, and every simulation
owns its fields, so a struct of twenty members read at each frame cost twenty kernel compilations
a simulation. Here every member travels in one float64 table, a column per scalar component
(vectors by component, matrices row by row): exact for the float32 and float64 members and for
int32 ones (|k| < 2^53), so a read then a write gives back the same bits.
"""

import numpy as np
import taichi as ti


def _shape(f) -> tuple:
    """A member's element shape: () for a scalar, (n,) for a vector, (n, m) for a matrix."""
    return () if not hasattr(f, "n") else ((f.n,) if f.ndim == 1 else (f.n, f.m))


def columns(struct) -> tuple[tuple, int]:
    """((name, first column, element shape) of each member, in the struct's order), table width."""
    out, col = [], 0
    for name in struct.keys:
        shape = _shape(getattr(struct, name))
        out.append((name, col, shape))
        col += int(np.prod(shape, dtype=int))
    return tuple(out), col


def _components(struct) -> tuple:
    """(member, column, element index) of every scalar component: () for a scalar, (a,) for a
    vector's, (a, b) for a matrix's (row by row)."""
    return tuple((name, col + k, idx) for name, col, shape in columns(struct)[0]
                 for k, idx in enumerate(np.ndindex(*shape)))


@ti.kernel
def _copy(n: ti.i32, struct: ti.template(), table: ti.types.ndarray(), pack: ti.template()):
    """Slots 0 .. n-1: the members into the table (``pack``), or the table into the members."""
    for i in range(n):
        for name, col, idx in ti.static(_components(struct)):
            f = ti.static(getattr(struct, name))
            if ti.static(pack and len(idx) == 0):
                table[i, col] = ti.cast(f[i], ti.f64)
            elif ti.static(pack):
                table[i, col] = ti.cast(f[i][idx], ti.f64)
            elif ti.static(len(idx) == 0):
                f[i] = ti.cast(table[i, col], f.dtype)
            else:
                f[i][idx] = ti.cast(table[i, col], f.dtype)


def read(struct, n: int) -> dict[str, np.ndarray]:
    """Slots 0 .. n-1 of every member, by name, each in its own numpy type and shape (what the
    member's ``to_numpy()[:n]`` gives); no kernel runs for n = 0."""
    cols, width = columns(struct)
    table = np.zeros((max(n, 1), width))
    if n:
        _copy(n, struct, table, True)
    out = {}
    for name, col, shape in cols:
        k = int(np.prod(shape, dtype=int))
        dtype = ti.lang.util.to_numpy_type(getattr(struct, name).dtype)
        out[name] = table[:n, col:col + k].reshape(n, *shape).astype(dtype)
    return out


def write(struct, arrays: dict, m: int, capacity: int, fill: dict | None = None) -> None:
    """Slots 0 .. m-1 of every member from ``arrays`` (by name, each of shape (m, *element)), and
    slots m .. capacity-1 set to ``fill[name]`` (0 for a member it does not name)."""
    cols, width = columns(struct)
    table = np.zeros((capacity, width))
    for name, col, shape in cols:
        k = int(np.prod(shape, dtype=int))
        table[:m, col:col + k] = np.asarray(arrays[name]).reshape(m, k)
        table[m:, col:col + k] = (fill or {}).get(name, 0)
    _copy(capacity, struct, table, False)
