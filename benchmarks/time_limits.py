"""Do time limits hold at any size? Every algorithm, N = 50, 200, 1000, capacities up to 1e6.

For each instance, algorithm and time limit ``T``, one guarded run (``grassland.app.runner.run``,
the code path of ``grassland solve``) is timed from the request to the result in the driver. The
target (issue 11): the run is back within ``max(10 %, 1 s)`` of ``T`` and returns the best plan
it has. The guard kills a run that has not returned at ``T + 3/4`` of the slack, so the wall time
always holds; the ``stop`` column says whether the algorithm stopped by itself (``self``), was
killed (``killed``: it did not watch the clock; the plan is then the best one the run had
published, if any), or ran out of memory (``memory_limit``: likewise with the best plan it had
published, if any).
``restored`` is re-scored by the core evaluator; ``greedy`` is what the `greedy` algorithm restores
on the same instance (a run that returns no plan where greedy finds one lost a plan).

A second table times Ctrl-C: ``grassland solve`` without a time limit in a subprocess on the
largest instance with c_i = 35, SIGINT two seconds into the run, and the seconds until the
process has exited (target: 2 s).

Instances: the generator's scenario S = 1000 (c_i = 35) and the same points with c_i = 10^6, the
battery set to twice the energy of the nearest-neighbour tour with sigma = 1 (the shipped
batteries are far too small for N >= 50: nothing would be feasible). Runs happen one at a time
(one guard process besides the driver) with a memory limit of 4 GB; the machine is shared, so the
load average is written beside the tables.

Writes ``time_limits.csv``, ``time_limits_ctrl_c.csv`` and ``time_limits.md`` into ``out_dir``.
Usage: ``python -m benchmarks --only time_limits`` (``--quick``: N = 50, one limit);
``python -m benchmarks.time_limits results/bench --algorithms coop-dp`` re-runs only those
algorithms and replaces their rows in the CSV files already there (the header then gives the load
of both measurements); ``--cases 1000:1000000`` (with or without ``--algorithms``) re-runs only
those (N, capacity) tables and keeps the Ctrl-C table as it was.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from grassland.app import algorithms, runner
from grassland.core.allocation import min_energy
from grassland.core.generator import generate
from grassland.core.instance import Area, Instance, write_instance
from grassland.core.solution import build_solution
from grassland.core.tours import nearest_neighbour_tour

SIZES = (50, 200, 1000)
CAPACITIES = (35, 1_000_000)
LIMITS = (1.0, 5.0)
MEMORY = 4 * 2**30


def bench_instance(n: int, capacity: int) -> Instance:
    """Scenario S = 1000 with ``capacity`` everywhere and a battery with room for extra seeds."""
    base = generate(1000, n, 1)
    areas = tuple(
        Area(a.id, a.x, a.y, a.degradation, capacity) for a in base.areas
    )  # fmt: skip
    inst = base.replace(areas=areas, name=f"bench-n{n}-c{capacity}")
    battery = 2.0 * min_energy(inst, nearest_neighbour_tour(inst))
    return inst.replace(battery_capacity=float(round(battery)))


def _one(name: str, inst: Instance, limit: float) -> dict[str, object]:
    start = time.perf_counter()
    try:
        result = runner.run(name, inst, seed=0, time_limit=limit, memory_limit=MEMORY)
        wall = time.perf_counter() - start
        data, _ = build_solution(inst, name, 0, result)
        stopped = "stopped" in result.stats  # the guard stopped it (time or memory)
        memory = result.stop == "memory_limit"
        stop = "memory_limit" if memory else "killed" if stopped else "self"
        restored = data["restored"] if data["feasible"] else None
        if memory:  # what did not fit, as for a memory stop without a plan
            note = str(result.stats["stopped"])[:80]
        else:
            note = "" if stopped else str(data.get("status", ""))
    except runner.RunFailed as exc:
        wall = time.perf_counter() - start
        stop, restored, note = exc.kind, None, exc.message[:80]
    return {
        "instance": inst.name, "n": inst.n, "capacity": int(inst.cap.max()), "algorithm": name,
        "time_limit_s": limit, "wall_s": round(wall, 3), "over_s": round(wall - limit, 3),
        "slack_s": runner.slack(limit), "within": wall <= limit + runner.slack(limit),
        "stop": stop, "restored": restored, "note": note,
    }  # fmt: skip


def _ctrl_c(name: str, path: Path, out: Path) -> dict[str, object]:
    """Seconds from SIGINT (2 s into the run) to the exit of ``grassland solve``."""
    exe = Path(sys.executable).parent / "grassland"
    proc = subprocess.Popen(
        [str(exe), "solve", str(path), "-a", name, "--out", str(out), "--memory-limit", "4G"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        # a benchmark started in the background inherits SIGINT ignored: give it back
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    # the run has started when the guard (a child of the command) exists and the warm-up is over
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None and not _has_guard(proc.pid):
        time.sleep(0.05)
    time.sleep(2.0)
    if proc.poll() is not None:
        return {"algorithm": name, "ctrl_c_s": None, "exit": proc.returncode,
                "note": "finished before the signal"}  # fmt: skip
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        return {"algorithm": name, "ctrl_c_s": None, "exit": None, "note": "still alive at 30 s"}
    took = time.perf_counter() - sent
    return {
        "algorithm": name, "ctrl_c_s": round(took, 3), "exit": proc.returncode,
        "note": "wrote a file" if out.exists() else "",
        "traceback": "Traceback" in err,
    }  # fmt: skip


def _has_guard(pid: int) -> bool:
    try:
        children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return False
    return bool(children)


def _load() -> str:
    try:
        return " ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


#: What time_limits.md measures, and where the command-level promise is measured instead.
RUN_CLOCK_NOTE = (
    "What this measures: the run's own clock, from the driver's request to the result, not the "
    "command. It leaves out the interpreter's start-up, the imports, parsing, re-scoring and "
    "writing the file. The promise a user relies on (issue 26: `grassland solve --time-limit T`"
    " back within T + max(10 %, 1 s) from launch to exit, the run's budget counted from the "
    "command's start and the writing kept back from it) is measured by `python -m "
    "benchmarks.time_limits --command` in time_limits_command.md (and "
    "time_limits_command_bytecode.md, with a bytecode cache). Since then the deadline and the "
    "hard stop count from the command's (or campaign task's) start (runner.run_window): a run "
    "now gets T minus the start-up and a writing reserve on its own clock."
)


def _markdown(df: pd.DataFrame, ctrl: pd.DataFrame, meta: dict[str, str]) -> str:
    lines = [
        "# Time limits at any size (issue 11)",
        "",
        "One guarded run per cell (`grassland.app.runner.run`, the path of `grassland solve`), "
        "timed in the driver from the request to the result. Cell: wall seconds for the time "
        "limit of the column, then how the run stopped (`self`: the algorithm stopped; `killed`: "
        "the guard stopped it at T + 3/4 of the slack, with the best plan the run had published, "
        "if any; `memory_limit`: over 4 GB, likewise with the best plan it had published, if any), "
        "then units restored (re-scored by the evaluator; `-` no plan). Slack: max(10 %, 1 s).",
        "",
        RUN_CLOCK_NOTE,
        "",
        f"Measured {meta['date']} on a shared 2-core machine, one run at a time under "
        f"`nice -n {meta['nice']}`; load average {meta['load_before']} before, "
        f"{meta['load_after']} after; "
        f"{meta['seconds']} s in all.",
        "",
    ]
    if "earlier" in meta:  # a partial re-run: the rows of the others are the earlier ones
        lines[-2] = "Re-measured (" + meta["only"] + ") " + lines[-2][len("Measured ") :]
        lines[-2:-2] = [meta["earlier"], ""]
    for (n, cap), part in df.groupby(["n", "capacity"], sort=True):
        lines += [f"## N = {n}, capacity {cap:,}", ""]
        limits = sorted(part["time_limit_s"].unique())
        head = "| algorithm | " + " | ".join(f"T = {t:g} s" for t in limits) + " |"
        lines += [head, "|---|" + "---|" * len(limits)]
        for alg, rows in part.groupby("algorithm", sort=False):
            cells = []
            for t in limits:
                r = rows[rows["time_limit_s"] == t].iloc[0]
                restored = "-" if pd.isna(r["restored"]) else f"{int(r['restored'])}"
                mark = "" if r["within"] else " **over**"
                cells.append(f"{r['wall_s']:.2f} s {r['stop']}{mark}, {restored}")
            lines.append(f"| {alg} | " + " | ".join(cells) + " |")
        lines.append("")
    bad = df[~df["within"]]
    killed = df[df["stop"] == "killed"]
    lines += [
        "## Summary",
        "",
        f"{len(df)} runs; {int(df['within'].sum())} back within the slack, {len(bad)} over. "
        f"{len(killed)} killed by the guard (the algorithm did not stop by itself): "
        + (
            ", ".join(
                sorted(
                    {
                        f"{a} (N = {n})"
                        for a, n in zip(killed["algorithm"], killed["n"], strict=True)
                    }
                )
            )  # fmt: skip
            or "none"
        )
        + ". "
        + _memory_line(df)
        + _plans_line(df, killed),
        "",
        "## Ctrl-C",
        "",
        "`grassland solve` in a subprocess on N = "
        f"{meta['ctrl_n']}, capacity {CAPACITIES[0]}, no time limit, SIGINT 2 s into the run: "
        "seconds until the "
        "process exited (target 2 s), its exit status (130: interrupted), and whether it printed "
        "a traceback or left a solution file.",
        "",
        ctrl.to_markdown(index=False),
        "",
    ]
    return "\n".join(lines)


def run(
    out_dir: Path,
    quick: bool = False,
    only: list[str] | None = None,
    cases: list[tuple[int, int]] | None = None,
) -> pd.DataFrame:
    """Measure and write the tables; ``only`` (algorithms) and ``cases`` ((N, capacity) pairs)
    re-run a subset and keep the other rows of the files in ``out_dir``."""
    sizes = (50,) if quick else SIZES
    limits = (1.0,) if quick else LIMITS
    partial = only is not None or cases is not None
    names = list(algorithms.REGISTRY) if only is None else only
    pairs = [(n, cap) for n in sizes for cap in CAPACITIES] if cases is None else cases
    load_before = _load()
    start = time.perf_counter()
    rows = []
    for n, cap in pairs:
        inst = bench_instance(n, cap)
        for name in names:
            runner.warm_up(name)  # outside the clock, as in grassland solve
            for limit in limits:
                row = _one(name, inst, limit)
                rows.append(row)
                print(f"  {inst.name} {name} T={limit:g}: {row['wall_s']} s {row['stop']} "
                      f"restored {row['restored']}", flush=True)  # fmt: skip
    df = pd.DataFrame(rows)
    ctrl_rows = []
    ctrl_n = sizes[-1]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "i.json"
        write_instance(bench_instance(ctrl_n, CAPACITIES[0]), path)
        for name in names if cases is None else ():  # a subset of tables keeps the Ctrl-C one
            row = _ctrl_c(name, path, Path(tmp) / f"{name}.json")
            ctrl_rows.append(row)
            print(f"  ctrl-c {name}: {row}", flush=True)
    ctrl = pd.DataFrame(ctrl_rows)
    if partial:  # keep the other rows from the earlier measurement
        df, ctrl = _merge(out_dir, df, ctrl, names, cases)
    meta = {
        "date": time.strftime("%Y-%m-%d"),
        "load_before": load_before,
        "load_after": _load(),
        "seconds": f"{time.perf_counter() - start:.0f}",
        "ctrl_n": str(ctrl_n),
        "nice": str(os.nice(0)),
    }
    if partial:  # the earlier measurement's line, then this one's
        label = ", ".join(names) if only is not None else "all algorithms"
        if cases is not None:
            label += "; " + ", ".join(f"N = {n}, capacity {cap:,}" for n, cap in cases)
        earlier = [
            line
            for line in (out_dir / "time_limits.md").read_text().splitlines()
            if line.startswith(("Measured ", "Re-measured "))
            and not line.startswith(f"Re-measured ({label})")
        ]
        meta["earlier"] = "\n\n".join(earlier)
        meta["only"] = label
    df.to_csv(out_dir / "time_limits.csv", index=False)
    ctrl.to_csv(out_dir / "time_limits_ctrl_c.csv", index=False)
    (out_dir / "time_limits.md").write_text(_markdown(df, ctrl, meta))
    return df


def _memory_line(df: pd.DataFrame) -> str:
    """How many runs the memory limit stopped, and how many of them kept a published plan."""
    memory = df[df["stop"] == "memory_limit"]
    if memory.empty:
        return ""
    kept = int(memory["restored"].notna().sum())
    return (
        f"{len(memory)} stopped by the memory limit: {kept} returned the plan they had "
        f"published and {len(memory) - kept} had none. "
    )


def _plans_line(df: pd.DataFrame, killed: pd.DataFrame) -> str:
    """How many killed runs kept a plan, and the runs without a plan where greedy had one."""
    greedy = df[df["algorithm"] == "greedy"].set_index(["n", "capacity", "time_limit_s"])
    lost = [
        f"{r.algorithm} (N = {r.n}, c = {r.capacity:,}, T = {r.time_limit_s:g})"
        for r in df.itertuples()
        if pd.isna(r.restored)
        and (r.n, r.capacity, r.time_limit_s) in greedy.index
        and not pd.isna(greedy.loc[(r.n, r.capacity, r.time_limit_s), "restored"])
    ]
    kept = int(killed["restored"].notna().sum())
    return (
        f"Of the killed runs, {kept} returned the plan they had published and "
        f"{len(killed) - kept} had none. Runs with no plan where greedy has one: {len(lost)}"
        + (f" ({', '.join(lost)})." if lost else ".")
    )


def _merge(
    out_dir: Path,
    df: pd.DataFrame,
    ctrl: pd.DataFrame,
    names: list[str],
    cases: list[tuple[int, int]] | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The earlier rows that were not re-run (other algorithms, other (N, capacity) pairs), in
    registry order, with the new rows."""
    order = {name: k for k, name in enumerate(algorithms.REGISTRY)}
    merged = []
    for new, file in ((df, "time_limits.csv"), (ctrl, "time_limits_ctrl_c.csv")):
        old = pd.read_csv(out_dir / file)
        old["note"] = old["note"].astype(object).fillna("")  # an empty note stays "", not nan
        if new.empty:  # nothing of this file re-run (the Ctrl-C table under --cases): as it was
            merged.append(old)
            continue
        redone = old["algorithm"].isin(names)
        if cases is not None:
            pair = list(zip(old["n"], old["capacity"], strict=True))
            redone &= pd.Series([p in cases for p in pair], index=old.index)
        both = pd.concat([old[~redone], new], ignore_index=True)
        keys = ["n", "capacity"] if "n" in both.columns else []
        both["_order"] = both["algorithm"].map(order)
        merged.append(both.sort_values([*keys, "_order"], kind="stable").drop(columns="_order"))
    return merged[0].reset_index(drop=True), merged[1].reset_index(drop=True)


# --- the command: `grassland solve` wall time against T (issue 26) ------------------------------

#: (N, capacity, algorithms or None for all) of the command table: every algorithm at N = 50 and
#: 200 (c = 35), a subset at N = 1000 with c = 10^6 (the case of the memory stops).
COMMAND_CASES: tuple[tuple[int, int, tuple[str, ...] | None], ...] = (
    (50, 35, None),
    (200, 35, None),
    (1000, 1_000_000, ("chapbilm", "ha-pbilm", "ortools-pbilm", "ortools-dp", "coop-dp",
                       "exact", "greedy")),
)  # fmt: skip
COMMAND_LIMIT = 5.0


def command_instance(n: int, capacity: int, folder: Path) -> Path:
    """``grassland generate --side 1000 --n N --seed 1``, then capacity ``c`` everywhere and
    the battery of :func:`bench_instance` (twice the nearest-neighbour tour's sigma = 1 energy)."""
    exe = Path(sys.executable).parent / "grassland"
    subprocess.run(
        [str(exe), "generate", "--side", "1000", "--n", str(n), "--seed", "1",
         "--out-dir", str(folder), "--force"],
        check=True, stdout=subprocess.DEVNULL,
    )  # fmt: skip
    from grassland.core.instance import read_instance

    inst = read_instance(folder / f"custom-s1000-n{n}-i1.json")
    areas = tuple(Area(a.id, a.x, a.y, a.degradation, capacity) for a in inst.areas)
    inst = inst.replace(areas=areas, name=f"cmd-n{n}-c{capacity}")
    battery = 2.0 * min_energy(inst, nearest_neighbour_tour(inst))
    path = folder / f"{inst.name}.json"
    write_instance(inst.replace(battery_capacity=float(round(battery))), path)
    return path


def _command_one(name: str, path: Path, limit: float, out: Path, env: dict[str, str]
                 ) -> dict[str, object]:  # fmt: skip
    """One ``grassland solve`` in a subprocess: seconds from the launch to the exit and to the
    solution file's write, its status and what it restored."""
    import json

    exe = Path(sys.executable).parent / "grassland"
    out.unlink(missing_ok=True)
    t0 = time.time()
    start = time.perf_counter()
    proc = subprocess.run(
        [str(exe), "solve", str(path), "-a", name, "--time-limit", f"{limit:g}", "--out",
         str(out), "--memory-limit", "4G"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env, check=False,
    )  # fmt: skip
    wall = time.perf_counter() - start
    row: dict[str, object] = {"algorithm": name, "time_limit_s": limit, "wall_s": round(wall, 2),
                              "exit": proc.returncode}  # fmt: skip
    row["written_s"] = round(out.stat().st_mtime - t0, 2) if out.exists() else None
    row["within"] = wall <= limit + runner.slack(limit)
    if out.exists():
        data = json.loads(out.read_text())
        row["restored"] = data["restored"] if data["feasible"] else None
        row["status"] = data.get("status", "")
        row["stop"] = "killed" if "killed" in str(data.get("stopped", "")) else "self"
        row["upper_bound"] = data.get("upper_bound")
    else:
        row.update(restored=None, status="", stop="no file", upper_bound=None)
        row["note"] = proc.stderr.strip()[-120:]
    return row


def run_command(out_dir: Path, bytecode: bool = False, quick: bool = False) -> pd.DataFrame:
    """The command table: ``grassland solve --time-limit 5`` wall time, per algorithm and case,
    into ``time_limits_command.csv`` and ``.md``. ``bytecode``: with a bytecode cache (as a
    Python that writes ``.pyc`` files has after its first run), else as this environment is."""
    env = dict(os.environ)
    cases = COMMAND_CASES[:1] if quick else COMMAND_CASES
    rows = []
    load_before = _load()
    begin = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if bytecode:
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            env["PYTHONPYCACHEPREFIX"] = str(folder / "pycache")
        for n, cap, names in cases:
            path = command_instance(n, cap, folder)
            for name in names or tuple(algorithms.REGISTRY):
                if bytecode and n == cases[0][0]:  # fill the cache once, untimed
                    _command_one(name, path, 1.0, folder / "warm.json", env)
                row = {"n": n, "capacity": cap,
                       **_command_one(name, path, COMMAND_LIMIT, folder / "o.json", env)}
                rows.append(row)
                print(f"  solve N={n} c={cap} {name}: {row['wall_s']} s {row['stop']} "
                      f"restored {row['restored']}", flush=True)  # fmt: skip
    df = pd.DataFrame(rows)
    suffix = "_bytecode" if bytecode else ""
    df.to_csv(out_dir / f"time_limits_command{suffix}.csv", index=False)
    meta = {"load_before": load_before, "load_after": _load(),
            "seconds": f"{time.perf_counter() - begin:.0f}", "nice": str(os.nice(0)),
            "date": time.strftime("%Y-%m-%d"),
            "env": ("with a bytecode cache (PYTHONPYCACHEPREFIX, filled by one untimed run "
                    "of each algorithm)" if bytecode else "as this environment is: "
                    f"PYTHONDONTWRITEBYTECODE={os.environ.get('PYTHONDONTWRITEBYTECODE', '')!s}"
                    " (no .pyc files: every command compiles its imports)")}  # fmt: skip
    (out_dir / f"time_limits_command{suffix}.md").write_text(_command_markdown(df, meta))
    return df


def _command_markdown(df: pd.DataFrame, meta: dict[str, str]) -> str:
    t = COMMAND_LIMIT
    lines = [
        "# `grassland solve --time-limit T`: the command's wall time (issue 26)",
        "",
        f"Each cell: one `grassland solve INSTANCE -a NAME --time-limit {t:g} --memory-limit 4G` "
        "in a subprocess, timed from the launch to the exit (`wall`) and to the solution "
        f"file's write (`written`); the promise is wall <= T + max(10 %, 1 s) = "
        f"{t + runner.slack(t):g} s. `stop`: `self` the algorithm stopped, `killed` the guard "
        "stopped it at its hard stop (the plan is then the best one published, or the "
        "nearest-neighbour first plan). `restored` re-scored by the evaluator (`-` no plan); "
        "`bound` the exact run's upper bound.",
        "",
        f"Instances: `grassland generate --side 1000 --n N --seed 1`, capacity c everywhere and "
        f"the battery twice the nearest-neighbour tour's sigma = 1 energy. Python {meta['env']}.",
        "",
        f"Measured {meta['date']} on a shared 2-core machine (other engineers' jobs running), one "
        f"command at a time under `nice -n {meta['nice']}`; load average {meta['load_before']} "
        f"before, {meta['load_after']} after; {meta['seconds']} s in all. Not a quiet machine: "
        "start-up and imports take 2-4 times what they take on an idle core.",
        "",
    ]
    for (n, cap), part in df.groupby(["n", "capacity"], sort=True):
        lines += [f"## N = {n}, capacity {cap:,}", "",
                  "| algorithm | wall s | written s | within | stop | status | restored | bound |",
                  "|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for r in part.itertuples():
            restored = "-" if pd.isna(r.restored) else f"{int(r.restored)}"
            bound = "" if pd.isna(r.upper_bound) else f"{int(r.upper_bound)}"
            written = "-" if pd.isna(r.written_s) else f"{r.written_s:.2f}"
            lines.append(f"| {r.algorithm} | {r.wall_s:.2f} | {written} | "
                         f"{'yes' if r.within else '**no**'} | {r.stop} | {r.status or ''} | "
                         f"{restored} | {bound} |")  # fmt: skip
        lines.append("")
    over = df[~df["within"]]
    lines += ["## Summary", "",
              f"{len(df)} commands; {len(df) - len(over)} back within T + slack, {len(over)} over"
              + (": " + ", ".join(f"{r.algorithm} (N = {r.n}, {r.wall_s:.2f} s)"
                                  for r in over.itertuples()) if len(over) else "")
              + f"; {int(df['restored'].isna().sum())} without a plan; wall "
              f"{df['wall_s'].min():.2f} to {df['wall_s'].max():.2f} s.", ""]  # fmt: skip
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from benchmarks import _cli

    ap = _cli.Parser(prog="python -m benchmarks.time_limits")
    ap.add_argument("out_dir", nargs="?", default="results/bench", type=Path)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--algorithms", default=None, help="re-run only these (comma-separated)")
    ap.add_argument(
        "--cases", default=None, help="re-run only these N:capacity tables (comma-separated)"
    )
    ap.add_argument("--command", action="store_true",
                    help="only the command table: grassland solve --time-limit 5, wall time")
    ap.add_argument("--bytecode", action="store_true",
                    help="with --command: with a bytecode cache (as after a first run)")
    ns = ap.parse_args(argv)
    try:
        chosen = None if ns.cases is None else [
            (int(n), int(c)) for n, c in (x.split(":") for x in ns.cases.split(","))
        ]  # fmt: skip
    except ValueError:
        ap.error(f"--cases: expected N:capacity pairs such as 1000:1000000, got {ns.cases!r}")
    only = None if ns.algorithms is None else ns.algorithms.split(",")
    unknown = [a for a in only or () if a not in algorithms.REGISTRY]
    if unknown:
        ap.error(f"--algorithms: unknown {', '.join(unknown)}")
    if ns.bytecode and not ns.command:
        ap.error("--bytecode goes with --command")
    if ns.command and (only is not None or chosen is not None):
        ap.error("--command measures its own cases; --algorithms and --cases are for the others")
    _cli.out_dir(ns.out_dir, ap.prog, "OUT_DIR")
    if ns.command:
        run_command(ns.out_dir, bytecode=ns.bytecode, quick=ns.quick)
        return 0
    run(ns.out_dir, quick=ns.quick, cases=chosen, only=only)
    return 0


if __name__ == "__main__":
    from benchmarks import _cli

    _cli.entry("python -m benchmarks.time_limits", main)
