"""Two reports from one store are byte-identical (tables, figures, README, claims), whatever
order the store received its runs in; and the claims' verdicts follow from the tables."""

from __future__ import annotations

from pathlib import Path

import pytest

from grassland.app import algorithms, campaign, report
from grassland.app.records import RunRecord
from grassland.app.report import write
from grassland.app.store import Store
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES, ROOT

NAMES = ["chapbilm", "chapbil", "chails", "ha-pbilm", "ha-pbil", "ortools-pbilm",
         "ortools-pbil", "greedy", "coop-dp"]  # fmt: skip


@pytest.fixture(scope="module")
def mini(tmp_path_factory):
    """One run store of a small campaign: N = 5, three scenarios (one instance each), two runs."""
    insts = [read_instance(INSTANCES / f"small-s{s}-n5-i1.json") for s in (500, 700, 1000)]
    params = {n: {"generations": 4} for n in NAMES if n not in ("greedy", "coop-dp")}
    tasks = campaign.plan_tasks(insts, [algorithms.get(n) for n in NAMES], 2, 7, params)
    db = tmp_path_factory.mktemp("mini") / "runs.sqlite"
    with Store(db) as store:
        campaign.run_campaign(tasks, store, progress=False)
        records = store.records()
    return insts, db, records


def _write(insts, frame, out: Path) -> dict[str, bytes]:
    c = report.load_campaign(frame, insts, ROOT / "results" / "exact", name="mini",
                             algorithms=NAMES, n_runs=2, campaign_seed=7)  # fmt: skip
    write.write_campaign(c, out)
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def first(mini, tmp_path_factory):
    insts, db, _ = mini
    with Store(db) as store:
        return _write(insts, store.frame(), tmp_path_factory.mktemp("a"))


def _tables_and_claims(insts, frame) -> dict[str, str]:
    """What the report writes apart from the figures, as text (cheap: no matplotlib)."""
    from grassland.app.report.claims import Claims
    from grassland.app.report.render import to_csv, to_latex, to_markdown
    from grassland.app.report.tables import build_tables

    c = report.load_campaign(frame, insts, ROOT / "results" / "exact", name="mini",
                             algorithms=NAMES, n_runs=2, campaign_seed=7)  # fmt: skip
    out = {"claims.md": Claims(c).markdown()}
    for t in build_tables(c):
        if t.name != "timings":
            for ext, f in (("md", to_markdown), ("csv", to_csv), ("tex", to_latex)):
                out[f"tables/{t.name}.{ext}"] = f(t)
    return out


def test_two_reports_from_one_store_are_byte_identical(mini, first, tmp_path):
    insts, db, records = mini
    with Store(db) as store:
        second = _write(insts, store.frame(), tmp_path / "b")
    assert "claims.md" in first and "figures/critical_difference.pdf" in first
    assert "tables/wilcoxon.csv" in first and "tables/fixed_budget.md" in first
    assert set(first) == set(second)
    for name in first:
        if not name.startswith("tables/timings."):  # run times: the one file that holds them
            assert first[name] == second[name], name
    # the same runs received in the opposite order (as --jobs 2 may store them): same text
    other = tmp_path / "reversed.sqlite"
    with Store(other) as store:
        for rec in reversed(records):
            store.add(rec)
        third = _tables_and_claims(insts, store.frame())
    for name, text in third.items():
        assert first[name] == text.encode(), name


def test_timings_are_kept_apart(first):
    for name, data in first.items():
        if name.endswith((".md", ".csv", ".tex")) and "timings" not in name:
            assert b"runtime" not in data and b"mean s" not in data, name


def test_claims_verdicts_follow_from_the_gaps_table(first, tmp_path):
    """The rule of claims.md (the layout as unit, issue 24), applied independently to
    tables/gaps.csv by tests/app/test_claims_tables.py's recomputation."""
    from tests.app.test_claims_tables import KEYS, means_of_gaps, recompute, shown

    (tmp_path / "gaps.csv").write_bytes(first["tables/gaps.csv"])
    expected = recompute(*means_of_gaps(tmp_path / "gaps.csv"))
    rows = shown(first["claims.md"].decode())
    # a claim whose algorithms did not all run reads "not tested (X, Y did not run)"
    verdicts = [r[2].split(" (", 1)[0] for r in rows]
    assert verdicts == [expected[k] for k in KEYS if k in expected]


def test_records_of_the_store_keep_their_evaluation_counts(mini):
    _, _, records = mini
    by = {r.algorithm: r for r in records if isinstance(r, RunRecord)}
    assert by["chapbilm"].evaluations and by["chapbilm"].history["evaluations"]
    assert by["greedy"].status == "ok"
