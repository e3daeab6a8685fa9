"""The CLI: solve / verify / generate, exit codes, clean one-line errors, nothing half-written."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

from grassland.app.cli import main
from grassland.core.instance import write_instance
from tests.conftest import INSTANCES, hand_instance

PAPER = INSTANCES / "paper-s500-n15-i1.json"


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(args)
    out, err = capsys.readouterr()
    return rc, out, err


def test_solve_then_verify(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s.json"
    rc, stdout, _ = _run(["solve", str(PAPER), "--algorithm", "greedy", "--out", str(out)], capsys)
    assert rc == 0 and "restored" in stdout
    data = json.loads(out.read_text())
    assert data["format"] == "grassland-solution/1" and data["algorithm"] == "greedy"
    assert data["feasible"] is True and data["restored"] == sum(data["sigma"])
    assert sorted(data["tour"]) == list(range(1, 16))
    assert data["energy"]["total"] <= 1.36e7
    rc, stdout, _ = _run(["verify", str(PAPER), str(out)], capsys)
    assert rc == 0 and "feasible   yes" in stdout
    assert f"restored   {data['restored']}" in stdout


def test_verify_infeasible_plan_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s.json"
    main(["solve", str(PAPER), "-a", "greedy", "--out", str(out)])
    data = json.loads(out.read_text())
    data["sigma"] = [10] * 15  # everything at capacity cannot fit the battery
    out.write_text(json.dumps(data))
    rc, stdout, _ = _run(["verify", str(PAPER), str(out)], capsys)
    assert rc == 1 and "exceeds battery" in stdout


def test_skipped_areas_are_listed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    inst_path, out = tmp_path / "h.json", tmp_path / "s.json"
    write_instance(hand_instance(3), inst_path)
    assert main(["solve", str(inst_path), "-a", "greedy", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["skipped"] == [{"id": 4, "reason": "degradation 0.9 outside [0.3, 0.8]"}]
    assert 4 not in data["tour"]
    rc, stdout, _ = _run(["verify", str(inst_path), str(out)], capsys)
    assert rc == 0 and "skipped    area 4" in stdout


def test_infeasible_instance_writes_an_infeasible_solution(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    inst_path, out = tmp_path / "h.json", tmp_path / "s.json"
    write_instance(hand_instance(3, battery=10.0), inst_path)
    rc, stdout, _ = _run(["solve", str(inst_path), "-a", "greedy", "--out", str(out)], capsys)
    assert rc == 1 and "INFEASIBLE" in stdout
    data = json.loads(out.read_text())
    assert data["feasible"] is False and data["tour"] == [] and data["restored"] == 0
    rc, _, _ = _run(["verify", str(inst_path), str(out)], capsys)
    assert rc == 1


def _solution(tmp_path: Path) -> Path:
    out = tmp_path / "good.json"
    assert main(["solve", str(PAPER), "-a", "greedy", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(tour=d["tour"][:-1], sigma=d["sigma"][:-1]), "misses area id"),
        (lambda d: d["tour"].__setitem__(1, d["tour"][0]), "visited twice"),
        (lambda d: d["tour"].__setitem__(0, 99), "unknown area id 99"),
        (lambda d: d["sigma"].__setitem__(0, 0), r"outside \[1, 10\]"),
        (lambda d: d["sigma"].__setitem__(0, 11), r"outside \[1, 10\]"),
        (lambda d: d["sigma"].__setitem__(0, 1.5), "expected an integer"),
        (lambda d: d["sigma"].__setitem__(0, "2"), "expected an integer"),
        (lambda d: d.update(sigma=d["sigma"][:-1]), "sigma has 14 values"),
        (lambda d: d.update(instance="other"), "solution is for 'other'"),
        (lambda d: d.update(format="x"), "format"),
        (lambda d: d.pop("tour"), "tour: missing field"),
    ],
)
def test_verify_rejects_broken_solutions(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    edit,
    message: str,  # type: ignore[no-untyped-def]
) -> None:
    sol = _solution(tmp_path)
    capsys.readouterr()
    data = json.loads(sol.read_text())
    edit(data)
    sol.write_text(json.dumps(data))
    rc, _, err = _run(["verify", str(PAPER), str(sol)], capsys)
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("grassland: error: ")
    assert pytest.importorskip("re").search(message, err), err


@pytest.mark.parametrize(
    "args",
    [
        ["solve", "NOPE.json", "-a", "greedy", "--out", "OUT"],
        ["solve", str(PAPER), "-a", "no-such-algorithm", "--out", "OUT"],
        ["solve", str(PAPER), "-a", "greedy", "--out", "OUT", "--param", "x=1"],
        ["solve", str(PAPER), "-a", "greedy", "--out", "OUT", "--time-limit", "-1"],
        ["solve", str(PAPER), "-a", "greedy", "--out", "OUT", "--seed", "abc"],
        ["solve", str(PAPER), "-a", "greedy"],
        ["solve", str(PAPER), "-a", "greedy", "--out", "no/such/folder/OUT"],
        ["solve", str(PAPER), "-a", "greedy", "--out", "."],
        ["bogus"],
        ["generate", "--side", "500"],
        ["generate", "--side", "550", "--n", "3", "--seed", "1"],
    ],
)
def test_user_mistakes_exit_2_with_one_line_and_no_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], args
) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(args, capsys)
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("grassland: error: "), err
    assert list(tmp_path.iterdir()) == []


def test_malformed_instance_file_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(PAPER.read_text().replace('"capacity": 10', '"capacity": 0', 1))
    out = tmp_path / "s.json"
    rc, _, err = _run(["solve", str(bad), "-a", "greedy", "--out", str(out)], capsys)
    assert rc == 2 and "capacity: must be >= 1" in err and "(id 1)" in err
    assert not out.exists()


def test_generate_one_and_a_set(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, _, _ = _run(
        ["generate", "--side", "600", "--n", "4", "--seed", "9", "--out-dir", str(tmp_path)], capsys
    )
    assert rc == 0 and (tmp_path / "custom-s600-n4-i9.json").exists()
    rc, _, _ = _run(["generate", "--set", "paper", "--out-dir", str(tmp_path / "p")], capsys)
    assert rc == 0
    shipped = sorted(p.name for p in INSTANCES.glob("paper-*.json"))
    assert sorted(p.name for p in (tmp_path / "p").iterdir()) == shipped
    for name in shipped:
        assert (tmp_path / "p" / name).read_bytes() == (INSTANCES / name).read_bytes()


def test_console_script_has_no_traceback(tmp_path: Path) -> None:
    exe = Path(sys.executable).parent / "grassland"
    proc = subprocess.run(
        [str(exe), "verify", str(PAPER), str(tmp_path / "missing.json")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "no such file" in proc.stderr


def _commands() -> list[list[str]]:
    from grassland.app.cli import _parser

    parser = _parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = [[]]
    for name, child in sub.choices.items():
        out.append([name])
        for grand in child._actions:
            if isinstance(grand, argparse._SubParsersAction):
                out.extend([name, g] for g in grand.choices)
    return out


@pytest.mark.parametrize("command", _commands(), ids=lambda c: " ".join(c) or "grassland")
def test_every_help_page_renders(command: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    # argparse %-formats help strings: a bare "%" in one crashes only that command's --help
    try:
        rc = main([*command, "--help"])
    except SystemExit as stop:
        rc = stop.code
    assert rc == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: grassland")
    assert "options:" in out
