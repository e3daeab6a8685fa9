"""The solution schema names exactly the statuses and stops the code writes."""

from __future__ import annotations

import json

from grassland.core.result import EXACT_STATUSES, STOPS
from tests.conftest import ROOT


def _solution_schema() -> dict:
    return json.loads((ROOT / "schemas" / "solution.schema.json").read_text())


def test_schema_status_is_the_exact_solvers_statuses():
    assert tuple(_solution_schema()["properties"]["status"]["enum"]) == EXACT_STATUSES


def test_schema_stop_is_every_stop():
    assert tuple(_solution_schema()["properties"]["stop"]["enum"]) == STOPS
