"""The paper's own reported numbers, typed in from its LaTeX source (section 5.2).

These are the PAPER'S numbers, on the paper's instances (one per scenario, N = 15, 30 runs),
which are not published: ours come from different instances drawn by our generator
(docs/model.md), so only the ranges can agree. Every table that shows them labels them as the
paper's.

Sources: Table "Solution-results" (solution results of cooperative and noncooperative
algorithms), Table "Local-Search-Solution-results" (with and without MRELS), Table
"Performance-Improvement-Ratio" (percentage improvement of CHAPBILM) and Table
"Optimal-Shortest-Path" (area ids in visiting order, base 0 at both ends).
"""

from __future__ import annotations

SIDES = (500, 600, 700, 800, 900, 1000)
#: The paper's exception for CHAILS (section 5.2: "except for the 500 x 500 and 900 x 900"):
#: the scenarios left out of the joint CHAPBILM-CHAILS test and claim.
CHAILS_EXCEPT = (500, 900)
#: Number of areas of the paper's instances.
PAPER_N = 15

# (best, average (rounded by the paper), SD) per scenario side
_Row = dict[int, tuple[float, float, float]]

#: Table "Solution-results", then the PBIL-only rows that Table "Local-Search-Solution-results"
#: adds: best, average (as rounded by the paper) and SD per scenario side, as typed in.
_RESULTS_TABLE = """
side           500           600           700           800           900           1000
chapbilm       37 35 1.00    41 40 0.54    52 49 1.36    54 52 1.04    58 56 1.24    79 77 1.13
chails         37 35 0.88    36 36 0.50    49 47 1.11    50 46 2.40    59 56 1.40    75 72 1.44
ha-pbilm       35 30 2.83    37 32 2.92    47 37 5.32    49 40 5.77    57 43 7.02    74 57 10.94
ha-ils         36 32 2.18    35 30 3.42    49 38 5.94    46 37 5.67    56 42 8.04    70 57 6.81
ortools-pbilm  33 31 1.09    33 30 1.56    38 35 2.09    49 43 4.39    46 41 3.14    73 64 6.90
ortools-ils    33 33 0.00    29 29 0.00    36 36 0.00    35 35 0.00    42 42 0.00    65 65 0.00
# the local-search table's rows that the solution table does not already hold
chapbil        35 30 2.48    38 32 2.52    47 38 4.62    49 43 3.12    53 45 3.57    75 54 9.54
ha-pbil        33 28 2.00    36 29 3.21    42 32 4.13    48 36 5.87    52 36 6.18    76 41 11.30
ortools-pbil   31 29 0.60    33 29 1.80    36 33 1.98    47 40 5.62    45 39 3.99    69 57 10.25
"""


def _parse_results(text: str) -> dict[str, _Row]:
    """:data:`RESULTS` from :data:`_RESULTS_TABLE` (integers stay integers, as in the paper)."""
    lines = [line for line in text.strip().splitlines() if not line.startswith("#")]
    sides = [int(x) for x in lines[0].split()[1:]]
    assert tuple(sides) == SIDES
    out: dict[str, _Row] = {}
    for line in lines[1:]:
        name, *cells = line.split()
        values: list[float] = [float(c) if "." in c else int(c) for c in cells]
        row: _Row = {}
        for i, side in enumerate(sides):
            best, avg, sd = values[3 * i : 3 * i + 3]
            row[side] = (best, avg, sd)
        out[name] = row
    return out


#: Every (best, avg, SD) the paper reports, by algorithm.
RESULTS: dict[str, _Row] = _parse_results(_RESULTS_TABLE)

#: Percentage improvement of CHAPBILM's average over each algorithm's average (the paper computed
#: it from unrounded averages).
IMPROVEMENT: dict[str, dict[int, float]] = {
    "chapbil": {500: 17.57, 600: 25.04, 700: 29.17, 800: 20.31, 900: 24.48, 1000: 43.15},
    "chails": {500: 0.57, 600: 12.74, 700: 2.38, 800: 13.38, 900: 0.54, 1000: 6.45},
    "ha-pbilm": {500: 17.02, 600: 25.98, 700: 30.21, 800: 29.68, 900: 30.68, 1000: 35.98},
    "ha-pbil": {500: 25.83, 600: 38.13, 700: 50.71, 800: 46.62, 900: 56.10, 1000: 89.10},
    "ha-ils": {500: 8.48, 600: 32.34, 700: 28.49, 800: 41.08, 900: 32.63, 1000: 34.25},
    "ortools-pbilm": {500: 14.72, 600: 31.78, 700: 40.38, 800: 21.54, 900: 35.33, 1000: 20.48},
    "ortools-pbil": {500: 20.10, 600: 36.53, 700: 46.48, 800: 31.64, 900: 43.04, 1000: 35.67},
    "ortools-ils": {500: 6.27, 600: 38.28, 700: 34.81, 800: 49.43, 900: 33.17, 1000: 18.20},
}

#: Table "Optimal-Shortest-Path" as typed in: per scenario side the shortest path | the optimal
#: one (area ids in visiting order, without the base).
_PATHS_TABLE = """
500   14 3 2 10 13 8 7 15 5 9 4 12 1 11 6  |  6 11 1 12 4 2 3 14 10 15 13 7 5 9 8
600   3 13 5 11 12 8 2 15 6 9 7 4 14 1 10  |  10 1 4 14 7 12 6 13 3 11 5 15 2 8 9
700   12 2 7 9 8 4 15 6 14 13 3 11 1 5 10  |  5 10 11 3 15 13 14 4 1 8 7 6 12 2 9
800   4 7 11 10 1 15 12 8 2 6 14 3 9 13 5  |  5 13 7 4 8 6 11 14 10 3 2 12 1 15 9
900   8 13 5 12 2 11 6 15 14 7 1 9 3 4 10  |  4 10 1 7 3 8 13 15 6 12 2 11 5 14 9
1000  12 11 8 7 10 5 1 3 15 6 14 2 9 13 4  |  4 12 11 10 8 1 15 3 13 5 7 2 6 14 9
"""


def _parse_paths(text: str) -> dict[int, tuple[tuple[int, ...], tuple[int, ...]]]:
    """:data:`PATHS` from :data:`_PATHS_TABLE`."""
    out: dict[int, tuple[tuple[int, ...], tuple[int, ...]]] = {}
    for line in text.strip().splitlines():
        side, shortest, optimal = line[:6], *line[6:].split("|")
        out[int(side)] = (tuple(map(int, shortest.split())), tuple(map(int, optimal.split())))
    return out


#: (shortest path, optimal path) per scenario, area ids without the base.
PATHS: dict[int, tuple[tuple[int, ...], tuple[int, ...]]] = _parse_paths(_PATHS_TABLE)
