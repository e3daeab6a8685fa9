"""Instances the suite has never seen, from every family: the exact optimum against independent
solvers (brute force at N = 6, the MILP at N = 8), and never above an independent upper bound.

Seeds 9001 and up are used nowhere else (the shipped family sets use seeds 1 and 2).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from grassland.formulations.enumeration import brute_force
from grassland.formulations.exact import solve
from grassland.formulations.labelling import solve_labelling, table_bytes
from grassland.formulations.relaxation import global_upper_bound

from grassland.app.cli import main
from grassland.core.evaluator import evaluate
from grassland.core.families import FAMILIES, generate_family
from grassland.core.instance import read_instance, write_instance
from tests.conftest import INSTANCES

SIDES = (500, 700, 900, 1000)


def _areas(family: str, n: int) -> int:
    """Areas to draw for about ``n`` restorable ones (``open`` degradations skip about half)."""
    return 2 * n if FAMILIES[family].degradation == "open" else n


@pytest.mark.parametrize("family", list(FAMILIES))
def test_labelling_equals_brute_force_at_n6(family: str) -> None:
    for k, side in enumerate(SIDES[:2]):
        inst = generate_family(family, side, _areas(family, 6), 9001 + k)
        if inst.n > 7 or inst.n == 0:
            inst = generate_family(family, side, 6, 9001 + k)
        oracle = brute_force(inst)
        lab = solve_labelling(inst, None)
        assert lab.exact.status == "optimal"
        assert lab.exact.upper_bound == oracle.restored, inst.name
        assert evaluate(inst, lab.tour, lab.sigma).restored == oracle.restored
        assert global_upper_bound(inst).bound >= oracle.restored


@pytest.mark.parametrize("family", ["uniform", "seedcap", "centre", "cluster", "hard"])
def test_labelling_equals_the_milp_at_n8(family: str) -> None:
    inst = generate_family(family, 800, _areas(family, 8), 9101)
    lab = solve(inst, method="labelling")
    milp = solve(inst, method="milp")
    assert lab.exact.status == milp.exact.status == "optimal", inst.name
    assert lab.exact.upper_bound == milp.exact.upper_bound
    for res in (lab, milp):
        assert evaluate(inst, res.tour, res.sigma).restored == lab.exact.upper_bound
    assert global_upper_bound(inst).bound >= lab.exact.upper_bound


def test_memory_guard_inside_the_search_keeps_a_valid_bound() -> None:
    """A limit just above the tables: the search starts, then stops cleanly with its bound."""
    inst = generate_family("centre", 1000, 14, 9201)
    full = solve_labelling(inst, None)
    limit_gb = (table_bytes(inst.n) + 20_000) / 2**30
    res = solve_labelling(inst, None, memory_limit_gb=limit_gb)
    st, ex = res.stats, res.exact
    assert ex.status == "memory_limit"
    assert st["upper_bound_source"] in ("root", "relaxation", "search")
    optimum = full.exact.upper_bound
    assert ex.lower_bound <= optimum <= ex.upper_bound
    assert evaluate(inst, res.tour, res.sigma).feasible


def test_tables_that_cannot_fit_fail_cleanly_with_the_relaxation_bound() -> None:
    inst = generate_family("uniform", 600, 10, 9301)
    full = solve_labelling(inst, None)
    res = solve_labelling(inst, None, memory_limit_gb=1e-6)
    st, ex = res.stats, res.exact
    assert ex.status == "memory_limit" and st["upper_bound_source"] == "relaxation"
    assert st["labels"] == 0 and st["rounds"] == 0
    assert ex.lower_bound <= full.exact.upper_bound <= ex.upper_bound


def test_stopped_milp_reports_the_tighter_bound() -> None:
    inst = read_instance(INSTANCES / "paper-s500-n15-i1.json")  # proven optimum 31
    start = solve_labelling(inst, None, time_limit=0.01)  # its incumbent: a start for the MILP
    plan = (np.asarray(start.tour), np.asarray(start.sigma))
    res = solve(inst, method="milp", time_limit=2.0, incumbent_plan=plan)
    st, ex = res.stats, res.exact
    assert ex.status == "time_limit"
    assert st["upper_bound_source"] in ("milp", "relaxation")
    assert ex.upper_bound >= 31
    restored = evaluate(inst, res.tour, res.sigma).restored
    assert ex.gap == pytest.approx((ex.upper_bound - restored) / ex.upper_bound)


def test_cli_exact_stopped_by_its_time_limit_writes_plan_bound_and_gap(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    inst = generate_family("uniform", 1000, 16, 9401)  # the MILP does not close N = 16 in 2 s
    path = tmp_path / "u16.json"
    write_instance(inst, path)
    sol = tmp_path / "sol.json"
    code = main(["solve", str(path), "--algorithm", "exact", "--time-limit", "2",
                 "--param", "incumbent=cheap", "--param", "method=milp", "--out", str(sol)])
    assert code == 0
    data = json.loads(sol.read_text())
    assert data["status"] == "time_limit" and data["feasible"]
    assert data["upper_bound"] <= global_upper_bound(inst).bound  # the tighter of two
    assert data["upper_bound_source"] in ("milp", "relaxation")
    assert data["gap"] == pytest.approx((data["upper_bound"] - data["restored"]) /
                                        data["upper_bound"])  # fmt: skip
    assert 0 < data["gap"] < 1
    assert main(["verify", str(path), str(sol)]) == 0
    assert "feasible   yes" in capsys.readouterr().out


def _reference_plan(family: str, name: str):
    """The instance, its committed reference plan (tour, sigma) and its restored total."""
    import pandas as pd

    ref = pd.read_csv(INSTANCES.parent / "results" / "exact" / f"{family}.csv")
    row = ref.set_index("instance").loc[name]
    inst = read_instance(INSTANCES / f"{name}.json")
    plan = (inst.tour_from_ids(json.loads(row["tour"])), np.array(json.loads(row["sigma"])))
    return inst, plan, int(row["restored"])


def test_relaxation_proves_seedcap_n25_without_tables() -> None:
    """Above 21 areas the relaxation is tried first: a plan that meets it is optimal at once."""
    inst, plan, restored = _reference_plan("seedcap", "seedcap-s500-n25-i1")
    res = solve_labelling(inst, plan)
    st, ex = res.stats, res.exact
    assert ex.status == "optimal" and st["upper_bound_source"] == "relaxation"
    assert st["labels"] == 0 and st["peak_memory_mb"] == 0
    assert ex.upper_bound == global_upper_bound(inst).bound == restored


def test_stopped_search_whose_plan_meets_the_bound_is_optimal() -> None:
    """hard-s900-n30-i2 (17 restorable areas): once stopped, the bound equals the plan's 49."""
    inst, plan, restored = _reference_plan("hard", "hard-s900-n30-i2")
    res = solve_labelling(inst, plan, time_limit=0.01)  # stops before the search starts
    st, ex = res.stats, res.exact
    assert st["labels"] == 0
    assert ex.status == "optimal" and ex.gap == 0.0
    assert ex.upper_bound == ex.lower_bound == restored
    assert st["upper_bound_source"] in ("root", "relaxation")
    assert st["target_proved_infeasible"] == ex.upper_bound + 1
