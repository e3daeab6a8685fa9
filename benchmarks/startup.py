"""``make bench`` part ``startup``: CPU time of the CLI's light paths against ``python -c pass``.

``--version``, every ``--help`` and ``verify`` must import no solver, no numba kernel and no
pandas (``tests/app/test_cli_startup.py`` checks that by ``sys.modules``); this part measures
what it buys: the CPU seconds (user + sys, the kernel's own accounting of the finished child) of
each path, median of ``RUNS`` runs after one warm-up, and the excess over a bare interpreter.
The target is an excess under 0.5 s. Written to ``startup.csv`` and ``startup.md``.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
RUNS = 7
TARGET_EXCESS_S = 0.5


def _cpu_seconds(argv: list[str]) -> float:
    """User + sys CPU of one finished child (``os.wait4``), output thrown away."""
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return usage.ru_utime + usage.ru_stime


def _median_cpu(argv: list[str], runs: int) -> float:
    _cpu_seconds(argv)  # warm-up: the page cache and the .pyc files
    return statistics.median(_cpu_seconds(argv) for _ in range(runs))


def paths(tmp: Path) -> dict[str, list[str]]:
    """The measured command lines (``grassland`` run as ``python -m grassland.app.cli``)."""
    inst = ROOT / "instances" / "small-s500-n5-i1.json"
    data = json.loads(inst.read_text(encoding="utf-8"))
    sol = tmp / "plan.json"
    sol.write_text(json.dumps({"format": "grassland-solution/1", "instance": data["name"],
                               "tour": [a["id"] for a in data["areas"]],
                               "sigma": [1] * len(data["areas"])}), encoding="utf-8")  # fmt: skip
    cli = [sys.executable, "-m", "grassland.app.cli"]
    out = {"python -c pass": [sys.executable, "-c", "pass"],
           "--version": [*cli, "--version"], "--help": [*cli, "--help"]}  # fmt: skip
    for cmd in ("solve", "compare", "score", "export", "references", "field"):
        out[f"{cmd} --help"] = [*cli, cmd, "--help"]
    out["verify"] = [*cli, "verify", str(inst), str(sol)]
    return out


def run(out_dir: Path, quick: bool = False) -> pd.DataFrame:
    runs = 3 if quick else RUNS
    with tempfile.TemporaryDirectory() as tmp:
        measured = {name: _median_cpu(argv, runs) for name, argv in paths(Path(tmp)).items()}
    bare = measured["python -c pass"]
    df = pd.DataFrame([{"path": name, "cpu_s": round(cpu, 3), "excess_s": round(cpu - bare, 3),
                        "under_target": cpu - bare < TARGET_EXCESS_S}
                       for name, cpu in measured.items()])  # fmt: skip
    df.to_csv(out_dir / "startup.csv", index=False)
    lines = [
        "# CLI start-up: CPU seconds per path",
        "",
        f"Median of {runs} runs after one warm-up (user + sys of the finished child); "
        f"excess = over `python -c pass`; target: excess under {TARGET_EXCESS_S} s. "
        "Regenerate: `python -m benchmarks --only startup`.",
        "",
        "| path | CPU s | excess s | under target |",
        "|---|---:|---:|---|",
        *(f"| `{r.path}` | {r.cpu_s:.3f} | {r.excess_s:.3f} | {'yes' if r.under_target else 'NO'} |"
          for r in df.itertuples()),  # fmt: skip
        "",
    ]
    (out_dir / "startup.md").write_text("\n".join(lines), encoding="utf-8")
    return df
