"""``compare --baseline paper`` end to end (issue 28): a plain-Python plugin runs alone, on the
paper campaign's 30 instances with its 30 runs and seed, and is reported beside the shipped runs
of the 12 built-ins (``results/paper/runs.csv.gz``), which are not run again and give the same
per-instance gaps and the same verdicts as the committed paper campaign."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest

from grassland.app import algorithms, export
from grassland.app.cli import main
from grassland.app.store import Store
from tests.conftest import ROOT

PAPER = ROOT / "results" / "paper"
EXAMPLE = ROOT / "examples" / "my_algorithm.py"

pytestmark = [
    pytest.mark.slow,  # 900 runs of the plugin, each in its own process, and the full report
    pytest.mark.skipif(not (PAPER / export.COMPACT_NAME).is_file(),
                       reason="the paper campaign's runs are not shipped in this checkout"),
]  # fmt: skip


def _gaps(path: Path) -> dict[tuple[str, str], tuple[str, str]]:
    with path.open(encoding="utf-8") as fh:
        return {(r["Instance"], r["Algorithm"]): (r["mean gap"], r["best gap"])
                for r in csv.DictReader(fh)}  # fmt: skip


def _verdicts(claims_md: str) -> list[str]:
    rows = re.findall(r"^\| (\d) +\|[^|]+\| \*\*([a-z ]+)\*\*", claims_md, flags=re.M)
    return [v for _, v in rows]


@pytest.fixture(autouse=True)
def _registry(monkeypatch):
    monkeypatch.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))


def test_a_plugin_against_the_shipped_paper_runs(tmp_path: Path) -> None:
    out = tmp_path / "results"
    assert main(["compare", "--baseline", "paper", "--algorithms", str(EXAMPLE),
                 "--out-dir", str(out), "--no-progress"]) == 0  # fmt: skip
    with Store(out / "campaign" / "runs.sqlite") as store:
        ran = store.frame()
    assert set(ran["algorithm"]) == {"my_algorithm"} and len(ran) == 30 * 30
    shipped = json.loads((PAPER / "campaign.json").read_text())
    assert set(ran["instance"]) == set(shipped["instances"])
    folder = out / "paper+my_algorithm"
    mine, theirs = _gaps(folder / "tables" / "gaps.csv"), _gaps(PAPER / "tables" / "gaps.csv")
    assert {k: v for k, v in mine.items() if k[1] != "my_algorithm"} == theirs
    assert sum(a == "my_algorithm" and i != "mean" for i, a in mine) == 30
    # the 12 built-ins are all there: every claim is tested, as on the committed paper page
    assert _verdicts((folder / "claims.md").read_text()) == \
        _verdicts((PAPER / "claims.md").read_text())  # fmt: skip
    assert "not tested" not in (folder / "claims.md").read_text()
    assert json.loads((folder / "campaign.json").read_text())["baseline"] == "paper"
    readme = (folder / "README.md").read_text()
    figures = set(re.findall(r"\]\((figures/[^)\s]+\.png)\)", readme))
    assert "figures/performance_profile.png" in figures
    assert all((folder / f).is_file() for f in figures)
