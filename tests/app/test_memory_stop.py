"""A run stopped by its memory limit keeps the best plan it had published (like the time stop).

The test double publishes plans through :func:`grassland.core.budget.publish`, then asks for more
memory than the run may have: a real ``MemoryError`` (numpy under the guard's address-space limit)
or :class:`~grassland.core.budget.BudgetExceeded` (a solver that estimates its needs first). The
real heuristics are checked too: at c_i = 10^6 PBIL's carried model (N x 10^6 floats) does not fit
256 MB, after the heuristic has published sigma = 1 on its first tour.
"""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from grassland.app import algorithms, campaign, runner
from grassland.app.cli import main
from grassland.core.allocation import min_energy
from grassland.core.evaluator import evaluate
from grassland.core.generator import generate
from grassland.core.instance import Area, Instance, write_instance
from grassland.core.solution import build_solution
from grassland.core.tours import nearest_neighbour_tour

HOG = textwrap.dedent(
    '''
    """Test double: publishes plans, then runs out of memory (or not, with mode="fits")."""
    import numpy as np
    from grassland.core import budget
    from grassland.core.instance import Instance
    from grassland.core.result import Result

    def solve(inst: Instance, *, seed, time_limit, mode="numpy", publish=True) -> Result:
        tour = np.arange(inst.n)
        if publish:
            budget.publish(tour, np.ones(inst.n, dtype=np.int64))       # restored n
            budget.publish(tour, np.full(inst.n, 2, dtype=np.int64))    # restored 2n: the best
            budget.publish(tour[::-1], np.ones(inst.n, dtype=np.int64))  # worse: not kept
        if mode == "numpy":  # 800 GB: refused by the guard's address-space limit
            np.ones(10**11)
        elif mode == "budget":  # a solver that checks its estimate first
            budget.check_memory(1e15, "the test's table")
        return Result(tour=tour, sigma=np.ones(inst.n, dtype=np.int64))

    def nothing(inst: Instance, *, seed, time_limit) -> Result:
        """Out of memory before any plan."""
        return solve(inst, seed=seed, time_limit=time_limit, publish=False)
    '''
)

MB256 = 256 * 2**20


@pytest.fixture()
def hog(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> str:
    """The test double as an outside algorithm (``module:function``, the rich contract)."""
    folder = tmp_path_factory.mktemp("hog")
    (folder / "memory_hog_mod.py").write_text(HOG)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))
    return "memory_hog_mod:solve"


@pytest.fixture()
def inst() -> Instance:
    """Five areas and a battery with room for sigma = 2 everywhere."""
    base = generate(500, 5, 1, "hog")
    out = base.replace(battery_capacity=1.0e9)
    assert evaluate(out, np.arange(5), np.full(5, 2)).feasible
    return out


def big_capacity(n: int) -> Instance:
    """The time-limit bench's instance (benchmarks/time_limits.py): c_i = 10^6, battery twice
    the nearest-neighbour tour's energy with sigma = 1."""
    base = generate(1000, n, 1)
    areas = tuple(Area(a.id, a.x, a.y, a.degradation, 10**6) for a in base.areas)
    inst = base.replace(areas=areas, name=f"big-n{n}")
    battery = 2.0 * min_energy(inst, nearest_neighbour_tour(inst))
    return inst.replace(battery_capacity=float(round(battery)))


@pytest.mark.parametrize("mode", ["numpy", "budget"])
def test_a_guarded_memory_stop_returns_the_best_published_plan(hog, inst, mode):
    res = runner.run(hog, inst, seed=0, params={"mode": mode}, memory_limit=MB256, isolate=True)
    assert res.tour.tolist() == list(range(5)) and res.sigma.tolist() == [2] * 5
    assert res.stop == "memory_limit" and res.exact is None  # a stop, no exact status
    assert res.stats.stopped == res.stats["stopped"]
    assert res.stats["stopped"].startswith("memory limit (256 MB) reached: ")
    assert "last one it published" in res.stats["stopped"]
    data, ev = build_solution(inst, hog, 0, res)  # re-scored by the evaluator
    assert ev is not None and ev.feasible and data["feasible"] is True
    assert data["restored"] == 10 and data["stop"] == "memory_limit" and "status" not in data


def test_an_in_process_memory_stop_returns_the_best_published_plan(hog, inst):
    res = runner.run(hog, inst, params={"mode": "budget"}, memory_limit=MB256, isolate=False)
    assert res.sigma.tolist() == [2] * 5 and res.stop == "memory_limit"
    assert "the test's table needs about" in res.stats["stopped"]


@pytest.mark.parametrize(
    ("mode", "isolate"), [("numpy", True), ("budget", True), ("budget", False)]
)
def test_a_memory_stop_with_nothing_published_has_no_plan(hog, inst, mode, isolate):
    params = {"mode": mode, "publish": False}
    with pytest.raises(runner.RunFailed) as info:
        runner.run(hog, inst, params=params, memory_limit=MB256, isolate=isolate)
    assert info.value.kind == "memory_limit" and "memory limit (256 MB) reached" in str(info.value)


def test_a_run_that_fits_returns_its_own_plan(hog, inst):
    """Publishing does not replace what the run returns when it finishes."""
    res = runner.run(hog, inst, params={"mode": "fits"}, memory_limit=MB256, isolate=True)
    assert res.sigma.tolist() == [1] * 5 and res.stop == "done" and res.stats.stopped is None


def test_cli_memory_stop_writes_the_plan_marked(hog, inst, tmp_path, capsys):
    write_instance(inst, tmp_path / "i.json")
    argv = ["solve", str(tmp_path / "i.json"), "-a", hog, "--memory-limit", "256M",
            "--out", str(tmp_path / "o.json")]  # fmt: skip
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert out.count("\n") == 1 and "restored 10 (feasible, stop memory_limit)" in out
    assert err == ""
    data = json.loads((tmp_path / "o.json").read_text())
    assert data["stop"] == "memory_limit" and data["feasible"] is True and "status" not in data
    assert data["sigma"] == [2] * 5 and "memory limit (256 MB) reached" in data["stopped"]
    assert main(["verify", str(tmp_path / "i.json"), str(tmp_path / "o.json")]) == 0


def test_cli_memory_stop_without_a_plan_is_one_line(hog, inst, tmp_path, capsys):
    write_instance(inst, tmp_path / "i.json")
    argv = ["solve", str(tmp_path / "i.json"), "-a", hog, "--memory-limit", "256M",
            "--param", "publish=false", "--out", str(tmp_path / "o.json")]  # fmt: skip
    assert main(argv) == 1
    out, err = capsys.readouterr()
    assert "restored 0 (INFEASIBLE, stop memory_limit)" in out
    assert err.count("\n") == 1 and err.startswith("grassland: memory limit (256 MB) reached")
    assert "Traceback" not in err
    data = json.loads((tmp_path / "o.json").read_text())
    assert data["stop"] == "memory_limit" and data["tour"] == [] and data["feasible"] is False


def test_campaign_stores_the_memory_stop_as_a_run_with_its_plan(hog, inst):
    spec = algorithms.get(hog)
    (with_plan,) = campaign.plan_tasks([inst], [spec], 1, 1, {hog: {"mode": "numpy"}},
                                       memory_limit=MB256)  # fmt: skip
    row = campaign.execute(with_plan)
    assert row.status == "ok" and row.exact_status is None  # not an exact solver's status
    assert row.stats["stop"] == "memory_limit"
    assert row.feasible is True and row.restored == 10
    (without,) = campaign.plan_tasks([inst], [spec], 1, 1, {hog: {"publish": False}},
                                     memory_limit=MB256)  # fmt: skip
    row = campaign.execute(without)
    assert row.status == "error" and row.error.startswith("memory_limit: memory limit (256 MB)")


@pytest.mark.parametrize("name", ["chapbilm", "ha-ils"])
def test_a_heuristic_out_of_memory_keeps_sigma_one(name, tmp_path, capsys):
    """PBIL's carried model (50 x 10^6 floats, 381 MB) and ILS's tables do not fit 256 MB; both
    heuristics published sigma = 1 on their first tour before: that plan comes back."""
    inst = big_capacity(50)
    write_instance(inst, tmp_path / "i.json")
    argv = ["solve", str(tmp_path / "i.json"), "-a", name, "--memory-limit", "256M",
            "--time-limit", "30", "--out", str(tmp_path / "o.json")]  # fmt: skip
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "restored 50 (feasible, stop memory_limit)" in out and err == ""
    data = json.loads((tmp_path / "o.json").read_text())
    assert data["sigma"] == [1] * 50 and data["stop"] == "memory_limit"
    assert sorted(data["tour"]) == [a.id for a in inst.areas]
    if name == "chapbilm":  # its first tour is the nearest-neighbour one
        assert data["tour"] == inst.tour_to_ids(nearest_neighbour_tour(inst))


def test_the_time_limit_bench_marks_a_memory_stop_with_its_plan(hog, inst):
    import pandas as pd

    from benchmarks.time_limits import _memory_line, _one

    rows = [_one(hog, inst, 1.0), _one("memory_hog_mod:nothing", inst, 1.0)]
    assert rows[0]["stop"] == "memory_limit" and rows[0]["restored"] == 10
    assert rows[0]["note"].startswith("memory limit (4.0 GB) reached")
    assert rows[1]["stop"] == "memory_limit" and rows[1]["restored"] is None
    line = _memory_line(pd.DataFrame(rows))
    assert line.startswith("2 stopped by the memory limit: 1 returned the plan they had published")


def test_the_bench_re_runs_only_the_chosen_tables(tmp_path):
    import pandas as pd

    from benchmarks.time_limits import _merge

    cols = {"instance": "i", "time_limit_s": 1.0, "stop": "self", "restored": 5, "note": ""}
    old = pd.DataFrame([{**cols, "n": n, "capacity": c, "algorithm": a}
                        for n, c in ((50, 35), (1000, 10**6)) for a in ("greedy", "chapbilm")])
    old.to_csv(tmp_path / "time_limits.csv", index=False)
    ctrl = pd.DataFrame([{"algorithm": "greedy", "ctrl_c_s": 0.03, "exit": 130, "note": "",
                          "traceback": False}])  # fmt: skip
    ctrl.to_csv(tmp_path / "time_limits_ctrl_c.csv", index=False)
    new = pd.DataFrame([{**cols, "n": 1000, "capacity": 10**6, "algorithm": "chapbilm",
                         "stop": "memory_limit", "restored": 1000}])  # fmt: skip
    df, ctrl_after = _merge(tmp_path, new, pd.DataFrame(), ["chapbilm"], [(1000, 10**6)])
    assert len(df) == 4 and df["stop"].tolist().count("memory_limit") == 1
    kept = df[(df["n"] == 50) & (df["algorithm"] == "chapbilm")]
    assert kept["stop"].tolist() == ["self"]  # the other table's row is not touched
    assert ctrl_after["exit"].tolist() == [130] and ctrl_after["note"].tolist() == [""]
