"""A stopped exact run keeps the bound it proved (``budget.publish_bound``), not only the quick
bound the driver can compute after the kill."""

from __future__ import annotations

import time

import numpy as np
import pytest

from grassland.app import algorithms, runner
from grassland.core import budget
from grassland.core.generator import generate
from grassland.core.instance import Instance
from grassland.core.result import Result

PROVED = 17  # what the fake solver "proves": between its plan (n units) and the quick bound


def proves_then_hangs(inst: Instance, *, seed: int, time_limit: float | None) -> Result:
    """Publishes a plan of one unit per area and a proven bound, then never returns."""
    tour = np.arange(inst.n, dtype=np.int64)
    budget.publish(tour, np.ones(inst.n, dtype=np.int64))
    budget.publish_bound(PROVED + 3)
    budget.publish_bound(PROVED)  # the least one counts
    budget.publish_bound(PROVED + 1)
    time.sleep(600)
    raise AssertionError("killed long before")


@pytest.fixture
def fake_exact() -> str:
    name = "test-proves-then-hangs"
    algorithms.register(algorithms.AlgorithmSpec(
        name, "exact", f"{__name__}:proves_then_hangs", "a bound, then a hang"))  # fmt: skip
    yield name
    algorithms.REGISTRY.pop(name)
    runner.shutdown()


@pytest.mark.skipif(not runner.isolation_available(), reason="needs fork")
def test_a_killed_exact_run_reports_the_bound_it_published(fake_exact: str) -> None:
    inst = generate(500, 8, 1)
    quick = runner.quick_upper_bound(inst)
    assert quick is not None and quick > PROVED >= inst.n  # the test means something
    result = runner.run(fake_exact, inst, seed=0, time_limit=0.5, isolate=True)
    assert result.exact is not None
    assert result.exact.upper_bound == PROVED
    assert result.stats["upper_bound_method"] == "the least bound the stopped run had proved"
    assert result.sigma is not None and int(np.sum(result.sigma)) == inst.n


def test_publish_bound_without_a_guard_does_nothing() -> None:
    budget.publish_bound(3)  # no sink: no error, nothing kept
    seen: list[int] = []
    with budget.publishing_bounds(seen.append):
        budget.publish_bound(5)
        budget.publish_bound(None)
    budget.publish_bound(7)
    assert seen == [5]
