"""What every algorithm returns: the best plan, its history and statistics."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

#: What an exact solver can say about an instance. ``optimal`` and ``infeasible`` are proofs;
#: ``feasible`` (a plan, the pass budget spent), ``time_limit`` and ``memory_limit`` stop with both
#: bounds where they have them; ``unknown`` (nothing found, nothing proven) and ``error`` (the
#: solver failed) come with no plan.
EXACT_STATUSES = (
    "optimal", "feasible", "infeasible", "time_limit", "memory_limit", "unknown", "error",
)  # fmt: skip


#: How a run ended (:attr:`Result.stop`, the solution file's ``stop``): ``done`` (the algorithm
#: returned by its own rule: its generations, its convergence, a proof), ``time_limit`` (stopped
#: by its time limit: by itself at its deadline or killed at the hard stop), ``memory_limit`` (the
#: run's memory limit stopped it, with the best plan it had published), ``budget`` (its evaluation
#: budget, ``max_evaluations``, was spent) and ``interrupted`` (cut short from outside: a signal).
STOPS = ("done", "time_limit", "memory_limit", "budget", "interrupted")


def check_stop(stop: str | None) -> str | None:
    """``stop`` if it is one of :data:`STOPS` (or ``None``: not a run, e.g. a reference re-read);
    ValueError otherwise."""
    if stop is not None and stop not in STOPS:
        raise ValueError(f"stop {stop!r} is not one of {STOPS}")
    return stop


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



    @classmethod
    def from_dict(cls, value: Any, source: str = "history:") -> History:
        """The inverse of :meth:`to_dict`: a stored history (``generations``, ``evaluations``
        pairs and, when timed, ``seconds``), or a plugin's list of ``[evaluations, seconds,
        best]`` points (or ``[evaluations, best]`` pairs). Given points keep their own times (or
        none): the history is built at once, never stamped here. Raises ValueError, its message
        starting with ``source``, for anything that is not such a history."""
        generations: list[int] = []
        if isinstance(value, Mapping):
            gens, points = value.get("generations", []), value.get("evaluations", [])
            secs = value.get("seconds")
            if not isinstance(gens, list) or not isinstance(points, list):
                raise ValueError(f"{source} a history whose generations/evaluations are not lists")
            generations = [_whole(g, f"{source} history.generations[{i}]")
                           for i, g in enumerate(gens)]  # fmt: skip
            if secs is not None:
                if not isinstance(secs, list) or len(secs) != len(points):
                    raise ValueError(f"{source} history.seconds not aligned with evaluations")
                points = [[p[0], s, p[1]] if isinstance(p, list | tuple) and len(p) == 2 else p
                          for p, s in zip(points, secs, strict=True)]  # fmt: skip
        elif isinstance(value, list):
            points = value
        else:
            raise ValueError(f"{source} a history that is neither a list nor an object")
        timed = [isinstance(p, list | tuple) and len(p) == 3 for p in points]
        pairs: list[tuple[int, int]] = []
        seconds: list[float] = []
        for i, p in enumerate(points):
            where = f"{source} history point {i}"
            if not isinstance(p, list | tuple) or len(p) not in (2, 3):
                raise ValueError(f"{where}: expected [evaluations, seconds, best], got {p!r}")
            pairs.append((_whole(p[0], where), _whole(p[-1], where)))
            if len(p) == 3 and all(timed):
                s = p[1]
                if (isinstance(s, bool) or not isinstance(s, int | float)
                        or not math.isfinite(s) or s < 0):  # fmt: skip
                    raise ValueError(f"{where}: seconds must be a number >= 0, got {s!r}")
                if seconds and s < seconds[-1]:
                    raise ValueError(f"{where}: seconds went back ({s!r} < {seconds[-1]!r})")
                seconds.append(float(s))
        return cls(generations=generations, evaluations=pairs, seconds=seconds)


def _whole(v: Any, where: str) -> int:
    """``v`` as an int if it is a whole number (not a bool); ValueError naming ``where`` else."""
    if (
        isinstance(v, bool)
        or not isinstance(v, int | float | np.integer | np.floating)
        or not math.isfinite(float(v))
        or float(v) != int(v)
    ):
        raise ValueError(f"{where}: expected an integer, got {v!r}")
    return int(v)


# --- the statistics of a run ------------------------------------------------------------------

#: A value of a statistic as it is stored (JSON): a scalar, or a list of scalars (a tuple here).
Scalar = str | int | float | bool | None
Detail = Scalar | tuple[Scalar, ...]


def _stored(value: Any) -> Any:
    """A JSON value as it is held in the statistics: lists become tuples (frozen)."""
    if isinstance(value, list | tuple):
        return tuple(_stored(v) for v in value)
    return value


def _json(value: Any) -> Any:
    """The JSON form of a held value: tuples become lists again."""
    if isinstance(value, tuple):
        return [_json(v) for v in value]
    return value


def _search(data: dict[str, Any]) -> SearchStats | None:
    """The :class:`SearchStats` of the keys of ``data`` it names (taken out of ``data``)."""
    given = {k: _stored(data.pop(k)) for k in sorted(_SEARCH) if k in data}
    return SearchStats(**given) if given else None


def _part_dict(part: Any) -> dict[str, Any]:
    """The fields of a statistics part that are set (``None`` is left out: not known)."""
    if part is None:
        return {}
    return {f.name: _json(getattr(part, f.name)) for f in fields(part)
            if f.name != "details" and getattr(part, f.name) is not None}  # fmt: skip


def _empty(part: Any) -> bool:
    return all(getattr(part, f.name) in (None, {}) for f in fields(part))


@dataclass(frozen=True, slots=True)
class SearchStats:
    """The numbers of the heuristics' and baselines' searches (``None``: not reported).

    Cooperative driver (``heuristics/cooperative.py``): ``generations_run`` and ``allocation``
    (the seeding method of fixed tours: ``pbil``, ``ils``, ``greedy``, ``dp`` ...);
    ``rescored_fallback`` is True when the kernels' plan failed the evaluator and the greedy
    allocation of its tour was used instead. coop-dp: ``rounds`` of the search,
    ``restarts_run``, ``polished`` (tours given the exact allocation), ``greedy_best`` (best
    greedy total seen, units) and ``search_out_of_memory``. Noncooperative baselines:
    ``tour_method`` (``ortools``, ``ha`` ...), ``tour_length`` (metres), ``tour_s`` (seconds of
    the tour search), ``tour_cached`` (an OR-Tools tour from the cache), ``ortools_stop`` and
    ``ortools_scaled_cost`` (OR-Tools' own stop and integer cost), ``direction`` (the tour
    direction kept), ``restored_solver_direction`` / ``restored_reverse_direction`` (units
    restored in each direction, ``None`` if infeasible), ``max_evaluations_ignored`` (one exact
    allocation: no budget to keep) and ``history_s`` (seconds spent replaying the history,
    left out of the runtime).
    """

    generations_run: int | None = None
    allocation: str | None = None
    rescored_fallback: bool | None = None
    rounds: int | None = None
    restarts_run: int | None = None
    polished: int | None = None
    greedy_best: int | None = None
    search_out_of_memory: bool | None = None
    tour_method: str | None = None
    tour_length: float | None = None
    tour_s: float | None = None
    tour_cached: bool | None = None
    ortools_stop: str | None = None
    ortools_scaled_cost: int | None = None
    direction: str | None = None
    restored_solver_direction: int | None = None
    restored_reverse_direction: int | None = None
    max_evaluations_ignored: bool | None = None
    history_s: float | None = None


@dataclass(frozen=True, slots=True)
class ExactRunStats:
    """The numbers of an exact run besides what it proved (:class:`ExactStats`).

    ``method`` (``milp``, ``labelling``, ``ngroute``), ``threads``; ``bound`` (the labelling's
    root bound by name); the warm start: ``incumbent_source`` (``coop-dp``, ``cheap``,
    ``nearest-neighbour``, ``none``), ``incumbent_restored`` (units), ``incumbent_rejected``
    (plans handed in that the evaluator refused), ``incumbent_s`` (seconds); the upper bound:
    ``upper_bound_source`` (``proof``, ``relaxation``, ``root``, ``search``, ``milp``,
    ``ngroute``), ``upper_bound_method`` (a stopped run's bound, in words),
    ``relaxation_bound`` (the every-tour relaxation's bound, units); the MILP's ``passes``,
    ``tangents`` (per arc), ``tangents_added``, ``milp_s`` (seconds) and ``milp_skipped`` (why the
    model was not solved). ``details`` holds the labelling's and ng-route's own numbers, many and
    still changing (``labels``, ``labels_kept``, ``rounds``, ``round_targets``, ``cpu_s``,
    ``peak_memory_mb``, ``ng_bound``, ``ng_s`` ...; docs/exact.md, docs/labelling.md).
    """

    method: str | None = None
    threads: int | None = None
    bound: str | None = None
    incumbent_source: str | None = None
    incumbent_restored: int | None = None
    incumbent_rejected: int | None = None
    incumbent_s: float | None = None
    upper_bound_source: str | None = None
    upper_bound_method: str | None = None
    relaxation_bound: int | None = None
    passes: int | None = None
    tangents: int | None = None
    tangents_added: int | None = None
    milp_s: float | None = None
    milp_skipped: str | None = None
    details: Mapping[str, Detail] = field(default_factory=dict)


_COMMON = ("evaluations", "evaluations_unknown", "stopped", "error")
_SEARCH = frozenset(f.name for f in fields(SearchStats))
_EXACT = frozenset(f.name for f in fields(ExactRunStats)) - {"details"}


@dataclass(frozen=True, slots=True, eq=False)
class Stats(Mapping[str, Any]):
    """What a run reports besides its plan, its proof (:class:`ExactStats`) and its stop.

    The common numbers: ``evaluations`` (plan evaluations in the budget unit of
    docs/heuristics.md, fractional for the seeding stage's partial ones), ``evaluations_unknown``
    (why they were not counted), ``stopped`` (why the run stopped early, in words) and ``error``
    (a solver's failure, in words). Then one typed part per solver family: ``search``
    (heuristics, baselines) or ``exact``; ``extra`` holds the keys an outside algorithm reports
    of its own (JSON scalars).

    The JSON form (:meth:`to_dict`, the solution file's keys; :meth:`from_dict` reads it back,
    ``from_dict(to_dict(x)) == x``) is flat, as the files have always been: a key belongs to the
    part that names it, the keys of an exact run that no field names go to ``exact.details``,
    the others to ``extra``. ``None`` is left out (not known). The statistics read as that
    mapping too (``stats["evaluations"]``), for code that reads the stored form.
    """

    evaluations: float | None = None
    evaluations_unknown: str | None = None
    stopped: str | None = None
    error: str | None = None
    search: SearchStats | None = None
    exact: ExactRunStats | None = None
    extra: Mapping[str, Detail] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.search is not None and _empty(self.search):
            object.__setattr__(self, "search", None)
        if self.exact is not None and _empty(self.exact):
            object.__setattr__(self, "exact", None)
        if self.exact is not None and (self.search is not None or self.extra):
            raise ValueError("statistics: an exact run's own numbers go to exact.details")
        named = set(_COMMON) | _EXACT
        details = {} if self.exact is None else self.exact.details
        for where, keys, typed in (("extra", self.extra, named | _SEARCH),
                                   ("exact.details", details, named)):  # fmt: skip
            clash = sorted(set(keys) & typed)
            if clash:
                raise ValueError(f"statistics: {where} repeats the typed key(s) {clash}")

    def to_dict(self) -> dict[str, Any]:
        """The flat JSON form (the solution file's keys; docs/formats.md)."""
        out = {k: _json(getattr(self, k)) for k in _COMMON if getattr(self, k) is not None}
        out.update(_part_dict(self.search))
        if self.exact is not None:
            out.update(_part_dict(self.exact))
            out.update({k: _json(v) for k, v in self.exact.details.items()})
        out.update({k: _json(v) for k, v in self.extra.items()})
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None) -> Stats:
        """The statistics of their flat JSON form (see the class docstring)."""
        if isinstance(data, Stats):
            return data
        rest = {str(k): v for k, v in (data or {}).items()}
        common = {k: _stored(rest.pop(k)) for k in _COMMON if k in rest}
        if _EXACT & rest.keys():  # an exact run: what no field names is its details
            typed = {k: _stored(rest.pop(k)) for k in sorted(_EXACT) if k in rest}
            details = {k: _stored(v) for k, v in rest.items()}
            return cls(**common, exact=ExactRunStats(**typed, details=details))
        search = _search(rest)
        return cls(**common, search=search, extra={k: _stored(v) for k, v in rest.items()})

    def replace(self, **changes: Any) -> Stats:
        """These statistics with some keys of the flat form changed (``None`` removes one)."""
        data = {**self.to_dict(), **changes}
        return Stats.from_dict({k: v for k, v in data.items() if v is not None})

    def __eq__(self, other: object) -> bool:
        """Equal to statistics, or a mapping, of the same JSON form."""
        if not isinstance(other, Mapping):
            return NotImplemented
        mine = self.to_dict()
        return mine == (other.to_dict() if isinstance(other, Stats) else dict(other))

    __hash__ = None  # type: ignore[assignment]

    # the stored form, read as a mapping
    def __getitem__(self, key: str) -> Any:
        return self.to_dict()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.to_dict())

    def __len__(self) -> int:
        return len(self.to_dict())


def as_stats(value: Stats | Mapping[str, Any] | None) -> Stats:
    """``value`` as :class:`Stats`: the typed record as it is, a mapping read by
    :meth:`Stats.from_dict` (the one place where a solver's plain dict becomes typed)."""
    return value if isinstance(value, Stats) else Stats.from_dict(value)


class Result:
    """Output of one algorithm run.

    ``tour`` holds area *indices* (``0 .. n-1``) and ``sigma`` is aligned with it; both are
    ``None`` when no feasible plan was found. The top layer re-scores the plan with the core
    evaluator before anything is reported. ``exact`` is what an exact solver proved (``None`` for
    a heuristic); ``stats`` the rest of the algorithm's own numbers (:class:`Stats`; a plain
    mapping given here or assigned later is read by :meth:`Stats.from_dict`); ``stop`` how the
    run ended (one of :data:`STOPS`; ``None`` until the registry or the guard sets it, and for a
    plan that is not a run, such as a reference read back).
    """

    __slots__ = ("tour", "sigma", "runtime_s", "history", "_stats", "exact", "_stop")

    def __init__(
        self,
        tour: np.ndarray | None,
        sigma: np.ndarray | None,
        runtime_s: float = 0.0,
        history: History | None = None,
        stats: Stats | Mapping[str, Any] | None = None,
        exact: ExactStats | None = None,
        stop: str | None = None,
    ) -> None:
        self.tour = tour
        self.sigma = sigma
        self.runtime_s = runtime_s
        self.history = history
        self.stats = stats
        self.exact = exact
        self.stop = stop

    @property
    def stats(self) -> Stats:
        return self._stats

    @stats.setter
    def stats(self, value: Stats | Mapping[str, Any] | None) -> None:
        self._stats = as_stats(value)

    @property
    def stop(self) -> str | None:
        return self._stop

    @stop.setter
    def stop(self, value: str | None) -> None:
        self._stop = check_stop(value)

    def __repr__(self) -> str:
        plan = "no plan" if self.tour is None else f"{len(self.tour)} areas"
        return (f"Result({plan}, runtime_s={self.runtime_s:.3f}, stop={self.stop!r}, "
                f"exact={self.exact!r}, stats={self.stats!r})")

    def __getstate__(self) -> dict[str, object]:
        return {k: getattr(self, k) for k in self.__slots__}

    def __setstate__(self, state: dict[str, object]) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)
