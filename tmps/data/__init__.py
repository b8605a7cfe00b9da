"""Reference data shipped with tmps (copied from the project's shared/data with their headers)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def load_csv(name: str) -> dict[str, np.ndarray]:
    """A reference CSV (``#`` header lines skipped) as named float columns; empty cells are NaN."""
    lines = [ln for ln in (HERE / name).read_text().splitlines() if ln and not ln.startswith("#")]
    cols = lines[0].split(",")
    rows = [ln.split(",") for ln in lines[1:]]
    return {c: np.array([float(r[k]) if k < len(r) and r[k] else np.nan for r in rows])
            for k, c in enumerate(cols)}


def martin_moyce_front() -> tuple[np.ndarray, np.ndarray]:
    """Martin & Moyce (1952) Table 2, n^2 = 2: T = t sqrt(2g/a), Z = z/a."""
    d = load_csv("martin_moyce1952_n2eq2_front_table2.csv")
    return d["T"], d["Z"]


def koshizuka_oka_front() -> tuple[np.ndarray, np.ndarray]:
    d = load_csv("koshizuka_oka1996_mps_front.csv")
    return d["T"], d["Z"]


#: Lobovsky et al. (2014), H = 300 mm: the water-level probes' x (m from the upstream wall) and the
#: columns TNL-SPH compares against (its postprocessing's reference curves)
LOBOVSKY_PROBES = {"H1": (0.300, "H1_x300_f2"), "H2": (0.865, "H2_x865_f3"), "H3": (1.114, "H3_x1114_f3"),
                   "H4": (1.3625, "H4_x1362_f4")}


def lobovsky_sensor2() -> dict[str, np.ndarray]:
    """Lobovsky et al. (2014) H = 300 mm, sensor 2 (15 mm above the floor, downstream wall): the
    ensemble's 2.5 %, median and 97.5 % pressure, p* = p / (rho g H), against t* = t sqrt(g / H)."""
    d = load_csv("lobovsky2014_H300_sensor2_percentiles.csv")
    return {"t": d["t_star"], "p2.5": d["p_star_p2.5"], "median": d["p_star_median"], "p97.5": d["p_star_p97.5"]}


def lobovsky_levels() -> dict[str, np.ndarray]:
    """Lobovsky et al. (2014) H = 300 mm water levels h* = h / H at the four probes against t*."""
    d = load_csv("lobovsky2014_H300_water_levels.csv")
    return {"t": d["t_star"], **{k: d[col] for k, (_, col) in LOBOVSKY_PROBES.items()}}
