"""Outside algorithms: targets, both contracts, checked returns, entry points, the example."""

from __future__ import annotations

import json
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest

from grassland.app import algorithms
from grassland.app.algorithms import PluginError
from grassland.app.cli import main
from grassland.app.store import Store
from grassland.core.evaluator import evaluate
from grassland.core.result import History, Result
from tests.conftest import INSTANCES, ROOT, hand_instance

EXAMPLE = ROOT / "examples" / "my_algorithm.py"
N5 = sorted(INSTANCES.glob("small-s500-n5-*.json"))

SIMPLE = textwrap.dedent(
    '''
    """Simple contract, no grassland import: areas in file order, sigma = 1."""

    def solve(instance, seed, time_limit, **params):
        ids = [a["id"] for a in instance["areas"] if 0.3 <= a["degradation"] <= 0.8]
        if params.get("mode") == "not-a-dict":
            return [ids]
        if params.get("mode") == "repeat":
            ids = ids[:1] * len(ids)
        if params.get("mode") == "skipped":
            ids = [a["id"] for a in instance["areas"]]
        if params.get("mode") == "raise":
            raise ZeroDivisionError("boom")
        sigma = [params.get("units", 1)] * len(ids)
        return {"tour": ids, "sigma": sigma, "history": [[1, 0.0, 1], [5, 0.25, len(ids)]],
                "note": "hello", "restored": 10**6, "status": "optimal"}

    def other(instance, seed, time_limit):
        return {"tour": [], "sigma": []}
    '''
)

RICH = textwrap.dedent(
    '''
    from grassland import Instance, Result
    import numpy as np

    def solve(inst: Instance, *, seed, time_limit, bad=False):
        tour = np.arange(inst.n)
        if bad:
            tour = tour + 1  # index n does not exist
        return Result(tour=tour, sigma=np.ones(inst.n, dtype=int))
    '''
)


@pytest.fixture(autouse=True)
def _own_registry(monkeypatch):
    """Outside algorithms register themselves; keep them out of the other tests."""
    monkeypatch.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))


@pytest.fixture()
def plugin_dir(tmp_path, monkeypatch):
    (tmp_path / "simple_alg.py").write_text(SIMPLE)
    (tmp_path / "rich_alg.py").write_text(RICH)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_a_py_path_is_an_algorithm_named_after_its_file(plugin_dir):
    inst = hand_instance(3)
    spec = algorithms.get(str(plugin_dir / "simple_alg.py"))
    assert spec.name == "simple_alg" and spec.kind == "outside"
    res = algorithms.run(spec.name, inst, seed=1)
    assert res.tour.tolist() == [0, 1, 2] and res.sigma.tolist() == [1, 1, 1]
    assert res.history.points() == [(1, 0.0, 1), (5, 0.25, 3)]
    # only plain extra keys are kept; what the suite computes (restored, status) never is
    assert res.stats == {"note": "hello"}
    other = algorithms.get(f"{plugin_dir / 'simple_alg.py'}:other")
    assert other.name == "simple_alg:other"
    assert algorithms.run(other.name, inst).tour is None  # [] means no plan found


def test_module_function_and_named_targets(plugin_dir):
    spec = algorithms.get("simple_alg:solve")
    assert spec.name == "simple_alg:solve"
    named = algorithms.get("mine=simple_alg:solve")
    assert named.name == "mine" and algorithms.get("mine") is named
    with pytest.raises(algorithms.InputError, match="taken"):
        algorithms.get("mine=rich_alg:solve")


def test_contracts_are_told_apart(plugin_dir):
    import rich_alg
    import simple_alg

    assert algorithms.contract_of(simple_alg.solve) == "simple"
    assert algorithms.contract_of(rich_alg.solve) == "outside-rich"

    def declared(inst, *, seed, time_limit):
        return None

    declared.grassland_contract = "rich"
    assert algorithms.contract_of(declared) == "outside-rich"
    res = algorithms.run("rich_alg:solve", hand_instance(3))
    assert res.tour.tolist() == [0, 1, 2]


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"mode": "not-a-dict"}, "list, expected a dict"),
        ({"mode": "repeat"}, "visited twice"),
        ({"mode": "skipped"}, "skipped"),
        ({"units": 99}, "outside"),
        ({"units": 1.5}, "expected an integer"),
        ({"mode": "raise"}, "raised ZeroDivisionError: boom"),
    ],
)
def test_a_return_that_is_no_plan_is_a_plugin_error(plugin_dir, params, message):
    with pytest.raises(PluginError, match=message):
        algorithms.run("simple_alg:solve", hand_instance(3), params=params)


def test_a_rich_outside_result_is_checked(plugin_dir):
    with pytest.raises(PluginError, match="area indices"):
        algorithms.run("rich_alg:solve", hand_instance(3), params={"bad": True})


def test_wrong_targets_fail_at_once_with_one_line(tmp_path, capsys):
    inst = str(INSTANCES / "small-s500-n5-i1.json")
    out = str(tmp_path / "s.json")
    for target in ("nope", "no_such_module_xyz:solve", str(tmp_path / "missing.py"),
                   f"{EXAMPLE}:no_such_function"):  # fmt: skip
        assert main(["solve", inst, "-a", target, "--out", out]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "error" in err
    assert not (tmp_path / "s.json").exists()


def test_history_forms():
    h = algorithms.history_from({"generations": [1, 2], "evaluations": [[3, 1], [9, 2]],
                                 "seconds": [0.5, 1.0]}, "x")  # fmt: skip
    assert h.generations == [1, 2] and h.points() == [(3, 0.5, 1), (9, 1.0, 2)]
    h = algorithms.history_from([[3, 1], [9, 2]], "x")
    assert h.points() == [(3, None, 1), (9, None, 2)]
    with pytest.raises(PluginError, match="expected an integer"):
        algorithms.history_from([[3.5, 1]], "x")
    with pytest.raises(PluginError, match="seconds"):
        algorithms.history_from([[3, -1.0, 1]], "x")


def test_history_record_keeps_seconds_aligned():
    h = History()
    h.record(10, 3)
    h.record(20, 4, seconds=2.5)
    h.evaluations.append((30, 5))  # the heuristics' style: timed by the list itself
    assert h.timed and h.points()[1][1] == 2.5 and h.points()[2][1] >= 2.5
    assert len(h.to_dict()["seconds"]) == 3
    untimed = History(evaluations=[(10, 3)])  # given points without seconds: no time invented
    untimed.evaluations.append((30, 5))
    assert not untimed.timed and untimed.points()[0][1] is None
    assert "seconds" not in untimed.to_dict()
    h2 = History()
    h2.record(1, 1, seconds=0.125)
    assert h2.to_dict() == {"generations": [], "evaluations": [[1, 1]], "seconds": [0.125]}


def test_entry_points_register_algorithms(tmp_path, monkeypatch):
    dist = tmp_path / "demo_pkg-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: demo-pkg\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[grassland.algorithms]\ndemo-alg = demo_mod:solve\n")
    (tmp_path / "demo_mod.py").write_text(SIMPLE)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert algorithms.discover_entry_points() == ["demo-alg"]
    spec = algorithms.REGISTRY["demo-alg"]
    assert spec.kind == "outside" and "demo-pkg" in spec.description
    assert algorithms.run("demo-alg", hand_instance(2)).sigma.tolist() == [1, 1]
    assert algorithms.discover_entry_points() == []  # already there: nothing twice


def test_failed_runs_are_errors_and_compare_exits_1(plugin_dir, tmp_path, capsys):
    out = tmp_path / "res"
    argv = ["compare", "--instances", *map(str, N5[:2]), "--runs", "1", "--jobs", "1",
            "--algorithms", "simple_alg:solve,greedy", "--param", "simple_alg:solve:units=99",
            "--out-dir", str(out), "--no-progress", "--no-report"]  # fmt: skip
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "2 of 4 run(s) failed; first: PluginError" in err
    with Store(out / "campaign" / "runs.sqlite") as store:
        frame = store.frame()
    bad = frame[frame["algorithm"] == "simple_alg:solve"]
    assert set(bad["status"]) == {"error"} and bad["restored"].isna().all()
    # an unknown parameter for a built-in is refused before any run (grassland/app/validate.py)
    argv2 = ["compare", "--instances", str(N5[0]), "--runs", "1", "--jobs", "1",
             "--algorithms", "greedy", "--param", "foo=1", "--out-dir", str(tmp_path / "r2"),
             "--no-progress", "--no-report"]  # fmt: skip
    assert main(argv2) == 2
    assert "algorithm 'greedy': takes no parameters" in capsys.readouterr().err
    assert not (tmp_path / "r2").exists()


def test_the_example_through_compare_and_its_gap_table(tmp_path):
    """CI runs the worked example of docs/plugins.md through compare and checks the gaps."""
    out = tmp_path / "results"
    argv = ["compare", "--instances", *map(str, N5), "--runs", "2", "--jobs", "1",
            "--algorithms", f"{EXAMPLE},greedy", "--out-dir", str(out), "--no-progress",
            "--quiet"]  # fmt: skip
    assert main(argv) == 0
    label = "small-s500-n5"  # the common prefix of the file names
    gaps = pd.read_csv(out / label / "tables" / "gaps.csv")  # long: a row per algorithm
    assert "my_algorithm" in set(gaps["Algorithm"])
    refs = pd.read_csv(ROOT / "results" / "exact" / "n5.csv").set_index("instance")
    with Store(out / "campaign" / "runs.sqlite") as store:
        frame = store.frame()
    mine = frame[frame["algorithm"] == "my_algorithm"]
    assert len(mine) == 10 and set(mine["status"]) == {"ok"} and mine["feasible"].all()
    for path in N5:
        from grassland.core.instance import read_instance

        inst = read_instance(path)
        runs = mine[mine["instance"] == inst.name]
        for r in runs.itertuples():  # the stored totals are the evaluator's
            ev = evaluate(inst, inst.tour_from_ids(r.tour), np.asarray(r.sigma))
            assert ev.feasible and ev.restored == r.restored
        opt = refs.loc[inst.name, "restored"]
        row = gaps[(gaps["Instance"] == inst.name) & (gaps["Algorithm"] == "my_algorithm")]
        assert row["reference status"].item() == "optimal"
        expected = 100.0 * (opt - runs["restored"].max()) / opt
        assert row["best gap"].item() == pytest.approx(expected)


def test_parallel_workers_load_a_path_algorithm(tmp_path):
    """The spec travels to loky workers, which import the file themselves."""
    out = tmp_path / "results"
    argv = ["compare", "--instances", *map(str, N5[:2]), "--runs", "2", "--jobs", "2",
            "--algorithms", str(EXAMPLE), "--out-dir", str(out), "--no-progress", "--no-report",
            "--quiet"]  # fmt: skip
    assert main(argv) == 0
    with Store(out / "campaign" / "runs.sqlite") as store:
        assert set(store.frame()["status"]) == {"ok"}


def test_solve_writes_the_outside_name(tmp_path):
    out = tmp_path / "s.json"
    assert main(["solve", str(N5[0]), "-a", f"mine={EXAMPLE}", "--out", str(out), "-q"]) == 0
    data = json.loads(out.read_text())
    assert data["algorithm"] == "mine" and data["feasible"] is True
    assert data["history"]["evaluations"]  # the example's own history came through
    assert isinstance(Result, type) and sys.modules  # imports used
