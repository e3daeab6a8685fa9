"""The paper's six scenarios and the shipped instances' names (a leaf: the generator and the
families both read it)."""

from __future__ import annotations

#: side S -> (capacity c_i, battery E_max), paper section 5.1.1, as fixed in docs/model.md.
SCENARIOS: dict[int, tuple[int, float]] = {
    500: (10, 1.36e7),
    600: (15, 1.815e7),
    700: (20, 2.27e7),
    800: (25, 2.725e7),
    900: (30, 3.18e7),
    1000: (35, 3.635e7),
}


def instance_name(set_name: str, side: int, n: int, seed: int) -> str:
    """``<set>-s<side>-n<N>-i<seed>``, the name of every generated instance."""
    return f"{set_name}-s{side}-n{n}-i{seed}"
