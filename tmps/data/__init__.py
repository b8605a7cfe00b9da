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
