"""The exact solver: MILP + outer approximation against the brute-force oracle, CLI, edge cases."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from grassland.formulations import solve as fsolve
from grassland.formulations.enumeration import brute_force

from grassland.app.cli import main
from grassland.app.exact_set import read_references
from grassland.app.records import RunRecord
from grassland.app.warm_start import solve_exact
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.generator import SCENARIOS, generate
from grassland.core.instance import Instance, read_instance, write_instance
from tests.conftest import INSTANCES, ROOT

SIDES = sorted(SCENARIOS)


def random_instance(
    seed: int, n: int, side: int, *, seed_capacity: bool = False, battery_scale: float = 1.0
) -> Instance:
    """A generator instance with random capacities (1..35), a base away from the origin and,
    optionally, a binding seed capacity."""
    rng = np.random.default_rng(10_000 + seed)
    inst = generate(side, n, 500 + seed, set_name="test")
    areas = tuple(
        dataclasses.replace(a, capacity=int(rng.integers(1, 36))) for a in inst.areas
    )
    base = (float(rng.uniform(0.1 * side, 0.9 * side)), float(rng.uniform(0.1 * side, 0.9 * side)))
    out = inst.replace(
        name=f"test-s{side}-n{n}-r{seed}",
        areas=areas,
        base=base,
        battery_capacity=inst.battery_capacity * battery_scale,
    )
    if seed_capacity:
        full = float(out.q @ out.cap)
        out = out.replace(seed_capacity=float(rng.uniform(out.q.sum(), max(out.q.sum() + 1, full))))
    return out


def check_result(inst: Instance, res: Any) -> None:
    """Invariants of every exact result: a truly feasible plan; optimal means plan == bound."""
    if res.tour is not None:
        ev = evaluate(inst, res.tour, res.sigma)
        assert ev.feasible, ev.violations
        assert res.exact.upper_bound is None or ev.restored <= res.exact.upper_bound
    if res.exact.status == "optimal":
        assert res.tour is not None
        assert evaluate(inst, res.tour, res.sigma).restored == res.exact.upper_bound
        assert res.exact.gap == 0.0


# 32 instances: every scenario with N = 5, 5, 6, 6, 6, plus two of N = 7 (brute force at N = 7
# takes up to a minute on big capacities, so only two); random capacities, base off the origin;
# every third one with a seed capacity
CASES = [
    (side, n, 7 * s + k)
    for s, side in enumerate(SIDES)
    for k, n in enumerate((5, 5, 6, 6, 6))
] + [(600, 7, 11), (900, 7, 33)]
# the quick loop keeps the N = 5 cases and the first N = 6 one of each scenario (18 of 32, a
# second each); the other 14 (N = 6 and 7, 2-4 s each) are a cross-check of make test-slow
QUICK = {(side, n, seed) for side, n, seed in CASES if n == 5 or seed % 7 == 2}
CASE_PARAMS = [
    pytest.param(*case, marks=() if case in QUICK else pytest.mark.slow) for case in CASES
]


@pytest.mark.parametrize(("side", "n", "seed"), CASE_PARAMS)
def test_milp_optimum_equals_brute_force(side: int, n: int, seed: int) -> None:
    inst = random_instance(seed, n, side, seed_capacity=seed % 3 == 0)
    oracle = brute_force(inst)
    res = solve_exact(inst, seed=0, incumbent="cheap")
    check_result(inst, res)
    if oracle.restored is None:
        assert res.exact.status == "infeasible"
        assert res.tour is None
    else:
        assert res.exact.status == "optimal"
        assert res.exact.upper_bound == oracle.restored


@pytest.mark.parametrize(("side", "seed"), [(500, 1), (800, 2), (1000, 3)])
def test_proof_without_incumbent_and_one_tangent(side: int, seed: int) -> None:
    """With no incumbent and a single tangent per arc, the outer-approximation loop does the
    work (several passes, repairs, added tangents) and still lands on the optimum."""
    inst = random_instance(100 + seed, 5, side)
    oracle = brute_force(inst)
    res = solve_exact(inst, seed=0, incumbent="none", tangents=2, oa_scope="tour")
    check_result(inst, res)
    assert res.exact.status == "optimal"
    assert res.exact.upper_bound == oracle.restored
    assert res.stats["passes"] >= 2 and res.stats["tangents_added"] > 0


def test_infeasible_instance_is_proved() -> None:
    inst = random_instance(3, 6, 700, battery_scale=0.05)
    assert brute_force(inst).restored is None
    for incumbent in ("cheap", "none"):
        res = solve_exact(inst, seed=0, incumbent=incumbent)
        assert res.exact.status == "infeasible"
        assert res.tour is None and res.sigma is None


def test_barely_infeasible_instance_needs_the_milp() -> None:
    """Battery just below the cheapest plan: the trivial bound cannot decide, the MILP must."""
    inst = random_instance(4, 5, 600)
    oracle = brute_force(inst.replace(battery_capacity=1e12))
    assert oracle.tour is not None
    # the least sigma = 1 energy over all tours, found by brute force with a big battery
    from itertools import permutations

    cheapest = min(
        evaluate(inst, np.array(t), np.ones(5, dtype=np.int64)).total
        for t in permutations(range(5))
    )
    tight = inst.replace(battery_capacity=cheapest * (1 - 1e-6))
    res = solve_exact(tight, seed=0, incumbent="none")
    assert res.exact.status == "infeasible"
    ok = inst.replace(battery_capacity=cheapest * (1 + 1e-7))
    res = solve_exact(ok, seed=0, incumbent="none")
    assert res.exact.status == "optimal" and res.exact.upper_bound == 5


def test_same_seed_same_result() -> None:
    inst = random_instance(5, 6, 900)
    a = solve_exact(inst, seed=1)
    b = solve_exact(inst, seed=1)
    assert a.exact.status == b.exact.status == "optimal"
    assert a.tour is not None and b.tour is not None and a.sigma is not None and b.sigma is not None
    assert np.array_equal(a.tour, b.tour) and np.array_equal(a.sigma, b.sigma)


def test_threads_do_not_change_the_optimum() -> None:
    inst = random_instance(6, 6, 500)
    one = solve_exact(inst, seed=0, threads=1)
    two = solve_exact(inst, seed=0, threads=2)
    assert one.exact.upper_bound == two.exact.upper_bound
    assert two.stats["threads"] == 2


def test_time_limit_returns_a_feasible_plan_and_a_bound() -> None:
    inst = read_instance(INSTANCES / "small-s1000-n12-i2.json")
    res = solve_exact(inst, seed=0, time_limit=0.05)
    check_result(inst, res)
    assert res.exact.status in ("time_limit", "optimal")
    assert res.tour is not None  # the incumbent survives the limit
    assert res.exact.upper_bound is not None


def test_max_passes_gives_feasible_status() -> None:
    inst = random_instance(7, 6, 1000)
    res = solve_exact(inst, seed=0, incumbent="none", tangents=1, max_passes=1)
    check_result(inst, res)
    assert res.exact.status in ("feasible", "optimal")
    assert res.stats["passes"] <= 1
    bare = solve_exact(inst, seed=0, incumbent="none", tangents=1, max_passes=1)
    check_result(inst, bare)
    assert bare.exact.status in ("unknown", "feasible", "optimal")  # never "infeasible"
    assert (bare.tour is None) == (bare.exact.status == "unknown")


@pytest.mark.parametrize(
    "params",
    [{"bogus": 1}, {"threads": 0}, {"threads": "2"}, {"method": "cplex"}, {"tangents": -1},
     {"incumbent": "best"}, {"oa_scope": "all"}],
)
def test_bad_parameters_are_input_errors(params: dict[str, Any]) -> None:
    with pytest.raises(InputError):
        solve_exact(generate(500, 3, 1), seed=0, **params)


def test_highs_failure_is_a_failure_not_a_result(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: Any, **kwargs: Any) -> Any:
        raise fsolve.SolverError("HiGHS stopped with termination condition error")

    monkeypatch.setattr(fsolve, "solve_milp", broken)
    res = solve_exact(generate(500, 4, 1), seed=0)
    assert res.exact.status == "error"
    assert res.tour is None and res.sigma is None
    assert "HiGHS" in res.stats["error"]


def test_run_raises_on_error_status() -> None:
    class FakeResults:
        termination_condition = fsolve.TerminationCondition.error
        best_feasible_objective = None
        best_objective_bound = None

    class FakeOpt:
        class config:  # noqa: N801 - mimics the appsi config attribute
            time_limit = None

        def solve(self, model: Any) -> FakeResults:
            return FakeResults()

    with pytest.raises(fsolve.SolverError, match="termination condition"):
        fsolve._run(FakeOpt(), None, 1.0)  # type: ignore[arg-type]


def test_cli_solve_exact_on_unseen_instance(tmp_path: Path) -> None:
    """The issue's check: N = 8, random capacities, base off the origin; optimal, and the
    solution file passes ``grassland verify``."""
    inst = random_instance(42, 8, 800)
    path = tmp_path / "unseen.json"
    write_instance(inst, path)
    out = tmp_path / "sol.json"
    assert main(["solve", str(path), "--algorithm", "exact", "--time-limit", "120",
                 "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["status"] == "optimal"
    assert data["restored"] == data["upper_bound"] and data["gap"] == 0.0
    assert data["passes"] >= 1 and data["runtime_s"] > 0
    assert main(["verify", str(path), str(out)]) == 0


def test_cli_exact_bad_param_exits_2(tmp_path: Path) -> None:
    out = tmp_path / "sol.json"
    code = main(["solve", str(INSTANCES / "small-s500-n5-i1.json"), "--algorithm", "exact",
                 "--param", "method=magic", "--out", str(out)])
    assert code == 2 and not out.exists()


def test_exact_set_writes_table(tmp_path: Path) -> None:
    src = tmp_path / "inst"
    src.mkdir()
    for name in ("small-s500-n5-i1", "small-s1000-n5-i2"):
        (src / f"{name}.json").write_text((INSTANCES / f"{name}.json").read_text())
    out = tmp_path / "exact"
    code = main(["exact-set", "--set", "small", "--n", "5", "--time-limit", "60",
                 "--instances-dir", str(src), "--out-dir", str(out)])
    assert code == 0
    df = pd.read_csv(out / "n5.csv")
    assert tuple(df.columns) == RunRecord.header()  # the one schema of every reference file
    assert list(df["instance"]) == ["small-s500-n5-i1", "small-s1000-n5-i2"]
    assert (df["exact_status"] == "optimal").all() and (df["feasible"] == 1).all()
    assert "| instance" in (out / "n5.md").read_text()
    assert sorted(p.name for p in out.iterdir()) == ["n5.csv", "n5.md", "n5.solu"]  # no temp


@pytest.mark.parametrize(
    "argv",
    [["--n", "9"], ["--n", "5", "--time-limit", "0"], ["--n", "5", "--set", "huge"],
     ["--n", "5", "--threads", "0"]],
)
def test_exact_set_bad_input_exits_2(tmp_path: Path, argv: list[str]) -> None:
    out = tmp_path / "exact"
    assert main(["exact-set", *argv, "--out-dir", str(out)]) == 2
    assert not out.exists()


# --- the committed reference files -----------------------------------------------------------

REFERENCE = ROOT / "results" / "exact"


@pytest.mark.parametrize("n", [5, 6, 7, 8, 10, 12])
def test_committed_references_are_proven_and_feasible(n: int) -> None:
    path = REFERENCE / f"n{n}.csv"
    if not path.exists():
        pytest.skip(f"{path} not generated yet")
    recs = read_references(path)
    assert len(recs) == 30
    for row in recs:
        inst = read_instance(INSTANCES / f"{row.instance}.json")
        assert row.exact_status == "optimal", row.instance
        assert row.restored == row.upper_bound and row.gap == 0
        tour = inst.tour_from_ids(row.tour)
        ev = evaluate(inst, tour, np.array(row.sigma))
        assert ev.feasible and ev.restored == row.restored and ev.total == row.energy


@pytest.mark.parametrize("n", [5, 6])
def test_committed_references_match_brute_force(n: int) -> None:
    path = REFERENCE / f"n{n}.csv"
    if not path.exists():
        pytest.skip(f"{path} not generated yet")
    df = pd.read_csv(path)
    rows = df if n == 5 else df.iloc[::5]  # all of N = 5, every fifth of N = 6
    for row in rows.itertuples():
        inst = read_instance(INSTANCES / f"{row.instance}.json")
        assert brute_force(inst).restored == row.restored, row.instance


@pytest.mark.parametrize("n", [1, 2, 3])
def test_tiny_instances(n: int) -> None:
    inst = random_instance(60 + n, n, 700)
    res = solve_exact(inst, seed=0, incumbent="none")
    check_result(inst, res)
    assert res.exact.status == "optimal"
    assert res.exact.upper_bound == brute_force(inst).restored


def test_skipped_areas_are_not_in_the_model() -> None:
    inst = generate(700, 6, 5)
    areas = list(inst.areas)
    areas[2] = dataclasses.replace(areas[2], degradation=0.95)
    areas[4] = dataclasses.replace(areas[4], degradation=0.1)
    inst = inst.replace(areas=tuple(areas))
    assert inst.n == 4
    res = solve_exact(inst, seed=0)
    check_result(inst, res)
    assert res.tour is not None and sorted(inst.tour_to_ids(res.tour)) == [1, 2, 4, 6]
    assert res.exact.upper_bound == brute_force(inst).restored


def test_bench_summary_reads_targets() -> None:
    from benchmarks.exact import summary

    times = pd.DataFrame(
        {"n": [8, 8, 8, 10], "status": ["optimal"] * 4, "seconds": [1.0, 9.0, 3.0, 40.0]}
    )
    s = summary(times).set_index("n")
    assert s.loc[8, "median_s"] == 3.0 and s.loc[8, "max_s"] == 9.0 and s.loc[8, "target_met"]
    assert not s.loc[10, "target_met"] and s.loc[10, "optimal"] == 1


def test_rerun_comparison_of_a_set_with_its_references(tmp_path: Path) -> None:
    import shutil

    from benchmarks.labelling import ROOT, rerun_comparison

    exact = ROOT / "results" / "exact"
    shutil.copy(exact / "large.csv", tmp_path / "large.csv")  # a re-run that changed nothing
    out = rerun_comparison("large", tmp_path, tmp_path / "cmp.csv", exact)
    assert len(out) == 30 and out["agree"].all()
    assert (out["committed_labels"] == out["rerun_labels"]).all()
    df = pd.read_csv(exact / "large.csv")
    df.loc[0, "upper_bound"] += 1  # a re-run that disagrees on one instance
    df.to_csv(tmp_path / "large.csv", index=False)
    out = rerun_comparison("large", tmp_path, tmp_path / "cmp.csv", exact)
    assert int(out["agree"].sum()) == 29
    assert (tmp_path / "cmp.csv").exists()


@pytest.mark.parametrize(
    "content, message",
    [
        (None, "no such file"),
        ("", "not a readable CSV"),
        ("a,b\n1,2\n", "missing column(s) instance"),
    ],
)
def test_labelling_bench_reports_a_bad_file_in_one_line(
    tmp_path: Path, content: str | None, message: str
) -> None:
    from benchmarks.labelling import main

    if content is not None:
        (tmp_path / "large.csv").write_text(content)
    with pytest.raises(SystemExit) as err:
        main(["rerun", "--rerun-dir", str(tmp_path), "--out", str(tmp_path / "cmp.csv")])
    assert message in str(err.value) and "Traceback" not in str(err.value)
    assert not (tmp_path / "cmp.csv").exists()
    with pytest.raises(SystemExit) as err:
        main(["crosscheck", "--exact-dir", str(tmp_path / "none"), "--out", str(tmp_path / "x")])
    assert "no n*.csv reference files" in str(err.value)
