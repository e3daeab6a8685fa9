"""Guarded runs: an algorithm in a child process with a memory limit, a hard stop and Ctrl-C.

:func:`run` hands the run to a forked child (a :class:`Guard`) that calls
:func:`grassland.app.algorithms.run` and sends the :class:`~grassland.core.result.Result` back
through a pipe. The parent only waits, so that

- **Ctrl-C** reaches it at once, even while the child sits in a numba kernel or in HiGHS (which
  do not look at signals): the child is killed and ``KeyboardInterrupt`` propagates, with nothing
  written;
- **the memory limit** is the child's address-space limit (``RLIMIT_AS``) above what it held when
  forked, and the run's budget (:mod:`grassland.core.budget`) for code that estimates its needs
  first: a would-be ``MemoryError`` (or :class:`~grassland.core.budget.BudgetExceeded`) stops the
  run as a ``memory_limit`` stop with the best plan the run had published, like the time stop
  below, or, if it had published none, becomes :class:`RunFailed` with ``kind="memory_limit"``;
- **the time limit holds**: algorithms stop themselves at ``time_limit``; one that has not returned
  when :func:`hard_stop` (the limit plus 3/4 of the slack ``max(10 %, 1 s)``) has passed is
  killed, and the run is reported as a ``time_limit`` stop with the best plan the run had
  offered through :func:`grassland.core.budget.publish` (the algorithms offer their plan so far
  as they go), or without a plan if it had offered none (``stats.stopped`` says so), never as
  a crash; :attr:`~grassland.core.result.Result.stop` says which limit stopped it;
- **the child dies with its parent** (``PR_SET_PDEATHSIG``): a killed driver leaves no orphans.

A campaign keeps one guard alive across its runs (``persistent=True``), so the child's caches
(compiled kernels, OR-Tools tours) serve every run; a guard that was killed, ran out of memory or
saw a failure is replaced by a fresh one. Where ``fork`` is missing (or ``GRASSLAND_ISOLATION=0``)
the run happens in this process, with the budget but without the hard stop.
"""

from __future__ import annotations

import contextlib
import copyreg
import ctypes
import os
import pickle
import resource
import select
import signal
import struct
import sys
import threading
import time
import traceback
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from grassland.app import algorithms, validate
from grassland.app.algorithms import AlgorithmSpec
from grassland.core import budget, solution
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import Area, Instance
from grassland.core.result import ExactStats, Result, Stats


def _restore_instance(state: dict[str, object]) -> Instance:
    """The :class:`Instance` of :func:`_reduce_instance`'s state, as it was (already validated
    where it was built: nothing is parsed or computed again), its arrays read-only again."""
    inst = object.__new__(Instance)
    for key, value in state.items():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
        elif key == "meta" and isinstance(value, dict):
            value = MappingProxyType(value)
        object.__setattr__(inst, key, value)
    return inst


def _reduce_instance(inst: Instance) -> tuple[Any, ...]:
    """How an :class:`Instance` travels to a run's child and a campaign's workers: its fields
    and derived arrays as they are, so that an instance is parsed once per campaign, where it is
    read, never dumped and parsed again per run (its ``meta`` is a read-only view, which pickle
    cannot copy as it is)."""
    state = dict(vars(inst))
    state["meta"] = dict(inst.meta)
    return _restore_instance, (state,)


copyreg.pickle(Instance, _reduce_instance)

_PR_SET_PDEATHSIG = 1
_PR_SET_CHILD_SUBREAPER = 36
_HEADER = struct.Struct("!Q")


class RunFailed(Exception):  # noqa: N818 - the run failed; the caller decides what that means
    """The algorithm did not return: ``kind`` is ``memory_limit``, ``error`` or ``crashed``."""

    def __init__(self, kind: str, message: str, details: str = "") -> None:
        super().__init__(message)
        self.kind = kind
        self.message = message
        self.details = details


def slack(time_limit: float) -> float:
    """How far past ``time_limit`` a run may stop: ``max(10 %, 1 s)``."""
    return max(0.1 * time_limit, 1.0)


def hard_stop(time_limit: float) -> float:
    """Seconds after which a run that has not returned is killed."""
    return time_limit + 0.75 * slack(time_limit)


#: Shortest time limit handed to an algorithm whose budget is (almost) gone when it starts: it
#: then returns at once with what it has, and the hard stop still holds.
MIN_RUN = 0.01


def post_reserve(time_limit: float, n: int) -> float:
    """Seconds kept back from a run's budget for what comes after it: receiving the result,
    re-scoring the plan with the evaluator and writing the solution or the row (measured well
    under 0.1 s at N = 1000; at most a quarter of the slack)."""
    return min(0.05 + 1e-4 * n, 0.25 * slack(time_limit))


def run_window(time_limit: float, started: float, n: int) -> tuple[float, float]:
    """``(end, kill_at)``, ``time.perf_counter()`` values: the algorithm's own deadline and the
    guard's hard stop, for a run whose command (or campaign task) started at ``started`` with the
    limit ``time_limit``. Everything between ``started`` and the run (start-up, imports, the
    first plan) is spent from the budget, and :func:`post_reserve` is kept for after it, so that
    the whole command is back within ``time_limit + slack(time_limit)``."""
    reserve = post_reserve(time_limit, n)
    return started + time_limit - reserve, started + hard_stop(time_limit) - reserve


def first_plan(inst: Instance) -> Plan | None:
    """The nearest-neighbour tour with one unit per area, if that plan is feasible: computed by
    the driver before the run starts (a few milliseconds at N = 1000), so that a run stopped
    before it published anything still returns a plan where this one exists."""
    n = inst.n
    if n == 0:
        return None
    dist = np.asarray(inst.dist)
    free = np.ones(n, dtype=bool)
    tour: list[int] = []
    node = 0
    for _ in range(n):  # ties: the lowest index, as grassland.core.tours.nearest_neighbour_tour
        row = np.where(free, dist[node, 1:], np.inf)
        nxt = int(np.argmin(row))
        tour.append(nxt)
        free[nxt] = False
        node = nxt + 1
    sigma = [1] * n
    try:
        ok = evaluate(inst, np.asarray(tour, dtype=np.int64), np.ones(n, dtype=np.int64)).feasible
    except Exception:  # noqa: BLE001 - no fallback rather than no run
        return None
    return (tour, sigma) if ok else None


def quick_upper_bound(inst: Instance) -> int | None:
    """A proven upper bound on the units any plan restores, in microseconds: every unit at area
    ``i`` costs at least ``unit_energy[i]`` (seeding and photo), and every tour flies at least to
    the farthest area and back carrying at least the UAV's own mass; the cheapest extra units
    then fill what is left of the battery (units are alike, so cheapest-first is the optimum of
    this relaxation). ``None`` when even one unit per area does not fit it (nothing to bound).
    It is what a stopped ``exact`` run reports when it proved nothing itself."""
    if inst.n == 0:
        return 0
    unit = np.asarray(inst.unit_energy, dtype=float)
    flight = inst.k * inst.uav.mass**1.5 * 2.0 * float(np.max(inst.dist[0, 1:]))
    left = inst.battery_capacity * (1.0 + 1e-9) - flight - float(unit.sum())
    if left < 0:
        return None
    order = np.argsort(unit, kind="stable")
    counts = np.asarray(inst.cap, dtype=np.int64)[order] - 1
    costs = unit[order]
    spent = np.cumsum(counts * costs)
    full = int(np.searchsorted(spent, left, side="right"))  # areas whose extras all fit
    extra = int(counts[:full].sum())
    if full < inst.n:
        rest = left - (float(spent[full - 1]) if full else 0.0)
        extra += min(int(counts[full]), int(rest // costs[full]))
    return int(inst.n + extra)


def _with_bound(spec: AlgorithmSpec, inst: Instance, proven: int | None,
                result: Result) -> Result:
    """A stopped exact run (killed or over its memory) gets the least of the bounds it proved
    and published (``proven``, :func:`grassland.core.budget.publish_bound`) and
    :func:`quick_upper_bound`, and its plan as the lower bound, so its status and gap say what is
    known (``stats.exact.upper_bound_method`` names the bound)."""
    if spec.kind != "exact" or result.exact is not None:
        return result
    status = "memory_limit" if result.stop == "memory_limit" else "time_limit"
    lower = None if result.sigma is None else int(sum(int(x) for x in result.sigma))
    quick = quick_upper_bound(inst)
    upper = min((b for b in (proven, quick) if b is not None), default=None)
    if upper is not None and lower is not None and upper < lower:  # cannot happen; never lie
        upper = None
    try:
        result.exact = ExactStats(status=status, upper_bound=upper, lower_bound=lower)
    except ValueError:
        return result
    if upper is not None and upper == proven:
        how = "the least bound the stopped run had proved"
    elif upper is not None:
        how = ("quick bound of the stopped run: cheapest units in the battery left after the "
               "flight to the farthest area and back")  # fmt: skip
    else:
        return result
    result.stats = result.stats.replace(upper_bound_method=how)
    return result


def _builtin(spec: AlgorithmSpec) -> bool:
    return spec.kind not in ("outside", "external") and spec.target.startswith("grassland.")


def command_started() -> float:
    """The ``time.perf_counter()`` value at which this process started (Linux: from
    ``/proc/self/stat`` and the boot-time clock, to 10 ms), so that the interpreter's start-up
    and every import count against ``--time-limit``; elsewhere the first import of this module."""
    try:
        with open("/proc/self/stat", "rb") as fh:
            fields = fh.read().rsplit(b")", 1)[1].split()
        ticks = int(fields[19])  # field 22 of stat(5): starttime, clock ticks after boot
        age = time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf("SC_CLK_TCK")
        now = time.perf_counter()
        if 0.0 <= age < 3600.0:
            return now - age
    except (OSError, ValueError, IndexError, AttributeError):
        pass
    return _IMPORTED


_IMPORTED = time.perf_counter()


def isolation_available() -> bool:
    return hasattr(os, "fork") and os.environ.get("GRASSLAND_ISOLATION", "1") != "0"


def die_with_parent(sig: int = signal.SIGKILL) -> None:
    """Ask Linux to send ``sig`` (SIGKILL) to this process when its parent dies (no-op
    elsewhere)."""
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the request: follow it now
        os._exit(1)


def _become_subreaper() -> bool:
    """Make orphaned descendants of this process its children (Linux), so that none escapes
    the tree: a plugin's double-forked daemon in a new session still comes back here."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def descendants(root: int) -> list[int]:
    """Every live process below ``root`` (read from ``/proc``; empty where there is none)."""
    children: dict[int, list[int]] = {}
    try:
        entries = os.listdir("/proc")
    except OSError:
        return []
    for entry in entries:
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as fh:
                fields = fh.read().rsplit(b")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[0] in (b"Z", b"X"):  # dead, waiting to be reaped: nothing runs there
            continue
        children.setdefault(int(fields[1]), []).append(int(entry))
    out: list[int] = []
    stack = [root]
    while stack:
        for child in children.get(stack.pop(), []):
            out.append(child)
            stack.append(child)
    return out


def _kill_descendants() -> None:
    """SIGKILL every process below this one and reap them, until none is left (a subreaper
    gets the orphans of each killed process back as its children, so the loop converges)."""
    me = os.getpid()
    for _ in range(1000):
        tree = descendants(me)
        for pid in tree:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        while True:  # reap what has died
            try:
                pid, _ = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                break
            if pid == 0:
                break
        if not tree:
            return
        time.sleep(0.001)


def _address_space() -> int:
    """Bytes of address space this process holds now (``VmSize``)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return 0


def limit_memory(memory_limit: int | None) -> None:
    """Cap this process's address space at what it holds now plus ``memory_limit`` bytes
    (``RLIMIT_AS``; ``None``: no cap). Used by every guarded child, the field planner's too."""
    if memory_limit is None:
        return
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    want = _address_space() + memory_limit
    if hard != resource.RLIM_INFINITY:
        want = min(want, hard)
    with contextlib.suppress(ValueError, OSError):
        resource.setrlimit(resource.RLIMIT_AS, (want, hard))


def _memory_message(memory_limit: int | None, exc: BaseException) -> str:
    if memory_limit is None:
        limit = ""
    elif memory_limit < 2**30:  # 256M is not "0.2 GB"
        limit = f" ({memory_limit / 2**20:.0f} MB)"
    else:
        limit = f" ({memory_limit / 2**30:.1f} GB)"
    detail = str(exc).strip().rstrip(".")  # numba's ends with one; a note may follow
    return f"memory limit{limit} reached" + (f": {detail}" if detail else "")


#: A published plan as it travels: (tour of area indices, sigma), plain ints, copied when offered.
Plan = tuple[list[int], list[int]]


def _as_plan(tour: Any, sigma: Any) -> Plan | None:
    """A copy of a published plan (so that the solver may go on changing its arrays), or ``None``
    if it is not a plan of integers."""
    try:
        return [int(x) for x in tour], [int(x) for x in sigma]
    except (TypeError, ValueError):
        return None


def _better(plan: Plan, best: Plan | None) -> bool:
    """Does ``plan`` replace ``best``: more restored units (the sum of sigma)? Equal keeps the
    earlier one, so the choice does not depend on how often a solver offers its plan."""
    return best is None or sum(plan[1]) > sum(best[1])


class _Keeper:
    """``sink(tour, sigma)`` for :func:`grassland.core.budget.publish` that keeps the best plan
    in this process (a run without a guard process)."""

    def __init__(self) -> None:
        self.best: Plan | None = None

    def __call__(self, tour: Any, sigma: Any) -> None:
        plan = _as_plan(tour, sigma)
        if plan is not None and _better(plan, self.best):
            self.best = plan


def _in_process(
    name: str,
    inst: Instance,
    seed: int,
    time_limit: float | None,
    params: Mapping[str, Any],
    memory_limit: int | None,
    keep_plan: bool = True,
    fallback: Plan | None = None,
) -> Result:
    """Run ``name`` here under the memory budget. With ``keep_plan`` (and no guard listening to
    :func:`~grassland.core.budget.publish` already), a memory stop returns the best plan the run
    published (or ``fallback``); in a guard's child the parent keeps the plans and ``keep_plan``
    is off."""
    keeper = _Keeper() if keep_plan and not budget.publishing_active() else None
    if keeper is not None:
        keeper.best = fallback
    start = time.perf_counter()
    try:
        with budget.limits(memory_bytes=memory_limit), contextlib.ExitStack() as stack:
            if keeper is not None:
                stack.enter_context(budget.publishing(keeper))
            return algorithms.run(name, inst, seed=seed, time_limit=time_limit, params=params)
    except (MemoryError, budget.BudgetExceeded) as exc:
        message = _memory_message(memory_limit, exc)
        if keeper is None or keeper.best is None:
            raise RunFailed("memory_limit", message) from None
        elapsed = time.perf_counter() - start
        return _memory_result(message, elapsed, keeper.best, first=keeper.best is fallback)


# --- the child ------------------------------------------------------------------------------


def _read_exact(fd: int, size: int) -> bytes | None:
    parts: list[bytes] = []
    while size:
        chunk = os.read(fd, min(size, 1 << 20))
        if not chunk:
            return None
        parts.append(chunk)
        size -= len(chunk)
    return b"".join(parts)


def _write_message(fd: int, obj: Any) -> None:
    try:
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:  # noqa: BLE001 - an unpicklable result is reported, not lost
        data = pickle.dumps(("error", (f"result not transferable: {exc}", "")))
    _write_frame(fd, data)


def _write_frame(fd: int, data: bytes) -> None:
    """One message: its length, then its pickled bytes (read whole by the other side)."""
    view = memoryview(_HEADER.pack(len(data)) + data)
    while view:
        view = view[os.write(fd, view) :]


def _exit_message(spec: AlgorithmSpec, exc: BaseException) -> str:
    """What a ``SystemExit`` or ``KeyboardInterrupt`` raised by an algorithm means, in one line."""
    if isinstance(exc, SystemExit):
        return f"algorithm {spec.name!r} called sys.exit({exc.code!r}); an algorithm must return"
    return f"algorithm {spec.name!r} raised {type(exc).__name__} (nobody pressed Ctrl-C)"


def _serve_one(
    request: tuple[Any, ...], memory_limit: int | None, result_fd: int | None = None
) -> tuple[str, Any]:
    if request[0] == "probe":
        return _serve_probe(request[1])
    spec, inst, seed, time_limit, params, end, check = request
    sink = None if result_fd is None else _publisher(result_fd)
    try:
        if spec.name not in algorithms.REGISTRY:  # a plugin the parent registered after our fork
            spec.load()
            if spec.name not in algorithms.REGISTRY:
                algorithms.register(spec)
        if check:  # the parameters' own check, left to this child by the driver (imports)
            validate.params(spec.name, params, time_limit)
        if end is not None:  # the import is spent from the budget: the run gets what is left
            spec.load()
            time_limit = max(end - time.perf_counter(), MIN_RUN)
        bounds = None if result_fd is None else _bound_publisher(result_fd)
        with budget.publishing(sink), budget.publishing_bounds(bounds):  # the parent keeps them
            return "ok", _in_process(
                spec.name, inst, seed, time_limit, params, memory_limit, keep_plan=False
            )
    except RunFailed as exc:
        return exc.kind, exc.message
    except InputError as exc:  # sent as it is (its type says what failed), or as its text
        try:
            pickle.loads(pickle.dumps(exc))
            return "input_error", exc
        except Exception:  # noqa: BLE001
            return "input_error", InputError(str(exc))
    except MemoryError as exc:
        return "memory_limit", _memory_message(memory_limit, exc)
    except Exception as exc:  # noqa: BLE001 - the parent reports it
        return "error", (f"{type(exc).__name__}: {exc}", traceback.format_exc())
    except (SystemExit, KeyboardInterrupt) as exc:  # SIGINT is ignored here: the algorithm's own
        return "error", (_exit_message(spec, exc), traceback.format_exc())


def _serve_probe(spec: AlgorithmSpec) -> tuple[str, Any]:
    """Import an outside algorithm here, in a child, and say what the parent needs to know
    (its contract and its module's file), so that the parent never runs the plugin's code."""
    try:
        return "ok", algorithms.inspect_here(spec)
    except InputError as exc:
        return "input_error", InputError(str(exc))
    except BaseException as exc:  # noqa: BLE001 - whatever the import did, said in one line
        what = (_exit_message(spec, exc) if isinstance(exc, SystemExit | KeyboardInterrupt)
                else f"{type(exc).__name__}: {exc}")  # fmt: skip
        return "input_error", algorithms.PluginError(
            f"algorithm {spec.name!r}: cannot load {spec.target} ({what})"
        )


def _bound_publisher(result_fd: int) -> Any:
    """``sink(bound)`` for :func:`grassland.core.budget.publish_bound`: each proven bound goes to
    the parent as a ``bound`` message."""

    def sink(bound: int) -> None:
        _write_frame(result_fd, pickle.dumps(("bound", int(bound)),
                                             protocol=pickle.HIGHEST_PROTOCOL))  # fmt: skip

    return sink


def _publisher(result_fd: int) -> Any:
    """``sink(tour, sigma)`` for :func:`grassland.core.budget.publish`: each plan goes to the
    parent as an ``incumbent`` message (the parent reads them while it waits; callers publish
    only improvements, a few per run)."""

    def sink(tour: Any, sigma: Any) -> None:
        plan = _as_plan(tour, sigma)
        if plan is None:
            return
        try:  # a plan that cannot be sent (no memory left to pickle it) is dropped, not an answer
            data = pickle.dumps(("incumbent", plan), protocol=pickle.HIGHEST_PROTOCOL)
        except MemoryError:
            return
        _write_frame(result_fd, data)

    return sink


def _child_loop(task_fd: int, result_fd: int, memory_limit: int | None) -> None:
    """The forked child: serve requests until the parent closes the pipe, then leave without
    running the parent's exit handlers."""
    code = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and kills us
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        die_with_parent()
        algorithms.enter_run_process()  # outside algorithms are imported here, for real
        limit_memory(memory_limit)
        while True:
            head = _read_exact(task_fd, _HEADER.size)
            if head is None:
                break
            body = _read_exact(task_fd, _HEADER.unpack(head)[0])
            if body is None:
                break
            _write_message(result_fd, _serve_one(pickle.loads(body), memory_limit, result_fd))
    except BaseException:  # noqa: BLE001 - never return into the parent's code
        code = 70
    finally:
        os._exit(code)


class _Stop(Exception):  # noqa: N818 - a signal, not an error
    pass


def _on_stop(signum: int, frame: object) -> None:
    raise _Stop


def _supervise(task_fd: int, result_fd: int, memory_limit: int | None) -> None:
    """The supervisor of an outside algorithm's run: it forks the worker that serves the
    requests (and runs the plugin), is the subreaper of everything the plugin starts, and when
    the worker ends, or the parent asks (SIGTERM) or dies, kills the whole tree below it, then
    exits with the worker's status (``128 + signal`` when a signal killed it). It never runs
    the plugin's code."""
    code = 70
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, _on_stop)
        die_with_parent(signal.SIGTERM)  # a killed driver: clean up the tree, then go
        _become_subreaper()
        worker = os.fork()
        if worker == 0:  # pragma: no cover - the worker never returns
            _child_loop(task_fd, result_fd, memory_limit)
        os.close(task_fd)
        os.close(result_fd)
        try:
            _, status = os.waitpid(worker, 0)
            code = (128 + os.WTERMSIG(status) if os.WIFSIGNALED(status)
                    else os.WEXITSTATUS(status))  # fmt: skip
        except _Stop:
            code = 128 + signal.SIGTERM
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the cleanup is not interrupted
        _kill_descendants()
    except BaseException:  # noqa: BLE001 - never return into the parent's code
        with contextlib.suppress(BaseException):
            _kill_descendants()
    finally:
        os._exit(code)


# --- the parent -----------------------------------------------------------------------------


class Guard:
    """A forked child that runs algorithms for this process (see the module docstring).

    ``supervised`` (outside algorithms): the child is a supervisor that forks the worker and
    kills every process the run started when the run ends; :meth:`close` waits for that."""

    def __init__(self, memory_limit: int | None, supervised: bool = False) -> None:
        self.memory_limit = memory_limit
        self.supervised = supervised
        self.fingerprint = _fingerprint()
        sys.stdout.flush()
        sys.stderr.flush()
        task_r, task_w = os.pipe()
        result_r, result_w = os.pipe()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child never returns
            os.close(task_w)
            os.close(result_r)
            if supervised:
                _supervise(task_r, result_w, memory_limit)
            _child_loop(task_r, result_w, memory_limit)
        os.close(task_r)
        os.close(result_w)
        self.pid, self._task_w, self._result_r = pid, task_w, result_r
        self.alive = True

    def close(self) -> None:
        """Stop the child (it is idle, or it is killed) without waiting for it to be gone: a
        child that holds gigabytes takes a few tenths of a second to be torn down, which must
        not count against the run. A daemon thread reaps it."""
        if not self.alive:
            return
        self.alive = False
        for fd in (self._task_w, self._result_r):
            with contextlib.suppress(OSError):
                os.close(fd)
        if self.supervised:  # the supervisor kills the tree; wait (briefly) until it has
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGTERM)
            if _wait_for(self.pid, 5.0):
                return
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGKILL)
        threading.Thread(target=_reap, args=(self.pid,), daemon=True).start()

    def _death(self) -> RunFailed:
        """The child is gone without an answer: why."""
        self.alive = False
        with contextlib.suppress(OSError):
            os.close(self._task_w)
        with contextlib.suppress(OSError):
            os.close(self._result_r)
        try:
            _, status = os.waitpid(self.pid, 0)
        except ChildProcessError:
            return RunFailed("crashed", "the run's process disappeared")
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
        code = None if sig is not None else os.WEXITSTATUS(status)
        if self.supervised and code is not None and code > 128:  # the worker's signal
            sig, code = code - 128, None
        if sig is not None:
            why = " (perhaps the system ran out of memory)" if sig == signal.SIGKILL else ""
            with contextlib.suppress(ValueError):
                sig = signal.Signals(sig).name  # type: ignore[assignment]
            return RunFailed("crashed", f"the run died with signal {sig}{why}")
        return RunFailed(
            "crashed", f"the run exited with status {code} before it answered "
            "(os._exit, or a library that ended the process)"
        )  # fmt: skip

    def probe(self, spec: AlgorithmSpec) -> dict[str, Any]:
        """Import ``spec`` in the child and return what :func:`algorithms.inspect_here` says."""
        try:
            _write_message(self._task_w, ("probe", spec))
        except OSError:
            raise self._death() from None
        try:
            head = _read_exact(self._result_r, _HEADER.size)
            body = None if head is None else _read_exact(self._result_r, _HEADER.unpack(head)[0])
        except BaseException:
            self.close()
            raise
        if body is None:
            raise self._death()
        kind, payload = pickle.loads(body)
        if kind == "ok":
            return payload  # type: ignore[no-any-return]
        if kind == "input_error":
            raise payload
        raise RunFailed("error", str(payload))

    def run(
        self,
        spec: AlgorithmSpec,
        inst: Instance,
        seed: int,
        time_limit: float | None,
        params: Mapping[str, Any],
        started: float | None = None,
        fallback: Plan | None = None,
        check: bool = False,
    ) -> Result:
        """One run; ``started`` (a ``perf_counter`` value, default now) is when the command or
        task began (:func:`run_window`), ``fallback`` the plan returned if the run is stopped
        before it published one, ``check`` asks the child to check ``params`` first."""
        start = time.perf_counter()
        end = kill_at = None
        if time_limit is not None:
            end, kill_at = run_window(time_limit, start if started is None else started, inst.n)
        request = (spec, inst, seed, time_limit, dict(params), end, check)  # inst as it is
        try:
            _write_message(self._task_w, request)
        except OSError:
            raise self._death() from None
        incumbent = fallback  # the best plan so far: the driver's first plan, then the run's
        proven: int | None = None  # the least bound the run proved and published
        try:
            while True:
                ready, _, _ = select.select(
                    [self._result_r], [], [],
                    None if kill_at is None else max(kill_at - time.perf_counter(), 0.0),
                )  # fmt: skip
                if not ready:  # past the hard stop
                    self.close()
                    return _with_bound(spec, inst, proven, _stopped_result(
                        time_limit or 0.0, time.perf_counter() - start, incumbent,
                        first=incumbent is not None and incumbent is fallback,
                        since=start - (start if started is None else started),
                        own_plans_only=not _builtin(spec),
                    ))  # fmt: skip
                head = _read_exact(self._result_r, _HEADER.size)
                size = None if head is None else _HEADER.unpack(head)[0]
                body = None if size is None else _read_exact(self._result_r, size)
                if body is None:
                    break
                kind, payload = pickle.loads(body)
                if kind == "bound":  # a proven bound: the least is kept for a stopped run
                    proven = payload if proven is None else min(proven, payload)
                    continue
                if kind != "incumbent":
                    break
                if _better(payload, incumbent):
                    incumbent = payload  # the best offered (restored units: the sum of sigma)
        except BaseException:  # Ctrl-C (or anything else): the child goes first
            self.close()
            raise
        if body is None:
            raise self._death()
        if kind == "ok":
            return payload  # type: ignore[no-any-return]
        if kind == "input_error":
            raise payload
        self.close()  # after a failure the child's state is not trusted for the next run
        if kind == "memory_limit":
            if incumbent is None:
                raise RunFailed("memory_limit", payload)
            return _with_bound(spec, inst, proven, _memory_result(
                payload, time.perf_counter() - start, incumbent, first=incumbent is fallback
            ))  # fmt: skip
        message, details = payload
        raise RunFailed("error", message, details)


def _reap(pid: int) -> None:
    with contextlib.suppress(ChildProcessError):
        os.waitpid(pid, 0)


def _wait_for(pid: int, timeout: float) -> bool:
    """Reap child ``pid``, waiting at most ``timeout`` seconds; True once it is gone."""
    deadline = time.monotonic() + timeout
    delay = 0.0005
    while True:
        try:
            done, _ = os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:
            return True
        if done:
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(delay)
        delay = min(2 * delay, 0.02)


def probe(spec: AlgorithmSpec) -> dict[str, Any]:
    """Import the outside algorithm ``spec`` in a supervised child (never here) and return its
    contract and module file; a target that fails to import raises :class:`PluginError` with
    the cause (an exception, ``sys.exit``, a crash). Every process the import started is
    killed with the child."""
    guard = Guard(None, supervised=True)
    try:
        return guard.probe(spec)
    except RunFailed as exc:
        raise algorithms.PluginError(
            f"algorithm {spec.name!r}: cannot load {spec.target} ({exc.message})"
        ) from None
    finally:
        guard.close()


def _fingerprint() -> tuple[Any, ...]:
    """What a child inherits at its fork and a later run may depend on."""
    return tuple(sys.path), tuple(sorted(algorithms.REGISTRY.items()))


def _stopped_result(
    time_limit: float,
    elapsed: float,
    incumbent: Plan | None = None,
    first: bool = False,
    since: float = 0.0,
    own_plans_only: bool = False,
) -> Result:
    """The run killed at its hard stop: a ``time_limit`` stop, with ``incumbent`` if any;
    ``since``: seconds the command (or task) had run before the run started;
    ``own_plans_only``: an outside algorithm, which gets no first plan of the suite's."""
    where = (f"the start ({since + elapsed:.2f} s after the command's or task's start)"
             if since >= 0.05 else "the start")  # fmt: skip
    stopped = (
        f"killed {elapsed:.2f} s after {where}: the algorithm did not stop within the "
        f"{time_limit:g} s time limit plus the slack"
    )
    return _published_result("time_limit", stopped, elapsed, incumbent, first, own_plans_only)


def _memory_result(message: str, elapsed: float, incumbent: Plan, first: bool = False) -> Result:
    """The run stopped by its memory limit after it had published ``incumbent``."""
    return _published_result("memory_limit", message, elapsed, incumbent, first)


#: ``stats.stopped`` of a stopped run with no plan at all (not even the first plan).
NO_PLAN = (
    "; no plan: the run published none, and the nearest-neighbour tour with one unit per area "
    "is infeasible (the instance may have no feasible plan)"
)
#: The same for an outside algorithm: its result is only what it found itself (the suite's first
#: plan is not written in its name), so no plan says nothing about the instance.
NO_OWN_PLAN = (
    "; no plan: the run published none (an outside algorithm's result holds only the plans it "
    "published itself, never the suite's nearest-neighbour plan)"
)


def _published_result(
    stop: str,
    stopped: str,
    elapsed: float,
    incumbent: Plan | None,
    first: bool = False,
    own_plans_only: bool = False,
) -> Result:
    """A run that did not return: ``stop`` (``time_limit`` or ``memory_limit``) and why
    (``stats.stopped``), with the best plan it had published (re-scored by the evaluator
    downstream, like every plan), the driver's first plan (``first``: the run published nothing
    better), or none."""
    if incumbent is None:
        why = NO_OWN_PLAN if own_plans_only else NO_PLAN
        return Result(None, None, elapsed, stats=Stats(stopped=stopped + why), stop=stop)

    tour, sigma = incumbent
    how = ("; the plan is the nearest-neighbour tour with one unit per area, made before the "
           "run (it published nothing better)" if first
           else "; the plan is the last one it published before")  # fmt: skip
    return Result(
        tour=np.asarray(tour, dtype=np.int64),
        sigma=np.asarray(sigma, dtype=np.int64),
        runtime_s=elapsed,
        stats=Stats(stopped=stopped + how),
        stop=stop,
    )  # fmt: skip


_WARM: set[str] = set()


def warm_up(name: str) -> None:
    """Run a built-in algorithm once on a 3-area instance in this process, so that every child
    forked afterwards starts with its compiled kernels loaded (loading them takes ~1 s, which
    would otherwise count against the first run's time limit). Failures are ignored: the real
    run reports them."""
    spec = algorithms.get(name)
    if name in _WARM or spec.kind in ("outside", "external") or not spec.target.startswith(
        "grassland."
    ):  # outside algorithms are the user's code: never run behind their back
        return
    _WARM.add(name)
    tiny = Instance(
        name="warm-up",
        base=(0.0, 0.0),
        battery_capacity=1.0e7,
        areas=(Area(1, 30.0, 40.0, 0.5, 3), Area(2, 30.0, 0.0, 0.6, 3), Area(3, 0.0, 40.0, 0.7, 3)),
    )
    with contextlib.suppress(Exception):
        algorithms.run(name, tiny, seed=0, time_limit=2.0)


#: One persistent guard per thread (a Dask worker runs tasks in threads: each needs its own pipe
#: pair), and every guard of this process, so that :func:`shutdown` stops them all.
_LOCAL = threading.local()
_ALL: list[Guard] = []
_ALL_LOCK = threading.Lock()


def shutdown() -> None:
    """Stop every persistent guard of this process (a campaign calls it when done)."""
    with _ALL_LOCK:
        guards = list(_ALL)
        _ALL.clear()
    for g in guards:
        g.close()


def _persistent_guard(memory_limit: int | None) -> Guard:
    g: Guard | None = getattr(_LOCAL, "guard", None)
    if (
        g is None
        or not g.alive
        or g.memory_limit != memory_limit
        or g.fingerprint != _fingerprint()
    ):
        if g is not None:
            g.close()
        g = Guard(memory_limit)
        _LOCAL.guard = g
        with _ALL_LOCK:
            _ALL[:] = [x for x in _ALL if x.alive] + [g]
    return g


def run(
    name: str,
    inst: Instance,
    *,
    seed: int = 0,
    time_limit: float | None = None,
    params: Mapping[str, Any] | None = None,
    memory_limit: int | None = None,
    isolate: bool | None = None,
    persistent: bool = False,
    started: float | None = None,
    check: bool = False,
) -> Result:
    """Run algorithm ``name`` once, guarded (see the module docstring).

    ``persistent`` reuses this process's guard across calls (campaigns; call :func:`shutdown`
    at the end); otherwise a fresh child serves this one run, so it sees this process as it is now.

    With a ``time_limit``, ``started`` (a ``time.perf_counter()`` value, default now) is when the
    command or campaign task began: the run's own deadline and its hard stop count from there
    (:func:`run_window`), so start-up, imports and the first plan are spent from the limit and
    the re-scoring and writing after the run have their share kept back. The solver is then
    imported by the child, inside that budget (not warmed up here first), and ``check`` has the
    child check ``params`` first (:func:`grassland.app.validate.params`; the caller did the
    generic checks). Every run starts from :func:`first_plan`: a run stopped (time or memory)
    before it published a plan returns that one.

    Raises
    ------
    InputError
        The algorithm refused its input (a parameter, an instance beyond its reach).
    RunFailed
        It ran out of memory before it had published a plan (``kind="memory_limit"``; with a
        plan the result is that plan with ``stop == "memory_limit"``), raised
        (``"error"``, with the traceback in ``details``) or its process died (``"crashed"``).
    KeyboardInterrupt
        Ctrl-C: the child has been killed.
    """
    params = dict(params or {})
    if isolate is None:
        isolate = isolation_available()
    spec = algorithms.get(name)
    outside = spec.kind == "outside"
    if started is None:
        started = time.perf_counter()
    # the suite's own algorithms all start from a plan as good as this one; an outside
    # algorithm's result is its own (a plan it never found is not written in its name)
    fallback = first_plan(inst) if _builtin(spec) else None
    # exec: programs run in a process of their own, with their own limit (T + grace) and
    # cleanup (grassland.app.external); a guard's hard stop would kill them first, unclean
    if not isolate or spec.kind == "external":
        if outside:  # its code runs in this process: plans are re-scored in a clean one
            solution.distrust_this_process()
            algorithms.enter_run_process()
        if check:
            validate.params(name, params, time_limit)
        limit = time_limit
        if time_limit is not None and spec.kind != "external":
            # no hard stop here: the run's own limit is what is left. An exec: program keeps
            # T: its own process is killed at T + its grace (docs/plugins.md), counted from
            # its start
            limit = max(run_window(time_limit, started, inst.n)[0] - time.perf_counter(), MIN_RUN)
        try:
            return _in_process(name, inst, seed, limit, params, memory_limit, fallback=fallback)
        except (InputError, RunFailed):
            raise
        except Exception as exc:  # noqa: BLE001
            message = f"{type(exc).__name__}: {exc}"
            raise RunFailed("error", message, traceback.format_exc()) from exc
    how: dict[str, Any] = {"started": started, "fallback": fallback, "check": check}
    if outside:  # a fresh supervised child per run: nothing it does outlives the run
        guard = Guard(memory_limit, supervised=True)
        try:
            return guard.run(spec, inst, seed, time_limit, params, **how)
        finally:
            guard.close()
    if time_limit is None:  # import the solver before forking: the child starts with it loaded
        spec.load()
        warm_up(name)
    # with a time limit the child imports it, inside the budget and under the hard stop (an
    # import here cannot be cut short); a persistent child keeps it for the next runs
    if persistent:
        return _persistent_guard(memory_limit).run(spec, inst, seed, time_limit, params, **how)
    guard = Guard(memory_limit)
    try:
        return guard.run(spec, inst, seed, time_limit, params, **how)
    finally:
        guard.close()
