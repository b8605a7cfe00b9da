"""``tmps bench tradeoff``: speed against error over resolutions and solver settings (dam break)
and on the peer tank, a table and a plot with the peers' figures drawn in."""

from __future__ import annotations

import json
import math
import sys
import tempfile
from pathlib import Path

from tmps import backend
from tmps.app import runner, scene
from tmps.io.figures import figure, save_figure
from tmps.bench.common import on_global_defaults, record, select
from tmps.bench.rows import PEER_SPACING, PEER_WATER, PEERS, TRADEOFF_DAM_BREAK, TRADEOFF_PEER
from tmps.errors import TmpsError
from tmps.io.atomic import write_json


def _tradeoff_row(sc, preset, label, over, arch="cpu"):
    """One ``tmps run`` of ``sc``'s ``preset`` with ``over`` (overrides by section): its speed and error."""
    with tempfile.TemporaryDirectory() as tmp:
        try:
            precision = over.get("numerics", {}).get("precision", backend.current()["precision"])
            if precision != backend.current()["precision"]:  # another precision: another process
                info = runner.run_apart(sc.name, preset, tmp, arch, over)
            else:
                cfg = sc.config(preset, [over, {"output": {"vtu": False}}])
                info = runner.run(sc, cfg, tmp)  # its progress bar, on a terminal
        except TmpsError as err:  # a setting that blows up is a result too
            print(f"tradeoff: {preset}, {label}: failed", file=sys.stderr, flush=True)
            return dict(label=label, failed=str(err).splitlines()[0][:90])
    s = info["summary"]
    row = dict(label=label, particles=info["particles"]["total"], water=info["particles"]["fluid"],
               spacing=info["config"]["numerics"]["spacing"], steps=info["steps"], wall=info["wall_s"],
               pps=info["particle_steps_per_s"], sim_per_hour=info["t"] / info["wall_s"] * 3600,
               cg=info["cg_iterations_mean"], err=s["front_rms_error_martin_moyce"], t=info["t"])
    print(f"tradeoff: {preset}, {label}: {row['steps']} steps in {row['wall']:.0f} s, front error "
          f"{100 * row['err']:.1f} %", file=sys.stderr, flush=True)  # an hour of rows: say each one
    return row


def short_label(label: str) -> str:
    """A row label cut for a plot: the settings' names shortened (the spacing kept)."""
    out = label
    for a, b in (("cg_compression ", "stop "), ("lean at ", "lean, "), (" (inviscid)", ""), ("surface_count", "count"),
                 ("(DFSPH's 0.01 %)", ""), ("nu = 0", "nu 0"), ("gradient_floor 0 (uncapped)", "uncapped")):
        out = out.replace(a, b)
    return " ".join(out.split())


def pareto(rows, y_of) -> list:
    """The rows no other row beats at once in error (lower) and in ``y_of`` (higher: speed)."""
    ok = sorted((r for r in rows if "err" in r), key=lambda r: (r["err"], -y_of(r)))
    front, best = [], -math.inf
    for r in ok:
        if y_of(r) > best:
            front.append(r)
            best = y_of(r)
    return front


def _panel(ax, rows, y_of, style, labelled, limits=None) -> None:
    """Every row a point (``style(row)``: marker, colour); the rows in ``labelled`` named beside it,
    the others grey, so the figure reads without a table. The names stack upward where points
    crowd, each joined to its point by a thin line."""
    named = {id(r) for r in labelled}
    for r in (x for x in rows if "err" in x):
        marker, colour = style(r)
        on = id(r) in named
        ax.plot(100 * r["err"], y_of(r), marker, color=colour if on else "0.75", ms=6 if on else 4, zorder=3 if on else 2)
    if limits:
        ax.set(**limits)
    pts = [(ax.transData.transform((100 * r["err"], y_of(r))), r) for r in labelled]
    pts.sort(key=lambda pr: pr[0][1])
    last = -1e9
    for (px, py), r in pts:
        ty = max(py, last + 11)  # pixels: a line of 7-point text
        last = ty
        ax.annotate(short_label(r["label"]), (100 * r["err"], y_of(r)), xytext=(10, ty - py), textcoords="offset pixels",
                    fontsize=7, ha="left", va="center", arrowprops=dict(arrowstyle="-", lw=0.5, color="0.5"))


def plot_tradeoff(rows_db, rows_peer, path) -> None:
    """Speed against error: the peer tank (simulated s per wall hour against the front error, the
    peers drawn in and named) and the dam break's resolutions and settings. The fastest row at
    each error (the Pareto front, of all rows and of those at the peer's spacing), the defaults and
    the resolutions are named beside their points; the other rows are grey."""
    rate = lambda r: r["sim_per_hour"]
    fig = figure(figsize=(13, 6.2))
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    ok = [r for r in rows_peer if "err" in r]
    defaults = [r for r in ok if "defaults" in r["label"]]
    own = [r for r in ok if math.isclose(r["spacing"], PEER_SPACING)]
    named = {id(r): r for r in pareto(ok, rate) + pareto(own, rate) + defaults}
    shown = [rate(r) for r in ok] + [p[1] for p in PEERS]
    limits = dict(xlim=(min(7.5, min(100 * r["err"] for r in ok) - 0.5), max(100 * r["err"] for r in ok) + 2.5),
                  ylim=(0.8 * min(shown), 1.5 * max(shown)), yscale="log")
    _panel(ax1, ok, rate, lambda r: ("o", "C0") if math.isclose(r["spacing"], PEER_SPACING) else ("^", "C2"),
           list(named.values()), limits)
    for k, (name, peer_rate, err) in enumerate(PEERS):
        colour = f"C{k + 3}"
        if err is None:  # no error given: a line at its rate, named on the line
            ax1.axhline(peer_rate, color=colour, ls=":", lw=1.2)
            ax1.text(0.99, peer_rate, f"{name}: {peer_rate} (error not given)", transform=ax1.get_yaxis_transform(),
                     ha="right", va="bottom", fontsize=7, color=colour)
        else:
            ax1.errorbar(100 * sum(err) / 2, peer_rate, xerr=100 * (err[1] - err[0]) / 2, fmt="s", color=colour, ms=7)
            ax1.annotate(f"{name}: {peer_rate}", (100 * sum(err) / 2, peer_rate), fontsize=8, color=colour,
                         xytext=(0, 8), textcoords="offset points", ha="center")
    ax1.set(xlabel="front RMS error against Martin & Moyce (%)", ylabel="simulated s per wall hour",
            title="peer tank, 0.4 s, 2 CPU threads: tmps at d = 10 mm (circles), coarser\n(triangles); the peers (square, dotted lines). Named: the fastest at each error")
    resolutions = [r for r in rows_db if "err" in r and ("defaults" in r["label"] or "," not in r["label"])]
    db_named = {id(r): r for r in pareto(rows_db, lambda r: -r["wall"]) + resolutions}
    _panel(ax2, rows_db, lambda r: r["wall"], lambda r: ("o", "C0"), list(db_named.values()), {"yscale": "log"})
    ax2.set(xlabel="front RMS error against Martin & Moyce (%)", ylabel="wall time (s)",
            title="dam break (a = 5.7 cm, quasi-2D, to T = 3.5):\nresolutions and solver settings")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    save_figure(fig, path)


def replot(path) -> Path:
    """Draw the plot anew from the rows a sweep saved beside it (``path`` with ``.json``)."""
    saved = json.loads(Path(path).with_suffix(".json").read_text())
    plot_tradeoff(saved["dam_break"], saved["peer"], Path(path))
    return Path(path)


def _peer_verdict(peer: list) -> list[str]:
    """Where tmps stands against the leading peer (SPlisHSPlasH's DFSPH): at the peer case's own
    spacing, and at an error no larger than the peer's upper bound at any spacing."""
    name, rate, (_, err_hi) = PEERS[0]
    ok = [r for r in peer if "err" in r]
    own = [r for r in ok if math.isclose(r["spacing"], PEER_SPACING)]
    within = [r for r in ok if r["err"] <= err_hi]
    out = []
    if not ok:  # --quick runs no peer row
        return out
    if own:
        r = max(own, key=lambda r: r["sim_per_hour"])
        e = min(own, key=lambda r: r["err"])
        out.append(f"At the peer case's spacing (d = {1e3 * PEER_SPACING:g} mm): the fastest tmps row {r['label']} runs "
                   f"{r['sim_per_hour']:.3g} simulated s per wall hour at {100 * r['err']:.1f} %, the most accurate "
                   f"{e['label']} {e['sim_per_hour']:.3g} at {100 * e['err']:.1f} %, against {name}'s {rate} at "
                   f"{100 * err_hi:.0f} % or less.")
    if within:
        r = max(within, key=lambda r: r["sim_per_hour"])
        out.append(f"At a front error of {100 * err_hi:.0f} % or less at any spacing: the fastest tmps row {r['label']} "
                   f"({r['water']} water particles) runs {r['sim_per_hour']:.3g} simulated s per wall hour at "
                   f"{100 * r['err']:.1f} %, {r['sim_per_hour'] / rate:.2f}x {name}'s rate, with "
                   f"{r['water'] / PEER_WATER:.2g} of its {PEER_WATER} water particles.")
    else:
        out.append(f"No tmps row reaches a front error of {100 * err_hi:.0f} % or less.")
    return out


def bench_tradeoff(args) -> None:
    """Speed against error: the dam break over resolutions and solver settings, and the peer tank,
    as a table and a plot (``docs/speed_vs_error.png``) with the peers' figures drawn in."""
    if getattr(args, "replot", False):  # the saved rows drawn again, nothing run
        print(f"replotted: {replot(args.plot or 'docs/speed_vs_error.png')}")
        return
    # each --only string must match a row of one sweep or the other (checked before ti.init)
    tagged = [("dam break: " + r[0], "db", r) for r in TRADEOFF_DAM_BREAK] + [("peer: " + r[0], "peer", r)
                                                                             for r in TRADEOFF_PEER]
    keep = select(tagged, args.only, "tradeoff")
    db_rows = [r for _, tag, r in keep if tag == "db"]
    peer_rows = [r for _, tag, r in keep if tag == "peer"]
    backend.init(args.arch, "f64")
    sc = scene.load("dam_break")
    db = [_tradeoff_row(sc, "ci", label, on_global_defaults({"numerics": num}, sc.module), args.arch)
          for label, num in (db_rows[:2] if args.quick else db_rows)]
    peer = [] if args.quick else [_tradeoff_row(sc, "peer", label, on_global_defaults(over, sc.module), args.arch)
                                  for label, over in peer_rows]
    # a partial sweep must not overwrite the full sweep's plot in docs/
    out = Path(args.plot or ("runs/bench/speed_vs_error.png" if args.only else "docs/speed_vs_error.png"))
    write_json(out.with_suffix(".json"), {"dam_break": db, "peer": peer, "peers": PEERS})
    plot_tradeoff(db, peer, out)
    head = ("| case | setting | particles (water) | steps | wall s | particle-steps/s | sim s per wall h | mean CG it | "
            "front RMS err vs M&M |")
    lines = [f"Error on x, wall time on y: `{out}` (its numbers in `{out.with_suffix('.json')}`). Dam break: "
             "the `ci` physics (a = 5.7 cm, quasi-2D) to T = 3.5; peer tank: `dam_break --preset peer`, 0.4 s, at the "
             "peer case's spacing d = 10 mm and, for a comparison at equal error, coarser ones. "
             "f64 unless the setting says f32 (that one in a process of its own); wall time includes kernel "
             "compilation.", "", head, "|---|---|---|---|---|---|---|---|---|"]
    for case, rows in (("dam break", db), ("peer tank", peer)):
        for r in rows:
            if "failed" in r:
                lines.append(f"| {case} | {r['label']} | failed: {r['failed'].replace('|', '/')} |||||||")
                continue
            lines.append(f"| {case} | {r['label']} | {r['particles']} ({r['water']}) | {r['steps']} | {r['wall']:.1f} | "
                         f"{r['pps']:.3g} | {r['sim_per_hour']:.3g} | {r['cg']:.1f} | {100 * r['err']:.1f} % |")
    lines += ["", "The peers on the peer tank (the speed issue's table, same kind of machine, 2 threads):", "",
              "| solver | sim s per wall h | front error |", "|---|---|---|"]
    for name, rate, err in PEERS:
        e = "not given" if err is None else f"{100 * err[0]:.0f}-{100 * err[1]:.0f} % ahead"
        lines.append(f"| {name} | {rate} | {e} |")
    lines += ["", *_peer_verdict(peer)]
    record(args, "tradeoff", "Speed against error", lines)
