"""The reading ``mrels_on`` (issue 24): MRELS on every tour (default) or on the best so far only."""

from __future__ import annotations

import numpy as np
import pytest
from grassland.heuristics.params import HeuristicParams

from grassland.app import algorithms
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES

SMALL = {"generations": 6, "neighbourhood": 8, "population": 6, "iterations": 10}


def _run(alg: str, **params: object) -> tuple[list[int], list[int], float]:
    inst = read_instance(INSTANCES / "paper-s900-n15-i2.json")
    res = algorithms.run(alg, inst, seed=5, params={**SMALL, **params})
    assert res.tour is not None and res.sigma is not None
    assert evaluate(inst, res.tour, res.sigma).feasible
    return res.tour.tolist(), res.sigma.tolist(), float(res.stats["evaluations"])


def test_the_default_is_every_tour() -> None:
    assert HeuristicParams().mrels_on == "tour"
    assert _run("chapbilm") == _run("chapbilm", mrels_on="tour")


def test_best_so_far_allocates_tours_by_pbil_alone() -> None:
    """Under ``best`` the tours cost what CHAPBIL's cost (PBIL alone) plus MRELS on the moves
    only, so fewer evaluations than the default, and the plan is still feasible."""
    _, sigma_b, ev_b = _run("chapbilm", mrels_on="best")
    _, _, ev_t = _run("chapbilm", mrels_on="tour")
    _, _, ev_pbil = _run("chapbil")
    assert ev_pbil <= ev_b < ev_t
    assert min(sigma_b) >= 1


@pytest.mark.parametrize("alg", ["chapbil", "chails", "ha-pbilm", "ortools-pbil"])
def test_the_others_do_not_depend_on_it(alg: str) -> None:
    assert _run(alg, mrels_on="best") == _run(alg, mrels_on="tour")


def test_a_bad_value_is_an_input_error() -> None:
    with pytest.raises(InputError, match="mrels_on"):
        HeuristicParams(mrels_on="sometimes")
    assert np.isfinite(HeuristicParams(mrels_on="best").learning_rate)
