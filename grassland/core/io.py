"""File access, kept apart from parsing: clean read errors, strict JSON and atomic writes.

Writes go through a temporary file in the target's folder and a rename, so a crash never leaves
half a file. The file gets the mode a plain ``open(path, "w")`` would give it: ``0o666`` less the
umask for a new file, the old mode for a file it replaces. An existing file that is read-only (no
write permission bit, or not writable by this user) is refused unless the caller allows it
(:func:`allow_replacing_readonly`, the CLI's ``--force``).
"""

from __future__ import annotations

import json
import os
import re
import stat
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Any

import numpy as np

from grassland.core.errors import InputError

#: Size limit of :func:`read_text` when the caller gives none.
DEFAULT_MAX_BYTES = 32 * 2**20
#: Deepest nesting of arrays and objects :func:`loads_strict` accepts.
MAX_JSON_DEPTH = 64
#: Digits in one JSON integer.
MAX_INT_DIGITS = 30

_FORCE: ContextVar[bool] = ContextVar("grassland_force", default=False)
_UMASK_LOCK = threading.Lock()


def json_default(obj: Any) -> Any:
    """``json.dumps(default=...)`` for numpy scalars and arrays; anything else is a TypeError."""
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


# --- reading ------------------------------------------------------------------------------------


def read_text(path: str | Path, max_bytes: int = DEFAULT_MAX_BYTES) -> str:
    """Read a UTF-8 text file of at most ``max_bytes``, turning OS errors into one-line
    :class:`InputError`. The size is checked before the content is read (and while reading, for
    pipes and devices that report no size)."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            st = os.fstat(fh.fileno())
            if stat.S_ISDIR(st.st_mode):
                raise IsADirectoryError
            if stat.S_ISREG(st.st_mode) and st.st_size > max_bytes:
                raise InputError(
                    f"{p}: file too large ({st.st_size / 2**20:.1f} MB; at most "
                    f"{max_bytes / 2**20:.0f} MB)"
                )
            raw = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{p}: is a directory, expected a file") from None
    except PermissionError:
        raise InputError(f"{p}: cannot read (permission denied)") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if len(raw) > max_bytes:
        raise InputError(f"{p}: file too large (more than {max_bytes / 2**20:.0f} MB)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{p}: not a UTF-8 text file") from None


_STRINGS = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)


def json_depth(text: str) -> int:
    """Deepest nesting of arrays and objects in JSON ``text`` (brackets inside strings ignored)."""
    bare = _STRINGS.sub('""', text).encode("utf-8", "replace")
    a = np.frombuffer(bare, dtype=np.uint8)
    step = np.isin(a, (91, 123)).astype(np.int32) - np.isin(a, (93, 125)).astype(np.int32)
    return int(np.cumsum(step).max(initial=0))


def _no_constant(name: str) -> float:
    raise InputError(f"{name} is not a valid number")


def _int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > MAX_INT_DIGITS:
        raise InputError(f"an integer of {digits} digits is too large (at most {MAX_INT_DIGITS})")
    return int(text)


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise InputError(f"duplicate key {key!r} in one object"[:200])
        out[key] = value
    return out


def loads_strict(text: str, source: str = "<string>") -> Any:
    """``json.loads`` for user files: refuses NaN and Infinity, duplicate keys in one object,
    integers of more than ``MAX_INT_DIGITS`` digits and nesting beyond ``MAX_JSON_DEPTH``; every
    error is one :class:`InputError` naming ``source``."""
    depth = json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise InputError(f"{source}: JSON nested too deeply ({depth} levels; at most "
                         f"{MAX_JSON_DEPTH})")  # fmt: skip
    try:
        return json.loads(
            text, parse_constant=_no_constant, parse_int=_int, object_pairs_hook=_unique_keys
        )
    except json.JSONDecodeError as exc:
        raise InputError(f"{source}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    except RecursionError:  # the depth check above makes this unreachable; kept as a guard
        raise InputError(f"{source}: JSON nested too deeply") from None


# --- paths --------------------------------------------------------------------------------------


def same_file(a: str | Path, b: str | Path) -> bool:
    """Do ``a`` and ``b`` name the same file (through links and ``..``)? False if either is
    missing and their resolved paths differ."""
    pa, pb = Path(a), Path(b)
    try:
        return os.path.samefile(pa, pb)
    except OSError:
        return pa.resolve() == pb.resolve()


def is_readonly(path: str | Path) -> bool:
    """Is ``path`` an existing file that its mode or this user may not write? (Root may write
    anything, so a file without any write permission bit counts as read-only too.)"""
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return False
    return not (st.st_mode & 0o222) or not os.access(p, os.W_OK)


@contextmanager
def allow_replacing_readonly(allow: bool = True) -> Iterator[None]:
    """Within the block, atomic writes replace read-only files too (the CLI's ``--force``)."""
    token = _FORCE.set(allow)
    try:
        yield
    finally:
        _FORCE.reset(token)


def check_writable(path: str | Path, what: str = "") -> None:
    """Refuse, before any work, an output ``path`` that cannot be written: a folder, a missing
    parent folder, or a read-only file (unless :func:`allow_replacing_readonly`)."""
    p = Path(path)
    label = f"{what}: {p}" if what else str(p)
    folder = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise InputError(f"{label}: is a directory, expected a file name")
    if p.exists() and not p.is_file():
        # a device, pipe or socket: the atomic rename would replace the node itself (as root,
        # --out /dev/full replaced the device with a regular file)
        raise InputError(f"{label}: exists and is not a regular file (a device, pipe or socket)")
    if not folder.is_dir():
        if folder.exists():
            raise InputError(f"{label}: {folder} is not a folder")
        raise InputError(f"{label}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{label}: folder {folder} is not writable")
    if is_readonly(p) and not _FORCE.get():
        raise InputError(f"{label}: exists and is read-only; use --force to replace it")


def _umask() -> int:
    with _UMASK_LOCK:  # os.umask can only be read by setting it
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


# --- writing ------------------------------------------------------------------------------------


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically: see :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename.

    A crash never leaves half a file: either the old content or the new one is there. The mode is
    the replaced file's, or ``0o666`` less the umask for a new file; a read-only file is refused
    (:class:`InputError`) unless :func:`allow_replacing_readonly` is in effect.
    """
    p = Path(path)
    check_writable(p)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        mode = stat.S_IMODE(p.stat().st_mode)
    except OSError:
        mode = 0o666 & ~_umask()
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise InputError(f"{p}: cannot write ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), mode)
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise InputError(f"{p}: cannot write ({exc.strerror or exc})") from None
        raise
