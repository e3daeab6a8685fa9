"""Where a campaign's instances and references come from (``compare --instances``, ``score``).

- :func:`expand_instances`: files, folders (their ``*.json``) and glob patterns to a sorted,
  de-duplicated list of instance files; a pattern that matches nothing is an error.
- :func:`campaign_name`: a campaign named after its instances (their common name prefix, else
  their folder), so ``compare --instances mine/*.json`` writes under ``results/mine``.
- :func:`no_reference_line`, :func:`require_references`: what a campaign says, or refuses, when
  an instance has no reference (finding the references is :mod:`grassland.app.references`').
- the campaign's folder and its manifest (:func:`manifest`, :func:`check_campaign_folder`).
"""

from __future__ import annotations

import glob
import hashlib
import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from grassland.app import data
from grassland.app.references import (  # noqa: F401 - re-exported: the names' old home
    SHIPPED_EXACT,
    find_references,
    reference_dirs,
    unreferenced,
)
from grassland.core.errors import InputError
from grassland.core.instance import Instance, check_regular_file, dumps_instance
from grassland.core.io import atomic_write_text

if TYPE_CHECKING:
    import pandas as pd

_GLOB = re.compile(r"[*?\[]")


def expand_instances(items: Sequence[str]) -> list[Path]:
    """Instance files named by ``items``: a file, a folder (every ``*.json`` in it) or a glob."""
    out: list[Path] = []
    for item in items:
        p = Path(item)
        if _GLOB.search(item):
            hits = sorted(Path(h) for h in glob.glob(item, recursive=True))
            hits = [h for h in hits if h.is_file()]
            if not hits:
                raise InputError(f"--instances: {item!r} matches no file")
            out += hits
        elif p.is_dir():
            hits = sorted(p.glob("*.json"))
            if not hits:
                raise InputError(f"--instances: folder {p} holds no *.json file")
            out += hits
        elif p.is_file():
            out.append(p)
        elif p.exists():  # a named pipe, a <(...) substitution (/dev/fd/N), a device
            check_regular_file(p)  # raises, with what it is
            raise InputError(f"--instances: {item}: not a regular file or folder")
        else:
            raise InputError(f"--instances: {item}: no such file or folder")
    seen: set[Path] = set()
    unique = []
    for f in out:
        key = f.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(f)
    return unique


def campaign_name(files: Sequence[Path]) -> str:
    """The common leading ``-``-separated tokens of the file stems (the whole stem for one file),
    else the name of their common folder, else ``custom``."""
    stems = [f.stem.split("-") for f in files]
    if not stems:
        return "custom"
    common: list[str] = []
    for tokens in zip(*stems, strict=False):
        if len(set(tokens)) != 1:
            break
        common.append(tokens[0])
    if common and _safe_component("-".join(common)):
        return "-".join(common)
    parents = {f.resolve().parent for f in files}
    if len(parents) == 1:
        return next(iter(parents)).name or "custom"
    return "custom"


def _safe_component(name: str) -> bool:
    """Can ``name`` be one folder under ``--out-dir`` (the campaign's)? Not empty, ``.`` or
    ``..`` (the stem of a file ``...json``), no separator."""
    return name not in ("", ".", "..") and "/" not in name and "\0" not in name


# --- instances without a reference --------------------------------------------------------------


def no_reference_line(label: str, instances: Sequence[Instance], refs: pd.DataFrame) -> str | None:
    """One line for a campaign with instances that have no reference (``None`` when all have
    one): how many, the first, and that their gaps are to the best run."""
    missing = unreferenced(instances, refs)
    if not missing:
        return None
    first = ", ".join(missing[:2]) + (", ..." if len(missing) > 2 else "")
    return (f"grassland: warning: campaign {label}: {len(missing)} of {len(instances)} "
            f"instance(s) have no reference ({first}): their gaps are to the best run of "
            "this campaign, not to an optimum (--require-references makes this an error)")


def require_references(instances: Sequence[Instance], refs: pd.DataFrame,
                       dirs: Sequence[Path]) -> None:  # fmt: skip
    """``--require-references``: an :class:`InputError` when an instance has no reference."""
    missing = unreferenced(instances, refs)
    if missing:
        first = ", ".join(missing[:3]) + (", ..." if len(missing) > 3 else "")
        where = ", ".join(str(d) for d in dirs) or "no reference folder"
        raise InputError(f"--require-references: {len(missing)} of {len(instances)} "
                         f"instance(s) have no reference ({first}) in {where}")  # fmt: skip


# --- the campaign's folder ----------------------------------------------------------------------

#: The manifest a campaign folder holds: what makes two campaigns the same one.
MANIFEST = "campaign.json"
MANIFEST_FORMAT = "grassland-campaign/1"
#: Campaigns whose tables the repository ships (``make compare``, ``make compare SET=paper``):
#: only they rewrite the project README's results block.
SHIPPED_CAMPAIGNS = ("paper", "small-n8")


def manifest(label: str, instances: Sequence[Instance], algorithms: dict[str, str], runs: int,
             seed: int, baseline: str | None = None) -> dict[str, object]:  # fmt: skip
    """The campaign's identity: its instances (each by the sha256 of its canonical JSON), its
    algorithms (each by its run key's parameter digest, which covers the parameters, the time
    limit and an outside algorithm's source), the runs and the campaign seed."""
    out: dict[str, object] = {
        "format": MANIFEST_FORMAT,
        "name": label,
        "instances": {i.name: hashlib.sha256(dumps_instance(i).encode()).hexdigest()
                      for i in instances},  # fmt: skip
        "algorithms": dict(algorithms),
        "runs": int(runs),
        "seed": int(seed),
    }
    if baseline is not None:
        out["baseline"] = baseline
    return out


def is_shipped(label: str, new: dict[str, object]) -> bool:
    """Is this campaign one the repository ships, as it was made (its manifest equals the
    committed one of the clone's ``results/LABEL``)? Only then does a campaign rewrite the
    project README's results block."""
    if label not in SHIPPED_CAMPAIGNS:
        return False
    old = read_manifest(data.CLONE / "results" / label)
    return old is not None and _same_manifest(old, new)


def _same_manifest(old: dict[str, object], new: dict[str, object]) -> bool:
    return {k: v for k, v in old.items() if k != "name"} == {
        k: v for k, v in new.items() if k != "name"}


def read_manifest(folder: Path) -> dict[str, object] | None:
    path = Path(folder) / MANIFEST
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def holds_campaign(folder: Path) -> bool:
    """Does ``folder`` hold a campaign written before (its manifest, README or tables)?"""
    folder = Path(folder)
    return any((folder / p).exists() for p in (MANIFEST, "README.md", "tables"))


def _difference(old: dict[str, object], new: dict[str, object]) -> str:
    for key in ("instances", "algorithms", "runs", "seed", "baseline"):
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            extra, lost = sorted(set(b) - set(a)), sorted(set(a) - set(b))
            changed = sorted(k for k in set(a) & set(b) if a[k] != b[k])
            said = [f"+{', +'.join(extra[:3])}" if extra else "",
                    f"-{', -'.join(lost[:3])}" if lost else "",
                    f"changed {', '.join(changed[:3])}" if changed else ""]  # fmt: skip
            return f"{key} differ ({'; '.join(s for s in said if s)})"
        return f"{key} {a} there, {b} here"
    return "it differs"


def check_campaign_folder(folder: Path, new: dict[str, object], force: bool) -> bool:
    """May this campaign write ``folder``? Yes when it holds no campaign, or the same campaign
    (its manifest equals ``new``: returns True), or with ``force``; otherwise an
    :class:`InputError` that says what differs and how to write elsewhere."""
    if not holds_campaign(folder):
        return False
    old = read_manifest(folder)
    same = old is not None and _same_manifest(old, new)
    if same or force:
        return same
    why = ("it has no manifest (campaign.json), so it cannot be told to be this campaign"
           if old is None else f"another campaign: {_difference(old, new)}")
    raise InputError(f"{folder} holds a campaign written before, {why}; name this one with "
                     "--name NAME (a folder of its own), write under another --out-dir, or "
                     "--force to replace it")  # fmt: skip


def write_manifest(folder: Path, new: dict[str, object]) -> Path:
    path = Path(folder) / MANIFEST
    atomic_write_text(path, json.dumps(new, indent=1, sort_keys=True) + "\n")
    return path
