"""Campaigns: seeds, tasks, error rows, the three executors, parameters and the CLI."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest

from grassland.app import algorithms, campaign, compare
from grassland.app.algorithms import AlgorithmSpec
from grassland.app.cli import main
from grassland.app.store import Store
from grassland.core.generator import generate

FAKE = textwrap.dedent(
    '''
    """Test double: nearest-neighbour tour + greedy allocation; fails for odd seeds if asked."""
    import os, time
    from grassland.core.allocation import greedy_allocation
    from grassland.core.result import History, Result
    from grassland.core.tours import nearest_neighbour_tour

    def solve(inst, *, seed, time_limit, fail_odd=False, sleep=0.0):
        if fail_odd and seed % 2:
            raise RuntimeError(f"odd seed {seed}")
        log = os.environ.get("FAKE_LOG")
        if log:
            with open(log, "a") as f:
                f.write(f"{inst.name} {seed}\\n")
        time.sleep(sleep)
        tour = nearest_neighbour_tour(inst)
        alloc = greedy_allocation(inst, tour)
        best = int(alloc.restored)
        hist = History(generations=[best - 2, best - 1, best],
                       evaluations=[(10, best - 2), (100, best)])
        return Result(tour=tour, sigma=alloc.sigma, history=hist, stats={"evaluations": 100})
    '''
)


@pytest.fixture()
def fake(tmp_path, monkeypatch):
    (tmp_path / "fake_alg_mod.py").write_text(FAKE)
    monkeypatch.syspath_prepend(str(tmp_path))
    # search_path: a worker process imports the module from there. A loky worker reused from an
    # earlier test (joblib keeps its executor) was started with that test's sys.path, without
    # this tmp_path: without it the module is not found there and every joblib row is an error
    # (the order-dependent failure after tests/app/test_plugins.py)
    spec = AlgorithmSpec("fake-test", "reference", "fake_alg_mod:solve", "test double",
                         search_path=str(tmp_path))  # fmt: skip
    monkeypatch.setitem(algorithms.REGISTRY, spec.name, spec)
    return spec


@pytest.fixture()
def insts():
    return [generate(500, 5, 1, "t"), generate(700, 6, 2, "t")]


def test_seeds_are_deterministic_distinct_and_independent_of_the_rest():
    a = campaign.derive_seed(1, "inst-a", 0)
    assert a == campaign.derive_seed(1, "inst-a", 0)
    assert len({campaign.derive_seed(1, n, r) for n in ("a", "b") for r in range(5)}) == 10
    assert campaign.derive_seed(2, "inst-a", 0) != a
    assert 0 <= a < 2**63


def test_plan_tasks_shares_seeds_across_algorithms(insts, fake):
    specs = [algorithms.get("greedy"), fake]
    tasks = campaign.plan_tasks(insts, specs, 3, 5, {"fake-test": {"sleep": 0.0}})
    assert len(tasks) == 2 * 2 * 3
    assert len({t.key for t in tasks}) == len(tasks)
    by: dict[tuple[str, int], set[int]] = {}
    for t in tasks:
        by.setdefault((t.instance, t.run), set()).add(t.seed)
    assert all(len(s) == 1 for s in by.values())
    assert [t.params for t in tasks if t.algorithm == "fake-test"][0] == {"sleep": 0.0}
    with pytest.raises(Exception, match="runs"):
        campaign.plan_tasks(insts, specs, 0, 5)


def test_execute_rescores_and_stores_errors(insts, fake):
    ok, bad = None, None
    for t in campaign.plan_tasks(insts[:1], [fake], 6, 3, {"fake-test": {"fail_odd": True}}):
        row = campaign.execute(t)
        if row.status == "ok":
            ok = row
        else:
            bad = row
    assert ok is not None and bad is not None
    assert ok.feasible is True and ok.restored == sum(ok.sigma) > 0
    assert ok.history["generations"][-1] == ok.restored
    assert ok.versions["numpy"] and ok.evaluations == 100
    assert ok.stats == {"stop": "done"}  # how the run ended: the record's stats, no new column
    assert "RuntimeError: odd seed" in bad.error and bad.restored is None


def test_unknown_parameter_is_an_error_row(insts):
    t = campaign.plan_tasks(insts[:1], [algorithms.get("greedy")], 1, 1, {"greedy": {"x": 1}})[0]
    row = campaign.execute(t)
    assert row.status == "error" and "takes no parameters" in row.error


def _run(tasks, tmp_path, name, **kw):
    with Store(tmp_path / f"{name}.sqlite") as store:
        summary = campaign.run_campaign(tasks, store, progress=False, **kw)
        df = store.frame()
    cols = ["instance", "algorithm", "seed", "restored", "tour", "sigma", "status"]
    rows = sorted(tuple(map(str, r)) for r in df[cols].itertuples(index=False))
    return summary, rows


def test_serial_joblib_and_dask_give_the_same_rows(insts, fake, tmp_path):
    distributed = pytest.importorskip("distributed")
    tasks = campaign.plan_tasks(insts, [algorithms.get("greedy"), fake], 2, 11)
    s1, serial = _run(tasks, tmp_path, "serial", jobs=1)
    s2, par = _run(tasks, tmp_path, "joblib", jobs=2)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:  # fmt: skip
        s3, dask = _run(tasks, tmp_path, "dask", scheduler=cluster.scheduler_address)
    assert serial == par == dask
    assert s1.done == s2.done == s3.done == len(tasks) and s1.errors == 0


def test_restart_skips_done_runs_and_retry_errors(insts, fake, tmp_path):
    tasks = campaign.plan_tasks(insts, [fake], 4, 2, {"fake-test": {"fail_odd": True}})
    with Store(tmp_path / "r.sqlite") as store:
        first = campaign.run_campaign(tasks[:5], store, progress=False)
        again = campaign.run_campaign(tasks, store, progress=False)
        assert first.done == 5 and again.skipped == 5 and again.done == len(tasks) - 5
        assert store.count() == len(tasks)
        n_err = first.errors + again.errors
        assert n_err > 0
        retry = campaign.run_campaign(tasks, store, progress=False, retry_errors=True)
        assert retry.done == n_err and store.count() == len(tasks)


def test_parse_params():
    got = compare.parse_params(["generations=5", "b:x=[1, 2]", "a:name=abc"], ["a", "b"])
    assert got == {"a": {"generations": 5, "name": "abc"}, "b": {"generations": 5, "x": [1, 2]}}
    with pytest.raises(Exception, match="not in this campaign"):
        compare.parse_params(["c:x=1"], ["a"])
    with pytest.raises(Exception, match="KEY=VALUE"):
        compare.parse_params(["novalue"], ["a"])


def _instances_dir(tmp_path: Path) -> Path:
    d = tmp_path / "instances"
    d.mkdir()
    from grassland.core.instance import write_instance

    for side, n, seed in ((500, 5, 1), (600, 5, 2), (800, 6, 3)):
        inst = generate(side, n, seed, "small")
        write_instance(inst, d / f"{inst.name}.json")
    return d


def test_cli_compare_end_to_end(tmp_path, capsys):
    d = _instances_dir(tmp_path)
    out = tmp_path / "results"
    argv = ["compare", "--set", "small", "--n", "all", "--runs", "2", "--algorithms", "greedy",
            "--instances-dir", str(d), "--out-dir", str(out), "--jobs", "1", "--no-progress"]
    assert main(argv) == 0
    for stem in ("summary", "solution_results", "paths", "gaps"):
        for ext in ("md", "csv", "tex"):
            assert (out / "small" / "tables" / f"{stem}.{ext}").stat().st_size > 0
    for stem in ("paths", "performance_profile"):
        for ext in ("png", "pdf"):
            assert (out / "small" / "figures" / f"{stem}.{ext}").stat().st_size > 0
    # greedy records no history: a campaign of it alone draws no (empty) convergence figures
    for stem in ("convergence_generations", "convergence_evaluations"):
        assert not list((out / "small" / "figures").glob(f"{stem}.*"))
    text = (out / "README_results.md").read_text()
    assert "## Campaign `small`" in text and "small/figures/paths.png" in text
    assert main(argv) == 0  # again: nothing to run, same store
    assert "0 run(s) stored now" in capsys.readouterr().err
    with Store(out / "campaign" / "runs.sqlite") as store:
        assert store.count() == 3 * 2


def test_cli_compare_rejects_bad_input(tmp_path, capsys):
    d = _instances_dir(tmp_path)
    base = ["compare", "--instances-dir", str(d), "--out-dir", str(tmp_path / "o"), "--no-progress"]
    assert main(base + ["--algorithms", "nope"]) == 2
    assert main(base + ["--algorithms", "greedy", "--runs", "0", "--n", "5"]) == 2
    assert main(base + ["--algorithms", "greedy", "--n", "99"]) == 2
    assert main(base + ["--algorithms", "greedy", "--jobs", "0"]) == 2
    assert "error" in capsys.readouterr().err
    assert not (tmp_path / "o" / "campaign").exists()


def test_default_algorithms_are_loadable_and_not_exact():
    names = compare.default_algorithms()
    assert "greedy" in names and "exact" not in names
    for n in names:
        algorithms.get(n).load()
    assert sys.modules  # the loop above raised nothing
