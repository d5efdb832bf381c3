"""Independent STL verdict: exact (max/min) robustness of every agent's task on a sampled run.

Every agent ``i`` has one task of the paper's fragment (eq. ``syntax2``) over its
non-temporal formula ``psi_i``::

    kind 0  G[a,b] psi          rho = min_{t_k in [a,b]} rho^psi(t_k)
    kind 1  F[a,b] psi          rho = max_{t_k in [a,b]} rho^psi(t_k)
    kind 2  F[a,b] G[c,d] psi   rho = max_{t1 in [a,b]} min_{t2 in [t1+c, t1+d]} rho^psi(t2)

where ``t1`` and ``t2`` range over the *samples* (the discrete-time reading of the robust
semantics of Sec. II-A). The input is the exact robustness of ``psi_i`` (min over its
conjuncts, never the paper's soft-min) at every sample, so this module is only the temporal
layer; it depends on numpy alone and shares no code with the controller.

Windows
-------
A window ``[lo, hi]`` is closed and holds sample ``t_k`` iff
``lo - tol(lo) <= t_k <= hi + tol(hi)`` with ``tol(x) = 1e-9 * max(1, |x|)`` (``WINDOW_RTOL``),
so a bound computed as e.g. ``0.1 + 0.2`` still catches the sample ``0.3``.
A window is an *error* for its agent (``empty_window``) when

* it holds no sample (the run is too short, or the interval falls between two samples), or
* it is not covered by the run: ``lo < t_0 - tol`` or ``hi > t_{K-1} + tol``. The signal is
  unknown there, and the min/max over the observed part alone would be a silently
  optimistic (G) or pessimistic (F) verdict.

For ``F[a,b]G[c,d]`` every inner window ``[t1+c, t1+d]``, ``t1`` a sample in ``[a,b]``, must be
valid as well. Erroneous agents get ``robustness = argtime = nan`` and ``success = False``;
nothing is ever reported as ``+-inf`` for an empty set. :func:`sample_times` builds grids on
which these errors cannot happen.

Vectorisation
-------------
Agents are grouped by their row ``(kind, a, b, c, d)`` (in practice a handful of distinct
rows even for 10^6 agents; see :func:`group_rows`), and each group is evaluated for all its
agents at once, in column blocks of at most ``chunk_elems`` array elements so that memory
stays bounded whatever the number of agents. Within a group every agent reads the same
sample index ranges, found once with ``np.searchsorted``:

* G / F: one ``min`` / ``max`` reduction over the window rows.
* F G: the inner minima over the ``Q`` windows ``[t1+c, t1+d]`` (``t1`` the samples in
  ``[a,b]``), then the max over ``t1``. The window row ranges are non-decreasing in ``t1``;
  two exact range-minimum schemes (split points, a sparse table) are implemented in
  :mod:`stlagc_cli.monitor.range_minima`, and the plan of each group
  (:mod:`stlagc_cli.monitor.window_plan`) takes the one with fewer estimated row passes
  (``range_minima.choose_range_min``).

The attaining sample is found by comparing rows with the reduced value
(``range_minima.first_equal``), not by ``np.argmin``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from .window_plan import KIND_F, KIND_FG, KIND_G, KIND_NAMES, WINDOW_RTOL, plan_windows, window_tolerance

__all__ = [
    "KIND_F",
    "KIND_FG",
    "KIND_G",
    "KIND_NAMES",
    "WINDOW_RTOL",
    "RobustnessResult",
    "TemporalSpec",
    "horizon",
    "sample_times",
    "task_endpoints",
    "temporal_robustness",
]


#: Default bound on the elements of one working array (8-byte floats: 16 MiB); measured best
#: between 2^20 and 2^21 (smaller blocks pay Python overhead, larger ones fall out of cache).
DEFAULT_CHUNK_ELEMS = 1 << 21

#: Up to this many distinct task rows are found by peeling (one vectorised comparison per
#: group); beyond it the rows are factorised with sorts.
_MAX_PEEL_GROUPS = 32


# ---------------------------------------------------------------------------------------
# Public data types


@dataclasses.dataclass(frozen=True, eq=False)
class TemporalSpec:
    """The temporal shape of every agent's task, one entry per agent.

    Parameters
    ----------
    kind : np.ndarray, shape (A,), int8
        ``0`` = ``G[a,b] psi``, ``1`` = ``F[a,b] psi``, ``2`` = ``F[a,b] G[c,d] psi``
        (``KIND_G``, ``KIND_F``, ``KIND_FG``).
    a, b : np.ndarray, shape (A,), float
        Outer interval, in the time unit of the samples; ``0 <= a <= b``.
    c, d : np.ndarray, shape (A,), float
        Inner interval of ``F G`` tasks, ``0 <= c <= d``. Ignored for ``G`` and ``F``
        (conventionally 0 there).

    Raises
    ------
    ValueError
        Mismatched shapes, an unknown kind, a non-finite bound, a negative bound or a
        reversed interval (the first offending agent is named).

    Notes
    -----
    Arrays are converted (``kind`` to int8, bounds to float64, all 1-D) and made read-only.
    """

    kind: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray

    def __post_init__(self) -> None:
        kind = np.asarray(self.kind)
        if kind.ndim != 1:
            raise ValueError(f"TemporalSpec.kind must be 1-D, got shape {kind.shape}")
        n = kind.shape[0]
        if not np.all(np.isin(kind, (KIND_G, KIND_F, KIND_FG))):
            bad = int(np.flatnonzero(~np.isin(kind, (KIND_G, KIND_F, KIND_FG)))[0])
            raise ValueError(f"agent {bad}: unknown task kind {kind[bad]!r} (0=G, 1=F, 2=FG)")
        kind = kind.astype(np.int8)
        arrs = {}
        for name in ("a", "b", "c", "d"):
            x = np.asarray(getattr(self, name), dtype=np.float64)
            if x.shape != (n,):
                raise ValueError(f"TemporalSpec.{name} has shape {x.shape}, expected ({n},)")
            if not np.all(np.isfinite(x)):
                bad = int(np.flatnonzero(~np.isfinite(x))[0])
                raise ValueError(f"agent {bad}: bound {name} = {x[bad]} is not finite")
            arrs[name] = x + 0.0  # +0.0 turns -0.0 into 0.0 (grouping compares bytes)
        a, b, c, d = arrs["a"], arrs["b"], arrs["c"], arrs["d"]
        fg = kind == KIND_FG
        checks = [
            (a < 0, "a < 0"),
            (b < a, "b < a"),
            (fg & (c < 0), "c < 0"),
            (fg & (d < c), "d < c"),
        ]
        for mask, what in checks:
            if np.any(mask):
                i = int(np.flatnonzero(mask)[0])
                raise ValueError(
                    f"agent {i}: invalid interval ({what}) in {_describe(kind[i], a[i], b[i], c[i], d[i])}"
                )
        for name, x in (("kind", kind), ("a", a), ("b", b), ("c", c), ("d", d)):
            x.setflags(write=False)
            object.__setattr__(self, name, x)

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    @classmethod
    def uniform(cls, n: int, kind: int, a: float, b: float, c: float = 0.0, d: float = 0.0) -> TemporalSpec:
        """``n`` agents with the same task shape.

        Parameters
        ----------
        n : int
            Number of agents ``A``.
        kind : int
            ``KIND_G``, ``KIND_F`` or ``KIND_FG``.
        a, b, c, d : float
            Interval bounds (``c, d`` used by ``F G`` only).
        """
        full = lambda v: np.full(n, v, dtype=np.float64)  # noqa: E731
        return cls(np.full(n, kind, dtype=np.int8), full(a), full(b), full(c), full(d))

    @classmethod
    def concat(cls, specs: Sequence[TemporalSpec]) -> TemporalSpec:
        """Agents of several specs, in order."""
        return cls(*(np.concatenate([getattr(s, f) for s in specs]) for f in ("kind", "a", "b", "c", "d")))


@dataclasses.dataclass(frozen=True, eq=False)
class RobustnessResult:
    """Robustness at time 0 of every agent's temporal formula.

    Attributes
    ----------
    robustness : np.ndarray, shape (A,), float64
        ``rho^{phi_i}(x, 0)``, in the unit of the input values; ``nan`` for agents in error.
    argtime : np.ndarray, shape (A,), float64
        The sample time (unit of ``t``) attaining ``robustness``: the binding sample for
        ``G``/``F``; for ``F G`` the ``t2`` of the binding min within the best ``t1``. Ties
        go to the earliest sample. ``nan`` for agents in error.
    empty_window : np.ndarray, shape (A,), bool
        The agent's outer window or one of its inner windows holds no sample or is not
        covered by the sampled run (see the module docstring).
    success : bool
        No agent is in error (no bad window and no ``nan`` read from ``values``).
    message : str
        ``'ok: ...'`` or a description of the first errors.
    """

    robustness: np.ndarray
    argtime: np.ndarray
    empty_window: np.ndarray
    success: bool
    message: str

    @property
    def satisfied(self) -> np.ndarray:
        """(A,) bool: ``robustness > 0`` (the paper's sufficient condition, Sec. II-A)."""
        with np.errstate(invalid="ignore"):
            return self.robustness > 0


# ---------------------------------------------------------------------------------------
# Grids


def horizon(spec: TemporalSpec) -> float:
    """Latest time any task reads.

    Parameters
    ----------
    spec : TemporalSpec
        Tasks of ``A`` agents.

    Returns
    -------
    float
        ``max(b)`` over ``G``/``F`` tasks and ``max(b + d)`` over ``F G`` tasks (time unit of
        the spec); ``0.0`` when there are no agents.
    """
    if len(spec) == 0:
        return 0.0
    last = np.where(spec.kind == KIND_FG, spec.b + spec.d, spec.b)
    return float(np.max(last))


def task_endpoints(spec: TemporalSpec) -> np.ndarray:
    """Distinct interval endpoints of all tasks, for :func:`sample_times`' ``extra``.

    Parameters
    ----------
    spec : TemporalSpec
        Tasks of ``A`` agents.

    Returns
    -------
    np.ndarray, shape (P,), float64
        Sorted distinct values of ``a, b`` (``G``/``F``) and ``a, b, a+c, a+d, b+c, b+d``
        (``F G``).

    Notes
    -----
    With these points on the grid every outer window ``[a, b]`` holds a sample and begins
    and ends on one. An inner window ``[t1+c, t1+d]`` of an ``F G`` task is then non-empty
    for every sample ``t1`` as soon as the grid's largest step is ``<= d - c``; for
    ``d - c`` below the step (a point window ``c = d`` in particular) choose a resolution
    with ``(d - c)`` >= step, or a grid on which ``t1 + c`` is a sample for every ``t1``.
    """
    kind, a, b, c, d = spec.kind, spec.a, spec.b, spec.c, spec.d
    fg = kind == KIND_FG
    pts = [a, b, (a + c)[fg], (a + d)[fg], (b + c)[fg], (b + d)[fg]]
    return np.unique(np.concatenate(pts)) if len(spec) else np.empty(0)


def sample_times(horizon: float, resolution: float, extra: Sequence[float] = ()) -> np.ndarray:
    """Sample times ``0 .. horizon``: a uniform grid merged with given points.

    Parameters
    ----------
    horizon : float
        Last sample time (>= 0), e.g. :func:`horizon` of the spec.
    resolution : float
        Largest allowed step of the uniform part (> 0); the step is
        ``horizon / ceil(horizon / resolution)``.
    extra : sequence of float
        Times that must be samples exactly, e.g. :func:`task_endpoints` of the spec. Each
        must lie in ``[0, horizon]`` (within the window tolerance).

    Returns
    -------
    np.ndarray, shape (K,), float64
        Strictly increasing, ``t[0] = 0``, ``t[-1] = horizon``. A grid point closer than
        ``tol`` to an extra point is replaced by the extra point (so endpoints are kept
        bit-exact and no two samples are closer than the window tolerance).

    Raises
    ------
    ValueError
        Negative or non-finite ``horizon``, non-positive ``resolution``, or an extra point
        outside ``[0, horizon]``.
    """
    horizon = float(horizon)
    resolution = float(resolution)
    if not np.isfinite(horizon) or horizon < 0:
        raise ValueError(f"horizon must be finite and >= 0, got {horizon}")
    if not np.isfinite(resolution) or resolution <= 0:
        raise ValueError(f"resolution must be finite and > 0, got {resolution}")
    n = max(1, int(np.ceil(horizon / resolution * (1 - 1e-12)))) if horizon > 0 else 0
    grid = np.linspace(0.0, horizon, n + 1)
    ex = np.asarray(list(extra), dtype=np.float64).ravel()
    if ex.size:
        if not np.all(np.isfinite(ex)):
            raise ValueError("extra sample times must be finite")
        bad = (ex < -window_tolerance(0.0)) | (ex > horizon + window_tolerance(horizon))
        if np.any(bad):
            raise ValueError(
                f"extra sample time {ex[bad][0]} lies outside [0, horizon={horizon}]"
            )
        ex = np.clip(ex, 0.0, horizon)
    # Merge: sort extras first among equal-ish values so that they are the ones kept.
    allp = np.concatenate([ex, grid])
    prio = np.concatenate([np.zeros(ex.size, np.int8), np.ones(grid.size, np.int8)])
    order = np.lexsort((prio, allp))
    allp, prio = allp[order], prio[order]
    keep: list[float] = []
    keep_prio: list[int] = []
    for x, p in zip(allp.tolist(), prio.tolist()):
        if keep and x - keep[-1] <= window_tolerance(x):
            if p < keep_prio[-1]:  # an extra point replaces a grid point
                keep[-1], keep_prio[-1] = x, p
            continue
        keep.append(x)
        keep_prio.append(p)
    out = np.asarray(keep, dtype=np.float64)
    out[0], out[-1] = 0.0, horizon  # the grid's ends are exact (extras were clipped)
    return out


# ---------------------------------------------------------------------------------------
# The monitor


def temporal_robustness(
    t: np.ndarray,
    values: np.ndarray,
    spec: TemporalSpec,
    *,
    chunk_elems: int = DEFAULT_CHUNK_ELEMS,
) -> RobustnessResult:
    """Exact discrete-time robustness at time 0 of every agent's task.

    Parameters
    ----------
    t : np.ndarray, shape (K,), float
        Sample times, strictly increasing, finite; not necessarily uniform.
    values : np.ndarray (or an array-like read by 2-D slices, e.g. ``zarr.Array``), shape (K, A), float
        ``values[k, i] = rho^{psi_i}(x(t_k))``, the exact robustness of agent ``i``'s
        non-temporal formula at sample ``k``. ``+-inf`` is allowed (e.g. ``psi = true``);
        a ``nan`` read by a window makes that agent an error. Not copied as a whole.
    spec : TemporalSpec
        The ``A`` agents' task shapes.
    chunk_elems : int, optional
        Upper bound on the elements of one working array (rows read x agents in a block).
        At most four such arrays live at once, so temporaries stay below about
        ``4 * 8 * chunk_elems`` bytes (64 MiB by default) whatever ``A`` is.

    Returns
    -------
    RobustnessResult
        Robustness, attaining sample time, window errors and an overall flag.

    Raises
    ------
    ValueError
        Malformed inputs (shapes, non-increasing or non-finite ``t``). Window problems are
        *not* raised; they are reported per agent in the result.

    Examples
    --------
    >>> t = np.array([0.0, 1.0, 2.0, 3.0])
    >>> v = np.array([[1.0], [3.0], [2.0], [0.5]])
    >>> temporal_robustness(t, v, TemporalSpec.uniform(1, KIND_G, 1, 2)).robustness
    array([2.])
    """
    t = np.asarray(t, dtype=np.float64)
    # An array-like with shape/dtype and 2-D slicing (a Zarr array of a results store) is
    # read block by block, never whole: the robustness of 10^6 agents from disk.
    if not (hasattr(values, "shape") and hasattr(values, "dtype") and hasattr(values, "__getitem__")):
        values = np.asarray(values)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t must be a non-empty 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t must be finite")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise ValueError(f"t must be strictly increasing (t[{k}]={t[k]}, t[{k + 1}]={t[k + 1]})")
    A = len(spec)
    if values.ndim != 2 or values.shape != (t.size, A):
        raise ValueError(f"values must have shape (K, A) = ({t.size}, {A}), got {values.shape}")
    if not np.issubdtype(values.dtype, np.floating):
        values = np.asarray(values).astype(np.float64)
    chunk_elems = max(1, int(chunk_elems))

    rob = np.full(A, np.nan)
    argk = np.full(A, -1, dtype=np.int64)  # sample index attaining rob; -1 = none
    empty = np.zeros(A, dtype=bool)
    problems: list[str] = []

    rows, inverse = group_rows(spec)
    plans = [plan_windows(t, *row) for row in rows]
    G = len(rows)
    members_of: Callable[[int], np.ndarray | None]  # group g's agent indices; None: all agents
    if G == 1:
        members_of = lambda g: None  # noqa: E731  (all agents, as a slice)
    else:
        order = np.argsort(inverse, kind="stable")
        bounds = np.concatenate([[0], np.cumsum(np.bincount(inverse, minlength=G))])
        members_of = lambda g: order[bounds[g] : bounds[g + 1]]  # noqa: E731
    for g, plan in enumerate(plans):
        if plan.error is not None:
            members = members_of(g)
            members = np.arange(A) if members is None else members
            empty[members] = True
            problems.append(
                f"{members.size} agent(s) with task {_describe(*rows[g])} (first: agent index "
                f"{int(members[0])}, 0-based): {plan.error}"
            )

    # Each group's agents, in order, in column blocks whose working arrays (rows read x
    # block width) stay below chunk_elems: bounded memory, and blocks that fit in cache.
    for g, plan in enumerate(plans):
        if plan.error is not None:
            continue
        members = members_of(g)
        n = A if members is None else members.size
        width = max(1, chunk_elems // max(plan.nrows, 1))
        for j0 in range(0, n, width):
            j1 = min(n, j0 + width)
            cols: slice | np.ndarray
            if members is None:
                cols = slice(j0, j1)
            else:
                cols = members[j0:j1]
                if cols[-1] - cols[0] + 1 == cols.size:  # contiguous: a view, no gather
                    cols = slice(int(cols[0]), int(cols[-1]) + 1)
            block_rob, block_argk = plan.evaluate(values, cols)
            rob[cols] = block_rob
            argk[cols] = block_argk

    bad_nan = np.isnan(rob) & ~empty
    if np.any(bad_nan):
        i = np.flatnonzero(bad_nan)
        problems.append(f"{i.size} agent(s) read nan from values (first: agent index {int(i[0])}, 0-based)")
    argtime = np.full(A, np.nan)
    ok = argk >= 0
    argtime[ok] = t[argk[ok]]
    argtime[np.isnan(rob)] = np.nan
    success = not problems
    if success:
        message = f"ok: {A} agent(s), {G} distinct task shape(s), {t.size} samples"
    else:
        more = f"; ... and {len(problems) - 5} more" if len(problems) > 5 else ""
        message = "; ".join(problems[:5]) + more
    return RobustnessResult(rob, argtime, empty, success, message)


# ---------------------------------------------------------------------------------------
# Internals


def _describe(kind, a, b, c, d) -> str:
    f = lambda x: f"{float(x):g}"  # noqa: E731
    kind = int(kind)
    if kind == KIND_FG:
        return f"F[{f(a)},{f(b)}]G[{f(c)},{f(d)}]"
    return f"{KIND_NAMES.get(kind, '?')}[{f(a)},{f(b)}]"


def group_rows(spec: TemporalSpec) -> tuple[list[tuple], np.ndarray]:
    """Distinct task rows and each agent's row number.

    Returns
    -------
    rows : list of tuple (kind, a, b, c, d)
        ``c = d = 0`` for ``G``/``F`` (they are ignored there).
    inverse : np.ndarray, shape (A,), intp
        ``rows[inverse[i]]`` is agent ``i``'s task.

    Notes
    -----
    ``np.unique(rows, axis=0)`` took 1.8 s for 10^6 agents (it sorts 40-byte void items),
    so few distinct rows are peeled off one vectorised comparison at a time (about 5 ms
    per row at 10^6 agents), and only a spec with more than ``_MAX_PEEL_GROUPS`` distinct
    rows is factorised with per-column sorts.
    """
    A = len(spec)
    fg = spec.kind == KIND_FG
    cols = [spec.kind.astype(np.float64), spec.a, spec.b, np.where(fg, spec.c, 0.0), np.where(fg, spec.d, 0.0)]
    inverse = np.full(A, -1, dtype=np.intp)
    rows: list[tuple] = []
    remaining = np.arange(A)
    while remaining.size and len(rows) < _MAX_PEEL_GROUPS:
        i0 = remaining[0]
        mask = np.ones(remaining.size, dtype=bool)
        for col in cols:
            mask &= col[remaining] == col[i0]
        rows.append(tuple([int(spec.kind[i0])] + [float(col[i0]) for col in cols[1:]]))
        inverse[remaining[mask]] = len(rows) - 1
        remaining = remaining[~mask]
    if remaining.size:
        key = np.zeros(remaining.size, dtype=np.int64)
        for col in cols:
            _, code = np.unique(col[remaining], return_inverse=True)
            _, key = np.unique(key * (int(code.max()) + 1) + code, return_inverse=True)
        uniq, first = np.unique(key, return_index=True)
        base = len(rows)
        for j in first:
            i = remaining[j]
            rows.append(tuple([int(spec.kind[i])] + [float(col[i]) for col in cols[1:]]))
        inverse[remaining] = base + np.searchsorted(uniq, key)
    return rows, inverse
