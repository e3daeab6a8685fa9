"""Reference files, their one home: reading, writing, finding and checking them.

A *reference* is what is known of an instance's optimum: a certified plan and bound of
``results/exact/*.csv`` (written by ``grassland exact-set``, ``make exact`` and the benchmarks)
or a line of a ``.solu`` file. Each is read into one typed :class:`Reference`; the report's
table of references (:func:`load_references`, :func:`find_references`) is a frame of them,
indexed by instance.

Every reference CSV has one schema: the columns of :class:`grassland.app.records.RunRecord`
(the run store's), with ``algorithm`` ``exact``, the solver's verdict in ``exact_status``,
``upper_bound`` and ``gap`` (a fraction). Beside each ``X.csv`` stand its ``X.md`` view and its
``X.solu`` lines, and ``solutions/NAME.json`` holds the reference plan of every instance as a
``grassland-solution/1`` file, re-scored by the core evaluator.

The ``.solu`` grammar (MIPLIB's, docs/formats.md) is one record per line, fields separated by
blanks::

    =opt=      NAME VALUE    VALUE is the proven optimum (the most unit circles restorable)
    =best=     NAME VALUE    a feasible plan restoring VALUE is known, optimality not proved
    =bestdual= NAME BOUND    no plan restores more than BOUND (goes with =best=)
    =inf=      NAME          proven infeasible: no plan fits the battery

Blank lines and lines starting with ``#`` are ignored. A name has at most one ``=opt=`` or
``=inf=`` record and never both kinds; ``=best=`` never exceeds ``=bestdual=``; no value is
negative. Where the instance is known (:func:`check_record`), every value lies within
``[0, C]``, ``C`` the sum of the capacities of its restorable areas: no plan restores more, so a
record above it is wrong (it would make every gap against it look large, or negative).

A reference is matched by instance name, so it is checked before it is trusted
(:func:`find_references`): when the instance file the reference was proved on is at hand
(``instances/NAME.json`` beside the ``results/`` folder that holds the reference, as in a clone),
the instance must be the same (meta data aside); in any case the reference's plan must be a
feasible plan of the instance with the stated restored total. A reference that fails (another
instance under the same name) is dropped with a warning.

pandas is imported inside the functions that build frames: the CLI's ``--help`` of the commands
that import this module starts without it.
"""

from __future__ import annotations

import math
import statistics
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
from tabulate import tabulate

from grassland.app import data
from grassland.app.records import RunRecord, from_csv, to_csv
from grassland.app.store import params_key
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import (
    NAME_PATTERN,
    Instance,
    check_name,
    instance_to_dict,
    read_instance,
)
from grassland.core.io import atomic_write_text, read_text
from grassland.core.result import Result
from grassland.core.solution import build_solution, dumps_solution, read_plan

if TYPE_CHECKING:
    import pandas as pd


def _pandas() -> ModuleType:
    """pandas, imported on first use: the ``--help`` of compare, exact-set and references
    loads this module, and the CLI's start-up paths load no pandas."""
    import pandas  # heavy: the CLI's --help starts without it (tests/app/test_cli_startup.py)

    return pandas


#: The shipped references: the wheel's package data, else the clone's ``results/exact``
#: (:mod:`grassland.app.data`).
SHIPPED_EXACT = data.exact_dir() or data.CLONE / "results" / "exact"

#: The columns of the references frame that :func:`load_references` returns (its index:
#: ``instance``).
FRAME_COLUMNS = ["status", "restored", "upper_bound", "tour", "sigma"]


@dataclass(frozen=True)
class Reference:
    """What one reference file says of one instance.

    ``status`` is the exact status (``optimal``, ``feasible``, ``infeasible``, a stop such as
    ``time_limit``; ``best known`` for a ``.solu`` ``=best=`` without a bound); ``restored`` the
    restored total of its feasible plan (``None`` without one); ``upper_bound`` the proved bound;
    ``tour`` and ``sigma`` the plan by area ids (empty for a ``.solu`` record); ``source`` the
    file it was read from. Values are kept as the file gave them (no float or int conversion),
    so frames built from records are those built from the files.
    """

    instance: str
    status: str | None
    restored: Any = None
    upper_bound: Any = None
    gap: Any = None
    seconds: Any = None
    tour: tuple[int, ...] = ()
    sigma: tuple[int, ...] = ()
    source: str = ""

    @classmethod
    def of_record(cls, r: RunRecord, source: str = "") -> Reference:
        """The reference of a row of a reference CSV."""
        return cls(r.instance, r.exact_status, r.restored if r.feasible else None,
                   r.upper_bound, r.gap, r.runtime_s, tuple(r.tour or ()), tuple(r.sigma or ()),
                   source)  # fmt: skip

    def row(self, columns: Sequence[str]) -> dict[str, Any]:
        """The frame row of this reference: ``columns`` of ``instance``, ``status``,
        ``restored``, ``upper_bound``, ``gap``, ``seconds``, ``tour``, ``sigma`` (as lists)."""
        values = {"instance": self.instance, "status": self.status, "restored": self.restored,
                  "upper_bound": self.upper_bound, "gap": self.gap, "seconds": self.seconds,
                  "tour": list(self.tour), "sigma": list(self.sigma)}  # fmt: skip
        return {c: values[c] for c in columns}


# --- reference CSV files ----------------------------------------------------------------------


def read_references(path: Path) -> list[RunRecord]:
    """The records of a reference file; :class:`InputError` for a file in another format."""
    text = read_text(path)
    head = text.splitlines()[0] if text else ""
    if head.split(",") != list(RunRecord.header()):
        raise InputError(f"{path}: not a reference file (its header is not the run record's; "
                         "see docs/campaigns.md)")  # fmt: skip
    try:
        return from_csv(text)
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None


def reference_files(exact_dir: Path) -> list[Path]:
    """The reference CSVs of ``exact_dir`` in name order (none when it is not a folder)."""
    return sorted(Path(exact_dir).glob("*.csv")) if Path(exact_dir).is_dir() else []


def read_reference_file(path: Path) -> list[Reference]:
    """The references of one reference CSV, in its row order."""
    return [Reference.of_record(r, path.name) for r in read_references(path)]


_SOLU_FRAME = ["instance", "status", "restored", "upper_bound", "gap", "seconds", "tour", "sigma"]


def reference_frame(records: Iterable[RunRecord]) -> pd.DataFrame:
    """Reference records as the frame the ``.solu`` writer and the checker read: ``instance``,
    ``status`` (the exact status), ``restored`` (``None`` without a feasible plan),
    ``upper_bound``, ``gap``, ``seconds``, ``tour``, ``sigma``, in the records' order."""
    pd = _pandas()

    rows = [Reference.of_record(r).row(_SOLU_FRAME) for r in records]
    return pd.DataFrame(rows, columns=_SOLU_FRAME)


def solu_text(records: Iterable[RunRecord]) -> str:
    """The ``.solu`` lines of reference records (:func:`solu_lines`)."""
    return solu_lines(reference_frame(records))


def markdown(records: Sequence[RunRecord], title: str) -> str:
    """The markdown view of a reference file, with a one-line summary above it."""
    secs = [float(r.runtime_s or 0.0) for r in records]
    optimal = sum(r.exact_status == "optimal" for r in records)
    head = (
        f"# {title}\n\n{optimal} of {len(records)} optimal; solve time median "
        f"{statistics.median(secs):.2f} s, max {max(secs):.2f} s (wall clock, shared machine). "
        "The CSV has every column of the run record (docs/campaigns.md, \"The run record\").\n\n"
    )
    cols = ["instance", "exact_status", "restored", "upper_bound", "gap", "runtime_s", "tour",
            "sigma"]  # fmt: skip
    rows = [[getattr(r, c) for c in cols] for r in records]
    return head + tabulate(rows, headers=cols, tablefmt="pipe") + "\n"


def reference_record(
    inst: Instance, result: Result, params: dict[str, Any], **extra: Any
) -> RunRecord:
    """The reference row of an exact ``result`` on ``inst``, re-scored by the core evaluator."""
    data, _ = build_solution(inst, "exact", 0, result)
    return RunRecord.from_solution(data, params_key=params_key(params), params=params, **extra)


def write_reference_file(
    records: Sequence[RunRecord], out_dir: Path, stem: str, title: str
) -> list[Path]:
    """``<stem>.csv``, its ``.md`` view and its ``.solu`` lines under ``out_dir``, each written
    atomically; returns the paths."""
    paths = [out_dir / f"{stem}.{ext}" for ext in ("csv", "md", "solu")]
    for path, text in zip(paths, (to_csv(records), markdown(records, title),
                                  solu_text(records)), strict=True):  # fmt: skip
        atomic_write_text(path, text)
    return paths


def load_references(exact_dir: Path, names: Sequence[str] | None = None) -> pd.DataFrame:
    """Exact references from ``exact_dir/*.csv``, indexed by instance (empty if none).

    Columns: ``status`` (the exact status), ``restored``, ``upper_bound``, ``tour`` (ids),
    ``sigma``. When two files give the same instance, an ``optimal`` row wins, then the tighter
    upper bound. A file that is not a reference file is an :class:`InputError`.
    """
    pd = _pandas()

    cols = ["instance", *FRAME_COLUMNS]
    rows = [ref.row(cols) for path in reference_files(exact_dir)
            for ref in read_reference_file(path)]  # fmt: skip
    if not rows:
        return _empty_frame()
    df = pd.DataFrame(rows)
    if names is not None:
        df = df[df["instance"].isin(list(names))]
    df = df.assign(_opt=df["status"] != "optimal").sort_values(["instance", "_opt", "upper_bound"])
    return df.drop_duplicates("instance").drop(columns="_opt").set_index("instance")


def _empty_frame() -> pd.DataFrame:
    pd = _pandas()

    return pd.DataFrame(columns=FRAME_COLUMNS, index=pd.Index([], name="instance"))


# --- .solu lines --------------------------------------------------------------------------------

KINDS = ("=opt=", "=best=", "=bestdual=", "=inf=")


@dataclass(frozen=True)
class SoluRecord:
    """What the ``.solu`` lines say about one instance."""

    name: str
    status: str  # "optimal", "feasible" (best known, maybe with a bound) or "infeasible"
    value: int | None = None  # =opt= or =best=
    bound: float | None = None  # =bestdual=, or the optimum for =opt=

    def reference(self, source: str = "") -> Reference | None:
        """The :class:`Reference` this record gives (``None`` for a bound without a plan's
        value): an ``=opt=`` is ``optimal`` at its value, an ``=inf=`` ``infeasible`` at 0, an
        ``=best=`` with a bound ``feasible``, without one ``best known``."""
        if self.status == "optimal":
            return Reference(self.name, "optimal", self.value, self.value, source=source)
        if self.status == "infeasible":
            return Reference(self.name, "infeasible", 0, 0, source=source)
        if self.value is None:
            return None
        if self.bound is None:
            return Reference(self.name, "best known", self.value, self.value, source=source)
        return Reference(self.name, "feasible", self.value, self.bound, source=source)


def parse_solu(text: str, source: str = "<string>") -> dict[str, SoluRecord]:
    """Parse ``.solu`` text into one record per instance; a malformed line is an
    :class:`InputError` naming the line."""
    raw: dict[str, dict[str, float | None]] = {}
    for lineno, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        parts = stripped.split()
        where = f"{source}:{lineno}"
        kind = parts[0]
        if kind not in KINDS:
            raise InputError(f"{where}: unknown record {kind!r}; expected one of {KINDS}")
        want = 2 if kind == "=inf=" else 3
        if len(parts) != want:
            raise InputError(f"{where}: {kind} takes {want - 1} field(s), got {len(parts) - 1}")
        name = parts[1]
        value: float | None = None
        if want == 3:
            try:
                value = float(parts[2])
            except ValueError:
                raise InputError(f"{where}: {parts[2]!r} is not a number") from None
            if not math.isfinite(value):
                raise InputError(f"{where}: {parts[2]!r} is not a finite number")
            if kind in ("=opt=", "=best=") and value != int(value):
                raise InputError(f"{where}: a restored total is an integer, got {parts[2]}")
            if value < 0:
                raise InputError(f"{where}: a restored total is at least 0, got {parts[2]}")
        seen = raw.setdefault(name, {})
        if kind in seen:
            raise InputError(f"{where}: a second {kind} record for {name}")
        seen[kind] = value
    out = {}
    for name, rec in raw.items():
        where = f"{source}: {name}"
        if "=opt=" in rec and len(rec) > 1:
            raise InputError(f"{where}: =opt= goes with no other record, got {sorted(rec)}")
        if "=inf=" in rec and len(rec) > 1:
            raise InputError(f"{where}: =inf= goes with no other record, got {sorted(rec)}")
        if "=opt=" in rec:
            v = int(rec["=opt="] or 0)
            out[name] = SoluRecord(name, "optimal", v, float(v))
        elif "=inf=" in rec:
            out[name] = SoluRecord(name, "infeasible")
        else:
            best = rec.get("=best=")
            bound = rec.get("=bestdual=")
            if best is not None and bound is not None and best > bound + 1e-9:
                raise InputError(f"{where}: =best= {best:g} exceeds =bestdual= {bound:g}")
            out[name] = SoluRecord(name, "feasible", None if best is None else int(best), bound)
    return out


def capacity_sum(inst: Any) -> int:
    """The most unit circles any plan of ``inst`` can restore: the sum of the capacities of
    its restorable areas."""
    return int(sum(int(c) for c in inst.cap))


def check_record(rec: SoluRecord, inst: Any, source: str) -> None:
    """One line of :class:`InputError` when a value of ``rec`` lies outside ``[0, C]`` of its
    instance ``inst`` (``C`` :func:`capacity_sum`)."""
    top = capacity_sum(inst)
    kind = "=opt=" if rec.status == "optimal" else "=best="
    for what, v in ((kind, rec.value), ("=bestdual=", None if rec.status == "optimal" else
                                        rec.bound)):  # fmt: skip
        if v is None:
            continue
        if not 0 <= v <= top:
            shown = int(v) if float(v).is_integer() else v
            raise InputError(
                f"{source}: {what} {rec.name} {shown}: outside [0, {top}], {top} being the sum "
                "of the capacities of its restorable areas (no plan restores more); the "
                "record is wrong"
            )


def read_solu_dir(
    exact_dir: Path, instances: Mapping[str, Any] | None = None
) -> dict[str, SoluRecord]:
    """Every record of every ``*.solu`` file in ``exact_dir`` (a name in two files: error);
    each record of an instance in ``instances`` (by name) is checked by :func:`check_record`."""
    out: dict[str, SoluRecord] = {}
    for path in sorted(Path(exact_dir).glob("*.solu")) if Path(exact_dir).is_dir() else []:
        for name, rec in parse_solu(read_text(path), str(path)).items():
            if name in out and out[name] != rec:
                raise InputError(f"{path}: {name} has another record in an earlier .solu file")
            if instances is not None and name in instances:
                check_record(rec, instances[name], str(path))
            out[name] = rec
    return out


def solu_lines(refs: pd.DataFrame) -> str:
    """``.solu`` text of a references frame (columns ``instance``, ``status``, ``restored``,
    ``upper_bound``), in its row order. Same lines as the labelling benchmark writes."""
    lines = []
    for row in refs.itertuples():
        if row.status == "optimal":
            lines.append(f"=opt= {row.instance} {int(row.restored)}")
        elif row.status == "infeasible":
            lines.append(f"=inf= {row.instance}")
        else:
            if not _missing(row.restored):
                lines.append(f"=best= {row.instance} {int(row.restored)}")
            if not _missing(row.upper_bound):
                lines.append(f"=bestdual= {row.instance} {int(math.floor(row.upper_bound))}")
    return "\n".join(lines) + "\n"


def references_from_solu(
    exact_dir: Path, names: Sequence[str], instances: Mapping[str, Any] | None = None
) -> pd.DataFrame:
    """References of ``names`` that only a ``.solu`` record gives, in the frame shape of
    :func:`load_references` (no plan: ``tour``/``sigma`` empty); the records of ``instances``
    (by name) are checked against them (:func:`check_record`)."""
    pd = _pandas()

    recs = read_solu_dir(exact_dir, instances)
    found = [recs[name].reference() for name in names if name in recs]
    cols = ["instance", "status", "restored", "upper_bound"]
    df = pd.DataFrame([tuple(ref.row(cols).values()) for ref in found if ref is not None],
                      columns=cols)  # fmt: skip
    df["tour"] = [[] for _ in range(len(df))]
    df["sigma"] = [[] for _ in range(len(df))]
    return df.set_index("instance")


# --- finding the references of a campaign's instances --------------------------------------------


def reference_dirs(out_dir: Path, exact_dir: Path | None,
                   near: Sequence[Path] = ()) -> list[Path]:  # fmt: skip
    """``exact_dir`` when given; else ``OUT_DIR/exact``, the ``results/exact`` of the clone that
    holds each instance file of ``near`` (``REPO/instances/NAME.json`` -> ``REPO/results/exact``:
    found from a plain wheel install too) and the shipped ``results/exact``."""
    if exact_dir is not None:
        return [exact_dir]
    dirs = [out_dir / "exact"]
    beside = [Path(f).resolve().parent.parent / "results" / "exact" for f in near]
    for d in [*beside, SHIPPED_EXACT]:
        if d.is_dir() and all(d.resolve() != o.resolve() for o in dirs):
            dirs.append(d)
    return dirs


def _proved_on(ref_dir: Path, name: str) -> Instance | None:
    """The instance file a reference of ``ref_dir`` was proved on, when it is at hand."""
    if NAME_PATTERN.fullmatch(name) is None:  # a name from a reference file: never a path
        return None
    try:
        path = Path(ref_dir).resolve().parents[1] / "instances" / f"{name}.json"
    except IndexError:
        return None
    if not path.is_file():
        return None
    try:
        return read_instance(path)
    except InputError:
        return None


def _same(a: Instance, b: Instance) -> bool:
    da, db = instance_to_dict(a), instance_to_dict(b)
    da.pop("meta"), db.pop("meta")
    return da == db


def _fits(inst: Instance, row: pd.Series, ref_dir: Path) -> bool:
    """The reference was proved on this instance (when that can be told) and its plan is a
    feasible plan of ``inst`` restoring what the reference says."""
    proved_on = _proved_on(ref_dir, inst.name)
    if proved_on is not None and not _same(proved_on, inst):
        return False
    tour, sigma = list(row["tour"]), list(row["sigma"])
    if row["status"] == "infeasible" or not tour:
        return True  # nothing to check against
    if sorted(tour) != sorted(inst.ids.tolist()) or len(sigma) != len(tour):
        return False
    ev = evaluate(inst, inst.tour_from_ids(tour), [int(s) for s in sigma])
    return bool(ev.feasible) and int(ev.restored) == int(row["restored"])


def find_references(instances: Sequence[Instance], dirs: Sequence[Path]) -> pd.DataFrame:
    """Exact references of ``instances`` from ``dirs`` (``*.csv`` first, then ``*.solu``), in the
    frame :func:`load_references` returns. The first folder that has a reference for an
    instance wins; a reference whose plan does not fit is dropped."""
    pd = _pandas()

    names = [i.name for i in instances]
    frames = []
    for d in dirs:
        refs = load_references(d, names)
        extra = references_from_solu(d, [n for n in names if n not in refs.index])
        frames += [f.assign(_dir=str(d)) for f in (refs, extra)]
    frames = [f for f in frames if len(f)]
    if not frames:
        return _empty_frame()
    refs = pd.concat(frames)
    refs = refs[~refs.index.duplicated(keep="first")]
    by_name = {i.name: i for i in instances}
    keep = []
    for name, row in refs.iterrows():
        if _fits(by_name[str(name)], row, Path(row["_dir"])):
            keep.append(name)
        else:
            print(
                f"grassland: warning: the reference for {name} does not fit this instance "
                "file (another instance of the same name?); ignored",
                file=sys.stderr,
            )
    return refs.loc[keep].drop(columns="_dir")


def unreferenced(instances: Sequence[Instance], refs: pd.DataFrame) -> list[str]:
    """The names of ``instances`` that have no reference in ``refs``: their gaps are to the best
    run of the campaign (status ``best known`` in the tables), not to an optimum or bound."""
    return [i.name for i in instances if i.name not in refs.index]


# --- reference plans as solution files ----------------------------------------------------------


def reference_solution(inst: Any, row: pd.Series, source: str) -> dict[str, Any]:
    """The ``grassland-solution/1`` dict of a reference row, re-scored by the core evaluator."""
    tour = inst.tour_from_ids(list(row["tour"])) if len(row["tour"]) else None
    sigma = np.asarray(list(row["sigma"]), dtype=np.int64) if tour is not None else None
    stats: dict[str, Any] = {"status": str(row["status"]), "reference": source}
    if row.get("upper_bound") is not None and not _nan(row["upper_bound"]):
        ub = float(row["upper_bound"])
        stats["upper_bound"] = int(ub) if ub.is_integer() else ub
    if row.get("gap") is not None and not _nan(row["gap"]):
        stats["gap"] = float(row["gap"])
    seconds = row.get("seconds")
    runtime = 0.0 if seconds is None or _nan(seconds) else float(seconds)
    data, _ = build_solution(inst, "exact", None, Result(tour, sigma, runtime, None, stats))
    return data


def _nan(v: Any) -> bool:
    return isinstance(v, float) and math.isnan(v)


def _missing(v: Any) -> bool:
    """What ``pd.isna`` says of one value of a frame: ``None``, a float NaN (numpy's too), or
    pandas' ``NA``/``NaT`` (a frame holds those only once pandas is loaded)."""
    if v is None or (isinstance(v, float | np.floating) and math.isnan(v)):
        return True
    pd = sys.modules.get("pandas")
    return pd is not None and (v is pd.NA or v is pd.NaT)


def _reference_frames(exact_dir: Path) -> list[tuple[Path, pd.DataFrame]]:
    """Every reference file of ``exact_dir`` (``*.csv`` of run records) with its frame of
    :func:`reference_frame`."""
    return [(path, reference_frame(read_references(path)))
            for path in sorted(Path(exact_dir).glob("*.csv"))]  # fmt: skip


def _reference_rows(exact_dir: Path) -> pd.DataFrame:
    """Every reference row with the file it came from (``_source``), one per instance: the row
    that :func:`load_references` picks (optimal first, then the tighter bound)."""
    pd = _pandas()

    frames = [df.assign(_source=path.name) for path, df in _reference_frames(exact_dir)]
    if not frames:
        return pd.DataFrame(columns=["instance", "status", "restored", "upper_bound", "_source"])
    rows = pd.concat(frames, ignore_index=True)
    picked = load_references(exact_dir)
    keep = []
    for name, ref in picked.iterrows():
        mine = rows[(rows["instance"] == name) & (rows["status"] == ref["status"])]
        mine = mine[mine["upper_bound"] == ref["upper_bound"]]
        keep.append(mine.iloc[0])
    return pd.DataFrame(keep).reset_index(drop=True)


def write_references(exact_dir: Path, instances_dir: Path) -> list[Path]:
    """Write ``X.solu`` for every ``X.csv`` and ``solutions/NAME.json`` for every reference."""
    # a reference CSV can come from anywhere: its names become file names only if valid, and
    # all are checked before anything is written
    rows = [(_row_name(row["instance"], str(row["_source"])), row)
            for _, row in _reference_rows(exact_dir).iterrows()]  # fmt: skip
    written = []
    for path, df in _reference_frames(exact_dir):
        out = path.with_suffix(".solu")
        atomic_write_text(out, solu_lines(df))
        written.append(out)
    sol_dir = Path(exact_dir) / "solutions"
    sol_dir.mkdir(exist_ok=True)
    for name, row in rows:
        inst_path = Path(instances_dir) / f"{name}.json"
        if not inst_path.is_file():
            continue
        data = reference_solution(read_instance(inst_path), row, str(row["_source"]))
        out = sol_dir / f"{name}.json"
        atomic_write_text(out, dumps_solution(data))
        written.append(out)
    return written


def _row_name(name: object, source: str) -> str:
    """A reference row's instance name, checked before it becomes part of a path."""
    try:
        return check_name(name)
    except InputError as exc:
        raise InputError(f"{source}: instance {exc}") from None


def check_references(exact_dir: Path, instances_dir: Path) -> list[str]:
    """Every problem found (empty when all is well): a shipped instance with no ``.solu``
    record, a record that disagrees with its CSV row, a reference plan missing or not
    re-scoring to its value."""
    problems: list[str] = []
    recs = read_solu_dir(exact_dir)
    names = sorted(p.stem for p in Path(instances_dir).glob("*.json"))
    for name in names:
        if name not in recs:
            problems.append(f"{name}: no .solu record")
    for path, df in _reference_frames(exact_dir):
        expected = parse_solu(solu_lines(df), str(path))
        for name, want in expected.items():
            if recs.get(name) != want:
                problems.append(f"{name}: .solu says {recs.get(name)}, {path.name} says {want}")
    sol_dir = Path(exact_dir) / "solutions"
    for name in names:
        rec = recs.get(name)
        if rec is None or rec.status == "infeasible":
            continue
        sol = sol_dir / f"{name}.json"
        if not sol.is_file():
            problems.append(f"{name}: no reference plan {sol}")
            continue
        inst = read_instance(Path(instances_dir) / f"{name}.json")
        try:
            check_record(rec, inst, f"{exact_dir}")
            tour, sigma = read_plan(inst, sol)
        except InputError as exc:
            problems.append(f"{name}: {exc}")
            continue
        ev = evaluate(inst, tour, sigma)
        if not ev.feasible:
            problems.append(
                f"{name}: the reference plan is infeasible ({'; '.join(ev.violations)})"
            )
        elif rec.value is not None and ev.restored != rec.value:
            problems.append(f"{name}: the reference plan restores {ev.restored}, not {rec.value}")
    return problems
