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
def _block_sums(a: ti.template(), m: ti.i32, sums: ti.template()):
    for b in range((m + BLOCK - 1) // BLOCK):
        s = 0
        for k in range(b * BLOCK, ti.min((b + 1) * BLOCK, m)):
            s += a[k]
        sums[b] = s


@ti.kernel
def _scan_sums(nb: ti.i32, sums: ti.template()):
    ti.loop_config(serialize=True)
    for b in range(1):
        acc = 0
        for k in range(nb):
            s = sums[k]
            sums[k] = acc
            acc += s
        sums[nb] = acc


@ti.kernel
def _write(a: ti.template(), m: ti.i32, sums: ti.template(), out: ti.template()):
    for b in range((m + BLOCK - 1) // BLOCK):
        acc = sums[b]
        for k in range(b * BLOCK, ti.min((b + 1) * BLOCK, m)):
            out[k] = acc
            acc += a[k]
    out[m] = sums[(m + BLOCK - 1) // BLOCK]


def exclusive_scan(a, m: int, out, sums) -> None:
    """Scan ``a[0..m)`` into ``out[0..m]``; ``sums`` needs ``block_count(m) + 1`` slots."""
    nb = block_count(m)
    _block_sums(a, m, sums)
    _scan_sums(nb, sums)
    _write(a, m, sums, out)
