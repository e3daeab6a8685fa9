"""The versions a result depends on: Python, the platform and the packages (a leaf module).

Every run record and every reference row carries them (``versions``), so that a number can be
traced to the software that produced it.
"""

from __future__ import annotations

import functools
import platform
from importlib.metadata import PackageNotFoundError, version

#: The packages whose versions a run record keeps.
VERSION_PACKAGES = ("grassland", "numpy", "numba", "pandas", "ortools", "highspy", "pyomo")


@functools.cache
def software_versions() -> dict[str, str]:
    """Versions of Python, the platform and the packages a result depends on."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in VERSION_PACKAGES:
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "absent"
    return out
