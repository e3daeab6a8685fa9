"""Measure the readings of the paper's vague points on the ``paper`` set (issue 12).

Usage (from the repository root, with the project's virtual environment)::

    python benchmarks/readings.py runs  [--runs 3] [--jobs 2] [--readings R0,R2,...]
    python benchmarks/readings.py table
    python benchmarks/readings.py speed --old-tree PATH [--rounds 3] [--repeats 3]
    python benchmarks/readings.py estimate [--seeds 2]
    python benchmarks/readings.py uniform [--samples 4000]
    python benchmarks/readings.py unseen [--runs 5] [--seeds 101,102,103,104,105] [--work DIR]

``runs`` runs every algorithm under every reading on the 30 ``paper`` instances (``--runs`` runs
each, seeds from the campaign's seed derivation, so run ``r`` of an instance has the same seed for
every algorithm and reading) and appends one row per run to ``results/bench/readings_runs.csv``
(restartable: finished rows are skipped). A run whose algorithm does not depend on a reading's
changed fields is not repeated: it is the same run as under the base reading and is copied.

``table`` computes, per reading and scenario, the paper's Table 6 quantity (improvement % of
CHAPBILM's average over each rival's average), the within-instance SDs next to the paper's, and
CHAPBILM's mean gap to the certified optima (``results/exact/paper.csv``); it scores each reading
against the paper and writes ``results/bench/readings.md`` and ``readings_table.csv``.

``unseen`` generates instances the suite has never seen (the paper's generator, N = 15, the six
scenarios, generator seeds not shipped: the shipped sets use 1-5), certifies their optima with
``exact`` (labelling), runs ``grassland compare`` on them at the defaults (store, tables and
claims under ``--work``, default ``/tmp/grassland-unseen-UID``, never under ``results/``) and
compares its ``claims.md`` verdicts with the committed ``results/paper/claims.md``: writes
``results/bench/readings_unseen.md``, ``readings_unseen.csv`` and the optima,
``readings_unseen_optima.csv``.

``speed`` times one CHAPBILM run at the paper's parameters with this tree's code and with an old
tree's code (``--old-tree``: a checkout of commit b0bd558, e.g. ``git worktree add ../old
b0bd558``), alternating the two in subprocesses, and writes ``results/bench/readings_speed.md``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "bench"
RUNS_CSV = OUT / "readings_runs.csv"
CAMPAIGN_SEED = 2024

COOPERATIVE = ("chapbilm", "chapbil", "chails")
BASELINES = ("ha-pbilm", "ha-pbil", "ha-ils", "ortools-pbilm", "ortools-pbil", "ortools-ils")
ALGORITHMS = COOPERATIVE + BASELINES

#: The readings measured. R0 is commit b0bd558's behaviour; the others change one or a few
#: fields from R1 (R0 with CHAILS at PBIL's per-tour budget).
TODAY = {"infeasible": "boundary", "pbil_model": "per_tour", "selection": "truncation",
         "ha_loop": "sampled", "ils_budget": "iterations"}  # fmt: skip
R1 = {**TODAY, "ils_budget": "pbil"}
READINGS: dict[str, dict[str, Any]] = {  # in the order they are run
    "R0": TODAY,
    "R1": R1,
    "R3": {**R1, "infeasible": "penalty"},
    "R2": {**R1, "infeasible": "drop"},
    "R8": {**R1, "infeasible": "drop", "pbil_model": "carried", "selection": "tournament"},
    "R9": {**R1, "infeasible": "penalty", "pbil_model": "carried", "selection": "tournament"},
    "R5": {**R1, "pbil_model": "carried"},
    "R6": {**R1, "selection": "tournament"},
    "R7": {**R1, "ha_loop": "full"},
    "R4": {**R1, "infeasible": "reject", "redraws": 3},
}


def factorial_name(reading: dict[str, Any]) -> str:
    """The code of a factorial reading (issue 24): selection T(ournament) / U (truncation), MRELS
    on B(est so far) / E(very tour), model C(arried) / F(resh per tour), infeasible b(oundary) /
    p(enalty); suffix ``i`` for ``ils_budget=iterations``, ``h`` for ``ha_loop=full``."""
    return ("T" if reading["selection"] == "tournament" else "U") + (
        "B" if reading["mrels_on"] == "best" else "E") + (
        "C" if reading["pbil_model"] == "carried" else "F") + (
        "b" if reading["infeasible"] == "boundary" else "p") + (
        "i" if reading["ils_budget"] == "iterations" else "") + (
        "h" if reading["ha_loop"] == "full" else "")  # fmt: skip


def _factorial() -> dict[str, dict[str, Any]]:
    """The factorial of issue 24, from the paper-literal corner (tournament, MRELS on the best so
    far): selection x mrels_on x pbil_model x infeasible (boundary, penalty: the two repairs
    that are not degenerate on every corner measured) x ils_budget, with ``ha_loop=sampled``
    (32), plus ``ha_loop=full`` at the four paper-literal corners (``ils_budget=pbil``): 36."""
    out: dict[str, dict[str, Any]] = {}
    for sel in ("tournament", "truncation"):
        for mrels_on in ("best", "tour"):
            for model in ("carried", "per_tour"):
                for inf in ("boundary", "penalty"):
                    for ils in ("pbil", "iterations"):
                        r = {**TODAY, "selection": sel, "mrels_on": mrels_on, "pbil_model": model,
                             "infeasible": inf, "ils_budget": ils}  # fmt: skip
                        out[factorial_name(r)] = r
    for model in ("carried", "per_tour"):
        for inf in ("boundary", "penalty"):
            r = {**TODAY, "selection": "tournament", "mrels_on": "best", "pbil_model": model,
                 "infeasible": inf, "ils_budget": "pbil", "ha_loop": "full"}  # fmt: skip
            out[factorial_name(r)] = r
    return out


#: The factorial readings (issue 24); the ones equal to a reading above share its runs.
FACTORIAL = _factorial()
READINGS.update(FACTORIAL)
#: A field a reading does not name has its default (``mrels_on`` is newer than R0-R9).
FIELD_DEFAULTS: dict[str, Any] = {"mrels_on": "tour"}

#: Which reading fields each algorithm depends on (the others cannot change its result).
_PBIL = ("infeasible", "redraws", "selection")
DEPENDS: dict[str, tuple[str, ...]] = {
    "chapbilm": (*_PBIL, "pbil_model", "ha_loop", "mrels_on"),
    "chapbil": (*_PBIL, "pbil_model", "ha_loop"),
    "chails": ("ils_budget", "ha_loop"),
    "ha-pbilm": (*_PBIL, "ha_loop"),
    "ha-pbil": (*_PBIL, "ha_loop"),
    "ha-ils": ("ils_budget", "ha_loop"),
    "ortools-pbilm": _PBIL,
    "ortools-pbil": _PBIL,
    "ortools-ils": ("ils_budget",),
}

FIELDS = ("reading", "instance", "side", "algorithm", "run", "seed", "restored", "feasible",
          "evaluations", "runtime_s", "source")  # fmt: skip


def effective(alg: str, reading: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
    """The part of ``reading`` that ``alg`` depends on (runs with equal parts are equal)."""
    return tuple((k, reading.get(k, FIELD_DEFAULTS.get(k))) for k in DEPENDS[alg])


def _run_one(job: tuple[str, str, dict[str, Any], int, int]) -> dict[str, Any]:
    from grassland.app import algorithms
    from grassland.core.instance import read_instance

    inst_name, alg, params, run, seed = job
    inst = read_instance(ROOT / "instances" / f"{inst_name}.json")
    start = time.perf_counter()
    res = algorithms.run(alg, inst, seed=seed, params=params)
    wall = time.perf_counter() - start
    from grassland.core.evaluator import evaluate

    feasible, restored = False, 0
    if res.tour is not None and res.sigma is not None:  # re-scored by the one evaluator
        ev = evaluate(inst, res.tour, res.sigma)
        feasible, restored = ev.feasible, int(ev.restored) if ev.feasible else 0
    return {"instance": inst_name, "algorithm": alg, "run": run, "seed": seed,
            "restored": restored, "feasible": feasible,
            "evaluations": res.stats.get("evaluations"), "runtime_s": round(wall, 4)}  # fmt: skip


def _instances() -> list[str]:
    names = sorted(p.stem for p in (ROOT / "instances").glob("paper-*.json"))
    return sorted(names, key=lambda s: (int(s.split("-")[1][1:]), int(s.split("-i")[1])))


def cmd_runs(args: argparse.Namespace) -> None:
    from grassland.app.campaign import derive_seed

    readings = [r.strip() for r in args.readings.split(",")] if args.readings else list(READINGS)
    OUT.mkdir(parents=True, exist_ok=True)
    done: dict[tuple[str, str, str, int], dict[str, Any]] = {}
    if RUNS_CSV.exists():
        with RUNS_CSV.open() as f:
            for row in csv.DictReader(f):
                done[(row["reading"], row["instance"], row["algorithm"], int(row["run"]))] = row
    names = _instances()
    # one computed run per (algorithm, effective reading, instance, run); readings share it
    canonical: dict[tuple[Any, ...], str] = {}
    todo: list[tuple[str, str, dict[str, Any], int, int]] = []
    todo_keys: set[tuple[Any, ...]] = set()
    for rd in READINGS:  # in READINGS' order, so a reading run alone still shares earlier runs
        for alg in ALGORITHMS:
            eff = effective(alg, READINGS[rd])
            canonical.setdefault((alg, eff), rd)
    for rd in readings:
        for alg in ALGORITHMS:
            if canonical[(alg, effective(alg, READINGS[rd]))] != rd:
                continue
            for name in names:
                for run in range(args.runs):
                    if (rd, name, alg, run) in done:
                        continue
                    seed = derive_seed(CAMPAIGN_SEED, name, run)
                    todo.append((name, alg, {**READINGS[rd]}, run, seed))
                    todo_keys.add((rd, name, alg, run))
    print(f"{len(todo)} runs to do on {args.jobs} process(es)", file=sys.stderr)
    new = not RUNS_CSV.exists()
    start = time.perf_counter()
    with RUNS_CSV.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        if new:
            w.writeheader()

        def store(rd: str, row: dict[str, Any], source: str) -> None:
            side = int(row["instance"].split("-")[1][1:])
            out = {**row, "reading": rd, "side": side, "source": source}
            w.writerow({k: out[k] for k in FIELDS})
            done[(rd, row["instance"], row["algorithm"], int(row["run"]))] = out

        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            readings_of = {
                (alg, eff): rd for (alg, eff), rd in canonical.items()
            }
            for i, row in enumerate(pool.map(_run_one, todo, chunksize=1)):
                rd = readings_of[(row["algorithm"], effective(row["algorithm"], todo[i][2]))]
                store(rd, row, "run")
                f.flush()
                if i % 100 == 0:
                    print(f"{i}/{len(todo)} in {time.perf_counter() - start:.0f} s",
                          file=sys.stderr, flush=True)  # fmt: skip
        # copies for the readings that share a run
        for rd in readings:
            for alg in ALGORITHMS:
                src = canonical[(alg, effective(alg, READINGS[rd]))]
                if src == rd:
                    continue
                for name in names:
                    for run in range(args.runs):
                        if (rd, name, alg, run) not in done and (src, name, alg, run) in done:
                            store(rd, dict(done[(src, name, alg, run)]), f"same as {src}")
    print(f"done in {time.perf_counter() - start:.0f} s", file=sys.stderr)


# --- the table --------------------------------------------------------------------------------


_Paper = tuple[dict[str, dict[int, float]], dict[str, dict[int, tuple[float, float, float]]]]


def _paper() -> _Paper:
    from grassland.app.paper_numbers import IMPROVEMENT, RESULTS

    return IMPROVEMENT, RESULTS


def _complete(runs: Any) -> Any:
    """Add the rows of readings that share a run with an earlier reading (copied, marked)."""
    import pandas as pd

    canonical: dict[tuple[Any, ...], str] = {}
    for rd in READINGS:
        for alg in ALGORITHMS:
            canonical.setdefault((alg, effective(alg, READINGS[rd])), rd)
    have = set(zip(runs["reading"], runs["algorithm"], strict=True))
    extra = []
    for rd in READINGS:
        if rd not in set(runs["reading"]):
            continue
        for alg in ALGORITHMS:
            src = canonical[(alg, effective(alg, READINGS[rd]))]
            if (rd, alg) not in have and (src, alg) in have:
                rows = runs[(runs["reading"] == src) & (runs["algorithm"] == alg)].copy()
                rows["reading"] = rd
                rows["source"] = f"same as {src}"
                extra.append(rows)
    out = pd.concat([runs, *extra], ignore_index=True) if extra else runs
    out = out.drop_duplicates(["reading", "instance", "algorithm", "run"])
    # every reading keeps the runs 0 .. r-1 that all its algorithms have on all instances;
    # readings measured only in part are left out
    n_inst = out["instance"].nunique()
    keep = []
    for _rd, g in out.groupby("reading", sort=False):
        if g["algorithm"].nunique() < len(ALGORITHMS):
            continue
        per = g.groupby(["algorithm", "run"]).size()
        r = 0
        while all(per.get((alg, r), 0) == n_inst for alg in ALGORITHMS):
            r += 1
        if r >= 2:
            keep.append(g[g["run"] < r])
    return pd.concat(keep, ignore_index=True)


def build_table() -> tuple[Any, Any, Any]:
    import numpy as np
    import pandas as pd

    improvement, results = _paper()
    runs = _complete(pd.read_csv(RUNS_CSV))
    opt = pd.read_csv(ROOT / "results" / "exact" / "paper.csv")[["instance", "restored"]]
    runs = runs.merge(opt.rename(columns={"restored": "optimum"}), on="instance")
    sides = sorted(runs["side"].unique())
    rows = []
    for rd, g in runs.groupby("reading", sort=False):
        avg = g.groupby(["algorithm", "side"])["restored"].mean()
        sd = g.groupby(["algorithm", "side", "instance"])["restored"].std(ddof=1)
        sd = sd.groupby(["algorithm", "side"]).mean()
        for rival in ALGORITHMS[1:]:
            for side in sides:
                ours = 100 * (avg["chapbilm", side] - avg[rival, side]) / avg[rival, side]
                rows.append({"reading": rd, "rival": rival, "side": side,
                             "ours": ours, "paper": improvement[rival][side]})  # fmt: skip
    imp = pd.DataFrame(rows)
    sdrows = []
    for rd, g in runs.groupby("reading", sort=False):
        sd = g.groupby(["algorithm", "side", "instance"])["restored"].std(ddof=1)
        sd = sd.groupby(["algorithm", "side"]).mean()
        for alg in ALGORITHMS:
            for side in sides:
                sdrows.append({"reading": rd, "algorithm": alg, "side": side,
                               "ours_sd": sd[alg, side],
                               "paper_sd": results[alg][side][2]})  # fmt: skip
    sds = pd.DataFrame(sdrows)
    scores = []
    for rd, g in imp.groupby("reading", sort=False):
        sign = int((np.sign(g["ours"].round(1)) == np.sign(g["paper"])).sum())
        mae = float((g["ours"] - g["paper"]).abs().mean())
        # the size error as a ratio: |ln(avg_c / avg_r, ours) - ln(avg_c / avg_r, paper's)|
        lre = float((np.log1p(g["ours"] / 100) - np.log1p(g["paper"] / 100)).abs().mean())
        flips = g[np.sign(g["ours"].round(1)) != np.sign(g["paper"])]
        reversed_cells = "; ".join(
            f"{r.rival} at {r.side}: {r.ours:+.1f} vs {r.paper:+.1f}" for r in flips.itertuples()
        )
        s = sds[sds["reading"] == rd]
        pos = s[s["paper_sd"] > 0]
        # an algorithm whose runs never vary (SD 0 on every instance) where the paper's vary is
        # degenerate under this reading: a Table 6 sign it matches is not the paper's finding
        flat = pos.groupby("algorithm")["ours_sd"].max()
        degenerate = ", ".join(sorted(flat[flat == 0].index))
        sd_err = float(np.abs(np.log((pos["ours_sd"] + 0.05) / pos["paper_sd"])).mean())
        gr = runs[(runs["reading"] == rd) & (runs["algorithm"] == "chapbilm")]
        gaps = 100 * (gr["optimum"] - gr["restored"]) / gr["optimum"]
        gap = float(gaps.mean())
        gap_by_side = gaps.groupby(gr["side"]).mean()
        evals = runs[(runs["reading"] == rd)].groupby("algorithm")["evaluations"].mean()
        secs = runs[(runs["reading"] == rd) & (runs["source"] == "run")]
        scores.append({"reading": rd, "admissible": not degenerate, "degenerate": degenerate,
                       "signs": sign, "cells": len(g), "log_ratio_err": lre,
                       "mae_pct": mae, "reversed": reversed_cells,
                       "sd_log_err": sd_err, "chapbilm_gap_pct": gap,
                       "chapbilm_evals": evals.get("chapbilm"),
                       "chails_evals": evals.get("chails"),
                       "chapbilm_s": secs[secs["algorithm"] == "chapbilm"]["runtime_s"].mean(),
                       **{f"gap_{int(k)}": float(v) for k, v in gap_by_side.items()},
                       })  # fmt: skip
    return imp, sds, pd.DataFrame(scores)


def _describe(rd: str) -> str:
    r = READINGS[rd]
    diff = {k: v for k, v in r.items() if TODAY.get(k) != v}
    if not diff:
        return "commit b0bd558 (" + ", ".join(f"{k}={v}" for k, v in TODAY.items()) + ")"
    return "R0 with " + ", ".join(f"{k}={v}" for k, v in diff.items())


def cmd_table(args: argparse.Namespace) -> None:
    import pandas as pd

    imp, sds, scores = build_table()
    scores = scores.sort_values(
        ["admissible", "signs", "log_ratio_err"], ascending=[False, False, True]
    )
    imp.to_csv(OUT / "readings_table.csv", index=False, float_format="%.2f")
    runs = _complete(pd.read_csv(RUNS_CSV))
    n_runs = int(runs.groupby("reading")["run"].max().min()) + 1
    lines = [
        "# Readings of the paper's vague points, measured on the `paper` set",
        "",
        f"`python -m benchmarks.readings runs --runs {n_runs}` then `table`: 30 instances "
        f"(6 scenarios x 5), {n_runs} runs each, paper parameters (91 x 36 tours, PBIL 10 x 80). "
        "Improvement % = 100 (avg CHAPBILM - avg rival) / avg rival over the scenario's 5 x "
        f"{n_runs} runs (the paper: one instance x 30 runs). SD: the SD over the runs of one "
        "instance, averaged over the scenario's 5 instances (the paper: SD over 30 runs of its one "
        "instance).",
        "",
        "Score (the criterion that chooses the defaults): a reading is admissible unless it makes "
        "an algorithm degenerate (its runs never vary, SD 0 on every instance of every scenario, "
        "where the paper's SDs are positive: the paper's findings were made with varying runs); "
        "among admissible readings, `signs` = cells (8 rivals x 6 scenarios = 48) where our "
        "improvement has the paper's sign (ours rounded to 0.1 %; 0 counts as neither), "
        "higher is better; then "
        "`log_ratio_err` = mean over the 48 cells of |ln(1 + ours/100) - ln(1 + paper/100)| (the "
        "error in the ratio CHAPBILM / rival, so a rival 4x worse than the paper says weighs "
        "like one 4x better), lower is better. Shown too: `mae_pct` = mean |ours - paper| in "
        "points; `sd_log_err` = mean |ln((our SD + 0.05) / paper SD)| over the algorithms and "
        "scenarios with a positive paper SD; `chapbilm_gap_pct` = CHAPBILM's mean gap to the "
        "certified optimum. Sorted by admissible, signs, then log_ratio_err.",
        "",
        "| reading | what | degenerate | signs | log_ratio_err | mae_pct | sd_log_err | "
        "chapbilm_gap_pct | chapbilm evals | chails evals |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, s in scores.iterrows():
        lines.append(
            f"| {s['reading']} | {_describe(s['reading'])} | {s['degenerate'] or '-'} | "
            f"{s['signs']}/{s['cells']} | "
            f"{s['log_ratio_err']:.3f} | {s['mae_pct']:.1f} | {s['sd_log_err']:.2f} | "
            f"{s['chapbilm_gap_pct']:.2f} | {s['chapbilm_evals']:.3g} | "
            f"{s['chails_evals']:.3g} |"
        )
    sides = sorted(imp["side"].unique())
    lines += ["", "CHAPBILM's mean gap % to the certified optima (`results/exact/paper.csv`), per "
              "reading and scenario (mean over the scenario's 5 instances x "
              f"{n_runs} runs) and over the whole set:", "",
              "| reading | " + " | ".join(str(s) for s in sides) + " | all 30 |",
              "|---|" + "---|" * (len(sides) + 1)]  # fmt: skip
    for _, s in scores.iterrows():
        cells = [f"{s[f'gap_{side}']:.2f}" for side in sides]
        lines.append(f"| {s['reading']} | " + " | ".join(cells)
                     + f" | {s['chapbilm_gap_pct']:.2f} |")  # fmt: skip
    lines += ["", "Cells whose sign differs from the paper's, per reading:", ""]
    for _, s in scores.iterrows():
        lines.append(f"- {s['reading']}: {s['reversed'] or 'none'}")
    for rd in scores["reading"]:
        lines += ["", f"## {rd}: {_describe(rd)}", "",
                  "Improvement % of CHAPBILM over each rival, ours / paper's:", "",
                  "| rival | " + " | ".join(str(s) for s in sides) + " |",
                  "|---|" + "---|" * len(sides)]  # fmt: skip
        g = imp[imp["reading"] == rd]
        for rival in ALGORITHMS[1:]:
            cells = []
            for side in sides:
                c = g[(g["rival"] == rival) & (g["side"] == side)].iloc[0]
                cells.append(f"{c['ours']:+.1f} / {c['paper']:+.1f}")
            lines.append(f"| {rival} | " + " | ".join(cells) + " |")
        lines += ["", "SD, ours / paper's:", "",
                  "| algorithm | " + " | ".join(str(s) for s in sides) + " |",
                  "|---|" + "---|" * len(sides)]  # fmt: skip
        g = sds[sds["reading"] == rd]
        for alg in ALGORITHMS:
            cells = []
            for side in sides:
                c = g[(g["algorithm"] == alg) & (g["side"] == side)].iloc[0]
                cells.append(f"{c['ours_sd']:.2f} / {c['paper_sd']:.2f}")
            lines.append(f"| {alg} | " + " | ".join(cells) + " |")
    (OUT / "readings.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:25]))


# --- speed ------------------------------------------------------------------------------------

_SPEED_SNIPPET = """
import json, sys, time
try:  # this tree (grassland.app), or the flat layout of commit b0bd558
    from grassland.app import algorithms
except ImportError:
    from grassland import algorithms
from grassland import read_instance
inst = read_instance(sys.argv[1])
params = json.loads(sys.argv[2])
algorithms.run("chapbilm", inst, seed=99, params={**params, "generations": 1})  # compile
out = []
for seed in range(int(sys.argv[3])):
    t, c = time.perf_counter(), time.process_time()
    r = algorithms.run("chapbilm", inst, seed=seed, params=params)
    out.append([time.perf_counter() - t, time.process_time() - c, int(r.sigma.sum())])
print(json.dumps(out))
"""


def _shim(old_tree: Path) -> Path:
    """A folder whose ``grassland`` package is the old tree's (symlinks; the old layout)."""
    shim = Path("/tmp") / f"readings-old-{os.getuid()}"
    pkg = shim / "grassland"
    if not pkg.exists():
        pkg.mkdir(parents=True)
        for f in (old_tree / "grassland").iterdir():
            if f.name != "__pycache__":
                (pkg / f.name).symlink_to(f)
        for sub in ("heuristics", "baselines", "formulations"):
            if (old_tree / sub).exists() and not (pkg / sub).exists():
                (pkg / sub).symlink_to(old_tree / sub)
    return shim


def _time(pythonpath: str | None, instance: Path, params: dict[str, Any], n: int) -> list[Any]:
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    out = subprocess.run(
        [sys.executable, "-c", _SPEED_SNIPPET, str(instance), json.dumps(params), str(n)],
        capture_output=True, text=True, env=env, check=True, cwd="/tmp",
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def cmd_speed(args: argparse.Namespace) -> None:
    import statistics

    from grassland.heuristics.params import HeuristicParams

    shim = _shim(Path(args.old_tree))
    default = {f: getattr(HeuristicParams(), f) for f in TODAY}
    rows = []
    for inst in ("paper-s1000-n15-i1", "paper-s500-n15-i1"):
        path = ROOT / "instances" / f"{inst}.json"
        wall: dict[str, list[float]] = {"old": [], "today": [], "default": []}
        cpu: dict[str, list[float]] = {"old": [], "today": [], "default": []}
        for _ in range(args.rounds):  # alternate, so that load changes hit all three alike
            for key, tree, params in (("old", str(shim), {}), ("today", None, TODAY),
                                      ("default", None, {})):  # fmt: skip
                for w, c, _ in _time(tree, path, params, args.repeats):
                    wall[key].append(w)
                    cpu[key].append(c)
        med = {k: statistics.median(v) for k, v in wall.items()}
        med_cpu = {k: statistics.median(v) for k, v in cpu.items()}
        rows.append((inst, med, med_cpu, len(wall["old"])))
    load = os.getloadavg()
    lines = [
        "# CHAPBILM at the paper's parameters: this code against commit b0bd558",
        "",
        f"`python -m benchmarks.readings speed --rounds {args.rounds} --repeats {args.repeats}`: "
        "one CHAPBILM run (91 x 36 tours, PBIL 10 x 80, single thread), runs alternating "
        "between the old code (commit b0bd558, from a second worktree) and "
        "this code in subprocesses of the same benchmark run (each timed after a warm-up run "
        f"compiles the kernels). Load average at the end: {load[0]:.1f} / {load[1]:.1f} / "
        f"{load[2]:.1f} on {os.cpu_count()} cores.",
        "",
        "- `old`: commit b0bd558's code;",
        "- `today's reading`: this code with commit b0bd558's readings (same plans);",
        f"- `default`: this code with its default readings ({default}).",
        "",
        "Medians of CPU seconds (`time.process_time`, the primary measure on a shared machine) "
        "and of wall seconds:",
        "",
        "| instance | runs each | old CPU s | today's reading CPU s | default CPU s | "
        "old / today's (CPU) | old / default (CPU) | old / today's (wall) | old / default (wall) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for inst, med, mc, n in rows:
        lines.append(
            f"| {inst} | {n} | {mc['old']:.3f} | {mc['today']:.3f} | {mc['default']:.3f} | "
            f"{mc['old'] / mc['today']:.2f} | {mc['old'] / mc['default']:.2f} | "
            f"{med['old'] / med['today']:.2f} | {med['old'] / med['default']:.2f} |"
        )
    (OUT / "readings_speed.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


# --- unseen instances --------------------------------------------------------------------------

#: Generator seeds of the unseen set: the shipped sets use seeds 1-5 (grassland.core.generator).
UNSEEN_SEEDS = (101, 102, 103, 104, 105)
UNSEEN_NAME = "unseen"
UNSEEN_MD = OUT / "readings_unseen.md"
UNSEEN_CSV = OUT / "readings_unseen.csv"
CLAIM_KEYS = ("noncooperative", "mrels", "chails", "paths", "improvement")


def _work_dir(arg: str | None) -> Path:
    return Path(arg) if arg else Path("/tmp") / f"grassland-unseen-{os.getuid()}"


def unseen_instances(work: Path, seeds: Iterable[int]) -> list[Path]:
    """Write the unseen set (N = 15, the six scenarios, ``seeds``) under ``work/instances``."""
    from grassland.core.generator import SCENARIOS, SETS, generate
    from grassland.core.instance import dumps_instance
    from grassland.core.io import atomic_write_text

    shipped = {s for _, seeds_of in SETS.values() for s in seeds_of}
    seeds = list(seeds)
    if shipped & set(seeds):
        raise SystemExit(f"seeds {sorted(shipped & set(seeds))} are shipped; pick others")
    folder = work / "instances"
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for side in SCENARIOS:
        for seed in seeds:
            inst = generate(side, 15, seed, UNSEEN_NAME)
            path = folder / f"{inst.name}.json"
            atomic_write_text(path, dumps_instance(inst))
            paths.append(path)
    return paths


def unseen_optima(paths: list[Path], work: Path, time_limit: float) -> Path:
    """Certify the optimum of every unseen instance (``exact``, labelling); the reference CSV."""
    from grassland.app.exact_set import solve_record
    from grassland.app.records import to_csv
    from grassland.core.io import atomic_write_text

    out = work / "results" / "exact" / f"{UNSEEN_NAME}-n15.csv"
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    records = []
    for path in paths:
        start = time.perf_counter()
        rec = solve_record(path, time_limit, 1, "labelling")
        if rec.exact_status != "optimal" or not rec.feasible:
            raise SystemExit(f"{path.stem}: not proven optimal ({rec.exact_status})")
        print(f"{path.stem}: optimum {rec.restored} in {time.perf_counter() - start:.1f} s",
              file=sys.stderr)  # fmt: skip
        records.append(rec)
    atomic_write_text(out, to_csv(records))
    return out


def claim_verdicts(claims_md: str) -> dict[tuple[str, str], str]:
    """The verdicts of a ``claims.md``: ``(claim, "")`` for each claim, ``(claim, row)`` for each
    comparison of claims 1, 2 and 5 (the rows of their tables)."""
    import re

    out: dict[tuple[str, str], str] = {}
    section = ""
    keys = dict(zip(("1", "2", "3", "4", "5"), CLAIM_KEYS, strict=True))
    for line in claims_md.splitlines():
        m = re.match(r"## (\d)\. ", line)
        if m:
            section = keys[m.group(1)]
            continue
        if line.startswith("## "):
            section = ""
            continue
        m = re.match(r"Verdict: \*\*([a-z ]+)\*\*", line)
        if m and section:
            out[(section, "")] = m.group(1)
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if section in ("noncooperative", "mrels", "improvement") and len(cells) > 2:
            m = re.fullmatch(r"\*\*([a-z ]+)\*\*", cells[-1])
            if m:
                out[(section, cells[0])] = m.group(1)
    return out


def _improvement(tables: Path) -> Any:
    import pandas as pd

    t = pd.read_csv(tables / "improvement.csv")
    return t[t["Source"] == "ours"].drop(columns="Source").set_index("Scenario")


def _gaps(tables: Path) -> Any:
    import pandas as pd

    g = pd.read_csv(tables / "gaps.csv")
    g = g[g["Instance"] != "mean"]  # per instance only (not the means per scenario and of all)
    return g.groupby("Algorithm", sort=False)["mean gap"].mean()


def _factor_cells(imp: Any) -> dict[str, int]:
    """Count claim 5's cells by where ours lies against the paper's (factor 2, same sign)."""
    from grassland.app import paper_numbers
    from grassland.app.report.claims import FACTOR
    from grassland.app.report.names import label

    n = {"in": 0, "low": 0, "high": 0}
    for rival, by_side in paper_numbers.IMPROVEMENT.items():
        for side, pv in by_side.items():
            scen, col = f"{side}x{side}", label(rival)
            if scen not in imp.index or col not in imp.columns:
                continue
            ratio = float(imp.loc[scen, col]) / pv
            key = "in" if 1 / FACTOR <= ratio <= FACTOR else "low" if ratio < 1 / FACTOR else "high"
            n[key] += 1  # "low" includes the opposite sign
    return n


def _wilcoxon_cell(tables: Path, comparison: str, scope: str) -> str:
    import pandas as pd

    w = pd.read_csv(tables / "wilcoxon.csv")
    r = w[(w["Comparison"] == comparison) & (w["Scope"] == scope)]
    if not len(r):
        return "–"
    r = r.iloc[0]
    return f"{r['mean diff']:+.2f} (p Holm {r['p Holm']:.2g}, {r['result']})"


def cmd_unseen(args: argparse.Namespace) -> None:
    """Instances the suite never saw: optima, a campaign at the defaults, its verdicts."""
    import pandas as pd

    from grassland.app.report.claims import CLAIM_NAMES

    work = _work_dir(args.work)
    seeds = [int(s) for s in args.seeds.split(",")]
    paths = unseen_instances(work, seeds)
    out_dir = work / "results"
    # wall times of the steps, kept with the work folder: a step found done is not timed again
    timings_file = work / "timings.json"
    timings = json.loads(timings_file.read_text()) if timings_file.exists() else {}
    fresh = not (out_dir / "exact" / f"{UNSEEN_NAME}-n15.csv").exists()
    t0 = time.perf_counter()
    optima = unseen_optima(paths, work, args.exact_time_limit)
    (OUT / "readings_unseen_optima.csv").write_text(optima.read_text())  # the record, committed
    if fresh:
        timings["exact_s"] = time.perf_counter() - t0
    fresh = not (out_dir / "campaign" / "runs.sqlite").exists()
    cmd = [str(Path(sys.executable).parent / "grassland"), "compare",
           "--instances", str(work / "instances"), "--name", UNSEEN_NAME,
           "--runs", str(args.runs), "--jobs", str(args.jobs), "--out-dir", str(out_dir),
           "--exact-dir", str(out_dir / "exact"), "--no-progress"]  # fmt: skip
    print(" ".join(cmd), file=sys.stderr)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT)
    if fresh:
        timings["campaign_s"] = time.perf_counter() - t0
        timings["load"] = list(os.getloadavg())
    timings_file.write_text(json.dumps(timings))
    exact_s, campaign_s = timings.get("exact_s", float("nan")), timings["campaign_s"]
    load = timings["load"]
    mine = out_dir / UNSEEN_NAME
    committed = ROOT / "results" / "paper"
    ours = claim_verdicts((mine / "claims.md").read_text())
    theirs = claim_verdicts((committed / "claims.md").read_text())
    rows = []
    for key in sorted(set(ours) | set(theirs), key=lambda k: (CLAIM_KEYS.index(k[0]), k[1])):
        a, b = theirs.get(key, "–"), ours.get(key, "–")
        rows.append({"claim": CLAIM_NAMES[key[0]], "comparison": key[1] or "(the claim)",
                     "paper_set": a, "unseen_set": b, "same": a == b})  # fmt: skip
    frame = pd.DataFrame(rows)
    frame.to_csv(UNSEEN_CSV, index=False)
    imp_a, imp_b = _improvement(committed / "tables"), _improvement(mine / "tables")
    gap_a, gap_b = _gaps(committed / "tables"), _gaps(mine / "tables")
    n_same = int(frame["same"].sum())
    lines = [
        "# The paper's claims on instances the suite has never seen",
        "",
        f"`python -m benchmarks.readings unseen --runs {args.runs}`: {len(paths)} fresh "
        f"instances from the paper's generator (N = 15, the six scenarios, generator seeds "
        f"{', '.join(map(str, seeds))}; the shipped sets use seeds 1-5), their optima certified "
        f"by `exact` (labelling, one thread: {exact_s:.0f} s wall for all, every one "
        "`optimal`), "
        f"then `grassland compare` at the defaults ({args.runs} runs per instance and "
        f"algorithm, campaign seed 2024, {args.jobs} process(es), {campaign_s:.0f} s wall; "
        f"load average at the end {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} on "
        f"{os.cpu_count()} cores). Store and tables under {work} (not committed). Its "
        "claims.md verdicts against the committed `paper` campaign's (results/paper/claims.md, "
        "30 instances x 30 runs):",
        "",
        f"{n_same} of {len(frame)} verdicts are the same.",
        "",
        "| claim | comparison | `paper` set (committed) | unseen set | same |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['claim']} | {r['comparison']} | {r['paper_set']} | "
                     f"{r['unseen_set']} | {'yes' if r['same'] else '**no**'} |")  # fmt: skip
    lines += ["", "Improvement % of CHAPBILM over each rival (tables/improvement), `paper` set / "
              "unseen set:", ""]  # fmt: skip
    cols = [c for c in imp_a.columns if c in imp_b.columns]
    lines += ["| scenario | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for scen in imp_a.index:
        if scen in imp_b.index:
            cells = [f"{imp_a.loc[scen, c]:+.1f} / {imp_b.loc[scen, c]:+.1f}" for c in cols]
            lines.append(f"| {scen} | " + " | ".join(cells) + " |")
    lines += ["", "Claim 5's cells (rival x scenario with a paper number) where our improvement "
              "is within a factor 2 of the paper's, below half of it (or of the opposite sign), "
              "or above double:", "",
              "| set | within | below half | above double |", "|---|---|---|---|"]  # fmt: skip
    for title, imp in (("`paper` set", imp_a), ("unseen set", imp_b)):
        n = _factor_cells(imp)
        lines.append(f"| {title} | {n['in']} | {n['low']} | {n['high']} |")
    lines += ["", "Paired Wilcoxon tests (tables/wilcoxon: mean paired difference in restored "
              "units, p after Holm), `paper` set / unseen set:", "",
              "| comparison | scope | `paper` set | unseen set |", "|---|---|---|---|"]  # fmt: skip
    tests = [(f"CHAPBILM vs {c}", "all") for c in cols]
    tests += [("CHAPBILM vs CHAILS", "without 500x500 and 900x900"),
              *(("CHAPBILM vs CHAILS", scen) for scen in imp_a.index)]  # fmt: skip
    for comparison, scope in tests:
        a, b = (_wilcoxon_cell(d / "tables", comparison, scope)
                for d in (committed, mine))  # fmt: skip
        lines.append(f"| {comparison} | {scope} | {a} | {b} |")
    lines += ["", "Mean gap % to the certified optimum (tables/gaps, mean over the instances), "
              "`paper` set / unseen set:", "", "| algorithm | `paper` set | unseen set |",
              "|---|---|---|"]  # fmt: skip
    for alg in gap_a.index:
        if alg in gap_b.index:
            lines.append(f"| {alg} | {gap_a[alg]:.2f} | {gap_b[alg]:.2f} |")
    # the generator draws a layout from its seed alone and scales it by the side: each set is
    # 5 layouts x 6 scenarios, so the sizes hang on 5 layouts
    lines += ["", "Mean gap % per layout (generator seed; the side only scales a seed's layout, "
              "so each set holds 5 layouts, each in the six scenarios), mean over its 6 "
              "instances:", ""]  # fmt: skip
    for title, folder in (("`paper` set", committed), ("unseen set", mine)):
        g = pd.read_csv(folder / "tables" / "gaps.csv")
        g = g[g["Instance"] != "mean"].copy()
        g["layout"] = g["Instance"].str.rsplit("-i", n=1).str[1].astype(int)
        piv = g.pivot_table(index="Algorithm", columns="layout", values="mean gap", sort=False)
        lay = list(piv.columns)
        lines += [f"{title}:", "", "| algorithm | " + " | ".join(f"seed {x}" for x in lay) + " |",
                  "|---|" + "---|" * len(lay)]  # fmt: skip
        for alg in piv.index:
            lines.append(f"| {alg} | " + " | ".join(f"{piv.loc[alg, x]:.2f}" for x in lay) + " |")
        lines.append("")
    UNSEEN_MD.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


# --- uniform samples --------------------------------------------------------------------------


def cmd_uniform(args: argparse.Namespace) -> None:
    """How often a uniform PBIL sample (the model at its start) is feasible, per scenario, on the
    instance's certified optimal tour: why ``reject`` ends as ``drop`` on the ``paper`` set."""
    import numpy as np
    import pandas as pd

    from grassland.core.evaluator import evaluate
    from grassland.core.instance import read_instance

    ref = pd.read_csv(ROOT / "results" / "exact" / "paper.csv").set_index("instance")
    rng = np.random.default_rng(args.seed)
    lines = [
        "# Uniform PBIL samples on the `paper` set: how many are feasible",
        "",
        f"`python -m benchmarks.readings uniform --samples {args.samples} --seed {args.seed}`: "
        f"per instance, {args.samples} allocations drawn as PBIL draws them from its initial "
        "(uniform) model, sigma_i ~ U{1..c_i}, scored by the core evaluator on the instance's "
        "certified optimal tour (`results/exact/paper.csv`). With none feasible, the model of "
        "`infeasible=reject` or `drop` never learns (it learns only from feasible elites), so "
        "every redraw is another uniform draw: `reject` ends as `drop`, whatever `redraws`.",
        "",
        "| scenario | c_i | samples | feasible |",
        "|---|---|---|---|",
    ]
    for side in (500, 600, 700, 800, 900, 1000):
        hits = total = 0
        for name in [n for n in _instances() if n.startswith(f"paper-s{side}-")]:
            inst = read_instance(ROOT / "instances" / f"{name}.json")
            tour = [a - 1 for a in json.loads(ref.loc[name, "tour"])]  # ids -> indices
            cap = inst.areas[0].capacity
            for _ in range(args.samples):
                hits += evaluate(inst, tour, rng.integers(1, cap + 1, len(tour))).feasible
                total += 1
        lines.append(f"| {side} | {cap} | {total} | {hits} |")
    (OUT / "readings_uniform.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


# --- campaign estimate -------------------------------------------------------------------------

CAMPAIGN_ALGORITHMS = ("chapbilm", "chapbil", "chails", "ha-pbilm", "ha-pbil", "ha-ils",
                       "ortools-pbilm", "ortools-pbil", "ortools-ils", "ortools-dp", "greedy",
                       "coop-dp")  # fmt: skip


def cmd_estimate(args: argparse.Namespace) -> None:
    """CPU seconds per run of the 12 campaign algorithms at their defaults, and the campaign."""
    import statistics

    from grassland.baselines.ortools_tour import clear_cache

    from grassland.app import algorithms
    from grassland.core.instance import read_instance

    names = [n for n in _instances() if n.endswith(("-i1", "-i4"))]
    cpu: dict[str, list[float]] = {a: [] for a in CAMPAIGN_ALGORITHMS}
    tour_cpu: list[float] = []
    inst0 = read_instance(ROOT / "instances" / f"{names[0]}.json")
    for alg in CAMPAIGN_ALGORITHMS:  # compile the kernels outside the clock
        algorithms.run(alg, inst0, seed=0, params={} if alg in ("greedy", "coop-dp", "ortools-dp")
                       else {"generations": 1})  # fmt: skip
    for name in names:
        inst = read_instance(ROOT / "instances" / f"{name}.json")
        clear_cache()
        from grassland.baselines.ortools_tour import ortools_tour

        t = time.process_time()
        ortools_tour(inst)  # the one search per instance and process; the runs below reuse it
        tour_cpu.append(time.process_time() - t)
        for seed in range(args.seeds):
            for alg in CAMPAIGN_ALGORITHMS:
                t = time.process_time()
                algorithms.run(alg, inst, seed=seed)
                cpu[alg].append(time.process_time() - t)
    per_run = {a: statistics.mean(v) for a, v in cpu.items()}
    runs, insts, cores = 30, 30, 2
    total = sum(per_run.values()) * runs * insts + statistics.mean(tour_cpu) * insts * cores
    load = os.getloadavg()
    lines = [
        "# The paper campaign's cost, estimated from CPU time per run",
        "",
        f"`python -m benchmarks.readings estimate --seeds {args.seeds}`: each of the 12 campaign "
        f"algorithms at its defaults on {len(names)} paper instances (i1 and i4 of each scenario) "
        f"x {args.seeds} seeds, CPU seconds per run (`time.process_time`, one process; the "
        "OR-Tools tour searched once per instance and reused, as a campaign worker does). "
        f"Load average at the end: {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} on "
        f"{os.cpu_count()} cores (CPU time is less sensitive to the load than wall time, not "
        "immune: shared caches and frequency).",
        "",
        "| algorithm | CPU s per run (mean) | max |",
        "|---|---|---|",
    ]
    for a in CAMPAIGN_ALGORITHMS:
        lines.append(f"| {a} | {per_run[a]:.3f} | {max(cpu[a]):.3f} |")
    lines += [
        f"| OR-Tools tour search, once per instance and worker | "
        f"{statistics.mean(tour_cpu):.3f} | {max(tour_cpu):.3f} |",
        "",
        f"Sum over the 12 algorithms: {sum(per_run.values()):.2f} CPU s per (instance, seed). "
        f"The paper campaign, {insts} instances x 12 algorithms x {runs} runs, plus the tour "
        f"search per instance on each of {cores} workers: {total:.0f} CPU s, i.e. "
        f"{total / cores / 60:.1f} min on {cores} cores if both are free (the campaign's workers "
        "add pickling and store writes, a few ms per run).",
    ]
    out = getattr(args, "out_dir", None) or OUT
    (out / "readings_campaign.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def run(out_dir: Path, quick: bool = False) -> None:
    """``make bench`` part ``readings``: the paper campaign's cost from CPU time per run.

    The readings' own measurements (``runs``, ``table``, ``unseen``, ``speed``) take hours or an
    old commit's tree and stay commands of their own.
    """
    cmd_estimate(argparse.Namespace(seeds=1 if quick else 2, out_dir=out_dir))


def main(argv: Iterable[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("runs")
    r.add_argument("--runs", type=int, default=3)
    r.add_argument("--jobs", type=int, default=1)
    r.add_argument("--readings", default=None)
    sub.add_parser("table")
    s = sub.add_parser("speed")
    s.add_argument("--old-tree", required=True,
                   help="a checkout of commit b0bd558 (git worktree add ../old b0bd558)")
    s.add_argument("--rounds", type=int, default=3)
    s.add_argument("--repeats", type=int, default=3)
    e = sub.add_parser("estimate")
    e.add_argument("--seeds", type=int, default=2)
    f = sub.add_parser("uniform")
    f.add_argument("--samples", type=int, default=4000, help="per instance")
    f.add_argument("--seed", type=int, default=0)
    u = sub.add_parser("unseen")
    u.add_argument("--runs", type=int, default=5)
    u.add_argument("--jobs", type=int, default=1)
    u.add_argument("--seeds", default=",".join(map(str, UNSEEN_SEEDS)),
                   help="generator seeds (the shipped sets use 1-5)")
    u.add_argument("--work", default=None,
                   help="folder for the instances, optima, store and tables "
                   "(default: /tmp/grassland-unseen-UID)")
    u.add_argument("--exact-time-limit", type=float, default=600.0)
    args = p.parse_args(list(argv) if argv is not None else None)
    {"runs": cmd_runs, "table": cmd_table, "speed": cmd_speed, "estimate": cmd_estimate,
     "unseen": cmd_unseen, "uniform": cmd_uniform}[args.cmd](args)  # fmt: skip


if __name__ == "__main__":
    main()
