"""Trips of ``grassland field plan --until-done``: the multi-trip search on the field model.

The search itself lives in :mod:`grassland.heuristics.multitrip` (it imports only the core and
runs on any plain instance through ``InstanceSites``); the field model
(:class:`grassland.field.model.FieldModel`) provides the same small interface (``size``,
``restorable``, ``battery``, ``capacity``, ``centre``, ``label``, ``instance``), so it is
passed in as it is. This module re-exports the names the field code and its tests use.
"""

from __future__ import annotations

from grassland.heuristics.multitrip import (
    PILOT_SHARE,
    RESTARTS,
    LowerBound,
    MultiTripResult,
    Progress,
    Solver,
    Trip,
    _fill_far_first,
    _Scorer,
    assign_lpt,
    check_reachable,
    plan_until_done,
    polish_order,
    rebuild_groups,
    reduce_trips,
    trip_lower_bound,
)

__all__ = [
    "PILOT_SHARE",
    "RESTARTS",
    "LowerBound",
    "MultiTripResult",
    "Progress",
    "Solver",
    "Trip",
    "_Scorer",
    "_fill_far_first",
    "assign_lpt",
    "check_reachable",
    "plan_until_done",
    "polish_order",
    "rebuild_groups",
    "reduce_trips",
    "trip_lower_bound",
]
