"""How a run ended (``Result.stop``), and the instance's one form on its way to the run.

``stop`` is ``done``, ``time_limit``, ``memory_limit`` (tests/app/test_memory_stop.py),
``budget`` or ``interrupted``; it is written to solution files as ``stop`` and to the run record's
``stats``, never as the exact solver's ``status`` (``RunRecord.exact_status``).
"""

from __future__ import annotations

import pickle
import textwrap
from types import MappingProxyType

import numpy as np
import pytest

from grassland.app import algorithms, campaign, runner
from grassland.core.generator import generate
from grassland.core.instance import dumps_instance
from grassland.core.solution import build_solution

SPIN = textwrap.dedent(
    '''
    """Test double: publishes one plan, then never returns (the guard kills it)."""
    import time
    import numpy as np
    from grassland.core import budget
    from grassland.core.instance import Instance
    from grassland.core.result import Result

    def solve(inst: Instance, *, seed, time_limit) -> Result:
        budget.publish(np.arange(inst.n), np.full(inst.n, 2, dtype=np.int64))
        while True:
            time.sleep(0.01)
    '''
)


@pytest.fixture()
def spin(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> str:
    folder = tmp_path_factory.mktemp("spin")
    (folder / "spin_stop_mod.py").write_text(SPIN)
    monkeypatch.syspath_prepend(str(folder))
    return "spin_stop_mod:solve"


@pytest.fixture(scope="module")
def inst():
    return generate(500, 5, 1, "paper")


def test_a_killed_run_is_a_time_limit_stop_not_a_status(spin, inst):
    res = runner.run(spin, inst, seed=0, time_limit=0.2, isolate=True)
    assert res.stop == "time_limit" and res.exact is None
    assert res.stats.stopped.startswith("killed ") and res.sigma.tolist() == [2] * inst.n
    data, ev = build_solution(inst, spin, 0, res)
    assert ev is not None and ev.feasible
    assert data["stop"] == "time_limit" and "status" not in data and "killed" in data["stopped"]


def test_a_finished_run_is_done(inst):
    res = runner.run("greedy", inst, seed=0, isolate=True)
    assert res.stop == "done" and res.stats.stopped is None


def test_a_cooperative_run_says_budget_or_time_limit(inst):
    spent = algorithms.run("chapbil", inst, seed=1, params={"max_evaluations": 300})
    assert spent.stop == "budget" and spent.stats.evaluations >= 300
    big = generate(1000, 30, 1, "paper")
    timed = algorithms.run("chapbil", big, seed=1, time_limit=0.05,
                           params={"generations": 10**6})  # fmt: skip
    assert timed.stop == "time_limit" and timed.runtime_s >= 0.05


def test_a_baseline_that_spent_its_budget_says_budget(inst):
    """The registry's rule for solvers that do not say: counted evaluations reached the budget."""
    res = algorithms.run("ha-pbil", inst, seed=1, params={"max_evaluations": 300})
    assert res.stats.evaluations >= 300 and res.stop == "budget"
    assert algorithms.run("ha-pbil", inst, seed=1).stop == "done"


def test_the_record_keeps_stop_in_its_stats_and_no_exact_status(spin, inst):
    (task,) = campaign.plan_tasks([inst], [algorithms.get(spin)], 1, 1, time_limit=0.2)
    row = campaign.execute(task)
    runner.shutdown()
    assert row.status == "ok" and row.exact_status is None and row.feasible
    assert row.stats["stop"] == row.stop == "time_limit" and "killed" in row.stats["stopped"]
    assert row.replace(stats=None).stop is None  # a row stored before runs said how they ended


def test_an_instance_travels_as_it_is(inst):
    back = pickle.loads(pickle.dumps(inst, protocol=pickle.HIGHEST_PROTOCOL))
    assert back == inst and back.n == inst.n and back.k == inst.k
    for name in ("ids", "q", "unit_energy", "cap", "dist"):
        a, b = getattr(inst, name), getattr(back, name)
        assert np.array_equal(a, b) and not b.flags.writeable, name
    assert isinstance(back.meta, MappingProxyType) and dict(back.meta) == dict(inst.meta)
    assert back.skipped == inst.skipped and dumps_instance(back) == dumps_instance(inst)


def test_a_task_carries_the_parsed_instance_and_reads_text_once(inst):
    (task,) = campaign.plan_tasks([inst], [algorithms.get("greedy")], 1, 1)
    assert task.inst is inst  # the campaign's own object: nothing dumped or parsed per run
    old = campaign.Task(inst.name, dumps_instance(inst), algorithms.get("greedy"), 0, 0, 0)
    assert old.inst == inst and old.key == campaign.Task(
        inst.name, inst, algorithms.get("greedy"), 0, 0, 0).key  # fmt: skip
    again = pickle.loads(pickle.dumps(task))
    assert again.inst == inst and again == task
