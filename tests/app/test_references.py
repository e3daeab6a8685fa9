"""The references module: typed records of reference CSVs and .solu lines, one home for both."""

from __future__ import annotations

from grassland.app import exact_set, references, solu, sources
from grassland.app.report import load
from tests.conftest import ROOT

EXACT = ROOT / "results" / "exact"


def test_a_reference_csv_reads_into_typed_records():
    refs = references.read_reference_file(EXACT / "n8.csv")
    assert refs and all(r.source == "n8.csv" for r in refs)
    first = refs[0]
    assert first.status == "optimal" and first.restored == first.upper_bound
    assert len(first.tour) == len(first.sigma) > 0
    frame = references.load_references(EXACT, [first.instance])
    assert frame.loc[first.instance, "restored"] == first.restored
    assert list(frame.loc[first.instance, "tour"]) == list(first.tour)


def test_solu_records_give_references_by_their_kind():
    recs = references.parse_solu("=opt= a 7\n=inf= b\n=best= c 5\n=bestdual= c 6.5\n=best= d 4\n"
                                 "=bestdual= e 9\n")  # fmt: skip
    got = {n: r.reference("x.solu") for n, r in recs.items()}
    assert (got["a"].status, got["a"].restored, got["a"].upper_bound) == ("optimal", 7, 7)
    assert (got["b"].status, got["b"].restored) == ("infeasible", 0)
    assert (got["c"].status, got["c"].restored, got["c"].upper_bound) == ("feasible", 5, 6.5)
    assert got["d"].status == "best known" and got["d"].upper_bound == 4
    assert got["e"] is None  # a bound alone names no plan's value
    assert got["a"].source == "x.solu"


def test_the_old_homes_still_name_the_same_functions():
    assert exact_set.read_references is references.read_references
    assert exact_set.solu_text is references.solu_text
    assert solu.parse_solu is references.parse_solu
    assert solu.write_references is references.write_references
    assert sources.find_references is references.find_references
    assert load.load_references is references.load_references
