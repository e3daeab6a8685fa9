"""Where a campaign's instances and references come from (``compare --instances``, ``score``).

- :func:`expand_instances`: files, folders (their ``*.json``) and glob patterns to a sorted,
  de-duplicated list of instance files; a pattern that matches nothing is an error.
- :func:`campaign_name`: a campaign named after its instances (their common name prefix, else
  their folder), so ``compare --instances mine/*.json`` writes under ``results/mine``.
- :func:`find_references`: the exact references of any instance that has one, from every
  reference folder (``*.csv`` files of run records as written by ``make exact``, and ``*.solu``
  lines), each
  checked against the instance it is applied to.

A reference is matched by instance name, so it is checked before it is trusted: when the
instance file the reference was proved on is at hand (``instances/NAME.json`` beside the
``results/`` folder that holds the reference, as in a clone), the instance must be the same
(meta data aside); in any case the reference's plan must be a feasible plan of the instance with
the stated restored total. A reference that fails (another instance under the same name) is
dropped with a warning.
"""

from __future__ import annotations

import glob
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from grassland.app import data
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import NAME_PATTERN, Instance, check_regular_file

if TYPE_CHECKING:
    import pandas as pd

#: The shipped references: the wheel's package data, else the clone's ``results/exact``
#: (:mod:`grassland.app.data`).
SHIPPED_EXACT = data.exact_dir() or data.CLONE / "results" / "exact"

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


def reference_dirs(out_dir: Path, exact_dir: Path | None,
                   near: Sequence[Path] = ()) -> list[Path]:  # fmt: skip
    """``exact_dir`` when given; else ``OUT_DIR/exact``, the ``results/exact`` of the clone that
    holds each instance file of ``near`` (``REPO/instances/NAME.json`` -> ``REPO/results/exact``:
    found from a plain wheel install too) and the shipped ``results/exact``."""
    if exact_dir is not None:
        return [exact_dir]
    dirs = [out_dir / "exact"]
    beside = [Path(f).resolve().parent.parent / "results" / "exact" for f in near]
    for d in [*beside, SHIPPED_EXACT]:
        if d.is_dir() and all(d.resolve() != o.resolve() for o in dirs):
            dirs.append(d)
    return dirs


def _proved_on(ref_dir: Path, name: str) -> Instance | None:
    """The instance file a reference of ``ref_dir`` was proved on, when it is at hand."""
    from grassland.core.instance import read_instance

    if NAME_PATTERN.fullmatch(name) is None:  # a name from a reference file: never a path
        return None
    try:
        path = Path(ref_dir).resolve().parents[1] / "instances" / f"{name}.json"
    except IndexError:
        return None
    if not path.is_file():
        return None
    try:
        return read_instance(path)
    except InputError:
        return None


def _same(a: Instance, b: Instance) -> bool:
    from grassland.core.instance import instance_to_dict

    da, db = instance_to_dict(a), instance_to_dict(b)
    da.pop("meta"), db.pop("meta")
    return da == db


def _fits(inst: Instance, row: pd.Series, ref_dir: Path) -> bool:
    """The reference was proved on this instance (when that can be told) and its plan is a
    feasible plan of ``inst`` restoring what the reference says."""
    proved_on = _proved_on(ref_dir, inst.name)
    if proved_on is not None and not _same(proved_on, inst):
        return False
    tour, sigma = list(row["tour"]), list(row["sigma"])
    if row["status"] == "infeasible" or not tour:
        return True  # nothing to check against
    if sorted(tour) != sorted(inst.ids.tolist()) or len(sigma) != len(tour):
        return False
    ev = evaluate(inst, inst.tour_from_ids(tour), [int(s) for s in sigma])
    return bool(ev.feasible) and int(ev.restored) == int(row["restored"])


def find_references(instances: Sequence[Instance], dirs: Sequence[Path]) -> pd.DataFrame:
    """Exact references of ``instances`` from ``dirs`` (``*.csv`` first, then ``*.solu``), in the
    frame :func:`grassland.app.report.load.load_references` returns. The first folder that has a
    reference for an instance wins; a reference whose plan does not fit is dropped."""
    import pandas as pd

    from grassland.app import solu
    from grassland.app.report.load import load_references

    names = [i.name for i in instances]
    frames = []
    for d in dirs:
        refs = load_references(d, names)
        extra = solu.references_from_solu(d, [n for n in names if n not in refs.index])
        frames += [f.assign(_dir=str(d)) for f in (refs, extra)]
    frames = [f for f in frames if len(f)]
    if not frames:
        cols = ["status", "restored", "upper_bound", "tour", "sigma"]
        return pd.DataFrame(columns=cols, index=pd.Index([], name="instance"))
    refs = pd.concat(frames)
    refs = refs[~refs.index.duplicated(keep="first")]
    by_name = {i.name: i for i in instances}
    keep = []
    for name, row in refs.iterrows():
        if _fits(by_name[str(name)], row, Path(row["_dir"])):
            keep.append(name)
        else:
            print(
                f"grassland: warning: the reference for {name} does not fit this instance "
                "file (another instance of the same name?); ignored",
                file=sys.stderr,
            )
    return refs.loc[keep].drop(columns="_dir")


# --- instances without a reference --------------------------------------------------------------


def unreferenced(instances: Sequence[Instance], refs: pd.DataFrame) -> list[str]:
    """The names of ``instances`` that have no reference in ``refs``: their gaps are to the best
    run of the campaign (status ``best known`` in the tables), not to an optimum or bound."""
    return [i.name for i in instances if i.name not in refs.index]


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
    import hashlib

    from grassland.core.instance import dumps_instance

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
    import json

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
    import json

    from grassland.core.io import atomic_write_text

    path = Path(folder) / MANIFEST
    atomic_write_text(path, json.dumps(new, indent=1, sort_keys=True) + "\n")
    return path
