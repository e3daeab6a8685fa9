"""The field plan's memory and time limit: the planning runs in a forked child process.

Like ``grassland solve`` (:mod:`grassland.app.runner`), the work happens in a child that

- has an address-space limit (``RLIMIT_AS``) of ``memory_limit`` bytes above what it held when
  forked, and the same number as the run's memory budget (:mod:`grassland.core.budget`), so a
  would-be ``MemoryError`` ends the plan with one line instead of the machine's OOM killer;
- sees the plan's deadline (``budget.limits(time_limit=...)``): the packing and the trip search
  stop themselves in time and keep what they have; a child still busy at
  :func:`grassland.app.runner.hard_stop` of the limit is killed;
- dies with its parent, and is killed on Ctrl-C at once.

The child sends back the rendered files; the parent writes them (nothing is written by a run
that failed). Where ``fork`` is missing (or ``GRASSLAND_ISOLATION=0``) the work runs in this
process with the budget but without the address-space limit or the hard stop.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import select
import signal
import sys
import time
import traceback
from collections.abc import Callable
from typing import Any, TypeVar

from grassland import InputError
from grassland.app import runner
from grassland.core import budget

T = TypeVar("T")


def _memory_message(memory_limit: int, exc: BaseException) -> str:
    size = (
        f"{memory_limit / 2**20:.0f} MB"
        if memory_limit < 2**30
        else f"{memory_limit / 2**30:.1f} GB"
    )
    detail = str(exc).strip().rstrip(".")
    return (
        f"memory limit ({size}) reached"
        + (f": {detail}" if detail else "")
        + ("; a larger circle_radius_m, fewer areas or --memory-limit may help")
    )


def _outcome(
    fn: Callable[[], T],
    time_limit: float | None,
    memory_limit: int,
    passthrough: tuple[type[BaseException], ...],
) -> tuple[str, Any]:
    """Run ``fn`` under the budget; its result or what stopped it, as a picklable message."""
    try:
        with budget.limits(time_limit=time_limit, memory_bytes=memory_limit):
            return "ok", fn()
    except passthrough as exc:
        return "raise", exc
    except (MemoryError, budget.BudgetExceeded) as exc:
        return "memory_limit", _memory_message(memory_limit, exc)
    except Exception as exc:  # noqa: BLE001 - reported by the parent
        return "error", (f"{type(exc).__name__}: {exc}", traceback.format_exc())


def run(
    fn: Callable[[], T],
    time_limit: float | None,
    memory_limit: int,
    *,
    what: str = "field plan",
    warm: str | None = None,
    passthrough: tuple[type[BaseException], ...] = (),
) -> T:
    """``fn()`` in a guarded child (see the module docstring).

    Raises
    ------
    InputError, or an exception of ``passthrough``
        As ``fn`` raised it.
    grassland.app.runner.RunFailed
        ``memory_limit``, ``time_limit`` (killed at the hard stop), ``error`` or ``crashed``.
    """
    passthrough = (InputError, *passthrough)
    # the limit is the whole command's: the time since the process started (imports, reading
    # the inputs, the kernels' warm-up below) is taken off what the planning gets
    start = time.perf_counter() - process_age()
    if not runner.isolation_available():
        kind, payload = _outcome(fn, _left(time_limit, start), memory_limit, passthrough)
        return _answer(kind, payload)  # type: ignore[no-any-return]
    if warm is not None:
        runner.warm_up(warm)  # load its kernels here: every child inherits them
    sys.stdout.flush()
    sys.stderr.flush()
    read_fd, write_fd = os.pipe()
    child_limit = _left(time_limit, start)
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child never returns
        code = 0
        try:
            os.close(read_fd)
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
            runner.die_with_parent()
            runner.limit_memory(memory_limit)
            message = _outcome(fn, child_limit, memory_limit, passthrough)
            try:
                data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
            except (MemoryError, pickle.PicklingError, TypeError) as exc:
                data = pickle.dumps(("error", (f"result not transferable: {exc}", "")))
            view = memoryview(data)
            while view:
                view = view[os.write(write_fd, view) :]
        except BaseException:  # noqa: BLE001 - never return into the parent's code
            code = 70
        finally:
            sys.stderr.flush()
            os._exit(code)
    os.close(write_fd)
    kill_at = None if time_limit is None else start + runner.hard_stop(time_limit)
    chunks: list[bytes] = []
    try:
        while True:
            wait = None if kill_at is None else max(kill_at - time.perf_counter(), 0.0)
            ready, _, _ = select.select([read_fd], [], [], wait)
            if not ready:
                _kill(pid)
                raise runner.RunFailed(
                    "time_limit",
                    f"{what}: no plan within the time limit of {time_limit:g} s (stopped after "
                    f"{time.perf_counter() - start:.1f} s); a longer --time-limit, fewer or "
                    "smaller areas, or a larger circle_radius_m may help",
                )
            chunk = os.read(read_fd, 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
    except BaseException:
        _kill(pid)
        raise
    finally:
        os.close(read_fd)
    _, status = os.waitpid(pid, 0)
    if not chunks:
        if os.WIFSIGNALED(status):
            sig = signal.Signals(os.WTERMSIG(status)).name
            why = " (perhaps the system ran out of memory)" if sig == "SIGKILL" else ""
            raise runner.RunFailed("crashed", f"{what}: the planning died with {sig}{why}")
        raise runner.RunFailed("crashed", f"{what}: the planning exited with status {status}")
    kind, payload = pickle.loads(b"".join(chunks))
    return _answer(kind, payload)  # type: ignore[no-any-return]


def process_age() -> float:
    """Seconds since this process started (Linux ``/proc``; 0 where it cannot be read)."""
    try:
        with open("/proc/self/stat") as fh:
            started = int(fh.read().rsplit(")", 1)[1].split()[19])  # field 22: start time
        with open("/proc/uptime") as fh:
            up = float(fh.read().split()[0])
        return max(0.0, up - started / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return 0.0


def _left(time_limit: float | None, start: float) -> float | None:
    """What is left of ``time_limit`` counted from ``start`` (at least 0.1 s, so the planning
    still returns its first plan when the start-up ate the limit)."""
    if time_limit is None:
        return None
    return max(0.1, time_limit - (time.perf_counter() - start))


def _answer(kind: str, payload: Any) -> Any:
    if kind == "ok":
        return payload
    if kind == "raise":
        raise payload
    if kind == "memory_limit":
        raise runner.RunFailed("memory_limit", payload)
    message, details = payload
    raise runner.RunFailed("error", message, details)


def _kill(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)
    with contextlib.suppress(ChildProcessError):
        os.waitpid(pid, 0)
