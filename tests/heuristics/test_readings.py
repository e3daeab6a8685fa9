"""The readings (issue 12): today's plans kept, every reading runs, one budget unit honoured."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from grassland.heuristics.coop_dp import neighbourhood_perms
from grassland.heuristics.ha import distance_ha, tour_lengths
from grassland.heuristics.params import TODAY, HeuristicParams
from grassland.heuristics.seeding import allocate_batch, counter_for

from grassland.app import algorithms
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES

DATA = Path(__file__).parent / "data"
#: The budgeted heuristics: every one of them must spend a budget to within 1 %.
BUDGETED = ("chapbilm", "chapbil", "chails", "coop-dp", "ha-pbilm", "ha-pbil", "ha-ils",
            "ortools-pbilm", "ortools-pbil", "ortools-ils")  # fmt: skip
SMALL = {"generations": 4, "neighbourhood": 6, "population": 6, "iterations": 8}


def _fixture() -> list[dict[str, Any]]:
    return json.loads((DATA / "today_plans.json").read_text())  # type: ignore[no-any-return]


def _case_id(c: dict[str, Any]) -> str:
    return f"{c['instance']}-{c['algorithm']}-{c['seed']}"


@pytest.mark.parametrize("case", _fixture(), ids=_case_id)
def test_todays_readings_give_todays_plans(case: dict[str, Any]) -> None:
    """Plans written by commit b0bd558's code (tests/data/today_plans.json), same seed."""
    inst = read_instance(INSTANCES / f"{case['instance']}.json")
    params = dict(case["params"])
    if case["algorithm"] != "coop-dp":
        params.update(TODAY)
    res = algorithms.run(case["algorithm"], inst, seed=case["seed"], params=params)
    assert res.tour is not None and res.sigma is not None
    assert res.tour.tolist() == case["tour"] and res.sigma.tolist() == case["sigma"]


READINGS = [
    {"infeasible": "reject", "redraws": 2},
    {"infeasible": "drop"},
    {"infeasible": "penalty"},
    {"pbil_model": "carried"},
    {"selection": "tournament", "tournament_size": 3},
    {"ha_loop": "full"},
    {"ils_budget": "iterations"},
    {"infeasible": "penalty", "pbil_model": "carried", "selection": "tournament"},
]


def _reading_id(r: dict[str, Any]) -> str:
    return ",".join(f"{k}={v}" for k, v in r.items())


@pytest.mark.parametrize("reading", READINGS, ids=_reading_id)
@pytest.mark.parametrize("alg", ["chapbilm", "chapbil", "chails", "ha-pbil", "ortools-pbilm"])
def test_every_reading_gives_a_feasible_seeded_plan(alg: str, reading: dict[str, Any]) -> None:
    inst = read_instance(INSTANCES / "paper-s900-n15-i2.json")
    params = {**SMALL, **reading}
    a = algorithms.run(alg, inst, seed=4, params=params)
    b = algorithms.run(alg, inst, seed=4, params=params)
    assert a.tour is not None and a.sigma is not None and b.sigma is not None
    assert a.sigma.tolist() == b.sigma.tolist() and a.tour.tolist() == b.tour.tolist()
    assert evaluate(inst, a.tour, a.sigma).feasible
    assert a.stats["evaluations"] > 0


@pytest.mark.parametrize("params", [{"infeasible": "sometimes"}, {"pbil_model": "global"},
                                    {"selection": "roulette"}, {"ha_loop": "half"},
                                    {"ils_budget": "double"}, {"redraws": -1},
                                    {"tournament_size": 0}])  # fmt: skip
def test_bad_readings_are_input_errors(params: dict[str, Any]) -> None:
    with pytest.raises(InputError):
        HeuristicParams.from_kwargs(params)


@pytest.mark.parametrize("alg", BUDGETED)
@pytest.mark.parametrize("budget", [30_000, 200_000])
def test_a_budget_is_spent_to_within_one_percent(alg: str, budget: int) -> None:
    """At ``max_evaluations = B``, the counted evaluations of every heuristic are within 1 %."""
    inst = read_instance(INSTANCES / "paper-s1000-n15-i3.json")
    res = algorithms.run(alg, inst, seed=2, params={"max_evaluations": budget})
    assert res.tour is not None and res.sigma is not None
    assert evaluate(inst, res.tour, res.sigma).feasible
    assert abs(res.stats["evaluations"] - budget) <= 0.01 * budget, res.stats["evaluations"]


@pytest.mark.parametrize(
    "reading",
    [{"ha_loop": "full"}, {"pbil_model": "carried"}, {"infeasible": "reject"},
     {"ils_budget": "iterations"}],
)  # fmt: skip
@pytest.mark.parametrize("alg", ["chapbilm", "chails", "ha-ils"])
def test_the_budget_holds_under_every_reading(alg: str, reading: dict[str, Any]) -> None:
    inst = read_instance(INSTANCES / "paper-s600-n15-i2.json")
    res = algorithms.run(alg, inst, seed=1, params={**reading, "max_evaluations": 50_000})
    assert res.sigma is not None
    assert abs(res.stats["evaluations"] - 50_000) <= 500


@pytest.mark.parametrize("alg", BUDGETED)
def test_a_time_limit_stops_every_heuristic(alg: str) -> None:
    inst = read_instance(INSTANCES / "paper-s1000-n15-i1.json")
    algorithms.run(alg, inst, seed=0, params={"max_evaluations": 2000})  # compile outside the clock
    start = time.perf_counter()
    res = algorithms.run(alg, inst, seed=0, time_limit=0.05,
                         params={"max_evaluations": 10**9})  # fmt: skip
    assert time.perf_counter() - start < 3.0
    assert res.tour is not None and evaluate(inst, res.tour, res.sigma).feasible


def test_ils_budget_pbil_spends_pbils_count_per_tour() -> None:
    """``ils_budget="pbil"``: each tour's ILS stops at the first kick past NP x T_max."""
    inst = read_instance(INSTANCES / "paper-s800-n15-i1.json")
    p = HeuristicParams(ils_budget="pbil")
    tours = np.stack([np.random.default_rng(s).permutation(inst.n) for s in range(8)])
    counter = counter_for(inst)
    allocate_batch(inst, tours, "ils", p, np.random.default_rng(0), counter)
    per_tour = counter.evaluations / len(tours)
    assert 800 <= per_tour <= 800 * 1.1


def test_mrels_steps_count_their_fraction() -> None:
    """Greedy = one full plan (sigma = 1) + MRELS steps at (p + 1) / (n + 1) each."""
    from grassland.heuristics.mrels import mrels_plain

    inst = read_instance(INSTANCES / "paper-s700-n15-i3.json")
    tour = np.arange(inst.n, dtype=np.int64)
    counter = counter_for(inst)
    allocate_batch(inst, tour[None, :], "greedy", HeuristicParams(), np.random.default_rng(0),
                   counter)  # fmt: skip
    ref = mrels_plain(inst, tour, np.ones(inst.n, dtype=np.int64))
    assert counter.legs == (inst.n + 1) + ref.legs
    assert counter.evaluations == pytest.approx(1 + ref.evaluations)
    assert 1 < counter.evaluations < 1 + ref.sigma.sum() * inst.n


def test_full_ha_loop_ends_at_a_local_optimum() -> None:
    inst = read_instance(INSTANCES / "paper-s500-n15-i2.json")
    res = algorithms.run("chapbilm", inst, seed=3, params={"ha_loop": "full", "iterations": 10})
    assert res.stats["generations_run"] < 91  # stopped when no neighbour restored more
    tour = distance_ha(inst, HeuristicParams(ha_loop="full"), np.random.default_rng(0))
    lengths = tour_lengths(inst, tour[neighbourhood_perms(inst.n)])
    assert lengths.min() >= tour_lengths(inst, tour[None, :])[0] - 1e-9


def test_compare_max_evaluations_reaches_every_search_and_the_store(tmp_path: Path) -> None:
    """``compare --max-evaluations B``: the budgeted runs store counts within 1 % of B; greedy
    and ortools-dp take no budget and store their own count."""
    import shutil

    from grassland.app.cli import main
    from grassland.app.store import Store

    d = tmp_path / "instances"
    d.mkdir()
    shutil.copy(INSTANCES / "paper-s700-n15-i4.json", d)
    out = tmp_path / "results"
    algs = "chapbilm,chails,coop-dp,ha-pbil,ortools-ils,ortools-dp,greedy"
    argv = ["compare", "--set", "paper", "--runs", "1", "--algorithms", algs,
            "--max-evaluations", "20000", "--instances-dir", str(d), "--out-dir", str(out),
            "--jobs", "1", "--no-progress", "--no-report"]  # fmt: skip
    assert main(argv) == 0
    with Store(out / "campaign" / "runs.sqlite") as store:
        rows = store.frame()
    assert len(rows) == 7 and (rows["status"] == "ok").all()
    by = dict(zip(rows["algorithm"], rows["evaluations"], strict=True))
    for alg in ("chapbilm", "chails", "coop-dp", "ha-pbil", "ortools-ils"):
        assert abs(by[alg] - 20000) <= 200, (alg, by[alg])
    assert by["ortools-dp"] <= 2 and 1 < by["greedy"] < 1000  # one plan + MRELS's steps
    assert main([*argv[:-4], "--max-evaluations", "0", *argv[-4:]]) == 2

