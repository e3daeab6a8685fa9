"""The CI gap gate (``make gap-check``; also part of ``make test``).

Each heuristic runs once (fixed seed, the algorithm's counted default budget: the paper's
parameters) on every ``small`` instance of the sizes in ``GATE_SIZES`` that has a proven optimum
in ``results/exact/``; the test fails when its mean gap to those optima exceeds its threshold.
The runs go through the campaign machinery (two local processes, a throw-away store), so the
gate also checks that the campaign path re-scores and stores what the algorithms return.

Thresholds: CHAPBILM <= 2 % and coop-dp 0 % are the issue's; the others were set from the
measurements recorded beside each (mean gap on the gate instances, seed as below), with headroom
for the spread between seeds. An algorithm not in this build, or sizes without references, skip
with a message. Run ``python tests/slow/test_gap_gate.py`` to print the measured gaps.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from grassland.app import algorithms, campaign
from grassland.app.report import load as report_load
from grassland.app.store import Store
from grassland.core.errors import InputError
from grassland.core.instance import read_instance

ROOT = Path(__file__).resolve().parents[2]
GATE_SIZES = (5, 8)
GATE_SEED = 20240601
#: Mean gap allowed (%), per algorithm.
THRESHOLDS: dict[str, float] = {
    "chapbilm": 2.0,  # the bar
    "coop-dp": 0.0,  # the bar
    # Set from measurements on the 60 gate instances (N = 5 and 8), three seeds (GATE_SEED, 1, 2):
    # the comment gives the largest of the three mean gaps; the threshold adds headroom of about
    # 1.5 points for the stochastic ones (the seed-to-seed spread of the mean was < 1.1 points)
    # and a little for the deterministic ones. `python tests/slow/test_gap_gate.py` re-measures.
    "chapbil": 7.0,  # measured 5.96 % at the carried default (one CI run; 0.80 % per-tour)
    "chails": 1.0,  # measured 0.00 %
    "greedy": 1.0,  # measured 0.65 % (deterministic)
    "ha-pbilm": 13.5,  # measured 11.65 %
    "ha-pbil": 14.5,  # measured 12.62 %
    "ha-ils": 10.0,  # measured 8.06 %
    "ortools-pbilm": 13.0,  # measured 11.38 %
    "ortools-pbil": 14.0,  # measured 12.44 %
    "ortools-ils": 8.5,  # measured 7.37 % (the same on all three seeds)
    "ortools-dp": 5.5,  # measured 5.12 % (deterministic)
}


#: The family part (issue 14): a small fast family on which ``greedy`` (no search) is measurably
#: worse than CHAPBILM, so a regression in the *search* shows, not only one in the allocation.
#: On the N <= 8 paper-generator instances above, greedy is within 1 % of the optimum and
#: CHAPBILM's margin over it is too small to gate on.
FAMILY_GATE = ("seedcap", 8)
#: Mean gap allowed (%) on the family gate, per algorithm; measured over three seeds (GATE_SEED,
#: 1, 2): the comment gives the largest mean of the three. ``greedy`` is deterministic.
#: Measured on the 12 ``seedcap`` N = 8 instances (results/exact/seedcap.csv, all MILP-proven)
#: with ``python tests/slow/test_gap_gate.py --part family --seeds 20240601,1,2`` on the code
#: rebased on the readings (pbil_model=carried): CHAPBILM 1.23 %, 0.79 %, 1.20 % (worst instance
#: 5.0 %), CHAILS and coop-dp 0.00 % on all three seeds, greedy 4.19 % (worst instance 13.0 %);
#: 56, 32 and 15 s per seed on two processes at load average 7-9. CHAPBILM's threshold is the
#: issue's 2 % bar (0.8 points over the worst seed); a search that degrades towards greedy
#: crosses it and the margin below.
FAMILY_THRESHOLDS: dict[str, float] = {
    "chapbilm": 2.0,  # measured 1.23 % (worst of three seeds)
    "chails": 1.0,  # measured 0.00 %
    "coop-dp": 0.5,  # measured 0.00 %
    "greedy": 5.0,  # measured 4.19 % (deterministic): an allocation regression shows here
}
FAMILY_ALGORITHMS = tuple(FAMILY_THRESHOLDS)
#: ``greedy``'s mean gap must exceed CHAPBILM's by at least this (points): the family still
#: separates the two, i.e. the gate has the power to see a search that degrades to greedy.
FAMILY_MARGIN = 2.0  # measured 2.96 points at the least (4.19 - 1.23)


def family_gate_instances() -> tuple[list, pd.DataFrame]:
    """The family gate's instances (those with an ``optimal`` reference) and their references."""
    family, n = FAMILY_GATE
    files = sorted((ROOT / "instances").glob(f"{family}-s*-n{n}-i*.json"))
    refs = report_load.load_references(ROOT / "results" / "exact", [f.stem for f in files])
    refs = refs[refs["status"] == "optimal"]
    return [read_instance(f) for f in files if f.stem in refs.index], refs


def gate_instances() -> tuple[list, pd.DataFrame]:
    """The gate instances (those with an ``optimal`` reference) and their references."""
    inst_dir = ROOT / "instances"
    files = [f for n in GATE_SIZES for f in sorted(inst_dir.glob(f"small-*-n{n}-*.json"))]
    refs = report_load.load_references(ROOT / "results" / "exact", [f.stem for f in files])
    refs = refs[refs["status"] == "optimal"]
    return [read_instance(f) for f in files if f.stem in refs.index], refs


def available(names: list[str]) -> list[str]:
    out = []
    for name in names:
        try:
            algorithms.get(name).load()
        except InputError:
            continue
        out.append(name)
    return out


def measure(
    store_path: Path,
    jobs: int = 2,
    seed: int = GATE_SEED,
    part: str = "paper",
) -> pd.DataFrame:
    """Run every available gated algorithm on the gate instances; one row per run with its gap.

    ``part`` is ``"paper"`` (the N <= 8 instances, ``THRESHOLDS``) or ``"family"``
    (``FAMILY_GATE``, ``FAMILY_THRESHOLDS``).
    """
    if part == "family":
        insts, refs = family_gate_instances()
        names = available(list(FAMILY_ALGORITHMS))
    else:
        insts, refs = gate_instances()
        names = available(list(THRESHOLDS))
    if not insts or not names:
        return pd.DataFrame(columns=["algorithm", "instance", "gap", "status"])
    specs = [algorithms.get(n) for n in names]
    tasks = campaign.plan_tasks(insts, specs, 1, seed)
    with Store(store_path) as store:
        campaign.run_campaign(tasks, store, jobs=jobs, progress=False)
        rows = store.frame()
    errors = rows[rows["status"] == "error"][["algorithm", "instance", "error"]]
    sc = report_load.scored(rows, insts)
    g = report_load.gaps(sc, report_load.reference_of(sc, refs))
    g = g[["algorithm", "instance", "gap"]].copy()
    g["gap"] *= 100.0  # the thresholds are in percent; gaps are fractions
    g["status"] = "ok"
    e = errors.assign(gap=float("nan"), status="error")[["algorithm", "instance", "gap", "status"]]
    return pd.concat([g, e], ignore_index=True)


def _measured(tmp_path_factory, insts: list, part: str, missing: str):
    """The gate's runs on one part: (frame, number of instances, seconds)."""
    if not insts:
        pytest.skip(f"no proven optima in results/exact/ for {missing} yet")
    start = time.perf_counter()
    out = measure(tmp_path_factory.mktemp("gate") / f"{part}.sqlite", part=part)
    return out, len(insts), time.perf_counter() - start


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    return _measured(tmp_path_factory, gate_instances()[0], "paper", f"N in {GATE_SIZES}")


@pytest.mark.parametrize("name", list(THRESHOLDS))
def test_mean_gap_within_threshold(name, measured):
    _check_mean_gap(measured, name, THRESHOLDS[name], "instances")


def _check_mean_gap(measured, name: str, threshold: float, what: str) -> None:
    frame, n_inst, _ = measured
    if name not in available([name]):
        pytest.skip(f"{name} is not available in this build yet")
    mine = frame[frame["algorithm"] == name]
    assert (mine["status"] == "ok").all(), f"{name} raised: see the stored errors"
    assert len(mine) == n_inst
    gap = float(mine["gap"].mean())
    assert gap <= threshold + 1e-9, (
        f"{name}: mean gap {gap:.3f} % over {n_inst} {what} exceeds {threshold} %"
    )


# The gate's run time (it should stay under 5 minutes on CI) is a measurement, not a test: a
# loaded machine made a timed assertion fail for speed alone. `python tests/slow/test_gap_gate.py
# --time` measures both parts and writes results/bench/gap_gate_time.csv and .md (with the load
# average), the way the other benchmarks record their timings.
GATE_BUDGET_S = 300


@pytest.fixture(scope="module")
def measured_family(tmp_path_factory):
    insts = family_gate_instances()[0]
    return _measured(tmp_path_factory, insts, "family", f"the family gate {FAMILY_GATE}")


@pytest.mark.parametrize("name", list(FAMILY_THRESHOLDS))
def test_family_mean_gap_within_threshold(name, measured_family):
    _check_mean_gap(
        measured_family, name, FAMILY_THRESHOLDS[name], f"{FAMILY_GATE[0]} instances"
    )


def test_family_separates_greedy_from_chapbilm(measured_family):
    """The family keeps its power: greedy stays measurably worse than CHAPBILM on it."""
    frame, _, _ = measured_family
    if not {"greedy", "chapbilm"} <= set(available(["greedy", "chapbilm"])):
        pytest.skip("greedy or chapbilm is not available in this build")
    mean = frame.groupby("algorithm")["gap"].mean()
    assert mean["greedy"] - mean["chapbilm"] >= FAMILY_MARGIN, mean.to_dict()


if __name__ == "__main__":  # print the measurement the thresholds come from
    import argparse
    import tempfile

    cli = argparse.ArgumentParser()
    cli.add_argument("--part", choices=["paper", "family"], default="paper")
    cli.add_argument("--seeds", default=str(GATE_SEED), help="comma-separated campaign seeds")
    cli.add_argument("--time", action="store_true",
                     help="time both parts (the CI gate) into results/bench/gap_gate_time.*")
    args = cli.parse_args()
    if args.time:
        import os

        load_before = " ".join(f"{x:.1f}" for x in os.getloadavg())
        timed = []
        for part in ("paper", "family"):
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                res = measure(Path(d) / "gate.sqlite", part=part)
                timed.append({"part": part, "runs": len(res),
                              "seconds": round(time.perf_counter() - t0, 1)})  # fmt: skip
        total = sum(float(r["seconds"]) for r in timed)  # type: ignore[arg-type]
        load_after = " ".join(f"{x:.1f}" for x in os.getloadavg())
        bench = ROOT / "results" / "bench"
        pd.DataFrame(timed).to_csv(bench / "gap_gate_time.csv", index=False)
        (bench / "gap_gate_time.md").write_text(
            "# The gap gate's run time (tests/slow/test_gap_gate.py)\n\n"
            f"Both parts, two local processes, seed {GATE_SEED}; measured "
            f"{time.strftime('%Y-%m-%d')}, load average {load_before} before, {load_after} "
            f"after (a shared 2-core machine).\n\n"
            + pd.DataFrame(timed).to_markdown(index=False)
            + f"\n\nTotal {total:.0f} s; the CI budget is {GATE_BUDGET_S} s "
            f"({'within' if total < GATE_BUDGET_S else 'OVER'}).\n"
        )
        print(f"gap gate: {total:.0f} s ({timed})")
        sys.exit(0)
    table = THRESHOLDS if args.part == "paper" else FAMILY_THRESHOLDS
    for run_seed in (int(v) for v in args.seeds.split(",")):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            res = measure(Path(d) / "gate.sqlite", seed=run_seed, part=args.part)
            took = time.perf_counter() - t0
        summary = res.groupby("algorithm")["gap"].agg(["mean", "max", "count"])
        summary["threshold"] = [table.get(a, float("nan")) for a in summary.index]
        print(f"part {args.part}, seed {run_seed}, {took:.0f} s")
        print(summary.round(3).to_markdown())
    sys.exit(0)
