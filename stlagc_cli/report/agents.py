"""The report's per-agent data as columns: one numpy array per quantity, one row per agent.

Two sources give the same :class:`AgentColumns`:

- :func:`from_lists` -- ``check.json`` that lists every agent (``agents``, ``funnels``,
  ``clusters``; up to ``CHECK_AGENTS_LISTED`` agents) and the agents ``verdict.json`` lists;
- :func:`from_table` -- the columns of ``agents.parquet`` (``check["agents"]`` is null above
  that size), with the per-family facts (state names, position offsets) taken from each task
  rule's ``first_agent`` in ``check["tasks"]``.

Everything downstream (tables, focus choice, warnings, plots) reads the columns, so the page
has one code path; per-agent dicts are built only for the agents the page shows
(:meth:`AgentColumns.verdict_record`, :meth:`AgentColumns.funnel_record`). Lookups by id use
a sorted copy of the ids and ``np.searchsorted``: no dict of 10^6 entries.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..outputs.columns import CHECK_COLUMNS, FUNNEL_PARAMETERS as PARAMS, RUN_COLUMNS, names, pick

UNSET = -1  # satisfied: unknown (an agent the verdict does not list); cluster: none

# The keys of a verdict entry (``verdict.json``'s ``agents``) the report reads: run columns and
# the check's ``id`` and funnel ``r`` (outputs/columns.py); ``pick`` refuses a name nobody writes.
ROBUSTNESS, FUNNEL_MARGIN, SATISFIED, LEFT_FUNNEL_AT, PEAK_INPUT = names(
    pick(RUN_COLUMNS, "robustness", "funnel_margin", "satisfied", "left_funnel_at", "peak_input"))
ID, R = names(pick(CHECK_COLUMNS, "id", "r"))


def as_float(v) -> float:
    """A float from JSON: numbers, ``None`` (NaN) and the strings 'inf'/'-inf'/'nan'."""
    if v is None:
        return math.nan
    if isinstance(v, str):
        try:
            return float(v.replace("\u221e", "inf"))
        except ValueError:
            return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


@dataclass(frozen=True)
class Strings:
    """A dictionary-encoded string column: ``values[codes[k]]`` is row ``k``'s text."""

    codes: np.ndarray          # (A,) int32 into ``values``
    values: tuple[str, ...]

    @classmethod
    def encode(cls, texts) -> Strings:
        """From a sequence of str (None reads as ``""``), hashed by pyarrow, not a Python loop."""
        import pyarrow as pa

        if isinstance(texts, pa.ChunkedArray | pa.Array):
            return cls.from_arrow(texts)
        return cls.from_arrow(pa.array(texts if isinstance(texts, np.ndarray) else list(texts), type=pa.string()))

    @classmethod
    def from_arrow(cls, arr) -> Strings:
        """From a pyarrow string or dictionary array (chunked or not); nulls read as ``""``."""
        import pyarrow as pa

        if isinstance(arr, pa.ChunkedArray):
            arr = arr.unify_dictionaries() if pa.types.is_dictionary(arr.type) else arr
            arr = arr.combine_chunks() if arr.num_chunks != 1 else arr.chunk(0)
        if not pa.types.is_dictionary(arr.type):
            arr = arr.dictionary_encode()
        values = [("" if v is None else str(v)) for v in arr.dictionary.to_pylist()]
        codes = arr.indices.to_numpy(zero_copy_only=False)
        if arr.null_count:
            codes = np.where(arr.is_null().to_numpy(zero_copy_only=False), len(values), codes)
            values.append("")
        return cls(np.asarray(codes, dtype=np.int32), tuple(values))

    def take(self, rows: np.ndarray) -> list[str]:
        """The texts of ``rows`` (a list: the rows a page shows)."""
        vals = self.values
        return [vals[c] for c in self.codes[rows].tolist()]

    def __getitem__(self, row: int) -> str:
        return self.values[int(self.codes[row])]


@dataclass(frozen=True)
class FamilyFacts:
    """What every agent of one family shares: state names and where its position sits,
    as offsets from the agent's first state column."""

    state: tuple[str, ...] = ()
    planar: bool = False
    position: tuple[int, int] | None = None


@dataclass(frozen=True)
class Interval:
    """One funnel parameter's intervals over the agents (eqs. funnelpara1-funnelpara2)."""

    lo: np.ndarray
    hi: np.ndarray
    lo_closed: np.ndarray
    hi_closed: np.ndarray
    present: np.ndarray  # False: no interval recorded


@dataclass(frozen=True)
class AgentColumns:
    """Per-agent columns, rows in the order of the check document (the layout order)."""

    ids: np.ndarray                   # (A,) int64
    family: Strings
    task: Strings                     # the rule as written ("" without a task)
    task_instance: Strings | None     # instantiated for each agent (listed check.json only)
    cluster: np.ndarray               # (A,) int64, 0-based index of the cluster, UNSET when unknown
    slice_start: np.ndarray           # (A,) int64
    families: Mapping[str, FamilyFacts]
    # the verdict (all NaN / UNSET without one)
    in_verdict: np.ndarray            # (A,) bool: the verdict has this agent
    satisfied: np.ndarray             # (A,) int8: 1, 0 or UNSET
    robustness: np.ndarray
    funnel_margin: np.ndarray
    verdict_r: np.ndarray             # the verdict's level r (NaN: use the funnel's)
    peak_input: np.ndarray
    left_funnel_at: np.ndarray
    # the funnels (rows with ``active``)
    active: np.ndarray                # (A,) bool: the agent has a funnel
    params: Mapping[str, np.ndarray]  # p -> (A,) float
    intervals: Mapping[str, Interval]
    rho0: np.ndarray
    rho_opt: np.ndarray
    relaxed: np.ndarray               # (A,) bool
    has_verdict: bool                 # a verdict with at least one agent
    max_period: np.ndarray | None = None  # (A,) the slowest control period tolerated (a sampled scenario)

    # ---- lookup ---------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.ids)

    def rows_of(self, ids) -> np.ndarray:
        """The row of each id (``-1`` for an id that is no agent), vectorised."""
        return lookup_rows(self.ids, self._order, ids)

    def row_of(self, aid: int) -> int | None:
        r = int(self.rows_of([aid])[0])
        return None if r < 0 else r

    @property
    def _order(self) -> np.ndarray:
        cached = self.__dict__.get("_order_cache")
        if cached is None:
            cached = np.argsort(self.ids, kind="stable")
            object.__setattr__(self, "_order_cache", cached)
        return cached

    # ---- per-agent records for the agents a page shows ------------------------------
    def facts(self, row: int) -> FamilyFacts:
        return self.families.get(self.family[row], FamilyFacts())

    def verdict_record(self, row: int) -> dict | None:
        """The verdict of one agent as ``verdict.json`` spells it (None: not in the verdict)."""
        if not self.in_verdict[row]:
            return None
        opt = lambda a: None if math.isnan(a[row]) else float(a[row])  # noqa: E731
        sat = int(self.satisfied[row])
        return {ROBUSTNESS: opt(self.robustness), FUNNEL_MARGIN: opt(self.funnel_margin),
                SATISFIED: None if sat == UNSET else bool(sat), LEFT_FUNNEL_AT: opt(self.left_funnel_at),
                PEAK_INPUT: opt(self.peak_input)}

    def funnel_record(self, row: int) -> dict | None:
        """The funnel of one agent (None: it has none)."""
        if not self.active[row]:
            return None
        rec = {p: float(self.params[p][row]) for p in PARAMS}
        rec.update(rho0=float(self.rho0[row]), rho_opt=float(self.rho_opt[row]), relaxed=bool(self.relaxed[row]))
        return rec

    def cluster_members(self) -> list[np.ndarray]:
        """The ids of each cluster, in row order (the clusters numbered as ``cluster``)."""
        ok = self.cluster >= 0
        if not ok.any():
            return []
        order = np.argsort(self.cluster[ok], kind="stable")
        counts = np.bincount(self.cluster[ok])
        return np.split(self.ids[ok][order], np.cumsum(counts)[:-1])


def lookup_rows(ids: np.ndarray, order: np.ndarray, want) -> np.ndarray:
    """The row of each of ``want`` in ``ids`` (``order`` sorts ``ids``), ``-1`` where absent."""
    want = np.atleast_1d(np.asarray(want, dtype=np.int64))
    if not len(order):
        return np.full(len(want), -1, np.int64)
    pos = np.minimum(np.searchsorted(ids[order], want), len(order) - 1)
    rows = order[pos]
    return np.where(ids[rows] == want, rows, -1)


# ---------------------------------------------------------------- from listed JSON
def to_floats(values: list) -> np.ndarray:
    """:func:`as_float` of each value: numpy's conversion (None is NaN, 'inf' is inf), and
    the element-wise one only when a value needs it (a '\u221e', a non-number)."""
    try:
        return np.array(values, dtype=float).reshape(len(values))
    except (TypeError, ValueError):
        return np.array([as_float(v) for v in values], dtype=float)


def _floats(records: Sequence[Mapping], key: str) -> np.ndarray:
    return to_floats([r.get(key) for r in records])


def _scatter(n: int, rows: np.ndarray, values: np.ndarray, fill) -> np.ndarray:
    out = np.full(n, fill, dtype=values.dtype if values.size else type(fill))
    ok = rows >= 0
    out[rows[ok]] = values[ok]
    return out


def _family_facts(records: Sequence[Mapping]) -> dict[str, FamilyFacts]:
    """One :class:`FamilyFacts` per family, from its first record (an ``agents`` entry)."""
    out: dict[str, FamilyFacts] = {}
    for a in records:
        fam = str(a.get("family", ""))
        if fam in out:
            continue
        lo = int((a.get("slice") or [0, 0])[0])
        pos = a.get("position")
        out[fam] = FamilyFacts(tuple(str(s) for s in a.get("state") or ()), bool(a.get("planar")),
                               (int(pos[0]) - lo, int(pos[1]) - lo) if pos and len(pos) == 2 else None)
    return out


def _verdict_columns(n: int, rows: np.ndarray, entries: Sequence[Mapping], funnel_r: np.ndarray) -> dict:
    sat = np.array([UNSET if e.get(SATISFIED) is None else int(bool(e.get(SATISFIED))) for e in entries],
                   dtype=np.int8)
    r = np.array([as_float(e[R]) if R in e else math.nan for e in entries], dtype=float)
    has_r = np.array([R in e for e in entries], dtype=bool)
    in_v = _scatter(n, rows, np.ones(len(entries), bool), False)
    vr = _scatter(n, rows, r, math.nan)
    # an entry without the key r uses the funnel's r (an entry with r: null shows a dash)
    no_r = in_v & ~_scatter(n, rows, has_r, False)
    vr[no_r] = funnel_r[no_r]
    return dict(in_verdict=in_v, satisfied=_scatter(n, rows, sat, np.int8(UNSET)),
                robustness=_scatter(n, rows, _floats(entries, ROBUSTNESS), math.nan),
                funnel_margin=_scatter(n, rows, _floats(entries, FUNNEL_MARGIN), math.nan),
                verdict_r=vr, peak_input=_scatter(n, rows, _floats(entries, PEAK_INPUT), math.nan),
                left_funnel_at=_scatter(n, rows, _floats(entries, LEFT_FUNNEL_AT), math.nan),
                has_verdict=bool(len(entries)))


def from_lists(check: Mapping, verdict: Mapping | None) -> AgentColumns:
    """The columns of a ``check.json`` that lists its agents (and of ``verdict.json``)."""
    agents = list(check.get("agents") or [])
    n = len(agents)
    ids = np.array([int(a[ID]) for a in agents], dtype=np.int64)
    cluster = np.array([int(a["cluster"]) if a.get("cluster") is not None else UNSET for a in agents], np.int64)
    order = np.argsort(ids, kind="stable")
    for k, members in enumerate(check.get("clusters") or []):  # the clusters' lists win over the records
        rows = lookup_rows(ids, order, members)
        cluster[rows[rows >= 0]] = k
    funnels = list(check.get("funnels") or [])
    frows = lookup_rows(ids, order, [int(f[ID]) for f in funnels])
    params = {p: _scatter(n, frows, _floats(funnels, p), math.nan) for p in PARAMS}
    intervals = {}
    ivs = [f.get("intervals") or {} for f in funnels]
    for p in PARAMS:
        raws: list[Any] = [iv.get(p) for iv in ivs]  # check.json's cells, of any JSON type until checked below
        ok = np.array([isinstance(v, list | tuple) and len(v) >= 2 for v in raws], bool)
        four = raws if ok.all() and all(len(v) == 4 for v in raws) else \
            [(list(v) + [False, False])[:4] if o else [None, None, False, False] for v, o in zip(raws, ok)]
        cells = np.empty((len(four), 4), dtype=object)
        cells[...] = four if len(four) else np.empty((0, 4), dtype=object)
        intervals[p] = Interval(
            _scatter(n, frows, to_floats(cells[:, 0].tolist()), math.nan),
            _scatter(n, frows, to_floats(cells[:, 1].tolist()), math.nan),
            _scatter(n, frows, cells[:, 2].astype(bool), False),
            _scatter(n, frows, cells[:, 3].astype(bool), False),
            _scatter(n, frows, ok, False))
    ventries = list((verdict or {}).get("agents") or [])
    vrows = lookup_rows(ids, order, [int(e[ID]) for e in ventries])
    return AgentColumns(
        ids=ids, family=Strings.encode([a.get("family", "") for a in agents]),
        task=Strings.encode([a.get("task") or "" for a in agents]),
        task_instance=Strings.encode([a.get("task_instance") or a.get("task") or "" for a in agents]),
        cluster=cluster, slice_start=np.array([int((a.get("slice") or [0, 0])[0]) for a in agents], np.int64),
        families=_family_facts(agents),
        **_verdict_columns(n, vrows, ventries, params["r"]),
        active=_scatter(n, frows, np.ones(len(funnels), bool), False), params=params, intervals=intervals,
        rho0=_scatter(n, frows, _floats(funnels, "rho0"), math.nan),
        rho_opt=_scatter(n, frows, _floats(funnels, "rho_opt"), math.nan),
        relaxed=_scatter(n, frows, np.array([bool(f.get("relaxed")) for f in funnels], bool), False),
        max_period=(_scatter(n, frows, _floats(funnels, "max_period"), math.nan)
                    if any("max_period" in f for f in funnels) else None))


# ---------------------------------------------------------------- from agents.parquet
# The columns of agents.parquet (outputs/columns.py) the report reads; ``pick`` refuses a name nobody writes.
TABLE_REQUIRED = names(pick(CHECK_COLUMNS, "id", "family", "task", "cluster", "slice_start", "active", "relaxed",
                            "rho0", "rho_opt",
                            *(p + s for p in PARAMS for s in ("", "_lo", "_hi", "_lo_closed", "_hi_closed"))))
TABLE_OPTIONAL = names(pick(CHECK_COLUMNS, "max_period"))  # read when the table has it
VERDICT_COLUMNS = (ROBUSTNESS, FUNNEL_MARGIN, SATISFIED, LEFT_FUNNEL_AT)
VERDICT_OPTIONAL = (PEAK_INPUT,)  # verdicts before issue 9 have none


def _strings(col) -> Strings:
    return col if isinstance(col, Strings) else Strings.encode(col)


def from_table(check: Mapping, table: Mapping[str, object]) -> AgentColumns:
    """The columns of ``agents.parquet`` (``table``: name -> array; the string columns a
    :class:`Strings` or a sequence of str), for a ``check.json`` that does not list its agents.

    Raises ``KeyError`` naming the first missing column.
    """
    for key in TABLE_REQUIRED:
        if key not in table:
            raise KeyError(key)
    f64 = lambda k: np.asarray(table[k], dtype=float)  # noqa: E731
    ids = np.asarray(table[ID], dtype=np.int64)
    n = len(ids)
    has_verdict = all(k in table for k in VERDICT_COLUMNS) and n > 0
    nan = np.full(n, math.nan)
    families = {}
    for rule in check.get("tasks") or []:  # the per-family facts: from the first agent of each rule
        first = rule.get("first_agent")
        if first and str(first.get("family", "")) not in families:
            families.update(_family_facts([first]))
    params = {p: f64(p) for p in PARAMS}
    return AgentColumns(
        ids=ids, family=_strings(table["family"]), task=_strings(table["task"]), task_instance=None,
        cluster=np.asarray(table["cluster"], dtype=np.int64), slice_start=np.asarray(table["slice_start"], np.int64),
        families=families, in_verdict=np.full(n, has_verdict),
        satisfied=(np.asarray(table[SATISFIED], bool).astype(np.int8) if has_verdict
                   else np.full(n, UNSET, np.int8)),
        robustness=f64(ROBUSTNESS) if has_verdict else nan,
        funnel_margin=f64(FUNNEL_MARGIN) if has_verdict else nan,
        verdict_r=params[R], peak_input=f64(PEAK_INPUT) if PEAK_INPUT in table else nan,
        left_funnel_at=f64(LEFT_FUNNEL_AT) if has_verdict else nan,
        active=np.asarray(table["active"], bool), params=params,
        intervals={p: Interval(f64(p + "_lo"), f64(p + "_hi"), np.asarray(table[p + "_lo_closed"], bool),
                               np.asarray(table[p + "_hi_closed"], bool), np.asarray(table["active"], bool))
                   for p in PARAMS},
        rho0=f64("rho0"), rho_opt=f64("rho_opt"), relaxed=np.asarray(table["relaxed"], bool), has_verdict=has_verdict,
        max_period=f64("max_period") if "max_period" in table else None)
