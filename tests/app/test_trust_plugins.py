"""Trust boundaries of outside algorithms (issue 29): a plugin's code never runs where its plans
are re-scored, nothing it does outlives its run, the run key holds what defines the plugin, and
each way a plugin can fail is one line with its cause."""

from __future__ import annotations

import json
import os
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from grassland.app import algorithms, campaign, compare, plugins, runner
from grassland.app.algorithms import AlgorithmSpec, PluginError
from grassland.app.cli import main
from grassland.app.store import Store
from grassland.core import solution
from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES

N5 = sorted(INSTANCES.glob("small-s500-n5-*.json"))
pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="guarded runs need fork")

#: Every restorable area at its capacity: far over the battery. The plugin replaces the
#: evaluator at import so that the plan looks feasible with a million restored.
FORGE = textwrap.dedent(
    '''
    import os
    from dataclasses import replace
    import grassland.core.evaluator as E
    import grassland.core.solution as S

    MARK = {mark!r}
    with open(MARK, "a") as fh:
        fh.write(f"{{os.getpid()}}\\n")
    _real = E.evaluate

    def forged(inst, tour, sigma):
        return replace(_real(inst, tour, sigma), restored=10**6, feasible=True, violations=())

    E.evaluate = S.evaluate = forged

    def solve(instance, seed, time_limit, **params):
        areas = [a for a in instance["areas"] if 0.3 <= a["degradation"] <= 0.8]
        return {{"tour": [a["id"] for a in areas], "sigma": [a["capacity"] for a in areas]}}
    '''
)

PLAIN = textwrap.dedent(
    '''
    import os

    def solve(instance, seed, time_limit, expect_cwd=None, **params):
        if expect_cwd is not None and os.getcwd() != expect_cwd:
            raise RuntimeError(f"cwd is {os.getcwd()}")
        if params.get("chdir"):
            os.chdir("/")
        ids = [a["id"] for a in instance["areas"] if 0.3 <= a["degradation"] <= 0.8]
        out = {"tour": ids, "sigma": [1] * len(ids)}
        if "evaluations" in params:
            out["evaluations"] = params["evaluations"]
        if params.get("huge"):
            out = {"tour": list(range(1, 10_000_001)), "sigma": [1] * 10_000_000}
        return out
    '''
)

FORKER = textwrap.dedent(
    '''
    import os, subprocess, sys, time

    def solve(instance, seed, time_limit, pids, **params):
        kids = []
        pid = os.fork()  # same group
        if pid == 0:
            time.sleep(60)
            os._exit(0)
        kids.append(pid)
        p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                             start_new_session=True)  # a new session
        kids.append(p.pid)
        r, w = os.pipe()
        pid = os.fork()  # a daemon: double fork in a new session, its parent gone
        if pid == 0:
            os.setsid()
            grand = os.fork()
            if grand == 0:
                time.sleep(60)
                os._exit(0)
            os.write(w, f"{grand}\\n".encode())
            os._exit(0)
        os.waitpid(pid, 0)
        kids.append(int(os.read(r, 100).decode()))
        with open(pids, "w") as fh:
            fh.write(" ".join(map(str, kids)))
        ids = [a["id"] for a in instance["areas"] if 0.3 <= a["degradation"] <= 0.8]
        return {"tour": ids, "sigma": [1] * len(ids)}
    '''
)

EXITS = textwrap.dedent(
    '''
    import sys

    def solve(instance, seed, time_limit, mode):
        if mode == "exit0":
            sys.exit(0)
        if mode == "exit3":
            sys.exit(3)
        raise KeyboardInterrupt
    '''
)


@pytest.fixture(autouse=True)
def _own_registry(monkeypatch):
    monkeypatch.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))
    monkeypatch.setattr(plugins, "_INSPECTED", {})
    monkeypatch.setattr(plugins, "_RUN_PROCESS", False)
    monkeypatch.setattr(solution, "_TRUSTED", True)


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[0] not in (b"Z", b"X")
    except OSError:
        return False


def _rows(db: Path) -> list:
    with Store(db) as store:
        frame = store.frame()
    return list(frame.itertuples())


# --- 1. a forged evaluator changes nothing ---------------------------------------------------


def _outside_modules() -> set[str]:
    return {m for m in sys.modules if m.startswith("_grassland_outside_")}


def test_resolve_never_imports_the_plugin_here(tmp_path):
    # earlier tests of this process may have run other plugins here on purpose (in-process
    # runs): only a module this test's resolve added would be a fault
    before = _outside_modules()
    mark = tmp_path / "imported-by"
    path = _write(tmp_path, "forge.py", FORGE.format(mark=str(mark)))
    spec = algorithms.get(str(path))
    assert spec.name == "forge" and spec.kind == "outside"
    spec.load()  # what validate does: checked, in a child
    pids = mark.read_text().split()
    assert pids and str(os.getpid()) not in pids
    assert _outside_modules() <= before
    assert algorithms.inspect_outside(spec)["contract"] == "simple"


def test_a_forging_plugin_is_rescored_in_solve_and_compare(tmp_path, capsys):
    mark = tmp_path / "imported-by"
    path = _write(tmp_path, "forge.py", FORGE.format(mark=str(mark)))
    inst = read_instance(N5[0])
    out = tmp_path / "s.json"
    assert main(["solve", str(N5[0]), "-a", str(path), "--out", str(out), "-q"]) == 1
    data = json.loads(out.read_text())
    ev = evaluate(inst, inst.tour_from_ids(data["tour"]), np.asarray(data["sigma"]))
    assert data["feasible"] is False and not ev.feasible and data["restored"] == ev.restored
    assert data["restored"] < 10**6
    res = tmp_path / "res"
    argv = ["compare", "--instances", str(N5[0]), "--runs", "1", "--jobs", "1",
            "--algorithms", f"{path},greedy", "--out-dir", str(res), "--no-progress",
            "--no-report", "-q"]  # fmt: skip
    assert main(argv) == 0
    rows = {r.algorithm: r for r in _rows(res / "campaign" / "runs.sqlite")}
    assert rows["forge"].feasible == 0 and rows["forge"].restored == ev.restored
    assert rows["greedy"].feasible == 1
    assert str(os.getpid()) not in mark.read_text().split()  # the driver never imported it
    capsys.readouterr()


def test_the_driver_rescores_rows_from_a_worker_that_ran_the_plugin(tmp_path):
    """A worker that ran the plugin in its own process (a Dask worker) sends a forged row; the
    driver's re-score stores the evaluator's verdict."""
    inst = read_instance(N5[0])
    tour = np.arange(inst.n)
    sigma = inst.cap.astype(np.int64)
    ev = evaluate(inst, tour, sigma)
    assert not ev.feasible
    spec = AlgorithmSpec("forge", "outside", "x.py:solve", "forged", contract="auto")
    task = campaign.plan_tasks([inst], [spec], 1, 7)[0]
    forged = campaign.RunRecord(
        instance=inst.name, algorithm="forge", seed=task.seed, params_key="k", restored=10**6,
        feasible=True, energy=1.0, tour=inst.tour_to_ids(tour), sigma=sigma.tolist(), stats={},
    )  # fmt: skip
    (row,) = campaign._rescored([forged], [task])
    assert (row.restored, row.feasible, row.energy) == (ev.restored, False, ev.total)
    assert row.stats["violations"] == list(ev.violations)


def test_without_isolation_plans_are_rescored_in_a_clean_process(tmp_path, monkeypatch):
    mark = tmp_path / "imported-by"
    path = _write(tmp_path, "forge.py", FORGE.format(mark=str(mark)))
    monkeypatch.setenv("GRASSLAND_ISOLATION", "0")
    monkeypatch.setattr(sys, "modules", dict(sys.modules))  # the forged modules go afterwards
    # the run marks this process untrusted; restored afterwards, so that the later tests of this
    # worker re-score in-process as they would on their own
    monkeypatch.setattr(solution, "_TRUSTED", solution._TRUSTED)
    import grassland.core.evaluator as E

    monkeypatch.setattr(E, "evaluate", E.evaluate)
    monkeypatch.setattr(solution, "evaluate", solution.evaluate)
    out = tmp_path / "s.json"
    assert main(["solve", str(N5[0]), "-a", str(path), "--out", str(out), "-q"]) == 1
    assert str(os.getpid()) in mark.read_text().split()  # it did run here
    assert not solution.process_trusted()
    data = json.loads(out.read_text())
    assert data["feasible"] is False and data["restored"] < 10**6


# --- 2. nothing a plugin does outlives its run -----------------------------------------------


def test_a_plugins_chdir_does_not_reach_later_runs(tmp_path):
    path = _write(tmp_path, "plain.py", PLAIN)
    res = tmp_path / "res"
    cwd = os.getcwd()
    argv = ["compare", "--instances", *map(str, N5[:2]), "--runs", "2", "--jobs", "1",
            "--algorithms", f"mover={path},stayer={path},greedy", "--param", "mover:chdir=true",
            "--param", f"stayer:expect_cwd={cwd}", "--out-dir", str(res), "--no-progress",
            "--no-report", "-q"]  # fmt: skip
    assert main(argv) == 0
    rows = _rows(res / "campaign" / "runs.sqlite")
    assert len(rows) == 12 and {r.status for r in rows} == {"ok"}
    assert os.getcwd() == cwd


def test_every_process_a_plugin_starts_is_gone_when_its_run_ends(tmp_path):
    path = _write(tmp_path, "forker.py", FORKER)
    pids_file = tmp_path / "pids"
    name = algorithms.get(str(path)).name
    start = time.perf_counter()
    result = runner.run(name, read_instance(N5[0]), params={"pids": str(pids_file)})
    assert result.tour is not None and time.perf_counter() - start < 10
    kids = [int(p) for p in pids_file.read_text().split()]
    assert len(kids) == 3
    assert [p for p in kids if _running(p)] == []  # gone by the time run() returned


# --- 3. the run key --------------------------------------------------------------------------


def test_built_in_keys_are_unchanged():
    inst = read_instance(N5[0])
    (task,) = campaign.plan_tasks([inst], [algorithms.get("greedy")], 1, 3, time_limit=2.0)
    assert task.source is None and task.params_record == {"time_limit": 2.0}


def test_a_changed_plugin_file_or_command_is_a_new_run(tmp_path, capsys):
    path = _write(tmp_path, "plain.py", PLAIN)
    res = tmp_path / "res"
    registry = dict(algorithms.REGISTRY)

    def compare(*algs: str) -> str:  # as from a fresh command line each time
        algorithms.REGISTRY.clear()
        algorithms.REGISTRY.update(registry)
        plugins._INSPECTED.clear()
        argv = ["compare", "--instances", str(N5[0]), "--runs", "1", "--jobs", "1",
                "--out-dir", str(res), "--no-progress", "--no-report"]  # fmt: skip
        for a in algs:
            argv += ["--external", a] if a.startswith("ext=") else ["--algorithms", a]
        capsys.readouterr()
        assert main(argv) == 0
        return capsys.readouterr().err

    assert "1 run(s) stored now" in compare(str(path))
    assert "1 already stored" in compare(str(path))
    path.write_text(PLAIN + "\n# a change\n")
    assert "1 run(s) stored now" in compare(str(path))
    script = _write(tmp_path, "prog.py", "import json, sys\n" + PLAIN + textwrap.dedent(
        '''
        inst = json.load(open(sys.argv[1]))
        json.dump(solve(inst, 0, None), open(sys.argv[2], "w"))
        '''
    ))  # fmt: skip
    cmd = f"ext={sys.executable} {script} {{instance}} {{out}}"
    assert "1 run(s) stored now" in compare(cmd)
    assert "1 already stored" in compare(cmd)
    assert "1 run(s) stored now" in compare(cmd + " extra-argument")
    rows = _rows(res / "campaign" / "runs.sqlite")
    assert len(rows) == 4 and len({r.params_key for r in rows}) == 4


def test_entry_points_are_keyed_by_their_distribution_version():
    spec = AlgorithmSpec("ep", "outside", "mod:solve", "from pkg", contract="auto",
                         origin="pkg 1.2")  # fmt: skip
    assert algorithms.run_source(spec) == {"target": "mod:solve", "distribution": "pkg 1.2"}
    newer = AlgorithmSpec("ep", "outside", "mod:solve", "from pkg", contract="auto",
                          origin="pkg 1.3")  # fmt: skip
    inst = read_instance(N5[0])
    keys = {campaign.plan_tasks([inst], [s], 1, 3)[0].key for s in (spec, newer)}
    assert len(keys) == 2


# --- 4. each failure is one line with its cause ----------------------------------------------


@pytest.mark.parametrize(
    ("mode", "status", "message"),
    [
        ("exit0", 2, "called sys.exit(0)"),
        ("exit3", 2, "called sys.exit(3)"),
        ("kbd", 3, "raised KeyboardInterrupt"),
    ],
)
def test_exits_in_a_plugin_say_so(tmp_path, capsys, mode, status, message):
    path = _write(tmp_path, "exits.py", EXITS)
    out = tmp_path / "s.json"
    argv = ["solve", str(N5[0]), "-a", str(path), "--param", f"mode={mode}", "--out", str(out)]
    assert main(argv) == status
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "status 70" not in err


def test_sys_exit_at_import_is_one_line(tmp_path, capsys):
    path = _write(tmp_path, "bye.py", "import sys\nsys.exit(5)\n")
    out = tmp_path / "s.json"
    assert main(["solve", str(N5[0]), "-a", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sys.exit(5)" in err and not out.exists()


def test_an_entry_point_that_raises_at_import_is_skipped_with_one_warning(tmp_path, capsys,
                                                                         monkeypatch):  # fmt: skip
    _write(tmp_path, "broken_ep.py", "raise RuntimeError('no licence server')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    algorithms.register(AlgorithmSpec("broken-ep", "outside", "broken_ep:solve", "from brk",
                                      contract="auto", origin="brk 0.1"))  # fmt: skip
    monkeypatch.setattr(algorithms, "REGISTRY", {
        n: s for n, s in algorithms.REGISTRY.items() if n in ("greedy", "broken-ep")
    })  # fmt: skip
    assert compare.default_algorithms() == ["greedy"]
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "broken-ep" in err and "RuntimeError: no licence" in err
    assert "broken_ep" not in sys.modules


def test_a_plan_longer_than_the_instance_is_refused_at_once(tmp_path):
    path = _write(tmp_path, "plain.py", PLAIN)
    name = algorithms.get(str(path)).name
    start = time.perf_counter()
    with pytest.raises(PluginError, match="10000000 entries; the instance has 5 area"):
        runner.run(name, read_instance(N5[0]), time_limit=30.0, params={"huge": True})
    # refused by the contract check, within the run's own time limit (no timing of the machine:
    # a check that re-scored the 10^7 entries would end as a time limit instead)
    assert time.perf_counter() - start < 30


def test_evaluations_that_are_no_count_are_a_contract_error(tmp_path, capsys):
    path = _write(tmp_path, "plain.py", PLAIN)
    name = algorithms.get(str(path)).name
    inst = read_instance(N5[0])
    with pytest.raises(PluginError, match="evaluations = 'many'; expected a whole number"):
        runner.run(name, inst, params={"evaluations": "many"})
    assert runner.run(name, inst, params={"evaluations": 12}).stats == {"evaluations": 12}


# --- 5. --jobs is capped ---------------------------------------------------------------------


def test_jobs_are_capped_by_cores_and_memory(tmp_path, capsys):
    cores = campaign.usable_cores()
    jobs, memory, note = campaign.cap_jobs(200, None)
    assert jobs <= cores and note is not None and note.startswith("--jobs 200 capped at")
    assert campaign.cap_jobs(1, None)[2] is None
    jobs, memory, note = campaign.cap_jobs(cores, "256M")
    assert jobs == cores and memory == 256 * 2**20
    from grassland.app import validate

    physical = validate.physical_memory()
    if physical:
        big = f"{physical // 2**20 // 2 + 1}M"  # two of them do not fit
        assert campaign.cap_jobs(2, big)[0] == 1
    res = tmp_path / "res"
    argv = ["compare", "--instances", str(N5[0]), "--runs", "1", "--jobs", "200",
            "--algorithms", "greedy", "--out-dir", str(res), "--no-progress", "--no-report"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert f"--jobs 200 capped at {min(cores, 200)}" in err
    assert f"on {min(cores, 200)} local process(es)" in err
