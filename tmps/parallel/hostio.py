"""Host reads and writes of named fields, one kernel for both ways.

A field's own ``to_numpy`` / ``from_numpy`` compiles a kernel for that field, and every simulation
owns its fields, so the particles' eleven arrays and a gravel's twenty members read at each frame
cost a kernel compilation each, a simulation. Here the fields of a ``members`` tuple ((name,
field) pairs, a struct's by :func:`members`) travel in one float64 table, a column per scalar
component (vectors by component, matrices row by row): exact for float32, float64 and int32
(|k| < 2^53), so a read then a write gives back the same bits. Keep a ``members`` tuple for the
object's life: it is the kernel's template key.
"""

import numpy as np
import taichi as ti


def members(struct) -> tuple:
    """A struct field's members as (name, field) pairs, in the struct's order."""
    return tuple((name, getattr(struct, name)) for name in struct.keys)


def _shape(f) -> tuple:
    """A field's element shape: () for a scalar, (n,) for a vector, (n, m) for a matrix."""
    return () if not hasattr(f, "n") else ((f.n,) if f.ndim == 1 else (f.n, f.m))


def columns(fields: tuple) -> tuple[tuple, int]:
    """((name, first column, element shape) of each field, in order), the table's width."""
    out, col = [], 0
    for name, f in fields:
        shape = _shape(f)
        out.append((name, col, shape))
        col += int(np.prod(shape, dtype=int))
    return tuple(out), col


def _components(fields: tuple) -> tuple:
    """(field, column, element index) of every scalar component: () for a scalar, (a,) for a
    vector's, (a, b) for a matrix's (row by row)."""
    return tuple((f, col + k, idx) for (_, f), (_, col, shape) in zip(fields, columns(fields)[0])
                 for k, idx in enumerate(np.ndindex(*shape)))


@ti.kernel
def _copy(start: ti.i32, n: ti.i32, fields: ti.template(), table: ti.types.ndarray(), pack: ti.template()):
    """Table rows 0 .. n-1 and slots start .. start+n-1: the fields into the table (``pack``), or
    the table into the fields."""
    for k in range(n):
        i = start + k
        for f, col, idx in ti.static(_components(fields)):
            if ti.static(pack and len(idx) == 0):
                table[k, col] = ti.cast(f[i], ti.f64)
            elif ti.static(pack):
                table[k, col] = ti.cast(f[i][idx], ti.f64)
            elif ti.static(len(idx) == 0):
                f[i] = ti.cast(table[k, col], f.dtype)
            else:
                f[i][idx] = ti.cast(table[k, col], f.dtype)


def read(fields: tuple, n: int) -> dict[str, np.ndarray]:
    """Slots 0 .. n-1 of every field, by name, each in its own numpy type and shape (what the
    field's ``to_numpy()[:n]`` gives); no kernel runs for n = 0."""
    cols, width = columns(fields)
    table = np.zeros((max(n, 1), width))
    if n:
        _copy(0, n, fields, table, True)
    out = {}
    for (name, f), (_, col, shape) in zip(fields, cols):
        k = int(np.prod(shape, dtype=int))
        out[name] = table[:n, col:col + k].reshape(n, *shape).astype(ti.lang.util.to_numpy_type(f.dtype))
    return out


def write(fields: tuple, arrays: dict, start: int, m: int, end: int, fill: dict | None = None) -> None:
    """Slots start .. start+m-1 of every field from ``arrays`` (by name, each of shape (m,
    *element)), and slots start+m .. end-1 set to ``fill[name]`` (0 for a field it does not name)."""
    cols, width = columns(fields)
    table = np.zeros((end - start, width))
    for name, col, shape in cols:
        k = int(np.prod(shape, dtype=int))
        table[:m, col:col + k] = np.asarray(arrays[name]).reshape(m, k)
        table[m:, col:col + k] = (fill or {}).get(name, 0)
    if end > start:
        _copy(start, end - start, fields, table, False)
