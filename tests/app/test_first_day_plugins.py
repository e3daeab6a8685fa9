"""The simple contract with an evaluator that counts (issue 28): ``evaluate(tour, sigma)`` scores
with the core evaluator, counts every call, stops at ``max_evaluations`` and records the history
itself; the store's ``evaluations`` and the IOHprofiler export (read back by iohinspector) are its
count."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pandas as pd
import pytest

from grassland.app import algorithms, export
from grassland.app.algorithms import CountingEvaluator, EvaluationsExhausted, PluginError
from grassland.app.cli import main
from grassland.app.store import Store
from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES

N5 = sorted(INSTANCES.glob("small-s500-n5-*.json"))[:2]

#: Random restarts of sigma on the nearest-neighbour tour, only through ``evaluate``; it never
#: looks at its budget and runs until the evaluator stops it.
PLUGIN = '''
import random

def solve(instance, seed, time_limit, evaluate):
    rng = random.Random(seed)
    areas = [a for a in instance["areas"] if 0.3 <= a["degradation"] <= 0.8]
    tour = [a["id"] for a in areas]
    caps = [a["capacity"] for a in areas]
    while True:
        sigma = [rng.randint(1, c) for c in caps]
        evaluate(tour, sigma)
'''


@pytest.fixture(autouse=True)
def _registry(monkeypatch):
    monkeypatch.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))


def test_the_counting_evaluator_counts_stops_and_keeps_the_best():
    inst = read_instance(N5[0])
    ev = CountingEvaluator(inst, budget=3)
    ids = inst.tour_to_ids(list(range(inst.n)))
    ones = [1] * len(ids)
    got = ev(ids, ones)
    truth = evaluate(inst, inst.tour_from_ids(ids), ones)
    assert got["restored"] == (truth.restored if truth.feasible else 0)
    assert got["feasible"] == truth.feasible and ev.calls == 1 and ev.remaining == 2
    ev(ids, ones), ev(ids, ones)
    with pytest.raises(EvaluationsExhausted):
        ev(ids, ones)
    assert ev.calls == 3  # the refused call is not counted
    assert ev.history.evaluations == [(1, got["restored"])]  # improvements only
    with pytest.raises(PluginError, match="not of this instance"):
        CountingEvaluator(inst)([999999] + ids[1:], ones)


def _plugin(tmp_path: Path) -> Path:
    path = tmp_path / "counted.py"
    path.write_text(textwrap.dedent(PLUGIN))
    return path


def test_solve_stops_at_the_budget_with_the_best_plan(tmp_path):
    out = tmp_path / "sol.json"
    code = main(["solve", str(N5[0]), "--algorithm", str(_plugin(tmp_path)), "--out", str(out),
                 "--max-evaluations", "40", "--seed", "3"])  # fmt: skip
    assert code == 0
    sol = json.loads(out.read_text())
    assert sol["feasible"] and sol["restored"] > 0
    points = sol["history"]["evaluations"]
    assert points and points[-1][0] <= 40 and points[-1][1] == sol["restored"]
    assert sol["evaluations"] == 40


@pytest.fixture(scope="module")
def store_path(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("counted")
    plugin = _plugin(tmp)
    out = tmp / "results"
    argv = ["compare", "--instances", *map(str, N5), "--runs", "2", "--jobs", "1",
            "--algorithms", f"counted={plugin},greedy", "--param", "counted:max_evaluations=25",
            "--out-dir", str(out), "--no-progress", "--no-report", "--quiet"]  # fmt: skip
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))
        assert main(argv) == 0
    return out / "campaign" / "runs.sqlite"


def test_the_store_and_the_export_carry_the_count(store_path, tmp_path):
    with Store(store_path) as store:
        frame = store.frame()
    mine = frame[frame["algorithm"] == "counted"]
    assert len(mine) == 4 and set(mine["status"]) == {"ok"}
    assert set(mine["evaluations"].astype(int)) == {25}
    for h in mine["history"]:
        assert h["evaluations"] and h["evaluations"][-1][0] <= 25
    export.export(store_path, tmp_path / "x")
    runs = pd.read_csv(tmp_path / "x" / "runs.csv")
    assert list(runs[runs["algorithm"] == "counted"]["evaluations"]) == [25] * 4
    meta = json.loads(next((tmp_path / "x" / "ioh" / "counted").glob("*.json")).read_text())
    assert [r["evals"] for s in meta["scenarios"] for r in s["runs"]] == [25] * 4


def test_the_export_reads_back_with_iohinspector(store_path, tmp_path):
    iohinspector = pytest.importorskip("iohinspector")
    export.export(store_path, tmp_path / "x")
    dm = iohinspector.DataManager()
    dm.add_folder(str(tmp_path / "x" / "ioh"))
    overview = dm.overview.to_pandas()
    with Store(store_path) as store:
        frame = store.frame()
    mine = frame[frame["algorithm"] == "counted"]
    assert len(overview) == len(mine)  # greedy has no history: left out
    assert sorted(overview["best_y"].astype(int)) == sorted(mine["restored"].astype(int))
    data = dm.load(monotonic=True, include_meta_data=True).to_pandas()
    assert data["evaluations"].max() <= 25 and data["raw_y"].max() == mine["restored"].max()
