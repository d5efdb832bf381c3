"""The verdict between the samples: each task's deciding extrema refined on a continuous signal.

:func:`~stlagc_cli.monitor.temporal_robustness.temporal_robustness` is exact on the samples
and blind between them. This module takes the sampled result and a ``signal(times,
agents)`` that gives ``rho^{psi_i}`` at any time of the run (the simulation passes the
integrator's own interpolant, ``stlagc_cli.simulation.between``), and refines, per agent,
the extrema that decide its robustness:

* ``G[a,b]``: the minima of ``rho^psi`` over ``[a, b]``;
* ``F[a,b]``: the maxima over ``[a, b]``;
* ``F[a,b] G[c,d]``: the minima of the inner windows ``[t1 + c, t1 + d]`` of the sampled
  ``t1`` that could decide: first the one attaining the sampled max, then any whose sampled
  inner minimum beats the refined max by ``tolerance`` (at most 8 passes). The outer ``t1``
  stays on the samples.

The rule
--------
Brackets: for each refined agent, the sampled local extrema of its deciding window
(minima; maxima for ``F``) whose value is within ``band`` of the sampled robustness, the
``max_extrema`` closest to it (the attaining sample is always one). ``band`` is the
agent's largest change between two neighbouring samples of the window (at least
``tolerance``): a local extremum farther than one sample step's change from the deciding
value is not refined. A bracket is its point and its neighbours (clipped to the window).
Each round splits the two intervals beside a bracket's point (into ``first_split`` pieces
in the first round, so that an oscillation as fast as the sampling is seen; halves after)
and moves the bracket to the best of its points. A bracket stops when a round improved it
by less than ``tolerance`` (absolute, robustness units) and the signal, were it Lipschitz
with the largest slope ``L`` seen between the round's points, could not dip below its
point by ``tolerance`` within either side (``(L w - rise) / 2``, ``w`` the side's width,
``rise`` its end's value above the point), or when its width falls below
``1e-9 max(1, t_end)``; every bracket stops after ``max_rounds``. The refined robustness is
the best of an agent's brackets (``G``, an inner window: the smallest; ``F``: the
largest), and for ``F G`` the max over the sampled ``t1`` of the refined inner minima.

So, for ``G`` and ``F G`` the refined robustness is at most the sampled one, for ``F`` at
least. For ``F G`` it is the max over the sampled ``t1`` of continuous-time inner minima, so
it is a lower bound of the continuous-time ``sup_t1 min_t2`` (to the tolerance): satisfied
stays a sound claim there, and a finer ``resolution`` can raise it. For ``G`` and ``F`` it
converges to a local extremum near a sampled one: a dip narrower than a sample step next
to no sampled extremum within the band is not looked for (nothing bounds the signal between
samples; the rule says where it looks).

Which agents: every agent with a finite sampled robustness, up to ``max_agents``; beyond it
the ``max_agents`` of smallest ``|robustness|`` (closest to the decision ``rho > 0``), the
others keep their sampled robustness. Work is in blocks of ``block`` agents, so arrays stay
``(K, block)`` whatever ``A`` is. Depends on numpy and this package's monitor only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from .range_minima import first_equal, range_min_sparse, range_min_split
from .temporal_robustness import KIND_F, KIND_FG, RobustnessResult, TemporalSpec, group_rows
from .window_plan import plan_windows, window_tolerance, window_indices

__all__ = ["REFINE_TOLERANCE", "Refinement", "refine_robustness"]

#: Default absolute tolerance of the refinement, robustness units.
REFINE_TOLERANCE = 1e-6

#: ``signal(times (P,), agents (S,)) -> (P, S)``: ``rho^{psi_i}(x(t))`` of the agents (indices,
#: increasing) at the times (increasing, inside the run).
Signal = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclasses.dataclass(frozen=True, eq=False)
class Refinement:
    """Robustness refined between the samples (module docstring).

    Attributes
    ----------
    robustness, argtime : np.ndarray, shape (A,)
        Refined robustness and the time attaining it; the sampled values for an agent not
        refined (``nan`` where the sampled one is).
    robustness_sampled : np.ndarray, shape (A,)
        The sampled robustness it started from.
    refined : np.ndarray, shape (A,), bool
        The agent's extrema were refined.
    tolerance : float
    rounds : int
        Rounds run (the largest over blocks).
    points_added : int
        Distinct times the signal was evaluated at.
    converged : bool
        Every bracket stopped before ``max_rounds``.
    semantics : str
        Which semantics decided, for people.
    """

    robustness: np.ndarray
    argtime: np.ndarray
    robustness_sampled: np.ndarray
    refined: np.ndarray
    tolerance: float
    rounds: int
    points_added: int
    converged: bool
    semantics: str

    @property
    def difference(self) -> np.ndarray:
        """(A,) ``|robustness - robustness_sampled|``, 0 where either is not finite."""
        with np.errstate(invalid="ignore"):
            diff = np.abs(self.robustness - self.robustness_sampled)
        return np.where(np.isfinite(diff), diff, 0.0)


def refine_robustness(t: np.ndarray, values, spec: TemporalSpec, sampled: RobustnessResult,
                      signal: Signal | None, *, tolerance: float = REFINE_TOLERANCE, max_rounds: int = 40,
                      first_split: int = 4, max_extrema: int = 4, max_agents: int = 10_000, block: int = 2048,
                      skipped: str | None = None, source: str = "the given signal") -> Refinement:
    """Refine every agent's deciding extrema between the samples (rule: module docstring).

    Parameters
    ----------
    t : np.ndarray, shape (K,)
        Sample times of ``sampled``.
    values : array-like, shape (K, A)
        ``rho^{psi_i}(x(t_k))`` as given to ``temporal_robustness`` (numpy, or a Zarr array read
        by columns).
    spec : TemporalSpec
    sampled : RobustnessResult
        ``temporal_robustness(t, values, spec)``.
    signal : callable or None
        ``signal(times, agents) -> (P, S)`` (:data:`Signal`); None: nothing is refined and
        the result says why (``skipped``).
    tolerance : float
        Absolute stopping tolerance, robustness units.
    max_rounds, first_split, max_extrema, max_agents, block : int
        The rule's bounds (module docstring).
    skipped : str, optional
        Why there is no signal (said in ``semantics``).
    source : str
        What the signal is, for ``semantics``.

    Returns
    -------
    Refinement
    """
    A = len(spec)
    rob = np.asarray(sampled.robustness, float)
    arg = np.asarray(sampled.argtime, float)
    out_r, out_t = rob.copy(), arg.copy()
    refined = np.zeros(A, bool)
    sampled_words = "exact max/min on the samples (discrete time, Sec. II-A)"
    if signal is None or len(t) < 2:
        why = skipped or ("a single sample" if len(t) < 2 else "no signal between the samples")
        return Refinement(out_r, out_t, rob, refined, tolerance, 0, 0, True,
                          f"{sampled_words}; not refined between them: {why}")
    candidates = np.flatnonzero(np.isfinite(rob) & ~np.asarray(sampled.empty_window))
    eligible = candidates.size
    if candidates.size > max_agents:
        closest = np.argpartition(np.abs(rob[candidates]), max_agents - 1)[:max_agents]
        candidates = np.sort(candidates[closest])
    rounds = points = 0
    converged = True
    for lo in range(0, candidates.size, block):
        cols = candidates[lo:lo + block]
        r, at, n_rounds, n_points, done = _refine_block(np.asarray(t, float), _columns(values, cols), spec, cols,
                                                        rob[cols], arg[cols], signal, tolerance, max_rounds,
                                                        first_split, max_extrema)
        out_r[cols], out_t[cols] = r, at
        refined[cols] = True
        rounds, points, converged = max(rounds, n_rounds), points + n_points, converged and done
    who = (f"all {eligible} agents with a finite robustness" if candidates.size == eligible else
           f"the {candidates.size} of {eligible} agents of robustness closest to 0; the others on the samples")
    semantics = (f"continuous time on {source}: {sampled_words}, each task's deciding extrema "
                 f"refined between them to {tolerance:g} ({who})")
    return Refinement(out_r, out_t, rob, refined, tolerance, rounds, points, converged, semantics)


def _columns(values, cols: np.ndarray) -> np.ndarray:
    """``values[:, cols]`` as a numpy array (a Zarr array by orthogonal selection)."""
    if isinstance(values, np.ndarray):
        return values[:, cols]
    if hasattr(values, "oindex"):
        return np.asarray(values.oindex[:, cols], float)
    return np.asarray(values)[:, cols]


def _refine_block(t, V, spec, cols, rob, arg, signal, tolerance, max_rounds, first_split, max_extrema):
    """One block of agents (``V`` their columns): ``(robustness, argtime, rounds, points, converged)``."""
    out_r, out_t = rob.copy(), arg.copy()
    kind = spec.kind[cols]
    simple = np.flatnonzero(kind != KIND_FG)
    work = [0, 0, True]  # rounds, points, converged

    def refine(j, lo, hi, sign, best):
        r, at, n_rounds, n_points, done = _refine_windows(t, V[:, j], cols[j], lo, hi, sign, best, signal, tolerance,
                                                          max_rounds, first_split, max_extrema)
        work[0], work[1], work[2] = max(work[0], n_rounds), work[1] + n_points, work[2] and done
        return r, at

    if simple.size:
        sign = np.where(kind[simple] == KIND_F, -1.0, 1.0)
        r, at = refine(simple, spec.a[cols[simple]], spec.b[cols[simple]], sign, rob[simple])
        found = np.isfinite(at)
        out_r[simple[found]], out_t[simple[found]] = r[found], at[found]
    fg = np.flatnonzero(kind == KIND_FG)
    if fg.size:
        sub = TemporalSpec(kind[fg], *(getattr(spec, f)[cols[fg]] for f in ("a", "b", "c", "d")))
        rows, inverse = group_rows(sub)
        for g, row in enumerate(rows):
            members = fg[inverse == g]
            r, at, done = _refine_fg(t, V[:, members], row, refine, members, tolerance)
            out_r[members], out_t[members] = r, np.where(np.isnan(at), out_t[members], at)
            work[2] = work[2] and done
    return out_r, out_t, work[0], work[1], work[2]


def _refine_fg(t, V, row, refine, members, tolerance, max_outer: int = 8, pairs: int = 2048):
    """``F[a,b] G[c,d]`` of one task row: ``max`` over the sampled ``t1`` of the inner minima,
    each refined when it could decide: first the earliest attaining the sampled max, then
    any whose sampled value beats the refined max by ``tolerance`` (a plateau of ``t1``
    sharing one binding sample: all at once), for at most ``max_outer`` passes. The result
    is the max over the refined ``t1`` (an unrefined one is within ``tolerance`` of it):
    ``(robustness, argtime, converged)`` of the ``members`` (columns of ``V``)."""
    _, a, b, c, d = row
    plan = plan_windows(t, *row)
    block = V[plan.r0:plan.r0 + plan.nrows]
    if plan.method == "split":
        profile = range_min_split(block, plan.q_lo, plan.q_hi, plan.splits)  # (Q, m) sampled inner minima
    else:
        profile = range_min_sparse(block, plan.q_lo, plan.q_hi, plan.q_level)
    i0, i1 = (int(x) for x in window_indices(t, a, b))
    t1 = t[i0:i1]
    done = np.zeros(profile.shape, bool)
    when = np.full(profile.shape, np.nan)
    cols = np.arange(profile.shape[1])
    need = np.zeros(profile.shape, bool)  # first the (earliest) t1 attaining the sampled max
    need[first_equal(profile, np.max(profile, axis=0)), cols] = True
    passes = 0
    while need.any() and passes < max_outer:
        qs, ms = np.nonzero(need)
        for lo in range(0, qs.size, pairs):  # (t1, agent) pairs as columns, a bounded number at a time
            q, m = qs[lo:lo + pairs], ms[lo:lo + pairs]
            r, at = refine(members[m], t1[q] + c, t1[q] + d, np.ones(q.size), profile[q, m])
            profile[q, m], when[q, m], done[q, m] = r, at, True
        passes += 1
        # then any t1 whose sampled minimum beats the refined max by the tolerance (could decide)
        best = np.max(np.where(done, profile, -np.inf), axis=0)
        need = ~done & (profile >= best + tolerance)
    best = np.where(done, profile, -np.inf)
    q = first_equal(best, np.max(best, axis=0))
    return profile[q, cols], when[q, cols], not need.any()


def _refine_windows(t, V, agents, lo, hi, sign, best, signal, tolerance, max_rounds, first_split, max_extrema):
    """The extrema of each column of ``V`` in its window ``[lo, hi]`` (minima where ``sign`` is
    +1, maxima where -1), ``best`` the sampled one, refined (module docstring); ``agents``
    the columns' agent indices for ``signal``. Returns ``(value, time, rounds, points,
    converged)``; time is nan for a column with no extremum (a nan in its window)."""
    min_width = 1e-9 * max(1.0, abs(float(t[-1])))
    r0 = int(np.searchsorted(t, np.min(lo - window_tolerance(lo)), side="left"))  # only the rows some window reads
    r1 = int(np.searchsorted(t, np.max(hi + window_tolerance(hi)), side="right"))
    t, V = t[r0:r1], V[r0:r1]
    K, S = V.shape
    inside = (t[:, None] >= lo - window_tolerance(lo)) & (t[:, None] <= hi + window_tolerance(hi))
    U = V * sign  # minimise U, inside the windows
    pair = inside[1:] & inside[:-1]
    rise = U[1:] - U[:-1]
    with np.errstate(invalid="ignore"):
        band = np.maximum(tolerance, np.max(np.abs(rise, where=pair, out=np.zeros_like(rise)), axis=0, initial=0.0))
        local = inside & (U <= best * sign + band)
        local[1:] &= (rise <= 0) | ~pair  # not above the sample before it (in the window)
        local[:-1] &= (rise >= 0) | ~pair  # nor above the one after it
    k, j = np.nonzero(local)  # the candidates; then the max_extrema lowest of each column
    order = np.lexsort((U[k, j], j))
    k, j = k[order], j[order]
    start = np.searchsorted(j, np.arange(S))
    keep = np.arange(j.size) - start[j] < max_extrema
    k, j = k[keep], j[keep]  # bracket: sample k of column j
    kl = np.where((k > 0) & inside[np.maximum(k - 1, 0), j], k - 1, k)
    kr = np.where((k < K - 1) & inside[np.minimum(k + 1, K - 1), j], k + 1, k)
    tl, tm, tr = t[kl], t[k], t[kr]
    ul, um, ur = U[kl, j], U[k, j], U[kr, j]
    active = np.ones(k.size, bool)
    rounds = points = 0
    while active.any() and rounds < max_rounds:
        pieces = first_split if rounds == 0 else 2
        act = np.flatnonzero(active)
        T, W, n = _split(tl[act], tm[act], tr[act], ul[act], um[act], ur[act], pieces, min_width)
        fresh = np.isnan(W)  # the points to read
        times, where = np.unique(T[fresh], return_inverse=True)
        if times.size:
            used = np.unique(j[act])
            rho = signal(times, agents[used])  # (P, S_used)
            col = np.broadcast_to(np.searchsorted(used, j[act])[:, None], T.shape)[fresh]
            W[fresh] = rho[where, col] * np.broadcast_to(sign[j[act]][:, None], T.shape)[fresh]
            points += times.size
        W = np.where(np.isnan(W), np.inf, W)  # copies of the middle point and nan reads: never chosen
        rows = np.arange(act.size)
        top = np.argmin(W, axis=1)
        il, ir = _neighbours(W, top)
        gain = um[act] - W[rows, top]
        tl[act], tm[act], tr[act] = T[rows, il], T[rows, top], T[rows, ir]
        ul[act], um[act], ur[act] = W[rows, il], W[rows, top], W[rows, ir]
        left, right = _dip_bound(T, W, tl[act], tm[act], tr[act], ul[act], um[act], ur[act])
        active[act] = (tr[act] - tl[act] > min_width) & ((gain >= tolerance) | (np.maximum(left, right) >= tolerance))
        rounds += 1
    out_u, out_t = np.full(S, np.inf), np.full(S, np.nan)
    order = np.lexsort((tm, um, j))  # the best bracket of each column (earliest on a tie)
    first = order[np.r_[True, j[order][1:] != j[order][:-1]]] if order.size else order
    out_u[j[first]], out_t[j[first]] = um[first], tm[first]
    return out_u * sign, out_t, rounds, points, not active.any()


def _split(tl, tm, tr, ul, um, ur, pieces, min_width):
    """A round's points of brackets ``(B,)``: ``(T, W, n)``, ``T`` (B, 2 pieces + 1) the times
    ``tl .. tm .. tr`` (each side in ``pieces``), ``W`` their known values (nan: to read; inf:
    a side narrower than ``min_width``, its points copies of ``tm``), ``n = pieces - 1``."""
    frac = np.arange(1, pieces) / pieces
    n = pieces - 1
    T = np.concatenate([tl[:, None], tl[:, None] + (tm - tl)[:, None] * frac, tm[:, None],
                        tm[:, None] + (tr - tm)[:, None] * frac, tr[:, None]], axis=1)
    W = np.full(T.shape, np.nan)
    W[:, 0], W[:, n + 1], W[:, -1] = ul, um, ur
    flat_left, flat_right = (tm - tl) <= min_width, (tr - tm) <= min_width
    W[flat_left, :n + 1] = np.inf
    W[flat_left, n + 1] = um[flat_left]
    W[flat_right, n + 2:] = np.inf
    return T, W, n


def _neighbours(W, top):
    """The nearest finite entries of each row of ``W`` left and right of ``top`` (``top`` itself
    when there is none)."""
    B, P = W.shape
    idx = np.broadcast_to(np.arange(P), (B, P))
    finite = np.isfinite(W)
    left = np.where(finite & (idx < top[:, None]), idx, -1).max(axis=1)
    right = np.where(finite & (idx > top[:, None]), idx, P).min(axis=1)
    return np.where(left < 0, top, left), np.where(right >= P, top, right)


def _dip_bound(T, W, tl, tm, tr, ul, um, ur):
    """How far below ``um`` the signal could dip inside ``[tl, tm]`` and ``[tm, tr]``, were it
    Lipschitz with the largest slope seen between this round's points ``L``: ``(L w - rise) / 2``
    per side (0 for an empty side)."""
    finite = np.isfinite(W)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.abs(np.diff(W, axis=1)) / np.diff(T, axis=1)
    slope = np.where(finite[:, 1:] & finite[:, :-1] & np.isfinite(slope), slope, 0.0)
    L = slope.max(axis=1, initial=0.0)
    left = np.where(tm > tl, (L * (tm - tl) - (ul - um)) / 2, 0.0)
    right = np.where(tr > tm, (L * (tr - tm) - (ur - um)) / 2, 0.0)
    return left, right
