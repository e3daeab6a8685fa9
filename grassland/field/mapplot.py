"""Map figures of a field plan (matplotlib, Agg): areas, circles, visit order, arrows, scale bar.

Plot functions take the data and an axes and never write files; :func:`figure_png` renders a
figure to PNG bytes for the caller to write atomically.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.collections import EllipseCollection, PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .mission import TripPlan  # noqa: E402
from .model import FieldModel  # noqa: E402

_COLOURS = plt.get_cmap("tab10")


def _rings(geom: object) -> list[np.ndarray]:
    polys = list(getattr(geom, "geoms", [geom]))
    return [np.asarray(p.exterior.coords) for p in polys]


def plot_areas(ax: Axes, model: FieldModel, labels: frozenset[int] | None = None) -> None:
    """Area outlines, shaded by degradation; skipped areas hatched; ids at the seeding centres
    (of every area, or of the area indices in ``labels``). One collection per kind, not a patch
    per area: on a 200-area site 24 maps of 200 patches and labels were most of the command."""
    skipped = dict(model.skipped)
    cmap = plt.get_cmap("YlOrBr")
    for hatched in (False, True):
        rings, faces = [], []
        for a in model.site.areas:
            if (a.id in skipped) != hatched:
                continue
            for ring in _rings(a.polygon):
                rings.append(ring)
                faces.append(cmap(0.15 + 0.7 * a.degradation))
        if rings:
            ax.add_collection(
                PolyCollection(rings, closed=True, facecolors=faces, edgecolors="0.35",
                               linewidths=0.8, alpha=0.55, hatch="//" if hatched else None),
                autolim=False,
            )  # fmt: skip
    for i, a in enumerate(model.site.areas):
        if labels is not None and i not in labels:
            continue
        label = f"{a.id}" + (" (skipped)" if a.id in skipped else "")
        ax.annotate(label, a.centre, xytext=(0, -11), textcoords="offset points",
                    ha="center", fontsize=7, color="0.25")  # fmt: skip


def plot_circles(ax: Axes, circles: np.ndarray, r: float, colour: object, alpha: float) -> None:
    """Discs of radius ``r`` metres at ``circles`` (one collection in data units: a site of
    a thousand circles on 24 maps would spend most of the command building patch objects)."""
    xy = np.asarray(circles, dtype=float).reshape(-1, 2)
    if not len(xy):
        return
    ax.add_collection(
        EllipseCollection(
            widths=2.0 * r,
            heights=2.0 * r,
            angles=0.0,
            units="xy",
            offsets=xy,
            offset_transform=ax.transData,
            facecolor=colour,
            edgecolor="none",
            alpha=alpha,
        ),  # fmt: skip
        autolim=False,  # the frame sets the limits
    )


def plot_trip(ax: Axes, model: FieldModel, plan: TripPlan, colour: object, label: str) -> None:
    """Arrows along the trip's legs (seeding centres), the visit order, its circles."""
    plot_circles(ax, _trip_circles([plan]), model.profile.circle_radius_m, colour, 0.75)
    # plain (x, y) tuples: matplotlib's stubs type annotate's points as tuple[float, float]
    origin = (0.0, 0.0)
    pts: list[tuple[float, float]] = [origin]
    pts += [model.site.areas[s.area].centre for s in plan.stops]
    pts.append(origin)
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        ax.annotate("", xy=b, xytext=a,
                    arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.3,
                                "shrinkA": 4, "shrinkB": 6, "mutation_scale": 11})  # fmt: skip
    for k, p in enumerate(pts[1:-1], start=1):
        ax.annotate(f"{label}{k}", p, ha="center", va="center", fontsize=8, color="white",
                    bbox={"boxstyle": "circle,pad=0.25", "fc": colour, "ec": "none"})  # fmt: skip


def _trip_circles(plans: Sequence[TripPlan]) -> np.ndarray:
    """The centres of every circle of ``plans``, one array (one collection to draw)."""
    parts = [np.asarray(s.circles, dtype=float).reshape(-1, 2) for p in plans for s in p.stops]
    return np.vstack(parts) if parts else np.zeros((0, 2))


def _nice_length(span: float) -> float:
    """The largest round length (1, 2 or 5 times a power of ten) not above a quarter of ``span``."""
    target = span / 4.0
    mag = 10 ** np.floor(np.log10(target))
    return float(max(step * mag for step in (1, 2, 5) if step * mag <= target))


def plot_scale_bar(ax: Axes) -> None:
    """A scale bar in metres in the lower right corner."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    length = _nice_length(x1 - x0)
    x, y = x1 - 0.05 * (x1 - x0) - length, y0 + 0.04 * (y1 - y0)
    ax.plot([x, x + length], [y, y], color="k", lw=3, solid_capstyle="butt")
    ax.text(x + length / 2, y + 0.015 * (y1 - y0), f"{length:g} m", ha="center", va="bottom",
            fontsize=8)  # fmt: skip


def _frame(ax: Axes, model: FieldModel) -> None:
    xy = np.vstack([np.asarray(a.polygon.bounds).reshape(2, 2) for a in model.site.areas]
                   + [np.zeros((1, 2))])  # fmt: skip
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = 0.08 * float(max(hi - lo)) + 10.0
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("metres east of the base")
    ax.set_ylabel("metres north of the base")
    ax.plot([0], [0], marker="^", ms=11, color="k", zorder=5)
    ax.annotate("base", (0, 0), xytext=(7, -3), textcoords="offset points", fontsize=8)
    ax.grid(alpha=0.25)


def plan_figure(model: FieldModel, plans: Sequence[TripPlan], focus: int | None = None) -> Figure:
    """The map of one trip (``focus`` = its number) or of every trip (``focus`` None)."""
    fig, ax = plt.subplots(figsize=(8, 7))
    # a trip's map labels its own areas: the other ids of a large site are only clutter there
    own = None if focus is None else frozenset(
        s.area for p in plans if p.number == focus for s in p.stops)  # fmt: skip
    plot_areas(ax, model, own)
    r = model.profile.circle_radius_m
    if focus is not None:  # other trips' circles, faint, so the operator sees what is sown
        others = _trip_circles([p for p in plans if p.number != focus])
        plot_circles(ax, others, r, "0.35", 0.45)
    for plan in plans:
        colour = _COLOURS((plan.number - 1) % 10)
        if focus is None:
            plot_trip(ax, model, plan, colour, f"{plan.number}.")
        elif plan.number == focus:
            plot_trip(ax, model, plan, colour, "")
    _frame(ax, model)
    plot_scale_bar(ax)
    p = model.profile
    if focus is None:
        total = sum(pl.evaluation.restored for pl in plans)
        energy = sum(pl.evaluation.total for pl in plans)
        title = (f"{model.site.name}: {len(plans)} trip(s), {total} unit circles, "
                 f"{energy / 1e6:.2f} MJ ({p.name})")  # fmt: skip
    else:
        pl = next(pl for pl in plans if pl.number == focus)
        title = (f"{model.site.name} trip {focus} of {len(plans)}: {pl.evaluation.restored} "
                 f"circles, {pl.seed_kg:.1f} kg seed, {pl.evaluation.total / 1e6:.2f} MJ, "
                 f"{pl.flight_time_s / 60:.1f} min ({p.name})")  # fmt: skip
    ax.set_title(title, fontsize=9)
    fig.text(0.01, 0.005,
             ("numbers: trip.stop" if focus is None else "numbers: stop")
             + " in visiting order; dots: unit circles sown"
             + (" (grey: on other trips)" if focus is not None else "")
             + "; shade: degradation; hatched: skipped", fontsize=7, color="0.3")  # fmt: skip
    # fixed margins: tight_layout costs more than the drawing itself
    fig.subplots_adjust(left=0.1, right=0.98, top=0.95, bottom=0.1)
    return fig


def figure_png(fig: Figure) -> bytes:
    """PNG bytes of ``fig`` (closes it). No date is embedded, so same plan, same bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()
