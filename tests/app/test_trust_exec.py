"""Trust boundaries of ``exec:`` programs and instance names (issue 29).

Each program here is a few lines of Python run with ``sys.executable``; every test checks what
the run left behind (processes, files) and how long it took, not only what it returned.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from grassland.app import algorithms, external, references, runner, sources
from grassland.app.cli import main
from grassland.app.store import Store
from grassland.core.errors import InputError
from grassland.core.instance import (
    NAME_PATTERN,
    check_name,
    instance_from_dict,
    instance_to_dict,
    parse_instance,
    read_instance,
)
from tests.conftest import INSTANCES, ROOT

N5 = sorted(INSTANCES.glob("small-s500-n5-*.json"))

#: The program every test runs: ``prog.py INSTANCE OUT MODE STATE`` where STATE is a folder the
#: program reports into (its argv, the pids it started), and MODE says what to do.
PROGRAM = textwrap.dedent(
    """
    import json, os, subprocess, sys, time
    inst_path, out, mode, state = sys.argv[1:5]
    def note(key, value):
        with open(os.path.join(state, key), "w") as fh:
            fh.write(str(value))
    note("argv", json.dumps(sys.argv))
    note("env", json.dumps(sorted(k for k in os.environ if k.startswith("GRASSLAND_EXEC_RUN_"))))
    inst = json.load(open(inst_path))
    ids = [a["id"] for a in inst["areas"] if 0.3 <= a["degradation"] <= 0.8]
    plan = {"tour": ids, "sigma": [1] * len(ids)}
    sleeper = [sys.executable, "-c", "import time; time.sleep(60)"]
    if mode in ("orphans", "orphans-sleep"):
        # one child in the group holding stdout and stderr, one in a session of its own
        a = subprocess.Popen(sleeper)
        b = subprocess.Popen(sleeper, start_new_session=True)
        note("pids", json.dumps([a.pid, b.pid]))
    if mode == "big":
        with open(out, "w") as fh:
            fh.write('{"tour": [], "sigma": [], "pad": "')
            fh.write("x" * (40 * 2**20))
            fh.write('"}')
        sys.exit(0)
    if mode == "fifo":
        os.mkfifo(out)
        sys.exit(0)
    if mode == "flood":
        chunk = b"y" * (1 << 20)
        for _ in range(200):  # 200 MB on stdout
            sys.stdout.buffer.write(chunk)
        for _ in range(20):  # 20 MB on stderr
            sys.stderr.buffer.write(chunk)
        sys.stderr.write("\\nlast words\\n")
    if mode == "rlimit":
        import resource
        note("rlimit", resource.getrlimit(resource.RLIMIT_AS)[0])
    if mode == "readonly":
        sub = os.path.join(os.path.dirname(inst_path), "locked")
        os.mkdir(sub)
        open(os.path.join(sub, "f"), "w").write("x")
        os.chmod(sub, 0)
    json.dump(plan, open(out, "w"))
    if mode in ("sleep", "orphans-sleep"):
        time.sleep(60)
    if mode == "flood":
        sys.exit(3)
    """
)


@pytest.fixture(autouse=True)
def _own_registry(monkeypatch):
    monkeypatch.setattr(algorithms, "REGISTRY", dict(algorithms.REGISTRY))


@pytest.fixture()
def state(tmp_path: Path) -> Path:
    folder = tmp_path / "state"
    folder.mkdir()
    return folder


@pytest.fixture()
def command(tmp_path: Path, state: Path):
    """``command(mode)``: the exec: template of the program in ``mode``."""
    path = tmp_path / "prog.py"
    path.write_text(PROGRAM)
    return lambda mode: f"exec:{sys.executable} {path} {{instance}} {{out}} {mode} {state}"


def _gone(pid: int, within: float = 2.0) -> bool:
    """Has process ``pid`` ended (or is only a zombie waiting for init)?"""
    end = time.monotonic() + within
    while time.monotonic() < end:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                if fh.read().rsplit(")", 1)[1].split()[0] in ("Z", "X"):
                    return True
        except (FileNotFoundError, ProcessLookupError):
            return True
        time.sleep(0.02)
    return False


def _run(cmd: str, name: str = "t", *, time_limit: float | None = 10.0, **params):
    spec = algorithms.get(f"{name}={cmd}")
    return algorithms.run(spec.name, read_instance(N5[0]), time_limit=time_limit, params=params)


# --- 1. names are never paths -----------------------------------------------------------------


TRAVERSAL = "../../../../tmp/x/victim"


@pytest.mark.parametrize(
    "name",
    [TRAVERSAL, "a/b", "..", ".", ".hidden", "-rf", "with space", "tab\there", "é", "x" * 201],
)
def test_a_bad_instance_name_is_one_clear_input_error(name):
    data = instance_to_dict(read_instance(N5[0]))
    data["name"] = name
    with pytest.raises(InputError, match=r"^name: ") as exc:
        instance_from_dict(data)
    assert "\n" not in str(exc.value)
    with pytest.raises(InputError, match=r"^f\.json: name: "):
        parse_instance(json.dumps(data), "f.json")
    with pytest.raises(InputError, match=r"^name: "):  # built in code, not read: the same rule
        read_instance(N5[0]).replace(name=name)


def test_every_shipped_instance_name_passes_and_matches_its_file():
    files = sorted(INSTANCES.glob("*.json"))
    assert len(files) > 300
    for f in files:
        name = json.loads(f.read_text())["name"]
        assert check_name(name) == name and f.stem == name
        assert NAME_PATTERN.fullmatch(name)


def test_exec_names_no_file_after_the_instance(command, state, tmp_path):
    """The traversal name cannot reach external.py any more; and even a valid name is never a
    path: the instance file is always ``instance.json``, ``{name}`` is text only."""
    victim = tmp_path / "victim.json"
    spec = algorithms.get(f"nm=exec:{command('ok')[5:]} {{name}}")
    inst = read_instance(N5[0])
    res = algorithms.run(spec.name, inst, time_limit=10)
    assert res.sigma is not None and len(res.sigma) == inst.n
    argv = json.loads((state / "argv").read_text())
    assert Path(argv[1]).name == "instance.json" and Path(argv[2]).name == "solution.json"
    assert argv[-1] == inst.name
    assert not Path(argv[1]).parent.exists()  # the run's folder is gone
    assert not victim.exists()


def test_campaign_name_is_never_dot_dot(tmp_path):
    assert sources.campaign_name([tmp_path / "...json"]) == tmp_path.name
    assert sources.campaign_name([tmp_path / "small-a.json"]) == "small-a"


def test_a_reference_under_a_traversal_name_reads_no_file(tmp_path):
    (tmp_path / "results" / "exact").mkdir(parents=True)
    assert references._proved_on(tmp_path / "results" / "exact", TRAVERSAL) is None


# --- 2. exec: runs ---------------------------------------------------------------------------


def test_a_40_mb_solution_is_refused_before_it_is_read(command):
    start = time.perf_counter()
    with pytest.raises(external.ExternalError, match=r"solution of 40\.0 MB; at most 32 MB"):
        _run(command("big"))
    assert time.perf_counter() - start < 4.0  # parsing it took 54 s


def test_a_fifo_as_the_solution_does_not_hang(command):
    start = time.perf_counter()
    with pytest.raises(external.ExternalError, match="not a regular file"):
        _run(command("fifo"))
    assert time.perf_counter() - start < 4.0


def test_floods_on_stdout_and_stderr_are_bounded(command):
    start = time.perf_counter()
    with pytest.raises(external.ExternalError, match="exited with status 3: .*last words"):
        _run(command("flood"))
    assert time.perf_counter() - start < 4.5


def test_children_holding_stdout_neither_hang_the_run_nor_survive_it(command, state):
    start = time.perf_counter()
    res = _run(command("orphans"))
    assert time.perf_counter() - start < 3.0  # the children sleep 60 s with stdout open
    assert res.tour is not None
    pids = json.loads((state / "pids").read_text())
    assert len(pids) == 2 and all(_gone(p) for p in pids)  # the setsid one too (the marker)
    marker = json.loads((state / "env").read_text())
    assert len(marker) == 1 and marker[0].startswith(external.MARKER_PREFIX)


def test_the_kill_comes_at_t_plus_grace_through_the_guarded_runner(command, state):
    """``grace`` reaches external.solve and wins over the guard's hard stop (T + 0.75 s here):
    the kill is at T + grace, the run is an ExternalError, and nothing is left."""
    spec = algorithms.get(f"slow={command('orphans-sleep')}")
    inst = read_instance(N5[0])
    start = time.perf_counter()
    with pytest.raises(external.ExternalError, match=r"killed after 2\.2 s \(time limit 1 s "
                       r"\+ grace 1\.2 s\)"):  # fmt: skip
        runner.run(spec.name, inst, time_limit=1.0, params={"grace": 1.2}, isolate=True)
    elapsed = time.perf_counter() - start
    assert 2.2 <= elapsed < 3.2, elapsed
    argv = json.loads((state / "argv").read_text())
    assert not Path(argv[1]).parent.exists()
    assert all(_gone(p) for p in json.loads((state / "pids").read_text()))


def test_timeout_sets_the_limit_outright(command):
    start = time.perf_counter()
    with pytest.raises(external.ExternalError, match=r"killed after 0\.5 s \(timeout 0\.5 s\)"):
        _run(command("sleep"), time_limit=None, timeout=0.5)
    assert time.perf_counter() - start < 2.5


@pytest.mark.parametrize(
    ("params", "message"),
    [({"grace": -1}, "grace must be >= 0"), ({"timeout": 0}, "timeout must be > 0"),
     ({"grace": "soon"}, "grace must be a number"), ({"threads": 2}, "unknown parameter")],
)  # fmt: skip
def test_bad_parameters_are_input_errors(command, params, message):
    with pytest.raises(InputError, match=message):
        _run(command("ok"), **params)


def test_the_memory_limit_is_the_programs_address_space(command, state):
    spec = algorithms.get(f"mem={command('rlimit')}")
    runner.run(spec.name, read_instance(N5[0]), time_limit=10, memory_limit=3 * 2**30)
    assert int((state / "rlimit").read_text()) == 3 * 2**30


def test_an_unreadable_subfolder_does_not_keep_the_temp_folder(command, state):
    _run(command("readonly"))
    argv = json.loads((state / "argv").read_text())
    assert not Path(argv[1]).parent.exists()


def test_a_killed_run_is_stored_as_an_error_in_a_campaign(command, tmp_path, capsys):
    out = tmp_path / "res"
    prog = command("sleep")[len("exec:"):]
    argv = ["compare", "--instances", str(N5[0]), "--runs", "1", "--jobs", "1",
            "--external", f"slow={prog}", "--param", "slow:grace=0.3", "--time-limit", "1",
            "--out-dir", str(out), "--no-progress", "--no-report"]  # fmt: skip
    start = time.perf_counter()
    assert main(argv) == 1
    assert time.perf_counter() - start < 30  # the program would sleep 60 s
    assert "killed after 1.3 s" in capsys.readouterr().err
    with Store(out / "campaign" / "runs.sqlite") as store:
        frame = store.frame()
    assert list(frame["status"]) == ["error"] and frame["restored"].isna().all()


DRIVER = textwrap.dedent(
    """
    import sys
    from grassland.app import algorithms
    from grassland.core.instance import read_instance
    spec = algorithms.get("drv=" + sys.argv[1])
    algorithms.run(spec.name, read_instance(sys.argv[2]), time_limit=60)
    """
)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_the_driver_killed_leaves_nothing(command, state, tmp_path, sig):
    """SIGTERM of the driver: the whole tree and the folder go (cleanup runs, then the driver
    dies of SIGTERM). SIGKILL: no cleanup can run in the driver; the program dies with it
    (PR_SET_PDEATHSIG) and the run's watchdog kills the rest and removes the folder."""
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    with (tmp_path / "driver.err").open("wb") as log:
        proc = subprocess.Popen(
            [sys.executable, str(driver), command("orphans-sleep"), str(N5[0])],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=log,
        )  # fmt: skip
    try:
        end = time.monotonic() + 4.0
        while not (state / "pids").exists() and time.monotonic() < end:
            time.sleep(0.02)
        assert (state / "pids").exists(), (tmp_path / "driver.err").read_text()
        time.sleep(0.1)
        program = _program_pid(state)
        proc.send_signal(sig)
        assert proc.wait(5) == -sig
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    pids = json.loads((state / "pids").read_text())
    folder = Path(json.loads((state / "argv").read_text())[1]).parent
    try:
        assert _gone(program) and all(_gone(p) for p in pids)
        end = time.monotonic() + 2.0  # after a SIGKILL the watchdog removes it
        while folder.exists() and time.monotonic() < end:
            time.sleep(0.02)
        assert not folder.exists()
    finally:  # a failure must not leave them behind either
        for p in pids:
            if not _gone(p, 0.0):
                os.kill(p, signal.SIGKILL)
        shutil.rmtree(folder, True)


def _program_pid(state: Path) -> int:
    """The pid of the program: the parent of the first child it started."""
    child = json.loads((state / "pids").read_text())[0]
    with open(f"/proc/{child}/stat") as fh:
        return int(fh.read().rsplit(")", 1)[1].split()[1])


# --- 3. instance inputs that are not regular files ---------------------------------------------


def test_a_named_pipe_instance_is_refused_at_once(tmp_path):
    fifo = tmp_path / "inst.json"
    os.mkfifo(fifo)
    start = time.perf_counter()
    with pytest.raises(InputError, match=r"is a named pipe .*not a regular file"):
        read_instance(fifo)
    with pytest.raises(InputError, match=r"is a named pipe .*not a regular file"):
        sources.expand_instances([str(fifo)])
    assert time.perf_counter() - start < 1.0


def test_process_substitution_says_what_it_is(tmp_path):
    """``--instances <(cat f)`` is /dev/fd/N, a pipe: not "no such file"."""
    r, w = os.pipe()
    try:
        path = f"/dev/fd/{r}"
        with pytest.raises(InputError, match=r"/dev/fd/\d+: is a named pipe or a <\(\.\.\.\)"):
            sources.expand_instances([path])
        with pytest.raises(InputError, match="not a regular file"):
            read_instance(path)
    finally:
        os.close(r)
        os.close(w)


def test_the_cli_refuses_a_pipe_with_one_line(tmp_path, capsys):
    fifo = tmp_path / "p.json"
    os.mkfifo(fifo)
    assert main(["solve", str(fifo), "-a", "greedy", "--out", str(tmp_path / "o.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "not a regular file" in err


def test_the_preset_carries_the_full_command(command):
    cmd = command("ok")
    spec = algorithms.get(f"full={cmd}")
    assert spec.preset == {"command": cmd[len("exec:"):]}
