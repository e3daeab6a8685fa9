"""``make bench`` part ``frontier``: certified bounds where the exact labelling stops (N >= 30).

Each instance of the ``uniform`` family at N = 30, 40, 50, 100 is solved by ``exact`` with
``method=ngroute`` (coop-dp incumbent, the ng-route Lagrangian bound of
``formulations/ngroute.py``); every plan is re-scored by the core evaluator (``solve_record``).
Writes ``results/bench/frontier.csv`` and ``.md``; with ``--references`` the rows also replace
those of the same instances in ``results/exact/uniform.csv`` (with ``stats.commit``).

    python -m benchmarks.frontier run --instances uniform-s500-n30-i1,... --time-limit 600
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pandas as pd

from grassland.app.exact_set import read_references, solve_record, write_reference_file

ROOT = Path(__file__).resolve().parents[1]
QUICK = ["uniform-s500-n30-i1"]


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, check=True,
                              capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def solve(names: list[str], time_limit: float, threads: int, out_dir: Path,
          references: bool) -> pd.DataFrame:
    commit = _commit()
    rows, records = [], []
    for name in names:
        rec = solve_record(ROOT / "instances" / f"{name}.json", time_limit, threads, "ngroute")
        rec = replace(rec, stats={**(rec.stats or {}), "commit": commit})
        records.append(rec)
        st = rec.stats or {}
        rows.append({"instance": name, "n": int(name.split("-n")[1].split("-")[0]),
                     "status": rec.exact_status, "restored": rec.restored,
                     "upper_bound": rec.upper_bound,
                     "gap_pct": None if rec.gap is None else round(100 * rec.gap, 2),
                     "bound_source": st.get("upper_bound_source"),
                     "ng_bound": st.get("ng_bound"), "relaxation_bound": st.get("relaxation_bound"),
                     "ng_s": st.get("ng_s"), "runtime_s": round(float(rec.runtime_s or 0), 1),
                     "threads": threads, "time_limit": time_limit, "commit": commit})
        print(rows[-1], flush=True)
        df = pd.DataFrame(rows)
        out_dir.mkdir(parents=True, exist_ok=True)
        df.to_csv(out_dir / "frontier.csv", index=False)
        (out_dir / "frontier.md").write_text(
            "# Frontier: the ng-route bound beyond the labelling (uniform family)\n\n"
            "Written by `python -m benchmarks.frontier`; wall clock on the shared 2-core "
            "machine.\n\n" + df.to_markdown(index=False) + "\n")
    if references:
        path = ROOT / "results" / "exact" / "uniform.csv"
        old = read_references(path)
        new = {r.instance: r for r in records}
        merged = [new.pop(r.instance, r) for r in old] + list(new.values())
        write_reference_file(merged, path.parent, "uniform", "Exact references: set uniform")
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
    args = p.parse_args(argv)
    solve(args.instances.split(","), args.time_limit, args.threads, args.out_dir,
          args.references)
    return 0


if __name__ == "__main__":
    sys.exit(main())
