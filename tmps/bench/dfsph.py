"""``tmps bench dfsph``: SPlisHSPlasH's DFSPH and tmps's rows on the peer tank, each a whole run in a
child process, taken in turn."""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tmps.app import scene
from tmps.io.figures import figure, save_figure
from tmps.app.runner import run_apart
from tmps.bench import peers
from tmps.bench.common import on_global_defaults, record, select, version
from tmps.bench.rows import DFSPH_ROWS, DFSPH_TMPS, PEERS, TRADEOFF_PEER
from tmps.errors import TmpsError
from tmps.io.atomic import write_json


def _run_tmps_child(label: str, over: dict, work: Path) -> dict:
    """One whole ``tmps run dam_break --preset peer`` of a row in a child process (as a user runs it,
    :func:`tmps.app.runner.run_apart`): the child's wall time and its run.json's figures."""
    t0 = time.perf_counter()
    try:
        info = run_apart("dam_break", "peer", work, "cpu", over)
    except TmpsError as err:
        return {"label": label, "solver": "tmps", "failed": str(err).splitlines()[-1][:120]}
    return {"label": label, "solver": "tmps", "steps": info["steps"], "wall_s": time.perf_counter() - t0,
            "stepping_s": info["wall_split_s"]["steps"], "t": info["t"], "summary": info["summary"]}


def _dfsph_row(label: str, nu: float, dt_max: float, cfg, sc, work: Path) -> dict:
    """One SPlisHSPlasH run (:func:`tmps.bench.peers.run_dfsph`) and its front scored as tmps scores its own."""
    try:
        res = peers.run_dfsph(cfg, nu, dt_max, work)
    except TmpsError as err:
        return {"label": label, "solver": "dfsph", "failed": str(err).splitlines()[0][:120]}
    a, g = cfg.scene.column_width, float(np.linalg.norm(cfg.physics.gravity))
    t = np.r_[0.0, res["series"]["t"]]
    z = np.r_[a, res["series"]["front"]]
    series = {"T": t * np.sqrt(2 * g / a), "Z": z / a, "outside": np.zeros(len(t), int)}  # the scene's own series
    return {"label": label, "solver": "dfsph", "steps": res["steps"], "wall_s": res["wall_s"],
            "stepping_s": res["stepping_s"], "t": res["t_end"], "vmax": res["vmax"], "own_log": res["own_log"],
            "water": res.get("water"), "corner": res.get("corner"),
            "summary": sc.summarize(series, cfg, None)}


def bench_dfsph(args) -> None:
    """SPlisHSPlasH's DFSPH (:data:`DFSPH_ROWS`) and tmps's rows (:data:`DFSPH_TMPS`, or those
    ``--only`` names) on the peer tank, each a whole run in its own child process, taken in turn
    ``--repeat`` times, so both solvers meet the same hour of the host. Needs ``pip install
    pysplishsplash``; tmps's rows run as ``tmps run`` does (their kernels from the offline cache)."""
    if args.repeat < 1:
        raise TmpsError(f"tmps bench dfsph: --repeat {args.repeat}: allowed 1 or more rounds")
    peers.find_wheel()  # before any run: a clear error when it is missing
    sc = scene.load("dam_break")
    t_end = 0.05 if args.quick else None
    cfg = sc.config("peer", [{"run": {"t_end": t_end}}] if t_end else None)
    ours = [(label, on_global_defaults(over, sc.module))
            for label, over in select(TRADEOFF_PEER, args.only or DFSPH_TMPS, "peer tradeoff")]
    if t_end:
        ours = [(label, {**over, "run": {"t_end": t_end}}) for label, over in ours]
    turn = []  # ours and SPlisHSPlasH's alternating, so neither solver takes a stretch of the hour alone
    for i in range(max(len(ours), len(DFSPH_ROWS))):
        turn += [("tmps", ours[i])] if i < len(ours) else []
        turn += [("dfsph", DFSPH_ROWS[i])] if i < len(DFSPH_ROWS) else []
    res = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            for i, (who, row) in enumerate(turn):
                print(f"dfsph bench: round {k + 1}/{args.repeat}, {who}: {row[0]}", file=sys.stderr, flush=True)
                work = Path(tmp) / f"{who}_{k}_{i}"
                res.append(_run_tmps_child(*row, work) if who == "tmps" else _dfsph_row(*row, cfg, sc, work))
    cols = ["solver, setting", "steps", "process wall s", "sim s per wall h (process)", "stepping s",
            "sim s per wall h (stepping)", "front RMS err vs M&M", "lead in T", "surge speed ratio"]
    lines = [f"The peer tank (`dam_break --preset peer`, 54,000 water particles) to t = {cfg.run.t_end:g} s. Each row "
             "a whole run in a child process (tmps: `tmps run`, f64, kernels from the offline cache, no particle "
             "files; SPlisHSPlasH: `pysplishsplash` "
             f"{version('pysplishsplash')}, {os.environ.get('OMP_NUM_THREADS', '2')} OpenMP threads), the rows taken "
             f"in turn, {args.repeat} rounds. Process wall: the child from start to exit (imports, scene build, "
             "compilation or kernel loading, every step); stepping: the steps after the first. SPlisHSPlasH's "
             "scene: the project's shared peer scene (`../shared/peers/dam_break_peer_dfsph.json`: volume-map walls, "
             "a fixed 1 ms step, Standard viscosity 0.01 m^2/s; `tmps/bench/peers.py`). Both fronts are scored "
             "alike: the farthest water within 1.5 d of the floor, plus d/2.", "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in res:
        if "failed" in r:
            lines.append(f"| {r['label']} | failed: {r['failed'].replace('|', '/')} " + "|" * (len(cols) - 1))
            continue
        s = r["summary"]
        lines.append("| " + " | ".join([
            r["label"], str(r["steps"]), f"{r['wall_s']:.1f}", f"{r['t'] / r['wall_s'] * 3600:.3g}",
            f"{r['stepping_s']:.1f}", f"{r['t'] / r['stepping_s'] * 3600:.3g}",
            f"{100 * s['front_rms_error_martin_moyce']:.1f} %", f"{s['front_lead_T']:+.3f}",
            f"{s['front_speed_ratio']:.3f}"]) + " |")
    lines += ["", *speedup_table(res, args.repeat, len(turn))]
    out = Path(args.plot or ("runs/bench/dfsph.png" if args.quick else "docs/dfsph_same_host.png"))
    write_json(out.with_suffix(".json"), {"rows": res, "issue_peer": PEERS[0]})
    plot_dfsph(res, out)
    lines += ["", f"Error on x, rate on y: `{out}` (its numbers in `{out.with_suffix('.json')}`, with SPlisHSPlasH's "
              "own closing averages of each run: mean step, solver iterations, stage times)."]
    record(args, "dfsph", "The peer on this host: SPlisHSPlasH's DFSPH in turn with tmps", lines)


def speedup_table(res: list, rounds: int, per_round: int) -> list[str]:
    """Each tmps row's whole-process speed-up over SPlisHSPlasH's (first) row of the same round (the
    two run minutes apart, so the host's drift between rounds cancels), per round and the median
    over the rounds; a failed run gives no ratio for its round."""
    cells: dict[str, list] = {}
    for k in range(rounds):
        chunk = res[k * per_round:(k + 1) * per_round]
        peer = next((r for r in chunk if r["solver"] == "dfsph" and "failed" not in r), None)
        for r in chunk:
            if r["solver"] == "dfsph":
                continue
            ok = peer is not None and "failed" not in r
            cells.setdefault(r["label"], []).append(peer["wall_s"] / r["wall_s"] if ok else None)
    head = "| tmps row: DFSPH's process wall / its own, same round | " + " | ".join(
        f"round {k + 1}" for k in range(rounds)) + " | median |"
    out = ["Speed-up over SPlisHSPlasH's DFSPH, whole process, round by round:", "", head,
           "|" + "---|" * (rounds + 2)]
    for label, ratios in cells.items():
        got = [x for x in ratios if x is not None]
        med = f"{np.median(got):.2f}x" if got else "-"
        out.append(f"| {label} | " + " | ".join("-" if x is None else f"{x:.2f}x" for x in ratios) + f" | {med} |")
    return out


def plot_dfsph(res: list, path) -> None:
    """``tmps bench dfsph``'s rows, front error on x and simulated seconds per wall hour on y, one
    point a run, with the issue's DFSPH figure (measured in another hour) drawn in."""
    fig = figure(figsize=(7.5, 5.6))
    ax = fig.add_subplot()
    labels = list(dict.fromkeys(r["label"] for r in res))
    for k, label in enumerate(labels):
        runs = [r for r in res if r["label"] == label and "failed" not in r]
        if not runs:
            continue
        dfsph = runs[0]["solver"] == "dfsph"
        ax.plot([100 * r["summary"]["front_rms_error_martin_moyce"] for r in runs],
                [r["t"] / r["wall_s"] * 3600 for r in runs], "s" if dfsph else "o", color=f"C{k}", ms=7,
                label=("" if dfsph else "tmps, ") + label)
    name, rate, err = PEERS[0]
    ax.errorbar(100 * sum(err) / 2, rate, xerr=100 * (err[1] - err[0]) / 2, fmt="s", mfc="none", color="black",
                ms=8, label=f"{name} in the speed issue's table (another hour, settings not given): {rate} sim s/h, "
                            f"front {100 * err[0]:.0f}-{100 * err[1]:.0f} % ahead")
    ax.set(xlabel="front RMS error vs Martin & Moyce (%)", ylabel="simulated s per wall hour (whole process)",
           title="peer tank (54,000 water particles, 0.4 s), 2 CPU threads:\nSPlisHSPlasH and tmps taken in turn")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=7, frameon=False)
    fig.tight_layout()
    save_figure(fig, path)
