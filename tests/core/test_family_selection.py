"""The family selection table (``python -m benchmarks.scale select-table``, docs/families.md)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from benchmarks.scale import read_select, select_markdown, select_table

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


def test_docs_table_is_the_committed_csv() -> None:
    """docs/families.md's N = 15 table is what select-table prints from the committed CSV."""
    doc = (ROOT / "docs" / "families.md").read_text()
    part = doc.split("Mean gap to the optimum (%), N = 15", 1)[1]
    table = re.search(r"\n(\|.*\|\n)+", part)
    assert table is not None
    in_doc = table.group(0).strip().splitlines()
    csv = ROOT / "results" / "bench" / "families_select_n15.csv"
    printed = select_markdown(read_select(csv)).splitlines()
    assert in_doc == printed[: len(in_doc)] and printed[len(in_doc)] == ""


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
