"""``tmps bench interleave``: chosen rows stepped in turn in one process (the one furthest behind in
simulated time next), so a noisy host slows them alike: their speeds against one another where
runs in sequence cannot resolve 10 %."""

from __future__ import annotations

import sys
import time

import numpy as np
import taichi as ti

from tmps import backend
from tmps.app import scene
from tmps.app.runner import land, next_time
from tmps.bench.common import on_global_defaults, record, select
from tmps.bench.rows import INTERLEAVE_CHANNEL, INTERLEAVE_CHANNEL_T, TRADEOFF_PEER
from tmps.errors import TmpsError
from tmps.simulation import Simulation


def interleave(sc, preset: str, rows, t_end: float, progress=None) -> list[dict]:
    """Step one simulation per row in turn in one process, always the one furthest behind in
    simulated time, to ``t_end``: a slow or noisy host then slows every row alike, where runs in
    sequence each meet their own stretch of it. Returns per row its stepping wall time and the
    simulated time it covers (the steps after the first, which compiles or loads the row's kernels
    for its own fields; the measurements between steps left out), steps, mean CG iterations,
    list builds a step and the
    scene's summary of its series and the series itself, sampled and ended as ``tmps run``
    does (a row at the first step at or past each series time, the last steps landing on
    ``t_end``), so a row takes its run's steps.

    Each simulation owns its fields (its SNode trees), so stepping them in turn gives each the
    state it would reach alone (``tests/test_agree.py`` checks that bit for bit)."""
    live = []
    try:
        for label, over in rows:
            cfg = sc.config(preset, [over, {"output": {"vtu": False}}])
            layout = sc.build(cfg)
            sim = Simulation(cfg, layout)
            live.append(dict(label=label, sim=sim, cfg=cfg, layout=layout, wall=0.0, t_timed=0.0, steps=0, cg=0,
                             series=[sc.measure(sim)], next=cfg.output.series_interval))
        going = list(live)
        eps = 1e-9 * max(1.0, t_end)
        while going:
            r = min(going, key=lambda r: r["sim"].t)
            land(r["sim"], t_end)
            ti.sync()
            t0 = time.perf_counter()
            try:
                info = r["sim"].advance()
            except TmpsError as err:  # a setting that blows up is a result too
                r["failed"] = str(err).splitlines()[0][:90]
                going.remove(r)
                continue
            ti.sync()
            if r["steps"] > 0:  # the first step compiles (or loads) this row's kernels: not timed
                r["wall"] += time.perf_counter() - t0
                r["t_timed"] += info["dt"]
            r["steps"] += 1
            r["cg"] += info["cg_iterations"]
            if r["sim"].t >= r["next"] - eps:
                r["series"].append(sc.measure(r["sim"]))
                r["next"] = next_time(r["next"], r["cfg"].output.series_interval, r["sim"].t, eps)
            if r["sim"].t >= t_end - eps:
                going.remove(r)
            if progress is not None:
                progress(min(x["sim"].t for x in live))
        out = []
        for r in live:
            row = dict(label=r["label"], steps=r["steps"], wall=r["wall"], t=r["sim"].t, t_timed=r["t_timed"],
                       builds=r["sim"].neighbors.builds / max(r["steps"], 1), cg=r["cg"] / max(r["steps"], 1))
            if "failed" in r:
                row["failed"] = r["failed"]
            else:
                row["series"] = {k: np.array([m[k] for m in r["series"]]) for k in r["series"][0]}
                row["summary"] = sc.summarize(row["series"], r["cfg"], r["layout"])
            out.append(row)
        return out
    finally:
        for r in live:
            r["sim"].destroy()


def bench_interleave(args) -> None:
    """The peer tank's ``tmps bench tradeoff`` rows chosen by ``--only``, or the channel's
    :data:`INTERLEAVE_CHANNEL` rows, stepped in turn in one process (:func:`interleave`): their
    speeds against one another on a noisy host."""
    if not args.only:
        raise TmpsError("tmps bench interleave needs --only TEXT (the peer rows of `tmps bench tradeoff` or the "
                        "'channel ci' or 'channel paper' rows to step in turn; each simulation holds its particles in memory at once)")
    channel = all(o.lstrip("=").lower().startswith("channel") for o in args.only)
    rows = select(INTERLEAVE_CHANNEL if channel else TRADEOFF_PEER, args.only,
                  "channel interleave" if channel else "peer tradeoff")
    if not channel:
        rows = [(label, on_global_defaults(over, scene.load("dam_break").module)) for label, over in rows]
    for label, over in rows:
        if over.get("numerics", {}).get("precision", "f64") != "f64":
            raise TmpsError(f"tmps bench interleave: row {label!r} runs in another precision, which needs a "
                            f"process of its own (ti.init fixes it); leave it out")
    presets = {"paper" if label.startswith("channel paper") else "ci" for label, _ in rows} if channel else set()
    if len(presets) > 1:
        raise TmpsError("tmps bench interleave: the 'channel ci' and 'channel paper' rows run different presets; "
                        "choose rows of one")
    backend.init(args.arch, "f64")
    if channel:
        return _interleave_channel(args, rows, presets.pop())
    sc = scene.load("dam_break")
    t_end = 0.05 if args.quick else sc.config("peer").run.t_end
    res = interleave(sc, "peer", rows, t_end, _progress_lines(t_end))
    lines = [f"The peer tank (`dam_break --preset peer`) to t = {t_end:g} s, f64, one simulation per row stepped in "
             "turn in one process (the one furthest behind in simulated time next), so the host's noise falls on "
             "every row alike. Wall time: the steps alone after each row's first, which compiles or loads its kernels "
             "(no output).", "",
             *_interleave_table(res, ["front RMS err vs M&M"],
                                lambda r: [f"{100 * r['summary']['front_rms_error_martin_moyce']:.1f} %"])]
    record(args, "interleave", "Settings stepped in turn", lines)


def _interleave_table(res, heads: list, cells) -> list:
    """The table of :func:`interleave`'s rows: the speed columns, then the scene's own (``heads``,
    ``cells(row)``), then the speed against the first row that ran through."""
    base = next((r for r in res if "failed" not in r), None)
    cols = ["setting", "steps", "stepping wall s", "ms a step", "sim s per wall h", "mean CG it", "builds a step",
            *heads, "speed against the first row"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in res:
        if "failed" in r:
            lines.append(f"| {r['label']} | failed at t = {r['t']:.3f} s: {r['failed'].replace('|', '/')} "
                         + "|" * (len(cols) - 1))
            continue
        row = [r["label"], str(r["steps"]), f"{r['wall']:.1f}", f"{1e3 * r['wall'] / max(r['steps'] - 1, 1):.0f}",
               f"{r['t_timed'] / r['wall'] * 3600:.3g}", f"{r['cg']:.1f}", f"{r['builds']:.2f}", *cells(r),
               f"{(r['t_timed'] / r['wall']) / (base['t_timed'] / base['wall']):.2f}x"]
        lines.append("| " + " | ".join(row) + " |")
    return lines


def _progress_lines(t_end: float):
    """A progress callback for :func:`interleave`: one line every hundredth of a simulated second
    (an interleaved run takes minutes)."""
    shown = [0.0]

    def progress(t):
        if t >= shown[0] + 0.01:
            shown[0] = t
            print(f"interleave: t = {t:.2f} of {t_end:g} s", file=sys.stderr, flush=True)

    return progress


def _interleave_channel(args, rows, preset: str) -> None:
    sc = scene.load("channel")
    t_end = min(0.05, INTERLEAVE_CHANNEL_T[preset]) if args.quick else INTERLEAVE_CHANNEL_T[preset]
    res = interleave(sc, preset, rows, t_end, _progress_lines(t_end))
    if preset == "ci":
        head = ("The channel's `ci` preset (gravel fed, erodible bed) to t = {t:g} s, f64, one simulation per row "
                "stepped in turn in one process (the one furthest behind in simulated time next). Wall time: the steps "
                "alone after each row's first (no output). Q and depth: the scene's summary, after its 0.2 s spin-up.")
        heads = ["Q error", "depth vs Manning"]
        cells = lambda r: [f"{100 * r['summary']['discharge_error']:+.2f} %",
                           f"{100 * (r['summary']['depth_measured'] / r['summary']['depth_normal_manning'] - 1):+.2f} %"]
    else:
        t_run = sc.config("paper").run.t_end
        head = ("The channel's `paper` preset (the paper's 10.3 m x 0.9 m channel, gravel fed, erodible bed) from its "
                "start at normal flow to t = {t:g} s, f64, one simulation per row stepped in turn in one process. Wall "
                f"time: the steps alone after each row's first (no output); projected: its {t_run:g} s at that rate.")
        heads = [f"projected {t_run:g} s (h)"]
        cells = lambda r: [f"{r['wall'] / r['t_timed'] * t_run / 3600:.2f}"]
    lines = [head.format(t=t_end), "", *_interleave_table(res, heads, cells)]
    record(args, "interleave_channel", "Settings stepped in turn: the channel", lines)
