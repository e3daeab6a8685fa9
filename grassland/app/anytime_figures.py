"""Anytime figures of a campaign: what COCO and IOHprofiler users look for (PNG and PDF).

- ``ecdf_evaluations`` / ``ecdf_seconds``: fixed-target runtime ECDFs. For each algorithm, the
  share of its runs (over all instances) that reached a target within a budget, for three targets:
  the reference value ``U`` (the optimum when proved), and within 1 % and 5 % of it (restored
  ``>= ceil((1 - eps) U)``). A run counts as reaching a target only if its final, re-scored plan
  does; its runtime is the first history point at or above the target (else its last point).
  Without a timed history the seconds figure uses the run's total runtime, an upper bound.
- ``fixed_budget``: gap (%) of the best-so-far to ``U`` against evaluations, the median over runs
  and the band between the 25th and 75th percentiles, one panel per scenario. Before its first
  recorded point a run counts as restoring 0 (gap 100 %). Best-so-far values are the algorithm's
  own history; the final plans are the re-scored ones.
- ``gap_boxplots``: the final gap of every run, one box per algorithm, one panel per scenario.

Plot functions take the data and an optional axes and never write files; :func:`write_all` saves
them through :func:`grassland.app.figures.save_figure` (the suite's one figure writer: atomic,
without the dates matplotlib would embed, so the same data give the same bytes).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from grassland.app.figures import histories, save_figure  # noqa: E402
from grassland.app.report import load  # noqa: E402
from grassland.app.report.names import PALETTE, colour_index, label, ordered  # noqa: E402
from grassland.core.instance import Instance  # noqa: E402
from grassland.core.result import History  # noqa: E402

#: (label, eps) of the fixed targets: the reference value, within 1 %, within 5 %.
TARGETS = (("optimum", 0.0), ("within 1 %", 0.01), ("within 5 %", 0.05))
FIGURES = (
    ("ecdf_evaluations", "Fixed-target ECDF against evaluations"),
    ("ecdf_seconds", "Fixed-target ECDF against seconds"),
    ("fixed_budget", "Fixed-budget gap curves"),
    ("gap_boxplots", "Gap per algorithm per scenario"),
)


def _colour(name: str, names: Sequence[str] = ()) -> Any:
    """The algorithm's colour, by its name alone: the same in every figure (``names`` unused)."""
    return plt.get_cmap(PALETTE)(colour_index(name))


def _history(stored: Any) -> History | None:
    """The typed history of a stored one (:func:`grassland.app.figures.histories`)."""
    return histories([stored])[0]


def _points(history: History | None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(evaluations, best, seconds or None) of a run's history, sorted by evaluations."""
    if history is None or not history.evaluations:
        return np.zeros(0), np.zeros(0), None
    pts = np.asarray(history.evaluations, dtype=float).reshape(-1, 2)
    s = np.asarray(history.seconds, dtype=float) if history.timed else None
    order = np.argsort(pts[:, 0], kind="stable")
    return pts[order, 0], np.maximum.accumulate(pts[order, 1]), None if s is None else s[order]


def target_of(upper: float, eps: float) -> int:
    """The restored total a run must reach to be within ``eps`` of ``upper``."""
    return int(math.ceil((1.0 - eps) * upper - 1e-9))


def hitting_times(g: pd.DataFrame, eps: float, axis: str) -> pd.DataFrame:
    """Per run: ``algorithm``, ``side`` and ``time`` to reach the target (NaN if never), on the
    ``axis`` ``"evaluations"`` or ``"seconds"``. ``g`` is :func:`gaps_percent`'s frame."""
    out = []
    for r in g.itertuples():
        ev, best, secs = _points(_history(r.history))
        tau = target_of(float(r.upper), eps)
        if axis == "evaluations" and not len(ev):
            continue  # no evaluation record: not on this axis
        t = math.nan
        if float(r.score) >= tau:
            hit = np.flatnonzero(best >= tau)
            if axis == "evaluations":
                t = float(ev[hit[0]] if len(hit) else ev[-1])
            elif secs is not None and len(hit):
                t = float(secs[hit[0]])
            else:
                t = float(r.runtime_s)
        out.append({"algorithm": r.algorithm, "side": r.side, "time": t})
    return pd.DataFrame(out, columns=["algorithm", "side", "time"])


def plot_ecdf(g: pd.DataFrame, names: Sequence[str], axis: str, ax: Any = None) -> Any:
    """Three panels (the targets of :data:`TARGETS`) of runtime ECDFs; returns the figure."""
    if ax is None:
        fig, axes = plt.subplots(1, len(TARGETS), figsize=(4.2 * len(TARGETS), 3.4), sharey=True)
    else:
        axes = np.atleast_1d(ax)
        fig = axes[0].figure
    for a_ax, (title, eps) in zip(axes, TARGETS, strict=True):
        times = hitting_times(g, eps, axis)
        all_t = times["time"].to_numpy(dtype=float)
        finite = all_t[np.isfinite(all_t)]
        low = max(float(finite[finite > 0].min()) if (finite > 0).any() else 1.0, 1e-6)
        high = max(float(finite.max()) if len(finite) else 1.0, low * 10)
        grid = np.geomspace(low / 2, high * 1.5, 300)
        for a in ordered(names):
            mine = times[times["algorithm"] == a]["time"].to_numpy(dtype=float)
            if not len(mine):
                continue
            done = np.sort(mine[np.isfinite(mine)])
            share = np.searchsorted(done, grid, side="right") / len(mine)
            a_ax.step(grid, share, where="post", label=label(a), color=_colour(a, names))
        a_ax.set_xscale("log")
        a_ax.set_ylim(0, 1.02)
        a_ax.set_title(f"target: {title}", fontsize=9)
        a_ax.set_xlabel("evaluations" if axis == "evaluations" else "seconds (wall clock)")
        a_ax.grid(alpha=0.3)
    axes[0].set_ylabel("share of runs that reached the target")
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=min(6, len(labels)), fontsize=7,
                   frameon=False, bbox_to_anchor=(0.5, -0.04))  # fmt: skip
    else:
        fig.text(0.5, 0.5, f"no run recorded {axis}", ha="center")
    return fig


def budget_curve(runs: Sequence[tuple[np.ndarray, np.ndarray, float]], grid: np.ndarray
                 ) -> np.ndarray:  # fmt: skip
    """Gap (%) of each run's best-so-far at each budget of ``grid``: rows runs, columns grid."""
    out = np.empty((len(runs), len(grid)))
    for k, (ev, best, upper) in enumerate(runs):
        idx = np.searchsorted(ev, grid, side="right") - 1
        b = np.where(idx >= 0, best[np.clip(idx, 0, None)], 0.0)
        out[k] = 100.0 * (upper - np.minimum(b, upper)) / upper
    return out


def plot_fixed_budget(g: pd.DataFrame, names: Sequence[str], axes: Any = None) -> Any:
    """Median gap against evaluations with the interquartile band, a panel per scenario."""
    sides = sorted(g["side"].unique())
    if axes is None:
        cols = min(3, max(1, len(sides)))
        rows = int(math.ceil(len(sides) / cols)) if sides else 1
        fig, grid_axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
        axes = list(grid_axes.flat)
        for extra in axes[len(sides):]:
            extra.set_visible(False)
    fig = axes[0].figure
    drawn = False
    for ax, side in zip(axes, sides, strict=False):
        sub = g[g["side"] == side]
        for a in ordered(names):
            runs = []
            for r in sub[sub["algorithm"] == a].itertuples():
                ev, best, _ = _points(_history(r.history))
                if len(ev):
                    runs.append((ev, best, float(r.upper)))
            if not runs:
                continue
            top = max(float(ev[-1]) for ev, _, _ in runs)
            low = max(1.0, min(float(ev[0]) for ev, _, _ in runs))
            grid = np.unique(np.geomspace(low, max(top, low), 150))
            gaps = budget_curve(runs, grid)
            q25, med, q75 = np.percentile(gaps, [25, 50, 75], axis=0)
            colour = _colour(a, names)
            ax.plot(grid, med, color=colour, lw=1.3, label=label(a))
            ax.fill_between(grid, q25, q75, color=colour, alpha=0.2, lw=0)
            drawn = True
        ax.set_xscale("log")
        ax.set_title(f"{side}x{side}", fontsize=9)
        ax.set_xlabel("evaluations")
        ax.set_ylabel("gap of best-so-far (%)")
        ax.grid(alpha=0.3)
    if drawn:
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=min(6, len(labels)), fontsize=7,
                   frameon=False, bbox_to_anchor=(0.5, -0.03))  # fmt: skip
    else:
        fig.text(0.5, 0.5, "no run recorded evaluations", ha="center")
    return fig


def plot_gap_boxes(g: pd.DataFrame, names: Sequence[str], axes: Any = None) -> Any:
    """Box plots of the final gap of every run: a box per algorithm, a panel per scenario."""
    sides = sorted(g["side"].unique())
    algs = [a for a in ordered(names) if a in set(g["algorithm"])]
    if axes is None:
        cols = min(3, max(1, len(sides)))
        rows = int(math.ceil(len(sides) / cols)) if sides else 1
        width = max(4.2, 0.45 * len(algs) + 1.5)
        fig, grid_axes = plt.subplots(rows, cols, figsize=(width * cols, 3.4 * rows),
                                      squeeze=False)  # fmt: skip
        axes = list(grid_axes.flat)
        for extra in axes[len(sides):]:
            extra.set_visible(False)
    fig = axes[0].figure
    for ax, side in zip(axes, sides, strict=False):
        sub = g[g["side"] == side]
        data = [sub[sub["algorithm"] == a]["gap"].to_numpy(dtype=float) for a in algs]
        keep = [(a, d) for a, d in zip(algs, data, strict=True) if len(d)]
        if keep:
            box = ax.boxplot([d for _, d in keep], patch_artist=True, widths=0.6)
            ax.set_xticks(range(1, len(keep) + 1), [label(a) for a, _ in keep],
                          rotation=60, ha="right", fontsize=7)  # fmt: skip
            for patch, (a, _) in zip(box["boxes"], keep, strict=True):
                patch.set_facecolor(_colour(a, names))
                patch.set_alpha(0.6)
        ax.set_title(f"{side}x{side}", fontsize=9)
        ax.set_ylabel("gap to the reference (%)")
        ax.grid(alpha=0.3, axis="y")
    return fig


def gaps_percent(rows: pd.DataFrame, instances: Sequence[Instance],
                 refs: pd.DataFrame) -> pd.DataFrame:  # fmt: skip
    """The finished runs with their reference and gap (:func:`grassland.app.report.load.gaps`),
    the gap in percent as these figures show it."""
    sc = load.scored(load.sort_runs(rows), instances)
    if not len(sc):
        return sc
    g = load.gaps(sc, load.reference_of(sc, refs))
    return g.assign(gap=100.0 * g["gap"])


def write_campaign(c: load.Campaign, out_dir: Path) -> list[Path]:
    """Write the figures of :data:`FIGURES` of a campaign under ``out_dir`` from its gaps,
    computed once by the :class:`~grassland.app.report.load.Campaign`; returns the paths."""
    g = c.gaps.assign(gap=100.0 * c.gaps["gap"]) if len(c.gaps) else c.gaps
    return write_gaps(g, out_dir, c.algorithms)


def write_all(
    rows: pd.DataFrame,
    instances: Sequence[Instance],
    refs: pd.DataFrame,
    out_dir: Path,
    *,
    algorithms: Sequence[str],
) -> list[Path]:
    """The figures of :data:`FIGURES` from store rows, instances and references (what
    :func:`write_campaign` draws from a ``Campaign``); returns the paths written."""
    return write_gaps(gaps_percent(rows, instances, refs), out_dir, algorithms)


def write_gaps(g: pd.DataFrame, out_dir: Path, algorithms: Sequence[str]) -> list[Path]:
    """Write the figures of :data:`FIGURES` of the runs ``g`` with their gaps in percent
    (:func:`gaps_percent`); returns the paths written."""
    if not len(g):
        return []
    written: list[Path] = []
    for axis in ("evaluations", "seconds"):
        fig = plot_ecdf(g, algorithms, axis)
        fig.suptitle(f"Runs that reached the target within a budget of {axis}", fontsize=10)
        fig.tight_layout(rect=(0, 0.06, 1, 0.95))
        written += save_figure(fig, out_dir, f"ecdf_{axis}")
    fig = plot_fixed_budget(g, algorithms)
    fig.suptitle("Gap of the best-so-far: median and 25-75 % band over runs", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    written += save_figure(fig, out_dir, "fixed_budget")
    fig = plot_gap_boxes(g, algorithms)
    fig.suptitle("Final gap of every run to the reference", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    written += save_figure(fig, out_dir, "gap_boxplots")
    return written
