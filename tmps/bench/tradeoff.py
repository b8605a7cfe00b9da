"""``tmps bench tradeoff``: speed against error over resolutions and solver settings (dam break)
and on the peer tank, a table and a plot with the peers' figures drawn in."""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

from tmps import backend
from tmps.app import runner, scene
from tmps.io.figures import figure, save_figure
from tmps.bench.common import record, select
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


def _numbered(ax, rows, y_of, prefix: str = "", style=lambda r: ("o", "C0")) -> None:
    """Each row a numbered point (``style(row)``: marker, colour); the numbers are keyed in the
    legend under the axes."""
    for k, r in enumerate(x for x in rows if "err" in x):
        x, y = 100 * r["err"], y_of(r)
        marker, colour = style(r)
        ax.plot(x, y, marker, color=colour, label=f"{k + 1}: {prefix}{r['label']}")
        ax.annotate(str(k + 1), (x, y), fontsize=8, xytext=(4, 3), textcoords="offset points")


def plot_tradeoff(rows_db, rows_peer, path) -> None:
    """Error on x, wall time on y: the dam-break sweep, and the peer tank with the peers drawn in."""
    fig = figure(figsize=(12, 8.5))
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    _numbered(ax1, rows_db, lambda r: r["wall"])
    ax1.set(xlabel="front RMS error vs Martin & Moyce (%)", ylabel="wall time (s)", yscale="log",
            title="dam break (a = 5.7 cm, quasi-2D, to T = 3.5):\nresolution and solver settings")
    _numbered(ax2, rows_peer, lambda r: 0.4 / r["sim_per_hour"] * 3600, "tmps, ",
              lambda r: ("o", "C0") if math.isclose(r["spacing"], PEER_SPACING) else ("^", "C9"))
    for k, (name, rate, err) in enumerate(PEERS):
        wall = 0.4 / rate * 3600
        if err is None:  # no error given: a line at its wall time
            ax2.axhline(wall, color=f"C{k + 1}", ls=":", lw=1.2, label=f"{name}: {rate} sim s/h, error not given")
        else:
            ax2.errorbar(100 * sum(err) / 2, wall, xerr=100 * (err[1] - err[0]) / 2, fmt="s", color=f"C{k + 1}",
                         label=f"{name}: {rate} sim s/h, front {100 * err[0]:.0f}-{100 * err[1]:.0f} % ahead")
    ax2.set(xlabel="front RMS error vs Martin & Moyce (%)", ylabel="wall time for 0.4 s simulated (s)",
            yscale="log", title="peer tank (0.4 s), 2 CPU threads: circles at the peer\ncase's d = 10 mm "
            "(54,000 water particles), triangles coarser")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=7, frameon=False)
    fig.tight_layout()
    save_figure(fig, path)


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
    # each --only string must match a row of one sweep or the other (checked before ti.init)
    tagged = [("dam break: " + r[0], "db", r) for r in TRADEOFF_DAM_BREAK] + [("peer: " + r[0], "peer", r)
                                                                             for r in TRADEOFF_PEER]
    keep = select(tagged, args.only, "tradeoff")
    db_rows = [r for _, tag, r in keep if tag == "db"]
    peer_rows = [r for _, tag, r in keep if tag == "peer"]
    backend.init(args.arch, "f64")
    sc = scene.load("dam_break")
    db = [_tradeoff_row(sc, "ci", label, {"numerics": num}, args.arch)
          for label, num in (db_rows[:2] if args.quick else db_rows)]
    peer = [] if args.quick else [_tradeoff_row(sc, "peer", label, over, args.arch) for label, over in peer_rows]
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
