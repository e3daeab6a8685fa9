"""The methods at sizes the paper never reached (issue 14): references, runs and the scale table.

* ``python -m benchmarks.scale references --set uniform [--sizes 25] --time-limit 600`` proves
  (or bounds) every instance of a family set with ``--algorithm exact`` (one subprocess per
  instance, so that ``max_rss_mb`` is the instance's own) and writes ``results/exact/<set>.csv``
  and ``.solu`` in the layout of ``results/exact/paper.csv``, after every instance.
* ``python -m benchmarks.scale runs`` runs ``ALGORITHMS`` on the scale instances (``SCALE``: the
  shipped sets up to N = 20 with their proven optima, and the ``uniform`` family at N = 25, 30,
  50, 100) and writes one row per run to ``results/bench/scale_runs.csv``.
* ``python -m benchmarks.scale table`` (and :func:`run`, the ``make bench`` part) writes
  ``results/bench/scale.md`` and ``scale_summary.csv``: run time and gap against N, the fitted
  run-time exponent, and where each method stops being useful.
* ``python -m benchmarks.scale select`` measures the candidate families (docs/families.md);
  ``python -m benchmarks.scale select-table [CSV]`` prints that page's mean-gap table from the
  CSV it wrote; ``select-seeds`` re-runs CHAPBILM over seeds on those instances and
  ``select-table --seeds SEEDS_CSV`` prints the seed spread.

Gaps are to the best upper bound of ``results/exact/`` (the proven optimum where there is one,
otherwise the bound of the exact solver: the tighter of the labelling's root bound and the convex
relaxation), and to the best plan known (the most units restored by any run or reference). Times
are wall clock and process CPU on the shared 2-core machine (load average in the files).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from grassland.app.records import RunRecord
from grassland.app.references import (
    read_reference_file,
    read_references,
    reference_files,
    reference_record,
    write_reference_file,
)
from grassland.app.versions import software_versions
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.generator import FAMILY_SETS, SCENARIOS, generate_set
from grassland.core.instance import Instance, read_instance
from grassland.core.io import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]
ALGORITHMS = ("greedy", "chapbilm", "chails", "coop-dp", "ortools-dp")
#: The scale instances: (instance names, seeds per stochastic algorithm). Up to N = 20 the
#: paper generator's shipped sets (proven optima in results/exact/), from N = 25 the ``uniform``
#: family (battery scaled to the paper's pressure, docs/families.md).
SCALE: tuple[tuple[str, ...], ...] = (
    ("small-s500-n5-i1", "small-s1000-n5-i1"),
    ("small-s500-n8-i1", "small-s1000-n8-i1"),
    ("small-s500-n12-i1", "small-s1000-n12-i1"),
    ("paper-s500-n15-i1", "paper-s1000-n15-i1"),
    ("large-s500-n20-i1", "large-s1000-n20-i1"),
    ("uniform-s500-n25-i1", "uniform-s1000-n25-i1"),
    ("uniform-s500-n30-i1", "uniform-s1000-n30-i1"),
    ("uniform-s500-n50-i1", "uniform-s1000-n50-i1"),
    ("uniform-s500-n100-i1", "uniform-s1000-n100-i1"),
)
STOCHASTIC = ("chapbilm", "chails")
#: Wall-clock cap per heuristic run (keeps the bench to a few CPU minutes): coop-dp's full
#: neighbourhood (O(N^2) moves, each scored by an allocation) runs for many minutes at N = 50.
TIME_LIMIT_S = 30.0
#: (algorithm, N) left out. Empty since coop-dp checks its deadline per batch and samples moves
#: above 60 areas (it overran a 30 s limit at N = 100 before: 345 s on uniform-s500-n100-i1).
SKIP: frozenset[tuple[str, int]] = frozenset()


def load() -> str:
    """The machine's load averages, as ``uptime`` prints them."""
    return "load average {:.2f}, {:.2f}, {:.2f}".format(*os.getloadavg())


def instance(name: str) -> Instance:
    """A shipped instance by name (its file under ``instances/``)."""
    return read_instance(ROOT / "instances" / f"{name}.json")


def set_instances(set_name: str, sizes: tuple[int, ...] | None = None) -> list[Instance]:
    """The instances of a shipped set, read from their files (generated if a file is missing)."""
    out = []
    for gen in generate_set(set_name):
        if sizes is not None and len(gen.areas) not in sizes:
            continue
        path = ROOT / "instances" / f"{gen.name}.json"
        out.append(read_instance(path) if path.exists() else gen)
    return out


# --- references -------------------------------------------------------------------------------


def incumbent_for(
    inst: Instance, time_limit: float = 60.0, method: str = "coop-dp"
) -> tuple[tuple[np.ndarray, np.ndarray] | None, str, float]:
    """The warm start of the proofs: ``coop-dp`` (seed 1, asked to stop at ``time_limit`` s; it
    overruns at N >= 50, 384 s at uniform-s1000-n50-i1) or ``greedy`` (instant), if feasible."""
    from grassland.app import algorithms

    start = time.perf_counter()
    res = algorithms.run(method, inst, seed=1, time_limit=time_limit)
    seconds = time.perf_counter() - start
    if res.tour is None or res.sigma is None or not evaluate(inst, res.tour, res.sigma).feasible:
        return None, "none", seconds
    return (np.asarray(res.tour), np.asarray(res.sigma)), method, seconds


def prove(
    inst: Instance, time_limit: float, threads: int, memory_limit_gb: float,
    incumbent: str = "coop-dp", schedule: str = "descend",
) -> RunRecord:
    """``exact`` (method ``auto``) on ``inst`` with the coop-dp warm start; its reference record
    (the run record of every ``results/exact/*.csv``, re-scored by the core evaluator)."""
    from grassland.formulations import exact

    plan, source, t_inc = incumbent_for(inst, method=incumbent)
    cpu0 = time.process_time()
    res = exact.solve(
        inst, time_limit=time_limit, incumbent_plan=plan, incumbent_source=source,
        incumbent_s=t_inc, threads=threads, memory_limit_gb=memory_limit_gb,
        schedule=schedule,
    )  # fmt: skip
    cpu = time.process_time() - cpu0
    if res.tour is not None and res.sigma is not None:
        ev = evaluate(inst, res.tour, res.sigma)
        assert ev.feasible, ev.violations  # the solvers re-score; this is the bench's own check
    stats = res.stats.to_dict()  # the bench's own numbers join the solver's, typed again
    stats.setdefault("cpu_s", round(cpu, 3))
    stats["max_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    res.stats = stats
    params = {"threads": threads, "method": "auto", "incumbent": source,
              "memory_limit_gb": memory_limit_gb, "time_limit": time_limit}  # fmt: skip
    if schedule != "descend":  # the default is not written, so older records keep their key
        params["schedule"] = schedule
    return reference_record(inst, res, params, versions=software_versions())


def references(
    set_name: str,
    exact_dir: Path,
    time_limit: float,
    threads: int,
    memory_limit_gb: float,
    sizes: tuple[int, ...] | None = None,
    names: tuple[str, ...] | None = None,
    incumbent: str = "coop-dp",
    schedule: str = "descend",
) -> list[RunRecord]:
    """Prove (or bound) the instances of a family set; merge them into ``<set>.csv``/``.md``/
    ``.solu`` (written after every instance).

    Each instance runs in its own process (``python -m benchmarks.scale prove NAME``), so that
    ``max_rss_mb`` is the instance's own. Records already in the file for other instances are
    kept; a re-run replaces an instance's record.
    """
    path = exact_dir / f"{set_name}.csv"
    records = read_references(path) if path.exists() else []
    insts = set_instances(set_name, sizes)
    if names:
        insts = [i for i in insts if i.name in names]
    for inst in insts:
        cmd = [sys.executable, "-m", "benchmarks.scale", "prove", inst.name,
               "--time-limit", str(time_limit), "--threads", str(threads),
               "--memory-limit-gb", str(memory_limit_gb), "--incumbent", incumbent,
               "--schedule", schedule]  # fmt: skip
        print(f"[{load()}] {inst.name} ...", flush=True)
        out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
        if out.returncode != 0:
            raise RuntimeError(f"prove {inst.name} failed:\n{out.stderr[-2000:]}")
        rec = RunRecord.from_row(json.loads(out.stdout.strip().splitlines()[-1]))
        records = [r for r in records if r.instance != inst.name] + [rec]
        st = rec.stats or {}
        print(
            f"  {rec.exact_status} {rec.restored}/{rec.upper_bound} in {rec.runtime_s:.1f} s "
            f"(cpu {st.get('cpu_s')}), labels {st.get('labels')}, rss {st.get('max_rss_mb')} MB",
            flush=True,
        )
        records.sort(key=lambda r: _order(r.instance))
        exact_dir.mkdir(parents=True, exist_ok=True)
        write_reference_file(records, exact_dir, set_name, f"Exact references: set {set_name}")
    return records


def _order(name: str) -> tuple[Any, ...]:
    fam, side, n, seed = name.split("-")
    return (fam, int(n[1:]), int(side[1:]), int(seed[1:]))


# --- heuristics at scale --------------------------------------------------------------------


def run_one(
    inst: Instance, algorithm: str, seed: int, time_limit: float | None = None
) -> tuple[dict[str, Any], tuple[np.ndarray, np.ndarray] | None]:
    """One heuristic run: its row (restored, re-scored; wall and CPU seconds) and its plan."""
    from grassland.app import algorithms

    start, cpu0 = time.perf_counter(), time.process_time()
    res = algorithms.run(algorithm, inst, seed=seed, time_limit=time_limit)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
    ev = None
    if res.tour is not None and res.sigma is not None:
        ev = evaluate(inst, res.tour, res.sigma)
    feasible = bool(ev is not None and ev.feasible)
    row = {
        "instance": inst.name,
        "n": inst.n,
        "algorithm": algorithm,
        "seed": seed,
        "restored": ev.restored if ev is not None and feasible else None,
        "feasible": feasible,
        "wall_s": round(wall, 4),
        "cpu_s": round(cpu, 4),
        "time_limit_s": time_limit,
        "stopped": bool(time_limit is not None and wall >= 0.98 * time_limit),
    }
    plan = (np.asarray(res.tour), np.asarray(res.sigma)) if feasible else None
    return row, plan


def scale_runs(
    out_path: Path,
    groups: tuple[tuple[str, ...], ...] = SCALE,
    algorithms: tuple[str, ...] = ALGORITHMS,
    seeds: tuple[int, ...] = (1,),
    time_limit: float | None = TIME_LIMIT_S,
) -> pd.DataFrame:
    """Every algorithm on every scale instance (stochastic ones once per seed); rows appended.

    Every run gets ``time_limit`` seconds of wall clock (the methods stop at their default budget
    or there, whichever comes first; ``stopped`` says which).
    """
    rows = pd.read_csv(out_path).to_dict("records") if out_path.exists() else []
    done = {(r["instance"], r["algorithm"], int(r["seed"])) for r in rows}
    warm = instance(groups[0][0])
    for alg in algorithms:  # compile the numba kernels before anything is timed
        run_one(warm, alg, 0, time_limit)
    for names in groups:
        for name in names:
            inst = instance(name)
            for alg in algorithms:
                if (alg, inst.n) in SKIP:
                    continue
                for seed in seeds if alg in STOCHASTIC else seeds[:1]:
                    if (name, alg, seed) in done:
                        continue
                    row, _ = run_one(inst, alg, seed, time_limit)
                    row["load"] = round(os.getloadavg()[0], 2)
                    rows.append(row)
                    print(row, flush=True)
                    out_path.parent.mkdir(parents=True, exist_ok=True)
                    atomic_write_text(out_path, pd.DataFrame(rows).to_csv(index=False))
    return pd.DataFrame(rows)


def references_frame(exact_dir: Path) -> pd.DataFrame:
    """Best upper bound and best reference plan per instance, from every ``exact_dir/*.csv``."""
    rows = [
        {"instance": ref.instance, "restored": ref.restored, "upper_bound": ref.upper_bound,
         "proven": ref.status == "optimal"}
        for path in reference_files(exact_dir) for ref in read_reference_file(path)
    ]  # fmt: skip
    ref = pd.DataFrame(rows, columns=["instance", "restored", "upper_bound", "proven"])
    return ref.groupby("instance").agg(
        upper_bound=("upper_bound", "min"), ref_restored=("restored", "max"),
        proven=("proven", "max"),
    )  # fmt: skip


def fit_exponent(n: np.ndarray, seconds: np.ndarray) -> float:
    """Least-squares slope of ``log(seconds)`` against ``log(n)``: run time ~ ``n ** slope``."""
    keep = (seconds > 0) & (n > 0)
    if keep.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(n[keep]), np.log(seconds[keep]), 1)[0])


def scale_table(runs: pd.DataFrame, exact_dir: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per (N, algorithm): median wall and CPU seconds, mean gap to the bound and to the best."""
    ref = references_frame(exact_dir)
    df = runs.join(ref, on="instance")
    # instances without a reference row (N = 50, 100): the every-tour relaxation bound
    from grassland.formulations.relaxation import global_upper_bound

    missing = df.loc[df["upper_bound"].isna(), "instance"].unique()
    relax = {name: global_upper_bound(instance(name)).bound for name in missing}
    df["bound_source"] = np.where(df["upper_bound"].isna(), "relaxation", "reference")
    df["upper_bound"] = df["upper_bound"].fillna(df["instance"].map(relax))
    df["proven"] = df["proven"].fillna(False).astype(bool)
    best_run = df.groupby("instance")["restored"].max()
    df["best_known"] = np.fmax(df["instance"].map(best_run), df["ref_restored"].fillna(0))
    df["gap_bound_pct"] = 100 * (df["upper_bound"] - df["restored"]) / df["upper_bound"]
    df["gap_best_pct"] = 100 * (df["best_known"] - df["restored"]) / df["best_known"]
    table = (
        df.groupby(["n", "algorithm"])
        .agg(
            runs=("restored", "size"),
            instances=("instance", "nunique"),
            proven=("proven", "mean"),
            median_wall_s=("wall_s", "median"),
            median_cpu_s=("cpu_s", "median"),
            mean_gap_bound_pct=("gap_bound_pct", "mean"),
            mean_gap_best_pct=("gap_best_pct", "mean"),
            worst_gap_best_pct=("gap_best_pct", "max"),
            stopped=("stopped", "mean"),
        )
        .reset_index()
    )
    fits = []
    for alg, part in table.groupby("algorithm"):
        # only sizes where no run hit the cap, and above the timer's resolution
        part = part[(part["stopped"] == 0) & (part["median_cpu_s"] >= 0.005)]
        big = part[part["n"] >= 15]
        fits.append({
            "algorithm": alg,
            "exponent_all": fit_exponent(part["n"].to_numpy(float),
                                         part["median_cpu_s"].to_numpy(float)),
            "exponent_n15_up": fit_exponent(big["n"].to_numpy(float),
                                            big["median_cpu_s"].to_numpy(float)),
            "sizes_fitted": " ".join(str(int(v)) for v in part["n"]),
        })  # fmt: skip
    return table, pd.DataFrame(fits)


#: A method is "useful" at N while its mean gap to the best plan known stays within this many
#: percent; separately, the table says up to which N its runs finish their own default budget
#: before the wall-clock cap ``TIME_LIMIT_S`` (docs/families.md explains the choice).
USEFUL_GAP_PCT = 2.0


def useful_up_to(table: pd.DataFrame) -> dict[str, str]:
    """Per algorithm: where it stops being useful (the smallest measured N from which its mean
    gap to the best plan known is over the bar at that N and at every larger measured N), the
    sizes over the bar, and the largest N up to which no run was stopped by the cap."""
    out = {}
    for alg, part in table.sort_values("n").groupby("algorithm"):
        part = part[part["mean_gap_best_pct"].notna()]
        over = [(int(r.n), float(r.mean_gap_best_pct)) for r in part.itertuples()
                if r.mean_gap_best_pct > USEFUL_GAP_PCT]  # fmt: skip
        sizes = [int(v) for v in part["n"]]
        stop = None
        for n in reversed(sizes):
            if n not in {o[0] for o in over}:
                break
            stop = n
        where = (f"does not stop being useful up to N = {max(sizes)} (within the bar there)"
                 if stop is None
                 else f"stops being useful at N = {stop} (over the bar at every measured N from "
                 f"there to {max(sizes)})")  # fmt: skip
        listed = ", ".join(f"N = {n}: {g:.2f} %" for n, g in over) or "none"
        finishes = None
        for r in part.itertuples():
            if r.stopped > 0:
                break
            finishes = r.n
        f = f"up to N = {finishes}" if finishes is not None else "at no measured N"
        missing = sorted(set(table["n"]) - set(sizes))
        gone = f"; not run at N = {', '.join(map(str, missing))}" if missing else ""
        out[alg] = (f"{where}; sizes over the bar: {listed}; every run finishes its default "
                    f"budget within {TIME_LIMIT_S:g} s {f}{gone}")
    return out


def per_instance(runs: pd.DataFrame, exact_dir: Path) -> pd.DataFrame:
    """One row per instance: each algorithm's units (seed 1), the best known and the bound."""
    ref = references_frame(exact_dir)
    first = runs.sort_values("seed").drop_duplicates(["instance", "algorithm"])
    wide = first.pivot(index="instance", columns="algorithm", values="restored")
    order = runs.drop_duplicates("instance").set_index("instance")["n"]
    wide.insert(0, "n", order.reindex(wide.index))
    rows = []
    for name in wide.index:
        if name in ref.index:
            bound, proven = ref.loc[name, "upper_bound"], bool(ref.loc[name, "proven"])
            best_ref = ref.loc[name, "ref_restored"]
        else:
            from grassland.formulations.relaxation import global_upper_bound

            bound, proven, best_ref = global_upper_bound(instance(name)).bound, False, np.nan
        best = np.nanmax([wide.loc[name].drop("n").max(), best_ref])
        rows.append({"instance": name, "best_known": best, "upper_bound": bound,
                     "bound": "proven" if proven else "bound"})  # fmt: skip
    extra = pd.DataFrame(rows).set_index("instance")
    out = wide.join(extra).reset_index().sort_values(["n", "instance"])
    for col in out.columns:
        if col not in ("instance", "bound"):
            out[col] = pd.to_numeric(out[col]).astype("Int64")
    return out


def write_table(runs_path: Path, exact_dir: Path, out_dir: Path) -> pd.DataFrame:
    """``scale_summary.csv``, ``scale_fit.csv`` and ``scale.md`` from the runs file."""
    runs = pd.read_csv(runs_path)
    table, fits = scale_table(runs, exact_dir)
    atomic_write_text(out_dir / "scale_summary.csv", table.to_csv(index=False))
    atomic_write_text(out_dir / "scale_fit.csv", fits.to_csv(index=False))
    wide_t = table.pivot(index="n", columns="algorithm", values="median_cpu_s")
    wide_b = table.pivot(index="n", columns="algorithm", values="mean_gap_bound_pct")
    wide_g = table.pivot(index="n", columns="algorithm", values="mean_gap_best_pct")
    loads = runs["load"].describe() if "load" in runs else None
    md = [
        "# The heuristics at scale: run time and gap against N",
        "",
        f"{len(runs)} runs on {runs['instance'].nunique()} instances (S = 500 and 1000, seed 1 "
        "of each size; N <= 20 the paper generator's shipped sets, N >= 25 the `uniform` family), "
        "one process, `nice 10`, on the shared 2-core machine"
        + (f" (1-minute load average {loads['min']:.1f}-{loads['max']:.1f} during the runs)"
           if loads is not None else "") + f". Every run is capped at {TIME_LIMIT_S:g} s of "
        "wall clock; `scale_runs.csv` has each run's wall and CPU seconds and whether it reached "
        "the cap (`stopped`).",
        "Written by `python -m benchmarks.scale table` from `scale_runs.csv`.",
        "",
        "## Median CPU seconds per run",
        "",
        wide_t.round(3).to_markdown(),
        "",
        "## Mean gap to the best upper bound (%)",
        "",
        "The bound is the proven optimum where `results/exact/` has one (here every instance "
        "with N <= 20), otherwise the exact solver's bound (`results/exact/uniform.csv`) or the "
        "every-tour relaxation, so from N = 25 on this gap mixes the method's shortfall with the "
        "bound's looseness; the next table compares with the best plan known instead.",
        "",
        wide_b.round(2).to_markdown(),
        "",
        "## Mean gap to the best plan known (%)",
        "",
        wide_g.round(2).to_markdown(),
        "",
        "## Run-time growth",
        "",
        "Least-squares slope of log(median CPU s) against log(N) (run time ~ N^slope), over the "
        "sizes where no run hit the cap and the median is at least 5 ms (`sizes_fitted`), and "
        "over those with N >= 15.",
        "",
        fits.round(2).to_markdown(index=False),
        "",
        "## Where each method stops being useful",
        "",
        f"Quality bar: mean gap to the best plan known <= {USEFUL_GAP_PCT:g} %. Time: every run "
        f"capped at {TIME_LIMIT_S:g} s of wall clock; a run that reaches the cap is `stopped` "
        "(its default budget was not spent). A method not run at some N was left out of that "
        "size (docs/families.md says why).",
        "",
    ]
    for alg, verdict in useful_up_to(table).items():
        md.append(f"- `{alg}`: {verdict}")
    md += [
        "",
        "## Per instance",
        "",
        "Restored units per run (seed 1), the best plan known and the upper bound (`proven`: "
        "the optimum of `results/exact/`; `bound`: the exact solver's bound there, or the "
        "every-tour relaxation where no reference row exists).",
        "",
        per_instance(runs, exact_dir).to_markdown(index=False),
        "",
    ]
    atomic_write_text(out_dir / "scale.md", "\n".join(md))
    return table


def run(out_dir: Path, quick: bool = False) -> None:
    """``make bench``: the scale runs (quick: N <= 30 only) and the table."""
    out_dir = Path(out_dir)
    groups = tuple(g for g in SCALE if not quick or int(g[0].split("-n")[1].split("-")[0]) <= 30)
    path = out_dir / ("scale_runs_quick.csv" if quick else "scale_runs.csv")
    if path.exists():
        path.unlink()  # make bench re-measures from scratch
    scale_runs(path, groups)
    write_table(path, ROOT / "results" / "exact", out_dir)


# --- family selection -----------------------------------------------------------------------


def select_instance(family: str, side: int, size: int, seed: int) -> Instance:
    """A candidate instance of ``select``: ``paper`` is the paper's generator, the rest
    :func:`~grassland.core.families.generate_family` (``size`` areas in the file)."""
    from grassland.core.families import generate_family
    from grassland.core.generator import generate

    if family == "paper":
        return generate(side, size, seed, "paper")
    return generate_family(family, side, size, seed)


def select(out_path: Path, families: tuple[str, ...], n: int, seeds: tuple[int, ...],
           time_limit: float) -> pd.DataFrame:  # fmt: skip
    """Greedy, CHAPBILM and coop-dp against the labelling's optimum on candidate families.

    ``paper`` stands for the paper's generator; ``open`` and ``hard`` draw ``2 n`` areas (about
    half are skipped). One row per instance; the optimum is proved with the best plan as start.
    """
    from grassland.formulations.labelling import solve_labelling

    rows = []
    for fam in families:
        size = 2 * n if fam in ("open", "hard") else n
        for side in SCENARIOS:
            for seed in seeds:
                inst = select_instance(fam, side, size, seed)
                row: dict[str, Any] = {"family": fam, "instance": inst.name, "n": inst.n}
                best: tuple[int, Any] = (-1, None)
                for alg in ("greedy", "chapbilm", "coop-dp"):
                    r, plan = run_one(inst, alg, 1)
                    row[alg] = r["restored"]
                    row[f"{alg}_cpu_s"] = r["cpu_s"]
                    if plan is not None and r["restored"] > best[0]:
                        best = (r["restored"], plan)
                cpu0 = time.process_time()
                lab = solve_labelling(inst, best[1], time_limit=time_limit)
                row["optimum"] = lab.exact.upper_bound
                row["status"] = lab.exact.status
                row["labelling_cpu_s"] = round(time.process_time() - cpu0, 3)
                rows.append(row)
                print(row, flush=True)
                atomic_write_text(out_path, pd.DataFrame(rows).to_csv(index=False))
    return pd.DataFrame(rows)


#: The columns of a ``select`` CSV that :func:`select_table` reads.
SELECT_COLUMNS = ("family", "instance", "n", "greedy", "chapbilm", "coop-dp", "optimum", "status")
#: The select methods as the docs' table names them.
SELECT_METHODS = (("greedy", "greedy"), ("chapbilm", "CHAPBILM"), ("coop-dp", "coop-dp"))
#: The count columns of :func:`select_table`, in the docs' order.
SELECT_COUNTS = ("chapbilm_beats_greedy", "greedy_beats_chapbilm", "coop_dp_optimal")


def read_csv_of(
    path: Path, columns: tuple[str, ...], kind: str, writer: str | None = None
) -> pd.DataFrame:
    """A CSV written by ``python -m benchmarks.scale <kind>`` (or by ``writer``, a command); a
    missing, empty or foreign file exits with one message (no traceback)."""
    try:
        frame = pd.read_csv(path)
    except FileNotFoundError:
        how = writer or f"python -m benchmarks.scale {kind} --out ..."
        raise SystemExit(f"{path}: no such file (write it with `{how}`)") from None
    except (OSError, ValueError) as exc:  # pandas' EmptyDataError and ParserError are ValueErrors
        raise SystemExit(f"{path}: not a readable CSV ({exc})") from None
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise SystemExit(f"{path}: not a {kind} CSV (missing column(s) {', '.join(missing)})")
    return frame


def read_select(path: Path) -> pd.DataFrame:
    """A ``select`` CSV (:func:`read_csv_of`)."""
    return read_csv_of(path, SELECT_COLUMNS, "select")


def select_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Per family (in the frame's order): the proven instances, their mean ``n``, each method's
    mean gap to the optimum (%) and its standard error over the instances (``sem_<method>_pct``),
    and the counts of instances where CHAPBILM restores more than ``greedy``, fewer, and where
    coop-dp is optimal.

    Only instances whose optimum was proven (``status == "optimal"``) count: an unproved
    instance's ``optimum`` is an upper bound, and its gaps would mix the bound's looseness in.
    A method without a feasible plan (empty ``restored``) counts as a 100 % gap.
    """
    missing = [c for c in SELECT_COLUMNS if c not in frame.columns]
    if missing:
        raise ValueError(f"not a select CSV: missing column(s) {', '.join(missing)}")
    rows = []
    for fam, part in frame.groupby("family", sort=False):
        proven = part[part["status"] == "optimal"]
        opt = proven["optimum"].astype(float)
        got = {alg: proven[alg].astype(float).fillna(0.0) for alg, _ in SELECT_METHODS}
        row: dict[str, Any] = {
            "family": fam,
            "instances": len(proven),
            "unproved": len(part) - len(proven),
            "mean_n": float(proven["n"].mean()) if len(proven) else float("nan"),
        }
        for alg, _ in SELECT_METHODS:
            gap = 100 * (opt - got[alg]) / opt
            row[f"gap_{alg}_pct"] = float(gap.mean()) if len(proven) else float("nan")
            # the spread over the instances: std / sqrt(instances), NaN below two instances
            row[f"sem_{alg}_pct"] = float(gap.sem()) if len(proven) > 1 else float("nan")
        row["chapbilm_beats_greedy"] = int((got["chapbilm"] > got["greedy"]).sum())
        row["greedy_beats_chapbilm"] = int((got["greedy"] > got["chapbilm"]).sum())
        row["coop_dp_optimal"] = int((got["coop-dp"] == opt).sum())
        rows.append(row)
    return pd.DataFrame(rows)


#: The family sets whose references :func:`references_markdown` tables (docs/families.md).
REFERENCE_SETS = ("seedcap", "centre", "cluster", "hard", "uniform")


def references_summary(exact_dir: Path, sets: tuple[str, ...] = REFERENCE_SETS) -> pd.DataFrame:
    """One row per (family set, N): how many references are proven, their times and memory, and
    the gaps and bound sources of the rest (from ``exact_dir/<set>.csv``)."""
    rows = []
    for name in sets:
        path = exact_dir / f"{name}.csv"
        if not path.exists():
            continue
        for r in read_references(path):
            st = r.stats or {}
            rows.append({
                "set": name, "N": int(r.instance.split("-n")[1].split("-")[0]),
                "restorable": len(r.tour or []), "proven": r.exact_status == "optimal",
                "seconds": r.runtime_s, "rss": st.get("max_rss_mb"), "gap": r.gap,
                "source": st.get("upper_bound_source"),
            })  # fmt: skip
    frame = pd.DataFrame(rows)
    out = []
    for (name, n), g in frame.groupby(["set", "N"], sort=False):
        rest = g[~g["proven"]]
        lo, hi = int(g["restorable"].min()), int(g["restorable"].max())
        out.append({
            "set": name, "N": n, "restorable": str(lo) if lo == hi else f"{lo}-{hi}",
            "instances": len(g), "proven optimal": int(g["proven"].sum()),
            "median s": round(float(g["seconds"].median()), 1),
            "max s": round(float(g["seconds"].max()), 1),
            "max RSS MB": round(float(g["rss"].max())) if g["rss"].notna().any() else None,
            "gap of the rest %": "" if rest.empty else
            f"{100 * rest['gap'].min():.1f}-{100 * rest['gap'].max():.1f}",
            "bound of the rest": ", ".join(sorted(set(rest["source"].dropna()))),
        })  # fmt: skip
    return pd.DataFrame(out)


def references_markdown(exact_dir: Path) -> str:
    """docs/families.md's table of the certified family references."""
    frame = references_summary(exact_dir)
    head = "| " + " | ".join(frame.columns) + " |"
    align = "|:--|--:|:--|--:|--:|--:|--:|--:|:--|:--|"
    lines = [head, align]
    for row in frame.itertuples(index=False):
        cells = ["" if v is None or (isinstance(v, float) and np.isnan(v)) else str(v) for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def select_markdown(frame: pd.DataFrame) -> str:
    """The docs' table "Mean gap to the optimum (%)" of a ``select`` CSV (:func:`select_table`),
    gaps to two decimals; a last line counts the instances left out as unproved and gives the
    range over the families of each method's standard error."""
    table = select_table(frame)
    head = ["family", "instances", "mean n"] + [name for _, name in SELECT_METHODS] + [
        "CHAPBILM > greedy", "greedy > CHAPBILM", "coop-dp optimal"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|:--|" + "--:|" * (len(head) - 1)]
    for r in table.to_dict("records"):
        name = "paper (generator)" if r["family"] == "paper" else str(r["family"])
        cells = [name, str(r["instances"]), f"{round(r['mean_n'], 1):g}"]
        cells += [f"{r[f'gap_{alg}_pct']:.2f}" for alg, _ in SELECT_METHODS]
        cells += [str(r[k]) for k in SELECT_COUNTS]
        lines.append("| " + " | ".join(cells) + " |")
    left = int(table["unproved"].sum())
    sems = ", ".join(
        f"{name} {table[f'sem_{alg}_pct'].min():.2f}-{table[f'sem_{alg}_pct'].max():.2f}"
        for alg, name in SELECT_METHODS
    )
    lines += ["", f"{int(table['instances'].sum())} of {len(frame)} instances proven optimal; "
              f"{left} unproved left out. Standard error of a family's mean gap (std over its "
              f"instances / sqrt(instances)), points: {sems}."]  # fmt: skip
    return "\n".join(lines) + "\n"


def select_seeds(select_path: Path, out_path: Path, seeds: tuple[int, ...],
                 algorithm: str = "chapbilm") -> pd.DataFrame:  # fmt: skip
    """``algorithm`` once per seed on every instance of a ``select`` CSV, against its optimum.

    The instances are regenerated from their names (the generator is deterministic; a name or
    size that does not match the CSV's row stops the run). One row per (instance, seed), the
    file rewritten after each instance. The CSV's own run (seed 1) must come back the same.
    """
    from grassland.app import algorithms

    frame = read_select(select_path)
    try:
        algorithms.get(algorithm)
    except InputError as exc:
        raise SystemExit(str(exc)) from None
    rows: list[dict[str, Any]] = []
    for rec in frame.to_dict("records"):
        try:  # the name carries scenario, size and seed; the family column the generator
            _, side, size, seed = str(rec["instance"]).split("-")
            inst = select_instance(str(rec["family"]), int(side[1:]), int(size[1:]),
                                   int(seed[1:]))  # fmt: skip
        except (ValueError, InputError) as exc:
            raise SystemExit(f"{select_path}: {rec['instance']}: not a select instance ({exc})"
                             ) from None  # fmt: skip
        if inst.name != rec["instance"] or inst.n != rec["n"]:
            raise SystemExit(f"{select_path}: {rec['instance']} does not regenerate "
                             f"(got {inst.name}, n = {inst.n})")  # fmt: skip
        for s in seeds:
            r, _ = run_one(inst, algorithm, s)
            ran = rec.get(algorithm)  # the select CSV's own run, if it has one
            same = r["restored"] == ran or (r["restored"] is None and pd.isna(ran))
            if s == 1 and algorithm in frame.columns and not same:
                raise SystemExit(f"{inst.name}: {algorithm} seed 1 restored {r['restored']}, "
                                 f"the select CSV says {rec[algorithm]}")  # fmt: skip
            rows.append({"family": rec["family"], "instance": inst.name, "n": inst.n,
                         "algorithm": algorithm, "seed": s, "restored": r["restored"],
                         "cpu_s": r["cpu_s"], "optimum": rec["optimum"],
                         "status": rec["status"]})  # fmt: skip
        print(f"[{load()}] {inst.name}: {[x['restored'] for x in rows[-len(seeds):]]} "
              f"(optimum {rec['optimum']}, {rec['status']})", flush=True)
        atomic_write_text(out_path, pd.DataFrame(rows).to_csv(index=False))
    return pd.DataFrame(rows)


#: The columns of a ``select-seeds`` CSV that :func:`seeds_table` reads.
SEEDS_COLUMNS = ("family", "instance", "seed", "restored", "optimum", "status")


def seeds_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Per family (in the frame's order), over its proven instances: the family's mean gap to the
    optimum (%) for each seed, summarised as the mean over the seeds, the lowest and highest
    seed, and seed 1's; and the share of runs at the optimum. No plan counts as a 100 % gap."""
    missing = [c for c in SEEDS_COLUMNS if c not in frame.columns]
    if missing:
        raise ValueError(f"not a select-seeds CSV: missing column(s) {', '.join(missing)}")
    proven = frame[frame["status"] == "optimal"].copy()
    opt = proven["optimum"].astype(float)
    proven["gap"] = 100 * (opt - proven["restored"].astype(float).fillna(0.0)) / opt
    rows = []
    for fam, part in proven.groupby("family", sort=False):
        per_seed = part.groupby("seed")["gap"].mean()
        rows.append({
            "family": fam,
            "instances": part["instance"].nunique(),
            "seeds": len(per_seed),
            "mean_gap_pct": float(per_seed.mean()),
            "min_seed_gap_pct": float(per_seed.min()),
            "max_seed_gap_pct": float(per_seed.max()),
            "seed1_gap_pct": float(per_seed.get(1, float("nan"))),
            "at_optimum": float((part["gap"] == 0).mean()),
        })  # fmt: skip
    return pd.DataFrame(rows)


def seeds_markdown(frame: pd.DataFrame) -> str:
    """:func:`seeds_table` as the markdown table of docs/families.md."""
    table = seeds_table(frame)
    alg = ", ".join(sorted(str(a) for a in frame["algorithm"].unique())) if (
        "algorithm" in frame.columns) else "the algorithm"  # fmt: skip
    head = ["family", "instances", "seeds", f"{alg} mean gap %", "lowest seed", "highest seed",
            "seed 1", "runs at the optimum"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|:--|" + "--:|" * (len(head) - 1)]
    for r in table.to_dict("records"):
        name = "paper (generator)" if r["family"] == "paper" else str(r["family"])
        cells = [name, str(r["instances"]), str(r["seeds"])]
        cells += [f"{r[k]:.2f}" for k in ("mean_gap_pct", "min_seed_gap_pct",
                                          "max_seed_gap_pct", "seed1_gap_pct")]  # fmt: skip
        cells.append(f"{100 * r['at_optimum']:.0f} %")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _seed_list(text: str) -> tuple[int, ...]:
    """``--seeds``: comma-separated non-negative integers (argparse turns the error into one
    usage message)."""
    try:
        seeds = tuple(int(v) for v in text.split(","))
    except ValueError:
        msg = f"expected comma-separated integers, got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"expected non-negative seeds, got {text!r}")
    return seeds


def main(argv: list[str] | None = None) -> int:
    from benchmarks import _cli

    p = _cli.Parser(prog="python -m benchmarks.scale")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("references", help="prove or bound a family set")
    r.add_argument("--set", required=True, choices=sorted(FAMILY_SETS))
    r.add_argument("--sizes", default=None, help="comma-separated N (default: all)")
    r.add_argument("--names", default=None, help="comma-separated instance names")
    r.add_argument("--exact-dir", type=Path, default=ROOT / "results" / "exact")
    r.add_argument("--time-limit", type=float, default=600.0)
    r.add_argument("--threads", type=int, default=1)
    r.add_argument("--memory-limit-gb", type=float, default=6.0)
    r.add_argument("--incumbent", choices=["coop-dp", "greedy"], default="coop-dp")
    r.add_argument("--schedule", choices=["descend", "ascend"], default="descend")
    o = sub.add_parser("prove", help="one instance; prints its reference row as JSON")
    o.add_argument("name")
    o.add_argument("--time-limit", type=float, default=600.0)
    o.add_argument("--threads", type=int, default=1)
    o.add_argument("--memory-limit-gb", type=float, default=6.0)
    o.add_argument("--incumbent", choices=["coop-dp", "greedy"], default="coop-dp")
    o.add_argument("--schedule", choices=["descend", "ascend"], default="descend")
    u = sub.add_parser("runs", help="the heuristics on the scale instances")
    u.add_argument("--out", type=Path, default=ROOT / "results" / "bench" / "scale_runs.csv")
    u.add_argument("--seeds", default="1")
    u.add_argument("--max-n", type=int, default=100)
    u.add_argument("--algorithms", default=",".join(ALGORITHMS))
    t = sub.add_parser("table", help="scale.md from the runs")
    t.add_argument("--runs", type=Path, default=ROOT / "results" / "bench" / "scale_runs.csv")
    t.add_argument("--out-dir", type=Path, default=ROOT / "results" / "bench")
    s = sub.add_parser("select", help="measure candidate families")
    s.add_argument(
        "--families", default="paper,uniform,cluster,centre,edge,mixed,seedcap,open,hard"
    )
    s.add_argument("--n", type=int, default=15)
    s.add_argument("--seeds", default="1,2")
    s.add_argument("--time-limit", type=float, default=120.0)
    s.add_argument("--out", type=Path, default=ROOT / "results" / "bench" / "families_select.csv")
    st = sub.add_parser("select-table", help="the docs' mean-gap table of a select CSV")
    st.add_argument("csv", nargs="?", type=Path,
                    default=ROOT / "results" / "bench" / "families_select_n15.csv")  # fmt: skip
    st.add_argument("--seeds", action="store_true",
                    help="CSV is a select-seeds file: print the seed-spread table")  # fmt: skip
    rt = sub.add_parser("references-table", help="the docs' table of the family references")
    rt.add_argument("--exact-dir", type=Path, default=ROOT / "results" / "exact")
    ss = sub.add_parser("select-seeds", help="one algorithm over seeds on a select CSV")
    ss.add_argument("--select", type=Path,
                    default=ROOT / "results" / "bench" / "families_select_n15.csv")  # fmt: skip
    ss.add_argument("--seeds", type=_seed_list, default=tuple(range(1, 11)),
                    help="comma-separated seeds (default 1-10)")  # fmt: skip
    ss.add_argument("--algorithm", default="chapbilm")
    ss.add_argument("--out", type=Path,
                    default=ROOT / "results" / "bench" / "families_select_n15_seeds.csv")
    args = p.parse_args(argv)
    if args.cmd == "references":
        references(
            args.set, args.exact_dir, args.time_limit, args.threads, args.memory_limit_gb,
            None if args.sizes is None else tuple(int(v) for v in args.sizes.split(",")),
            None if args.names is None else tuple(args.names.split(",")), args.incumbent,
            args.schedule,
        )  # fmt: skip
    elif args.cmd == "prove":
        rec = prove(instance(args.name), args.time_limit, args.threads, args.memory_limit_gb,
                    args.incumbent, args.schedule)  # fmt: skip
        print(json.dumps(rec.to_row()))
    elif args.cmd == "runs":
        groups = tuple(
            g for g in SCALE if int(g[0].split("-n")[1].split("-")[0]) <= args.max_n
        )
        scale_runs(args.out, groups, tuple(args.algorithms.split(",")),
                   tuple(int(v) for v in args.seeds.split(",")))  # fmt: skip
    elif args.cmd == "table":
        print(write_table(args.runs, ROOT / "results" / "exact", args.out_dir).to_string())
    elif args.cmd == "select-table":
        if args.seeds:
            print(seeds_markdown(read_csv_of(args.csv, SEEDS_COLUMNS, "select-seeds")), end="")
        else:
            print(select_markdown(read_select(args.csv)), end="")
    elif args.cmd == "references-table":
        print(references_markdown(args.exact_dir), end="")
    elif args.cmd == "select-seeds":
        out = select_seeds(args.select, args.out, args.seeds, args.algorithm)
        print(seeds_markdown(out), end="")
    else:
        select(args.out, tuple(args.families.split(",")), args.n,
               tuple(int(v) for v in args.seeds.split(",")), args.time_limit)  # fmt: skip
    return 0


if __name__ == "__main__":
    from benchmarks import _cli

    _cli.entry("python -m benchmarks.scale", main)
