"""Rendering of report tables: markdown (tabulate), CSV (pandas) and LaTeX booktabs.

A table with several metrics per algorithm (``Table.metrics``: Best / Avg / SD, best gap / mean
gap) is written as one markdown table per metric and as one long-format CSV (a row per scenario
or instance and algorithm, a column per metric); its paper-shaped wide form, every metric of every
algorithm side by side, is kept only in LaTeX, scaled to the page width (``\\resizebox``, needs
``graphicx``) and turned sideways when it has more than :data:`SIDEWAYS_COLUMNS` columns
(``sidewaystable``, needs ``rotating``). The best value of each row (``Table.better``: highest
restored total, lowest gap) is bold in markdown and LaTeX, ties included (equal as printed).

Fractions (the columns a table lists in ``percent``) become percent here, and nowhere else.
LaTeX is written by :func:`to_latex` rather than by pandas or tabulate: neither writes booktabs'
grouped headers (``\\multicolumn`` with ``\\cmidrule`` under each group).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tabulate import tabulate

from grassland.app.report.tables import Table
from grassland.core.io import atomic_write_text

#: Significant digits of a percent computed from a fraction: 100 * ((U - C) / U) is not always
#: the double nearest 100 (U - C) / U, and the noise must not reach a table (20.000000000000004).
PERCENT_DIGITS = 12
#: Wider LaTeX tables are set sideways (a landscape page).
SIDEWAYS_COLUMNS = 20
#: LaTeX tables with more columns are scaled to the page width.
SCALED_COLUMNS = 10


def percent(v: Any) -> Any:
    """A fraction as percent, rounded to :data:`PERCENT_DIGITS` significant digits."""
    if isinstance(v, float | np.floating) and math.isfinite(float(v)):
        return float(f"{100.0 * float(v):.{PERCENT_DIGITS}g}")
    return v


def shown(t: Table) -> pd.DataFrame:
    """The frame as rendered: the percent columns' fractions in percent."""
    frame = t.frame.copy()
    for col in t.percent:
        if col in frame.columns:
            frame[col] = [percent(v) for v in frame[col]]
    return frame


def cell(v: Any, digits: int, fmt: str | None = None) -> str:
    """One value as printed: integers without decimals, floats with ``digits`` (or the format
    spec ``fmt``), NaN as a dash."""
    if fmt is not None and isinstance(v, float | np.floating) and math.isfinite(float(v)):
        return format(float(v), fmt)
    if v is None:
        return "–"
    if isinstance(v, bool | np.bool_):
        return str(bool(v))
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        if math.isnan(float(v)):
            return "–"
        if float(v).is_integer() and abs(float(v)) < 1e15:
            return str(int(v))
        return f"{float(v):.{digits}f}"
    return str(v)


def _flat_columns(frame: pd.DataFrame) -> list[str]:
    if isinstance(frame.columns, pd.MultiIndex):
        return [" ".join(str(x) for x in c if str(x)) for c in frame.columns]
    return [str(c) for c in frame.columns]


def _index_tuples(frame: pd.DataFrame) -> list[tuple[str, ...]]:
    return [tuple(map(str, i)) if isinstance(i, tuple) else (str(i),) for i in frame.index]


def _number(v: Any) -> float | None:
    if isinstance(v, bool | np.bool_) or not isinstance(v, int | float | np.integer | np.floating):
        return None
    return None if math.isnan(float(v)) else float(v)


def _bold_mask(frame: pd.DataFrame, better: str | None, columns: list[Any],
               digits: int) -> pd.DataFrame:  # fmt: skip
    """True where a cell holds its row's best value among ``columns`` (as printed)."""
    mask = pd.DataFrame(False, index=frame.index, columns=frame.columns)
    if better not in ("max", "min") or len(columns) < 2:
        return mask
    for i in range(len(frame)):
        vals = {c: _number(frame.iloc[i][c]) for c in columns}
        nums = [v for v in vals.values() if v is not None]
        if len(nums) < 2:
            continue
        best = round(max(nums) if better == "max" else min(nums), digits)
        for c, v in vals.items():
            if v is not None and round(v, digits) == best:  # equal as printed
                mask.iloc[i, frame.columns.get_loc(c)] = True
    return mask


# --- one metric per table -------------------------------------------------------------------


def metric_tables(t: Table) -> list[Table]:
    """``t`` split into one flat table per metric (``t`` itself when it has no metrics)."""
    if not t.metrics:
        return [t]
    frame = t.frame
    shared = [c for c in frame.columns if c[0] in t.shared]
    out = []
    for m in t.metrics:
        cols = [c for c in frame.columns if c[1] == m and c[0] not in t.shared]
        sub = frame[shared + cols].copy()
        sub.columns = [" ".join(map(str, c)) for c in shared] + [str(c[0]) for c in cols]
        pct = tuple(str(c[0]) for c in cols if c in t.percent)
        out.append(Table(f"{t.name}_{m.replace(' ', '_').lower()}", f"{t.title}: {m}", sub,
                         list(t.notes), t.digits, pct, better=t.metric_better.get(m),
                         compare=tuple(str(c[0]) for c in cols)))  # fmt: skip
    return out


def long_frame(t: Table) -> pd.DataFrame:
    """``t`` in long format: row labels, shared columns, ``Algorithm``, a column per metric."""
    frame = shown(t)
    if not t.metrics:
        flat = frame.copy()
        flat.columns = _flat_columns(frame)
        return flat.reset_index()
    shared = [c for c in frame.columns if c[0] in t.shared]
    algs = list(dict.fromkeys(c[0] for c in frame.columns if c[0] not in t.shared))
    names = [str(n) for n in frame.index.names]
    rows = []
    for idx, (_, row) in zip(_index_tuples(frame), frame.iterrows(), strict=True):
        for a in algs:
            vals = {m: row.get((a, m), np.nan) for m in t.metrics}
            if all(_number(v) is None for v in vals.values()):
                continue
            rows.append([*idx, *(row[c] for c in shared), a, *vals.values()])
    cols = names + [" ".join(map(str, c)) for c in shared] + ["Algorithm", *t.metrics]
    return pd.DataFrame(rows, columns=cols)


# --- writers ----------------------------------------------------------------------------------


def _markdown_one(t: Table) -> str:
    frame = shown(t)
    compare = list(t.compare) if t.compare else []
    bold = _bold_mask(frame, t.better, [c for c in frame.columns if c in compare], t.digits)
    col_bold = {c: _bold_mask(frame[[c]].T, d, list(frame.index), t.digits).T[c]
                for c, d in t.column_better.items() if c in frame.columns}  # fmt: skip
    heads = [str(n or "") for n in frame.index.names] + _flat_columns(frame)
    body = []
    for i, (idx, (_, row)) in enumerate(zip(_index_tuples(frame), frame.iterrows(), strict=True)):
        cells = list(idx)
        for j, c in enumerate(frame.columns):
            text = cell(row[c], t.digits, t.formats.get(c))
            strong = bool(bold.iloc[i, j]) or (c in col_bold and bool(col_bold[c].iloc[i]))
            cells.append(f"**{text}**" if strong else text)
        body.append([x.replace("|", "\\|") for x in cells])
    align = ["left"] * frame.index.nlevels + [
        "right" if any(_number(v) is not None for v in frame[c]) else "left"
        for c in frame.columns
    ]
    table = tabulate(body, headers=heads, tablefmt="pipe", disable_numparse=True,
                     colalign=align)  # fmt: skip
    notes = "".join(f"\n- {n}" for n in t.notes)
    return f"### {t.title}\n\n" + table + "\n" + ("\n" + notes[1:] + "\n" if notes else "")


def to_markdown(t: Table) -> str:
    """One markdown section per metric of ``t`` (``### title``, the table, the notes)."""
    return "\n".join(_markdown_one(m) for m in metric_tables(t))


def to_csv(t: Table) -> str:
    """``t`` as CSV: long format when it has several metrics per algorithm."""
    return str(long_frame(t).to_csv(index=False))


#: Every character LaTeX reads as markup, and the few non-ASCII ones the tables print. Each
#: character is replaced once (the ``$`` of ``$\rightarrow$`` is never escaped again).
_TEX = {"&": r"\&", "%": r"\%", "_": r"\_", "#": r"\#", "$": r"\$", "{": r"\{", "}": r"\}",
        "\\": r"\textbackslash{}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
        "<": r"\textless{}", ">": r"\textgreater{}", "|": r"\textbar{}",
        "→": r"$\rightarrow$", "–": "--", "≤": r"$\leq$"}  # fmt: skip


def tex_escape(s: str) -> str:
    """``s`` as LaTeX text: every special character escaped (an algorithm or instance named
    ``$x$``, ``\\end{table}``, ``a_b`` or ``50%`` is printed as it is spelled)."""
    return "".join(_TEX.get(ch, ch) for ch in s)


_tex = tex_escape
_CODE = re.compile(r"`([^`]*)`")
_LABEL_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def tex_note(s: str) -> str:
    """A note as LaTeX text: escaped, its markdown code spans (```tables/timings```) as
    ``\\texttt``, never as backticks."""
    parts = _CODE.split(s)  # odd items: the insides of code spans
    return "".join(rf"\texttt{{{_tex(p)}}}" if i % 2 else _tex(p) for i, p in enumerate(parts))


def tex_label(t: Table, campaign: str | None = None) -> str:
    """``tab:CAMPAIGN:NAME`` (``tab:NAME`` without a campaign): unique across the campaigns of
    one document; characters a label should not hold become ``-``."""
    parts = [campaign, t.name] if campaign else [t.name]
    return "tab:" + ":".join(_LABEL_UNSAFE.sub("-", p).strip("-") or "x" for p in parts)


def to_latex(t: Table, campaign: str | None = None) -> str:
    """A booktabs table, every metric side by side (two-level columns as ``\\multicolumn``
    groups with cmidrules), scaled or set sideways when wide; the best of each row bold. Its
    label names ``campaign`` too (:func:`tex_label`)."""
    frame = shown(t)
    k = frame.index.nlevels
    ncol = len(frame.columns)
    env = "sidewaystable" if k + ncol > SIDEWAYS_COLUMNS else "table"
    lines = [rf"\begin{{{env}}}[htbp]", r"\centering", rf"\caption{{{_tex(t.title)}}}",
             rf"\label{{{tex_label(t, campaign or t.campaign or None)}}}"]  # fmt: skip
    scaled = k + ncol > SCALED_COLUMNS
    if scaled:
        lines.append(r"\resizebox{\textwidth}{!}{%")
    lines += [r"\begin{tabular}{" + "l" * k + "r" * ncol + "}", r"\toprule"]
    names = [_tex(str(n or "")) for n in frame.index.names]
    masks = []
    if isinstance(frame.columns, pd.MultiIndex):
        groups: list[tuple[str, int]] = []
        for top in frame.columns.get_level_values(0):
            if groups and groups[-1][0] == top:
                groups[-1] = (top, groups[-1][1] + 1)
            else:
                groups.append((str(top), 1))
        cells, rules, col = [""] * k, [], k + 1
        for top, span in groups:
            cells.append(rf"\multicolumn{{{span}}}{{c}}{{{_tex(top)}}}")
            rules.append(rf"\cmidrule(lr){{{col}-{col + span - 1}}}")
            col += span
        lines.append(" & ".join(cells) + r" \\")
        lines.append(" ".join(rules))
        sub = [_tex(str(c)) for c in frame.columns.get_level_values(1)]
        lines.append(" & ".join(names + sub) + r" \\")
        for m in t.metrics:
            cols = [c for c in frame.columns if c[1] == m and c[0] not in t.shared]
            masks.append(_bold_mask(frame, t.metric_better.get(m), cols, t.digits))
    else:
        lines.append(" & ".join(names + [_tex(str(c)) for c in frame.columns]) + r" \\")
        compare = [c for c in frame.columns if c in t.compare]
        masks.append(_bold_mask(frame, t.better, compare, t.digits))
        for c, d in t.column_better.items():
            if c in frame.columns:
                m = pd.DataFrame(False, index=frame.index, columns=frame.columns)
                m[c] = _bold_mask(frame[[c]].T, d, list(frame.index), t.digits).T[c]
                masks.append(m)
    bold = masks[0] if masks else pd.DataFrame(False, index=frame.index, columns=frame.columns)
    for m in masks[1:]:
        bold = bold | m
    lines.append(r"\midrule")
    for i, (idx, (_, row)) in enumerate(zip(_index_tuples(frame), frame.iterrows(), strict=True)):
        cells = [_tex(c) for c in idx]
        for j, c in enumerate(frame.columns):
            text = _tex(cell(row[c], t.digits, t.formats.get(c)))
            cells.append(rf"\textbf{{{text}}}" if bool(bold.iloc[i, j]) else text)
        lines.append(" & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    if scaled:
        lines.append("}")
    if t.notes:
        lines.append(r"\par\smallskip\footnotesize " + " ".join(tex_note(n) for n in t.notes))
    lines.append(rf"\end{{{env}}}")
    return "\n".join(lines) + "\n"


def write_table(t: Table, out_dir: Path, campaign: str | None = None) -> list[Path]:
    """``t`` as ``NAME.md``, ``.csv`` and ``.tex`` in ``out_dir``; the LaTeX label names the
    campaign (default: the table's, :attr:`Table.campaign`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    renders: tuple[tuple[str, Any], ...] = (
        ("md", to_markdown), ("csv", to_csv), ("tex", lambda x: to_latex(x, campaign)))
    for ext, render in renders:
        p = out_dir / f"{t.name}.{ext}"
        atomic_write_text(p, render(t))
        paths.append(p)
    return paths
