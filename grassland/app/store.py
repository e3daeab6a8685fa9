"""The run store: one SQLite row per finished run, so that a campaign loses nothing.

The database runs in WAL mode with ``synchronous=FULL``: a row is on disk when :meth:`Store.add`
returns, and a process killed at any moment (Ctrl-C, ``kill -9``) leaves every committed row
intact and no half-written one. A run is identified by its key ``(instance, algorithm, seed,
params_key)``; the key is UNIQUE, so a restarted campaign can neither repeat nor duplicate a
finished run. Only one process (the campaign's driver) writes; workers return records to it.

The columns are the fields of :class:`grassland.app.records.RunRecord`, plus ``id`` and
``checksum``: the sha256 of the row's canonical values, written with the row. A store is checked
before anything is written to it, through a read-only connection: SQLite's ``quick_check``, the
schema (the tables as grassland creates them and nothing else in ``sqlite_master``: a trigger,
view, index or table of someone else's is refused), the row count kept in ``meta`` (a deleted
row is noticed) and every row's checksum (an altered row is noticed). A store that fails is
reported in one line (:class:`InputError`) and left exactly as it is; so is a path that is a
folder or not a SQLite file. A store of schema 1 (before the checksums) is upgraded in one
transaction the first time it is opened for writing.

Every write is one transaction whose row count is checked before it commits (rows before, plus
inserted or less deleted, must be the rows after; else it is rolled back with one line), so a
lost row is never silent. A write that SQLite refuses (disk full, an I/O error, a read-only or
locked file) is one line naming the store and the cause (:class:`StoreWriteError`); the
transaction is rolled back and every row committed before is kept.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

from grassland.app.records import KEY, RunRecord, row_checksum
from grassland.core.errors import InputError

SCHEMA_VERSION = 2
#: The columns of a schema-1 store (upgraded on open), in their order.
_V1_COLUMNS = (
    "instance", "algorithm", "seed", "params_key", "run", "campaign_seed", "params", "status",
    "restored", "energy", "feasible", "runtime_s", "tour", "sigma", "history", "stats", "error",
    "versions", "host", "finished_at",
)  # fmt: skip
#: Keys of a schema-1 row's ``stats`` that became fields of the record.
_V1_TYPED = {"status": "exact_status", "upper_bound": "upper_bound", "gap": "gap",
             "evaluations": "evaluations"}  # fmt: skip
COLUMNS = RunRecord.sql_columns()
HEADER = RunRecord.header()
#: Called with every writing connection right after it is opened; ``None`` in use. Tests set it
#: (e.g. ``PRAGMA max_page_count``, to make SQLite report a full disk without filling one).
CONNECT_HOOK: Callable[[sqlite3.Connection], None] | None = None
#: SQLite's own statistics tables (``ANALYZE``): they steer query plans and change no row.
_SQLITE_STATS = frozenset({"sqlite_stat1", "sqlite_stat2", "sqlite_stat3", "sqlite_stat4"})


class StoreWriteError(InputError):
    """A write to the run store failed (disk full, I/O error, a lost row): one line."""


def runs_sql(evaluations: str = "REAL") -> str:
    """The ``CREATE TABLE runs`` statement grassland writes (``evaluations`` was declared
    ``INTEGER`` by stores of schema 2 written before it counted partial evaluations)."""
    cols = ",\n  ".join(
        f"{name} {evaluations if name == 'evaluations' else decl}" for name, decl in COLUMNS
    )
    return (f"CREATE TABLE runs (\n  id INTEGER PRIMARY KEY,\n  {cols},\n"
            f"  checksum TEXT NOT NULL,\n  UNIQUE ({', '.join(KEY)})\n)")  # fmt: skip


META_SQL = "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)"


def params_key(params: Mapping[str, Any]) -> str:
    """A short stable digest of a parameter mapping (keys sorted, canonical JSON)."""
    text = json.dumps(dict(params), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class Store:
    """A SQLite file of runs. Use as a context manager, or call :meth:`close`.

    Parameters
    ----------
    path
        The database file; its folder is created. ``":memory:"`` works for tests.

    Raises
    ------
    InputError
        The path is a folder or not a SQLite file, the file is damaged, it is not a run store,
        or a row fails its checksum. Nothing is written in any of these cases.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        version = 0
        if self.path != ":memory:":
            p = Path(self.path)
            if p.is_dir():
                raise InputError(f"run store {p}: is a folder, not a SQLite file")
            if p.exists():
                version = check(p)
            else:
                try:
                    p.parent.mkdir(parents=True, exist_ok=True)
                except OSError as exc:
                    raise InputError(
                        f"run store {p}: cannot create its folder ({_short(exc)})"
                    ) from None
                if not os.access(p.parent, os.W_OK | os.X_OK):
                    raise InputError(f"run store {p}: its folder {p.parent} is not writable")
        try:
            self._con = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            if CONNECT_HOOK is not None:
                CONNECT_HOOK(self._con)
            self._con.execute("PRAGMA journal_mode=WAL")
            self._con.execute("PRAGMA synchronous=FULL")
        except sqlite3.Error as exc:
            raise InputError(f"run store {self.path}: cannot open it ({_short(exc)})") from None
        if version == 1:
            self._upgrade_v1()
        else:
            with self._transaction():
                self._create()

    def _create(self) -> None:
        self._con.execute(runs_sql().replace("CREATE TABLE", "CREATE TABLE IF NOT EXISTS", 1))
        self._con.execute(META_SQL.replace("CREATE TABLE", "CREATE TABLE IF NOT EXISTS", 1))
        self._con.execute(
            "INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),)
        )
        self._con.execute("INSERT OR IGNORE INTO meta VALUES ('rows', '0')")

    def _upgrade_v1(self) -> None:
        """Schema 1 to 2 in one transaction: typed columns out of ``stats``, checksums, count."""
        con = self._con
        with self._transaction():
            cur = con.execute(f"SELECT id, {', '.join(_V1_COLUMNS)} FROM runs ORDER BY id")
            old = [dict(zip(("id", *_V1_COLUMNS), r, strict=True)) for r in cur.fetchall()]
            con.execute("ALTER TABLE runs RENAME TO runs_v1")
            self._create()
            for row in old:
                stats = json.loads(row["stats"]) if row["stats"] else None
                if isinstance(stats, dict):
                    for src, dst in _V1_TYPED.items():
                        if src in stats:
                            row[dst] = stats.pop(src)
                    row["stats"] = stats
                self._insert(RunRecord.from_row(row), row_id=int(row["id"]))
            con.execute("DROP TABLE runs_v1")
            self._check_count(len(old), "upgraded from schema 1")
            con.execute("UPDATE meta SET value = ? WHERE key = 'rows'", (str(len(old)),))
            con.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'",
                        (str(SCHEMA_VERSION),))  # fmt: skip
        print(f"run store {self.path}: upgraded from schema 1 to {SCHEMA_VERSION} "
              f"({len(old)} rows checksummed)", file=sys.stderr)  # fmt: skip

    # --- context manager ------------------------------------------------------------------
    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._con.close()

    @property
    def journal_mode(self) -> str:
        return str(self._con.execute("PRAGMA journal_mode").fetchone()[0])

    # --- writing --------------------------------------------------------------------------
    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        """One write transaction. SQLite's refusal (disk full, I/O error, ...) becomes one
        line; the transaction is rolled back (SQLite may have done so itself already: a
        second ROLLBACK then hid the cause behind 'no transaction is active')."""
        con = self._con
        try:
            con.execute("BEGIN IMMEDIATE")
            yield con
            con.execute("COMMIT")
        except BaseException as exc:
            if con.in_transaction:
                try:
                    con.execute("ROLLBACK")
                except sqlite3.Error:  # pragma: no cover - the first error is the one to tell
                    pass
            if isinstance(exc, sqlite3.Error):
                raise StoreWriteError(write_error(self.path, exc)) from None
            raise

    def _check_count(self, expected: int, what: str) -> None:
        """Inside a write transaction: the table holds ``expected`` rows, or the transaction
        is abandoned (rolled back by :meth:`_transaction`) with one line."""
        after = self.count()
        if after != expected:
            raise StoreWriteError(
                f"run store {self.path}: holds {after} rows after {what}, expected {expected} "
                "(a trigger or another program changed rows?); the write was rolled back, "
                "every run committed before is kept"
            )

    def _insert(self, record: RunRecord, row_id: int | None = None) -> bool:
        row = record.to_row()
        names = ["id", *HEADER, "checksum"]
        values = [row_id, *(row[h] for h in HEADER), row_checksum(row)]
        cur = self._con.execute(
            f"INSERT OR IGNORE INTO runs ({', '.join(names)}) "
            f"VALUES ({', '.join('?' for _ in names)})",
            values,
        )
        return cur.rowcount == 1

    def add(self, record: RunRecord) -> bool:
        """Store one finished run (one committed transaction); ``False`` if its key is stored."""
        if not isinstance(record, RunRecord):
            raise TypeError(f"Store.add takes a RunRecord, got {type(record).__name__}")
        missing = [k for k, v in zip(KEY, record.key, strict=True) if v is None]
        if missing:
            raise ValueError(f"run record lacks its key field(s) {missing}")
        with self._transaction() as con:
            before = self.count()
            added = self._insert(record)
            if not added and not self._has(record.key):
                raise StoreWriteError(
                    f"run store {self.path}: the run ({record.instance}, {record.algorithm}, "
                    f"seed {record.seed}) was not stored and its key is not there either (a "
                    "constraint added outside grassland?); nothing was written"
                )
            self._check_count(before + added, f"storing {int(added)} run(s) on {before}")
            if added:
                con.execute("UPDATE meta SET value = CAST(value AS INTEGER) + 1 WHERE key = 'rows'")
        return added

    def _has(self, key: tuple[str, str, int, str]) -> bool:
        where = " AND ".join(f"{k} = ?" for k in KEY)
        return self._con.execute(f"SELECT 1 FROM runs WHERE {where}", key).fetchone() is not None

    def delete_errors(self, keys: Iterable[tuple[str, str, int, str]] | None = None) -> int:
        """Delete stored error rows (all, or those with the given keys) so they run again."""
        with self._transaction() as con:
            before = self.count()
            if keys is None:
                n = con.execute("DELETE FROM runs WHERE status = 'error'").rowcount
            else:
                n = 0
                for key in keys:
                    n += con.execute(
                        "DELETE FROM runs WHERE status = 'error' AND instance = ? "
                        "AND algorithm = ? AND seed = ? AND params_key = ?",
                        key,
                    ).rowcount
            self._check_count(before - n, f"deleting {n} error row(s) of {before}")
            con.execute("UPDATE meta SET value = CAST(value AS INTEGER) - ? WHERE key = 'rows'",
                        (n,))  # fmt: skip
        return n

    # --- reading --------------------------------------------------------------------------
    def keys(self) -> set[tuple[str, str, int, str]]:
        """Keys of every stored run, finished with a result or with an error."""
        cur = self._con.execute(f"SELECT {', '.join(KEY)} FROM runs")
        return {(str(a), str(b), int(c), str(d)) for a, b, c, d in cur.fetchall()}

    def count(self) -> int:
        return int(self._con.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def records(self) -> list[RunRecord]:
        """Every stored run in id order, each checked against its checksum."""
        try:
            return [rec for _, rec in _verified_rows(self._con, self.path) if rec is not None]
        except sqlite3.DatabaseError as exc:
            raise InputError(f"run store {self.path}: cannot be read ({_short(exc)})") from None

    def frame(self) -> pd.DataFrame:
        """All runs as a DataFrame (one column per record field; JSON columns decoded)."""
        return frame_of(self.records())


def _pandas() -> ModuleType:
    """pandas, imported on first use: the ``--help`` of compare and export loads this module,
    and the CLI's start-up paths load no pandas."""
    import pandas  # heavy: the CLI's --help starts without it (tests/app/test_cli_startup.py)

    return pandas


def frame_of(runs: Iterable[RunRecord]) -> pd.DataFrame:
    """Run records as a DataFrame: one column per record field (JSON columns decoded),
    ``feasible`` a nullable boolean. :meth:`Store.frame` and the compact runs of
    ``compare --baseline`` both read runs through it."""
    recs = list(runs)
    data = {name: [getattr(r, name) for r in recs] for name in HEADER}
    df = _pandas().DataFrame(data, columns=list(HEADER))
    df["feasible"] = df["feasible"].astype("boolean")
    return df


def joined(frames: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """Frames of runs (:func:`frame_of`) one after the other, numbered afresh: a baseline's
    shipped runs and a campaign's, for one report (``compare --baseline``)."""
    return _pandas().concat(list(frames), ignore_index=True)


def _verified_rows(
    con: sqlite3.Connection, path: str, decode: bool = True
) -> Iterator[tuple[int, RunRecord | None]]:
    """``(id, record)`` of every row (``record`` ``None`` unless ``decode``); one line of
    :class:`InputError` at the first that fails its checksum or does not decode, naming how
    many fail. A row that matches its checksum is as grassland wrote it, so it decodes."""
    cur = con.execute(f"SELECT id, {', '.join(HEADER)}, checksum FROM runs ORDER BY id")
    bad: list[str] = []
    out: list[tuple[int, RunRecord | None]] = []
    for values in cur:
        row = dict(zip(HEADER, values[1:-1], strict=True))
        where = f"row {values[0]} ({row.get('instance')}, {row.get('algorithm')}, " \
                f"seed {row.get('seed')})"  # fmt: skip
        if row_checksum(row) != values[-1]:
            bad.append(f"{where} does not match its checksum (altered outside grassland)")
            continue
        try:
            out.append((int(values[0]), RunRecord.from_row(row) if decode else None))
        except ValueError as exc:
            bad.append(f"{where} does not decode ({_short(exc)})")
    if bad:
        more = f" (and {len(bad) - 1} more row(s))" if len(bad) > 1 else ""
        raise InputError(f"run store {path}: {bad[0]}{more}; the store is left as it is")
    yield from out


def check(path: Path) -> int:
    """Check an existing store without writing to it; its schema version (0: an empty file).

    Raises :class:`InputError` (one line) when the file is not a SQLite database, is damaged,
    is not a run store, or holds a row that fails its checksum or a row count that disagrees.
    """
    if not path.is_file():
        raise InputError(f"run store {path}: not a regular file (a device, pipe or socket)")
    folder = path.resolve().parent
    if not (os.access(folder, os.W_OK | os.X_OK) and os.access(path, os.R_OK | os.W_OK)):
        # SQLite needs its -wal/-shm files beside the store even to read it: without this
        # check a store on a read-only file system was called "not a readable SQLite database"
        raise InputError(f"run store {path}: the file or its folder {folder} is not writable "
                         "(a read-only file system?); the store is opened for writing: copy it "
                         "somewhere writable")  # fmt: skip
    if path.stat().st_size == 0:
        return 0  # SQLite's empty database (e.g. made by a connection that only looked)
    # a read-only connection to a WAL database creates its -wal and -shm files: on refusal those
    # it created are removed again, so a refused store's folder is as it was
    sidecars = [path.with_name(path.name + ext) for ext in ("-wal", "-shm")]
    existed = {s for s in sidecars if s.exists()}
    try:
        con = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=30.0)
    except sqlite3.Error as exc:
        raise InputError(f"run store {path}: cannot open it ({_short(exc)})") from None
    try:
        try:
            return _check(con, path)
        finally:
            con.close()
    except sqlite3.DatabaseError as exc:
        _remove_new(sidecars, existed)
        raise InputError(f"run store {path}: not a readable SQLite database ({_short(exc)}); "
                         "the file is left as it is") from None
    except InputError:
        _remove_new(sidecars, existed)
        raise


#: What a SQLite result code means for the user.
_CAUSES = {
    sqlite3.SQLITE_FULL: "disk full", sqlite3.SQLITE_IOERR: "input/output error",
    sqlite3.SQLITE_READONLY: "read-only", sqlite3.SQLITE_BUSY: "locked by another process",
    sqlite3.SQLITE_LOCKED: "locked", sqlite3.SQLITE_CANTOPEN: "cannot open a file beside it",
    sqlite3.SQLITE_CORRUPT: "damaged", sqlite3.SQLITE_NOTADB: "not a SQLite file",
    sqlite3.SQLITE_PERM: "permission denied", sqlite3.SQLITE_CONSTRAINT: "a constraint failed",
}  # fmt: skip


def write_error(path: str | Path, exc: sqlite3.Error) -> str:
    """One line for a write SQLite refused: ``run store X: disk full (database or disk is
    full); ...``."""
    code = getattr(exc, "sqlite_errorcode", None)
    cause = _CAUSES.get(code & 0xFF if isinstance(code, int) else -1, "cannot write to it")
    return (f"run store {path}: {cause} ({_short(exc)}); the write was rolled back, every run "
            "committed before is kept")  # fmt: skip


def _short(what: object, width: int = 120) -> str:
    """One line of at most ``width`` characters (SQLite quotes whole values in some errors)."""
    text = " ".join(str(what).split())
    return text if len(text) <= width else text[: width - 3] + "..."


def _remove_new(sidecars: list[Path], existed: set[Path]) -> None:
    for s in sidecars:
        if s not in existed and s.exists() and (s.name.endswith("-shm") or not s.stat().st_size):
            s.unlink()


def _normal(sql: str | None) -> str:
    return " ".join((sql or "").replace("(", " ( ").replace(")", " ) ").replace(",", " , ").split())


def _check_objects(con: sqlite3.Connection, path: Path, version: int) -> None:
    """Nothing in ``sqlite_master`` but what grassland creates: the tables ``runs`` and
    ``meta`` (for schema 2 exactly as :func:`runs_sql` and :data:`META_SQL` write them) and
    the indexes SQLite makes for their UNIQUE and PRIMARY KEY constraints. A trigger (it could
    delete committed rows on every insert), a view, an index or a table of someone else's is
    refused in one line naming it."""
    tables = {"runs": {_normal(runs_sql()), _normal(runs_sql("INTEGER"))},
              "meta": {_normal(META_SQL)}}  # fmt: skip
    rows = con.execute("SELECT type, name, tbl_name, sql FROM sqlite_master ORDER BY rowid")
    for kind, name, table, sql in rows.fetchall():
        kind, name, table = str(kind), str(name), str(table)
        if kind == "table" and name in tables:
            if version == 1 or _normal(sql) in tables[name]:
                continue
            raise InputError(f"run store {path}: its {name} table is not declared as grassland "
                             f"declares it ({_short(sql, 80)}); the file is left as it is")
        if kind == "index" and sql is None and table in tables and \
                name.startswith(f"sqlite_autoindex_{table}_"):  # fmt: skip
            continue  # made by SQLite for a UNIQUE / PRIMARY KEY of the table
        if kind == "table" and name in _SQLITE_STATS:
            continue
        on = f" on {table}" if table != name else ""
        raise InputError(f"run store {path}: holds a {kind} {name!r}{on} that grassland does not "
                         f"create ({_short(sql, 80)}); the file is left as it is")  # fmt: skip


def _check(con: sqlite3.Connection, path: Path) -> int:
    result = [str(r[0]) for r in con.execute("PRAGMA quick_check").fetchall()]
    if result != ["ok"]:
        raise InputError(f"run store {path}: damaged SQLite file (quick_check: "
                         f"{_short('; '.join(result))}); the file is left as it is")  # fmt: skip
    tables = {str(r[0]) for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if not tables:
        _check_objects(con, path, SCHEMA_VERSION)  # an empty database, or a lone view
        return 0
    if not {"runs", "meta"} <= tables:
        raise InputError(f"run store {path}: not a grassland run store (tables: "
                         f"{', '.join(sorted(tables))}); the file is left as it is")  # fmt: skip
    meta = dict(con.execute("SELECT key, value FROM meta").fetchall())
    try:
        version = int(meta.get("schema_version", 0) or 0)
    except (TypeError, ValueError):  # text where the number was: a damaged meta table
        version = -1
    cols = [str(r[1]) for r in con.execute("PRAGMA table_info(runs)")]
    expected = {1: ["id", *_V1_COLUMNS], SCHEMA_VERSION: ["id", *HEADER, "checksum"]}
    if version not in expected:
        shown = meta.get("schema_version") if version < 0 else version
        raise InputError(f"run store {path}: schema version {shown} is not one this grassland "
                         f"reads (1 or {SCHEMA_VERSION}); the file is left as it is")  # fmt: skip
    if cols != expected[version]:
        raise InputError(f"run store {path}: its runs table does not have the columns of "
                         f"schema {version}; the file is left as it is")  # fmt: skip
    _check_objects(con, path, version)
    if version == SCHEMA_VERSION:
        for _ in _verified_rows(con, str(path), decode=False):
            pass
        count = int(con.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
        if str(count) != str(meta.get("rows")):
            raise InputError(f"run store {path}: holds {count} rows but recorded "
                             f"{meta.get('rows')} (rows deleted or added outside grassland); "
                             "the file is left as it is")  # fmt: skip
    return version
