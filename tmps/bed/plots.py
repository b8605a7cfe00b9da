"""Wear figures from a run's ``bed/`` files alone (the paper's Figs. 4-7), for ``tmps report``.

- ``bed_plan.png`` (Fig. 4): plan map of the final wear depth;
- ``bed_section.png`` (Fig. 5): the cross-section of the bed surface (wear depth against the
  spanwise coordinate, averaged over a streamwise window) at several output times;
- ``bed_classes.png`` (Fig. 6): plan maps of the wear by gravel class;
- ``bed_impulse.png`` (Fig. 7): mean impulse per impact of each class against its diameter.

The plan coordinates are the slots' initial positions (x streamwise, y spanwise in the
scenes' frames); depths are in millimetres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tmps.bed.abrasion import CLASS_INDEX
from tmps.errors import TmpsError
from tmps.solids.gravel import nominal_diameter
from tmps.bed.mesh import faces
from tmps.io.figures import figure, save_figure


def load(run_dir) -> tuple[list, dict | None]:
    """([(t, state), ...] of the frames in time order, the final state or None)."""
    folder = Path(run_dir) / "bed"
    frames, final = [], None
    for path in sorted(folder.glob("*.npz")):
        with np.load(path) as z:
            state = {k: z[k] for k in z.files}
        if path.stem == "final":
            final = state
        else:
            frames.append((float(state["t"]), state))
    return frames, final


def _plan(fig, ax, state, values, title, top=None):
    x0 = state["x0"]
    tri = faces(state["uv"])
    mm = 1e3 * values
    top = float(mm.max()) if top is None else top
    art = ax.tripcolor(x0[:, 0], x0[:, 1], tri, mm, shading="gouraud", cmap="viridis", vmin=0.0,
                       vmax=max(top, 1e-12))
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.colorbar(art, ax=ax, label="wear depth (mm)", shrink=0.8)


def section(state, d: float, window=None):
    """(y, mean wear) of the slots in the streamwise window (x0 within [lo, hi]; all by default),
    averaged over bins of one spacing ``d`` in y."""
    x0, w = state["x0"], state["wear"]
    keep = np.ones(len(w), bool) if window is None else (x0[:, 0] >= window[0]) & (x0[:, 0] <= window[1])
    if not keep.any():
        raise TmpsError(f"bed section: no bed particle in the window x = {window[0]} .. {window[1]} m")
    y = x0[keep, 1]
    k = np.round((y - y.min()) / d).astype(int)
    ysum, wsum, cnt = (np.bincount(k, weights=v) for v in (y, w[keep], np.ones(keep.sum())))
    has = cnt > 0
    return ysum[has] / cnt[has], wsum[has] / cnt[has]


def rate_lines(meta: dict, bed: dict, d: float) -> list[str]:
    """The erosion rate per represented hour: the run's simulated time t stands for t F of the real
    flow (``abrasion.time_factor`` F), so a wear w is w / (t F) of it."""
    ab = meta.get("config", {}).get("abrasion", {})
    t, factor = float(meta.get("t", 0.0)), float(ab.get("time_factor", 0.0))
    if not (t > 0 and factor > 0):
        return []
    hours = t * factor / 3600.0
    wear = np.asarray(bed["wear"], float)
    return [f"Represented time: {t:.4g} s x F = {factor:g} is {hours:.3g} h (model `{ab.get('model', 'impulse')}`); "
            f"erosion rate: mean {1e3 * wear.mean() / hours:.3g} mm/h over the bed, deepest point "
            f"{1e3 * wear.max() / hours:.3g} mm/h.", ""]


def figures(run_dir, meta, window=None) -> list[str]:
    """Draw Figs. 4-7 into ``run_dir``; return report.md lines (with a per-class table)."""
    root = Path(run_dir)
    frames, final = load(root)
    if final is None and not frames:
        return []
    last = final if final is not None else frames[-1][1]
    d = float(meta["config"]["numerics"]["spacing"])
    names = [str(n) for n in last["class_names"]]
    lines = ["## Bed wear", ""]

    ext = np.ptp(last["x0"][:, :2], axis=0)
    aspect = float(ext[1] / ext[0]) if ext[0] > 0 else 1.0  # width / length of the bed in plan
    long = aspect < 0.5
    plan_size = (9.6, max(2.2, 7.5 * aspect + 1.4)) if long else (6.4, 4.8)
    fig = figure(figsize=plan_size)
    ax = fig.subplots()
    _plan(fig, ax, last, last["wear"], f"wear depth at t = {float(last['t']):.3g} s")
    fig.tight_layout()
    save_figure(fig, root / "bed_plan.png")

    fig = figure(figsize=(6.4, 4.0))
    ax = fig.subplots()
    history = frames or [(float(last["t"]), last)]  # a run's bed files, or at least its final bed
    picks = history if len(history) <= 6 else [history[i] for i in np.linspace(0, len(history) - 1, 6).astype(int)]
    for t, st in picks:
        y, w = section(st, d, window)
        ax.plot(y, -1e3 * w, label=f"t = {t:.3g} s")
    where = "the whole bed" if window is None else f"x = {window[0]:g} .. {window[1]:g} m"
    ax.set_title(f"bed section, mean over {where}", fontsize=9)
    ax.set_xlabel("y (m)")
    ax.set_ylabel("bed change (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, root / "bed_section.png")

    fig = figure(figsize=(9.6, 4 * (plan_size[1] - 0.4)) if long else (9.6, 7.2))
    axes = (fig.subplots(4, 1) if long else fig.subplots(2, 2)).ravel()
    top = float(1e3 * last["wear_class"].max())
    for ax, (cls, k) in zip(axes, CLASS_INDEX.items()):
        _plan(fig, ax, last, last["wear_class"][:, k], f"class {cls} ({nominal_diameter(cls, d) * 100:.2f} cm)", top)
    fig.tight_layout()
    save_figure(fig, root / "bed_classes.png")

    impacts, impulse = last["class_impacts"], last["class_impulse"]
    contacts = last["class_contacts"] if "class_contacts" in last else np.zeros_like(impacts)  # older bed files
    fig = figure(figsize=(5.6, 4.0))
    ax = fig.subplots()
    diam = [nominal_diameter(c, d) * 100 for c in CLASS_INDEX]
    for count, label in ((contacts, "per collision (first touch to the end of its rebound)"),
                         (impacts, "per step of contact")):
        if count.any():
            ax.plot(diam, [impulse[k] / count[k] if count[k] else np.nan for k in CLASS_INDEX.values()], "o-",
                    label=label)
    ax.set_xlabel("gravel diameter (cm)")
    ax.set_ylabel("mean impulse on the bed (kg m/s)")
    ax.grid(alpha=0.3)
    if ax.get_lines():  # a bed no gravel touched has no curve to name
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, root / "bed_impulse.png")

    vol = float(last["wear"].sum() * d * d)
    lines += ["![wear depth](bed_plan.png)", "", "![bed section](bed_section.png)", "",
              "![wear by class](bed_classes.png)", "", "![mean impulse per class](bed_impulse.png)", "",
              f"Worn volume {vol * 1e6:.4g} cm^3 (sum of wear x d^2), deepest {1e3 * last['wear'].max():.4g} mm "
              f"({last['wear'].max() / d:.3g} d) at x0 = {np.round(last['x0'][int(np.argmax(last['wear']))], 4).tolist()}"
              f" m, {int(last['impacts'].sum())} collisions on the bed.", "", *rate_lines(meta, last, d),
              "Steps count the steps of contact, collisions the paper's collisions (eq. 13's events: from the "
              "first touch to the end of the rebound; each wears the bed once).",
              "",
              "| class | diameter (cm) | steps of contact | collisions | mean impulse per step / per collision (kg m/s) | "
              "worn volume (cm^3) | share of wear |",
              "|---|---|---|---|---|---|---|"]
    for k, name in enumerate(names):
        n, m = int(impacts[k]), int(contacts[k])
        v = float(last["wear_class"][:, k].sum() * d * d)
        if not n and not v:
            continue
        diam_cm = f"{nominal_diameter(int(name), d) * 100:.2f}" if name.isdigit() else "-"
        lines.append(f"| {name} | {diam_cm} | {n} | {m} | {impulse[k] / n if n else 0:.4g} / "
                     f"{impulse[k] / m if m else 0:.4g} | {v * 1e6:.4g} | {v / vol if vol > 0 else 0:.1%} |")
    lines.append("")
    return lines
