"""How the reports name and order the algorithms (the paper's spelling, the paper's order)."""

from __future__ import annotations

import zlib
from collections.abc import Sequence

#: Column labels of the algorithms, as the paper spells them.
LABELS = {
    "chapbilm": "CHAPBILM", "chapbil": "CHAPBIL", "chails": "CHAILS",
    "ha-pbilm": "HA-PBILM", "ha-pbil": "HA-PBIL", "ha-ils": "HA-ILS",
    "ortools-pbilm": "OR-Tools-PBILM", "ortools-pbil": "OR-Tools-PBIL",
    "ortools-ils": "OR-Tools-ILS", "exact": "exact", "greedy": "greedy",
    "coop-dp": "coop-DP", "ortools-dp": "OR-Tools-DP",
}  # fmt: skip
#: Order of the columns: the paper's first, then ours.
ORDER = (
    "chapbilm", "chapbil", "chails", "ha-pbilm", "ha-pbil", "ha-ils", "ortools-pbilm",
    "ortools-pbil", "ortools-ils", "coop-dp", "ortools-dp", "greedy", "exact",
)  # fmt: skip
#: (with MRELS, without) pairs of the paper's local-search table.
LOCAL_SEARCH_PAIRS = (("chapbilm", "chapbil"), ("ha-pbilm", "ha-pbil"),
                      ("ortools-pbilm", "ortools-pbil"))  # fmt: skip
#: The paper's cooperative algorithms and its noncooperative variants.
PAPER_COOPERATIVE = ("chapbilm", "chapbil", "chails")
PAPER_NONCOOPERATIVE = ("ha-pbilm", "ha-pbil", "ha-ils", "ortools-pbilm", "ortools-pbil",
                        "ortools-ils")  # fmt: skip


def label(name: str) -> str:
    return LABELS.get(name, name)


def rank(name: str) -> int:
    """Position of ``name`` in :data:`ORDER` (unknown names after every known one)."""
    return ORDER.index(name) if name in ORDER else len(ORDER)


def ordered(names: Sequence[str]) -> list[str]:
    return sorted(dict.fromkeys(names), key=lambda n: (rank(n), n))


#: Colours of the figures: matplotlib's ``tab20`` palette, one slot per algorithm name.
PALETTE = "tab20"
_PALETTE_SIZE = 20


def colour_index(name: str) -> int:
    """The ``tab20`` slot of ``name``, the same in every figure of every campaign: the built-ins
    by their place in :data:`ORDER`, any other name by a checksum of its spelling among the
    slots the built-ins leave free."""
    if name in ORDER:
        return ORDER.index(name) % _PALETTE_SIZE
    free = _PALETTE_SIZE - len(ORDER)
    return len(ORDER) + zlib.crc32(name.encode()) % free
