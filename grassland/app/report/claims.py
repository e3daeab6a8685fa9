"""``claims.md``: each finding of the paper, its numbers, ours, and a verdict derived by code.

The verdicts are computed from the campaign's tables (``tables/gaps``, whose per-instance mean
gaps and reference values give each algorithm's mean restored per instance; ``tables/paths``;
``tables/summary``), never typed in, with the **layout as the unit of inference** (issue 24): the
generator draws a layout from its seed and scales it by the side, so the runs of one instance,
and the six scalings of one seed, are not independent evidence.

- per layout and comparison A vs B: ``d`` = the mean over the layout's instances (in the scenarios
  the claim concerns) of A's mean restored minus B's; two-sided Wilcoxon signed-rank test on the
  per-layout ``d`` (:func:`grassland.app.report.stats.wilcoxon`), Holm over the joint tests of
  claims 1-3; a 95 % bootstrap interval over layouts of the improvement %;
- "A beats B" *holds* when A is ahead (mean over layouts) in every scenario concerned and the
  joint test is significant at 0.05 after Holm; *consistent* when ahead everywhere but not
  significant (five layouts can give at best p = 0.0625, so nothing on five layouts can hold);
  *fails* when ahead in none; *mixed* otherwise. Several comparisons: all hold -> holds, all fail
  -> fails, all hold or consistent -> consistent, else mixed;
- claim 3's exception (500 and 900: comparable) is tested too: holds when no layout test there is
  significant (Holm over the two), fails when both are, consistent when too few layouts;
- the best path is not the shortest: per instance, the reference (optimum, else the best plan
  found: a lower bound on it) restores more than OR-Tools-DP (the shortest tour, its best
  allocation); holds when so on at least half the layouts of every scenario;
- the improvement percentages: per rival, ours within a factor 2 of the paper's (same sign) in
  every scenario / in none / in some (descriptive).

The rules were fixed before the held-out set was run: ``benchmarks/heldout_protocol.json``.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tabulate import tabulate

from grassland.app import paper_numbers
from grassland.app.paper_numbers import CHAILS_EXCEPT  # section 5.2's exception (500, 900)
from grassland.app.report.names import (
    LABELS,
    LOCAL_SEARCH_PAIRS,
    PAPER_NONCOOPERATIVE,
    label,
    ordered,
)
from grassland.app.report.render import to_csv
from grassland.app.report.stats import (
    ALPHA,
    beats_verdict,
    bootstrap_improvement,
    combine_verdicts,
    exception_verdict,
    holm,
    layout_of,
    least_p,
    wilcoxon,
)
from grassland.app.report.tables import gap_table, paths_table, summary_table

#: Factor within which our improvement must lie of the paper's for claim 5.
FACTOR = 2.0
#: The claims, as the summary tables name them.
CLAIM_NAMES = {
    "noncooperative": "CHAPBILM beats each noncooperative variant in every scenario",
    "mrels": "MRELS improves PBIL",
    "chails": "CHAPBILM beats CHAILS except at 500 and 900",
    "paths": "The best path is not the shortest",
    "improvement": "Its improvement percentages (sizes within a factor 2)",
}
CLAIM_KEYS = tuple(CLAIM_NAMES)
#: The claims as the sections of ``claims.md`` title them (numbered 1-5 as in the table).
SECTION_TITLES = {
    "noncooperative": CLAIM_NAMES["noncooperative"],
    "mrels": CLAIM_NAMES["mrels"],
    "chails": CLAIM_NAMES["chails"],
    "paths": CLAIM_NAMES["paths"],
    "improvement": "The improvement percentages (the paper's Table 6)",
}
#: Verdicts from the strongest to the weakest, then the verdict of a claim whose algorithms did
#: not all run in the campaign.
NOT_TESTED = "not tested"
VERDICTS = ("holds", "consistent", "mixed", "fails", NOT_TESTED)
_NAME_OF = {v: k for k, v in LABELS.items()}
#: The repository's results folder (the bench tables and the held-out campaign beside `paper`).
RESULTS = Path(__file__).resolve().parents[3] / "results"


def needed(claim: str) -> tuple[str, ...]:
    """The algorithms claim ``claim`` is about: a claim is tested only when all of them ran."""
    if claim == "noncooperative":
        return ("chapbilm", *PAPER_NONCOOPERATIVE)
    if claim == "mrels":
        return tuple(a for pair in LOCAL_SEARCH_PAIRS for a in pair)
    if claim == "chails":
        return ("chapbilm", "chails")
    if claim == "paths":
        return ("ortools-dp",)
    return ("chapbilm", *paper_numbers.IMPROVEMENT)


def combine(verdicts: Sequence[str]) -> str:
    """``holds`` if all hold, ``fails`` if all fail, ``consistent`` if all hold or are
    consistent, else ``mixed`` (``mixed`` when empty)."""
    return combine_verdicts(verdicts)


def tally(oks: Sequence[bool]) -> str:
    """``holds`` if every check passed, ``fails`` if none did, else ``mixed`` (``mixed`` when
    there is no check)."""
    if oks and all(oks):
        return "holds"
    if oks and not any(oks):
        return "fails"
    return "mixed"


def _md(rows: list[list[str]], headers: list[str]) -> str:
    return tabulate(rows, headers=headers, tablefmt="pipe", disable_numparse=True)


def _pct(v: float | None) -> str:
    return "–" if v is None or not np.isfinite(v) else f"{v:+.1f}"


def _range(values: Sequence[float | None]) -> str:
    vals = [float(v) for v in values if v is not None and np.isfinite(v)]
    return "–" if not vals else f"{min(vals):+.1f} to {max(vals):+.1f}"


def _p(v: float) -> str:
    return "–" if not np.isfinite(v) else f"{v:.2g}"


def _cell(j: Judgement, claim: str) -> str:
    """A claim's verdict in a summary table; a claim not tested names what did not run."""
    v = j.verdicts.get(claim)
    if v is None:
        return "–"
    if v == NOT_TESTED:
        return f"**{v}** ({', '.join(label(a) for a in j.missing.get(claim, []))} did not run)"
    return f"**{v}**"


# --- the inputs: per-instance means from the tables -------------------------------------------


def _read_csv(text: str) -> pd.DataFrame:
    return pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)


def _upper(value: str) -> float:
    """The upper bound U of a ``reference value`` cell (``31`` or ``[30, 32]``)."""
    nums = re.findall(r"[-+0-9.eE]+", value)
    return float(nums[-1]) if nums else np.nan


def _lower(value: str) -> float:
    nums = re.findall(r"[-+0-9.eE]+", value)
    return float(nums[0]) if nums else np.nan


def means_from_gaps(gaps: pd.DataFrame) -> pd.DataFrame:
    """Each algorithm's mean (and best) restored per instance from ``tables/gaps`` (CSV, gaps in
    percent of the reference's upper bound U): ``U (1 - gap / 100)``. Columns ``instance``,
    ``side``, ``layout``, ``algorithm``, ``mean``, ``best``, ``lower`` (the reference's lower
    bound: the optimum, or the best plan known)."""
    g = gaps[gaps["Instance"] != "mean"]
    rows = []
    for r in g.to_dict("records"):
        u = _upper(str(r["reference value"]))
        if r["mean gap"] in ("", "nan"):
            continue
        rows.append({
            "instance": r["Instance"], "side": int(str(r["Scenario"]).split("x")[0]),
            "layout": layout_of(str(r["Instance"])),
            "algorithm": _NAME_OF.get(str(r["Algorithm"]), str(r["Algorithm"])),
            "mean": u * (1.0 - float(r["mean gap"]) / 100.0),
            "best": u * (1.0 - float(r["best gap"]) / 100.0),
            "lower": _lower(str(r["reference value"])),
        })  # fmt: skip
    return pd.DataFrame(rows, columns=["instance", "side", "layout", "algorithm", "mean", "best",
                                       "lower"])  # fmt: skip


# --- judging ------------------------------------------------------------------------------------


@dataclass
class Comparison:
    """One 'A beats B' over some scenarios, judged with the layout as unit."""

    claim: str
    a: str
    b: str
    sides: list[int]
    ahead: dict[int, bool]  # per scenario: A's mean over layouts ahead of B's
    improvement: dict[int, float]  # per scenario: 100 (mean A - mean B) / mean B
    layouts: int = 0
    mean_d: float = np.nan
    p: float = 1.0
    p_holm: float = 1.0
    ci: tuple[float, float] = (np.nan, np.nan)
    pooled: float = np.nan  # improvement % over all layouts of the scope
    verdict: str = "mixed"


@dataclass
class Judgement:
    """Every verdict on one set of per-instance means (one campaign, reading or budget)."""

    sides: list[int]
    comparisons: list[Comparison] = field(default_factory=list)
    exception: dict[int, dict[str, float]] = field(default_factory=dict)
    exception_verdict: str = "mixed"
    paths: dict[int, tuple[int, int]] = field(default_factory=dict)  # side -> (not shortest, n)
    sizes: dict[str, dict[int, tuple[float, float, bool]]] = field(default_factory=dict)
    verdicts: dict[str, str] = field(default_factory=dict)
    missing: dict[str, list[str]] = field(default_factory=dict)  # claim -> algorithms not run
    layouts: int = 0

    def of(self, claim: str) -> list[Comparison]:
        return [c for c in self.comparisons if c.claim == claim]


def _wide(means: pd.DataFrame) -> pd.DataFrame:
    """Means as one row per instance (index ``layout``, ``instance``, ``side``), one column per
    algorithm: pivoted once per judgement."""
    return means.pivot_table(index=["layout", "instance", "side"], columns="algorithm",
                             values="mean")  # fmt: skip


def _pairs(wide: pd.DataFrame, a: str, b: str, sides: Sequence[int]) -> pd.DataFrame:
    """Per layout, over its instances in ``sides`` that both ran: mean of ``a``, of ``b``, and
    ``d`` (as :func:`grassland.app.report.stats.layout_differences`)."""
    if a not in wide.columns or b not in wide.columns:
        return pd.DataFrame(columns=["a", "b", "d"])
    sub = wide[wide.index.get_level_values("side").isin([int(s) for s in sides])][[a, b]]
    per = sub.dropna().groupby(level="layout").mean()
    per.columns = ["a", "b"]
    per["d"] = per["a"] - per["b"]
    return per


def _improvement(wide: pd.DataFrame, a: str, b: str, side: int) -> float:
    if a not in wide.columns or b not in wide.columns:
        return np.nan
    pair = wide[wide.index.get_level_values("side") == side][[a, b]].dropna()
    mb = float(pair[b].mean()) if len(pair) else np.nan
    return 100.0 * (float(pair[a].mean()) - mb) / mb if mb and np.isfinite(mb) else np.nan


def _compare(wide: pd.DataFrame, claim: str, a: str, b: str, sides: Sequence[int],
             intervals: bool = True) -> Comparison:  # fmt: skip
    ahead, imp = {}, {}
    for s in sides:
        d = _pairs(wide, a, b, [s])
        if len(d):
            ahead[s] = float(d["d"].mean()) > 0
            imp[s] = _improvement(wide, a, b, s)
    c = Comparison(claim, a, b, list(sides), ahead, imp)
    joint = _pairs(wide, a, b, sides)
    if len(joint):
        t = wilcoxon(joint["a"].to_numpy(), joint["b"].to_numpy())
        c.layouts, c.mean_d, c.p = len(joint), float(joint["d"].mean()), float(t["p"])
        if intervals:
            c.ci = bootstrap_improvement(joint["a"].to_numpy(), joint["b"].to_numpy())
        sb = float(joint["b"].sum())
        c.pooled = 100.0 * (float(joint["a"].sum()) - sb) / sb if sb > 0 else np.nan
    return c


def judge(means: pd.DataFrame, paths_from: pd.DataFrame | None = None,
          intervals: bool = True) -> Judgement:  # fmt: skip
    """The verdicts of claims 1-5 on per-instance means (columns ``instance``, ``side``,
    ``layout``, ``algorithm``, ``mean``; for claim 4 also ``best`` and ``lower``, from
    ``paths_from`` when given, else from ``means``); ``intervals``: the bootstrap intervals
    (not needed for a verdict)."""
    sides = [int(s) for s in sorted(means["side"].unique())]
    j = Judgement(sides, layouts=int(means["layout"].nunique()))
    algs = set(means["algorithm"])
    wide = _wide(means)
    if "chapbilm" in algs:
        for r in PAPER_NONCOOPERATIVE:
            if r in algs:
                j.comparisons.append(_compare(wide, "noncooperative", "chapbilm", r, sides,
                                                   intervals))  # fmt: skip
        for with_m, without in LOCAL_SEARCH_PAIRS:
            if {with_m, without} <= algs:
                j.comparisons.append(_compare(wide, "mrels", with_m, without, sides, intervals))
        claimed = [s for s in sides if s not in CHAILS_EXCEPT]
        if "chails" in algs and claimed:
            j.comparisons.append(_compare(wide, "chails", "chapbilm", "chails", claimed,
                                             intervals))  # fmt: skip
    if j.comparisons:
        adj = holm([c.p for c in j.comparisons])
        for c, p in zip(j.comparisons, adj, strict=True):
            c.p_holm = float(p)
            sig = c.p_holm < ALPHA and c.mean_d > 0
            c.verdict = beats_verdict([c.ahead[s] for s in c.sides if s in c.ahead]
                                      if len(c.ahead) == len(c.sides) else [], sig)  # fmt: skip
        j.verdicts["noncooperative"] = combine([c.verdict for c in j.of("noncooperative")])
        j.verdicts["mrels"] = combine([c.verdict for c in j.of("mrels")])
    if "chapbilm" in algs and "chails" in algs:
        _exception(j, wide)
        main = [c.verdict for c in j.of("chails")]
        j.verdicts["chails"] = combine([*main, j.exception_verdict]) if main else "mixed"
    frame = paths_from if paths_from is not None else means
    j.verdicts["paths"] = _paths(j, frame)
    if "chapbilm" in algs:
        j.verdicts["improvement"] = _sizes(j, wide)
    ran = {k: set(frame["algorithm"]) if k == "paths" else algs for k in CLAIM_KEYS}
    for k in CLAIM_KEYS:  # a claim whose algorithms did not all run is not tested
        gone = [a for a in needed(k) if a not in ran[k]]
        if gone:
            j.missing[k] = ordered(gone)
            j.verdicts[k] = NOT_TESTED
    j.verdicts = {k: j.verdicts[k] for k in CLAIM_KEYS}
    return j


def untested(j: Judgement) -> Judgement:
    """``j`` with every claim not tested, for want of every algorithm (no run was scored)."""
    for k in CLAIM_KEYS:
        j.missing[k] = ordered(list(needed(k)))
        j.verdicts[k] = NOT_TESTED
    return j


def _exception(j: Judgement, wide: pd.DataFrame) -> None:
    rows = {}
    for s in [s for s in j.sides if s in CHAILS_EXCEPT]:
        d = _pairs(wide, "chapbilm", "chails", [s])
        if not len(d):
            continue
        t = wilcoxon(d["a"].to_numpy(), d["b"].to_numpy())
        rows[s] = {"layouts": float(len(d)), "mean d": float(d["d"].mean()), "p": float(t["p"]),
                   "improvement": _improvement(wide, "chapbilm", "chails", s)}  # fmt: skip
    if rows:
        adj = holm([r["p"] for r in rows.values()])
        for r, p in zip(rows.values(), adj, strict=True):
            r["p Holm"] = float(p)
        testable = all(least_p(int(r["layouts"])) < ALPHA for r in rows.values())
        j.exception_verdict = exception_verdict(
            [r["p Holm"] < ALPHA for r in rows.values()], testable)
    j.exception = rows


def _paths(j: Judgement, frame: pd.DataFrame) -> str:
    if not {"best", "lower"} <= set(frame.columns):
        return "mixed"
    odp = frame[frame["algorithm"] == "ortools-dp"].set_index("instance")
    if not len(odp):
        return "mixed"
    oks = []
    for s in j.sides:
        sub = odp[odp["side"] == s]
        if not len(sub):
            continue
        wins = int((sub["lower"] > sub["best"] + 1e-9).sum())
        j.paths[s] = (wins, len(sub))
        oks.append(2 * wins >= len(sub))
    if oks and not any(w for w, _ in j.paths.values()):
        return "fails"
    return "holds" if oks and all(oks) else "mixed"


def _sizes(j: Judgement, wide: pd.DataFrame) -> str:
    verdicts = []
    for r in [a for a in ordered(list(wide.columns)) if a in paper_numbers.IMPROVEMENT]:
        cells, ok = {}, []
        for s in j.sides:
            pv, ov = paper_numbers.IMPROVEMENT[r].get(s), _improvement(wide, "chapbilm", r, s)
            if pv is None or not np.isfinite(ov):
                continue
            within = pv * ov > 0 and 1 / FACTOR <= ov / pv <= FACTOR
            ok.append(within)
            cells[s] = (pv, ov, within)
        j.sizes[r] = cells
        verdicts.append(tally(ok))
    return combine(verdicts)


# --- the extras of the `paper` page: readings, budgets, the held-out set ------------------------


def _csv(path: Path) -> pd.DataFrame | None:
    if not path.is_file():
        return None
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    return pd.DataFrame(rows) if rows else None


def _numeric_means(frame: pd.DataFrame) -> pd.DataFrame:
    out = frame.copy()
    out["side"] = out["side"].astype(int)
    for col in ("mean", "best", "lower"):
        if col in out.columns:
            out[col] = pd.to_numeric(out[col], errors="coerce")
    return out


@dataclass
class Extras:
    """What the `paper` page shows beside its own verdicts, each from committed tables."""

    readings: dict[str, Judgement] = field(default_factory=dict)  # admissible readings
    reading_info: pd.DataFrame | None = None  # results/bench/readings_factorial.csv
    budgets: dict[str, Judgement] = field(default_factory=dict)
    budget_info: pd.DataFrame | None = None
    heldout: Judgement | None = None
    heldout_runs: str = ""

    @classmethod
    def load(cls, results: Path, paper_paths: pd.DataFrame | None) -> Extras:
        ex = cls()
        bench = results / "bench"
        info = _csv(bench / "readings_factorial.csv")
        means = _csv(bench / "readings_factorial_means.csv")
        if info is not None and means is not None:
            ex.reading_info = info
            m = _numeric_means(means)
            for rd in info[info["admissible"] == "True"]["reading"]:
                ex.readings[rd] = judge(m[m["reading"] == rd], paper_paths, intervals=False)
        binfo = _csv(bench / "readings_budgets.csv")
        bmeans = _csv(bench / "readings_budgets_means.csv")
        if binfo is not None and bmeans is not None:
            ex.budget_info = binfo
            m = _numeric_means(bmeans)
            for b in dict.fromkeys(m["budget"]):
                ex.budgets[b] = judge(m[m["budget"] == b])
        gaps = results / "heldout" / "tables" / "gaps.csv"
        if gaps.is_file():
            ex.heldout = judge(means_from_gaps(_read_csv(gaps.read_text())))
            summary = _csv(results / "heldout" / "tables" / "summary.csv")
            if summary is not None and len(summary):
                runs = int(float(summary.iloc[0]["runs"]))
                n = ex.heldout.layouts
                ex.heldout_runs = f"{n} instances, {runs // max(n, 1)} run(s) each"
        return ex


# --- the page -----------------------------------------------------------------------------------


class Claims:
    """The claims of one campaign, from its tables; :meth:`markdown` renders them,
    :attr:`verdicts` has them. Build it from a :class:`Campaign` or with :meth:`from_tables`."""

    def __init__(self, c: Any = None, *, frames: Mapping[str, pd.DataFrame] | None = None,
                 name: str = "", n_runs: int = 0, campaign_seed: Any = "",
                 results: Path | None = None) -> None:  # fmt: skip
        if c is not None:
            frames = _frames_of(c)
            name, n_runs, campaign_seed = c.name, c.n_runs, c.campaign_seed
        assert frames is not None
        self.name, self.n_runs, self.campaign_seed = name, n_runs, campaign_seed
        self.frames = frames
        gaps = frames.get("gaps")
        self.means = means_from_gaps(gaps) if gaps is not None else pd.DataFrame(
            columns=["instance", "side", "layout", "algorithm", "mean", "best", "lower"])
        self.j = judge(self.means) if len(self.means) else untested(Judgement([]))
        self.verdicts = dict(self.j.verdicts)
        self.sides = self.j.sides
        self.extras = (Extras.load(results or RESULTS, self.means)
                       if name == "paper" and len(self.means) else None)  # fmt: skip

    @classmethod
    def from_tables(cls, folder: Path, results: Path | None = None) -> Claims:
        """The claims of the campaign in ``folder`` (``results/<name>``) from its committed
        tables; its name, runs and seed from its ``README.md``."""
        folder = Path(folder)
        frames = {n: _read_csv((folder / "tables" / f"{n}.csv").read_text())
                  for n in ("gaps", "paths", "summary")
                  if (folder / "tables" / f"{n}.csv").is_file()}  # fmt: skip
        head = (folder / "README.md").read_text() if (folder / "README.md").is_file() else ""
        m = re.search(r"(\d+) run\(s\) per instance and algorithm, campaign seed (\S+?)[;.]", head)
        return cls(frames=frames, name=folder.name, n_runs=int(m.group(1)) if m else 0,
                   campaign_seed=m.group(2) if m else "?",
                   results=results or folder.parent)  # fmt: skip

    # --- the summary ----------------------------------------------------------------------
    def summary(self) -> str:
        """The verdicts as one markdown table: this campaign's, and on the `paper` page the
        held-out set's, every admissible reading's and claim 1 at matched budgets."""
        ex = self.extras
        head = ["#", "claim of the paper", "verdict"]
        rows = []
        for k in self.verdicts:
            rows.append([str(CLAIM_KEYS.index(k) + 1), CLAIM_NAMES[k], _cell(self.j, k)])
        if ex is None:
            return _md(rows, head)
        head = ["#", "claim of the paper", f"`{self.name}` ({self.j.layouts} layouts)"]
        if ex.heldout is not None:
            head.append(f"held-out ({ex.heldout.layouts} layouts)")
        if ex.readings:
            head += [f"under the {len(ex.readings)} admissible readings (`{self.name}`)",
                     "robust"]  # fmt: skip
        budgets = list(ex.budgets)
        head += [f"claim 1 at B = {b}" for b in budgets]
        for row, k in zip(rows, self.verdicts, strict=True):
            if ex.heldout is not None:
                row.append(_cell(ex.heldout, k))
            if ex.readings:
                got = [j.verdicts.get(k, "–") for j in ex.readings.values()]
                counts = ", ".join(f"{v} {got.count(v)}" for v in VERDICTS if got.count(v))
                row += [counts, "yes" if len(set(got)) == 1 else "**no**"]
            for b in budgets:
                row.append(f"**{ex.budgets[b].verdicts.get(k, '–')}**" if k == "noncooperative"
                           else "–")  # fmt: skip
        return _md(rows, head)

    # --- sections -------------------------------------------------------------------------
    def _comparison_table(self, j: Judgement, claim: str, paper: dict[str, list[float]]) -> str:
        rows = []
        for c in j.of(claim):
            per = " ".join(("+" if c.ahead.get(s) else "−") if s in c.ahead else "·"
                           for s in c.sides)  # fmt: skip
            key = f"{label(c.a)} vs {label(c.b)}" if claim == "mrels" else label(c.b)
            rows.append([key, _range(paper.get(key, [])),
                         _range([c.improvement.get(s) for s in c.sides]), per,
                         f"{c.pooled:+.1f} [{c.ci[0]:+.1f}, {c.ci[1]:+.1f}]",
                         str(c.layouts), _p(c.p), _p(c.p_holm), f"**{c.verdict}**"])  # fmt: skip
        first = "pair (with vs without MRELS)" if claim == "mrels" else "rival"
        return _md(rows, [first, "paper: improvement %", "ours: improvement % per scenario",
                          f"ahead per scenario ({', '.join(map(str, self.sides))})",
                          "ours over all layouts % [95 % bootstrap]", "layouts", "p", "p Holm",
                          "verdict"])  # fmt: skip

    def _paper_ranges(self, claim: str) -> dict[str, list[float]]:
        out: dict[str, list[float]] = {}
        if claim == "noncooperative":
            for r in PAPER_NONCOOPERATIVE:
                out[label(r)] = [v for s, v in paper_numbers.IMPROVEMENT.get(r, {}).items()
                                 if s in self.sides]  # fmt: skip
        else:
            for with_m, without in LOCAL_SEARCH_PAIRS:
                vals = []
                for s in self.sides:
                    a = paper_numbers.RESULTS.get(with_m, {}).get(s)
                    b = paper_numbers.RESULTS.get(without, {}).get(s)
                    if a is not None and b is not None:
                        vals.append(100.0 * (a[1] - b[1]) / b[1])
                out[f"{label(with_m)} vs {label(without)}"] = vals
        return out

    def _sections(self, j: Judgement, title_suffix: str = "") -> list[str]:
        out: dict[str, str] = {}
        v = {k: x for k, x in j.verdicts.items() if x != NOT_TESTED}
        if "noncooperative" in v:
            out["noncooperative"] = (f"## 1. CHAPBILM beats each noncooperative variant in "
                       f"every scenario{title_suffix}\n\nVerdict: **{v['noncooperative']}** "
                       "(holds when it holds against every variant).\n\n"
                       + self._comparison_table(j, "noncooperative",
                                                self._paper_ranges("noncooperative"))
                       + "\n\n`+`: CHAPBILM's mean over the scenario's layouts is ahead, `−` "
                       "behind. p: the two-sided Wilcoxon test on the per-layout differences "
                       "(each layout's mean over its scenarios and runs); Holm over the ten "
                       "joint tests of claims 1-3.\n")  # fmt: skip
        if "mrels" in v:
            out["mrels"] = (f"## 2. MRELS improves PBIL{title_suffix}\n\nVerdict: **{v['mrels']}** "
                       "(holds when it holds in every pair with and without MRELS).\n\n"
                       + self._comparison_table(j, "mrels", self._paper_ranges("mrels"))
                       + "\n\nThe paper's gains are computed from its rounded averages (its "
                       "Table 'Local-Search-Solution-results').\n")  # fmt: skip
        if "chails" in v:
            main = j.of("chails")
            rows = []
            for s in j.sides:
                paper = _pct(paper_numbers.IMPROVEMENT["chails"].get(s))
                if s in j.exception:
                    e = j.exception[s]
                    rows.append([f"{s}x{s}", "comparable (excepted)", paper,
                                 _pct(e["improvement"]), "+" if e["mean d"] > 0 else "−",
                                 _p(e["p"]), _p(e["p Holm"])])  # fmt: skip
                elif main and s in main[0].ahead:
                    c = main[0]
                    rows.append([f"{s}x{s}", "CHAPBILM better", paper, _pct(c.improvement[s]),
                                 "+" if c.ahead[s] else "−", "", ""])  # fmt: skip
            joint = ""
            if main:
                c = main[0]
                joint = (f" Main part, over the {c.layouts} layouts of "
                         f"{', '.join(map(str, c.sides))}: **{c.verdict}** (mean difference "
                         f"{c.mean_d:+.2f}, p = {_p(c.p)}, p Holm = {_p(c.p_holm)}; improvement "
                         f"{c.pooled:+.1f} % [{c.ci[0]:+.1f}, {c.ci[1]:+.1f}]). Exception "
                         f"(comparable at 500 and 900): **{j.exception_verdict}**.")
            out["chails"] = (f"## 3. CHAPBILM beats CHAILS except at 500 and 900{title_suffix}\n\n"
                       f"Verdict: **{v['chails']}** (the main part and the exception "
                       f"combined).{joint}\n\n"
                       + _md(rows, ["scenario", "the paper says", "paper: improvement %",
                                    "ours: improvement %", "ours", "p (layouts)", "p Holm"])
                       + "\n")  # fmt: skip
        if "paths" in v:
            rows = [[f"{s}x{s}", f"{w}/{n}"] for s, (w, n) in j.paths.items()]
            out["paths"] = (f"## 4. The best path is not the shortest{title_suffix}\n\nVerdict: "
                       f"**{v['paths']}** (holds when, on at least half the layouts of every "
                       "scenario, the reference restores more than the shortest tour can with its "
                       "best allocation).\n\n"
                       + _md(rows, ["scenario", "layouts where the optimum beats the shortest "
                                    "tour's best"])
                       + "\n\nShortest tour: OR-Tools-DP's (the OR-Tools tour, exact allocation, "
                       "better direction, its best run); reference: the certified optimum, else "
                       "the best plan any algorithm found (a lower bound on the optimum).\n")
            # fmt: skip
        if "improvement" in v:
            rows = []
            for r, cells in j.sizes.items():
                row = [label(r)]
                for s in j.sides:
                    if s not in cells:
                        row.append("–")
                        continue
                    pv, ov, ok = cells[s]
                    row.append(f"{pv:.1f} / {ov:.1f}" + ("" if ok else " ✗"))
                row.append(f"**{tally([c[2] for c in cells.values()])}**")
                rows.append(row)
            out["improvement"] = (f"## 5. The improvement percentages (the paper's Table 6)"
                       f"{title_suffix}\n\nVerdict: **{v['improvement']}** (per rival: holds "
                       f"when ours is within a factor {FACTOR:g} of the paper's, with the same "
                       "sign, in every scenario; descriptive, no test).\n\n"
                       + _md(rows, ["rival", *(f"{s}x{s} paper / ours" for s in j.sides),
                                    "verdict"])
                       + "\n\n`✗`: outside the factor. Improvement = 100 (avg CHAPBILM - avg "
                       "rival) / avg rival.\n")  # fmt: skip
        return [out[k] if k in out else self._not_tested(j, k, title_suffix) for k in CLAIM_KEYS]

    @staticmethod
    def _not_tested(j: Judgement, claim: str, title_suffix: str) -> str:
        """The section of a claim whose algorithms did not all run: which did not, and what the
        comparisons that could be made show (for information: no verdict on part of a claim)."""
        gone = ", ".join(label(a) for a in j.missing.get(claim, []))
        text = (f"## {CLAIM_KEYS.index(claim) + 1}. {SECTION_TITLES[claim]}{title_suffix}\n\n"
                f"Verdict: **{NOT_TESTED}**: {gone} did not run in this campaign (the claim is "
                f"about {', '.join(label(a) for a in needed(claim))}).")  # fmt: skip
        done = [c for c in j.of(claim) if c.layouts]
        if done:
            text += (" Of its comparisons, the ones this campaign could make (p not corrected "
                     "for the tests that could not be made): "
                     + "; ".join(f"{label(c.a)} vs {label(c.b)}: {c.verdict} (improvement "
                                 f"{c.pooled:+.1f} % over {c.layouts} layouts, p = {_p(c.p)})"
                                 for c in done) + ".")  # fmt: skip
        return text + "\n"

    def _readings_section(self) -> str:
        ex = self.extras
        assert ex is not None and ex.reading_info is not None
        info = ex.reading_info
        rows = []
        for r in info.to_dict("records"):
            rd = r["reading"]
            j = ex.readings.get(rd)
            verdicts = [f"{j.verdicts.get(k, '–')}" if j else "–" for k in CLAIM_KEYS]
            if j is not None and j.of("chails"):
                verdicts[2] += f" ({j.of('chails')[0].verdict}; {j.exception_verdict})"
            rows.append([rd, r["what"], r["runs_per_instance"], "yes" if r["admissible"] == "True"
                         else f"no ({r['degenerate']})", r["chails_positive"],
                         *verdicts])  # fmt: skip
        heads = ["reading", "fields changed from R0 (commit b0bd558)", "runs per instance",
                 "admissible", "CHAILS cells 600-1000 with CHAPBILM ahead",
                 *(f"{i + 1}" for i in range(len(CLAIM_KEYS)))]
        words = self._dependence()
        by = info.set_index("reading")
        if {"R0", "R5"} <= set(by.index):
            m0, p0 = float(by.loc["R0", "chapbilm_mean"]), float(by.loc["R0", "chapbil_mean"])
            m5, p5 = float(by.loc["R5", "chapbilm_mean"]), float(by.loc["R5", "chapbil_mean"])
            change = (m5 - p5) - (m0 - p0)
            share = 100.0 * (p0 - p5) / change if change else float("nan")
            words += (
                f"\n\nFrom R0 (commit b0bd558) to R5 (the defaults) CHAPBIL's mean falls "
                f"{p0:.2f} -> {p5:.2f} while CHAPBILM's goes {m0:.2f} -> {m5:.2f}: of the "
                f"{change:+.2f} growth of the MRELS gap (CHAPBILM - CHAPBIL), {share:.0f} % is "
                "CHAPBIL getting worse (the carried model), not CHAPBILM getting better.")
        return ("## Every verdict under every reading\n\n"
                "The defaults (reading R5 = `UECb`) were **selected** among the readings on this "
                "same `paper` set, by matching the signs of the paper's Table 6 "
                "(docs/heuristics.md, 'Readings measured'), so claims 2 and 3 judged here are "
                "not independent of that choice. Below, each claim's verdict under each reading "
                "of a factorial from the paper-literal corner (`T`ournament selection, MRELS on "
                "the `B`est so far), by the rules above, on the per-instance means of "
                "`results/bench/readings_factorial_means.csv` (runs per instance in the "
                "table; `python -m benchmarks.verdicts factorial`); claim 3 as 'verdict (main "
                "part; exception)'. Code: selection `T`ournament / "
                "tr`U`ncation; MRELS on the `B`est so far / `E`very tour; PBIL model `C`arried / "
                "`F`resh per tour; infeasible samples `b`oundary / `p`enalty; suffix `i`: "
                "CHAILS with `ils_budget=iterations`; `h`: `ha_loop=full`. Claim 4 does not "
                "depend on any reading (OR-Tools-DP and the optima do not). A reading is "
                "admissible unless an algorithm is degenerate under it (SD 0 on every instance "
                "where the paper's SDs are positive; the criterion of docs/heuristics.md). A "
                "claim is robust when its verdict is the same under every admissible reading."
                "\n\n" + _md(rows, heads) + "\n\n" + words + "\n")  # fmt: skip

    def _dependence(self) -> str:
        """In words: which verdicts depend on which choice (per factor, the verdicts by level)."""
        ex = self.extras
        assert ex is not None and ex.reading_info is not None
        codes = dict(zip(ex.reading_info["reading"], ex.reading_info["code"], strict=True))
        factors = [("selection", {"T": "tournament", "U": "truncation"}, 0),
                   ("MRELS on", {"B": "best so far", "E": "every tour"}, 1),
                   ("PBIL model", {"C": "carried", "F": "fresh per tour"}, 2),
                   ("infeasible", {"b": "boundary", "p": "penalty"}, 3),
                   ("CHAILS budget", {"i": "iterations", "": "pbil"}, 4),
                   ("HA loop", {"h": "full", "": "sampled"}, 5)]  # fmt: skip

        def level(code: str, pos: int) -> str:
            if pos < 4:
                return code[pos]
            return ("i" if "i" in code[4:] else "") if pos == 4 else (
                "h" if "h" in code[4:] else "")  # fmt: skip

        lines = []
        claims = [(k, f"Claim {CLAIM_KEYS.index(k) + 1}") for k in CLAIM_KEYS]
        claims.insert(3, ("chails-main", "Claim 3, main part (600-1000)"))
        for k, name in claims:
            got = {}
            for rd, j in ex.readings.items():
                if k == "chails-main":
                    got[rd] = j.of("chails")[0].verdict if j.of("chails") else "–"
                else:
                    got[rd] = j.verdicts.get(k, "–")
            if len(set(got.values())) <= 1:
                v = next(iter(got.values()), "–")
                lines.append(f"- {name}: **{v}** under all {len(got)} admissible readings "
                             "(robust).")  # fmt: skip
                continue
            parts = []
            for fname, levels, pos in factors:
                by = []
                for lv, lname in levels.items():
                    vs = [v for rd, v in got.items() if codes.get(rd) and
                          level(str(codes[rd]), pos) == lv]  # fmt: skip
                    if vs:
                        by.append(f"{lname}: " + ", ".join(f"{x} {vs.count(x)}" for x in VERDICTS
                                                           if vs.count(x)))  # fmt: skip
                if len(by) > 1:
                    parts.append(f"{fname} ({'; '.join(by)})")
            counts = ", ".join(f"{x} {list(got.values()).count(x)}" for x in VERDICTS
                               if list(got.values()).count(x))  # fmt: skip
            lines.append(f"- {name}: **not robust** ({counts}); by factor: "
                         + "; ".join(parts) + ".")
        return "\n".join(lines)

    def _budget_section(self) -> str:
        ex = self.extras
        assert ex is not None and ex.budget_info is not None
        rows = [[r["budget"], label(r["algorithm"]), r["evaluations_median"], r["mean_restored"]]
                for r in ex.budget_info.to_dict("records")]  # fmt: skip
        verdicts = ", ".join(f"at B = {b}: **{j.verdicts.get('noncooperative', '–')}**"
                             for b, j in ex.budgets.items())  # fmt: skip
        tables = "\n\n".join(f"At B = {b} ({j.layouts} layouts):\n\n"
                             + self._comparison_table(j, "noncooperative",
                                                      self._paper_ranges("noncooperative"))
                             for b, j in ex.budgets.items())  # fmt: skip
        return ("## Claim 1 at matched budgets\n\n"
                "In this campaign the noncooperative methods spend about a thousand evaluations "
                "per run (one PBIL or ILS run on their one tour) against CHAPBILM's 3.3 million "
                "(`tables/evaluations`), so claim 1's size mixes methods and budgets. Here every "
                "method gets the same budget B (`grassland compare --max-evaluations B`: the "
                "noncooperative methods restart their allocation on their tour, round after "
                "round, until B is spent; CHAPBILM stops when B is spent), on the held-out set "
                "(`python -m benchmarks.verdicts budgets`, the budgets and runs fixed in "
                f"`benchmarks/heldout_protocol.json`). Claim 1: {verdicts}.\n\n"
                + _md(rows, ["B", "algorithm", "evaluations per run (median)",
                             "mean restored"]) + "\n\n" + tables + "\n")  # fmt: skip

    def markdown(self) -> str:
        ns = sorted({int(m.group(1)) for i in self.means["instance"]
                     if (m := re.search(r"-n(\d+)-", str(i)))})  # fmt: skip
        n_inst = int(self.means["instance"].nunique())
        scale = ("the paper's size, N = 15" if ns == [paper_numbers.PAPER_N] else
                 f"N = {', '.join(map(str, ns))}, not the paper's N = 15")  # fmt: skip
        head = (
            f"# The paper's claims, judged: campaign `{self.name}`\n\n"
            f"{n_inst} instances ({scale}) on {self.j.layouts} layouts, {self.n_runs} run(s) per "
            f"instance and algorithm, campaign seed {self.campaign_seed}. The instances are "
            "this suite's own, drawn by its generator from the paper's description of its "
            "scenarios (section 5.1; docs/model.md): the paper publishes none (it used one "
            "instance per scenario, 30 runs), so only signs and rough sizes can be compared. "
            "A generator seed draws one layout (positions and degradation levels) and the six "
            "scenarios scale it, so a shipped set of 30 instances holds 5 layouts. Generated "
            "from this campaign's tables by `grassland/app/report/claims.py`; do not edit by "
            "hand.\n\n"
            "How a verdict is reached: the **layout is the unit** (runs and scalings of one "
            "layout are not independent). Per layout, A's mean restored minus B's (over its "
            "instances in the scenarios concerned and their runs); 'A beats B' **holds** when A "
            "is ahead in every scenario concerned and the two-sided Wilcoxon signed-rank test "
            f"on the per-layout differences is significant at {ALPHA:g} after Holm (over the "
            "ten joint tests of claims 1-3); **consistent** when ahead in every scenario but "
            "not significant; **fails** when ahead in none; **mixed** otherwise. On 5 layouts "
            "the least attainable two-sided p is 0.0625, so on the shipped sets a claim can be "
            "at best *consistent*; the held-out set (20 layouts per scenario, rules and seeds "
            "fixed before it was run: `benchmarks/heldout_protocol.json`) is where a claim can "
            "hold. Runs pooled as pairs (`tables/wilcoxon`) are descriptive only.\n\n"
        )
        body = self._sections(self.j)
        ex = self.extras
        if ex is not None:
            if ex.readings:
                body.append(self._readings_section())
            if ex.heldout is not None:
                body.append(
                    "## The held-out set\n\n"
                    f"`results/heldout/` ({ex.heldout_runs}; 20 new layouts per scenario, one "
                    "instance each, from the generator; seeds, runs and these rules committed in "
                    "`benchmarks/heldout_protocol.json` before the campaign was run once; "
                    "reported as it came out, at the defaults). Its own page: "
                    "[../heldout/claims.md](../heldout/claims.md).\n\n"
                    + "\n".join(s.replace("## ", "### ", 1)
                                for s in self._sections(ex.heldout, " (held-out)")))
            if ex.budgets:
                body.append(self._budget_section())
        body += self._beyond()
        return head + self.summary() + "\n\n" + "\n".join(body)

    # --- beyond the paper -----------------------------------------------------------------
    def _beyond(self) -> list[str]:
        g = self.frames.get("gaps")
        if g is None:
            return []
        g = g[(g["Instance"] != "mean") & (g["reference status"] == "optimal")]
        if not len(g):
            return []
        summ = self.frames.get("summary")
        at_opt = ({r["Algorithm"]: r.get("runs at optimum", "–") for r in summ.to_dict("records")}
                  if summ is not None else {})  # fmt: skip
        rows = []
        for a in dict.fromkeys(g["Algorithm"]):
            mine = g[g["Algorithm"] == a]
            gaps = pd.to_numeric(mine["mean gap"], errors="coerce")
            rows.append([a, f"{gaps.mean():.2f}", f"{gaps.max():.2f}", at_opt.get(a, "–")])
        return ["## Beyond the paper: the gap of every method to the certified optimum\n\n"
                f"On the {g['Instance'].nunique()} instances of this campaign with a proven "
                "optimum (`results/exact/`), which the paper could not compute:\n\n"
                + _md(rows, ["algorithm", "mean gap %", "worst instance (mean over runs) %",
                             "runs at the optimum"]) + "\n"]  # fmt: skip


def _frames_of(c: Any) -> dict[str, pd.DataFrame]:
    """The tables a campaign's page is judged from, as their CSV files hold them."""
    out = {}
    for name, build in (("gaps", gap_table), ("paths", paths_table), ("summary", summary_table)):
        try:
            out[name] = _read_csv(to_csv(build(c)))
        except (KeyError, ValueError, IndexError):  # a campaign too small for the table
            continue
    return out


def claims_markdown(c: Any) -> str:
    return Claims(c).markdown()
