"""``grassland exact-set --jobs N`` / ``--scheduler ADDRESS``: one proof per task, the same file.

A parallel run writes what a serial run writes apart from the timings (``runtime_s``, the
``*_s`` seconds in ``stats`` and the ``.md`` view's timing line and column); a failed task is an
error row and exit 1; a bad flag is one line and exit 2 with nothing written.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest

from grassland.app import exact_set
from grassland.app.cli import main
from grassland.app.records import RunRecord
from grassland.app.references import read_references
from grassland.app.store import params_key
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES

TINY = ("small-s500-n5-i1", "small-s700-n5-i2", "small-s1000-n5-i1")
TIMINGS = {"runtime_s"}


def _copy(tmp_path: Path, names: tuple[str, ...] = TINY) -> Path:
    src = tmp_path / "inst"
    src.mkdir()
    for name in names:
        shutil.copy(INSTANCES / f"{name}.json", src / f"{name}.json")
    return src


def _untimed(path: Path) -> list[dict[str, object]]:
    """The CSV's rows without the timing columns and the seconds inside ``stats``."""
    rows: list[dict[str, object]] = []
    with path.open() as f:
        for row in csv.DictReader(f):
            out: dict[str, object] = {k: v for k, v in row.items() if k not in TIMINGS}
            stats = json.loads(row["stats"]) if row["stats"] else {}
            out["stats"] = {k: v for k, v in stats.items() if not k.endswith("_s")}
            rows.append(out)
    return rows


def _run(src: Path, out: Path, *extra: str) -> int:
    return main(["exact-set", "--set", "small", "--n", "5", "--time-limit", "120",
                 "--instances-dir", str(src), "--out-dir", str(out), *extra])  # fmt: skip


def test_one_task_per_proof_with_the_reference_key() -> None:
    """The tasks carry what the serial command always recorded: seed 0, the parameters
    threads and method, the time limit; a reference row drops the campaign's fields."""
    insts = [read_instance(INSTANCES / f"{name}.json") for name in TINY]
    tasks = exact_set.proof_tasks(insts, 60.0, 2, "ngroute", 1 << 30)
    assert [t.instance for t in tasks] == list(TINY) and {t.seed for t in tasks} == {0}
    params = {"threads": 2, "method": "ngroute", "time_limit": 60.0}
    assert all(t.algorithm == "exact" and t.params_record == params for t in tasks)
    assert all(t.key[3] == params_key(params) and t.memory_limit == 1 << 30 for t in tasks)
    row = RunRecord(instance="a", algorithm="exact", seed=0, params_key="k", run=0,
                    campaign_seed=0, host="node7", finished_at="2026-12-20T00:00:00+00:00")
    ref = exact_set.reference_row(row)
    assert (ref.run, ref.campaign_seed, ref.host, ref.finished_at) == (None, None, None, None)
    assert ref.replace(run=0, campaign_seed=0, host="node7",
                       finished_at="2026-12-20T00:00:00+00:00") == row  # fmt: skip


def test_name_order_puts_numbers_in_numeric_order() -> None:
    names = ["uniform-s1000-n30-i1", "uniform-s500-n30-i2", "uniform-s500-n30-i1",
             "hard-s600-n30-i1"]  # fmt: skip
    assert sorted(names, key=exact_set._name_key) == [
        "hard-s600-n30-i1", "uniform-s500-n30-i1", "uniform-s500-n30-i2",
        "uniform-s1000-n30-i1"]  # fmt: skip


@pytest.mark.slow
def test_two_jobs_write_what_the_serial_run_writes(tmp_path: Path) -> None:
    src = _copy(tmp_path)
    assert _run(src, tmp_path / "serial") == 0
    assert _run(src, tmp_path / "jobs", "--jobs", "2") == 0
    serial, jobs = tmp_path / "serial", tmp_path / "jobs"
    rows = _untimed(serial / "n5.csv")
    assert [r["instance"] for r in rows] == ["small-s500-n5-i1", "small-s700-n5-i2",
                                             "small-s1000-n5-i1"]  # name order  # fmt: skip
    assert all(r["exact_status"] == "optimal" and r["feasible"] == "1" for r in rows)
    assert rows == _untimed(jobs / "n5.csv")
    assert (serial / "n5.solu").read_bytes() == (jobs / "n5.solu").read_bytes()
    assert sorted(p.name for p in jobs.iterdir()) == ["n5.csv", "n5.md", "n5.solu"]  # no temp
    # a reference row carries no campaign fields: the same whichever worker proved it
    for rec in read_references(jobs / "n5.csv"):
        assert rec.host is None and rec.finished_at is None and rec.run is None
        assert rec.params == {"method": "milp", "threads": 1, "time_limit": 120.0}


@pytest.mark.slow
def test_dask_local_cluster_writes_what_the_serial_run_writes(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    src = _copy(tmp_path, TINY[:2])
    assert _run(src, tmp_path / "serial") == 0
    # worker processes, one thread each, as docs/campaigns.md advises: Pyomo swaps the
    # process's sys.stdout while HiGHS runs, which an in-process (threaded) worker would share
    # with this driver
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:  # fmt: skip
        assert _run(src, tmp_path / "dask", "--scheduler", cluster.scheduler_address) == 0
    assert _untimed(tmp_path / "serial" / "n5.csv") == _untimed(tmp_path / "dask" / "n5.csv")
    assert (tmp_path / "serial" / "n5.solu").read_bytes() == (
        tmp_path / "dask" / "n5.solu").read_bytes()  # fmt: skip


@pytest.mark.slow
def test_instance_files_with_a_name(tmp_path: Path) -> None:
    """Files named on the command line: rows in name order, whatever the argument order."""
    src = _copy(tmp_path, TINY[1:])
    out = tmp_path / "out"
    code = main(["exact-set", str(src / f"{TINY[2]}.json"), str(src / f"{TINY[1]}.json"),
                 "--name", "mine", "--time-limit", "120", "--out-dir", str(out)])  # fmt: skip
    assert code == 0
    recs = read_references(out / "mine.csv")
    assert [r.instance for r in recs] == list(TINY[1:])
    assert all(r.exact_status == "optimal" and r.feasible for r in recs)
    assert "# Exact references: mine, limit 120 s" in (out / "mine.md").read_text()


@pytest.mark.slow
def test_a_failed_task_is_an_error_row_and_exit_1(tmp_path: Path) -> None:
    """The labelling refuses 30 areas: an error row with its message, the files whole."""
    big = tmp_path / "uniform-s500-n30-i1.json"
    shutil.copy(INSTANCES / "uniform-s500-n30-i1.json", big)
    out = tmp_path / "out"
    code = main(["exact-set", str(big), "--name", "bad", "--method", "labelling",
                 "--time-limit", "60", "--out-dir", str(out)])  # fmt: skip
    assert code == 1
    (bad,) = read_references(out / "bad.csv")
    assert bad.status == "error" and bad.tour is None and "at most 26" in (bad.error or "")
    assert sorted(p.name for p in out.iterdir()) == ["bad.csv", "bad.md", "bad.solu"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--n", "5", "--jobs", "0"], "--jobs: must be an integer in [1,"),
        (["--n", "5", "--scheduler", "nonsense"], "--scheduler: not a Dask scheduler address"),
        (["--n", "5", "--scheduler", "foo://x:1"], "--scheduler: not a Dask scheduler address"),
        (["--n", "5", "--jobs", "2", "--scheduler", "tcp://h:8786"], "--jobs: not with"),
        (["x.json"], "--name: required with instance files"),
        (["x.json", "--name", "a", "--n", "5"], "--set/--n: not with instance files"),
        (["--n", "5", "--name", "a"], "--name: only with instance files"),
        (["x.json", "--name", "../a"], "--name: expected a plain file stem"),
        (["missing.json", "--name", "a"], "missing.json"),
        (["x.json", "--rescore"], "--rescore: takes no instance files"),
    ],
)
def test_bad_flags_exit_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    out = tmp_path / "exact"
    argv = [str(tmp_path / a) if a.endswith(".json") else a for a in argv]
    assert main(["exact-set", *argv, "--out-dir", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("grassland: error: ") and message in err[0]
    assert not out.exists()


def test_an_unreachable_scheduler_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dask = pytest.importorskip("dask")
    pytest.importorskip("distributed")
    src = _copy(tmp_path, TINY[:1])
    out = tmp_path / "exact"
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        code = _run(src, out, "--scheduler", "tcp://127.0.0.1:9")
    assert code == 2 and not out.exists()
    err = capsys.readouterr().err
    assert "grassland: error: --scheduler: no Dask scheduler answered at tcp://127.0.0.1:9" in err
