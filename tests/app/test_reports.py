"""Tables and figures on hand-made runs whose statistics are checked by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from grassland.app import figures, paper_numbers
from grassland.app.records import RunRecord, to_csv
from grassland.app.report import load as rload
from grassland.app.report import render, tables
from grassland.app.report.load import Campaign
from grassland.app.report.readme import README_BEGIN, README_END, embed_in_readme
from grassland.core.errors import InputError
from grassland.core.generator import generate
from grassland.core.tours import nearest_neighbour_tour


def _campaign(insts, rows, refs, algs=("chapbilm", "ha-pbilm")) -> Campaign:
    return Campaign("t", pd.DataFrame(rows), list(insts), refs, list(algs))


@pytest.fixture()
def setup():
    a = generate(500, 5, 1, "t")
    b = generate(600, 5, 2, "t")
    rows = []

    def add(inst, alg, seed, restored, feasible=True, status="ok", hist=None):
        tour = inst.tour_to_ids(nearest_neighbour_tour(inst))
        sigma = [1] * (inst.n - 1) + [restored - inst.n + 1]
        rows.append({
            "instance": inst.name, "algorithm": alg, "seed": seed, "status": status,
            "restored": restored, "feasible": feasible, "energy": 1.0, "runtime_s": 0.5,
            "tour": tour, "sigma": sigma, "history": hist, "params_key": "k",
        })  # fmt: skip

    add(a, "chapbilm", 1, 10, hist={"generations": [8, 10], "evaluations": [[5, 8], [50, 10]]})
    add(a, "chapbilm", 2, 8, hist={"generations": [8], "evaluations": [[5, 8]]})
    add(a, "ha-pbilm", 1, 8)
    add(a, "ha-pbilm", 2, 9, feasible=False)  # scores 0
    add(a, "ha-pbilm", 3, 0, status="error")  # left out of statistics
    add(b, "chapbilm", 1, 12)
    add(b, "ha-pbilm", 1, 6)
    refs = pd.DataFrame(
        {"status": ["optimal"], "restored": [10.0], "upper_bound": [10.0], "tour": [[]],
         "sigma": [[]]}, index=pd.Index([a.name], name="instance"),
    )  # fmt: skip
    return [a, b], rows, refs


def test_scores_zero_for_infeasible_and_drop_errors(setup):
    c = _campaign(*setup)
    assert len(c.scored) == 6
    assert sorted(c.scored[c.scored["algorithm"] == "ha-pbilm"]["score"]) == [0, 6, 8]


def test_solution_table_statistics(setup):
    t = tables.solution_table(_campaign(*setup))
    r = t.frame.loc[("500x500", "ours")]
    assert r[("CHAPBILM", "Best")] == 10 and r[("CHAPBILM", "Avg")] == 9
    assert r[("CHAPBILM", "SD")] == pytest.approx(np.std([10, 8], ddof=1))
    assert r[("HA-PBILM", "Avg")] == 4  # (8 + 0) / 2
    assert ("500x500", "paper") not in t.frame.index  # N = 5: the paper reports no such rows


def test_improvement_table(setup):
    t = tables.improvement_table(_campaign(*setup))
    assert t is not None
    assert t.frame.loc[("500x500", "ours"), "HA-PBILM"] == pytest.approx(100 * (9 - 4) / 4)
    assert t.frame.loc[("600x600", "ours"), "HA-PBILM"] == pytest.approx(100.0)


def test_gaps_are_fractions_and_the_table_shows_percent(setup):
    insts, rows, refs = setup
    c = _campaign(*setup)
    a, b = insts[0].name, insts[1].name
    g = c.gaps
    ga = g[(g["instance"] == a) & (g["algorithm"] == "chapbilm")]["gap"]
    assert sorted(ga) == [0.0, 0.2]
    gb = g[(g["instance"] == b) & (g["algorithm"] == "ha-pbilm")]["gap"]
    assert list(gb) == [0.5]  # best known 12 stands in for the missing reference
    t = tables.gap_table(c)
    row = t.frame.loc[("500x500", a)]
    assert row[("reference", "status")] == "optimal"
    assert row[("CHAPBILM", "best gap")] == 0 and row[("CHAPBILM", "mean gap")] == 0.1
    assert render.shown(t).loc[("500x500", a), ("CHAPBILM", "mean gap")] == 10.0
    md = render.to_markdown(t)  # one table per metric, mean gap first; the best of a row bold
    assert md.index(": mean gap") < md.index(": best gap")
    line = next(x for x in md.splitlines() if x.startswith("| 500x500") and a in x)
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[-2:] == ["**10**", "60"]  # HA-PBILM: (20 + 100) / 2
    assert t.frame.loc[("600x600", b), ("reference", "status")] == "best known"
    assert ("all", "mean") in t.frame.index


def test_percent_rounding_hides_float_noise():
    assert render.percent(0.2) == 20.0
    assert render.percent((55 - 44) / 55) == 20.0  # 100 * 0.19999999999999998 is not 20.0
    assert render.percent(1 / 3) == pytest.approx(100 / 3, rel=1e-11)
    assert render.percent("x") == "x"


def test_paths_table_and_plans_are_computed_once(setup, monkeypatch):
    c = _campaign(*setup)
    from grassland.app.report import plans

    calls = []
    real = plans.scenario_plans
    monkeypatch.setattr(plans, "scenario_plans", lambda *a: calls.append(1) or real(*a))
    t = tables.paths_table(c)
    assert set(c.plans) == {"500x500", "600x600"}
    assert c.plans["600x600"].optimal.sigma[-1] == 12 - 4
    assert t.frame.loc[("500x500", "shortest"), "path"].startswith("0 → ")
    c.plans  # noqa: B018 - the figures read the same plans
    assert len(calls) == 1


def test_writers(setup, tmp_path):
    ts = tables.build_tables(_campaign(*setup))
    assert [t.name for t in ts][:6] == ["summary", "solution_results", "local_search",
                                        "improvement", "paths", "gaps"]  # fmt: skip
    assert ts[-1].name == "timings" and "mean runtime s" not in ts[0].frame.columns
    t = ts[1]
    tex = render.to_latex(t)  # the paper-shaped wide table: LaTeX only
    for token in (r"\toprule", r"\midrule", r"\bottomrule", r"\multicolumn{3}{c}{CHAPBILM}",
                  r"\cmidrule(lr){3-5}", r"\textbf{10}"):  # fmt: skip
        assert token in tex
    assert "%" not in tex.replace(r"\%", "")
    md = render.to_markdown(t)  # one metric per table, the best of each row bold
    assert [line for line in md.splitlines() if line.startswith("### ")] == [
        "### Solution results per scenario: Best", "### Solution results per scenario: Avg",
        "### Solution results per scenario: SD"]  # fmt: skip
    assert "| Scenario   | Source   |   CHAPBILM |   HA-PBILM |" in md
    assert "| 500x500    | ours     |     **10** |          8 |" in md
    paths = render.write_table(t, tmp_path)
    back = pd.read_csv(paths[1])  # long format: a row per scenario and algorithm
    assert list(back.columns) == ["Scenario", "Source", "Algorithm", "Best", "Avg", "SD"]
    assert back[(back["Scenario"] == "500x500") & (back["Algorithm"] == "HA-PBILM")][
        "Avg"].item() == 4


def test_wide_latex_is_fitted_to_the_page():
    frame = pd.DataFrame([[1.0] * 12], columns=pd.MultiIndex.from_product(
        [["A", "B", "C", "D"], ["Best", "Avg", "SD"]]), index=pd.Index(["s"], name="x"))
    narrow = tables.Table("n", "n", frame.iloc[:, :6], metrics=("Best", "Avg", "SD"))
    wide = tables.Table("w", "w", pd.concat([frame, frame.rename(columns=lambda c: c + "2",
                                                                 level=0)], axis=1),
                        metrics=("Best", "Avg", "SD"))  # fmt: skip
    assert r"\resizebox" not in render.to_latex(narrow)
    tex = render.to_latex(wide)
    assert r"\begin{sidewaystable}" in tex and r"\resizebox{\textwidth}{!}{%" in tex


def test_bold_marks_every_tie_as_printed():
    frame = pd.DataFrame({"A": [1.004, 2.0], "B": [1.0, 3.0], "C": [0.5, float("nan")]},
                         index=pd.Index(["r1", "r2"], name="row"))  # fmt: skip
    t = tables.Table("b", "b", frame, better="max", compare=("A", "B", "C"))
    md = render.to_markdown(t)
    assert "| r1    | **1.00** | **1** | 0.50 |" in md  # 1.004 and 1: equal to 2 decimals
    assert "| r2    |        2 | **3** |    – |" in md


def test_paper_rows_appear_for_n15():
    inst = generate(500, 15, 1, "paper")
    tour = inst.tour_to_ids(nearest_neighbour_tour(inst))
    rows = [{"instance": inst.name, "algorithm": "chapbilm", "seed": 1, "status": "ok",
             "restored": 30, "feasible": True, "energy": 1.0, "runtime_s": 1.0, "tour": tour,
             "sigma": [2] * 15}]  # fmt: skip
    t = tables.solution_table(_campaign([inst], rows, rload.load_references(Path("/none")),
                                        ["chapbilm"]))  # fmt: skip
    assert tuple(t.frame.loc[("500x500", "paper")]) == paper_numbers.RESULTS["chapbilm"][500]
    assert any("paper" in n for n in t.notes)


def test_paper_numbers_are_consistent():
    for shortest, optimal in paper_numbers.PATHS.values():
        assert sorted(shortest) == sorted(optimal) == list(range(1, 16))
    for alg, by_side in paper_numbers.RESULTS.items():
        assert set(by_side) == set(paper_numbers.SIDES), alg
        assert all(best >= avg for best, avg, _ in by_side.values())
    # the paper's improvement is computed from unrounded averages: it agrees with the rounded
    # ones to within the rounding (here CHAPBILM 35 vs HA-PBILM 30 at 500: 16.7 % vs 17.02 %)
    for alg, pct_by_side in paper_numbers.IMPROVEMENT.items():
        for side, pct in pct_by_side.items():
            a = paper_numbers.RESULTS["chapbilm"][side][1]
            b = paper_numbers.RESULTS[alg][side][1]
            assert abs(100 * (a - b) / b - pct) < 100 * 1.0 / (b - 0.5) + 1e-9, (alg, side)


def test_load_references(tmp_path):
    def ref(name, status, restored, upper, tour, sigma):
        return RunRecord(instance=name, algorithm="exact", seed=0, params_key="k",
                         restored=restored, feasible=True, exact_status=status,
                         upper_bound=upper, tour=tour, sigma=sigma)  # fmt: skip

    d = tmp_path / "exact"
    d.mkdir()
    (d / "n5.csv").write_text(to_csv([ref("x", "time_limit", 9, 12, [1, 2], [4, 5]),
                                      ref("y", "optimal", 7, 7, [2, 1], [3, 4])]))  # fmt: skip
    (d / "n5b.csv").write_text(to_csv([ref("x", "optimal", 10, 10, [2, 1], [5, 5])]))
    refs = rload.load_references(d)
    assert refs.loc["x", "status"] == "optimal" and refs.loc["x", "restored"] == 10
    assert refs.loc["y", "tour"] == [2, 1] and refs.loc["y", "sigma"] == [3, 4]
    assert len(rload.load_references(tmp_path / "missing")) == 0
    (d / "junk.csv").write_text("a,b\n1,2\n")  # not silently skipped: refused by name
    with pytest.raises(InputError, match="junk.csv"):
        rload.load_references(d)


def test_mean_curves():
    g = figures.mean_curve_generations([{"generations": [1, 3, 2]}, {"generations": [2]}])
    assert list(g) == [1.5, 2.5, 2.5]  # best-so-far, the short run padded with its last best
    x, y = figures.mean_curve_evaluations(
        [{"evaluations": [[1, 1], [10, 4]]}, {"evaluations": [[1, 3]]}], points=10
    )
    assert x[0] == 1 and x[-1] == 10
    assert y[0] == 2 and y[-1] == 3.5


def test_figures_are_written(setup, tmp_path):
    out = figures.write_all(_campaign(*setup), tmp_path)
    names = sorted(p.name for p in out)
    assert len(names) == 10 and all(p.stat().st_size > 1000 for p in out)
    assert {"performance_profile.pdf", "paths.png", "critical_difference.png"} <= set(names)


def test_embed_in_readme_replaces_only_the_marked_block(tmp_path: Path) -> None:
    results = tmp_path / "results"
    (results / "small-n8").mkdir(parents=True)
    (results / "small-n8" / "README.md").write_text(
        "## Campaign `small-n8`\n\nheadline [tables/](tables/).\n\n### Summary per algorithm\n\n"
        "| a |\n|---|\n| 1 |\n\n### Other\n\nnot shown\n"
    )
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n\n{README_BEGIN}\nold\n{README_END}\n\ntail\n")
    assert embed_in_readme(readme, results)
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("\ntail\n") and "old" not in text
    assert "#### Summary per algorithm" in text and "| 1 |" in text
    assert "not shown" not in text and "[tables/](results/small-n8/tables/)" in text
    plain = tmp_path / "PLAIN.md"
    plain.write_text("no markers\n")
    assert not embed_in_readme(plain, results) and plain.read_text() == "no markers\n"


def test_the_chails_exception_has_one_value():
    """report/load.py reads CHAILS_EXCEPT from paper_numbers.py (below the claims); the claims'
    own copy must say the same until it imports that one."""
    from grassland.app import paper_numbers
    from grassland.app.report import claims

    assert claims.CHAILS_EXCEPT == paper_numbers.CHAILS_EXCEPT == (500, 900)


def _dp_runs(inst, tie_energy=None):
    """A campaign's OR-Tools runs on ``inst``: ``ortools-pbilm`` with the solver's tour (sigma 1)
    and ``ortools-dp`` with the better direction's exact plan and both directions' totals, as
    baselines/noncooperative.py stores them."""
    from grassland.core.allocation import exact_allocation
    from grassland.core.evaluator import evaluate

    tour = nearest_neighbour_tour(inst)
    fwd, rev = exact_allocation(inst, tour), exact_allocation(inst, tour[::-1].copy())
    keep_rev = rev.restored > fwd.restored or (rev.restored == fwd.restored
                                               and rev.energy < fwd.energy)  # fmt: skip
    kept, plan = (("reverse", tour[::-1].copy()), rev) if keep_rev else (("solver", tour), fwd)
    ev = evaluate(inst, kept[1], plan.sigma)
    ones = evaluate(inst, tour, np.ones(inst.n, dtype=np.int64))
    base = {"instance": inst.name, "seed": 1, "status": "ok", "runtime_s": 0.1, "params_key": "k",
            "params": {"time_limit": None}}  # fmt: skip
    return [
        {**base, "algorithm": "ortools-pbilm", "restored": ones.restored, "feasible": True,
         "energy": ones.total, "tour": inst.tour_to_ids(tour), "sigma": [1] * inst.n,
         "stats": {"allocation": "pbilm"}},
        {**base, "algorithm": "ortools-dp", "restored": ev.restored, "feasible": True,
         "energy": ev.total, "tour": inst.tour_to_ids(kept[1]), "sigma": plan.sigma.tolist(),
         "stats": {"allocation": "dp", "direction": kept[0],
                   "restored_solver_direction": fwd.restored,
                   "restored_reverse_direction": rev.restored}},
    ], (fwd, rev, keep_rev)  # fmt: skip


def test_the_shortest_plan_is_read_from_the_stored_exact_run(monkeypatch):
    """The paths table's shortest plan is the plan ortools-dp stored (no exact allocation is
    solved in the report) and equals the one the report solves without it."""
    from grassland.app.report import plans

    empty = pd.DataFrame(columns=["status", "tour", "sigma"])
    for seed in range(1, 9):
        inst = generate(500, 7, seed, "t")
        rows, (fwd, rev, keep_rev) = _dp_runs(inst)
        if keep_rev and rev.restored == fwd.restored:
            continue  # the tie: the next test
        c = Campaign("t", pd.DataFrame(rows), [inst], empty, ["ortools-pbilm", "ortools-dp"])
        alone = Campaign("t", pd.DataFrame(rows[:1]), [inst], empty, ["ortools-pbilm"])
        solved = alone.plans["500x500"].shortest
        with monkeypatch.context() as m:
            m.setattr(plans, "exact_allocation", lambda *a: pytest.fail("solved in the report"))
            read = c.plans["500x500"].shortest
        assert read == solved
        assert read.source == "OR-Tools-PBILM tour, exact allocation, better direction"
        assert read.restored == max(fwd.restored, rev.restored)


def test_a_tie_the_run_broke_the_other_way_is_solved_in_the_report(monkeypatch):
    """ortools-dp keeps the reverse on equal totals when its energy is lower; the report keeps
    the tour as found, whose sigma no run stored: solved (both directions) in the report."""
    from grassland.app.report import plans
    from grassland.core.evaluator import evaluate

    inst = generate(500, 7, 1, "t")
    rows, (_, rev, _) = _dp_runs(inst)
    back = rows[0]["tour"][::-1]
    ev = evaluate(inst, inst.tour_from_ids(back), rev.sigma)
    # the reverse of the pbilm tour kept, its total claimed equal to the solver direction's
    rows[1].update(tour=back, sigma=rev.sigma.tolist(), restored=ev.restored, energy=ev.total,
                   stats={"allocation": "dp", "direction": "reverse",
                          "restored_solver_direction": ev.restored,
                          "restored_reverse_direction": ev.restored})  # fmt: skip
    empty = pd.DataFrame(columns=["status", "tour", "sigma"])
    calls = []
    real = plans.exact_allocation
    monkeypatch.setattr(plans, "exact_allocation", lambda *a: calls.append(1) or real(*a))
    c = Campaign("t", pd.DataFrame(rows), [inst], empty, ["ortools-pbilm", "ortools-dp"])
    assert c.plans["500x500"].shortest is not None
    assert len(calls) == 2
    rows[1]["stats"]["restored_solver_direction"] = ev.restored - 1  # the reverse is better
    calls.clear()
    c = Campaign("t", pd.DataFrame(rows), [inst], empty, ["ortools-pbilm", "ortools-dp"])
    assert c.plans["500x500"].shortest.ids == back and calls == []


def test_the_report_modules_load_in_any_order():
    """The figures import report/load.py, which runs report/__init__.py: the package imports
    only report/load.py (no figure, no writer), so a figure module imported first loads, and
    the writers after it (before the writers moved out of it, this order failed)."""
    import subprocess
    import sys

    from grassland.app import report

    source = Path(report.__file__).read_text()
    imported = {line.split()[1] for line in source.splitlines()
                if line.startswith(("from grassland", "import grassland"))}  # fmt: skip
    assert imported == {"grassland.app.report.load"}
    code = "import grassland.app.figures, grassland.app.report.write; print('ok')"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
