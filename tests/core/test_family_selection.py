"""The family selection table (``python -m benchmarks.scale select-table``, docs/families.md)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from benchmarks.scale import (
    read_select,
    seeds_markdown,
    seeds_table,
    select_instance,
    select_markdown,
    select_seeds,
    select_table,
)

ROOT = Path(__file__).resolve().parents[2]


def _frame() -> pd.DataFrame:
    """Two families: `paper` with one unproved instance, `seedcap` with a failed CHAPBILM run."""
    return pd.DataFrame(
        {
            "family": ["paper", "paper", "paper", "seedcap", "seedcap"],
            "instance": ["p1", "p2", "p3", "s1", "s2"],
            "n": [15, 15, 15, 14, 16],
            "greedy": [18, 20, 10, 8, 10],
            "chapbilm": [20, 19, 10, None, 10],
            "coop-dp": [20, 20, 10, 9, 10],
            "optimum": [20, 20, 12, 10, 10],
            "status": ["optimal", "optimal", "time_limit", "optimal", "optimal"],
        }
    )


def test_select_table_means_and_counts_by_hand() -> None:
    t = select_table(_frame()).set_index("family")
    assert list(t.index) == ["paper", "seedcap"]  # the frame's order, not sorted
    paper, seedcap = t.loc["paper"], t.loc["seedcap"]
    # paper: p3 is unproved and left out; gaps (20-18)/20 = 10 %, (20-20)/20 = 0 %
    assert paper["instances"] == 2 and paper["unproved"] == 1 and paper["mean_n"] == 15
    assert paper["gap_greedy_pct"] == pytest.approx(5.0)
    assert paper["gap_chapbilm_pct"] == pytest.approx(2.5)  # 0 % and 5 %
    assert paper["gap_coop-dp_pct"] == pytest.approx(0.0)
    assert (paper["chapbilm_beats_greedy"], paper["greedy_beats_chapbilm"]) == (1, 1)
    assert paper["coop_dp_optimal"] == 2
    # standard errors: gaps (10, 0) -> std 7.07, / sqrt(2) = 5; (0, 5) -> 2.5
    assert paper["sem_greedy_pct"] == pytest.approx(5.0)
    assert paper["sem_chapbilm_pct"] == pytest.approx(2.5)
    assert paper["sem_coop-dp_pct"] == pytest.approx(0.0)
    # seedcap: CHAPBILM found no plan on s1, a 100 % gap (not a dropped row)
    assert seedcap["instances"] == 2 and seedcap["mean_n"] == 15
    assert seedcap["gap_greedy_pct"] == pytest.approx(10.0)  # 20 % and 0 %
    assert seedcap["gap_chapbilm_pct"] == pytest.approx(50.0)  # 100 % and 0 %
    assert seedcap["gap_coop-dp_pct"] == pytest.approx(5.0)
    assert (seedcap["chapbilm_beats_greedy"], seedcap["greedy_beats_chapbilm"]) == (0, 1)
    assert seedcap["coop_dp_optimal"] == 1


def test_select_markdown_rows() -> None:
    md = select_markdown(_frame())
    assert "| paper (generator) | 2 | 15 | 5.00 | 2.50 | 0.00 | 1 | 1 | 2 |" in md
    assert "| seedcap | 2 | 15 | 10.00 | 50.00 | 5.00 | 0 | 1 | 1 |" in md
    assert "4 of 5 instances proven optimal; 1 unproved left out." in md
    assert "points: greedy 5.00-10.00, CHAPBILM 2.50-50.00, coop-dp 0.00-5.00." in md


def test_select_table_one_instance_has_no_standard_error() -> None:
    t = select_table(_frame().iloc[[0, 2]])  # paper: p1 proven, p3 unproved
    assert t.loc[0, "instances"] == 1 and t.loc[0, "gap_greedy_pct"] == pytest.approx(10.0)
    assert pd.isna(t.loc[0, "sem_greedy_pct"])


def test_select_table_refuses_a_foreign_frame() -> None:
    with pytest.raises(ValueError, match="missing column"):
        select_table(_frame().drop(columns=["optimum"]))


def test_docs_tables_are_the_committed_csvs() -> None:
    """docs/families.md's four selection tables (N = 15 and 12, then CHAPBILM over seeds at
    N = 15 and 12) are what ``select-table`` prints from the committed CSVs."""
    doc = (ROOT / "docs" / "families.md").read_text()
    part = doc.split("## The measurement that picked them", 1)[1].split("\n## Verdict", 1)[0]
    in_doc = [t.strip().splitlines() for t in re.findall(r"\n(?:\|.*\|\n)+", part)]
    bench = ROOT / "results" / "bench"
    printed = [
        select_markdown(read_select(bench / "families_select_n15.csv")),
        select_markdown(read_select(bench / "families_select_n12.csv")),
        seeds_markdown(pd.read_csv(bench / "families_select_n15_seeds.csv")),
        seeds_markdown(pd.read_csv(bench / "families_select_n12_seeds.csv")),
    ]
    assert len(in_doc) == len(printed)
    for table, text in zip(in_doc, printed, strict=True):
        lines = text.splitlines()
        assert table == lines[: len(table)]
        assert len(lines) == len(table) or lines[len(table)] == ""


@pytest.mark.parametrize("content", [None, "", "a,b\n1,2\n"])
def test_select_table_bad_input_is_one_message(tmp_path: Path, content: str | None) -> None:
    path = tmp_path / "select.csv"
    if content is not None:
        path.write_text(content)
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.scale", "select-table", str(path)],
        cwd=ROOT, capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert out.returncode != 0 and out.stdout == ""
    assert "Traceback" not in out.stderr and out.stderr.count("\n") == 1
    assert str(path) in out.stderr


def _seeds_frame() -> pd.DataFrame:
    """`paper`: two proven instances and one unproved, seeds 1 and 2; `seedcap`: one instance,
    seed 2 without a plan."""
    rows = [
        ("paper", "p1", 1, 20, 20, "optimal"), ("paper", "p1", 2, 18, 20, "optimal"),
        ("paper", "p2", 1, 9, 10, "optimal"), ("paper", "p2", 2, 10, 10, "optimal"),
        ("paper", "p3", 1, 1, 50, "time_limit"), ("paper", "p3", 2, 1, 50, "time_limit"),
        ("seedcap", "s1", 1, 10, 10, "optimal"), ("seedcap", "s1", 2, None, 10, "optimal"),
    ]  # fmt: skip
    cols = ["family", "instance", "seed", "restored", "optimum", "status"]
    frame = pd.DataFrame(rows, columns=cols)
    frame["algorithm"] = "chapbilm"
    return frame


def test_seeds_table_by_hand() -> None:
    t = seeds_table(_seeds_frame()).set_index("family")
    paper, seedcap = t.loc["paper"], t.loc["seedcap"]
    # paper, p3 left out: seed 1 gaps (0, 10) -> 5 %, seed 2 (10, 0) -> 5 %
    assert (paper["instances"], paper["seeds"]) == (2, 2)
    assert paper["mean_gap_pct"] == pytest.approx(5.0)
    assert paper["min_seed_gap_pct"] == pytest.approx(5.0)
    assert paper["max_seed_gap_pct"] == pytest.approx(5.0)
    assert paper["at_optimum"] == pytest.approx(0.5)
    # seedcap: seed 1 at the optimum, seed 2 no plan (100 %)
    assert seedcap["mean_gap_pct"] == pytest.approx(50.0)
    assert (seedcap["min_seed_gap_pct"], seedcap["max_seed_gap_pct"]) == (0.0, 100.0)
    assert seedcap["seed1_gap_pct"] == 0.0 and seedcap["at_optimum"] == pytest.approx(0.5)
    md = seeds_markdown(_seeds_frame())
    assert "| seedcap | 1 | 2 | 50.00 | 0.00 | 100.00 | 0.00 | 50 % |" in md
    assert "chapbilm mean gap %" in md


def test_seeds_table_refuses_a_select_csv() -> None:
    with pytest.raises(ValueError, match="missing column"):
        seeds_table(_frame())


def test_select_seeds_regenerates_and_checks_seed_1(tmp_path: Path) -> None:
    """``select-seeds`` regenerates the select CSV's instances by name and stops when the CSV's
    own run does not come back (greedy: deterministic and instant)."""
    from grassland.app import algorithms
    from grassland.core.evaluator import evaluate

    inst = select_instance("seedcap", 500, 6, 1)
    res = algorithms.run("greedy", inst, seed=1)
    assert res.tour is not None and res.sigma is not None
    restored = evaluate(inst, res.tour, res.sigma).restored
    row = {"family": "seedcap", "instance": inst.name, "n": inst.n, "greedy": restored,
           "chapbilm": restored, "coop-dp": restored, "optimum": restored + 2,
           "status": "optimal"}  # fmt: skip
    path, out = tmp_path / "select.csv", tmp_path / "seeds.csv"
    pd.DataFrame([row]).to_csv(path, index=False)
    got = select_seeds(path, out, (1, 2), algorithm="greedy")
    assert list(got["seed"]) == [1, 2] and list(got["restored"]) == [restored, restored]
    assert pd.read_csv(out).equals(got)
    t = seeds_table(got)
    assert t.loc[0, "mean_gap_pct"] == pytest.approx(100 * 2 / (restored + 2))

    pd.DataFrame([{**row, "greedy": restored + 1}]).to_csv(path, index=False)
    with pytest.raises(SystemExit, match="seed 1 restored"):
        select_seeds(path, out, (1,), algorithm="greedy")
    pd.DataFrame([{**row, "instance": "seedcap-s500-n7-i1"}]).to_csv(path, index=False)
    with pytest.raises(SystemExit, match="does not regenerate"):
        select_seeds(path, out, (1,), algorithm="greedy")
    with pytest.raises(SystemExit, match="unknown algorithm"):
        select_seeds(path, out, (1,), algorithm="no-such-method")


def test_references_table_counts_by_hand() -> None:
    """``references-table`` on the committed references: counts agree with the CSVs read plainly."""
    from benchmarks.scale import references_summary

    exact = ROOT / "results" / "exact"
    frame = references_summary(exact)
    assert len(frame) > 0
    for row in frame.to_dict("records"):
        csv = pd.read_csv(exact / f"{row['set']}.csv")
        part = csv[csv["instance"].str.contains(f"-n{row['N']}-")]
        assert row["instances"] == len(part)
        assert row["proven optimal"] == int((part["exact_status"] == "optimal").sum())


def test_docs_references_table_is_the_committed_csvs() -> None:
    """docs/families.md's table of certified references is what ``references-table`` prints."""
    from benchmarks.scale import references_markdown

    doc = (ROOT / "docs" / "families.md").read_text()
    part = doc.split("## Certified references", 1)[1].split("\n## ", 1)[0]
    tables = [t.strip() for t in re.findall(r"\n(?:\|.*\|\n)+", part)]
    assert references_markdown(ROOT / "results" / "exact").strip() in tables
