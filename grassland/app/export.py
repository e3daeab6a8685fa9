"""``grassland export``: a run store as long-format CSV and as IOHprofiler data.

``grassland export --db STORE --out DIR`` writes

- ``DIR/runs.csv``: one row per run (errors included), the columns of :data:`RUN_COLUMNS`;
  floats are written with Python's ``repr``, so they read back bit for bit;
- ``DIR/history.csv``: one row per history point, the columns of :data:`HISTORY_COLUMNS`:
  ``series`` ``evaluations`` (the anytime points ``(evaluations, seconds, best)``; ``seconds``
  empty when the algorithm did not record it) or ``generations`` (best after each generation,
  ``index`` the generation). ``instance, algorithm, seed, params_key`` join it to ``runs.csv``;
- ``DIR/ioh/``: the runs with an evaluation history in the IOHprofiler format (the JSON meta file
  plus ``.dat`` files that IOHanalyzer and iohinspector read), see :func:`write_ioh`.

Every value is the store's own, column by column (:func:`plain_rows`): a run that failed leaves
its missing values missing, never ``nan`` in a text column or ``12.0`` for an integer in the runs
that succeeded. A folder that cannot be written is one line with the cause.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import io
import json
import math
import re
import sqlite3
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from grassland.app.records import RunRecord, from_csv, to_csv
from grassland.app.store import Store
from grassland.core.errors import InputError
from grassland.core.io import atomic_write_bytes, atomic_write_text

RUN_COLUMNS = (
    "instance", "algorithm", "seed", "params_key", "run", "campaign_seed", "params", "status",
    "restored", "feasible", "energy", "runtime_s", "evaluations", "tour", "sigma", "error",
    "host", "finished_at",
)  # fmt: skip
HISTORY_COLUMNS = (
    "instance", "algorithm", "seed", "params_key", "series", "index", "evaluations", "seconds",
    "best",
)  # fmt: skip
#: The version of the IOHprofiler format written (that of IOHexperimenter's Analyzer logger).
IOH_VERSION = "0.3.5"


def _num(v: Any) -> str:
    """A cell: empty for missing, ``repr`` for floats (exact round trip), ``str`` otherwise."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    if isinstance(v, np.floating):
        return "" if math.isnan(float(v)) else repr(float(v))
    if isinstance(v, np.integer | np.bool_):
        return _num(v.item())
    if _pandas_missing(v, nat=False):
        return ""
    return str(v)


def _csv(columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([_num(v) for v in row])
    return buf.getvalue()


def _ids(v: Any) -> str:
    return " ".join(str(int(x)) for x in v) if isinstance(v, list) else ""


_KINDS = {f.name: str(f.metadata["kind"]) for f in fields(RunRecord)}


def _pandas_missing(v: Any, *, nat: bool = True) -> bool:
    """Is ``v`` pandas' ``NA`` (or ``NaT``, unless ``nat=False``)? Only a frame holds them, so
    when pandas was never loaded no value is either (and this module does not load it to ask)."""
    pd = sys.modules.get("pandas")
    return pd is not None and (v is pd.NA or (nat and v is pd.NaT))


def _missing(v: Any) -> bool:
    """``None``, ``pd.NA``, ``pd.NaT`` or a float NaN (what pandas puts where a value is absent)."""
    return v is None or (isinstance(v, float) and math.isnan(v)) or _pandas_missing(v)


def _plain(kind: str | None, v: Any) -> Any:
    """One value of a store column as its record field holds it."""
    if not isinstance(v, list | dict) and _missing(v):
        return None
    if kind == "int":
        return int(v)
    if kind == "real":
        return float(v)
    if kind == "bool":
        return bool(v)
    if kind == "text":
        return str(v)
    return v


def plain_rows(runs: Any) -> list[dict[str, Any]]:
    """The runs of a store as plain dicts, column by column: from a sequence of
    :class:`RunRecord` (the values as stored) or from :meth:`Store.frame`, whose missing values
    (``NaN``, ``pd.NA``) become ``None`` and whose integers that pandas made floats (an integer
    column with a missing value) integers again."""
    if isinstance(runs, Sequence) and all(isinstance(r, RunRecord) for r in runs):
        return [{f: getattr(r, f) for f in _KINDS} for r in runs]
    rows: Iterable[Mapping[str, Any]] = runs.to_dict("records")
    return [{k: _plain(_KINDS.get(str(k)), v) for k, v in r.items()} for r in rows]


def run_rows(runs: Any) -> list[list[Any]]:
    """One list per run, in the order of :data:`RUN_COLUMNS` (``runs``: see
    :func:`plain_rows`)."""
    out = []
    for r in plain_rows(runs):
        error = r.get("error")
        out.append([
            r["instance"], r["algorithm"], int(r["seed"]), r["params_key"], r.get("run"),
            r.get("campaign_seed"),
            json.dumps(r.get("params"), sort_keys=True) if r.get("params") is not None else None,
            r["status"], r.get("restored"), r.get("feasible"), r.get("energy"),
            r.get("runtime_s"), r.get("evaluations"), _ids(r.get("tour")), _ids(r.get("sigma")),
            (error.splitlines() or [""])[0] if error else None,
            r.get("host"), r.get("finished_at"),
        ])  # fmt: skip
    return out


def _maybe_bool(v: Any) -> bool | None:
    """``None`` for a missing value (``None``, ``pd.NA``, NaN), else ``bool(v)``."""
    return None if _missing(v) else bool(v)


def history_points(history: Any) -> tuple[list[tuple[int, float | None, int]], list[int]]:
    """``([(evaluations, seconds, best), ...], [best per generation])`` of a stored history."""
    if not isinstance(history, dict):
        return [], []
    evals = [tuple(p) for p in history.get("evaluations") or []]
    raw = history.get("seconds")
    timed = isinstance(raw, list) and len(raw) == len(evals) and len(evals) > 0
    secs: list[Any] = list(raw) if timed and isinstance(raw, list) else [None] * len(evals)
    points = [(int(e), None if secs[k] is None else float(secs[k]), int(b))
              for k, (e, b) in enumerate(evals)]  # fmt: skip
    return points, [int(g) for g in history.get("generations") or []]


def history_rows(runs: Any) -> list[list[Any]]:
    """One list per history point, in the order of :data:`HISTORY_COLUMNS`."""
    out: list[list[Any]] = []
    for r in plain_rows(runs):
        key = [r["instance"], r["algorithm"], int(r["seed"]), r["params_key"]]
        points, gens = history_points(r.get("history"))
        for k, (e, s, b) in enumerate(points):
            out.append(key + ["evaluations", k, e, s, b])
        for k, b in enumerate(gens):
            out.append(key + ["generations", k + 1, None, None, b])
    return out


# --- IOHprofiler ------------------------------------------------------------------------------


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "x"


def ioh_problem(instance: str, tour: Any) -> tuple[int, str, int, int] | None:
    """``(function id, function name, dimension, instance id)`` of a grassland instance name:
    one IOH *function* per scenario (side S: id S, name ``grassland_sS``), the *dimension* the
    number of restorable areas N, the *instance* the generator seed (``-iK``). Names that do not
    follow the ``SET-sS-nN-iK`` pattern fall back to function 1 ``grassland``, N from the plan,
    instance 1. ``None`` when N cannot be known (no plan and no ``-nN`` in the name)."""
    side = re.search(r"-s(\d+)(?:-|$)", instance)
    n = re.search(r"-n(\d+)(?:-|$)", instance)
    k = re.search(r"-i(\d+)$", instance)
    dim = int(n.group(1)) if n else (len(tour) if isinstance(tour, list) and tour else None)
    if dim is None:
        return None
    if side:
        fid, fname = int(side.group(1)), f"grassland_s{side.group(1)}"
    else:
        fid, fname = 1, "grassland"
    return fid, fname, dim, int(k.group(1)) if k else 1


def _ioh_lines(points: Sequence[tuple[int, float | None, int]], timed: bool) -> list[str]:
    """The ``.dat`` lines of one run: best-so-far at each improvement, starting at evaluation 1
    (IOH readers start a new run at evaluation 1; before the first recorded point a run is
    written as restoring 0, i.e. nothing known yet)."""
    lines: list[str] = []
    best, last_e = -math.inf, 0
    pts = sorted(points, key=lambda p: p[0])
    if not pts or pts[0][0] > 1:
        pts = [(1, 0.0 if timed else None, 0), *pts]
    for e, s, b in pts:
        e = max(e, 1)
        if e <= last_e:  # same evaluation count: keep the better value
            if b > best and lines:
                best = b
                lines[-1] = _ioh_line(e, s, b, timed)
            continue
        if b > best or not lines:
            best = max(best, b)
            lines.append(_ioh_line(e, s, best, timed))
            last_e = e
    return lines


def _ioh_line(e: int, s: float | None, b: float, timed: bool) -> str:
    line = f"{int(e)} {float(b):.1f}"
    return f"{line} {float(s or 0.0):.6f}" if timed else line


def write_ioh(runs: Any, out_dir: Path) -> tuple[list[Path], int]:
    """Runs with an evaluation history as IOHprofiler data under ``out_dir``.

    Layout (IOHexperimenter's Analyzer): per algorithm a folder ``ALG/`` with
    ``IOHprofiler_f{fid}_{name}.json`` per function and
    ``data_f{fid}_{name}/IOHprofiler_f{fid}_DIM{n}.dat`` per dimension. Maximisation of the
    restored total (``raw_y``); ``seconds`` is a third column when every run in a file recorded
    it. A run's ``best`` is its final plan as re-scored by the core evaluator (``x`` its sigma
    in area-id order), its ``evals`` the evaluations it used (the record's ``evaluations``,
    rounded up; at least its last recorded point). Returns the files written and the number of
    runs left out (errors and runs without an evaluation history, e.g. ``greedy`` and ``exact``).
    """
    groups: dict[tuple[str, int, str], dict[int, list[dict[str, Any]]]] = {}
    left_out = 0
    for r in plain_rows(runs):
        points, _ = history_points(r.get("history"))
        problem = ioh_problem(r["instance"], r.get("tour"))
        if r["status"] != "ok" or not points or problem is None:
            left_out += 1
            continue
        fid, fname, dim, inst_id = problem
        final = int(r["restored"]) if _maybe_bool(r.get("feasible")) else 0
        tour, sigma = r.get("tour") or [], r.get("sigma") or []
        x = [int(s) for _, s in sorted(zip(tour, sigma, strict=True))]
        used = r.get("evaluations")
        last = max(p[0] for p in points)
        evals = max(last, math.ceil(used)) if isinstance(used, int | float) else last
        run = {"instance": inst_id, "points": points, "final": final, "x": x,
               "evals": evals, "name": r["instance"]}  # fmt: skip
        best_e = next((p[0] for p in points if p[2] >= final), last)
        run["best_evals"] = best_e
        groups.setdefault((r["algorithm"], fid, fname), {}).setdefault(dim, []).append(run)
    written: list[Path] = []
    for (alg, fid, fname), dims in sorted(groups.items()):
        folder = out_dir / _safe(alg)
        data_dir = folder / f"data_f{fid}_{fname}"
        data_dir.mkdir(parents=True, exist_ok=True)
        scenarios = []
        timed = all(p[1] is not None for runs in dims.values() for r in runs for p in r["points"])
        for dim, runs in sorted(dims.items()):
            runs.sort(key=lambda r: (r["instance"], r["name"]))
            head = "evaluations raw_y seconds" if timed else "evaluations raw_y"
            body = []
            for r in runs:
                body += [head, *_ioh_lines(r["points"], timed)]
            dat = data_dir / f"IOHprofiler_f{fid}_DIM{dim}.dat"
            atomic_write_text(dat, "\n".join(body) + "\n")
            written.append(dat)
            scenarios.append({
                "dimension": dim,
                "path": f"data_f{fid}_{fname}/IOHprofiler_f{fid}_DIM{dim}.dat",
                "runs": [{"instance": r["instance"], "evals": r["evals"],
                          "best": {"evals": r["best_evals"], "y": r["final"], "x": r["x"]}}
                         for r in runs],
            })  # fmt: skip
        meta = {
            "version": IOH_VERSION, "suite": "grassland", "function_id": fid,
            "function_name": fname, "maximization": True,
            "algorithm": {"name": alg, "info": "exported by grassland export"},
            "attributes": ["evaluations", "raw_y", *(["seconds"] if timed else [])],
            "scenarios": scenarios,
        }  # fmt: skip
        path = folder / f"IOHprofiler_f{fid}_{fname}.json"
        atomic_write_text(path, json.dumps(meta, indent=1) + "\n")
        written.append(path)
    return written, left_out


def read_ioh_dat(path: Path) -> list[list[tuple[float, ...]]]:
    """The documented parser of a ``.dat`` file: a header line opens each run, then one line
    per logged evaluation (``evaluations raw_y [seconds]``, blank-separated)."""
    runs: list[list[tuple[float, ...]]] = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "evaluations":
            runs.append([])
        elif runs:
            runs[-1].append(tuple(float(v) for v in parts))
        else:
            raise ValueError(f"{path}: data before the first header line")
    return runs


# --- the command ------------------------------------------------------------------------------


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--db", type=Path, required=True, help="a run store (runs.sqlite)")
    p.add_argument("--out", type=Path, default=None, help="the folder to write into")
    p.add_argument("--no-ioh", action="store_true", help="write only the two CSV files")
    p.add_argument("--compact", type=Path, default=None, metavar="FILE.csv.gz",
                   help="write the runs as compact records instead (thinned histories, gzip), "
                   "as a campaign folder's runs.csv.gz for compare --baseline")


def export(db: Path, out: Path, ioh: bool = True) -> tuple[list[Path], int]:
    """Write the CSV files (and the IOH data) of the store ``db`` under ``out``."""
    if not Path(db).is_file():
        raise InputError(f"--db: {db}: no such file")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} is not a folder")
    try:
        with Store(db) as store:
            runs = store.records()  # the values as stored: no pandas NaN in between
    except (sqlite3.DatabaseError, KeyError) as exc:
        raise InputError(f"--db: {db}: not a grassland run store ({exc})") from None
    try:
        out.mkdir(parents=True, exist_ok=True)
        written = [out / "runs.csv", out / "history.csv"]
        atomic_write_text(written[0], _csv(RUN_COLUMNS, run_rows(runs)))
        atomic_write_text(written[1], _csv(HISTORY_COLUMNS, history_rows(runs)))
        left_out = 0
        if ioh:
            files, left_out = write_ioh(runs, out / "ioh")
            written += files
    except OSError as exc:  # a folder that cannot be made (read-only file system, ...)
        where = exc.filename or out
        raise InputError(f"--out: cannot write {where} ({exc.strerror or exc})") from None
    return written, left_out


def command(args: argparse.Namespace) -> int:
    if args.compact is not None:
        path, size = write_compact(args.db, args.compact)
        if not getattr(args, "quiet", False):
            print(f"wrote {path} ({size / 1e6:.2f} MB)", file=sys.stderr)
        if args.out is None:
            return 0
    if args.out is None:
        raise InputError("export: give --out FOLDER (or --compact FILE)")
    written, left_out = export(args.db, args.out, not args.no_ioh)
    if not getattr(args, "quiet", False):
        note = f"; {left_out} run(s) without an evaluation history not in ioh/" if left_out else ""
        print(f"wrote {len(written)} file(s) under {args.out}{note}", file=sys.stderr)
    return 0


# --- compact runs: a campaign's records without their full histories (compare --baseline) ----

#: Evaluation points kept per run in a compact file (log-spaced over the run's evaluations).
COMPACT_POINTS = 24
#: The compact runs of a campaign folder (``results/paper/runs.csv.gz``).
COMPACT_NAME = "runs.csv.gz"


def thin_history(history: Any, points: int = COMPACT_POINTS) -> Any:
    """``history`` with at most ``points`` evaluation points: the first, the last, and for each of
    ``points - 2`` log-spaced counts the last point at or below it (best-so-far curves read the
    same at those counts); generations are kept whole (one integer each)."""
    if not isinstance(history, dict):
        return history
    evals = list(history.get("evaluations") or [])
    if len(evals) <= points:
        return history
    secs = history.get("seconds")
    counts = np.asarray([float(p[0]) for p in evals])
    lo, hi = max(counts[0], 1.0), max(counts[-1], 1.0)
    targets = np.geomspace(lo, max(hi, lo), max(points - 2, 1))
    picked = {0, len(evals) - 1}
    picked |= {int(i) for i in np.searchsorted(counts, targets, side="right") - 1 if i >= 0}
    keep = sorted(picked)
    out = dict(history)
    out["evaluations"] = [evals[i] for i in keep]
    if isinstance(secs, list) and len(secs) == len(evals):
        out["seconds"] = [secs[i] for i in keep]
    return out


def compact_records(runs: Sequence[RunRecord]) -> list[RunRecord]:
    """The records with thinned histories, the first line of each error and no host name."""
    out = []
    for r in runs:
        error = (r.error or "").splitlines()[0] if r.error else r.error
        out.append(replace(r, history=thin_history(r.history), error=error, host=""))
    return sorted(out, key=lambda r: (r.instance, r.algorithm, int(r.seed), r.params_key))


def write_compact(db: Path, path: Path) -> tuple[Path, int]:
    """The store ``db`` as gzip-compressed CSV of compact run records (byte-stable: no file
    name or date in the gzip header). Returns the path and its size in bytes."""
    if not Path(db).is_file():
        raise InputError(f"--db: {db}: no such file")
    with Store(db) as store:
        runs = store.records()
    data = gzip.compress(to_csv(compact_records(runs)).encode("utf-8"), 9, mtime=0)
    atomic_write_bytes(path, data)
    return path, len(data)


def read_compact(path: Path) -> list[RunRecord]:


    try:
        return from_csv(gzip.decompress(Path(path).read_bytes()).decode("utf-8"))
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(f"{path}: not a file of compact runs ({exc})") from None
