"""``compare --baseline``: only the user's algorithm runs, reported beside a campaign's shipped
compact runs, in a folder of its own (issue 28)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from grassland.app import algorithms, export
from grassland.app.cli import main
from grassland.app.store import Store
from tests.conftest import INSTANCES, ROOT

N5 = sorted(INSTANCES.glob("small-s500-n5-*.json"))[:2]
EXAMPLE = ROOT / "examples" / "my_algorithm.py"


def _gaps(path: Path) -> dict[tuple[str, str], str]:
    with path.open(encoding="utf-8") as fh:
        return {(r["Instance"], r["Algorithm"]): r["mean gap"] for r in csv.DictReader(fh)}


@pytest.fixture(autouse=True)
def _registry(monkeypatch):
    monkeypatch.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))


def test_thin_history_keeps_first_last_and_at_most_the_points():
    pts = [[e, e // 10] for e in range(1, 1001)]
    h = {"generations": [1, 2], "evaluations": pts, "seconds": [e / 1e3 for e in range(1000)]}
    t = export.thin_history(h, 24)
    assert len(t["evaluations"]) <= 24 and t["evaluations"][0] == pts[0]
    assert t["evaluations"][-1] == pts[-1] and len(t["seconds"]) == len(t["evaluations"])
    assert t["generations"] == [1, 2] and export.thin_history(None) is None


def test_compare_against_a_baseline_runs_only_the_new_algorithm(tmp_path, capsys):
    out = tmp_path / "results"
    base = ["--runs", "2", "--jobs", "1", "--out-dir", str(out), "--no-progress"]
    assert main(["compare", "--instances", *map(str, N5), "--name", "base", "--algorithms",
                 "greedy,coop-dp", *base]) == 0  # fmt: skip
    db = out / "campaign" / "runs.sqlite"
    shipped = out / "base" / export.COMPACT_NAME
    assert main(["export", "--db", str(db), "--compact", str(shipped)]) == 0
    assert "MB)" in capsys.readouterr().err
    with Store(db) as store:
        before = len(store.frame())
    # the baseline's instances, runs (2) and seed; its algorithms are not run again
    assert main(["compare", "--baseline", str(out / "base"), "--algorithms", str(EXAMPLE),
                 "--jobs", "1", "--out-dir", str(out), "--no-progress"]) == 0  # fmt: skip
    with Store(db) as store:
        assert len(store.frame()) == before + 2 * 2  # 2 instances x 2 runs of my_algorithm
    folder = out / "base+my_algorithm"
    mine, theirs = _gaps(folder / "tables" / "gaps.csv"), _gaps(out / "base" / "tables" /
                                                                "gaps.csv")  # fmt: skip
    assert {a for _, a in mine} == {"greedy", "coop-DP", "my_algorithm"}
    assert {k: v for k, v in mine.items() if k[1] != "my_algorithm"} == theirs
    assert (folder / "figures" / "performance_profile.png").is_file()
    assert (folder / "README.md").is_file() and (folder / "campaign.json").is_file()
    capsys.readouterr()
    assert main(["compare", "--baseline", str(out / "base"), "--algorithms", "greedy",
                 "--out-dir", str(out)]) == 2  # fmt: skip
    assert "ran in the baseline already" in capsys.readouterr().err
    assert main(["compare", "--baseline", str(tmp_path), "--algorithms", "greedy",
                 "--out-dir", str(out)]) == 2  # fmt: skip
    assert "holds no shipped runs" in capsys.readouterr().err
