"""Benchmarks of the cooperative heuristics: speed, quality against proven optima, greedy vs exact.

``run(out_dir, quick)`` writes into ``out_dir``:

- ``heuristics_speed.csv`` / ``.md``: CHAPBILM (and CHAPBIL, CHAILS, coop-dp) runtime at the
  paper's parameters on N = 15 instances, median over runs, and evaluations per second;
- ``heuristics_quality.csv`` / ``.md``: gap of each algorithm to the proven optimum on the
  ``small`` N = 8 set, 10 seeds per instance (mean and worst);
- ``heuristics_allocation.md``: greedy against exact allocation on random tours.

The optimum of an N = 8 instance is read from ``results/exact/n8.csv`` (exact_status ``optimal``)
when that file exists; otherwise it is proven here by enumeration (:func:`brute_force_optimum`).
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from grassland.formulations.enumeration import brute_force

from grassland.app import algorithms
from grassland.core.allocation import exact_allocation, greedy_allocation
from grassland.core.evaluator import evaluate
from grassland.core.instance import Instance, read_instance

ROOT = Path(__file__).resolve().parent.parent
INSTANCES = ROOT / "instances"
HEURISTICS = ("chapbilm", "chapbil", "chails", "coop-dp")


def brute_force_optimum(inst: Instance) -> dict[str, Any]:
    """Proven optimum by enumeration (:func:`grassland.formulations.enumeration.brute_force`)."""
    opt = brute_force(inst)
    return {"restored": opt.restored, "tour": opt.tour, "sigma": opt.sigma,
            "dp_tours": opt.tours_allocated}  # fmt: skip


def _optima(names: list[str], cache: Path) -> dict[str, int]:
    """Proven optima: results/exact/n8.csv where it proves them, else enumeration (cached)."""
    known: dict[str, int] = {}
    ref = ROOT / "results" / "exact" / "n8.csv"
    if ref.exists():
        df = pd.read_csv(ref)
        for row in df.itertuples():
            if str(row.exact_status) == "optimal":
                known[str(row.instance)] = int(row.restored)
    if cache.exists():
        for row in pd.read_csv(cache).itertuples():
            known.setdefault(str(row.instance), int(row.restored))
    rows = []
    for name in names:
        if name not in known:
            opt = brute_force_optimum(read_instance(INSTANCES / f"{name}.json"))
            known[name] = int(opt["restored"])
            rows.append({"instance": name, "restored": known[name], "dp_tours": opt["dp_tours"]})
    if rows:
        old = pd.read_csv(cache) if cache.exists() else pd.DataFrame()
        pd.concat([old, pd.DataFrame(rows)]).to_csv(cache, index=False)
    return known


def _table(df: pd.DataFrame) -> str:
    return str(df.to_markdown(index=False, floatfmt=".4g"))



def _gap_runs(
    names: Sequence[str], algs: Sequence[str], seeds: Iterable[int], optima: dict[str, int]
) -> pd.DataFrame:
    """One row per (instance, algorithm, seed): the re-scored restored total and its gap."""
    rows = []
    seeds = list(seeds)
    for name in names:
        inst = read_instance(INSTANCES / f"{name}.json")
        for alg in algs:
            for seed in seeds:
                res = algorithms.run(alg, inst, seed=seed)
                ok = res.tour is not None and res.sigma is not None
                ev = evaluate(inst, res.tour, res.sigma) if ok else None  # type: ignore[arg-type]
                got = ev.restored if ev is not None and ev.feasible else 0
                rows.append({
                    "instance": name, "algorithm": alg, "seed": seed, "restored": got,
                    "optimum": optima[name], "gap_pct": 100.0 * (optima[name] - got) / optima[name],
                    "runtime_s": res.runtime_s,
                })
    return pd.DataFrame(rows)


def _gap_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Runs, mean and worst gap, runs at the optimum and mean runtime per algorithm."""
    return df.groupby("algorithm").agg(
        runs=("gap_pct", "size"), mean_gap_pct=("gap_pct", "mean"),
        worst_gap_pct=("gap_pct", "max"), optimal_runs=("gap_pct", lambda g: int((g == 0).sum())),
        mean_runtime_s=("runtime_s", "mean"),
    ).reset_index()

def bench_speed(out_dir: Path, quick: bool) -> pd.DataFrame:
    names = ["paper-s1000-n15-i1"] if quick else ["paper-s1000-n15-i1", "paper-s500-n15-i1"]
    runs = 1 if quick else 5
    params: dict[str, Any] = {"generations": 10} if quick else {}
    rows = []
    for name in names:
        inst = read_instance(INSTANCES / f"{name}.json")
        for alg in HEURISTICS:
            algorithms.run(alg, inst, seed=0, params={"generations": 1} if alg != "coop-dp" else
                           {"restarts": 1, "kicks": 0})  # compile / load the numba kernels
            times, evals, best = [], [], []
            for seed in range(runs):
                p = params if alg != "coop-dp" else {}
                start = time.perf_counter()
                res = algorithms.run(alg, inst, seed=seed, params=p)
                times.append(time.perf_counter() - start)
                evals.append(int(res.stats.get("evaluations", 0)))
                ok = res.tour is not None and res.sigma is not None
                best.append(evaluate(inst, res.tour, res.sigma).restored if ok else -1)  # type: ignore[arg-type]
            med = statistics.median(times)
            rows.append({
                "instance": name, "algorithm": alg, "runs": runs,
                "params": "defaults" if alg == "coop-dp" else ("paper" if not p else str(p)),
                "median_s": med, "min_s": min(times), "max_s": max(times),
                "evaluations": int(statistics.median(evals)),
                "evaluations_per_s": statistics.median(evals) / med,
                "mean_restored": statistics.mean(best),
            })
    df = pd.DataFrame(rows)
    df.to_csv(out_dir / "heuristics_speed.csv", index=False)
    note = (
        "Evaluations: one per plan energy computed (a PBIL sample that breaks the battery and is "
        "pulled back to feasibility costs two; each MRELS/ILS candidate unit costs one); coop-dp "
        "counts tours scored by the greedy allocation. At the paper's parameters a cooperative "
        "run allocates 1 + 91 x 36 tours; CHAPBILM draws 91 x 36 x 10 x 80 = 2.62 M PBIL samples. "
        f"Machine: {os.cpu_count()} cores shared, load average {os.getloadavg()[0]:.1f} at the "
        "end of the measurement; single thread (threads = 1).\n"
    )
    (out_dir / "heuristics_speed.md").write_text(
        "# Heuristics: runtime per run\n\n" + note + "\n" + _table(df) + "\n"
    )
    return df


def bench_quality(out_dir: Path, quick: bool) -> pd.DataFrame:
    sides = (500, 600, 700, 800, 900, 1000)
    names = [f"small-s{s}-n8-i{i}" for s in sides for i in range(1, 6)]
    seeds = range(10)
    if quick:
        names, seeds = names[::10], range(2)
    optima = _optima(names, out_dir / "optima_n8.csv")
    df = _gap_runs(names, HEURISTICS, seeds, optima)
    df.to_csv(out_dir / "heuristics_quality.csv", index=False)
    summary = _gap_summary(df)
    (out_dir / "heuristics_quality.md").write_text(
        "# Heuristics: gap to proven optima, small set N = 8\n\n"
        f"{len(names)} instances x {len(seeds)} seeds, paper parameters. Optima from "
        "results/exact/n8.csv where proven, else by enumeration of every tour with a tangent "
        "bound and the exact allocation (optima_n8.csv).\n\n" + _table(summary) + "\n"
    )
    return summary


def bench_allocation(out_dir: Path, quick: bool) -> dict[str, int]:
    """Greedy vs exact allocation on random tours of every N = 15 paper instance."""
    rng = np.random.default_rng(2024)
    per = 4 if quick else 40
    counts = {"tours": 0, "equal": 0, "exact_better": 0, "max_diff": 0}
    for path in sorted(INSTANCES.glob("paper-*.json")):
        inst = read_instance(path)
        for _ in range(per):
            tour = rng.permutation(inst.n).astype(np.int64)
            g, e = greedy_allocation(inst, tour), exact_allocation(inst, tour)
            if not e.feasible:
                continue
            counts["tours"] += 1
            diff = e.restored - g.restored
            counts["equal"] += int(diff == 0)
            counts["exact_better"] += int(diff > 0)
            counts["max_diff"] = max(counts["max_diff"], diff)
    (out_dir / "heuristics_allocation.md").write_text(
        "# Greedy vs exact allocation on random tours (paper set, N = 15)\n\n"
        + "\n".join(f"- {k}: {v}" for k, v in counts.items()) + "\n"
    )
    return counts


def bench_paper(out_dir: Path, quick: bool) -> pd.DataFrame:
    """CHAPBILM and coop-dp on the 30 paper instances against results/exact/paper.csv."""
    ref = ROOT / "results" / "exact" / "paper.csv"
    if not ref.exists():
        return pd.DataFrame()
    df_ref = pd.read_csv(ref)
    proven = df_ref[df_ref.exact_status == "optimal"]
    optima = {str(r.instance): int(r.restored) for r in proven.itertuples()}
    names = sorted(optima)[::10] if quick else sorted(optima)
    seeds = range(1) if quick else range(3)
    df = _gap_runs(names, ("chapbilm", "coop-dp"), seeds, optima)
    df.to_csv(out_dir / "heuristics_paper.csv", index=False)
    summary = _gap_summary(df)
    best = df.groupby(["instance", "algorithm"]).restored.max().unstack()
    wins = int((best["coop-dp"] >= best["chapbilm"]).sum())
    (out_dir / "heuristics_paper.md").write_text(
        "# CHAPBILM and coop-dp on the paper set (N = 15) against proven optima\n\n"
        f"{len(names)} instances x {len(seeds)} seeds, default parameters; optima from "
        "results/exact/paper.csv.\n\n" + _table(summary) + "\n\n"
        f"coop-dp's best run matched or beat CHAPBILM's best on {wins} of {len(best)} instances.\n"
    )
    return summary


def run(out_dir: Path, quick: bool = False) -> None:
    """Write the speed, allocation, quality (N = 8) and paper-set benchmarks into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    bench_speed(out_dir, quick)
    bench_allocation(out_dir, quick)
    bench_quality(out_dir, quick)
    bench_paper(out_dir, quick)


def main() -> None:
    from benchmarks import _cli

    ap = _cli.Parser(prog="python -m benchmarks.heuristics", description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", type=Path, default=ROOT / "results" / "bench")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", choices=("speed", "quality", "allocation", "paper"))
    args = ap.parse_args()
    _cli.out_dir(args.out_dir, ap.prog)
    if args.only == "speed":
        print(bench_speed(args.out_dir, args.quick))
    elif args.only == "quality":
        print(bench_quality(args.out_dir, args.quick))
    elif args.only == "allocation":
        print(bench_allocation(args.out_dir, args.quick))
    elif args.only == "paper":
        print(bench_paper(args.out_dir, args.quick))
    else:
        run(args.out_dir, args.quick)


if __name__ == "__main__":
    from benchmarks import _cli

    _cli.entry("python -m benchmarks.heuristics", main)
