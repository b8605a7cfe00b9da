"""A gravel feeder: gravel of several classes supplied at a volume rate (the paper's section 3).

The supply is a volume rate of gravel (``basis`` "solid": the gravel's own
volume, n d^3 per gravel of n solid particles; "bulk": the volume of the heap,
solid = bulk (1 - porosity)) shared among the classes by volume. The
schedule is deterministic: gravel k enters when the supplied volume
rate (t - t0) reaches the volume fed so far plus its own, and its class is
the one furthest behind its share (largest deficit share_c V - V_c in units
of the class's grain volume), so the shares hold to one grain at any time.
Entry points cycle through ``y_points``; each gravel gets a random
orientation from a seeded generator (the same seed feeds the same gravel).

A gravel is placed only where it keeps 0.9 d from walls and other gravel;
water closer than d to its particles is deleted (booked as carved). If the
spot is taken, the gravel waits for the next step (the schedule does not
skip it, so the rate catches up).
"""

from __future__ import annotations

import numpy as np

from tmps.solids import gravel as gravel_mod
from tmps.solids.gravel import BodySpec


class GravelFeeder:
    def __init__(self, rate: float, shares: dict, d: float, entry_x: float, y_points, z_of,
                 velocity=(0.0, 0.0, 0.0), t0: float = 0.0, seed: int = 0, basis: str = "solid",
                 porosity: float = 0.4, y_range=None):
        """``rate``: m^3/s on ``basis``; ``shares``: class -> volume share (sums to 1); ``z_of(cls)``:
        the centre height of a new gravel of that class; ``y_range``: (lo, hi) the centres are kept in
        (a class's half-extent plus d inside it, so a large gravel never overlaps a side wall)."""
        if basis not in ("solid", "bulk"):
            raise ValueError(f"feeder basis {basis!r}: expected 'solid' or 'bulk'")
        total = sum(shares.values())
        if abs(total - 1.0) > 1e-9:
            raise ValueError(f"feeder class shares sum to {total:g}, not 1")
        self.solid_rate = rate * (1.0 - porosity if basis == "bulk" else 1.0)
        self.classes = sorted(shares)
        self.shares = np.array([shares[c] for c in self.classes], float)
        self.offsets = {c: gravel_mod.class_offsets(c, d) for c in self.classes}
        self.grain = np.array([c * d ** 3 for c in self.classes])
        self.d, self.entry_x, self.y_points = d, float(entry_x), np.asarray(y_points, float)
        self.z_of, self.velocity, self.t0, self.seed = z_of, tuple(velocity), float(t0), int(seed)
        self.y_range = y_range
        self.fed_volume = np.zeros(len(self.classes))
        self.count = np.zeros(len(self.classes), np.int64)

    # ------------------------------------------------------------------ schedule
    def _next_class(self) -> int:
        target = self.shares * (self.fed_volume.sum() + 1e-30)
        deficit = (target - self.fed_volume) / self.grain
        # a class that has fed nothing yet goes by its share of the next grain
        return int(np.argmax(deficit + 1e-12 * self.shares))

    def peek(self, t: float):
        """The next gravel (a BodySpec) if it is due at time ``t``, else None."""
        k = self._next_class()
        if self.solid_rate * (t - self.t0) < self.fed_volume.sum() + self.grain[k]:
            return None
        n = int(self.count.sum())
        cls = self.classes[k]
        rng = np.random.default_rng([self.seed, n])
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        off = self.offsets[cls]
        y = self.y_points[n % len(self.y_points)]
        if self.y_range is not None:
            reach = np.abs(off).max() + 0.5 * self.d + self.d
            y = float(np.clip(y, self.y_range[0] + reach, self.y_range[1] - reach))
        return BodySpec(offsets=off, centre=(self.entry_x, y, float(self.z_of(cls))), cls=cls, q=tuple(q),
                        v=self.velocity)

    def commit(self, spec) -> None:
        k = self.classes.index(spec.cls)
        self.fed_volume[k] += self.grain[k]
        self.count[k] += 1

    # ------------------------------------------------------------------ books
    def summary(self) -> dict:
        total = self.fed_volume.sum()
        return {str(c): {"count": int(self.count[k]), "solid_volume": float(self.fed_volume[k]),
                         "share": float(self.fed_volume[k] / total) if total else 0.0}
                for k, c in enumerate(self.classes)}

    def state(self) -> dict:
        return {"fed_volume": self.fed_volume.tolist(), "count": self.count.tolist()}

    def load(self, state: dict) -> None:
        self.fed_volume = np.asarray(state["fed_volume"], float)
        self.count = np.asarray(state["count"], np.int64)
