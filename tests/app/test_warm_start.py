"""The exact solver's warm start above 60 areas: coop-dp and the nearest-neighbour allocation."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from grassland.app import warm_start
from grassland.core.evaluator import evaluate
from grassland.core.families import generate_family
from grassland.core.instance import Instance


@pytest.fixture(scope="module")
def n70() -> Instance:
    return generate_family("uniform", 500, 70, 1)


def test_warm_start_at_n70_is_feasible_and_never_below_nearest_neighbour(n70: Instance) -> None:
    limit = 10.0  # a share of 0.5 s per candidate
    plan, source = warm_start.find_incumbent(n70, "auto", 0, limit)
    assert plan is not None and source in ("coop-dp", "nearest-neighbour")
    ev = evaluate(n70, plan[0], plan[1])  # re-scored by the one evaluator
    assert ev.feasible and ev.restored == int(np.sum(plan[1])) > 0
    nn = warm_start._nearest_neighbour_incumbent(n70, warm_start.WARM_SHARE * limit)
    assert nn is not None
    nn_ev = evaluate(n70, nn[0], nn[1])
    assert nn_ev.feasible and ev.restored >= nn_ev.restored


def test_coop_dp_is_a_candidate_above_60_areas(
    n70: Instance, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The rule: coop-dp runs at every N (it was skipped above 60) with the same share as the
    nearest-neighbour allocation, and the better feasible plan is handed in."""
    full = warm_start._nearest_neighbour_incumbent(n70, 0.5)
    assert full is not None
    i = int(np.argmax(full[1]))
    less = full[0], full[1] - (np.arange(len(full[1])) == i)  # one unit fewer: still feasible
    assert evaluate(n70, *less).feasible
    calls: list[tuple[str, float | None]] = []

    def coop(inst: Instance, seed: int, time_limit: float | None) -> Any:
        calls.append(("coop-dp", time_limit))
        return full

    def nearest(inst: Instance, time_limit: float | None) -> Any:
        calls.append(("nearest-neighbour", time_limit))
        return less

    monkeypatch.setattr(warm_start, "_coop_dp_incumbent", coop)
    monkeypatch.setattr(warm_start, "_nearest_neighbour_incumbent", nearest)
    plan, source = warm_start.find_incumbent(n70, "auto", 0, 10.0)
    assert sorted(calls) == [("coop-dp", pytest.approx(0.5)),
                             ("nearest-neighbour", pytest.approx(0.5))]  # fmt: skip
    assert source == "coop-dp" and plan is not None
    assert evaluate(n70, *plan).restored == int(full[1].sum())
    calls.clear()
    plan, source = warm_start.find_incumbent(n70, "cheap", 0, 10.0)
    assert source == "nearest-neighbour" and calls == [("nearest-neighbour", pytest.approx(0.5))]
