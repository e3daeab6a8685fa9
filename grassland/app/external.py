"""Outside programs as algorithms: run an executable per instance, read the plan it writes.

``exec:COMMAND`` (``grassland solve --algorithm``, ``grassland compare --algorithms`` or
``--external NAME=COMMAND``) is a command template. Before each run the placeholders are filled
in: ``{instance}`` (the instance file, written as ``instance.json`` to a fresh temporary folder),
``{out}`` (``solution.json`` in that folder: where the program must write its solution),
``{seed}``, ``{time_limit}`` (seconds; empty when none is set), ``{max_evaluations}`` (the
evaluation budget, ``--max-evaluations``; empty when none is set: a command that has it declares
that the program keeps the budget) and ``{name}`` (the instance name, as text only: no file is
ever named after it). The command is split like a shell would
(``shlex``) but run without a shell. The program writes either a ``grassland-solution/1`` file or
just ``{"tour": [ids], "sigma": [...]}`` (optionally ``"history"``); the plan is checked and
re-scored like every other plan.

What the suite guarantees (docs/plugins.md, "Outside programs"):

- **The time limit is enforced**: with ``--time-limit T`` the program is killed ``T + grace``
  seconds after it started (``grace`` defaults to half the command's slack, ``max(0.05 T,
  0.5 s)``, so that the command keeps its promise of ``T + max(10 % of T, 1 s)``; a ``timeout``
  parameter sets the limit outright). The wait is on the process, not on its pipes: a program
  that exits while a child of it still holds stdout or stderr does not hold up the run.
- **Nothing outlives the run**, however it ends (normal exit, kill at the limit, an exception,
  Ctrl-C, SIGTERM of the driver): the program's process group is killed, then every process whose
  environment carries this run's marker variable (``GRASSLAND_EXEC_RUN_<hex>=1``, set for the
  program and inherited by its children, also by those that started their own session) is
  killed, and the temporary folder is removed. Should the driver itself be SIGKILLed, the program
  gets SIGKILL too (``PR_SET_PDEATHSIG`` on Linux) and the run's :data:`WATCHDOG` process does
  the rest.
- **Bounded reads**: stdout is discarded (``/dev/null``); of stderr only the last
  :data:`STDERR_TAIL` bytes are kept (drained as it comes, so a chatty program never blocks); the
  solution file must be a regular file of at most :data:`MAX_OUTPUT_BYTES` (32 MB), checked
  before it is read.
- **The memory limit** of the run (``--memory-limit``) is the program's address-space limit
  (``RLIMIT_AS``).

A program that is killed, exits non-zero, writes no file, or writes something that is not a plan
of the instance raises :class:`ExternalError`: a campaign stores that run as an error, never as a
result.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import math
import os
import resource
import select
import shlex
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from grassland.app.contracts import PluginError, result_from_dict
from grassland.app.plugins import AlgorithmSpec
from grassland.core import budget
from grassland.core.errors import InputError
from grassland.core.instance import MAX_FILE_BYTES, Instance, dumps_instance
from grassland.core.result import Result
from grassland.core.solution import FORMAT as SOLUTION_FORMAT

PLACEHOLDERS = ("{instance}", "{out}", "{seed}", "{time_limit}", "{max_evaluations}", "{name}")
#: The placeholder by which a command declares that its program keeps an evaluation budget.
BUDGET_PLACEHOLDER = "{max_evaluations}"
def default_grace(time_limit: float | None) -> float:
    """Seconds a program may run past its time limit before it is killed: half the slack
    ``max(10 % of T, 1 s)`` the command may take past ``T`` (the rest is for reading and
    re-scoring its plan); 5 s when there is no time limit (only ``timeout`` can kill then)."""
    return 5.0 if time_limit is None else 0.5 * max(0.1 * time_limit, 1.0)
#: The largest solution file read (the limit of every instance and solution file).
MAX_OUTPUT_BYTES = MAX_FILE_BYTES
#: Bytes of the program's stderr kept for the error message (the last ones).
STDERR_TAIL = 64 * 1024
#: Prefix of the environment variable that marks the processes of one run.
MARKER_PREFIX = "GRASSLAND_EXEC_RUN_"
#: The parameters an ``exec:`` program takes (everything else is refused).
PARAMS = ("grace", "timeout", "max_evaluations")

_PR_SET_PDEATHSIG = 1


class ExternalError(PluginError):
    """An external program failed: killed at its time limit, non-zero exit, no or bad output."""


class _Terminated(BaseException):  # noqa: N818 - a signal, not an error
    """SIGTERM arrived while a program ran (raised by the handler :func:`_sigterm_cleanup`
    installs, so that the ``finally`` blocks clean up before the process dies)."""


def _argv(command: str) -> list[str]:
    try:
        argv = shlex.split(command)
    except ValueError as exc:
        raise InputError(f"exec:{command}: cannot split the command ({exc})") from None
    if not argv:
        raise InputError("exec: the command is empty")
    return argv


def spec(command: str, name: str | None = None) -> AlgorithmSpec:
    """The registry entry of ``exec:COMMAND``; the command must use ``{instance}`` and ``{out}``.

    The full command is the entry's ``preset["command"]``, so it is part of the run's key."""
    command = command.strip()
    argv = _argv(command)
    for needed in ("{instance}", "{out}"):
        if needed not in command:
            raise InputError(f"exec:{command}: the command must contain {needed}")
    program = Path(argv[0]).name
    stem = Path(program).stem
    if stem.startswith("python"):  # an interpreter: name it after the script it runs
        script = next((a for a in argv[1:] if a.endswith(".py")), None)
        stem = Path(script).stem if script else stem
    return AlgorithmSpec(
        name or f"exec-{stem}",
        "external",
        "grassland.app.external:solve",
        f"external program {program}",
        preset={"command": command},
    )


def _fill(part: str, values: dict[str, str]) -> str:
    for key, value in values.items():
        part = part.replace(key, value)
    return part


def _tail(data: bytes, lines: int = 3) -> str:
    text = data.decode("utf-8", "replace").strip().splitlines()
    return " | ".join(text[-lines:]) if text else "(nothing on stderr)"


def _seconds(key: str, value: Any, *, zero: bool) -> float:
    """A ``grace``/``timeout`` parameter as seconds (finite; ``zero``: 0 allowed)."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"exec: {key} must be a number of seconds, got {value!r}")
    if value < 0 or (value == 0 and not zero):
        raise InputError(f"exec: {key} must be {'>= 0' if zero else '> 0'} s, got {value!r}")
    return float(value)


# --- the process tree -------------------------------------------------------------------------


def _prctl() -> Callable[..., int] | None:
    """libc's ``prctl``, looked up before the fork (the child only calls it)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).prctl  # type: ignore[no-any-return]
    except (OSError, AttributeError):
        return None


def _address_limit(memory: int | None) -> tuple[int, int] | None:
    """The ``RLIMIT_AS`` pair for the program (never above the current limits)."""
    if memory is None:
        return None
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    want = int(memory)
    for cap in (soft, hard):
        if cap != resource.RLIM_INFINITY:
            want = min(want, cap)
    return want, hard


def _child_setup(parent: int, memory: int | None) -> Callable[[], None]:
    """The program's ``preexec_fn``: die with the driver, then the address-space limit. Only
    calls prepared in the parent (no imports, no lookups) run in the forked child."""
    prctl = _prctl()
    limit = _address_limit(memory)
    setrlimit, rlimit_as = resource.setrlimit, resource.RLIMIT_AS

    def setup() -> None:
        if prctl is not None:
            prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
            if os.getppid() != parent:  # the driver died before the request: follow it
                os._exit(1)
        if limit is not None:
            with contextlib.suppress(ValueError, OSError):
                setrlimit(rlimit_as, limit)

    return setup


def _marked(marker: bytes) -> Iterator[int]:
    """Pids of this user's processes whose environment holds ``marker`` (``KEY=1``)."""
    me = os.getpid()
    try:
        entries = os.listdir("/proc")
    except OSError:
        return
    for entry in entries:
        if not entry.isdigit() or int(entry) == me:
            continue
        try:
            with open(f"/proc/{entry}/environ", "rb") as fh:
                env = fh.read()
        except OSError:  # gone, or another user's
            continue
        if marker in env.split(b"\0"):
            yield int(entry)


def _kill_tree(pgid: int | None, marker: bytes) -> int:
    """SIGKILL the process group ``pgid`` (``None``: the program is reaped, its id may be
    another's now) and every marked process, until none is left (a marked process may fork while
    we look). Returns how many marked processes were killed."""
    if pgid is not None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(pgid, signal.SIGKILL)
    killed = 0
    for _ in range(50):
        found = list(_marked(marker))
        if not found:
            break
        for pid in found:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)
                killed += 1
        time.sleep(0.002)
    return killed


def _wait_exit(proc: subprocess.Popen[bytes], timeout: float | None) -> bool:
    """Wait until the program has exited, without reaping it (its pid, and so its process group
    id, stays taken until :meth:`Popen.wait`); ``False`` when ``timeout`` passed first. Waits on
    the process itself: pipes its children may hold open do not matter."""
    deadline = None if timeout is None else time.monotonic() + timeout
    pidfd = -1
    with contextlib.suppress(AttributeError, OSError):
        pidfd = os.pidfd_open(proc.pid)
    try:
        while True:
            try:
                info = os.waitid(os.P_PID, proc.pid, os.WEXITED | os.WNOWAIT | os.WNOHANG)
            except ChildProcessError:
                return True
            if info is not None and info.si_pid:
                return True
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                return False
            if pidfd >= 0:  # readable when the process exits
                select.select([pidfd], [], [], left)
            else:
                time.sleep(0.01 if left is None else min(0.01, left))
    finally:
        if pidfd >= 0:
            os.close(pidfd)


#: The watchdog of one run (``python -I -S -c WATCHDOG FOLDER MARKER``): a process of its own
#: session that waits on a pipe from the driver. The driver sends the program's pid when it has
#: started and ``done`` after its own cleanup; end of file without ``done`` means the driver died
#: (SIGKILL, where no ``finally`` runs): then the watchdog kills the program's group and every
#: marked process and removes the folder.
WATCHDOG = r"""
import os, shutil, signal, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
folder, marker = sys.argv[1], sys.argv[2].encode()
lines = sys.stdin.buffer.read().split()
if lines[-1:] == [b"done"]:
    sys.exit(0)
for pid in lines[:1]:
    try:
        os.killpg(int(pid), signal.SIGKILL)
    except OSError:
        pass
for _ in range(50):
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                with open("/proc/" + entry + "/environ", "rb") as fh:
                    if marker in fh.read().split(b"\0"):
                        found.append(int(entry))
            except OSError:
                pass
    if not found:
        break
    for pid in found:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    time.sleep(0.002)
shutil.rmtree(folder, ignore_errors=True)
"""


class _Watchdog:
    """The run's :data:`WATCHDOG`, or nothing where it cannot start (no ``/proc``)."""

    def __init__(self, folder: str, marker: bytes) -> None:
        self._fd = -1
        self._proc: subprocess.Popen[bytes] | None = None
        if not os.path.isdir("/proc"):
            return
        read_fd, self._fd = os.pipe()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-I", "-S", "-c", WATCHDOG, folder, marker.decode()],
                stdin=read_fd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True, close_fds=True,
            )  # fmt: skip
        except (OSError, ValueError):
            os.close(self._fd)
            self._fd = -1
        finally:
            os.close(read_fd)

    def send(self, text: str) -> None:
        if self._fd >= 0:
            with contextlib.suppress(OSError):
                os.write(self._fd, text.encode() + b"\n")

    def close(self) -> None:
        """The driver has cleaned up: the watchdog leaves without doing anything."""
        if self._fd >= 0:
            self.send("done")
            with contextlib.suppress(OSError):
                os.close(self._fd)
            self._fd = -1
        if self._proc is not None:  # it leaves at once on "done"
            try:
                self._proc.wait(2.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
            self._proc = None


class _StderrTail:
    """A pipe for the program's stderr, drained by a thread that keeps the last
    :data:`STDERR_TAIL` bytes."""

    def __init__(self) -> None:
        self.read_fd, self.write_fd = os.pipe()
        self._data = bytearray()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._drain, daemon=True)

    def start(self) -> None:
        os.close(self.write_fd)  # the program holds the only write end now
        self.write_fd = -1
        self._thread.start()

    def _drain(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.read_fd], [], [], 0.1)
            if not ready:
                continue
            try:
                chunk = os.read(self.read_fd, 1 << 16)
            except OSError:
                return
            if not chunk:
                return
            self._data += chunk
            if len(self._data) > STDERR_TAIL:
                del self._data[: len(self._data) - STDERR_TAIL]

    def close(self) -> bytes:
        """Stop draining (the writers are dead by now) and return what was kept."""
        if self._thread.is_alive():
            self._thread.join(0.5)  # EOF comes at once once every writer is gone
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(0.5)
        for fd in (self.read_fd, self.write_fd):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.read_fd = self.write_fd = -1
        return bytes(self._data)


@contextlib.contextmanager
def _sigterm_cleanup() -> Iterator[None]:
    """In the main thread with SIGTERM at its default (death), turn SIGTERM into an exception
    for the duration of the run, so that the cleanup runs; the signal is re-delivered after it
    (the process then dies of SIGTERM, as it would have)."""
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(
        signal.SIGTERM
    ) is not signal.SIG_DFL:
        yield  # a handler of the application's (the CLI's raises) or SIG_IGN: left alone
        return

    def on_term(signum: int, frame: Any) -> None:
        raise _Terminated

    signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    except _Terminated:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
        raise
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _remove(folder: str) -> None:
    """Remove the run's folder, also subfolders the program made unreadable."""

    def fix(func: Any, path: str, exc: Any) -> None:
        with contextlib.suppress(OSError):
            os.chmod(os.path.dirname(path), 0o700)
            if os.path.isdir(path) and not os.path.islink(path):
                os.chmod(path, 0o700)
                shutil.rmtree(path, ignore_errors=True)
            else:
                os.unlink(path)

    for _ in range(2):
        if not os.path.lexists(folder):
            return
        shutil.rmtree(folder, onerror=fix)


def _read_output(path: Path, who: str, err: bytes) -> Any:
    """The program's solution file: a regular file of at most :data:`MAX_OUTPUT_BYTES`, size
    checked before reading (never opened blocking: a FIFO there cannot hang the run)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise ExternalError(f"{who} wrote no solution file to {{out}}: {_tail(err)}") from None
    except OSError as exc:
        if exc.errno == errno.ENXIO:  # a FIFO with no writer
            raise ExternalError(f"{who}: its {{out}} is not a regular file") from None
        raise ExternalError(f"{who}: cannot read its solution ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise ExternalError(f"{who}: its {{out}} is not a regular file")
        if st.st_size > MAX_OUTPUT_BYTES:
            raise ExternalError(
                f"{who} wrote a solution of {st.st_size / 2**20:.1f} MB; at most "
                f"{MAX_OUTPUT_BYTES / 2**20:.0f} MB is read"
            )
        raw = fh.read(MAX_OUTPUT_BYTES + 1)
    if len(raw) > MAX_OUTPUT_BYTES:
        raise ExternalError(f"{who} wrote a solution of more than {MAX_OUTPUT_BYTES >> 20} MB")
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ExternalError(f"{who} wrote a solution that is not JSON ({exc})") from None


def solve(
    inst: Instance,
    *,
    seed: int,
    time_limit: float | None,
    command: str,
    grace: float | None = None,
    timeout: float | None = None,
    max_evaluations: int | None = None,
    **unknown: Any,
) -> Result:
    """Run ``command`` on ``inst`` and return its checked plan; see the module docstring."""
    if max_evaluations is not None and BUDGET_PLACEHOLDER not in command:
        raise InputError(f"exec: max_evaluations needs {BUDGET_PLACEHOLDER} in the command (the "
                         "program's own flag), or the budget would be ignored")  # fmt: skip
    if max_evaluations is not None and (
        isinstance(max_evaluations, bool) or not isinstance(max_evaluations, int)
        or max_evaluations < 1
    ):  # fmt: skip
        raise InputError(f"exec: max_evaluations must be an integer >= 1, got {max_evaluations!r}")
    if unknown:
        raise InputError(
            f"exec: unknown parameter(s) {', '.join(sorted(unknown))}; an exec: program takes "
            f"{' and '.join(PARAMS)} (pass other settings in the command)"
        )
    grace = default_grace(time_limit) if grace is None else _seconds("grace", grace, zero=True)
    timeout = None if timeout is None else _seconds("timeout", timeout, zero=False)
    limit = timeout if timeout is not None else (None if time_limit is None else time_limit + grace)
    argv0 = _argv(command)[0]
    with _sigterm_cleanup():
        data, runtime = _run(inst, seed, time_limit, command, limit, grace, timeout,
                             max_evaluations)
    source = f"{argv0} wrote"
    if isinstance(data, dict) and data.get("format") == SOLUTION_FORMAT:
        if data.get("instance") not in (None, inst.name):
            raise ExternalError(
                f"{source} a solution of {data.get('instance')!r}, not {inst.name!r}"
            )
    try:
        result = result_from_dict(inst, data, source)
    except PluginError as exc:
        raise ExternalError(str(exc)) from None
    result.runtime_s = runtime
    return result


def _run(
    inst: Instance,
    seed: int,
    time_limit: float | None,
    command: str,
    limit: float | None,
    grace: float,
    timeout: float | None,
    max_evaluations: int | None = None,
) -> tuple[Any, float]:
    """One run of the program: its parsed output and its wall-clock seconds. Whatever happens,
    the process tree and the temporary folder are gone when this returns or raises."""
    marker_key = MARKER_PREFIX + uuid.uuid4().hex
    marker = f"{marker_key}=1".encode()
    err = _StderrTail()
    tmp = tempfile.mkdtemp(prefix="grassland-exec-")
    proc: subprocess.Popen[bytes] | None = None
    reaped = False
    watchdog: _Watchdog | None = None
    try:
        watchdog = _Watchdog(tmp, marker)
        inst_path = Path(tmp) / "instance.json"  # never named after the instance
        out_path = Path(tmp) / "solution.json"
        inst_path.write_text(dumps_instance(inst), encoding="utf-8")
        values = {
            "{instance}": str(inst_path),
            "{out}": str(out_path),
            "{seed}": str(seed),
            "{time_limit}": "" if time_limit is None else f"{time_limit:g}",
            BUDGET_PLACEHOLDER: "" if max_evaluations is None else str(max_evaluations),
            "{name}": inst.name,
        }
        argv = [_fill(p, values) for p in _argv(command)]
        env = {**os.environ, marker_key: "1"}
        setup = _child_setup(os.getpid(), budget.memory_budget())
        start = time.perf_counter()
        try:
            proc = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=err.write_fd,
                env=env,
                start_new_session=True,  # its own process group and session
                preexec_fn=setup,  # noqa: PLW1509 - prepared calls only (see _child_setup)
            )
        except OSError as exc:
            raise ExternalError(f"{argv[0]}: cannot run ({exc.strerror or exc})") from None
        watchdog.send(str(proc.pid))
        err.start()
        finished = _wait_exit(proc, limit)
        runtime = time.perf_counter() - start
        _kill_tree(proc.pid, marker)  # children it left behind, before its pid is released
        proc.wait()
        reaped = True
        stderr = err.close()
        if not finished:
            why = (
                f"timeout {timeout:g} s" if timeout is not None
                else f"time limit {time_limit:g} s + grace {grace:g} s"
            )  # fmt: skip
            raise ExternalError(f"{argv[0]} killed after {limit:g} s ({why}): {_tail(stderr)}")
        if proc.returncode != 0:
            raise ExternalError(f"{argv[0]} exited with status {proc.returncode}: {_tail(stderr)}")
        return _read_output(out_path, argv[0], stderr), runtime
    finally:
        if proc is not None:
            _kill_tree(None if reaped else proc.pid, marker)
            with contextlib.suppress(Exception):
                proc.wait(1.0)
        err.close()
        _remove(tmp)
        if watchdog is not None:
            watchdog.close()
