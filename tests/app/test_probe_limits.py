"""Issue 26, limits a user can rely on: regression cases of the outside probe.

The time limit holds for the command (the budget counts from the command's or task's start), a
stopped run keeps a first plan (and ``exact`` a proven bound), ``-q`` keeps the final counts and
the benchmark entry points refuse bad input in one line with exit status 2. Wall-clock promises
are measured by ``python -m benchmarks.time_limits --command`` (results/bench), not timed here.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest

from grassland.app import algorithms, runner, validate
from grassland.app.algorithms import AlgorithmSpec
from grassland.app.cli import main
from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance
from grassland.core.result import Result

ROOT = Path(__file__).resolve().parents[2]
N5 = sorted((ROOT / "instances").glob("small-s500-n5-*.json"))

DEAF = textwrap.dedent(
    """
    import time
    from grassland.core.result import Result

    def solve(inst, *, seed, time_limit, **kw):
        time.sleep(60)  # never looks at the clock, publishes nothing
        return Result(None, None)
    """
)


def test_run_window_counts_from_the_start_and_keeps_a_reserve():
    end, kill = runner.run_window(5.0, 100.0, 1000)
    reserve = runner.post_reserve(5.0, 1000)
    assert 0 < reserve <= 0.25 * runner.slack(5.0)
    assert end == pytest.approx(105.0 - reserve)
    assert kill == pytest.approx(100.0 + runner.hard_stop(5.0) - reserve)
    assert kill + reserve <= 100.0 + 5.0 + runner.slack(5.0)


def test_the_command_start_is_this_process_start():
    started = runner.command_started()
    assert started <= time.perf_counter()
    assert started <= runner._IMPORTED + 0.05  # the process began before this module loaded


def test_first_plan_is_the_nearest_neighbour_tour_with_one_unit_each():
    from grassland.core.tours import nearest_neighbour_tour

    inst = read_instance(N5[0])
    tour, sigma = runner.first_plan(inst)
    assert tour == nearest_neighbour_tour(inst).tolist() and sigma == [1] * inst.n
    assert evaluate(inst, tour, sigma).feasible
    tiny = inst.replace(battery_capacity=1.0)
    assert runner.first_plan(tiny) is None


def test_a_killed_run_returns_the_first_plan_and_says_so(tmp_path, monkeypatch):
    (tmp_path / "deaf_probe_mod.py").write_text(DEAF)
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = AlgorithmSpec("deaf-probe", "reference", "deaf_probe_mod:solve", "test double")
    monkeypatch.setitem(algorithms.REGISTRY, spec.name, spec)
    inst = read_instance(N5[0])
    guard = runner.Guard(None)
    try:
        res = guard.run(spec, inst, 0, 0.2, {}, fallback=runner.first_plan(inst))
    finally:
        guard.close()
    assert res.tour is not None and int(res.sigma.sum()) == inst.n
    assert res.stop == "time_limit"
    assert "nearest-neighbour tour with one unit per area" in res.stats["stopped"]


def test_a_stopped_run_without_any_plan_says_why():
    res = runner._stopped_result(1.0, 1.8, None)
    assert res.tour is None and "infeasible" in res.stats["stopped"]


def test_a_stopped_outside_run_without_a_plan_does_not_blame_the_instance():
    """An outside algorithm gets no first plan of the suite's: its stop without a plan says
    so, not that the nearest-neighbour plan is infeasible (it was never tried)."""
    res = runner._stopped_result(1.0, 1.8, None, own_plans_only=True)
    assert res.tour is None and "infeasible" not in res.stats["stopped"]
    assert "only the plans it published itself" in res.stats["stopped"]


def test_quick_upper_bound_is_a_bound_on_every_reference():
    refs = pd.read_csv(ROOT / "results" / "exact" / "n8.csv")
    checked = 0
    for r in refs.itertuples():
        path = ROOT / "instances" / f"{r.instance}.json"
        if not path.exists() or pd.isna(r.restored):
            continue
        ub = runner.quick_upper_bound(read_instance(path))
        assert ub is not None and ub >= r.restored, r.instance
        checked += 1
    assert checked >= 10


def test_a_stopped_exact_run_reports_a_proven_bound():
    inst = read_instance(N5[0])
    stopped = runner._stopped_result(1.0, 1.8, runner.first_plan(inst), first=True)
    res = runner._with_bound(algorithms.get("exact"), inst, None, stopped)
    assert res.exact is not None and res.exact.status == "time_limit"
    assert res.exact.upper_bound == runner.quick_upper_bound(inst) >= res.exact.lower_bound
    other = runner._with_bound(algorithms.get("greedy"), inst, None, Result(None, None))
    assert other.exact is None


def test_solve_with_a_limit_checks_a_builtin_parameter_in_the_child(tmp_path):
    out = tmp_path / "o.json"
    argv = ["solve", str(N5[0]), "-a", "chapbilm", "--time-limit", "5", "--param",
            "generations=-3", "--out", str(out)]  # fmt: skip
    assert main(argv) == 2
    assert not out.exists()


def test_validate_algorithm_can_skip_importing_a_builtin():
    assert validate.algorithm("exact", load=False) == "exact"
    assert validate.builtin("exact") and not validate.builtin("nope")


def test_solve_called_in_process_counts_from_the_call(tmp_path):
    """``main(argv)`` (tests, library use) counts from the call, not the process's start."""
    out = tmp_path / "o.json"
    assert main(["solve", str(N5[0]), "-a", "greedy", "--time-limit", "60", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["feasible"] and "stopped" not in data


def test_compare_quiet_prints_the_final_counts(tmp_path, capsys):
    argv = ["-q", "compare", "--instances", str(N5[0]), "--algorithms", "greedy", "--runs", "1",
            "--jobs", "1", "--out-dir", str(tmp_path), "--no-report"]  # fmt: skip
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "1 run(s) stored now (0 failed)" in err
    assert "campaign " not in err  # the banner stays quiet


@pytest.mark.parametrize(
    "argv",
    [
        ["-m", "benchmarks", "--only", "nope"],
        ["-m", "benchmarks", "--bogus"],
        ["-m", "benchmarks.time_limits", "--cases", "x"],
        ["-m", "benchmarks.time_limits", "--algorithms", "nope"],
        ["-m", "benchmarks.time_limits", "{file}"],
        ["-m", "benchmarks.scale", "--bogus"],
        ["-m", "benchmarks.labelling", "nope"],
        ["-m", "benchmarks.heuristics", "--out-dir", "{file}/x"],
        ["-m", "benchmarks.field", "--sites", "0"],
    ],
    ids=lambda a: " ".join(a[1:]),
)
def test_benchmark_entry_points_refuse_bad_input_in_one_line(argv, tmp_path):
    file = tmp_path / "a-file"
    file.write_text("")
    argv = [a.replace("{file}", str(file)) for a in argv]
    proc = subprocess.run([sys.executable, *argv], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, check=False)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0] and "Traceback" not in proc.stderr
