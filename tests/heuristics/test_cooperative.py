"""CHAPBILM, CHAPBIL, CHAILS and coop-dp: determinism, plan properties, parameters, history,
the CLI, and quality against proven optima (small budgets; counted, never wall-clock)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from grassland.heuristics.coop_dp import neighbourhood_perms
from grassland.heuristics.params import HeuristicParams

from benchmarks.heuristics import brute_force_optimum
from grassland.app import algorithms
from grassland.app.cli import main
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES

SMALL = {"generations": 6, "neighbourhood": 8, "iterations": 10}
BUDGET = {"chapbilm": SMALL, "chapbil": SMALL, "chails": SMALL,
          "coop-dp": {"restarts": 2, "kicks": 2}}


@pytest.mark.parametrize("alg", list(BUDGET))
def test_same_seed_same_result(alg: str) -> None:
    inst = read_instance(INSTANCES / "small-s800-n8-i2.json")
    a = algorithms.run(alg, inst, seed=3, params=BUDGET[alg])
    b = algorithms.run(alg, inst, seed=3, params=BUDGET[alg])
    assert a.tour is not None and b.tour is not None and a.sigma is not None
    assert a.tour.tolist() == b.tour.tolist()
    assert a.sigma.tolist() == b.sigma.tolist()
    assert a.history is not None and b.history is not None
    assert a.history == b.history  # seconds are timings, left out of equality


@pytest.mark.parametrize("alg", list(BUDGET))
def test_plans_are_valid_over_many_seeds(alg: str) -> None:
    for name in ("small-s500-n6-i4", "paper-s900-n15-i2"):
        inst = read_instance(INSTANCES / f"{name}.json")
        for seed in range(4):
            res = algorithms.run(alg, inst, seed=seed, params=BUDGET[alg])
            assert res.tour is not None and res.sigma is not None
            assert sorted(res.tour.tolist()) == list(range(inst.n))
            assert ((res.sigma >= 1) & (res.sigma <= inst.cap[res.tour])).all()
            ev = evaluate(inst, res.tour, res.sigma)
            assert ev.feasible and ev.total <= inst.energy_limit
            assert res.runtime_s > 0 and res.stats["evaluations"] > 0


def test_history_is_monotone_and_counts_generations() -> None:
    inst = read_instance(INSTANCES / "paper-s700-n15-i1.json")
    res = algorithms.run("chapbilm", inst, seed=0, params=SMALL)
    assert res.history is not None and res.sigma is not None
    gens = res.history.generations
    assert len(gens) == SMALL["generations"]
    assert gens == sorted(gens) and gens[-1] == int(res.sigma.sum())
    evals = [e for e, _ in res.history.evaluations]
    bests = [b for _, b in res.history.evaluations]
    assert evals == sorted(evals) and bests == sorted(bests)
    # one entry per allocated tour: the start plus every neighbour (plus MRELS steps)
    assert len(evals) >= 1 + SMALL["generations"] * SMALL["neighbourhood"]
    assert evals[-1] == round(res.stats["evaluations"])


def test_counted_budget_stops_early() -> None:
    inst = read_instance(INSTANCES / "paper-s700-n15-i1.json")
    res = algorithms.run("chapbil", inst, seed=0, params={**SMALL, "max_evaluations": 1})
    assert res.stats["generations_run"] == 0 and res.tour is not None


def test_paper_defaults() -> None:
    p = HeuristicParams()
    assert (p.generations, p.neighbourhood, p.population, p.iterations) == (91, 36, 10, 80)
    assert (p.learning_rate, p.elite_share) == (0.2, 0.3)


@pytest.mark.parametrize(
    ("alg", "params"),
    [
        ("chapbilm", {"colour": 1}),
        ("chapbilm", {"learning_rate": 1.5}),
        ("chails", {"generations": 0}),
        ("chapbil", {"population": "ten"}),
        ("coop-dp", {"generations": 5}),
        ("coop-dp", {"restarts": 0}),
    ],
)
def test_bad_parameters_are_input_errors(alg: str, params: dict[str, object]) -> None:
    inst = read_instance(INSTANCES / "small-s500-n5-i1.json")
    with pytest.raises(InputError):
        algorithms.run(alg, inst, seed=0, params=params)


def test_neighbourhood_perms_are_distinct_permutations() -> None:
    perms = neighbourhood_perms(6)
    assert len({p.tobytes() for p in perms}) == len(perms)
    assert all(sorted(p.tolist()) == list(range(6)) for p in perms)
    assert not (perms == np.arange(6)).all(axis=1).any()


@pytest.mark.parametrize("name", ["small-s600-n6-i1", "small-s1000-n6-i3", "small-s800-n7-i2"])
def test_quality_against_proven_optima(name: str) -> None:
    """coop-dp must reach the proven optimum; CHAPBILM (reduced budget) within 5 % on average."""
    inst = read_instance(INSTANCES / f"{name}.json")
    opt = brute_force_optimum(inst)["restored"]
    assert opt is not None
    coop = algorithms.run("coop-dp", inst, seed=0)
    assert coop.sigma is not None and int(coop.sigma.sum()) == opt
    got = []
    for seed in range(2):
        res = algorithms.run("chapbilm", inst, seed=seed, params={"generations": 20})
        assert res.sigma is not None
        got.append(int(res.sigma.sum()))
    assert max(got) <= opt
    assert np.mean(got) >= 0.95 * opt


@pytest.mark.parametrize("alg", ["chapbilm", "coop-dp"])
def test_cli_solve_writes_a_verified_plan(alg: str, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "sol.json"
    inst_path = INSTANCES / "small-s700-n6-i5.json"
    flags = ["--generations", "3", "--neighbourhood", "4", "--iterations", "5"]
    args = ["solve", str(inst_path), "--algorithm", alg, "--seed", "2", "--out", str(out)]
    assert main(args + (flags if alg != "coop-dp" else ["--param", "kicks=1"])) == 0
    data = json.loads(out.read_text())
    assert data["feasible"] is True and data["algorithm"] == alg
    assert main(["verify", str(inst_path), str(out)]) == 0
    assert main(args + ["--param", "nonsense=1"]) == 2


def test_threads_do_not_change_the_result() -> None:
    inst = read_instance(INSTANCES / "small-s900-n8-i4.json")
    one = algorithms.run("chapbilm", inst, seed=5, params=SMALL)
    two = algorithms.run("chapbilm", inst, seed=5, params={**SMALL, "threads": 2})
    assert one.tour is not None and two.tour is not None
    assert one.tour.tolist() == two.tour.tolist()
    assert one.history is not None and two.history is not None
    assert one.history == two.history  # seconds are timings, left out of equality
