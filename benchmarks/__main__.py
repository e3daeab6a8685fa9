"""``make bench``: speed and quality measurements, written to ``results/bench/``.

Runs the core evaluator benchmark, then every ``benchmarks.<part>.run(out_dir, quick)``
(heuristics, baselines, exact, labelling, time_limits, scale, readings: the paper
campaign's cost, startup: the CLI's start-up CPU). Timings are wall-clock on a shared
machine: compare ratios measured in one run, not absolute numbers across runs.

Usage: ``python -m benchmarks [--out-dir results/bench] [--quick] [--only PART,...]``
"""

from __future__ import annotations

import importlib
import platform
import time
from pathlib import Path

import numpy as np
import pandas as pd

from grassland.core.evaluator import energy_batch, evaluate
from grassland.core.generator import generate

PARTS = ("heuristics", "baselines", "exact", "labelling", "time_limits", "scale", "readings",
         "startup", "frontier", "field")


def bench_evaluator(out_dir: Path, quick: bool = False) -> pd.DataFrame:
    """Plans scored per second: the plain evaluator against the batched one."""
    rows = []
    rng = np.random.default_rng(0)
    for n in (8, 15, 20):
        inst = generate(1000, n, 1)
        batch = 2_000 if quick else 20_000
        tours = np.array([rng.permutation(n) for _ in range(batch)])
        sigmas = rng.integers(1, inst.cap[tours] + 1)
        start = time.perf_counter()
        energy_batch(inst, tours, sigmas)
        t_batch = time.perf_counter() - start
        plain = 200 if quick else 2_000
        start = time.perf_counter()
        for b in range(plain):
            evaluate(inst, tours[b], sigmas[b])
        t_plain = time.perf_counter() - start
        rows.append(
            {
                "n": n,
                "plain_plans_per_s": plain / t_plain,
                "batched_plans_per_s": batch / t_batch,
                "speedup": (batch / t_batch) / (plain / t_plain),
            }
        )
    df = pd.DataFrame(rows)
    df.to_csv(out_dir / "evaluator.csv", index=False)
    return df


def main(argv: list[str] | None = None) -> int:
    from benchmarks import _cli

    p = _cli.Parser(prog="python -m benchmarks")
    p.add_argument("--out-dir", type=Path, default=Path("results/bench"))
    p.add_argument("--quick", action="store_true", help="small budgets (smoke run)")
    p.add_argument("--only", default=None, help="parts: evaluator," + ",".join(PARTS))
    args = p.parse_args(argv)
    only = None if args.only is None else set(args.only.split(","))
    unknown = sorted((only or set()) - {"evaluator", *PARTS})
    if unknown:
        p.error(f"--only: unknown part(s) {', '.join(unknown)}; the parts are evaluator, "
                + ", ".join(PARTS))
    _cli.out_dir(args.out_dir, p.prog)
    (args.out_dir / "machine.txt").write_text(
        f"python {platform.python_version()} on {platform.machine()}, "
        f"{platform.processor() or 'unknown cpu'}, numpy {np.__version__}\n"
    )
    if only is None or "evaluator" in only:
        print(bench_evaluator(args.out_dir, args.quick).to_string(index=False))
    for part in PARTS:
        if only is not None and part not in only:
            continue
        module = importlib.import_module(f"benchmarks.{part}")
        print(f"[bench] {part} ...", flush=True)
        start = time.perf_counter()
        module.run(args.out_dir, quick=args.quick)
        print(f"[bench] {part} done in {time.perf_counter() - start:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    from benchmarks import _cli

    _cli.entry("python -m benchmarks", main)
