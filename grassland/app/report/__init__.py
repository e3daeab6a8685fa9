"""The reports of a campaign, one job per module.

- :mod:`.load`: the store's runs and the exact references joined into one :class:`Campaign`
  (scores, references, gaps as fractions), computed once;
- :mod:`.plans`: the shortest and the optimal path of each scenario (computed once, for the
  paths table and the paths figure);
- :mod:`.stats`: Best / Avg / SD, improvements;
- :mod:`.tables`: the paper's tables and ours as DataFrames;
- :mod:`.render`: markdown, CSV and LaTeX;
- :mod:`.readme`: each campaign's README, ``results/README_results.md`` and the project README's
  results block;
- :mod:`.claims`: ``claims.md``, the paper's findings with verdicts derived from the tables;
- :mod:`grassland.app.figures`: the figures, from the same :class:`Campaign`.

Every number comes from the run store, whose plans were re-scored by the core evaluator.
"""

from __future__ import annotations

from pathlib import Path

from grassland.app import figures
from grassland.app.report.claims import Claims
from grassland.app.report.load import Campaign, load_campaign
from grassland.app.report.readme import campaign_readme
from grassland.app.report.render import write_table
from grassland.app.report.tables import build_tables
from grassland.core.io import atomic_write_text

__all__ = ["Campaign", "load_campaign", "write_campaign"]


def write_campaign(c: Campaign, out_dir: Path) -> list[Path]:
    """Tables (``out_dir/tables``), figures (``out_dir/figures``) and ``out_dir/README.md`` of
    one campaign; returns the paths written."""
    tables = build_tables(c)
    claims = Claims(c) if len(c.scored) else None
    written: list[Path] = []
    for t in tables:
        written += write_table(t, out_dir / "tables")
    atomic_write_text(out_dir / "README.md", campaign_readme(c, tables, claims))
    written.append(out_dir / "README.md")
    if claims is not None:
        atomic_write_text(out_dir / "claims.md", claims.markdown())
        written.append(out_dir / "claims.md")
    written += figures.write_all(c, out_dir / "figures")
    return written
