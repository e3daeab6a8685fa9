"""Tour move operators of HA (paper, section 4.3, Fig. 4) and the neighbourhood sampler.

Each operator is a pure function of ``(tour, indices)`` that returns a new tour; the random choice
of the indices is a separate function (:func:`draw_move`). Positions are 0-based positions in the
tour (the base is implied at both ends and never moves).

- ``two_opt(tour, i, j)``: reverse the segment ``tour[i..j]`` (any length >= 2);
- ``or_opt(tour, i, length, j)``: move the block ``tour[i : i + length]`` (1 or 2 areas) so that
  it starts at position ``j`` of the result;
- ``swap(tour, i, len_a, j, len_b)``: exchange the non-overlapping blocks ``tour[i : i + len_a]``
  and ``tour[j : j + len_b]`` (1 or 2 areas each, ``i + len_a <= j``);
- ``inversion(tour, i, length)``: reverse a short block ``tour[i : i + length]`` (2 or 3 areas).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

KINDS = ("two_opt", "or_opt", "swap", "inversion")


class Move(NamedTuple):
    """A move and its indices, as drawn by :func:`draw_move` (unused fields are 0)."""

    kind: str
    i: int
    a: int = 0
    j: int = 0
    b: int = 0


def two_opt(tour: np.ndarray, i: int, j: int) -> np.ndarray:
    """Reverse ``tour[i..j]`` (inclusive), ``0 <= i < j < n``."""
    n = len(tour)
    if not 0 <= i < j < n:
        raise ValueError(f"two_opt needs 0 <= i < j < {n}, got i={i}, j={j}")
    out = np.array(tour, dtype=np.int64)
    out[i : j + 1] = out[i : j + 1][::-1]
    return out


def or_opt(tour: np.ndarray, i: int, length: int, j: int) -> np.ndarray:
    """Move the block ``tour[i : i + length]`` so that it starts at position ``j`` of the result."""
    n = len(tour)
    if not (1 <= length <= n and 0 <= i <= n - length and 0 <= j <= n - length and i != j):
        raise ValueError(f"or_opt: bad indices i={i}, length={length}, j={j} for n={n}")
    t = np.asarray(tour, dtype=np.int64)
    block = t[i : i + length]
    rest = np.concatenate((t[:i], t[i + length :]))
    return np.concatenate((rest[:j], block, rest[j:]))


def swap(tour: np.ndarray, i: int, len_a: int, j: int, len_b: int) -> np.ndarray:
    """Exchange blocks ``tour[i : i + len_a]`` and ``tour[j : j + len_b]`` (``i + len_a <= j``)."""
    n = len(tour)
    if not (len_a >= 1 and len_b >= 1 and 0 <= i and i + len_a <= j and j + len_b <= n):
        raise ValueError(f"swap: bad blocks i={i}, len_a={len_a}, j={j}, len_b={len_b} for n={n}")
    t = np.asarray(tour, dtype=np.int64)
    return np.concatenate(
        (t[:i], t[j : j + len_b], t[i + len_a : j], t[i : i + len_a], t[j + len_b :])
    )


def inversion(tour: np.ndarray, i: int, length: int) -> np.ndarray:
    """Reverse the short block ``tour[i : i + length]``."""
    n = len(tour)
    if not (2 <= length and 0 <= i and i + length <= n):
        raise ValueError(f"inversion: bad block i={i}, length={length} for n={n}")
    out = np.array(tour, dtype=np.int64)
    out[i : i + length] = out[i : i + length][::-1]
    return out


def apply_move(tour: np.ndarray, move: Move) -> np.ndarray:
    """The tour after ``move``."""
    if move.kind == "two_opt":
        return two_opt(tour, move.i, move.j)
    if move.kind == "or_opt":
        return or_opt(tour, move.i, move.a, move.j)
    if move.kind == "swap":
        return swap(tour, move.i, move.a, move.j, move.b)
    if move.kind == "inversion":
        return inversion(tour, move.i, move.a)
    raise ValueError(f"unknown move kind {move.kind!r}")


def draw_move(rng: np.random.Generator, n: int) -> Move:
    """One random move for a tour of ``n >= 2`` areas: kind uniform, then its indices.

    Every move drawn changes the tour (no identity moves).
    """
    if n < 2:
        raise ValueError("a tour of fewer than 2 areas has no moves")
    kind = KINDS[int(rng.integers(len(KINDS)))]
    if kind == "two_opt":
        i, j = sorted(int(x) for x in rng.choice(n, size=2, replace=False))
        return Move("two_opt", i, j=j)
    if kind == "or_opt":
        length = int(rng.integers(1, min(2, n - 1) + 1))
        i = int(rng.integers(0, n - length + 1))
        j = int(rng.integers(0, n - length))  # any start but i
        j += int(j >= i)
        return Move("or_opt", i, a=length, j=j)
    if kind == "swap":
        len_a = int(rng.integers(1, 3)) if n >= 3 else 1
        len_b = int(rng.integers(1, 3)) if n >= len_a + 2 else 1
        i = int(rng.integers(0, n - len_a - len_b + 1))
        j = int(rng.integers(i + len_a, n - len_b + 1))
        return Move("swap", i, a=len_a, j=j, b=len_b)
    length = int(rng.integers(2, min(3, n) + 1))
    i = int(rng.integers(0, n - length + 1))
    return Move("inversion", i, a=length)


def sample_neighbourhood(tour: np.ndarray, size: int, rng: np.random.Generator) -> np.ndarray:
    """``size`` neighbours of ``tour`` (paper: 36), each one random move away; shape (size, n).

    A tour of one area has no neighbours: the result then repeats the tour.
    """
    tour = np.asarray(tour, dtype=np.int64)
    n = tour.size
    if n < 2:
        return np.repeat(tour[None, :], size, axis=0)
    return np.stack([apply_move(tour, draw_move(rng, n)) for _ in range(size)])
