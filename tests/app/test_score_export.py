"""score (solution files from any program) and export (CSV read back, IOHprofiler data)."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from grassland.app import algorithms, export
from grassland.app.cli import main
from grassland.app.store import Store
from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES, ROOT

EXAMPLE = ROOT / "examples" / "my_algorithm.py"
N5 = sorted(INSTANCES.glob("small-s600-n5-*.json"))


@pytest.fixture(autouse=True)
def _own_registry(monkeypatch):
    monkeypatch.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))


def _write_solutions(folder: Path) -> None:
    """The example as a program of its own: ``python -S -I`` gives it no site-packages at all,
    so it cannot import the suite even if it tried."""
    folder.mkdir()
    for k, path in enumerate(N5):
        for seed in (0, 1):
            out = folder / f"{path.stem}-{seed}.json"
            subprocess.run([sys.executable, "-S", "-I", str(EXAMPLE), str(path), str(out),
                            str(seed)], check=True)  # fmt: skip
        if k == 0:  # a file that lies about itself: its plan is re-scored, its claims ignored
            data = json.loads(out.read_text())
            data.update(restored=10**6, feasible=True, algorithm="liar", seed=7)
            (folder / "liar.json").write_text(json.dumps(data))


def test_score_writes_gap_tables_for_outside_files(tmp_path, capsys):
    sols = tmp_path / "sols"
    _write_solutions(sols)
    (sols / "nested").mkdir()
    (sols / "nested" / "other.json").write_text(
        json.dumps({"format": "grassland-solution/1", "instance": "not-given", "tour": [],
                    "sigma": []}))  # fmt: skip
    out = tmp_path / "scored"
    argv = ["score", "--instances", str(INSTANCES / "small-s600-n5-*.json"), "--solutions",
            str(sols), "--out-dir", str(out)]  # fmt: skip
    assert main(argv) == 0
    assert "1 solution file(s) name an instance that was not given" in capsys.readouterr().err
    gaps = pd.read_csv(out / "tables" / "gaps.csv")
    summary = pd.read_csv(out / "tables" / "summary.csv").set_index("Algorithm")
    assert summary.loc["my-algorithm", "runs"] == 10 and summary.loc["liar", "runs"] == 1
    refs = pd.read_csv(ROOT / "results" / "exact" / "n5.csv").set_index("instance")
    for path in N5:
        inst = read_instance(path)
        restored = []
        for seed in (0, 1):
            data = json.loads((sols / f"{path.stem}-{seed}.json").read_text())
            ev = evaluate(inst, inst.tour_from_ids(data["tour"]), np.asarray(data["sigma"]))
            restored.append(ev.restored if ev.feasible else 0)
        opt = refs.loc[inst.name, "restored"]
        row = gaps[(gaps["Instance"] == inst.name) & (gaps["Algorithm"] == "my-algorithm")]
        assert row["best gap"].item() == pytest.approx(100 * (opt - max(restored)) / opt)
        assert row["mean gap"].item() == pytest.approx(100 * (opt - np.mean(restored)) / opt)
    with Store(out / "runs.sqlite") as store:
        liar = store.frame().query("algorithm == 'liar'").iloc[0]
    assert liar["restored"] < 10**6 and liar["seed"] == 7
    for stem in ("ecdf_evaluations", "fixed_budget", "gap_boxplots", "performance_profile"):
        assert (out / "figures" / f"{stem}.png").stat().st_size > 0
    readme = (out / "README.md").read_text()
    assert "Scored solutions" in readme
    written = {str(p.relative_to(out)) for sub in ("tables", "figures")
               for p in (out / sub).iterdir()}  # fmt: skip
    linked = set(re.findall(r"\]\(((?:tables|figures)/[^)]+)\)", readme))
    assert written == linked, written ^ linked  # every file written is listed, nothing else


def test_score_counts_broken_files_and_exits_1(tmp_path, capsys):
    sols = tmp_path / "sols"
    sols.mkdir()
    inst = read_instance(N5[0])
    ids = inst.ids.tolist()
    good = {"format": "grassland-solution/1", "instance": inst.name, "algorithm": "a",
            "tour": ids, "sigma": [1] * len(ids)}  # fmt: skip
    (sols / "good.json").write_text(json.dumps(good))
    (sols / "short.json").write_text(json.dumps({**good, "tour": ids[:-1], "sigma": [1] * 4}))
    (sols / "junk.json").write_text("{")
    out = tmp_path / "o"
    argv = ["score", "--instances", str(N5[0]), "--solutions", str(sols), "--out-dir", str(out)]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "1 of 2 run(s) failed; first: InputError" in err and "misses area id" in err
    assert "1 file(s) are not solution files" in err
    assert main(["score", "--instances", str(N5[0]), "--solutions", str(tmp_path / "none"),
                 "--out-dir", str(out)]) == 2  # fmt: skip


def _no_exact_allocation(*args, **kwargs):
    raise AssertionError("score re-optimised a plan (exact_allocation)")


def test_score_scores_plans_without_re_allocating_them(tmp_path, monkeypatch):
    """score re-scores the files' plans; the campaign report's exact re-allocation of the
    shortest tour (a DP of minutes at N = 200 with a large battery) is not part of it."""
    from grassland.app.report import plans
    from grassland.core import allocation

    monkeypatch.setattr(plans, "exact_allocation", _no_exact_allocation)
    monkeypatch.setattr(allocation, "exact_allocation", _no_exact_allocation)
    sols = tmp_path / "sols"
    sols.mkdir()
    inst = read_instance(N5[0])
    ids = inst.ids.tolist()
    plan = {"format": "grassland-solution/1", "instance": inst.name, "algorithm": "mine",
            "tour": ids, "sigma": [1] * len(ids)}  # fmt: skip
    (sols / "a.json").write_text(json.dumps(plan))
    out = tmp_path / "o"
    argv = ["score", "--instances", str(N5[0]), "--solutions", str(sols), "--out-dir", str(out)]
    assert main(argv) == 0
    paths = pd.read_csv(out / "tables" / "paths.csv")
    shortest = paths[paths["Path"] == "shortest"].iloc[0]
    assert shortest["restored"] == evaluate(inst, inst.tour_from_ids(ids), np.ones(5)).restored
    assert shortest["source"] == "mine tour, its own allocation"
    assert "its own re-scored allocation" in (out / "tables" / "paths.md").read_text()


def test_scored_plans_at_200_areas_take_the_files_plans():
    from grassland.app.report.plans import scenario_plans
    from grassland.core.generator import generate
    from grassland.core.tours import nearest_neighbour_tour

    inst = generate(1000, 200, 7, "big").replace(battery_capacity=3e9)
    tour = nearest_neighbour_tour(inst)
    sigma = np.full(inst.n, 2)
    ev = evaluate(inst, tour, sigma)
    row = {"instance": inst.name, "algorithm": "greedy", "tour": inst.tour_to_ids(tour),
           "sigma": sigma.tolist(), "score": float(ev.restored), "energy": ev.total}  # fmt: skip
    sc = pd.DataFrame([row])
    got = scenario_plans(sc, [inst], pd.DataFrame(columns=["status", "tour", "sigma"]),
                         reallocate=False)
    (p,) = got.values()
    assert ev.feasible and p.shortest is not None and p.shortest.restored == ev.restored > 0
    assert p.optimal is not None and p.optimal.sigma == sigma.tolist()


@pytest.fixture(scope="module")
def store_path(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign")
    argv = ["compare", "--instances", *map(str, N5[:2]), "--runs", "2", "--jobs", "1",
            "--algorithms", f"{EXAMPLE},greedy,coop-dp", "--out-dir", str(out), "--no-progress",
            "--no-report", "--quiet"]  # fmt: skip
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))
        assert main(argv) == 0
    return out / "campaign" / "runs.sqlite"


def test_export_csv_reads_back_with_identical_numbers(store_path, tmp_path):
    out = tmp_path / "export"
    assert main(["export", "--db", str(store_path), "--out", str(out), "-q"]) == 0
    with Store(store_path) as store:
        frame = store.frame()
    runs = pd.read_csv(out / "runs.csv")
    assert list(runs.columns) == list(export.RUN_COLUMNS) and len(runs) == len(frame)
    for col in ("restored", "energy", "runtime_s", "seed"):
        assert runs[col].tolist() == frame[col].tolist()  # exact, not approximately
    assert runs["feasible"].tolist() == frame["feasible"].astype(bool).tolist()
    assert [list(map(int, t.split())) for t in runs["tour"]] == frame["tour"].tolist()
    hist = pd.read_csv(out / "history.csv")
    points = hist[hist["series"] == "evaluations"]
    for r in frame.itertuples():
        mine = points[(points["algorithm"] == r.algorithm) & (points["seed"] == r.seed)
                      & (points["instance"] == r.instance)]  # fmt: skip
        want = (r.history or {}).get("evaluations") or []
        assert mine[["evaluations", "best"]].to_numpy().tolist() == want
        if r.algorithm == "coop-dp":  # a built-in: timed points, read back exactly
            assert want and mine["seconds"].tolist() == r.history["seconds"]


def test_export_ioh_parses_with_the_documented_parser(store_path, tmp_path):
    written, left_out = export.export(store_path, tmp_path / "x")
    with Store(store_path) as store:
        frame = store.frame()
    with_history = [r for r in frame.itertuples() if (r.history or {}).get("evaluations")]
    assert left_out == len(frame) - len(with_history)
    metas = [p for p in written if p.suffix == ".json"]
    n_runs = 0
    for meta_path in metas:
        meta = json.loads(meta_path.read_text())
        assert meta["maximization"] is True and meta["attributes"][:2] == ["evaluations", "raw_y"]
        for scen in meta["scenarios"]:
            runs = export.read_ioh_dat(meta_path.parent / scen["path"])
            assert len(runs) == len(scen["runs"])
            for lines, info in zip(runs, scen["runs"], strict=True):
                assert lines[0][0] == 1  # every run opens at evaluation 1
                evals = [ln[0] for ln in lines]
                ys = [ln[1] for ln in lines]
                assert evals == sorted(set(evals)) and ys == sorted(ys)
                assert ys[-1] <= info["best"]["y"] or math.isclose(ys[-1], info["best"]["y"])
            n_runs += len(runs)
    assert n_runs == len(with_history)


def test_export_ioh_reads_back_with_iohinspector(store_path, tmp_path):
    iohinspector = pytest.importorskip("iohinspector")
    export.export(store_path, tmp_path / "x")
    dm = iohinspector.DataManager()
    dm.add_folder(str(tmp_path / "x" / "ioh"))
    with Store(store_path) as store:
        frame = store.frame()
    ok = frame[[bool((h or {}).get("evaluations")) for h in frame["history"]]]
    overview = dm.overview.to_pandas()
    assert len(overview) == len(ok)
    assert sorted(overview["best_y"].astype(int)) == sorted(ok["restored"].astype(int))
    data = dm.load(monotonic=True, include_meta_data=True).to_pandas()
    assert data["raw_y"].max() <= ok["restored"].max()


def test_export_rejects_what_is_not_a_store(tmp_path):
    bad = tmp_path / "x.sqlite"
    bad.write_text("not sqlite")
    assert main(["export", "--db", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert main(["export", "--db", str(tmp_path / "none"), "--out", str(tmp_path / "o")]) == 2
