"""One run, one record: the row of the run store, of the exact reference files and of the reports.

:class:`RunRecord` is the only place that says what a run's row holds. The store's columns, the
header of every ``results/exact/*.csv`` and the columns the reports read are all
``RunRecord.header()``, taken from :func:`dataclasses.fields`, so the formats cannot drift from
the type. Tours are lists of area ids and sigma lists aligned with them, always JSON lists in
text (never space-joined); a gap is a fraction (percent only when a table is rendered).

Each field's ``kind`` says how it travels as text or SQL: ``text``, ``int``, ``real``, ``bool``
(0/1) or ``json`` (canonical JSON text, keys sorted).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

from grassland.core.io import json_default

#: The fields that identify a run: the store holds one row per key.
KEY = ("instance", "algorithm", "seed", "params_key")
#: SQL declaration of each kind (the key fields are declared NOT NULL below).
_SQL = {"text": "TEXT", "int": "INTEGER", "real": "REAL", "bool": "INTEGER", "json": "TEXT"}


def _col(kind: str, default: Any = None, *, required: bool = False, doc: str = "") -> Any:
    sql = _SQL[kind] + (" NOT NULL" if required else "")
    return field(default=default, metadata={"kind": kind, "sql": sql, "doc": doc})


#: Keys of a solution dict (docs/formats.md) that map onto the record's own fields; every other
#: key an algorithm reports goes to ``stats``.
_SOLUTION_KEYS = frozenset({
    "format", "instance", "algorithm", "seed", "tour", "sigma", "restored", "feasible",
    "energy", "skipped", "runtime_s", "history", "evaluations",
    "status", "upper_bound", "lower_bound", "gap",
})  # fmt: skip


@dataclass(frozen=True, slots=True)
class RunRecord:
    """One finished run of one algorithm on one instance (or one exact reference).

    ``status`` says whether the run returned (``ok``) or raised (``error``, with ``error`` the
    traceback). ``restored``, ``energy`` and ``feasible`` are the core evaluator's verdict on the
    plan; ``restored`` is 0 when no feasible plan was found. ``exact_status``, ``upper_bound``
    and ``gap`` are what an exact solver proved (``None`` for every other algorithm). How the run
    ended (:data:`grassland.core.result.STOPS`) is ``stats["stop"]`` (:attr:`stop`): a column of
    its own would change the header of the reference files ``results/exact/*.csv``.
    """

    instance: str = _col("text", required=True)
    algorithm: str = _col("text", required=True)
    seed: int = _col("int", required=True)
    params_key: str = _col("text", required=True, doc="digest of params, see store.params_key")
    run: int | None = _col("int", doc="run number within the campaign (0 .. runs-1)")
    campaign_seed: int | None = _col("int")
    status: str = _col("text", "ok", required=True, doc="'ok' or 'error'")
    restored: int | None = _col("int", doc="re-scored by the core evaluator")
    feasible: bool | None = _col("bool")
    energy: float | None = _col("real", doc="total energy of the plan")
    runtime_s: float | None = _col("real", doc="wall clock seconds")
    evaluations: float | None = _col("real", doc="plan evaluations counted (budget unit)")
    exact_status: str | None = _col("text", doc="optimal, feasible, infeasible, time_limit, ...")
    upper_bound: int | None = _col("int", doc="proven upper bound on the restored total")
    gap: float | None = _col("real", doc="(upper_bound - restored) / upper_bound, a fraction")
    tour: list[int] | None = _col("json", doc="area ids in visiting order")
    sigma: list[int] | None = _col("json", doc="unit circles per area, aligned with tour")
    params: dict[str, Any] | None = _col("json", doc="parameters passed, plus time_limit")
    history: dict[str, Any] | None = _col("json", doc="generations and [evaluations, best]")
    stats: dict[str, Any] | None = _col("json", doc="the algorithm's other statistics")
    error: str | None = _col("text", doc="traceback of a run that raised")
    versions: dict[str, str] | None = _col("json", doc="software versions of the run")
    host: str | None = _col("text")
    finished_at: str | None = _col("text", doc="UTC, ISO 8601")

    # --- the header and the row ---------------------------------------------------------
    @classmethod
    def header(cls) -> tuple[str, ...]:
        """Column names, in order: the store's columns and the reference files' header."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def sql_columns(cls) -> tuple[tuple[str, str], ...]:
        return tuple((f.name, f.metadata["sql"]) for f in fields(cls))

    def to_row(self) -> dict[str, Any]:
        """The record as flat values (text, int, float or ``None``): a store or CSV row."""
        return {f.name: _encode(f.metadata["kind"], getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_row(cls, row: Mapping[str, Any]) -> RunRecord:
        """The record of a flat row (the store's, a CSV's or :meth:`to_row`'s); missing
        columns are ``None``. Raises ``ValueError`` for a value that is not of its kind."""
        values: dict[str, Any] = {}
        for f in fields(cls):
            try:
                value = _decode(f.metadata["kind"], row.get(f.name))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"column {f.name}: {exc}") from None
            if value is not None:
                values[f.name] = value
        missing = [k for k in KEY if k not in values]
        if missing:
            raise ValueError(f"row lacks its key field(s) {missing}")
        return cls(**values)

    def checksum(self) -> str:
        """sha256 of the canonical row: a row changed on disk no longer matches it."""
        return row_checksum(self.to_row())

    # --- what the reports read ----------------------------------------------------------
    @property
    def key(self) -> tuple[str, str, int, str]:
        return (self.instance, self.algorithm, self.seed, self.params_key)

    @property
    def stop(self) -> str | None:
        """How the run ended (``done``, ``time_limit``, ...; ``None`` for a failed run, a
        reference or a row stored before runs said it)."""
        value = (self.stats or {}).get("stop")
        return None if value is None else str(value)

    @property
    def score(self) -> int:
        """Restored units counted in the statistics: 0 unless the plan is feasible."""
        return int(self.restored or 0) if self.feasible else 0

    def replace(self, **changes: Any) -> RunRecord:
        return replace(self, **changes)

    # --- building one -------------------------------------------------------------------
    @classmethod
    def from_solution(cls, data: Mapping[str, Any], *, params_key: str, **extra: Any) -> RunRecord:
        """The record of a solution dict of :func:`grassland.core.solution.build_solution`
        (already re-scored by the core evaluator); ``extra`` gives the other fields."""
        stats = {k: v for k, v in data.items() if k not in _SOLUTION_KEYS}
        evals = data.get("evaluations")
        return cls(
            instance=str(data["instance"]),
            algorithm=str(data["algorithm"]),
            seed=int(data["seed"] or 0),
            params_key=params_key,
            status="ok",
            restored=int(data["restored"]),
            feasible=bool(data["feasible"]),
            energy=float(data["energy"]["total"]),
            runtime_s=float(data["runtime_s"]),
            evaluations=None if evals is None else float(evals),
            exact_status=data.get("status"),
            upper_bound=data.get("upper_bound"),
            gap=data.get("gap"),
            tour=[int(i) for i in data["tour"]],
            sigma=[int(s) for s in data["sigma"]],
            history=data.get("history"),
            stats=json.loads(dumps(stats)),  # numpy values to plain ones, as stored
            **extra,
        )


def row_checksum(row: Mapping[str, Any]) -> str:
    """sha256 (hex) of the values of ``row`` in header order, as canonical JSON."""
    values = [row.get(name) for name in RunRecord.header()]
    text = json.dumps(values, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()


def dumps(value: Any) -> str:
    """Canonical JSON text of a JSON column (keys sorted; numpy values as plain numbers)."""
    return json.dumps(value, sort_keys=True, default=_json_default, allow_nan=False)


def _json_default(obj: Any) -> Any:
    """numpy values as JSON; anything else stored as its text rather than failing the run."""
    try:
        return json_default(obj)
    except TypeError:
        return str(obj)


def _missing(value: Any) -> bool:
    if value is None:
        return True
    if isinstance(value, float):
        return math.isnan(value)
    return isinstance(value, str) and value == ""


def _encode(kind: str, value: Any) -> Any:
    if _missing(value):
        return None
    if kind == "json":
        return value if isinstance(value, str) else dumps(value)
    if kind == "bool":
        return int(bool(value))
    if kind == "int":
        return int(value)
    if kind == "real":
        return float(value)
    return str(value)


def _decode(kind: str, value: Any) -> Any:
    if _missing(value):
        return None
    if kind == "json":
        return json.loads(value) if isinstance(value, str) else value
    if kind == "bool":
        if isinstance(value, str) and value.strip().lower() in ("true", "false"):
            return value.strip().lower() == "true"
        return bool(int(value))
    if kind == "int":
        if isinstance(value, str):
            value = value.strip()
            try:
                return int(value)
            except ValueError:
                value = float(value)  # "12.0", as pandas writes an integer column with gaps
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(f"expected an integer, got {value!r}")
        return int(value)
    if kind == "real":
        return float(value)
    return str(value)


# --- CSV files of records (the exact references) --------------------------------------------


def to_csv(records: Iterable[RunRecord]) -> str:
    """CSV text with the header :meth:`RunRecord.header`; ``None`` is an empty cell."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    header = RunRecord.header()
    writer.writerow(header)
    for rec in records:
        row = rec.to_row()
        writer.writerow(["" if row[h] is None else _csv_text(row[h]) for h in header])
    return buf.getvalue()


def _csv_text(value: Any) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def from_csv(text: str) -> list[RunRecord]:
    """Records of CSV text written by :func:`to_csv` (columns it lacks are ``None``)."""
    reader = csv.DictReader(io.StringIO(text))
    return [RunRecord.from_row(row) for row in reader]
