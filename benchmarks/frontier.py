"""``make bench`` part ``frontier``: certified bounds where the exact labelling stops (N >= 30).

Each instance of the ``uniform`` family at N = 30, 40, 50, 100 is solved by ``exact`` with
``method=ngroute`` (coop-dp incumbent, the ng-route Lagrangian bound of
``formulations/ngroute.py``); every plan is re-scored by the core evaluator (``solve_record``).
Writes ``results/bench/frontier.csv`` and ``.md`` (rows of earlier runs are kept, a re-measured
instance replaces its row); with ``--references`` each row also replaces the row of the same
instance in ``results/exact/uniform.csv`` (with ``stats.commit``), after every instance, unless
the committed row dominates it (as many units or more and a bound as tight or tighter); when
only its plan is better, the new row takes the committed plan (``_merge``). With
``--generate`` a missing instance file is written first by
``generate_family("uniform", side, n, seed)`` (which reproduces the shipped files byte for byte).

    python -m benchmarks.frontier run --instances uniform-s500-n30-i1,... --time-limit 600
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from grassland.app import algorithms
from grassland.app.exact_set import read_references, reference_record, write_reference_file
from grassland.core.instance import read_instance

ROOT = Path(__file__).resolve().parents[1]
QUICK = ["uniform-s500-n30-i1"]
#: ``memory_limit_gb`` of the runs: half of it is the ng-route tables' budget (issue 23: 16 GB).
MEMORY_GB = 10.0


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, check=True,
                              capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _parse(name: str) -> tuple[int, int, int]:
    """``uniform-s500-n30-i1`` -> ``(500, 30, 1)``."""
    _, side, n, seed = name.split("-")
    return int(side[1:]), int(n[1:]), int(seed[1:])


def _dominates(old, new) -> bool:  # type: ignore[no-untyped-def]
    """The committed row has at least the new plan's units and at most its bound: keep it (a
    shorter run with a weaker warm start must not replace a better reference)."""
    if not (old.feasible and old.upper_bound is not None and new.upper_bound is not None):
        return False
    return bool(old.restored >= (new.restored if new.feasible else -1)
                and old.upper_bound <= new.upper_bound)


def _merge(old, new, inst):  # type: ignore[no-untyped-def]
    """The committed row keeps its better plan when the new run proved a tighter bound: the new
    record with the old plan (re-scored here by the core evaluator), the gap recomputed and
    ``stats.plan_commit`` saying which run found the plan. Both facts are proven: the plan is
    feasible, the bound holds for every plan. ``new`` unchanged when the old plan is no better."""
    from grassland.core.evaluator import evaluate

    if not (old.feasible and old.tour and new.upper_bound is not None
            and old.restored > (new.restored if new.feasible else -1)):
        return new
    ev = evaluate(inst, inst.tour_from_ids(old.tour), np.asarray(old.sigma, dtype=np.int64))
    if not ev.feasible or ev.restored != old.restored or ev.restored > new.upper_bound:
        return new
    ub = int(new.upper_bound)
    status = "optimal" if ev.restored == ub else new.exact_status
    stats = {**(new.stats or {}), "plan_commit": (old.stats or {}).get("commit"),
             "plan_restored_by_this_run": new.restored if new.feasible else None}
    return replace(new, restored=old.restored, feasible=True, energy=float(ev.total),
                   tour=list(old.tour), sigma=list(old.sigma), exact_status=status,
                   gap=(ub - old.restored) / ub, stats=stats)


def _order(name: str) -> tuple[int, int, int]:
    """Rows by N, then side, then seed (the order of ``results/exact/uniform.csv``)."""
    side, n, seed = _parse(name)
    return n, side, seed


def generate(name: str) -> Path:
    """The instance file of ``name``, written by the family generator when it is missing."""
    from grassland.core.families import generate_family
    from grassland.core.instance import dumps_instance

    path = ROOT / "instances" / f"{name}.json"
    if not path.exists():
        side, n, seed = _parse(name)
        path.write_text(dumps_instance(generate_family("uniform", side, n, seed)))
    return path


def solve_one(path: Path, time_limit: float, threads: int):  # type: ignore[no-untyped-def]
    """``exact`` with ``method=ngroute`` on one file; its reference record."""
    from grassland.app.campaign import software_versions
    from grassland.core.instance import read_instance

    inst = read_instance(path)
    params = {"threads": threads, "method": "ngroute", "memory_limit_gb": MEMORY_GB}
    result = algorithms.run("exact", inst, time_limit=time_limit, params=params)
    return reference_record(inst, result, {**params, "time_limit": time_limit},
                            versions=software_versions())  # fmt: skip


def _write(df: pd.DataFrame, out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    df.to_csv(out_dir / "frontier.csv", index=False)
    (out_dir / "frontier.md").write_text(
        "# Frontier: the ng-route bound beyond the labelling (uniform family)\n\n"
        "Written by `python -m benchmarks.frontier`; wall clock on the shared 2-core "
        "machine.\n\n" + df.to_markdown(index=False) + "\n")


def solve(names: list[str], time_limit: float, threads: int, out_dir: Path,
          references: bool, make_files: bool = False) -> pd.DataFrame:
    commit = _commit()
    old = out_dir / "frontier.csv"
    kept = pd.read_csv(old).to_dict("records") if old.exists() else []
    rows: list[dict] = []
    for name in names:
        path = generate(name) if make_files else ROOT / "instances" / f"{name}.json"
        rec = solve_one(path, time_limit, threads)
        rec = replace(rec, stats={**(rec.stats or {}), "commit": commit})
        st = rec.stats or {}
        rows.append({"instance": name, "n": _parse(name)[1],
                     "status": rec.exact_status, "restored": rec.restored,
                     "upper_bound": rec.upper_bound,
                     "gap_pct": None if rec.gap is None else round(100 * rec.gap, 2),
                     "bound_source": st.get("upper_bound_source"),
                     "ng_bound": st.get("ng_bound"), "relaxation_bound": st.get("relaxation_bound"),
                     "ng_s": st.get("ng_s"), "runtime_s": round(float(rec.runtime_s or 0), 1),
                     "threads": threads, "time_limit": time_limit, "commit": commit})
        print(rows[-1], flush=True)
        done = {r["instance"] for r in rows}
        merged = [r for r in kept if r["instance"] not in done] + rows
        merged.sort(key=lambda r: _order(r["instance"]))
        _write(pd.DataFrame(merged), out_dir)
        if references:
            ref = ROOT / "results" / "exact" / "uniform.csv"
            prev = read_references(ref)
            names_prev = {r.instance for r in prev}
            inst = read_instance(path)
            recs = [_merge(r, rec, inst) if r.instance == name and not _dominates(r, rec) else r
                    for r in prev]
            if name not in names_prev:
                recs.append(rec)
            recs.sort(key=lambda r: _order(r.instance))
            write_reference_file(recs, ref.parent, "uniform", "Exact references: set uniform")
    return pd.DataFrame(rows)


def run(out_dir: Path, quick: bool = False) -> None:
    """The ``make bench`` part: the quick set, or N = 30 i1 of three scenarios, 600 s each."""
    names = QUICK if quick else ["uniform-s500-n30-i1", "uniform-s800-n30-i1",
                                 "uniform-s1000-n30-i1"]
    solve(names, 120.0 if quick else 600.0, 2, out_dir, references=False)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.frontier")
    p.add_argument("command", choices=["run"])
    p.add_argument("--instances", required=True)
    p.add_argument("--time-limit", type=float, default=600.0)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out-dir", type=Path, default=ROOT / "results" / "bench")
    p.add_argument("--references", action="store_true")
    p.add_argument("--generate", action="store_true",
                   help="write missing instance files with the family generator")
    args = p.parse_args(argv)
    solve(args.instances.split(","), args.time_limit, args.threads, args.out_dir,
          args.references, args.generate)
    return 0


if __name__ == "__main__":
    sys.exit(main())
