"""Campaigns: run algorithms over an instance set and tabulate the results.

This first version runs sequentially and prints a markdown table; every plan is re-scored by the
core evaluator before it is counted.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from . import algorithms
from .errors import InputError
from .instance import read_instance
from .solution import build_solution


def set_files(instances_dir: Path, set_name: str, n: int | None = None) -> list[Path]:
    files = sorted(instances_dir.glob(f"{set_name}-*.json"))
    if n is not None:
        files = [f for f in files if f"-n{n}-" in f.name]
    if not files:
        raise InputError(f"no instance files for set {set_name!r} (N={n}) under {instances_dir}")
    return files


def add_arguments(c: argparse.ArgumentParser) -> None:
    c.add_argument("--set", default="small", choices=["paper", "small", "large"])
    c.add_argument("--n", type=int, default=None, help="only instances with this N")
    c.add_argument("--runs", type=int, default=1)
    c.add_argument("--algorithms", default="greedy", help="comma-separated names")
    c.add_argument("--instances-dir", type=Path, default=Path("instances"))
    c.add_argument("--out-dir", type=Path, default=Path("results"))


def command(args: argparse.Namespace) -> int:
    names = [a.strip() for a in args.algorithms.split(",") if a.strip()]
    for name in names:
        algorithms.get(name)
    if args.runs < 1:
        raise InputError(f"--runs: must be >= 1, got {args.runs}")
    rows = []
    for path in set_files(args.instances_dir, args.set, args.n):
        inst = read_instance(path)
        for name in names:
            for run in range(args.runs):
                result = algorithms.run(name, inst, seed=run)
                data, _ = build_solution(inst, name, run, result)
                rows.append(
                    {
                        "instance": inst.name,
                        "side": inst.meta.get("side"),
                        "algorithm": name,
                        "seed": run,
                        "restored": data["restored"] if data["feasible"] else None,
                        "feasible": data["feasible"],
                        "energy": data["energy"]["total"],
                        "runtime_s": data["runtime_s"],
                    }
                )
    df = pd.DataFrame(rows)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    out = args.out_dir / f"compare-{args.set}.csv"
    df.to_csv(out, index=False)
    summary = df.groupby(["side", "algorithm"])["restored"].agg(["max", "mean", "std"]).round(2)
    print(summary.to_markdown() if _has_tabulate() else summary.to_string())
    print(f"\n{len(df)} runs, all re-scored by the core evaluator; rows in {out}")
    return 0


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
    except ImportError:
        return False
    return True
