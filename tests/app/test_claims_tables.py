"""The verdicts of every committed ``claims.md`` follow from the tables committed next to it.

Each verdict is recomputed here from the CSV tables alone (``tables/gaps``: per-instance mean
and best gaps and the reference values, from which each algorithm's mean restored per instance
follows), with the rules ``claims.md`` states and ``benchmarks/heldout_protocol.json`` fixed
(the layout as the unit, two-sided Wilcoxon on per-layout differences, Holm), independently of
:mod:`grassland.app.report.claims`, and compared with the verdicts the page shows. On the
``paper`` page also the held-out set's column (``results/heldout/tables``), every admissible
reading's (``results/bench/readings_factorial*.csv``) and claim 1 at matched budgets
(``results/bench/readings_budgets_means.csv``).
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as st

from tests.conftest import ROOT

ALPHA = 0.05
CAMPAIGNS = sorted(p.parent for p in (ROOT / "results").glob("*/claims.md"))
NONCOOPERATIVE = ("ha-pbilm", "ha-pbil", "ha-ils", "ortools-pbilm", "ortools-pbil",
                  "ortools-ils")  # fmt: skip
MRELS_PAIRS = (("chapbilm", "chapbil"), ("ha-pbilm", "ha-pbil"), ("ortools-pbilm", "ortools-pbil"))
EXCEPT = (500, 900)
#: The algorithms each claim is about: without all of them it is "not tested".
NEEDED = {"noncooperative": ("chapbilm", *NONCOOPERATIVE),
          "mrels": tuple(a for pair in MRELS_PAIRS for a in pair),
          "chails": ("chapbilm", "chails"), "paths": ("ortools-dp",),
          "improvement": ("chapbilm", "chapbil", "chails", *NONCOOPERATIVE)}  # fmt: skip
LABELS = {"CHAPBILM": "chapbilm", "CHAPBIL": "chapbil", "CHAILS": "chails",
          "HA-PBILM": "ha-pbilm", "HA-PBIL": "ha-pbil", "HA-ILS": "ha-ils",
          "OR-Tools-PBILM": "ortools-pbilm", "OR-Tools-PBIL": "ortools-pbil",
          "OR-Tools-ILS": "ortools-ils", "coop-DP": "coop-dp", "OR-Tools-DP": "ortools-dp",
          "greedy": "greedy"}  # fmt: skip
Means = dict[tuple[str, str], float]  # (instance, algorithm) -> mean restored


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _side(instance: str) -> int:
    return int(re.search(r"-s(\d+)-", instance).group(1))  # type: ignore[union-attr]


def _layout(instance: str) -> str:
    return re.sub(r"-s\d+-", "-", instance, count=1)


def means_of_gaps(path: Path) -> tuple[Means, Means, dict[str, float]]:
    """(mean, best) restored per (instance, algorithm) and each instance's reference lower
    bound, from a gaps.csv: restored = U (1 - gap / 100), U the reference value's upper end."""
    mean: Means = {}
    best: Means = {}
    lower: dict[str, float] = {}
    for r in _rows(path):
        if r["Instance"] == "mean" or r["mean gap"] in ("", "nan"):
            continue
        nums = [float(x) for x in re.findall(r"[-+0-9.eE]+", r["reference value"])]
        alg = LABELS.get(r["Algorithm"], r["Algorithm"])
        mean[(r["Instance"], alg)] = nums[-1] * (1 - float(r["mean gap"]) / 100)
        best[(r["Instance"], alg)] = nums[-1] * (1 - float(r["best gap"]) / 100)
        lower[r["Instance"]] = nums[0]
    return mean, best, lower


def _per_layout(m: Means, a: str, b: str, sides: list[int]) -> dict[str, tuple[float, float]]:
    acc: dict[str, list[tuple[float, float]]] = {}
    for (inst, alg), v in m.items():
        if alg == a and _side(inst) in sides and (inst, b) in m:
            acc.setdefault(_layout(inst), []).append((v, m[(inst, b)]))
    return {k: (float(np.mean([x for x, _ in v])), float(np.mean([y for _, y in v])))
            for k, v in acc.items()}  # fmt: skip


def _p(pairs: dict[str, tuple[float, float]]) -> float:
    d = np.array([x - y for x, y in pairs.values()])
    nz = d[d != 0]
    if not len(nz):
        return 1.0
    exact = len(nz) <= 25 and len(np.unique(np.abs(nz))) == len(nz)
    return float(st.wilcoxon(nz, method="exact" if exact else "approx").pvalue)


def _holm(ps: list[float]) -> list[float]:
    order = sorted(range(len(ps)), key=lambda i: ps[i])
    out, run = [0.0] * len(ps), 0.0
    for k, i in enumerate(order):
        run = max(run, min(1.0, (len(ps) - k) * ps[i]))
        out[i] = run
    return out


def _combine(vs: list[str]) -> str:
    if vs and all(v == "holds" for v in vs):
        return "holds"
    if vs and all(v == "fails" for v in vs):
        return "fails"
    if vs and all(v in ("holds", "consistent") for v in vs):
        return "consistent"
    return "mixed"


def recompute(m: Means, best: Means | None = None, lower: dict[str, float] | None = None,
              ) -> dict[str, str]:  # fmt: skip
    """Claim key -> verdict, by the page's rules, from per-instance means."""
    from grassland.app import paper_numbers

    algs = {a for _, a in m}
    sides = sorted({_side(i) for i, _ in m})
    comps: list[tuple[str, str, str, list[int]]] = []
    if "chapbilm" in algs:
        comps += [("noncooperative", "chapbilm", r, sides) for r in NONCOOPERATIVE if r in algs]
        comps += [("mrels", a, b, sides) for a, b in MRELS_PAIRS if {a, b} <= algs]
        if "chails" in algs:
            comps.append(("chails", "chapbilm", "chails", [s for s in sides if s not in EXCEPT]))
    ps = [_p(_per_layout(m, a, b, s)) for _, a, b, s in comps]
    verdicts: dict[str, list[str]] = {}
    for (claim, a, b, s), p in zip(comps, _holm(ps), strict=True):
        ahead = []
        for side in s:
            pl = _per_layout(m, a, b, [side])
            ahead.append(np.mean([x - y for x, y in pl.values()]) > 0)
        pl = _per_layout(m, a, b, s)
        d = np.mean([x - y for x, y in pl.values()])
        v = ("fails" if not any(ahead) else "mixed" if not all(ahead)
             else "holds" if p < ALPHA and d > 0 else "consistent")  # fmt: skip
        verdicts.setdefault(claim, []).append(v)
    out = {k: _combine(v) for k, v in verdicts.items()}
    if "chails" in out:
        ex = [s for s in sides if s in EXCEPT]
        pls = [_per_layout(m, "chapbilm", "chails", [s]) for s in ex]
        sig = [p < ALPHA for p in _holm([_p(pl) for pl in pls])]
        if not all(2.0 / 2.0 ** len(pl) < ALPHA for pl in pls):
            e = "consistent"
        else:
            e = "holds" if not any(sig) else "fails" if all(sig) else "mixed"
        out["chails"] = _combine([out["chails"], e])
    if best is not None and lower is not None:
        oks, wins = [], 0
        for side in sides:
            insts = [i for (i, a) in best if a == "ortools-dp" and _side(i) == side]
            w = sum(lower[i] > best[(i, "ortools-dp")] + 1e-9 for i in insts)
            wins += w
            if insts:
                oks.append(2 * w >= len(insts))
        out["paths"] = ("fails" if oks and not wins else "holds" if oks and all(oks)
                        else "mixed")  # fmt: skip
    if "chapbilm" in algs:
        per_rival = []
        for rival, by_side in paper_numbers.IMPROVEMENT.items():
            if rival not in algs:
                continue
            oks = []
            for side, pv in by_side.items():
                insts = [i for (i, a) in m if a == rival and _side(i) == side
                         and (i, "chapbilm") in m]  # fmt: skip
                if not insts:
                    continue
                ma = np.mean([m[(i, "chapbilm")] for i in insts])
                mb = np.mean([m[(i, rival)] for i in insts])
                ov = 100 * (ma - mb) / mb
                oks.append(pv * ov > 0 and 0.5 <= ov / pv <= 2.0)
            per_rival.append("holds" if oks and all(oks) else
                             "fails" if oks and not any(oks) else "mixed")  # fmt: skip
        out["improvement"] = ("holds" if per_rival and all(v == "holds" for v in per_rival)
                              else "fails" if per_rival and all(v == "fails" for v in per_rival)
                              else "mixed")  # fmt: skip
    for k, names in NEEDED.items():
        ran = {a for _, a in best} if k == "paths" and best is not None else algs
        if (k != "paths" or best is not None) and not set(names) <= ran:
            out[k] = "not tested"
    return out


KEYS = ("noncooperative", "mrels", "chails", "paths", "improvement")


def shown(claims_md: str) -> list[list[str]]:
    """The summary table of a claims.md: one list of cells per claim (verdicts unbolded)."""
    rows = []
    for line in claims_md.splitlines():
        if re.match(r"^\| \d +\|", line):
            cells = [re.sub(r"\*\*(.+?)\*\*", r"\1", c.strip())
                     for c in line.strip().strip("|").split("|")]  # fmt: skip
            rows.append(cells)
        elif rows:
            break
    return rows


def _means_csv(path: Path, key: str, value: str) -> Means:
    return {(r["instance"], r["algorithm"]): float(r["mean"]) for r in _rows(path)
            if r[key] == value}  # fmt: skip


@pytest.mark.parametrize("folder", CAMPAIGNS, ids=[p.name for p in CAMPAIGNS])
def test_committed_claims_follow_from_their_tables(folder: Path) -> None:
    rows = shown((folder / "claims.md").read_text())
    assert len(rows) == 5
    mean, best, lower = means_of_gaps(folder / "tables" / "gaps.csv")
    expected = recompute(mean, best, lower)
    assert [r[2] for r in rows] == [expected[k] for k in KEYS]


def test_the_paper_page_shows_the_held_out_readings_and_budgets() -> None:
    text = (ROOT / "results" / "paper" / "claims.md").read_text()
    rows = shown(text)
    head = next(line for line in text.splitlines() if line.startswith("| #"))
    heads = [c.strip() for c in head.strip().strip("|").split("|")]
    col = {h: i for i, h in enumerate(heads)}
    paper_mean, paper_best, paper_lower = means_of_gaps(ROOT / "results/paper/tables/gaps.csv")
    held = ROOT / "results" / "heldout" / "tables" / "gaps.csv"
    if held.is_file():
        h = next(i for name, i in col.items() if name.startswith("held-out"))
        expected = recompute(*means_of_gaps(held))
        assert [r[h] for r in rows] == [expected[k] for k in KEYS]
    info = ROOT / "results" / "bench" / "readings_factorial.csv"
    if info.is_file():
        means = ROOT / "results" / "bench" / "readings_factorial_means.csv"
        admissible = [r["reading"] for r in _rows(info) if r["admissible"] == "True"]
        got = {k: [] for k in KEYS}  # type: dict[str, list[str]]
        for rd in admissible:
            v = recompute(_means_csv(means, "reading", rd), paper_best, paper_lower)
            for k in KEYS:
                got[k].append(v[k])
        r_col = next(i for name, i in col.items() if name.startswith("under the"))
        assert heads[r_col] == f"under the {len(admissible)} admissible readings (`paper`)"
        for row, k in zip(rows, KEYS, strict=True):
            counts = ", ".join(f"{v} {got[k].count(v)}" for v in
                               ("holds", "consistent", "mixed", "fails") if got[k].count(v))
            assert row[r_col] == counts
            assert row[r_col + 1] == ("yes" if len(set(got[k])) == 1 else "no")
    bm = ROOT / "results" / "bench" / "readings_budgets_means.csv"
    if bm.is_file():
        for b in dict.fromkeys(r["budget"] for r in _rows(bm)):
            i = col[f"claim 1 at B = {b}"]
            assert rows[0][i] == recompute(_means_csv(bm, "budget", b))["noncooperative"]
    assert paper_mean


def test_the_paper_campaign_is_committed() -> None:
    assert ROOT / "results" / "paper" in CAMPAIGNS


def test_five_layouts_cannot_hold_and_the_recomputation_notices_a_change() -> None:
    """Not vacuous: on five layouts the best a claim can be is 'consistent' (least p 0.0625),
    and flipping one layout's CHAILS means at 600 turns claim 3 mixed."""
    mean, best, lower = means_of_gaps(ROOT / "results/paper/tables/gaps.csv")
    before = recompute(mean, best, lower)
    assert before["noncooperative"] in ("consistent", "mixed", "fails")
    flipped = dict(mean)
    for inst, alg in mean:
        if alg == "chails" and _side(inst) == 600:
            flipped[(inst, alg)] = mean[(inst, "chapbilm")] + 5.0
    after = recompute(flipped, best, lower)
    assert before["chails"] == "consistent" and after["chails"] == "mixed"


def test_the_page_matches_the_code_that_wrote_it() -> None:
    """The committed pages are what :class:`Claims` writes from the committed tables today."""
    from grassland.app.report.claims import Claims

    for folder in CAMPAIGNS:
        if folder.name not in ("paper", "heldout"):
            continue
        claims = Claims.from_tables(folder, ROOT / "results")
        assert (folder / "claims.md").read_text() == claims.markdown()


def test_a_claim_whose_algorithms_did_not_all_run_is_not_tested() -> None:
    """A campaign of a few algorithms (the paper campaign's tables cut to five of them): the
    claims they cover are judged as the recomputation judges them, the others say "not tested"
    with the algorithms that did not run, and the table and the sections number them alike."""
    import pandas as pd

    from grassland.app.report.claims import Claims

    few = ["CHAPBILM", "CHAILS", "HA-PBILM", "OR-Tools-DP", "greedy"]
    gaps = pd.read_csv(ROOT / "results/paper/tables/gaps.csv", dtype=str, keep_default_na=False)
    gaps = gaps[gaps["Algorithm"].isin(few)]
    page = Claims(frames={"gaps": gaps}, name="few", n_runs=30, campaign_seed=0)
    text = page.markdown()
    rows = shown(text)
    assert [r[0] for r in rows] == ["1", "2", "3", "4", "5"]
    sections = re.findall(r"^## (\d)\. (.*)$", text, flags=re.M)
    assert [n for n, _ in sections] == ["1", "2", "3", "4", "5"]
    for row, (_, title) in zip(rows, sections, strict=True):  # the same claim under one number
        assert title.split(" (")[0].split(" percentages")[0] in row[1].replace("Its", "The")
    kept = {k: v for k, v in means_of_gaps(ROOT / "results/paper/tables/gaps.csv")[0].items()
            if k[1] in {LABELS[a] for a in few}}  # fmt: skip
    _, best, lower = means_of_gaps(ROOT / "results/paper/tables/gaps.csv")
    best = {k: v for k, v in best.items() if k in kept}
    expected = recompute(kept, best, lower)
    assert expected["chails"] != "not tested" and expected["paths"] != "not tested"
    assert [r[2].split(" (")[0] for r in rows] == [expected[k] for k in KEYS]
    assert rows[0][2] == ("not tested (HA-PBIL, HA-ILS, OR-Tools-PBILM, OR-Tools-PBIL, "
                          "OR-Tools-ILS did not run)")  # fmt: skip
    assert rows[1][2] == ("not tested (CHAPBIL, HA-PBIL, OR-Tools-PBILM, OR-Tools-PBIL did not "
                          "run)")  # fmt: skip
    assert rows[4][2].startswith("not tested (CHAPBIL, HA-PBIL, HA-ILS")
    assert page.verdicts["noncooperative"] == "not tested"
    # what could be compared is shown, without a verdict on the claim
    assert "CHAPBILM vs HA-PBILM: " in text and "Verdict: **not tested**: HA-PBIL, " in text
    nothing = Claims(frames={}, name="none").markdown()
    assert [r[2].split(" (")[0] for r in shown(nothing)] == ["not tested"] * 5
