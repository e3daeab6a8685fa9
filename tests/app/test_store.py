"""The run store: WAL mode, one row per key, records round trip, error rows kept, and a store
checked on open: a damaged file, an altered or deleted row is one line and the file is untouched."""

from __future__ import annotations

import hashlib
import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from grassland.app.cli import main
from grassland.app.records import RunRecord
from grassland.app.store import _V1_COLUMNS, Store, params_key
from grassland.core.errors import InputError


def _rec(**kw) -> RunRecord:
    fields = {
        "instance": "i1", "algorithm": "greedy", "seed": 7, "params_key": params_key({}),
        "run": 0, "campaign_seed": 1, "params": {"time_limit": None}, "status": "ok",
        "restored": 12, "energy": 1.5e6, "feasible": True, "runtime_s": 0.1, "evaluations": 5,
        "tour": [3, 1, 2], "sigma": np.array([4, 5, 3]), "history": {"generations": [10, 12]},
        "stats": {"moves": np.int64(5)}, "versions": {"numpy": "x"},
    }  # fmt: skip
    fields.update(kw)
    return RunRecord(**fields)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_wal_mode_and_round_trip(tmp_path):
    with Store(tmp_path / "sub" / "runs.sqlite") as store:
        assert store.journal_mode == "wal"
        assert store.add(_rec())
        df = store.frame()
        (rec,) = store.records()
    assert len(df) == 1
    r = df.iloc[0]
    assert r["tour"] == [3, 1, 2] and r["sigma"] == [4, 5, 3]
    assert r["history"] == {"generations": [10, 12]}
    assert r["stats"] == {"moves": 5} and r["evaluations"] == 5
    assert bool(r["feasible"]) is True and r["restored"] == 12
    assert rec == _rec(sigma=[4, 5, 3], stats={"moves": 5})


def test_one_row_per_key_and_reopen(tmp_path):
    path = tmp_path / "runs.sqlite"
    with Store(path) as store:
        assert store.add(_rec())
        assert not store.add(_rec(restored=99))  # same key: refused, first row kept
        assert store.add(_rec(seed=8))
    with Store(path) as store:  # a new process would see the same, and checks it first
        assert store.count() == 2
        assert store.keys() == {("i1", "greedy", 7, params_key({})),
                                ("i1", "greedy", 8, params_key({}))}  # fmt: skip
        assert sorted(store.frame()["restored"]) == [12, 12]


def test_other_params_are_another_run(tmp_path):
    with Store(tmp_path / "r.sqlite") as store:
        store.add(_rec())
        assert store.add(_rec(params_key=params_key({"generations": 5})))
        assert store.count() == 2


def test_error_rows_are_kept_and_can_be_retried(tmp_path):
    path = tmp_path / "r.sqlite"
    with Store(path) as store:
        store.add(_rec(status="error", restored=None, feasible=None, tour=None, sigma=None,
                       error="ValueError: boom"))  # fmt: skip
        store.add(_rec(seed=8))
        df = store.frame()
        err = df[df["status"] == "error"].iloc[0]
        assert err["error"] == "ValueError: boom" and err["tour"] is None
        assert store.delete_errors() == 1
        assert store.count() == 1
    with Store(path) as store:  # the deletion went through the store: the count agrees
        assert store.count() == 1


def test_row_without_key_is_refused(tmp_path):
    with Store(tmp_path / "r.sqlite") as store, pytest.raises(ValueError, match="key"):
        store.add(_rec(seed=None))


def test_params_key_is_order_independent():
    assert params_key({"a": 1, "b": 2}) == params_key({"b": 2, "a": 1})
    assert params_key({"a": 1}) != params_key({"a": 2})


def test_committed_rows_survive_an_unclosed_connection(tmp_path):
    path = tmp_path / "r.sqlite"
    store = Store(path)
    store.add(_rec())
    # no close(): another connection sees the committed row (as after a kill)
    con = sqlite3.connect(path)
    assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 1
    con.close()
    store.close()


# --- the check on open ------------------------------------------------------------------------


def _store_with_rows(tmp_path: Path, n: int = 3) -> Path:
    path = tmp_path / "runs.sqlite"
    with Store(path) as store:
        for seed in range(n):
            store.add(_rec(seed=seed))
    con = sqlite3.connect(path)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")  # everything in the main file
    con.execute("PRAGMA journal_mode=DELETE")
    con.close()
    return path


def _execute(path: Path, statement: str) -> None:
    """One committed SQL statement on the store file, behind the store's back."""
    con = sqlite3.connect(path)
    con.execute(statement)
    con.commit()
    con.close()


def _refused(path: Path, match: str) -> str:
    before = _digest(path)
    siblings = sorted(p.name for p in path.parent.iterdir())
    with pytest.raises(InputError, match=match) as info:
        Store(path)
    assert _digest(path) == before  # the store is never modified
    assert sorted(p.name for p in path.parent.iterdir()) == siblings
    message = str(info.value)
    assert "\n" not in message and "left as it is" in message
    return message


def test_an_altered_row_is_reported_not_dropped(tmp_path):
    path = _store_with_rows(tmp_path)
    _execute(path, "UPDATE runs SET algorithm = 'chapbilm' WHERE seed = 1")  # as in the issue
    msg = _refused(path, "checksum")
    assert "chapbilm" in msg and "seed 1" in msg


def test_two_altered_rows_are_counted(tmp_path):
    path = _store_with_rows(tmp_path)
    _execute(path, "UPDATE runs SET restored = restored + 1")
    assert "and 2 more row(s)" in _refused(path, "checksum")


def test_a_deleted_row_is_reported(tmp_path):
    path = _store_with_rows(tmp_path)
    _execute(path, "DELETE FROM runs WHERE seed = 0")
    _refused(path, "holds 2 rows but recorded 3")


@pytest.mark.parametrize("where", ["header", "page"])
def test_a_damaged_file_is_one_line(tmp_path, where):
    path = _store_with_rows(tmp_path, n=40)
    data = bytearray(path.read_bytes())
    if where == "header":
        data[0:16] = b"not sqlite at al"
    else:  # garbage over the second page (the runs table's first page)
        page = int.from_bytes(data[16:18], "big")
        data[page + 8 : page + 400] = bytes(range(256)) + bytes(136)
    path.write_bytes(bytes(data))
    _refused(path, "run store")


def test_not_a_run_store_and_a_folder(tmp_path):
    other = tmp_path / "other.sqlite"
    _execute(other, "CREATE TABLE people (name TEXT)")
    _refused(other, "not a grassland run store")
    text = tmp_path / "notes.txt"
    text.write_text("hello, this is not a database at all, just some text\n" * 20)
    _refused(text, "not a readable SQLite database")
    with pytest.raises(InputError, match="is a folder"):
        Store(tmp_path)


def test_a_newer_schema_is_refused(tmp_path):
    path = _store_with_rows(tmp_path)
    _execute(path, "UPDATE meta SET value = '99' WHERE key = 'schema_version'")
    _refused(path, "schema version 99")


def test_compare_on_a_damaged_store_exits_2_with_one_line(tmp_path, capsys):
    path = _store_with_rows(tmp_path)
    _execute(path, "UPDATE runs SET instance = 'x' WHERE seed = 2")
    before = _digest(path)
    code = main(["compare", "--set", "small", "--n", "5", "--runs", "1", "--algorithms",
                 "greedy", "--jobs", "1", "--no-progress", "--db", str(path),
                 "--out-dir", str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and _digest(path) == before
    assert err[-1].startswith("grassland: error: run store") and "checksum" in err[-1]
    assert not any("Traceback" in line for line in err)
    assert not (tmp_path / "out" / "small-n5").exists()


def test_a_schema_1_store_is_upgraded_with_checksums(tmp_path):
    path = tmp_path / "old.sqlite"
    con = sqlite3.connect(path)
    cols = ", ".join(f"{c} TEXT" for c in _V1_COLUMNS)
    con.execute(f"CREATE TABLE runs (id INTEGER PRIMARY KEY, {cols})")
    con.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)")
    con.execute("INSERT INTO meta VALUES ('schema_version', '1')")
    row = {c: None for c in _V1_COLUMNS}
    row.update(instance="i1", algorithm="exact", seed=3, params_key="k", status="ok",
               restored=9, feasible=1, energy=2.0, tour="[2, 1]", sigma="[4, 5]",
               stats=json.dumps({"status": "optimal", "upper_bound": 9, "gap": 0.0,
                                 "passes": 2}))  # fmt: skip
    con.execute(f"INSERT INTO runs (id, {', '.join(_V1_COLUMNS)}) VALUES "
                f"(5, {', '.join('?' for _ in _V1_COLUMNS)})", [row[c] for c in _V1_COLUMNS])
    con.commit()
    con.close()
    with Store(path) as store:
        (rec,) = store.records()
    assert rec.exact_status == "optimal" and rec.upper_bound == 9 and rec.gap == 0.0
    assert rec.stats == {"passes": 2} and rec.tour == [2, 1] and rec.seed == 3
    with Store(path) as store:  # now schema 2: checked, and the row passes its checksum
        assert store.count() == 1
