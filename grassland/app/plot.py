"""``grassland plot INSTANCE [SOLUTION] --out FILE.png``: draw an instance and a plan.

The plan is drawn as the tour from the base and back, legs numbered in visiting order with an
arrow for the direction of flight, each area labelled ``id: sigma/c`` and sized by the share of
its capacity sown; areas that are not restorable are grey crosses. Without a solution only the
instance is drawn (areas coloured by degradation, sized by capacity). The plan is re-scored by the
core evaluator and its restored total and energy are in the title (``INFEASIBLE`` when it breaks
a constraint).

The ``plot_*`` functions take the data and an optional matplotlib axes and return the axes; they
never write files. :func:`command` writes the PNG atomically.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import Instance, read_instance
from grassland.core.io import atomic_write_bytes
from grassland.core.solution import read_plan

#: Axis label: the paper states no length unit ("uniform units"); coordinates are as in the file.
LENGTH_UNIT = "distance units of the instance file"


def _figures() -> Any:
    """:mod:`grassland.app.figures`: matplotlib's pyplot with the file backend (Agg) as
    ``plt``, and ``figure_bytes``."""
    from grassland.app import figures  # heavy: matplotlib; plot --help starts without it

    return figures


def _pyplot() -> Any:
    return _figures().plt


def _axes(ax: Any) -> Any:
    if ax is not None:
        return ax
    _, ax = _pyplot().subplots(figsize=(7.5, 6.5))
    return ax


def plot_areas(inst: Instance, ax: Any = None, *, colour_by_degradation: bool = True) -> Any:
    """The base and the areas: restorable ones as discs (coloured by degradation, size by
    capacity), the others as grey crosses. Returns the axes."""
    ax = _axes(ax)
    trip = [a for a in inst.areas if a.restorable]
    if trip and colour_by_degradation:
        cap = max(a.capacity for a in trip)
        sc = ax.scatter([a.x for a in trip], [a.y for a in trip],
                        s=[40 + 160 * a.capacity / cap for a in trip],
                        c=[a.degradation for a in trip], cmap="YlOrBr", vmin=0.3, vmax=0.8,
                        edgecolors="k", linewidths=0.5, zorder=3)  # fmt: skip
        ax.figure.colorbar(sc, ax=ax, shrink=0.8, label="degradation l_i (restorable 0.3-0.8)")
        for a in trip:
            ax.annotate(f"{a.id} (c={a.capacity})", (a.x, a.y), textcoords="offset points",
                        xytext=(5, 5), fontsize=7)  # fmt: skip
    return _finish(ax, inst, "base")


def plot_plan(inst: Instance, tour_ids: Sequence[int], sigma: Sequence[int], ax: Any = None
              ) -> Any:  # fmt: skip
    """The plan: legs in visiting order with direction arrows and leg numbers, each area with
    ``id: sigma/c`` and a disc sized by ``sigma / c``. Returns the axes."""
    ax = _axes(ax)
    by_id = {a.id: a for a in inst.areas}
    pts = [inst.base] + [(by_id[i].x, by_id[i].y) for i in tour_ids] + [inst.base]
    for leg, (p, q) in enumerate(zip(pts[:-1], pts[1:], strict=True), 1):
        ax.annotate("", xy=q, xytext=p, zorder=2,
                    arrowprops={"arrowstyle": "-|>", "color": "tab:blue", "lw": 1.2,
                                "shrinkA": 6, "shrinkB": 6, "mutation_scale": 12})  # fmt: skip
        mid = ((p[0] + q[0]) / 2, (p[1] + q[1]) / 2)
        ax.annotate(str(leg), mid, fontsize=6, color="tab:blue", ha="center", va="center",
                    bbox={"boxstyle": "circle,pad=0.15", "fc": "white", "ec": "tab:blue",
                          "lw": 0.5})  # fmt: skip
    for i, s in zip(tour_ids, sigma, strict=True):
        a = by_id[i]
        share = s / max(a.capacity, 1)
        ax.scatter([a.x], [a.y], s=40 + 200 * share, c=[[0.1, 0.35 + 0.55 * share, 0.1]],
                   edgecolors="k", linewidths=0.5, zorder=3)  # fmt: skip
        ax.annotate(f"{i}: {s}/{a.capacity}", (a.x, a.y), textcoords="offset points",
                    xytext=(6, 6), fontsize=7)  # fmt: skip
    return _finish(ax, inst, "base (start and end)")


def _finish(ax: Any, inst: Instance, base_label: str) -> Any:
    """The skipped areas as grey crosses, the base, the axis labels and legend; returns ``ax``."""
    rest = [a for a in inst.areas if not a.restorable]
    if rest:
        ax.scatter([a.x for a in rest], [a.y for a in rest], marker="x", c="grey", zorder=3,
                   label="not restorable (skipped)")  # fmt: skip
    ax.scatter([inst.base[0]], [inst.base[1]], marker="s", s=80, c="tab:red", zorder=4,
               label=base_label)  # fmt: skip
    ax.set_xlabel(f"x ({LENGTH_UNIT})")
    ax.set_ylabel(f"y ({LENGTH_UNIT})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.25)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best")
    return ax


def figure_png(inst: Instance, plan: tuple[list[int], list[int]] | None, title: str) -> bytes:
    """PNG bytes of the instance (and the plan), without embedded dates (byte-stable)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    if plan is None:
        plot_areas(inst, ax)
    else:
        plot_plan(inst, plan[0], plan[1], ax)
    ax.set_title(title, fontsize=9)
    try:
        return _figures().figure_bytes(fig, "png")
    finally:
        plt.close(fig)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("instance", type=Path)
    p.add_argument("solution", type=Path, nargs="?", default=None)
    p.add_argument("--out", "-o", type=Path, required=True, help="the PNG file to write")


def command(args: argparse.Namespace) -> int:
    if args.out.suffix.lower() != ".png":
        raise InputError(f"--out: expected a .png file name, got {args.out}")
    inst = read_instance(args.instance)
    plan = None
    if args.solution is None:
        title = f"{inst.name}: {inst.n} restorable area(s), battery {inst.battery_capacity:g}"
    else:
        tour, sigma = read_plan(inst, args.solution)
        if tour.size == 0:
            raise InputError(f"{args.solution}: the solution holds no plan (none was found)")
        ev = evaluate(inst, tour, sigma)
        plan = (inst.tour_to_ids(tour), [int(s) for s in sigma])
        verdict = "feasible" if ev.feasible else "INFEASIBLE: " + "; ".join(ev.violations)
        title = (f"{inst.name}: restored {ev.restored}, energy {ev.total:.4g} of "
                 f"{inst.battery_capacity:.4g} ({verdict})\nlabels: area id: sigma/capacity; "
                 "numbered arrows: the legs in visiting order")  # fmt: skip
    data = figure_png(inst, plan, title)
    atomic_write_bytes(args.out, data)
    if not getattr(args, "quiet", False):
        print(f"wrote {args.out}", file=sys.stderr)
    return 0
