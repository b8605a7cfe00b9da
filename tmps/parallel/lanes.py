"""Spread a particle loop evenly over the CPU threads.

Taichi 1.7's CPU backend gives each thread one contiguous share of a
range-for's indices. Particles sorted by cell are ordered along x, so in a
dam break all the water (the rows with work) falls in the first share and
the second thread idles: a particle kernel ran no faster on two threads than
on one (measured: the neighbour search 141 ms on one, 147 ms on two, in the
peer tank). :func:`spread` maps the loop index to a particle index so that
each thread's share is every T-th block of ``BLOCK`` consecutive particles
(T threads): the work is shared, and each block stays contiguous in memory.
On CUDA (one "lane") it is the identity.
"""

import taichi as ti

from tmps import backend

#: particles per block handed round the threads
BLOCK = 64


@ti.func
def spread(k, n):
    """The particle index of loop index k in ``for k in range(n)``: a bijection of 0 .. n-1.

    With T lanes and nb whole blocks, the first floor(nb / T) T blocks are dealt round the
    lanes (share c of the loop gets blocks c, c + T, c + 2T, ...); the rest keep their place.
    """
    T = ti.static(backend.threads())  # lanes a CPU range-for is split over (1 on CUDA)
    i = k
    if ti.static(T > 1):
        b = k // BLOCK
        nbt = (n // BLOCK) // T * T
        if b < nbt:
            m = nbt // T
            i = ((b % m) * T + b // m) * BLOCK + k % BLOCK
    return i
