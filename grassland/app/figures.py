"""Figures of a campaign (matplotlib, Agg backend), each written as PNG and PDF.

- ``convergence_generations`` / ``convergence_evaluations``: mean best-so-far restored total
  against generations and against evaluations, one panel per scenario, one line per algorithm,
  from the run histories (a run that stopped early keeps its last best; the evaluations axis is a
  common grid on which each run's best-so-far is a step function);
- ``paths``: per scenario, the shortest and the optimal path drawn on the grassland, with sigma
  written at each area;
- ``performance_profile``: for each x, the share of instances whose mean gap is at most x %;
- ``critical_difference``: the Friedman test's mean ranks with Nemenyi's groups (scikit-posthocs).
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from grassland.app import algorithms  # noqa: E402
from grassland.app.report.load import Campaign  # noqa: E402
from grassland.app.report.names import PALETTE, colour_index, label, ordered  # noqa: E402
from grassland.app.report.plans import ScenarioPlans  # noqa: E402
from grassland.core.instance import Instance  # noqa: E402
from grassland.core.io import atomic_write_bytes  # noqa: E402
from grassland.core.result import History  # noqa: E402


def _style(name: str, names: Sequence[str]) -> dict[str, Any]:
    """The algorithm's colour (:func:`grassland.app.report.names.colour_index`, shared by every
    figure); solid for cooperative, dashed for the others."""

    colour = plt.get_cmap(PALETTE)(colour_index(name))  # by name: one colour in every figure
    kind = algorithms.REGISTRY[name].kind if name in algorithms.REGISTRY else ""
    return {"color": colour, "ls": "-" if kind == "cooperative" else "--"}


#: Metadata left out of the files so that the same data give the same bytes (no dates).
_STABLE_METADATA = {"png": {"Software": None}, "pdf": {"CreationDate": None, "Producer": None}}
#: Resolution of every PNG the suite draws.
PNG_DPI = 130


def figure_bytes(fig: Any, fmt: str) -> bytes:
    """``fig`` as ``fmt`` (``png`` or ``pdf``) bytes, tight, without embedded dates: the same
    figure gives the same bytes."""
    extra = {"dpi": PNG_DPI} if fmt == "png" else {}
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, bbox_inches="tight", metadata=_STABLE_METADATA[fmt], **extra)
    return buf.getvalue()


def save_figure(fig: Any, out_dir: Path, stem: str,
                formats: Sequence[str] = ("png", "pdf")) -> list[Path]:  # fmt: skip
    """The one figure writer of the suite: ``out_dir/stem.{png,pdf}``, each written atomically
    and byte-stable (:func:`figure_bytes`); closes ``fig``. Returns the paths written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    try:
        for fmt in formats:
            path = out_dir / f"{stem}.{fmt}"
            atomic_write_bytes(path, figure_bytes(fig, fmt))
            paths.append(path)
    finally:
        plt.close(fig)
    return paths


def _panels(k: int) -> tuple[Any, list[Any]]:
    cols = min(3, max(1, k))
    rows = int(np.ceil(k / cols)) if k else 1
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for ax in axes.flat[k:]:
        ax.set_visible(False)
    return fig, list(axes.flat)


def histories(column: Any) -> list[History | None]:
    """The typed histories of a frame's ``history`` column (stored dicts read by
    :meth:`History.from_dict`, histories as they are; a run without one, or with one that does
    not read, is ``None``)."""
    out: list[History | None] = []
    for value in column:
        if isinstance(value, History):
            out.append(value)
            continue
        try:
            out.append(History.from_dict(value) if isinstance(value, Mapping) else None)
        except ValueError:
            out.append(None)
    return out


def mean_curve_generations(runs: Sequence[History | Mapping[str, object] | None]) -> np.ndarray:
    """Mean best-so-far per generation; shorter runs are padded with their last best."""
    curves = [np.maximum.accumulate(np.asarray(h.generations, float))
              for h in histories(runs) if h is not None and h.generations]  # fmt: skip
    if not curves:
        return np.zeros(0)
    length = max(len(c) for c in curves)
    padded = [np.concatenate([c, np.full(length - len(c), c[-1])]) for c in curves]
    return np.mean(padded, axis=0)  # type: ignore[no-any-return]


def mean_curve_evaluations(
    runs: Sequence[History | Mapping[str, object] | None], points: int = 200
) -> tuple[np.ndarray, np.ndarray]:
    """Common evaluation grid and the mean best-so-far on it (step functions; 0 before the
    first recorded point)."""
    arrays = [np.asarray(h.evaluations, float) for h in histories(runs)
              if h is not None and h.evaluations]  # fmt: skip
    tracks = [r for r in arrays if r.ndim == 2 and r.shape[1] == 2 and len(r)]
    if not tracks:
        return np.zeros(0), np.zeros(0)
    top = max(float(r[:, 0].max()) for r in tracks)
    low = max(1.0, min(float(r[:, 0].min()) for r in tracks))
    grid = np.unique(np.geomspace(low, max(top, low), points))
    vals = []
    for r in tracks:
        order = np.argsort(r[:, 0], kind="stable")
        ev, best = r[order, 0], np.maximum.accumulate(r[order, 1])
        idx = np.searchsorted(ev, grid, side="right") - 1
        vals.append(np.where(idx >= 0, best[np.clip(idx, 0, None)], 0.0))
    return grid, np.mean(vals, axis=0)


def convergence(sc: pd.DataFrame, names: Sequence[str], out_dir: Path) -> list[Path]:
    sides = sorted(sc["side"].unique())
    written: list[Path] = []
    recorded = any(h is not None and (h.generations or h.evaluations)
                   for h in histories(sc["history"]))  # fmt: skip
    for kind in ("generations", "evaluations"):
        fig, axes = _panels(len(sides))
        drawn = False
        for ax, side in zip(axes, sides, strict=False):
            sub = sc[sc["side"] == side]
            for a in ordered(names):
                hs = histories(sub[sub["algorithm"] == a]["history"])
                if kind == "generations":
                    y = mean_curve_generations(hs)
                    x = np.arange(1, len(y) + 1)
                else:
                    x, y = mean_curve_evaluations(hs)
                if len(y):
                    ax.plot(x, y, label=label(a), lw=1.3, **_style(a, names))
                    drawn = True
            ax.set_title(f"{side}x{side}")
            ax.set_xlabel(kind)
            ax.set_ylabel("mean best restored")
            if kind == "evaluations":
                ax.set_xscale("log")
            ax.grid(alpha=0.3)
        if not drawn and not recorded:  # no run recorded a history (greedy alone): no figure
            plt.close(fig)
            for ext in ("png", "pdf"):  # nor one left from an earlier write
                (out_dir / f"convergence_{kind}.{ext}").unlink(missing_ok=True)
            continue
        if drawn:
            handles, labels = next(iter(axes)).get_legend_handles_labels()
            fig.legend(handles, labels, loc="lower center", ncol=min(6, len(labels) or 1),
                       bbox_to_anchor=(0.5, -0.02), frameon=False)  # fmt: skip
        else:
            fig.text(0.5, 0.01, f"no run recorded a history of {kind}", ha="center")
        fig.suptitle(f"Mean best-so-far against {kind}")
        fig.tight_layout(rect=(0, 0.06, 1, 0.96))
        written += save_figure(fig, out_dir, f"convergence_{kind}")
    return written


def _draw_plan(
    ax: Any, inst: Instance, ids: Sequence[int], sigma: Sequence[int], title: str
) -> None:
    xy = {a.id: (a.x, a.y) for a in inst.areas}
    caps = {a.id: a.capacity for a in inst.areas}
    pts = [inst.base] + [xy[i] for i in ids] + [inst.base]
    ax.plot(*zip(*pts, strict=True), "-", color="tab:blue", lw=1.2, zorder=1)
    for (x0, y0), (x1, y1) in zip(pts, pts[1:], strict=False):  # the direction of flight
        mid = (x0 + 0.55 * (x1 - x0), y0 + 0.55 * (y1 - y0))
        ax.annotate("", xy=mid, xytext=(x0, y0), zorder=1,
                    arrowprops={"arrowstyle": "-|>", "color": "tab:blue", "lw": 1.2,
                                "mutation_scale": 14, "shrinkA": 0, "shrinkB": 0})  # fmt: skip
    for i, s in zip(ids, sigma, strict=False):
        x, y = xy[i]
        share = s / max(caps[i], 1)
        ax.scatter([x], [y], s=30 + 170 * share, c=[[0.1, 0.6 * share + 0.3, 0.1]],
                   edgecolors="k", linewidths=0.5, zorder=2)  # fmt: skip
        ax.annotate(f"{i}:{s}", (x, y), textcoords="offset points", xytext=(5, 5), fontsize=10)
    for a in inst.areas:
        if not a.restorable:
            ax.scatter([a.x], [a.y], marker="x", c="grey", zorder=2)
    ax.scatter([inst.base[0]], [inst.base[1]], marker="s", c="tab:red", s=50, zorder=3)
    ax.set_title(title, fontsize=11)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.2)


def paths(
    instances: Sequence[Instance], plans: dict[str, ScenarioPlans], out_dir: Path
) -> list[Path]:
    by_name = {i.name: i for i in instances}
    scen = [s for s, p in plans.items() if p.shortest is not None or p.optimal is not None]
    # two scenarios per row (shortest and optimal side by side): 6 scenarios are 3 rows of 4
    per_row = 2 if len(scen) > 1 else 1
    rows = max(1, -(-len(scen) // per_row))
    fig, grid = plt.subplots(rows, 2 * per_row, figsize=(8 * per_row, 6.2 * rows),
                             squeeze=False)  # fmt: skip
    cells = [grid[r][c:c + 2] for r in range(rows) for c in range(0, 2 * per_row, 2)]
    for pair in cells[len(scen):]:
        for ax in pair:
            ax.set_visible(False)
    axes = cells or [grid[0]]
    for row, s in zip(axes, scen, strict=False):
        inst = by_name[plans[s].instance]
        for ax, kind in zip(row, ("shortest", "optimal"), strict=True):
            plan = getattr(plans[s], kind)
            if plan is not None:
                _draw_plan(ax, inst, plan.ids, plan.sigma,
                           f"{s} {inst.name}\n{kind} path, restored {sum(plan.sigma)}")  # fmt: skip
            else:
                ax.set_visible(False)
    if not scen:
        grid[0][0].set_visible(True)
        grid[0][0].text(0.5, 0.5, "no plan to draw", ha="center")
    fig.suptitle("Shortest and optimal paths (label id:sigma; marker size ~ sigma / capacity; "
                 "arrows: direction of flight from the base, red square)", fontsize=13)
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    return save_figure(fig, out_dir, "paths")


def performance_profile(g: pd.DataFrame, names: Sequence[str], out_dir: Path) -> list[Path]:
    fig, ax = plt.subplots(figsize=(6, 4))
    per = 100.0 * g.groupby(["algorithm", "instance"])["gap"].mean()  # fractions, shown in %
    top = max(1.0, float(per.max()) if len(per) else 1.0)
    x = np.linspace(0.0, top * 1.05, 400)
    for a in ordered(names):
        if a not in per.index.get_level_values(0):
            continue
        vals = np.sort(per.loc[a].to_numpy())
        share = np.searchsorted(vals, x + 1e-9, side="right") / len(vals)
        ax.step(x, share, where="post", label=label(a), **_style(a, names))
    ax.set_xlabel("mean gap to the reference (%)")
    ax.set_ylabel("share of instances within x %")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("Performance profile")
    return save_figure(fig, out_dir, "performance_profile")


def critical_difference(c: Campaign, out_dir: Path) -> list[Path]:
    """Mean ranks of the Friedman test on a line; algorithms whose ranks do not differ
    significantly (Nemenyi, 0.05) joined by a bar (scikit-posthocs' diagram)."""
    import scikit_posthocs as sp  # optional: the Nemenyi test only

    f = c.friedman
    fig, ax = plt.subplots(figsize=(7, 2.6 + 0.12 * (0 if f is None else len(f.ranks))))
    if f is None:
        ax.text(0.5, 0.5, "fewer than three algorithms or two instances: no test", ha="center")
        ax.set_axis_off()
    else:
        ranks = f.ranks.rename(index=label)
        sig = f.nemenyi.rename(index=label, columns=label)
        sp.critical_difference_diagram(ranks, sig, ax=ax, label_fmt_left="{label} ({rank:.2f})",
                                       label_fmt_right="({rank:.2f}) {label}")  # fmt: skip
        ax.set_title(f"Mean ranks over {f.blocks} instances (1 = most restored); Friedman "
                     f"p = {f.p:.2g}, Nemenyi CD = {f.cd:.2f}", fontsize=9, pad=22)  # fmt: skip
    fig.tight_layout()
    return save_figure(fig, out_dir, "critical_difference")


def write_all(c: Campaign, out_dir: Path) -> list[Path]:
    """Write every figure of the campaign under ``out_dir``; returns the paths written."""
    if not len(c.scored):
        return []
    written = convergence(c.scored, c.algorithms, out_dir)
    written += paths(c.instances, c.plans, out_dir)
    written += performance_profile(c.gaps, c.algorithms, out_dir)
    written += critical_difference(c, out_dir)
    return written
