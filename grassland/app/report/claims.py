"""``claims.md``: each finding of the paper, its numbers, ours, and a verdict derived by code.

The verdicts are computed from the campaign's tables (the paired Wilcoxon tests of
``tables/wilcoxon``, the improvements of ``tables/improvement``, the paths of ``tables/paths``,
the gaps of ``tables/gaps``), never typed in:

- a claim "A beats B" *holds* when, in every scenario it concerns, A restores more than B on
  average, and the paired Wilcoxon signed-rank test over all their pairs in those scenarios is
  significant at 0.05 after Holm's correction; it *fails* when A restores more on average in none
  of those scenarios; it is *mixed* otherwise (more in some only, or in all without
  significance);
- a claim made of several comparisons (CHAPBILM against each noncooperative variant; MRELS in
  three pairs) holds when every comparison holds, fails when every one fails, else is mixed;
- the best path is not the shortest: per scenario, the optimal plan restores more than the
  shortest tour can with its best allocation; holds / fails / mixed over the scenarios;
- the improvement percentages: per rival, ours within a factor 2 of the paper's (same sign, at
  least half, at most double) in every scenario / in none / in some.

The paper's numbers come from its own instances (one per scenario, N = 15, 30 runs; not
published), so only signs and sizes can agree, never values.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from tabulate import tabulate

from grassland.app import paper_numbers
from grassland.app.report.load import Campaign
from grassland.app.report.names import (
    LOCAL_SEARCH_PAIRS,
    PAPER_NONCOOPERATIVE,
    label,
    ordered,
)
from grassland.app.report.render import percent
from grassland.app.report.stats import ALPHA, improvement, verdict

#: The paper's exception for CHAILS (section 5.2: "except for the 500 x 500 and 900 x 900").
CHAILS_EXCEPT = (500, 900)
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


def combine(verdicts: Sequence[str]) -> str:
    """``holds`` if all hold, ``fails`` if all fail, else ``mixed`` (``mixed`` when empty)."""
    if verdicts and all(v == "holds" for v in verdicts):
        return "holds"
    if verdicts and all(v == "fails" for v in verdicts):
        return "fails"
    return "mixed"


def tally(oks: Sequence[bool]) -> str:
    """``holds`` if every check passed, ``fails`` if none did, else ``mixed`` (``mixed`` when
    there is no check)."""
    return combine(["holds" if ok else "fails" for ok in oks])


def _md(rows: list[list[str]], headers: list[str]) -> str:
    return tabulate(rows, headers=headers, tablefmt="pipe", disable_numparse=True)


def _pct(v: float | None) -> str:
    return "–" if v is None or not np.isfinite(v) else f"{v:+.1f}"


def _range(values: Sequence[float | None]) -> str:
    vals = [float(v) for v in values if v is not None and np.isfinite(v)]
    return "–" if not vals else f"{min(vals):+.1f} to {max(vals):+.1f}"


class Claims:
    """The claims of one campaign; :meth:`markdown` renders them, :attr:`verdicts` has them."""

    def __init__(self, c: Campaign) -> None:
        self.c = c
        self.sides = [int(s) for s in sorted(c.scored["side"].unique())] if len(c.scored) else []
        self.scopes = [f"{s}x{s}" for s in self.sides]
        algs = set(c.algorithms)
        self.rivals = [a for a in ordered(c.algorithms) if a not in ("chapbilm", "exact")]
        self.ours = improvement(c.scored, self.rivals) if len(c.scored) else None
        self.has_base = "chapbilm" in algs
        self.verdicts: dict[str, str] = {}
        self.sections: list[str] = []
        if self.has_base:
            self._noncooperative()
            self._mrels()
            self._chails()
        self._paths()
        if self.has_base:
            self._improvements()
        self._gaps()
        self._greedy()

    # --- helpers ----------------------------------------------------------------------------
    def _scope_results(self, a: str, b: str) -> list[str]:
        out = []
        for scope in self.scopes:
            key = (a, b, scope)
            if key not in self.c.tests.index:
                out.append("–")
                continue
            t = self.c.tests.loc[key]
            sign = ">" if t["mean diff"] > 0 else ("<" if t["mean diff"] < 0 else "=")
            star = "*" if bool(t["significant"]) else ""
            out.append(f"{sign}{star}")
        return out

    def _section(self, key: str, verdict: str, title: str, rule: str, body: str) -> None:
        """Record the verdict of claim ``key`` and its section: title, verdict and rule, body."""
        self.verdicts[key] = verdict
        self.sections.append(f"## {title}\n\nVerdict: **{verdict}** ({rule}).{body}")

    def _ours(self, rival: str, side: int) -> float | None:
        if self.ours is None or side not in self.ours.index or rival not in self.ours.columns:
            return None
        v = float(self.ours.loc[side, rival])
        return v if np.isfinite(v) else None

    # --- 1 ----------------------------------------------------------------------------------
    def _noncooperative(self) -> None:
        rivals = [r for r in PAPER_NONCOOPERATIVE if r in self.c.algorithms]
        rows, verdicts = [], []
        for r in rivals:
            v = verdict(self.c.tests, "chapbilm", r, self.scopes, "all")
            verdicts.append(v)
            paper = [paper_numbers.IMPROVEMENT.get(r, {}).get(s) for s in self.sides]
            ours = [self._ours(r, s) for s in self.sides]
            rows.append([label(r), _range([p for p in paper if p is not None]), _range(ours),
                         " ".join(self._scope_results("chapbilm", r)), f"**{v}**"])  # fmt: skip
        self._section(
            "noncooperative", combine(verdicts),
            "1. CHAPBILM beats each noncooperative variant in every scenario",
            "holds when it holds against every variant",
            "\n\n" + _md(rows, ["rival", "paper: improvement %", "ours: improvement %",
                         f"per scenario ({', '.join(self.scopes)})", "verdict"])  # fmt: skip
            + "\n\nPer scenario: `>` CHAPBILM restores more on average, `<` less, `=` the same; "
            "`*` that scenario's paired Wilcoxon test is significant at 0.05 after Holm.\n"
        )

    # --- 2 ----------------------------------------------------------------------------------
    def _mrels(self) -> None:
        rows, verdicts = [], []
        for with_m, without in LOCAL_SEARCH_PAIRS:
            if not {with_m, without} <= set(self.c.algorithms):
                continue
            v = verdict(self.c.tests, with_m, without, self.scopes, "all")
            verdicts.append(v)
            paper = []
            for s in self.sides:
                a = paper_numbers.RESULTS.get(with_m, {}).get(s)
                b = paper_numbers.RESULTS.get(without, {}).get(s)
                if a is not None and b is not None:
                    paper.append(100.0 * (a[1] - b[1]) / b[1])
            avg = self.c.scored.groupby(["side", "algorithm"])["score"].mean()
            ours = []
            for s in self.sides:
                a, b = avg.get((s, with_m)), avg.get((s, without))
                ours.append(100.0 * (a - b) / b if a is not None and b else None)
            rows.append([f"{label(with_m)} vs {label(without)}", _range(paper), _range(ours),
                         " ".join(self._scope_results(with_m, without)), f"**{v}**"])  # fmt: skip
        self._section(
            "mrels", combine(verdicts), "2. MRELS improves PBIL",
            "holds when it holds in every pair with and without MRELS",
            "\n\n" + _md(rows, ["pair (with vs without MRELS)", "paper: gain of the average %",
                         "ours: gain of the average %",
                         f"per scenario ({', '.join(self.scopes)})", "verdict"])  # fmt: skip
            + "\n\nThe paper's gains are computed from its rounded averages (its Table "
            "'Local-Search-Solution-results').\n"
        )

    # --- 3 ----------------------------------------------------------------------------------
    def _chails(self) -> None:
        if "chails" not in self.c.algorithms:
            return
        claimed = [f"{s}x{s}" for s in self.sides if s not in CHAILS_EXCEPT]
        scope = self.c.chails_scope[0]
        v = verdict(self.c.tests, "chapbilm", "chails", claimed, scope) if claimed else "mixed"
        rows = []
        for s, res in zip(self.sides, self._scope_results("chapbilm", "chails"), strict=True):
            key = ("chapbilm", "chails", f"{s}x{s}")
            p = self.c.tests.loc[key]["p Holm"] if key in self.c.tests.index else np.nan
            rows.append([f"{s}x{s}", "excepted" if s in CHAILS_EXCEPT else "CHAPBILM better",
                         _pct(paper_numbers.IMPROVEMENT["chails"].get(s)),
                         _pct(self._ours("chails", s)), res, f"{p:.2g}"])  # fmt: skip
        key = ("chapbilm", "chails", scope)
        joint = ""
        if key in self.c.tests.index:
            t = self.c.tests.loc[key]
            joint = (f" Over the pairs of those scenarios: mean difference {t['mean diff']:+.2f}, "
                     f"p Holm = {t['p Holm']:.2g} (scope '{scope}' of `tables/wilcoxon`).")
        self._section(
            "chails", v, "3. CHAPBILM beats CHAILS except at 500 and 900",
            f"judged on {', '.join(claimed) or 'no scenario'}; at 500 and 900 the paper finds "
            "the two comparable",
            joint + "\n\n" + _md(rows, ["scenario", "the paper says", "paper: improvement %",
                         "ours: improvement %", "ours", "p Holm"])  # fmt: skip
            + "\n"
        )

    # --- 4 ----------------------------------------------------------------------------------
    def _paths(self) -> None:
        rows, wins = [], []
        for scen, p in self.c.plans.items():
            if p.shortest is None or p.optimal is None:
                rows.append([scen, p.instance, "–", "–", "–"])
                continue
            better = p.optimal.restored > p.shortest.restored
            wins.append(better)
            rows.append([scen, p.instance, str(p.shortest.restored), str(p.optimal.restored),
                         "yes" if better else "no"])  # fmt: skip
        self._section(
            "paths", tally(wins), "4. The best path is not the shortest (the paper's Table 5)",
            "holds when, in every scenario, the optimal plan restores more than the shortest "
            "tour can with its best allocation",
            "\n\n" + _md(rows, ["scenario", "instance", "shortest tour, its exact allocation",
                         "optimal plan", "optimal restores more"])  # fmt: skip
            + "\n\nFrom `tables/paths`: the first instance of each scenario, the shortest tour "
            "the campaign produced, allocated exactly in its better direction (the most any "
            "method that fixes the shortest tour can restore); the optimal plan is the exact "
            "reference's when proven, else the best plan found.\n"
        )

    # --- 5 ----------------------------------------------------------------------------------
    def _improvements(self) -> None:
        rows, verdicts = [], []
        for r in [a for a in self.rivals if a in paper_numbers.IMPROVEMENT]:
            cells, ok = [], []
            for s in self.sides:
                pv, ov = paper_numbers.IMPROVEMENT[r].get(s), self._ours(r, s)
                if pv is None or ov is None:
                    cells.append("–")
                    continue
                within = pv * ov > 0 and 1 / FACTOR <= ov / pv <= FACTOR
                ok.append(within)
                cells.append(f"{pv:.1f} / {ov:.1f}" + ("" if within else " ✗"))
            v = tally(ok)
            verdicts.append(v)
            rows.append([label(r), *cells, f"**{v}**"])
        self._section(
            "improvement", combine(verdicts),
            "5. The improvement percentages (the paper's Table 6)",
            f"per rival: holds when ours is within a factor {FACTOR:g} of the paper's, with the "
            "same sign, in every scenario",
            "\n\n" + _md(rows, ["rival", *(f"{s}x{s} paper / ours" for s in self.sides), "verdict"])
            + "\n\n`✗`: outside the factor. Improvement = 100 (avg CHAPBILM - avg rival) / avg "
            "rival, from unrounded averages (`tables/improvement`).\n"
        )

    # --- beyond the paper --------------------------------------------------------------------
    def _gaps(self) -> None:
        g = self.c.gaps
        opt = g[g["ref_status"] == "optimal"]
        if not len(opt):
            return
        rows = []
        for a in ordered(self.c.algorithms):
            mine = opt[opt["algorithm"] == a]
            if not len(mine):
                continue
            per = mine.groupby("instance")["gap"].mean()
            rows.append([label(a), f"{percent(float(mine['gap'].mean())):.2f}",
                         f"{percent(float(per.max())):.2f}",
                         f"{int((mine['gap'] <= 1e-11).sum())}/{len(mine)}"])  # fmt: skip
        n_opt = opt["instance"].nunique()
        self.sections.append(
            "## Beyond the paper: the gap of every method to the certified optimum\n\n"
            f"On the {n_opt} instances of this campaign with a proven optimum "
            "(`results/exact/`), which the paper could not compute:\n\n"
            + _md(rows, ["algorithm", "mean gap %", "worst instance (mean over runs) %",
                         "runs at the optimum"])  # fmt: skip
            + "\n"
        )

    def _greedy(self) -> None:
        if "greedy" not in self.c.algorithms or not self.has_base:
            return
        g = self.c.gaps
        gg = g[g["algorithm"] == "greedy"]["gap"]
        res = " ".join(self._scope_results("chapbilm", "greedy"))
        key = ("chapbilm", "greedy", "all")
        overall = ""
        if key in self.c.tests.index:
            t = self.c.tests.loc[key]
            who = "no significant difference"
            if bool(t["significant"]):
                who = "CHAPBILM better" if t["mean diff"] > 0 else "greedy better"
            overall = (f" Over all pairs: CHAPBILM restores more in {int(t['better'])}, as much "
                       f"in {int(t['ties'])}, less in {int(t['worse'])} of {int(t['pairs'])}; "
                       f"p Holm = {t['p Holm']:.2g} ({who}).")  # fmt: skip
        imp = [self._ours("greedy", s) for s in self.sides]
        mean_gap = f"{percent(float(gg.mean())):.2f} %" if len(gg) else "–"
        self.sections.append(
            "## Beyond the paper: how far a no-search greedy gets\n\n"
            "`greedy` is a nearest-neighbour tour with the greedy allocation (sigma = 1, then the "
            f"cheapest extra unit while the battery allows): no search at all. Its mean gap to "
            f"the reference is {mean_gap}; CHAPBILM's improvement over it is "
            f"{_range(imp)} % per scenario; per scenario {res} (as in 1).{overall}\n"
        )

    # --- the page ----------------------------------------------------------------------------
    def summary(self) -> str:
        """The verdicts as one markdown table (claim, verdict)."""
        return _md([[str(i + 1), CLAIM_NAMES[k], f"**{v}**"]
                    for i, (k, v) in enumerate(self.verdicts.items())],
                   ["#", "claim of the paper", "verdict"])  # fmt: skip

    def markdown(self) -> str:
        c = self.c
        ns = sorted({i.n for i in c.instances})
        paper_scale = ns == [paper_numbers.PAPER_N]
        scale = ("the paper's size (N = 15)" if paper_scale else
                 f"N = {', '.join(map(str, ns))}, not the paper's N = 15")  # fmt: skip
        summary = self.summary()
        head = (
            f"# The paper's claims, judged: campaign `{c.name}`\n\n"
            f"{len(c.instances)} instances ({scale}), {c.n_runs} run(s) per instance and "
            f"algorithm, campaign seed {c.campaign_seed}. Generated by `grassland compare` from "
            "this campaign's tables; do not edit by hand.\n\n"
            "How a verdict is reached (by code, `grassland/app/report/claims.py`): a claim 'A "
            "beats B' **holds** when, in every scenario it concerns, A restores more than B on "
            "average, and the paired Wilcoxon signed-rank test over all their pairs in those "
            f"scenarios (pairs: same instance, same seed) is significant at {ALPHA:g} after "
            "Holm's correction (`tables/wilcoxon`); it **fails** when A restores more on average "
            "in none of those scenarios; otherwise (in some only, or in all without "
            "significance) it is **mixed**. A claim made of several comparisons holds when all "
            "hold and fails when all fail. Per scenario, a `*` marks a per-scenario test that is "
            "significant on its own (after Holm over all per-scenario tests). The paper's "
            "numbers are from its own unpublished instances (one per scenario, N = 15, 30 "
            "runs): compare signs and sizes, not values.\n\n"
        )
        return head + summary + "\n\n" + "\n".join(self.sections)


def claims_markdown(c: Campaign) -> str:
    return Claims(c).markdown()
