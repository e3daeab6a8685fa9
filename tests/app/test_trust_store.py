"""Trust boundaries of the run store, ``score``, ``.solu`` records, ``export`` and LaTeX.

A store is checked for its schema on open (a trigger, view, index or table of someone else's is
refused), every write checks the row count and says why SQLite refused it (disk full: one line);
``score`` refuses duplicate runs and references that contradict a plan; ``export`` writes every
column of every row as the store holds it; LaTeX tables escape every special character.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from pathlib import Path

import pytest

from grassland.app import solu
from grassland.app import store as store_mod
from grassland.app.cli import main
from grassland.app.records import RunRecord
from grassland.app.report.render import tex_escape
from grassland.app.store import Store, StoreWriteError, params_key, runs_sql
from grassland.core.errors import InputError
from grassland.core.instance import read_instance
from tests.conftest import ROOT

EXACT = ROOT / "results" / "exact"


def _rec(seed: int = 0, **kw) -> RunRecord:
    fields = {
        "instance": "i1", "algorithm": "greedy", "seed": seed, "params_key": params_key({}),
        "run": seed, "campaign_seed": 1, "params": {"time_limit": None}, "status": "ok",
        "restored": 12, "energy": 1.5e6, "feasible": True, "runtime_s": 0.1, "evaluations": 5,
        "tour": [3, 1, 2], "sigma": [4, 5, 3], "history": {"generations": [10, 12]},
        "stats": {"moves": 5}, "versions": {"numpy": "x"},
    }  # fmt: skip
    fields.update(kw)
    return RunRecord(**fields)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _store(tmp_path: Path, n: int = 60, name: str = "runs.sqlite", **kw) -> Path:
    path = tmp_path / name
    with Store(path) as store:
        for seed in range(n):
            store.add(_rec(seed, **kw))
    con = sqlite3.connect(path)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.close()
    return path


def _execute(path: Path, *statements: str) -> None:
    con = sqlite3.connect(path)
    for s in statements:
        con.execute(s)
    con.commit()
    con.close()


def _refused(path: Path, match: str) -> str:
    before = _digest(path)
    siblings = sorted(p.name for p in path.parent.iterdir())
    with pytest.raises(InputError, match=match) as info:
        Store(path)
    assert _digest(path) == before
    assert sorted(p.name for p in path.parent.iterdir()) == siblings
    message = str(info.value)
    assert "\n" not in message and "left as it is" in message
    return message


# --- 1. the store's schema, its row count, a full disk -----------------------------------------

TRIGGER = "CREATE TRIGGER t AFTER INSERT ON runs BEGIN DELETE FROM runs WHERE id<50; END;"


def test_a_trigger_is_refused_on_open_and_compare_exits_2(tmp_path, capsys):
    path = _store(tmp_path)
    _execute(path, TRIGGER)
    msg = _refused(path, "trigger 't' on runs that grassland does not create")
    assert "DELETE FROM runs" in msg
    before = _digest(path)
    code = main(["compare", "--set", "small", "--n", "5", "--runs", "1", "--algorithms",
                 "greedy", "--jobs", "1", "--no-progress", "--db", str(path),
                 "--out-dir", str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and _digest(path) == before
    assert err[-1].startswith("grassland: error: run store") and "trigger 't'" in err[-1]
    con = sqlite3.connect(path)
    assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 60  # all 60 kept
    con.close()


@pytest.mark.parametrize(("statement", "named"), [
    ("CREATE VIEW v AS SELECT * FROM runs", "view 'v'"),
    ("CREATE INDEX ix ON runs (restored)", "index 'ix' on runs"),
    ("CREATE TABLE notes (text TEXT)", "table 'notes'"),
    ("CREATE TRIGGER m BEFORE UPDATE ON meta BEGIN SELECT 1; END", "trigger 'm' on meta"),
])  # fmt: skip
def test_anything_else_in_sqlite_master_is_refused_by_name(tmp_path, statement, named):
    path = _store(tmp_path, n=3)
    _execute(path, statement)
    _refused(path, named)


def test_a_runs_table_declared_otherwise_is_refused(tmp_path):
    """Same columns, no UNIQUE key (duplicates would pass): the declaration is compared."""
    path = _store(tmp_path, n=3)
    sql = runs_sql().replace(",\n  UNIQUE (instance, algorithm, seed, params_key)", "")
    _execute(path, "ALTER TABLE runs RENAME TO old", sql, "INSERT INTO runs SELECT * FROM old",
             "DROP TABLE old")  # fmt: skip
    _refused(path, "runs table is not declared as grassland declares it")


def test_the_older_integer_evaluations_declaration_still_opens(tmp_path):
    path = _store(tmp_path, n=3, evaluations=None)  # (INTEGER affinity would store 5.0 as 5)
    _execute(path, "ALTER TABLE runs RENAME TO old", runs_sql("INTEGER"),
             "INSERT INTO runs SELECT * FROM old", "DROP TABLE old")  # fmt: skip
    with Store(path) as store:
        assert store.count() == 3
        assert store.add(_rec(3))


def test_a_trigger_added_while_open_loses_no_row(tmp_path):
    path = _store(tmp_path)
    store = Store(path)
    _execute(path, TRIGGER)  # behind the open store's back
    with pytest.raises(StoreWriteError, match="holds 12 rows after storing 1 run.s. on 60, "
                                              "expected 61") as info:  # fmt: skip
        store.add(_rec(100))
    assert "\n" not in str(info.value) and "rolled back" in str(info.value)
    assert store.count() == 60  # the trigger's deletions rolled back with the insert
    store.close()


def test_an_insert_silently_ignored_is_an_error(tmp_path):
    path = _store(tmp_path, n=3)
    store = Store(path)
    _execute(path, "CREATE TRIGGER g BEFORE INSERT ON runs BEGIN SELECT RAISE(IGNORE); END")
    with pytest.raises(StoreWriteError, match="was not stored and its key is not there"):
        store.add(_rec(7))
    assert not store.add(_rec(1))  # a key already stored is still just "already stored"
    store.close()


def test_delete_errors_checks_the_count_too(tmp_path):
    path = tmp_path / "runs.sqlite"
    with Store(path) as store:
        store.add(_rec(0, status="error", error="boom"))
        store.add(_rec(1))
        _execute(path, "CREATE TRIGGER d AFTER DELETE ON runs BEGIN DELETE FROM runs; END")
        with pytest.raises(StoreWriteError, match="after deleting 1 error row"):
            store.delete_errors()
        assert store.count() == 2


def test_disk_full_is_one_line_and_keeps_the_committed_runs(tmp_path):
    path = tmp_path / "runs.sqlite"
    store = Store(path)
    store._con.execute("PRAGMA max_page_count = 8")  # SQLITE_FULL without filling a disk
    stored = 0
    with pytest.raises(StoreWriteError) as info:
        for seed in range(1000):
            store.add(_rec(seed, error="x" * 400))
            stored += 1
    msg = str(info.value)
    assert msg.startswith(f"run store {path}: disk full (database or disk is full)")
    assert "no transaction is active" not in msg and "\n" not in msg
    assert 0 < stored < 1000 and store.count() == stored
    store.close()
    with Store(path) as again:  # checked on open: nothing half-written
        assert again.count() == stored


def test_disk_full_under_compare_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(store_mod, "CONNECT_HOOK",
                        lambda con: con.execute("PRAGMA max_page_count = 6"))  # fmt: skip
    db = tmp_path / "runs.sqlite"
    code = main(["compare", "--set", "small", "--n", "5", "--runs", "2", "--algorithms",
                 "greedy", "--jobs", "1", "--no-progress", "--db", str(db),
                 "--out-dir", str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err[-1].startswith(f"grassland: error: run store {db}: disk full (database or disk")
    assert not any("Traceback" in line or "internal error" in line for line in err)
    monkeypatch.setattr(store_mod, "CONNECT_HOOK", None)
    with Store(db) as store:
        assert 0 < store.count() < 60


# --- 2, 3. score: duplicate runs, references that a plan contradicts or no instance allows -----

N5 = [ROOT / "instances" / f"small-s600-n5-i{k}.json" for k in (1, 2)]


def _solutions(folder: Path, seeds=(0, 1), names=("small-s600-n5-i1",)) -> list[Path]:
    """Reference plans (feasible, optimal) as another program's solution files."""
    folder.mkdir(exist_ok=True)
    out = []
    for name in names:
        data = json.loads((EXACT / "solutions" / f"{name}.json").read_text())
        for seed in seeds:
            data.update(algorithm="mine", seed=seed)
            path = folder / f"{name}-{seed}.json"
            path.write_text(json.dumps(data))
            out.append(path)
    return out


@pytest.fixture
def no_figures(monkeypatch):
    """The figures are not what these tests are about (matplotlib takes seconds)."""
    from grassland.app import anytime_figures, figures

    monkeypatch.setattr(figures, "write_all", lambda *a, **k: [])
    monkeypatch.setattr(anytime_figures, "write_all", lambda *a, **k: [])


def _score(tmp_path: Path, *extra: str, instances=N5) -> int:
    return main(["score", "--instances", *map(str, instances), "--solutions",
                 str(tmp_path / "sols"), "--out-dir", str(tmp_path / "out"), *extra])  # fmt: skip


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert not any("Traceback" in line or "internal error" in line for line in err)
    assert err[-1].startswith("grassland: error: ")
    return err[-1]


def test_score_refuses_two_files_of_one_run_naming_both(tmp_path, capsys):
    first, _ = _solutions(tmp_path / "sols")
    twin = tmp_path / "sols" / "copy.json"
    twin.write_bytes(first.read_bytes())
    assert _score(tmp_path) == 2
    line = _one_error_line(capsys)
    assert str(first) in line and str(twin) in line and "seed 0" in line and "mine" in line
    assert not (tmp_path / "out" / "runs.sqlite").exists()


def test_score_gives_a_seedless_file_a_free_seed(tmp_path):
    _solutions(tmp_path / "sols", seeds=(0,))
    data = json.loads((tmp_path / "sols" / "small-s600-n5-i1-0.json").read_text())
    data.pop("seed")
    (tmp_path / "sols" / "a-first.json").write_text(json.dumps(data))  # sorted before seed 0
    from grassland.app import score

    rows = [score.score_file(p, {"small-s600-n5-i1": read_instance(N5[0])}, p.name)
            for p in sorted((tmp_path / "sols").glob("*.json"))]  # fmt: skip
    score._number_runs(rows, sorted((tmp_path / "sols").glob("*.json")))
    assert sorted(r["seed"] for r in rows) == [0, 1] and sorted(r["run"] for r in rows) == [0, 1]


@pytest.mark.parametrize(("record", "said"), [
    ("=opt= small-s600-n5-i1 10", "says a proven optimum of 10, but"),
    ("=best= small-s600-n5-i1 5\n=bestdual= small-s600-n5-i1 20", "proven upper bound of 20"),
    ("=inf= small-s600-n5-i1", "says that it is infeasible, but"),
])  # fmt: skip
def test_score_refuses_a_reference_that_a_feasible_plan_contradicts(tmp_path, capsys, record,
                                                                    said):  # fmt: skip
    (first, _) = _solutions(tmp_path / "sols")
    (tmp_path / "ex").mkdir()
    (tmp_path / "ex" / "mine.solu").write_text(record + "\n")
    assert _score(tmp_path, "--exact-dir", str(tmp_path / "ex")) == 2
    line = _one_error_line(capsys)
    assert said in line and str(tmp_path / "ex" / "mine.solu") in line
    assert str(first) in line and "restoring 42" in line  # its optimum, re-scored
    assert not (tmp_path / "out" / "runs.sqlite").exists()


def test_a_better_plan_than_a_best_known_value_is_no_contradiction(tmp_path, no_figures):
    _solutions(tmp_path / "sols", seeds=(0,))
    (tmp_path / "ex").mkdir()
    (tmp_path / "ex" / "mine.solu").write_text("=best= small-s600-n5-i1 40\n")
    assert _score(tmp_path, "--exact-dir", str(tmp_path / "ex"), instances=N5[:1]) == 0


@pytest.mark.parametrize("record", ["=opt= small-s600-n5-i1 1000",
                                    "=best= small-s600-n5-i1 50\n=bestdual= small-s600-n5-i1 76"])
def test_score_refuses_a_reference_above_the_sum_of_capacities(tmp_path, capsys, record):
    _solutions(tmp_path / "sols")
    (tmp_path / "ex").mkdir()
    (tmp_path / "ex" / "mine.solu").write_text(record + "\n")
    assert _score(tmp_path, "--exact-dir", str(tmp_path / "ex")) == 2
    line = _one_error_line(capsys)
    assert "outside [0, 75]" in line and "small-s600-n5-i1" in line  # 5 areas of capacity 15


def test_solu_values_are_checked_against_a_known_instance(tmp_path):
    inst = read_instance(N5[0])
    assert solu.capacity_sum(inst) == 75
    (tmp_path / "a.solu").write_text("=opt= small-s600-n5-i1 76\n=opt= other 500\n")
    assert solu.read_solu_dir(tmp_path)["other"].value == 500  # no instance known: parsed
    with pytest.raises(InputError, match=r"a.solu: =opt= small-s600-n5-i1 76: outside \[0, 75\]"):
        solu.read_solu_dir(tmp_path, {inst.name: inst})
    with pytest.raises(InputError, match="outside"):
        solu.references_from_solu(tmp_path, [inst.name], {inst.name: inst})
    ok = solu.parse_solu("=opt= x 0\n=best= y 75\n=bestdual= y 75.5\n")
    assert ok["x"].value == 0 and ok["y"].bound == 75.5
    for bad in ("=opt= x -1", "=best= x -3", "=bestdual= x -0.5", "=opt= x 1.5"):
        with pytest.raises(InputError, match="at least 0|an integer"):
            solu.parse_solu(bad)


def test_score_counts_the_instances_it_scored(tmp_path, no_figures):
    _solutions(tmp_path / "sols", seeds=(0, 1, 2))
    given = sorted((ROOT / "instances").glob("small-s600-n5-*.json"))
    assert len(given) == 5 and _score(tmp_path, instances=given) == 0
    readme = (tmp_path / "out" / "README.md").read_text()
    assert "3 solution file(s) on 1 instance(s)" in readme
    assert "1 of the instances have a proven optimum" in readme
    gaps = (tmp_path / "out" / "tables" / "gaps.csv").read_text()
    assert "small-s600-n5-i2" not in gaps and "small-s600-n5-i1" in gaps


# --- 4. export: the store's values, column by column -------------------------------------------


def _mixed_store(tmp_path: Path) -> tuple[Path, list[RunRecord]]:
    """Ok runs and a failed one: pandas turns the integer columns of such a frame into floats
    and the missing error texts into NaN."""
    hist = {"evaluations": [[1, 30], [40, 41], [90, 42]], "seconds": [0.0, 0.5, 1.25],
            "generations": [30, 41, 42]}  # fmt: skip
    recs = [
        _rec(0, instance="small-s600-n5-i1", algorithm="chapbilm", restored=42, energy=1.25e7,
             evaluations=1234.0, tour=[1, 2, 3, 4, 5], sigma=[15, 1, 10, 15, 1], history=hist,
             host="h1", finished_at="2026-01-01T00:00:00Z"),
        _rec(1, instance="small-s600-n5-i1", algorithm="chapbilm", status="error",
             restored=None, feasible=None, energy=None, runtime_s=None, evaluations=None,
             tour=None, sigma=None, history=None, stats=None, campaign_seed=None,
             error="Traceback (most recent call last):\n  boom\nValueError: x"),
        _rec(2, instance="small-s600-n5-i1", algorithm="chapbilm", restored=41, feasible=True,
             energy=0.1 + 0.2, evaluations=87.5, runtime_s=2.5, tour=[5, 4, 3, 2, 1],
             sigma=[1, 15, 10, 1, 14], history={"evaluations": [[1, 20], [60, 41]]}),
        _rec(3, instance="small-s600-n5-i1", algorithm="greedy", restored=0, feasible=False,
             evaluations=None, history=None, params=None),
    ]  # fmt: skip
    path = tmp_path / "runs.sqlite"
    with Store(path) as store:
        for r in recs:
            store.add(r)
    return path, recs


def _expected(r: RunRecord) -> dict[str, str]:
    def num(v):
        return "" if v is None else repr(v) if isinstance(v, float) else str(v)

    return {
        "instance": r.instance, "algorithm": r.algorithm, "seed": str(r.seed),
        "params_key": r.params_key, "run": num(r.run), "campaign_seed": num(r.campaign_seed),
        "params": "" if r.params is None else json.dumps(r.params, sort_keys=True),
        "status": r.status, "restored": num(r.restored),
        "feasible": "" if r.feasible is None else "true" if r.feasible else "false",
        "energy": num(r.energy), "runtime_s": num(r.runtime_s),
        "evaluations": num(r.evaluations),
        "tour": " ".join(map(str, r.tour or [])), "sigma": " ".join(map(str, r.sigma or [])),
        "error": (r.error or "").splitlines()[0] if r.error else "",
        "host": r.host or "", "finished_at": r.finished_at or "",
    }  # fmt: skip


def test_export_writes_every_column_of_every_row_as_stored(tmp_path):
    import csv

    from grassland.app import export

    path, recs = _mixed_store(tmp_path)
    export.export(path, tmp_path / "out")
    with (tmp_path / "out" / "runs.csv").open(newline="") as fh:
        got = list(csv.DictReader(fh))
    assert len(got) == len(recs)
    for row, rec in zip(got, recs, strict=True):
        assert row == _expected(rec)
    assert got[0]["restored"] == "42" and got[0]["evaluations"] == "1234.0"
    assert got[0]["error"] == "" and got[1]["error"] == "Traceback (most recent call last):"
    assert got[2]["energy"] == repr(0.1 + 0.2)
    with Store(path) as store:  # the frame path (pandas in between) gives the same rows
        assert export.run_rows(store.frame()) == export.run_rows(store.records())
        assert export.history_rows(store.frame()) == export.history_rows(store.records())


def test_export_ioh_evals_are_the_evaluations_used(tmp_path):
    from grassland.app import export

    path, _ = _mixed_store(tmp_path)
    export.export(path, tmp_path / "out")
    meta = json.loads((tmp_path / "out" / "ioh" / "chapbilm" /
                       "IOHprofiler_f600_grassland_s600.json").read_text())  # fmt: skip
    runs = meta["scenarios"][0]["runs"]
    assert [r["evals"] for r in runs] == [1234, 88]  # used (87.5 rounded up), not 90 / 60
    assert [r["best"]["evals"] for r in runs] == [90, 60]  # when the final value was reached
    assert [r["best"]["y"] for r in runs] == [42, 41]


def test_export_to_a_folder_that_cannot_be_written_is_one_line(tmp_path, capsys, monkeypatch):
    import errno

    path, _ = _mixed_store(tmp_path)

    def refuse(self, *a, **k):
        raise OSError(errno.EROFS, "Read-only file system", str(self))

    monkeypatch.setattr(Path, "mkdir", refuse)
    assert main(["export", "--db", str(path), "--out", str(tmp_path / "ro")]) == 2
    line = _one_error_line(capsys)
    assert line == (f"grassland: error: --out: cannot write {tmp_path / 'ro'} "
                    "(Read-only file system)")  # fmt: skip


# --- 5. LaTeX: every special character of a name escaped, in every table -----------------------

WEIRD = ["$x$", "\\end{table}", "a_b", "50%", "#1 & 2", "~^{}", "back\\slash"]
#: The commands the renderer writes itself (structure, bold, the escapes of special characters).
_COMMANDS = {"begin", "end", "centering", "caption", "label", "resizebox", "textwidth", "toprule",
             "midrule", "bottomrule", "cmidrule", "multicolumn", "textbf", "par", "smallskip",
             "footnotesize", "textbackslash", "textasciitilde", "textasciicircum", "textless",
             "textgreater", "textbar", "rightarrow", "leq", "texttt"}  # fmt: skip


def _check_escaped(tex: str, ncols: int) -> None:
    """Compile-free: every backslash starts a command of the renderer or escapes a special
    character, ``$`` only around the renderer's own math, ``# % _ ~ ^`` never bare, braces
    balanced, one environment, and every row has its number of cells."""
    body = "\n".join(line for line in tex.splitlines() if not line.startswith("\\label{"))
    body = body.replace("\\resizebox{\\textwidth}{!}{%\n", "\\resizebox{\\textwidth}{!}{\n")
    k = 0
    depth = 0
    while k < len(body):
        ch = body[k]
        if ch == "\\":
            nxt = body[k + 1] if k + 1 < len(body) else ""
            if nxt.isalpha():
                j = k + 1
                while j < len(body) and body[j].isalpha():
                    j += 1
                assert body[k + 1 : j] in _COMMANDS, body[k : j + 20]
                k = j
                continue
            assert nxt in "&%_#${}\\", body[k : k + 20]
            k += 2
            continue
        assert ch not in "#%_~^", body[max(0, k - 20) : k + 20]
        if ch == "$":
            assert body[k : k + 13] == "$\\rightarrow$" or body[k : k + 6] == "$\\leq$", body[k:]
            k += 13 if body[k + 1 : k + 3] == "\\r" else 6
            continue
        depth += {"{": 1, "}": -1}.get(ch, 0)
        assert depth >= 0, body[max(0, k - 40) : k + 1]
        k += 1
    assert depth == 0
    assert tex.count("\\begin{") == tex.count("\\end{") == 2  # the table and its tabular
    rows = tex.split("\\midrule\n", 1)[1].split("\\bottomrule", 1)[0].splitlines()
    for row in rows:
        assert row.replace("\\&", "").count("&") == ncols - 1, row


def test_tex_escape_escapes_every_special_character():
    from grassland.app.report.render import tex_escape

    assert tex_escape("$x$") == "\\$x\\$"
    assert tex_escape("\\end{table}") == "\\textbackslash{}end\\{table\\}"
    assert tex_escape("a_b 50% #1 & 2") == "a\\_b 50\\% \\#1 \\& 2"
    assert tex_escape("~^") == "\\textasciitilde{}\\textasciicircum{}"
    assert tex_escape("OR-Tools-PBILM → 0–1 ≤") == "OR-Tools-PBILM $\\rightarrow$ 0--1 $\\leq$"


def test_every_latex_table_escapes_algorithm_and_instance_names(tmp_path):
    from grassland.app import report
    from grassland.app.report.render import to_latex
    from grassland.app.report.tables import build_tables

    insts, recs = [], []
    for k in (1, 2):
        inst = read_instance(ROOT / "instances" / f"small-s600-n5-i{k}.json")
        inst = inst.replace(name=f"odd_name_{k}-s600-n5-i{k}")
        insts.append(inst)
        plan = json.loads((EXACT / "solutions" / f"small-s600-n5-i{k}.json").read_text())
        for a, alg in enumerate(WEIRD):
            for seed in (0, 1):
                restored = max(1, int(plan["restored"]) - a - seed)
                recs.append(_rec(seed, instance=inst.name, algorithm=alg, restored=restored,
                                 tour=plan["tour"], sigma=plan["sigma"], evaluations=100.0,
                                 history={"evaluations": [[1, 1], [50, restored]],
                                          "seconds": [0.0, 0.1],
                                          "generations": [1, restored]}))  # fmt: skip
    with Store(tmp_path / "runs.sqlite") as store:
        for r in recs:
            store.add(r)
        frame = store.frame()
    c = report.load_campaign(frame, insts, EXACT, name="odd & 100% $name$", algorithms=WEIRD)
    tables = build_tables(c)
    seen = set()
    for t in tables:
        tex = to_latex(t)
        ncols = t.frame.index.nlevels + len(t.frame.columns)
        _check_escaped(tex, ncols)
        for raw in WEIRD:  # (the renderer's own \end{table} closes a table, once)
            assert tex.count(raw) <= (raw == "\\end{table}"), (t.name, raw)
        seen |= {w for w in WEIRD if tex_escape(w) in tex}
    assert seen == set(WEIRD)  # every name was printed somewhere, escaped
    assert len(tables) >= 5


def test_references_reports_a_record_above_the_sum_of_capacities(tmp_path):
    import shutil

    name = "small-s600-n5-i1"
    (tmp_path / "instances").mkdir()
    shutil.copy(ROOT / "instances" / f"{name}.json", tmp_path / "instances")
    (tmp_path / "exact" / "solutions").mkdir(parents=True)
    shutil.copy(EXACT / "solutions" / f"{name}.json", tmp_path / "exact" / "solutions")
    (tmp_path / "exact" / "x.solu").write_text(f"=best= {name} 42\n=bestdual= {name} 80\n")
    problems = solu.check_references(tmp_path / "exact", tmp_path / "instances")
    assert len(problems) == 1 and "=bestdual= small-s600-n5-i1 80: outside [0, 75]" in problems[0]
    (tmp_path / "exact" / "x.solu").write_text(f"=opt= {name} 42\n")
    assert solu.check_references(tmp_path / "exact", tmp_path / "instances") == []


def test_a_shipped_reference_of_another_instance_of_the_same_name_is_no_refusal(
    tmp_path, capsys, no_figures
):
    """A user's own instance named like a shipped one (capacities 1: at most 5 restored) is
    not refused for the shipped =opt= 42: that reference is dropped as not proved on it."""
    name = "small-s600-n5-i1"
    data = json.loads((ROOT / "instances" / f"{name}.json").read_text())
    for area in data["areas"]:
        area["capacity"] = 1
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / f"{name}.json").write_text(json.dumps(data))
    plan = json.loads((EXACT / "solutions" / f"{name}.json").read_text())
    (tmp_path / "sols").mkdir()
    (tmp_path / "sols" / "a.json").write_text(json.dumps({
        "format": "grassland-solution/1", "instance": name, "algorithm": "mine", "seed": 0,
        "tour": plan["tour"], "sigma": [1] * len(plan["tour"])}))  # fmt: skip
    assert _score(tmp_path, instances=[tmp_path / "mine" / f"{name}.json"]) == 0
    assert "does not fit this instance" in capsys.readouterr().err
