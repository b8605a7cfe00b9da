"""Exclusive prefix sum that runs on both the CPU and the CUDA backend.

Taichi 1.7's ``PrefixSumExecutor`` refuses ``ti.cpu``, so tmps has its own
three-pass blocked scan: per-block sums in parallel, a serial scan of the
(few) block sums, then each block writes its offsets in parallel.
``out[0..m]`` receives ``out[k] = sum(a[0..k-1])``; ``out[m]`` is the total.
"""


import taichi as ti

BLOCK = 256


def block_count(m: int) -> int:
    return (m + BLOCK - 1) // BLOCK


@ti.kernel
def _scan(a: ti.template(), m: ti.i32, out: ti.template(), sums: ti.template()):
    """The three passes in one kernel (each top-level loop is a task of its own, run in order):
    one kernel compiles once a field where three did, about 0.2 s less a simulation's start."""
    for b in range((m + BLOCK - 1) // BLOCK):  # 1: each block's sum, blocks in parallel
        s = 0
        for k in range(b * BLOCK, ti.min((b + 1) * BLOCK, m)):
            s += a[k]
        sums[b] = s
    ti.loop_config(serialize=True)
    for _ in range(1):  # 2: the block sums' exclusive scan, serial (a few hundred blocks)
        nb = (m + BLOCK - 1) // BLOCK
        acc = 0
        for k in range(nb):
            s = sums[k]
            sums[k] = acc
            acc += s
        sums[nb] = acc
    for b in range((m + BLOCK - 1) // BLOCK):  # 3: each block writes its offsets, in parallel
        acc = sums[b]
        for k in range(b * BLOCK, ti.min((b + 1) * BLOCK, m)):
            out[k] = acc
            acc += a[k]
    out[m] = sums[(m + BLOCK - 1) // BLOCK]


def exclusive_scan(a, m: int, out, sums) -> None:
    """Scan ``a[0..m)`` into ``out[0..m]``; ``sums`` needs ``block_count(m) + 1`` slots."""
    _scan(a, m, out, sums)
