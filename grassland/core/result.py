"""What every algorithm returns: the best plan, its history and statistics."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: What an exact solver can say about an instance. ``optimal`` and ``infeasible`` are proofs;
#: ``feasible`` (a plan, the pass budget spent), ``time_limit`` and ``memory_limit`` stop with both
#: bounds where they have them; ``unknown`` (nothing found, nothing proven) and ``error`` (the
#: solver failed) come with no plan.
EXACT_STATUSES = (
    "optimal", "feasible", "infeasible", "time_limit", "memory_limit", "unknown", "error",
)  # fmt: skip


@dataclass(frozen=True, slots=True)
class ExactStats:
    """What an exact solver proved about an instance (the solution file's ``status``,
    ``upper_bound``, ``lower_bound`` and ``gap``).

    ``lower_bound`` is the restored total of the best truly feasible plan (``None`` without a
    plan); ``upper_bound`` is proven (``None`` when nothing was proven). ``gap`` is a fraction,
    ``(upper_bound - lower_bound) / upper_bound``; percent is for tables only.
    """

    status: str
    upper_bound: int | None = None
    lower_bound: int | None = None
    method: str = ""

    def __post_init__(self) -> None:
        if self.status not in EXACT_STATUSES:
            raise ValueError(f"exact status {self.status!r} is not one of {EXACT_STATUSES}")
        lo, up = self.lower_bound, self.upper_bound
        if self.status == "optimal" and (lo is None or up != lo):
            raise ValueError(f"'optimal' needs a plan meeting the bound, got [{lo}, {up}]")
        if self.status == "infeasible" and lo is not None:
            raise ValueError("'infeasible' with a feasible plan")
        if lo is not None and up is not None and lo > up:
            raise ValueError(f"lower bound {lo} above the upper bound {up}")

    @property
    def gap(self) -> float | None:
        """``(U - L) / U`` as a fraction; 0 when proven; ``None`` without both bounds."""
        lo, up = self.lower_bound, self.upper_bound
        if lo is None or up is None:
            return None
        return 0.0 if up <= 0 else (up - lo) / up

    def to_dict(self) -> dict[str, Any]:
        """The keys a solution file carries (docs/formats.md)."""
        return {
            "status": self.status,
            "upper_bound": self.upper_bound,
            "lower_bound": self.lower_bound,
            "gap": self.gap,
        }


class _TimedPoints(list):  # type: ignore[type-arg]
    """The ``evaluations`` list of a :class:`History`: appending a point also records its time.

    The heuristics append ``(evaluations, best)`` pairs directly; this list stamps each with the
    seconds since the history's start, so every heuristic gets timed points without knowing it.
    A point is timed only while every earlier one is (a history built from untimed points stays
    untimed rather than mixing). Pickled and copied as a plain list; :class:`History` re-wires
    it after unpickling.
    """

    def _wire(self, seconds: list[float], started: float) -> None:
        self._seconds = seconds
        self._started = started

    def _stamp(self, k: int) -> None:
        """Time the ``k`` points just appended (the end of the list)."""
        secs = getattr(self, "_seconds", None)
        if secs is None or len(secs) != len(self) - k:
            return
        now = time.perf_counter() - self._started
        last = secs[-1] if secs else 0.0
        secs.extend([max(now, last)] * k)

    def append(self, point: Any) -> None:
        super().append(point)
        self._stamp(1)

    def extend(self, points: Any) -> None:
        before = len(self)
        super().extend(points)
        self._stamp(len(self) - before)

    def __iadd__(self, points: Any) -> _TimedPoints:  # type: ignore[override,misc]
        self.extend(points)
        return self

    def __reduce__(self) -> tuple[Any, ...]:
        return (list, (list(self),))


@dataclass
class History:
    """Convergence record: best restored total after each generation and at evaluation counts.

    ``evaluations`` holds ``(evaluations so far, best)`` pairs; ``seconds`` holds the wall-clock
    seconds since the run started at each of those points (aligned with ``evaluations``, so an
    anytime point is ``(evaluations, seconds, best)``). The run starts when the history is
    created, or at ``started`` (a :func:`time.perf_counter` value) when the caller gives it.
    Appending to ``evaluations`` directly times the point (as :meth:`record` does); seconds never
    decrease. A history built from given ``evaluations`` without ``seconds`` is untimed and stays
    so. Seconds are timings: they are left out of equality (two runs of one seed are equal) and
    of every byte-identical output.
    """

    generations: list[int] = field(default_factory=list)
    evaluations: list[tuple[int, int]] = field(default_factory=list)  # (evaluations so far, best)
    seconds: list[float] = field(default_factory=list, compare=False)  # aligned with evaluations
    started: float = field(default_factory=time.perf_counter, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._wire()

    def __setattr__(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)
        if name in ("evaluations", "seconds", "started") and "started" in self.__dict__:
            self._wire()

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._wire()

    def _wire(self) -> None:
        d = self.__dict__
        if "evaluations" not in d or "seconds" not in d:
            return
        if not isinstance(d["evaluations"], _TimedPoints):
            d["evaluations"] = _TimedPoints(d["evaluations"])
        d["evaluations"]._wire(d["seconds"], d["started"])

    def record(self, evaluations: int, best: int, seconds: float | None = None) -> None:
        """Append the point ``(evaluations, seconds, best)``; ``seconds`` defaults to the time
        since the start of the run. Raises ValueError when the history is untimed or when
        ``seconds`` is below the previous point's."""
        if len(self.seconds) != len(self.evaluations):
            raise ValueError("history: seconds are not aligned with evaluations")
        if seconds is None:
            self.evaluations.append((int(evaluations), int(best)))  # timed by the list
            return
        if self.seconds and float(seconds) < self.seconds[-1]:
            raise ValueError(f"history: seconds went back ({seconds} < {self.seconds[-1]})")
        list.append(self.evaluations, (int(evaluations), int(best)))
        self.seconds.append(float(seconds))

    @property
    def timed(self) -> bool:
        """True when every evaluation point has its time."""
        return bool(self.evaluations) and len(self.seconds) == len(self.evaluations)

    def points(self) -> list[tuple[int, float | None, int]]:
        """The anytime points ``(evaluations, seconds, best)``; seconds ``None`` when untimed."""
        n = len(self.evaluations)
        secs: list[float | None] = list(self.seconds) if self.timed else [None] * n
        return [(int(e), s, int(b)) for (e, b), s in zip(self.evaluations, secs, strict=True)]

    def to_dict(self) -> dict[str, Any]:
        """The stored form: ``generations``, ``evaluations`` (pairs) and, when timed,
        ``seconds`` (aligned with ``evaluations``)."""
        out: dict[str, Any] = {
            "generations": list(self.generations),
            "evaluations": [list(map(int, e)) for e in self.evaluations],
        }
        if self.timed:
            out["seconds"] = [round(float(s), 6) for s in self.seconds]
        return out


@dataclass
class Result:
    """Output of one algorithm run.

    ``tour`` holds area *indices* (``0 .. n-1``) and ``sigma`` is aligned with it; both are
    ``None`` when no feasible plan was found. The top layer re-scores the plan with the core
    evaluator before anything is reported. ``exact`` is what an exact solver proved (``None`` for
    a heuristic); ``stats`` carries the rest of the algorithm's own numbers (e.g.
    ``evaluations``; for exact solvers ``passes``, ``method`` and timings).
    """

    tour: np.ndarray | None
    sigma: np.ndarray | None
    runtime_s: float = 0.0
    history: History | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    exact: ExactStats | None = None
