"""The verdicts of every committed ``claims.md`` follow from the tables committed next to it.

Each verdict is recomputed here from the CSV tables alone (``tables/wilcoxon``,
``tables/improvement``, ``tables/paths``) with the rules ``claims.md`` states, independently of
:mod:`grassland.app.report.claims`, and compared with the verdicts the page shows: its summary
table and the per-comparison rows of claims 1, 2 and 5.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest

from grassland.app.report.stats import ALPHA
from tests.conftest import ROOT

CAMPAIGNS = sorted(p.parent for p in (ROOT / "results").glob("*/claims.md"))
NONCOOPERATIVE = ("HA-PBILM", "HA-PBIL", "HA-ILS", "OR-Tools-PBILM", "OR-Tools-PBIL",
                  "OR-Tools-ILS")  # fmt: skip
MRELS_PAIRS = ("CHAPBILM vs CHAPBIL", "HA-PBILM vs HA-PBIL", "OR-Tools-PBILM vs OR-Tools-PBIL")
EXCEPTED = "without 500x500 and 900x900"


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _all_none_some(oks: list[bool]) -> str:
    if oks and all(oks):
        return "holds"
    if oks and not any(oks):
        return "fails"
    return "mixed"


def _beats(rows: dict[str, dict[str, str]], scopes: list[str], overall: str) -> str:
    """'A beats B' from the Wilcoxon rows of one comparison: ahead on average in every scope and
    the joint test significant after Holm (holds), ahead in none (fails), else mixed."""
    if any(s not in rows for s in scopes) or not scopes:
        return "mixed"
    ahead = [float(rows[s]["mean diff"]) > 0 for s in scopes]
    if not any(ahead):
        return "fails"
    joint = rows.get(overall)
    if joint is None:
        return "mixed"
    ok = float(joint["p Holm"]) < ALPHA and float(joint["mean diff"]) > 0
    return "holds" if all(ahead) and ok else "mixed"


def recompute(tables: Path) -> tuple[dict[str, str], dict[tuple[str, str], str]]:
    """(claim name -> verdict, (claim number, row label) -> verdict) from the CSV tables."""
    from grassland.app import paper_numbers
    from grassland.app.report.names import label

    w: dict[str, dict[str, dict[str, str]]] = {}
    for r in _rows(tables / "wilcoxon.csv"):
        w.setdefault(r["Comparison"], {})[r["Scope"]] = r
    imp = _rows(tables / "improvement.csv")
    scopes = [r["Scenario"] for r in imp if r["Source"] == "ours"]
    claims: dict[str, str] = {}
    rows: dict[tuple[str, str], str] = {}
    if "CHAPBILM vs CHAILS" in w:
        one = {r: _beats(w[f"CHAPBILM vs {r}"], scopes, "all")
               for r in NONCOOPERATIVE if f"CHAPBILM vs {r}" in w}  # fmt: skip
        rows.update({("1", r): v for r, v in one.items()})
        claims["CHAPBILM beats each noncooperative variant in every scenario"] = _combine(one)
        two = {k: _beats(w[k], scopes, "all") for k in MRELS_PAIRS if k in w}
        rows.update({("2", k): v for k, v in two.items()})
        claims["MRELS improves PBIL"] = _combine(two)
        judged = [s for s in scopes if s not in ("500x500", "900x900")]
        claims["CHAPBILM beats CHAILS except at 500 and 900"] = _beats(
            w["CHAPBILM vs CHAILS"], judged, EXCEPTED
        )
    paths: dict[str, dict[str, str]] = {}
    for r in _rows(tables / "paths.csv"):
        paths.setdefault(r["Scenario"], {})[r["Path"]] = r["restored"]
    wins = [int(p["optimal"]) > int(p["shortest"]) for p in paths.values()
            if p.get("optimal") and p.get("shortest")]  # fmt: skip
    claims["The best path is not the shortest"] = _all_none_some(wins)
    if "CHAPBILM vs CHAILS" in w:
        ours = {r["Scenario"]: r for r in imp if r["Source"] == "ours"}
        five = {}
        for rival, by_side in paper_numbers.IMPROVEMENT.items():
            col = label(rival)
            if col not in imp[0]:
                continue
            oks = []
            for side, pv in by_side.items():
                cell = ours.get(f"{side}x{side}", {}).get(col, "")
                if cell in ("", "nan"):
                    continue
                ov = float(cell)
                oks.append(pv * ov > 0 and 0.5 <= ov / pv <= 2.0)
            five[col] = _all_none_some(oks)
        rows.update({("5", r): v for r, v in five.items()})
        claims["Its improvement percentages (sizes within a factor 2)"] = _combine(five)
    return claims, rows


def _combine(verdicts: dict[str, str]) -> str:
    v = list(verdicts.values())
    if v and all(x == "holds" for x in v):
        return "holds"
    if v and all(x == "fails" for x in v):
        return "fails"
    return "mixed"


def shown(claims_md: str) -> tuple[dict[str, str], dict[tuple[str, str], str]]:
    """The verdicts ``claims.md`` shows: its summary, and the rows of sections 1, 2 and 5."""
    summary = dict(re.findall(r"^\| \d +\| (.+?) +\| \*\*(\w+)\*\* \|$", claims_md, re.M))
    rows: dict[tuple[str, str], str] = {}
    section = ""
    for line in claims_md.splitlines():
        m = re.match(r"## (\d)\. ", line)
        if line.startswith("## "):
            section = m.group(1) if m else ""
            continue
        m = re.fullmatch(r"\| (.+?) +\|.*\| \*\*(\w+)\*\* +\|", line)
        if m and section in ("1", "2", "5"):
            rows[(section, m.group(1))] = m.group(2)
    return summary, rows


@pytest.mark.parametrize("folder", CAMPAIGNS, ids=[p.name for p in CAMPAIGNS])
def test_committed_claims_follow_from_their_tables(folder: Path) -> None:
    summary, rows = shown((folder / "claims.md").read_text())
    claims, expected_rows = recompute(folder / "tables")
    assert len(summary) == 5 and set(claims) == set(summary)
    assert summary == claims
    assert rows == expected_rows


def test_the_paper_campaign_is_committed() -> None:
    assert ROOT / "results" / "paper" in CAMPAIGNS


def test_the_recomputation_notices_a_changed_table(tmp_path: Path) -> None:
    """Not vacuous: flipping one scenario of one comparison changes the recomputed verdict."""
    src = ROOT / "results" / "paper" / "tables"
    for name in ("wilcoxon.csv", "improvement.csv", "paths.csv"):
        (tmp_path / name).write_text((src / name).read_text())
    before, _ = recompute(tmp_path)
    rows = _rows(tmp_path / "wilcoxon.csv")
    for r in rows:
        if r["Comparison"] == "CHAPBILM vs CHAILS" and r["Scope"] == "600x600":
            r["mean diff"] = str(-abs(float(r["mean diff"])) - 1.0)
    with (tmp_path / "wilcoxon.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    after, _ = recompute(tmp_path)
    claim = "CHAPBILM beats CHAILS except at 500 and 900"
    assert before[claim] == "holds" and after[claim] == "mixed"


@pytest.mark.parametrize("folder", CAMPAIGNS, ids=[p.name for p in CAMPAIGNS])
def test_the_unseen_benchmark_reads_the_verdicts_the_page_shows(folder: Path) -> None:
    """``benchmarks.readings unseen`` compares verdicts it parses from two claims.md pages: its
    parser must find every verdict this module finds, and the same ones."""
    from benchmarks.readings import CLAIM_KEYS, claim_verdicts

    text = (folder / "claims.md").read_text()
    summary, rows = shown(text)
    parsed = claim_verdicts(text)
    names = list(summary)  # the summary lists the claims in order 1-5
    assert {(CLAIM_KEYS[i], ""): v for i, v in enumerate(summary.values())} == {
        k: v for k, v in parsed.items() if k[1] == ""
    }
    number = {"noncooperative": "1", "mrels": "2", "improvement": "5"}
    assert {(number[k], row): v for (k, row), v in parsed.items() if row} == rows
    assert len(names) == 5
