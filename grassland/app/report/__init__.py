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

- :mod:`.write`: the writers of a report: :func:`.write.write_campaign` (``grassland
  compare``) and :func:`.write.write_scored` (``grassland score``). The package itself loads
  only :mod:`.load`: the figures import :mod:`.load`, and :mod:`.write` imports the figures.

Every number comes from the run store, whose plans were re-scored by the core evaluator.
"""

from __future__ import annotations

from grassland.app.report.load import Campaign, load_campaign

__all__ = ["Campaign", "load_campaign"]
