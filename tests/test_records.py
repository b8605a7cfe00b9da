"""Benchmark records and the summary made from them (no benchmark runs here)."""

import json

from tmps import bench, cli
from tmps.io import records


def _write(tmp_path, name, title, rows):
    lines = ["What was run.", "", "| setting | wall s |", "|---|---|", *[f"| {a} | {b} |" for a, b in rows]]
    return records.write_record(name, title, lines, "cpu", tmp_path / "rec", tmp_path / "B.md")


def test_a_record_holds_what_reproduces_it_and_its_tables_as_data(tmp_path):
    path = _write(tmp_path, "speed", "Speed", [("defaults", "1.5"), ("lean", "0.9")])
    rec = json.loads(path.read_text())
    assert set(records.KEYS) <= set(rec) and rec["benchmark"] == "speed"
    assert rec["command"].startswith("tmps") and rec["arch"] == "cpu" and rec["date"].endswith("Z")
    assert rec["figures"] == [{"columns": ["setting", "wall s"], "rows": [["defaults", "1.5"], ["lean", "0.9"]]}]


def test_the_summary_is_made_anew_and_shows_only_the_latest_record(tmp_path):
    # a second run of a benchmark replaces its record, and the summary is rewritten, not appended:
    # the first run's row is gone, the other benchmark's record stays
    _write(tmp_path, "speed", "Speed", [("first run", "1.5")])
    _write(tmp_path, "grid", "Grid", [("dense", "3.0")])
    _write(tmp_path, "speed", "Speed", [("second run", "1.4")])
    text = (tmp_path / "B.md").read_text()
    assert "second run" in text and "first run" not in text and "dense" in text
    assert text.count("## Speed") == 1
    assert sorted(p.name for p in (tmp_path / "rec").iterdir()) == ["grid.json", "speed.json"]


def test_the_summary_shows_a_long_table_s_first_rows_and_says_how_many_more(tmp_path):
    # the summary is short; the record keeps every row
    n = records.BRIEF_ROWS + 7
    path = _write(tmp_path, "speed", "Speed", [(f"row {k}", "1.0") for k in range(n)])
    text = (tmp_path / "B.md").read_text()
    assert f"| row {records.BRIEF_ROWS - 1} |" in text and f"| row {records.BRIEF_ROWS} |" not in text
    assert "(7 more rows in `speed.json`)" in text
    assert len(json.loads(path.read_text())["figures"][0]["rows"]) == n


def test_the_committed_records_make_a_summary_under_the_layout_limit():
    # BENCHMARKS.md is generated from benchmarks/*.json; the layout check allows it 40 KB
    text = records.summary_text(records.read_records(records.RESULTS))
    assert len(text.encode()) < 40 * 1024
    assert "Speed against error" in text


def test_the_command_line_offers_every_benchmark():
    # the cli's choices are a literal (the lab is imported only when a benchmark runs)
    assert set(cli.BENCH_NAMES) == set(bench.NAMES)


def test_the_tradeoff_plot_names_the_pareto_front(tmp_path):
    # the rows no other row beats in both error and speed are the ones the plot names; a row
    # slower at a larger error is not among them
    from tmps.bench.tradeoff import pareto, replot

    rows = [dict(label="a", err=0.10, sim_per_hour=40.0), dict(label="b", err=0.12, sim_per_hour=50.0),
            dict(label="c", err=0.13, sim_per_hour=30.0), dict(label="d", err=0.08, sim_per_hour=10.0),
            dict(label="e", failed="stopped")]
    assert [r["label"] for r in pareto(rows, lambda r: r["sim_per_hour"])] == ["d", "a", "b"]
    # the plot is drawn again from the rows saved beside it, nothing run
    peer = [dict(r, spacing=0.01) for r in rows[:4]]
    db = [dict(label="a/d 12 (defaults)", err=0.11, wall=12.0)]
    (tmp_path / "p.json").write_text(json.dumps({"dam_break": db, "peer": peer}))
    assert replot(tmp_path / "p.png").stat().st_size > 10_000
