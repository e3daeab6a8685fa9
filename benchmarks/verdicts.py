"""Verdicts a referee accepts (issue 24): readings factorial, held-out set, matched budgets.

Usage (from the repository root, with the project's virtual environment)::

    python -m benchmarks.readings runs --runs 2 --readings <the FACTORIAL names>   # the runs
    python -m benchmarks.verdicts factorial    # per-reading means and admissibility tables
    python -m benchmarks.verdicts heldout      # the held-out campaign, once (protocol file)
    python -m benchmarks.verdicts budgets      # claim 1 at matched budgets, held-out set
    python -m benchmarks.verdicts page         # claims.md, campaign READMEs, README block

``factorial`` reads ``results/bench/readings_runs.csv`` (every reading of
``benchmarks.readings.READINGS``, the factorial of issue 24 included) and writes
``results/bench/readings_factorial.csv`` (one row per distinct reading: its fields, whether it
is admissible, how many of claim 3's four claimed cells are positive) and
``readings_factorial_means.csv`` (each algorithm's mean restored per instance and reading), from
which ``claims.md`` judges every claim under every reading.

``heldout`` and ``budgets`` run ``grassland compare`` as ``benchmarks/heldout_protocol.json``
fixes it (instances, runs, budgets); ``budgets`` writes ``results/bench/readings_budgets.csv``
and ``readings_budgets_means.csv``. ``page`` rebuilds ``results/paper/claims.md`` (and the
held-out one) from the committed tables with :class:`grassland.app.report.claims.Claims`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import subprocess
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "results" / "bench"
PROTOCOL = ROOT / "benchmarks" / "heldout_protocol.json"
FACTORIAL_CSV = BENCH / "readings_factorial.csv"
FACTORIAL_MEANS = BENCH / "readings_factorial_means.csv"
BUDGETS_CSV = BENCH / "readings_budgets.csv"
BUDGETS_MEANS = BENCH / "readings_budgets_means.csv"
CLAIMED_CHAILS = (600, 700, 800, 1000)


def protocol() -> dict[str, Any]:
    return json.loads(PROTOCOL.read_text())  # type: ignore[no-any-return]


def protocol_sha256() -> str:
    return hashlib.sha256(PROTOCOL.read_bytes()).hexdigest()


def _grassland() -> str:
    return str(Path(sys.executable).with_name("grassland"))


# --- the factorial ----------------------------------------------------------------------------


def _what(rd: str) -> str:
    from benchmarks.readings import READINGS, TODAY

    r = READINGS[rd]
    keys = ("selection", "mrels_on", "pbil_model", "infeasible", "ils_budget", "ha_loop",
            "redraws")  # fmt: skip
    base = {**TODAY, "mrels_on": "tour"}
    return ", ".join(f"{k}={r[k]}" for k in keys if k in r and r[k] != base.get(k)) or "R0"


def complete_runs(runs: Any) -> Any:
    """Every reading's runs: its own, and for an algorithm that does not depend on the fields the
    reading changes, the runs of the first reading it shares them with (``benchmarks.readings``
    stores a run once). Per reading and algorithm, the runs ``0 .. r-1`` present on every
    instance; a reading is kept when every algorithm has at least one."""
    import pandas as pd

    from benchmarks import readings as rdg

    n_inst = runs["instance"].nunique()
    canonical: dict[tuple[Any, ...], str] = {}
    for rd in rdg.READINGS:
        for alg in rdg.ALGORITHMS:
            canonical.setdefault((alg, rdg.effective(alg, rdg.READINGS[rd])), rd)
    own = runs[runs["source"] == "run"]
    by = {key: g for key, g in own.groupby(["reading", "algorithm"])}
    keep = []
    for rd in rdg.READINGS:
        parts = []
        for alg in rdg.ALGORITHMS:
            src = canonical[(alg, rdg.effective(alg, rdg.READINGS[rd]))]
            g = by.get((src, alg))
            if g is None:
                break
            per = g.groupby("run")["instance"].nunique()
            r = 0
            while per.get(r, 0) == n_inst:
                r += 1
            if r == 0:
                break
            parts.append(g[g["run"] < r].assign(reading=rd))
        else:
            keep += parts
    out = pd.concat(keep, ignore_index=True)
    return out.drop_duplicates(["reading", "instance", "algorithm", "run"])


def _degenerate(g: Any, paper_sd: dict[str, dict[int, float]]) -> str:
    """The algorithms whose runs never vary (SD 0 on every instance of every scenario where the
    paper's SD is positive), judged where they have at least two runs per instance (the
    criterion of docs/heuristics.md)."""
    out = []
    for alg, ga in g.groupby("algorithm"):
        if ga["run"].nunique() < 2:
            continue
        sd = ga.groupby(["side", "instance"])["restored"].std(ddof=1)
        pos = [s for s in sd.index if paper_sd.get(str(alg), {}).get(int(s[0]), 0) > 0]
        if pos and float(sd.loc[pos].max()) == 0:
            out.append(str(alg))
    return ", ".join(sorted(out))


def cmd_factorial(args: argparse.Namespace) -> None:
    import pandas as pd

    from benchmarks import readings as rdg
    from grassland.app.paper_numbers import RESULTS
    from grassland.app.report.stats import layout_of

    runs = complete_runs(pd.read_csv(rdg.RUNS_CSV))
    paper_sd = {a: {s: v[2] for s, v in by.items()} for a, by in RESULTS.items()}
    seen: dict[tuple[Any, ...], str] = {}
    alias: dict[str, str] = {}
    for rd in rdg.READINGS:
        key = tuple(rdg.effective(a, rdg.READINGS[rd]) for a in rdg.ALGORITHMS)
        if key in seen:
            alias[rd] = seen[key]
        else:
            seen[key] = rd
    measured = set(runs["reading"])
    info, means = [], []
    for rd in rdg.READINGS:
        if rd in alias or rd not in measured:
            continue
        same = [a for a, b in alias.items() if b == rd]
        g = runs[runs["reading"] == rd]
        avg = g.groupby(["algorithm", "side"])["restored"].mean()
        positive = sum(avg[("chapbilm", s)] > avg[("chails", s)] for s in CLAIMED_CHAILS)
        degenerate = _degenerate(g, paper_sd)
        per_alg = g.groupby("algorithm")["run"].nunique()
        mean_of = g.groupby("algorithm")["restored"].mean()
        r = {**rdg.FIELD_DEFAULTS, **rdg.READINGS[rd]}
        code = (rdg.factorial_name(r) if r["infeasible"] in ("boundary", "penalty")
                and "redraws" not in rdg.READINGS[rd] else "")  # fmt: skip
        info.append({
            "reading": rd, "code": code,
            "what": _what(rd) + (f" (= {', '.join(same)})" if same else ""),
            "admissible": not degenerate, "degenerate": degenerate,
            "chails_positive": f"{positive}/{len(CLAIMED_CHAILS)}",
            "runs_per_instance": f"{int(per_alg.min())}-{int(per_alg.max())}"
            if per_alg.min() != per_alg.max() else str(int(per_alg.min())),
            "chapbilm_runs": int(per_alg.get("chapbilm", 0)),
            "chapbilm_mean": round(float(mean_of.get("chapbilm", float("nan"))), 3),
            "chapbil_mean": round(float(mean_of.get("chapbil", float("nan"))), 3),
        })  # fmt: skip
        m = g.groupby(["instance", "side", "algorithm"])["restored"].agg(["mean", "count"])
        for (inst, side, alg), row in m.iterrows():
            means.append({"reading": rd, "instance": inst, "side": int(side),
                          "layout": layout_of(str(inst)), "algorithm": alg,
                          "mean": round(float(row["mean"]), 6), "runs": int(row["count"])})
    BENCH.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(info).to_csv(FACTORIAL_CSV, index=False)
    pd.DataFrame(means).to_csv(FACTORIAL_MEANS, index=False)
    print(pd.DataFrame(info).to_string(index=False))


# --- the held-out campaign and the matched budgets ----------------------------------------------


def _work() -> Path:
    return Path("/tmp") / f"grassland-heldout-{os.getuid()}"


def _compare(argv: list[str], log: Path) -> float:
    start = time.perf_counter()
    cmd = [_grassland(), "compare", *argv]
    print(" ".join(cmd), file=sys.stderr, flush=True)
    with log.open("a") as f:
        subprocess.run(cmd, check=True, cwd=ROOT, stdout=f, stderr=subprocess.STDOUT)
    return time.perf_counter() - start


def cmd_heldout(args: argparse.Namespace) -> None:
    p = protocol()
    work = _work()
    work.mkdir(parents=True, exist_ok=True)
    print(f"protocol sha256 {protocol_sha256()}", file=sys.stderr)
    argv = ["--instances", p["instances"]["folder"], "--name", p["set"],
            "--runs", str(p["campaign"]["runs_per_instance"]), "--jobs", str(args.jobs),
            "--out-dir", "results", "--db", str(work / "runs.sqlite"), "--quiet"]  # fmt: skip
    secs = _compare(argv, work / "heldout.log")
    print(f"held-out campaign: {secs:.0f} s wall", file=sys.stderr)


def cmd_budgets(args: argparse.Namespace) -> None:
    import pandas as pd

    from grassland.app.report.claims import _read_csv, means_from_gaps

    p = protocol()
    mb = p["matched_budgets"]
    work = _work()
    infos, means = [], []
    for level in ("low", "high"):
        b = int(mb[level]["max_evaluations"])
        out = work / f"budget-{b}"
        (out / "exact").mkdir(parents=True, exist_ok=True)
        argv = ["--instances", p["instances"]["folder"], "--name", f"{p['set']}-B{b}",
                "--runs", str(mb[level]["runs_per_instance"]), "--jobs", str(args.jobs),
                "--algorithms", ",".join(mb["algorithms"]), "--max-evaluations", str(b),
                "--out-dir", str(out), "--db", str(out / "runs.sqlite"),
                "--exact-dir", str(out / "exact"), "--quiet"]  # fmt: skip
        secs = _compare(argv, work / "budgets.log")
        print(f"B = {b}: {secs:.0f} s wall", file=sys.stderr)
        tables = out / f"{p['set']}-B{b}" / "tables"
        m = means_from_gaps(_read_csv((tables / "gaps.csv").read_text()))
        ev = pd.read_csv(tables / "evaluations.csv").set_index("Algorithm")
        label = f"{b:,}"
        for alg, g in m.groupby("algorithm"):
            from grassland.app.report.names import label as lab

            infos.append({"budget": label, "algorithm": alg,
                          "evaluations_median": f"{float(ev.loc[lab(str(alg)), 'median']):,.0f}",
                          "mean_restored": f"{g['mean'].mean():.2f}",
                          "runs_per_instance": mb[level]["runs_per_instance"],
                          "wall_s": round(secs)})  # fmt: skip
        m.insert(0, "budget", label)
        means.append(m[["budget", "instance", "side", "layout", "algorithm", "mean"]])
    pd.DataFrame(infos).to_csv(BUDGETS_CSV, index=False)
    pd.concat(means).to_csv(BUDGETS_MEANS, index=False)
    print(pd.DataFrame(infos).to_string(index=False))


# --- the pages ----------------------------------------------------------------------------------


def _replace_claims_section(readme: Path, summary: str) -> None:
    from grassland.app.report.readme import CLAIMS_TITLE

    text = readme.read_text(encoding="utf-8")
    pat = re.compile(rf"(### {re.escape(CLAIMS_TITLE)}\n\n)(.*?)(\n\n- How each verdict)", re.S)
    if not pat.search(text):
        raise SystemExit(f"{readme}: no claims section")
    readme.write_text(pat.sub(lambda m: m.group(1) + summary + m.group(3), text, count=1),
                      encoding="utf-8")


def cmd_page(args: argparse.Namespace) -> None:
    from grassland.app.report.claims import Claims
    from grassland.app.report.readme import embed_in_readme, write_results_readme
    from grassland.core.io import atomic_write_text

    results = ROOT / "results"
    folders = sorted(p.parent for p in results.glob("*/claims.md"))
    for folder in sorted(folders, key=lambda f: f.name == "paper"):  # `paper` reads the others
        if not (folder / "tables" / "gaps.csv").is_file():
            continue
        claims = Claims.from_tables(folder, results)
        atomic_write_text(folder / "claims.md", claims.markdown())
        _replace_claims_section(folder / "README.md", claims.summary())
        print(f"{folder}/claims.md: {claims.verdicts}")
    write_results_readme(results)
    embed_in_readme(ROOT / "README.md", results)


def run(out_dir: Path, quick: bool = False) -> None:
    """``make bench`` part ``verdicts``: the factorial tables from the committed runs (seconds).

    The runs themselves (``benchmarks.readings runs``), the held-out campaign and the matched
    budgets take minutes to an hour and stay commands of their own.
    """
    cmd_factorial(argparse.Namespace())


def main(argv: Iterable[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("factorial")
    for name in ("heldout", "budgets"):
        s = sub.add_parser(name)
        s.add_argument("--jobs", type=int, default=2)
    sub.add_parser("page")
    args = p.parse_args(list(argv) if argv is not None else None)
    {"factorial": cmd_factorial, "heldout": cmd_heldout, "budgets": cmd_budgets,
     "page": cmd_page}[args.cmd](args)  # fmt: skip


if __name__ == "__main__":
    main()
