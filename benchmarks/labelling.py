"""Bench and reference runs of the exact labelling algorithm (issue 7).

* :func:`run` (called by ``make bench``): one row per ``paper`` instance with status, time, labels
  and memory, written to ``out_dir/labelling.csv`` and ``.md``. ``quick`` runs the first instance
  of each scenario only.
* ``python -m benchmarks.labelling references --set paper`` writes the committed references
  ``results/exact/<set>.csv`` and ``<set>.solu``.
* ``python -m benchmarks.labelling milp`` cross-checks the labelling against the MILP on the
  ``small`` instances (``results/bench/labelling_vs_milp.csv``).

The incumbent handed to the labelling is ``coop-dp`` (seed 1). Both times are reported; the proof
time is the labelling's.
Timings are wall clock on a shared 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from benchmarks import _cli
from benchmarks.scale import read_csv_of
from grassland.app.records import RunRecord
from grassland.app.store import params_key
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.generator import SCENARIOS, generate, generate_set
from grassland.core.instance import Instance, read_instance
from grassland.core.io import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]


def incumbent_for(inst: Instance) -> tuple[tuple[np.ndarray, np.ndarray] | None, str, float]:
    """The incumbent for the proof: (plan or None, its source, seconds)."""
    # imported on use, as every solver below: numba kernels (and Pyomo for the MILP) load only
    # for the command that runs them, not for --help or a bad argument
    from grassland.heuristics.coop_dp import solve as coop_dp

    start = time.perf_counter()
    res = coop_dp(inst, seed=1)
    plan = None if res.tour is None or res.sigma is None else (res.tour, res.sigma)
    return plan, "coop-dp", time.perf_counter() - start


def prove(inst: Instance, time_limit: float | None, threads: int) -> dict[str, Any]:
    """Incumbent, then the labelling proof; a flat row (ids in the tour, as in solution files)."""
    from grassland.formulations.labelling import solve_labelling

    plan, source, t_inc = incumbent_for(inst)
    res = solve_labelling(inst, plan, time_limit=time_limit, threads=threads)
    st, ex = res.stats, res.exact
    assert ex is not None
    restored = None
    if res.tour is not None and res.sigma is not None:
        ev = evaluate(inst, res.tour, res.sigma)
        assert ev.feasible, ev.violations  # the labelling re-scores; this is the bench's check
        restored = ev.restored
    return {
        "instance": inst.name,
        "status": ex.status,
        "restored": restored,
        "upper_bound": ex.upper_bound,
        "gap": ex.gap,
        "seconds": round(res.runtime_s, 3),
        "cpu_s": st["cpu_s"],
        "tour": [] if res.tour is None else inst.tour_to_ids(res.tour),
        "sigma": [] if res.sigma is None else [int(v) for v in res.sigma],
        "passes": st["rounds"],
        "target_proved_infeasible": st["target_proved_infeasible"],
        "labels": st["labels"],
        "labels_kept": st["labels_kept"],
        "bound": st["bound"],
        "peak_memory_mb": st["peak_memory_mb"],
        "incumbent": st["incumbent_restored"],
        "incumbent_source": source,
        "incumbent_seconds": round(t_inc, 3),
        "threads": threads,
    }


def _write(df: pd.DataFrame, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, df.to_csv(index=False))


def references(set_name: str, exact_dir: Path, time_limit: float, threads: int) -> pd.DataFrame:
    """Prove every instance of a shipped set; write ``<set>.csv``, ``.md`` and ``.solu`` in the
    reference schema (:mod:`grassland.app.exact_set`)."""
    # imported on use: the app's registry, runner and campaign behind it
    from grassland.app.exact_set import rescore, write_reference_file

    exact_dir.mkdir(parents=True, exist_ok=True)  # before the first proof, not after it
    rows, records = [], []
    params = {"method": "labelling", "threads": threads, "incumbent": "coop-dp",
              "time_limit": time_limit}  # fmt: skip
    typed = ("instance", "status", "restored", "upper_bound", "gap", "seconds", "tour", "sigma")
    for inst in _set_instances(set_name):
        row = prove(inst, time_limit, threads)
        row["max_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
        rows.append(row)
        print(
            f"{row['instance']}: {row['status']} {row['restored']}/{row['upper_bound']} "
            f"{row['seconds']:.1f}s labels {row['labels']}",
            flush=True,
        )
        rec = RunRecord(
            instance=inst.name, algorithm="exact", seed=0, params_key=params_key(params),
            params=params, restored=row["restored"], runtime_s=row["seconds"],
            exact_status=row["status"], upper_bound=row["upper_bound"], gap=row["gap"],
            tour=row["tour"], sigma=row["sigma"],
            stats={k: v for k, v in row.items() if k not in typed and k != "threads"},
        )  # fmt: skip
        records.append(rescore(rec, inst))
        # after each instance: a long run keeps what it proved
        write_reference_file(records, exact_dir, set_name, f"Exact references: set {set_name}")
    return pd.DataFrame(rows)


def _set_instances(set_name: str) -> list[Instance]:
    out = []
    for gen in generate_set(set_name):
        path = ROOT / "instances" / f"{gen.name}.json"
        out.append(read_instance(path) if path.exists() else gen)
    return out


def run(out_dir: Path, quick: bool = False) -> None:
    """``make bench``: a row per ``paper`` instance (quick: one per scenario), 120 s each."""
    insts = _set_instances("paper")
    if quick:
        insts = [i for i in insts if i.name.endswith("-i1")]
    rows = [prove(inst, 120.0, 1) for inst in insts]
    df = pd.DataFrame(rows).drop(columns=["tour", "sigma"])
    _write(df, Path(out_dir) / "labelling.csv")
    proved = int((df["status"] == "optimal").sum())
    md = [
        "# Labelling: certified optima of the `paper` set",
        "",
        f"{proved} of {len(df)} proven optimal; total proof time {df['seconds'].sum():.1f} s, "
        f"longest {df['seconds'].max():.1f} s (wall clock, shared 2-core machine, 1 thread).",
        "",
        df[["instance", "status", "restored", "upper_bound", "seconds", "cpu_s", "labels",
            "labels_kept", "peak_memory_mb", "incumbent", "incumbent_seconds"]].to_markdown(
            index=False),
        "",
    ]
    atomic_write_text(Path(out_dir) / "labelling.md", "\n".join(md))


def milp_crosscheck(out_path: Path, sizes: tuple[int, ...], time_limit: float) -> pd.DataFrame:
    """Labelling against the MILP (``formulations.solve.solve_milp``) on ``small`` instances."""
    from grassland.formulations.labelling import solve_labelling
    from grassland.formulations.solve import solve_milp

    rows = []
    for n in sizes:
        for side in SCENARIOS:
            for seed in (1, 2, 3, 4, 5):
                inst = read_instance(ROOT / "instances" / f"small-s{side}-n{n}-i{seed}.json")
                lab = solve_labelling(inst, None)
                t0 = time.perf_counter()
                milp = solve_milp(inst, time_limit=time_limit)
                m_seconds = time.perf_counter() - t0
                m_status, m_value, m_upper = milp.status, milp.restored, milp.upper_bound
                both = lab.exact.status == "optimal" and m_status == "optimal"
                rows.append({
                    "instance": inst.name,
                    "labelling_status": lab.exact.status,
                    "labelling_optimum": lab.exact.upper_bound,
                    "labelling_seconds": round(lab.runtime_s, 3),
                    "labels": lab.stats["labels"],
                    "milp_status": m_status,
                    "milp_restored": m_value,
                    "milp_upper_bound": m_upper,
                    "milp_seconds": round(m_seconds, 3),
                    "agree": (lab.exact.upper_bound == m_value) if both else None,
                })
                print(rows[-1], flush=True)
                _write(pd.DataFrame(rows), out_path)
    return pd.DataFrame(rows)


def reference_crosscheck(exact_dir: Path, out_path: Path) -> pd.DataFrame:
    """Labelling against the committed MILP references ``exact_dir/n*.csv`` (``make exact``)."""
    from grassland.formulations.labelling import solve_labelling

    rows = []
    paths = sorted(exact_dir.glob("n*.csv"))
    if not paths:
        raise InputError(f"{exact_dir}: no n*.csv reference files (write them with `make exact`)")
    for path in paths:
        ref = read_csv_of(path, ("instance", "exact_status", "upper_bound"), "crosscheck",
                          writer="make exact N=...")  # fmt: skip
        for rec in ref.itertuples():
            inst = read_instance(ROOT / "instances" / f"{rec.instance}.json")
            lab = solve_labelling(inst, None)
            ev = evaluate(inst, lab.tour, lab.sigma) if lab.tour is not None else None
            rows.append({
                "instance": rec.instance,
                "reference_file": path.name,
                "reference_status": rec.exact_status,
                "reference_restored": rec.restored,
                "reference_upper_bound": rec.upper_bound,
                "labelling_status": lab.exact.status,
                "labelling_optimum": lab.exact.upper_bound,
                "labelling_seconds": round(lab.runtime_s, 3),
                "labels": lab.stats["labels"],
                "plan_feasible": bool(ev is not None and ev.feasible),
                "agree": rec.exact_status == "optimal" and lab.exact.status == "optimal"
                and int(rec.restored) == lab.exact.upper_bound,
            })
    df = pd.DataFrame(rows)
    _write(df, out_path)
    return df


def unseen_crosscheck(
    out_path: Path, sides: tuple[int, ...], seeds: tuple[int, ...], n: int, time_limit: float
) -> pd.DataFrame:
    """Fresh instances (seeds outside the shipped sets): labelling optimum inside MILP bounds."""
    from grassland.formulations.labelling import solve_labelling
    from grassland.formulations.solve import solve_milp

    rows = []
    for side in sides:
        for seed in seeds:
            inst = generate(side, n, seed, "unseen")
            plan, source, _t = incumbent_for(inst)
            lab = solve_labelling(inst, plan)
            t0 = time.perf_counter()
            milp = solve_milp(inst, None, time_limit=time_limit)
            m_seconds = time.perf_counter() - t0
            opt = lab.exact.upper_bound
            upper = milp.upper_bound
            inside = milp.restored <= opt and (upper is None or opt <= upper)
            rows.append({
                "instance": inst.name,
                "labelling_status": lab.exact.status,
                "labelling_optimum": opt,
                "labelling_seconds": round(lab.runtime_s, 3),
                "milp_status": milp.status,
                "milp_restored": milp.restored,
                "milp_upper_bound": milp.upper_bound,
                "milp_seconds": round(m_seconds, 3),
                "consistent": inside,
                "agree": milp.status == "optimal" and milp.restored == opt,
            })
            print(rows[-1], flush=True)
            _write(pd.DataFrame(rows), out_path)
    return pd.DataFrame(rows)


def rerun_comparison(
    set_name: str, rerun_dir: Path, out_path: Path, exact_dir: Path = ROOT / "results" / "exact"
) -> pd.DataFrame:
    """Compare a re-proof of a set (``references --exact-dir RERUN_DIR``) with its references.

    One row per instance: the committed optimum and labels, the re-run's status, optimum,
    labels, CPU and threads, and whether the two optima agree (both proven and equal).
    """

    def load(path: Path) -> pd.DataFrame:
        columns = ("instance", "exact_status", "upper_bound", "restored", "stats", "params")
        writer = "python -m benchmarks.labelling references --exact-dir ..."
        df = read_csv_of(path, columns, "rerun", writer=writer)
        stats = df["stats"].map(json.loads)
        params = df["params"].map(json.loads)
        return pd.DataFrame({
            "instance": df["instance"], "status": df["exact_status"],
            "optimum": df["upper_bound"], "restored": df["restored"],
            "labels": stats.map(lambda s: s.get("labels")),
            "cpu_s": stats.map(lambda s: s.get("cpu_s")),
            "threads": params.map(lambda p: p.get("threads")),
        })  # fmt: skip

    old = load(exact_dir / f"{set_name}.csv")
    new = load(rerun_dir / f"{set_name}.csv")
    both = old.merge(new, on="instance", suffixes=("_committed", "_rerun"))
    if both.empty:
        raise InputError(f"no instance of {set_name} in both {exact_dir} and {rerun_dir}")
    out = pd.DataFrame({
        "instance": both["instance"],
        "committed_optimum": both["optimum_committed"],
        "rerun_status": both["status_rerun"],
        "rerun_optimum": both["optimum_rerun"],
        "agree": (both["status_committed"] == "optimal") & (both["status_rerun"] == "optimal")
        & (both["optimum_committed"] == both["optimum_rerun"])
        & (both["restored_rerun"] == both["optimum_rerun"]),
        "committed_labels": both["labels_committed"],
        "rerun_labels": both["labels_rerun"],
        "committed_cpu_s": both["cpu_s_committed"],
        "rerun_cpu_s": both["cpu_s_rerun"],
        "rerun_threads": both["threads_rerun"],
    })  # fmt: skip
    _write(out, out_path)
    return out


def main(argv: list[str] | None = None) -> int:
    p = _cli.Parser(prog="python -m benchmarks.labelling")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_cli.Parser)
    r = sub.add_parser("references")
    r.add_argument("--set", default="paper")
    r.add_argument("--exact-dir", type=Path, default=ROOT / "results" / "exact")
    r.add_argument("--time-limit", type=float, default=120.0)
    r.add_argument("--threads", type=int, default=1)
    m = sub.add_parser("milp")
    m.add_argument("--sizes", default="5,6,7,8")
    m.add_argument("--time-limit", type=float, default=120.0)
    m.add_argument("--out", type=Path, default=ROOT / "results" / "bench" / "labelling_vs_milp.csv")
    c = sub.add_parser("crosscheck")
    c.add_argument("--exact-dir", type=Path, default=ROOT / "results" / "exact")
    c.add_argument(
        "--out", type=Path, default=ROOT / "results" / "bench" / "labelling_vs_references.csv"
    )
    u = sub.add_parser("unseen")
    u.add_argument("--sides", default="500,600")
    u.add_argument("--seeds", default="101,102")
    u.add_argument("--n", type=int, default=15)
    u.add_argument("--time-limit", type=float, default=300.0)
    u.add_argument(
        "--out", type=Path, default=ROOT / "results" / "bench" / "labelling_unseen.csv"
    )
    rr = sub.add_parser("rerun", help="compare a re-proof of a set with its references")
    rr.add_argument("--set", default="large")
    rr.add_argument("--rerun-dir", type=Path, required=True)
    rr.add_argument(
        "--out", type=Path, default=ROOT / "results" / "bench" / "labelling_large_rerun.csv"
    )
    b = sub.add_parser("bench")
    b.add_argument("--out-dir", type=Path, default=ROOT / "results" / "bench")
    b.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    try:
        _dispatch(args)
    except InputError as exc:  # a user's mistake: one line, no traceback
        raise SystemExit(f"python -m benchmarks.labelling {args.cmd}: {exc}") from None
    return 0


def _dispatch(args: argparse.Namespace) -> None:
    if args.cmd == "references":
        references(args.set, args.exact_dir, args.time_limit, args.threads)
    elif args.cmd == "milp":
        milp_crosscheck(args.out, tuple(int(v) for v in args.sizes.split(",")), args.time_limit)
    elif args.cmd == "unseen":
        unseen_crosscheck(
            args.out,
            tuple(int(v) for v in args.sides.split(",")),
            tuple(int(v) for v in args.seeds.split(",")),
            args.n,
            args.time_limit,
        )
    elif args.cmd == "rerun":
        df = rerun_comparison(args.set, args.rerun_dir, args.out)
        print(f"{int(df['agree'].sum())} of {len(df)} agree; labels "
              f"{int(df['committed_labels'].sum()):,} -> {int(df['rerun_labels'].sum()):,}; "
              f"CPU {df['committed_cpu_s'].sum():.0f} s -> {df['rerun_cpu_s'].sum():.0f} s")
    elif args.cmd == "crosscheck":
        df = reference_crosscheck(args.exact_dir, args.out)
        print(f"{int(df['agree'].sum())} of {len(df)} agree; plans feasible: "
              f"{int(df['plan_feasible'].sum())}")
    else:
        run(args.out_dir, args.quick)


if __name__ == "__main__":
    _cli.entry("python -m benchmarks.labelling", main)
