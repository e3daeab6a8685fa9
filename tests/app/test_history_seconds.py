"""Every history-keeping algorithm of the registry records anytime points (evaluations, seconds,
best): seconds present for every point, never decreasing, never past the run's own time; kept in
the store, left out of equality, and pickled across the run's process boundary."""

from __future__ import annotations

import copy
import csv
import pickle
import time

import pytest

from grassland import History
from grassland.app import algorithms, campaign, export
from grassland.app.store import Store
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES

SMALL = {"generations": 4, "neighbourhood": 8, "iterations": 8, "population": 6}
PARAMS = {
    "coop-dp": {"restarts": 2, "kicks": 2},
    "ortools-pbilm": {**SMALL, "ortools_solution_limit": 50},
    "ortools-pbil": {**SMALL, "ortools_solution_limit": 50},
    "ortools-ils": {**SMALL, "ortools_solution_limit": 50},
    "ortools-dp": {"ortools_solution_limit": 50},
}
#: algorithms that keep no history: one exact model, one greedy plan
NO_HISTORY = {"exact", "greedy"}
BUILTIN = [n for n, s in algorithms.REGISTRY.items()
           if s.target.startswith("grassland.") and n not in NO_HISTORY]  # fmt: skip


def _params(name: str) -> dict:
    if name in PARAMS:
        return PARAMS[name]
    return {k: v for k, v in SMALL.items() if k != "population" or "pbil" in name}


def test_every_history_algorithm_is_checked() -> None:
    kinds = {algorithms.REGISTRY[n].kind for n in BUILTIN}
    assert {"cooperative", "noncooperative"} <= kinds
    assert len(BUILTIN) >= 11


@pytest.mark.parametrize("name", BUILTIN)
def test_history_points_are_timed_monotone_and_within_the_run(name: str) -> None:
    inst = read_instance(INSTANCES / "small-s700-n5-i1.json")
    res = algorithms.run(name, inst, seed=2, params=_params(name))
    h = res.history
    assert h is not None and h.evaluations, name
    assert h.timed, f"{name}: {len(h.seconds)} seconds for {len(h.evaluations)} points"
    secs = h.seconds
    assert all(s >= 0 for s in secs)
    assert all(b >= a for a, b in zip(secs, secs[1:], strict=False)), secs
    assert secs[-1] <= res.runtime_s + 1e-6, (secs[-1], res.runtime_s)
    evals = [e for e, _ in h.evaluations]
    assert evals == sorted(evals)
    stored = h.to_dict()
    assert len(stored["seconds"]) == len(stored["evaluations"])
    assert [p[1] for p in h.points()] == secs


def test_appending_times_a_point_and_equality_ignores_seconds() -> None:
    a = History()
    a.evaluations.append((10, 3))
    time.sleep(0.002)
    a.record(20, 4)
    a.evaluations.extend([(30, 5)])
    assert a.timed and a.seconds[1] >= 0.002 and a.seconds == sorted(a.seconds)
    b = History(evaluations=[(10, 3), (20, 4), (30, 5)], seconds=[9.0, 9.5, 9.9])
    assert a == b  # seconds are timings, two runs of one seed stay equal
    with pytest.raises(ValueError, match="went back"):
        b.record(40, 6, seconds=1.0)
    # built from untimed points: stays untimed rather than mixing
    u = History(evaluations=[(1, 1)])
    u.evaluations.append((2, 2))
    assert not u.timed and "seconds" not in u.to_dict()
    # across a pickle (the isolated runner) and a copy the points keep being timed
    for c in (pickle.loads(pickle.dumps(a)), copy.deepcopy(a)):
        assert c.to_dict() == a.to_dict()
        c.evaluations.append((40, 6))
        assert c.timed and c.seconds[-1] >= a.seconds[-1]


def test_seconds_reach_the_store(tmp_path) -> None:
    inst = read_instance(INSTANCES / "small-s500-n5-i1.json")
    specs = [algorithms.get(n) for n in ("chapbilm", "ha-ils")]
    params = {"chapbilm": {"generations": 3}, "ha-ils": {"generations": 3, "iterations": 5}}
    tasks = campaign.plan_tasks([inst], specs, 1, 7, params)
    with Store(tmp_path / "runs.sqlite") as store:
        campaign.run_campaign(tasks, store, progress=False)
        records = store.records()
    assert len(records) == 2
    for r in records:
        assert r.status == "ok", r.error
        secs = r.history["seconds"]
        assert len(secs) == len(r.history["evaluations"]) and secs == sorted(secs)
        assert secs[-1] <= r.runtime_s + 1e-6
    # exported: a seconds value on every evaluation row of history.csv, a third IOH column
    written, _ = export.export(tmp_path / "runs.sqlite", tmp_path / "out")
    with open(tmp_path / "out" / "history.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["series"] == "evaluations"]
    assert rows and all(r["seconds"] != "" for r in rows)
    by_run = {(r.algorithm, r.seed): r.history["seconds"] for r in records}
    for (alg, seed), secs in by_run.items():
        got = [float(r["seconds"]) for r in rows if (r["algorithm"], int(r["seed"])) == (alg, seed)]
        assert got == secs
    dats = [p for p in written if p.suffix == ".dat"]
    assert len(dats) == 2
    for dat in dats:
        assert dat.read_text().splitlines()[0] == "evaluations raw_y seconds"
        (run,) = export.read_ioh_dat(dat)
        assert all(len(p) == 3 for p in run)
