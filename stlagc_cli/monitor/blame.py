"""Monitoring the assume-guarantee contracts on a sampled run, and blame for the first one broken.

Agent ``i``'s guarantee ``G_i`` is its funnel (eq. ``goalineq``); its assumption ``A_i^a`` is
that every adversarial neighbour ``j`` (whose state enters ``h_i``) keeps ``G_j``
(``stlagc_cli.analysis.contracts``). On the samples ``t_k``:

* ``broken[i]`` is the first sample time at which ``G_i`` fails (``inf`` if never);
* ``assumption_broken[i] = min_{j in N_i^a} broken[j]``;
* when ``G_i`` fails, either its assumption had already failed
  (``assumption_broken[i] <= broken[i]``: the first neighbour to leave its funnel is blamed)
  or it had not (the agent broke its contract itself: Theorem ``theorem`` says this cannot
  happen while its own hypotheses hold, so one of them, an input limit, a disturbance, a
  model error, failed at that agent);
* the chain of a violation follows the blamed neighbours back to an agent that broke its
  own contract.

Like the rest of ``monitor/`` this module reads arrays only, nothing of the controller.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def first_broken(t: np.ndarray, inside: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
    """First sample time of every column of ``inside`` that is False; ``inf`` where none is.

    Parameters
    ----------
    t : np.ndarray, shape (K,)
        Sample times.
    inside : np.ndarray of bool, shape (K, A)
        Whether agent a's guarantee holds at sample k.
    start : np.ndarray, shape (A,), optional
        A running result from earlier chunks (for a run processed in chunks of samples).
    """
    out = np.full(inside.shape[1], np.inf) if start is None else start.copy()
    bad = ~inside
    any_bad = bad.any(axis=0)
    first = np.argmax(bad, axis=0)
    hit = any_bad & ~np.isfinite(out)
    out[hit] = t[first[hit]]
    return out


def first_exits(t: np.ndarray, rho: np.ndarray, lower: np.ndarray, upper: np.ndarray, watched: np.ndarray,
                start: np.ndarray | None = None) -> np.ndarray:
    """First sample time at which each watched agent is outside its funnel, ``(A,)`` (``inf``: never).

    Parameters
    ----------
    t : np.ndarray, shape (K,)
    rho, lower, upper : np.ndarray, shape (K, A)
        The smooth robustness and the funnel's bounds; the guarantee holds while
        ``lower < rho < upper`` (eq. ``goalineq``).
    watched : np.ndarray of bool, shape (A,)
        Agents with a funnel (the others never fail).
    start : np.ndarray, shape (A,), optional
        Exit times already known (e.g. located by the integrator); kept where finite.

    Processed in blocks of samples, about 4 M booleans at a time, whatever ``A`` is.
    """
    out = np.full(rho.shape[1], np.inf) if start is None else np.asarray(start, float).copy()
    step = max(1, (1 << 22) // max(1, rho.shape[1]))
    for lo in range(0, len(t), step):
        s = slice(lo, lo + step)
        with np.errstate(invalid="ignore"):
            inside = (lower[s] < rho[s]) & (rho[s] < upper[s])
        inside |= ~watched
        out = first_broken(t[s], inside, out)
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class AgentCauses:
    """Each agent's earliest failed hypothesis on the run (from the ledger).

    code : (A,) object array of str, "" where none; t_first : (A,) float, inf where none;
    label : (A,) object array of str, a short human phrase for the code ("input limit",
    "disturbance", ...), "" where none.
    """

    code: np.ndarray
    t_first: np.ndarray
    label: np.ndarray

    @classmethod
    def none(cls, n_agents: int) -> "AgentCauses":
        return cls(np.full(n_agents, "", object), np.full(n_agents, np.inf), np.full(n_agents, "", object))


@dataclasses.dataclass(frozen=True, eq=False)
class Blame:
    """Who broke which contract first.

    Attributes
    ----------
    broken : np.ndarray, shape (A,)
        First time agent a's guarantee failed (``inf``: never).
    assumption_broken : np.ndarray, shape (A,)
        First time one of a's adversarial neighbours failed (``inf``: never).
    blamed : np.ndarray of int, shape (A,)
        For an agent whose guarantee failed: the neighbour (agent index) whose earlier
        failure broke its assumption, or -1 when the agent broke its own contract; -1 also
        for agents that never failed.
    """

    broken: np.ndarray
    assumption_broken: np.ndarray
    blamed: np.ndarray

    def broke_own(self, a: int) -> bool:
        return bool(np.isfinite(self.broken[a]) and self.blamed[a] < 0)

    def chain(self, a: int) -> list[int]:
        """Agent indices from ``a`` back along the blamed neighbours to the first contract broken."""
        path, seen = [a], {a}
        while self.blamed[path[-1]] >= 0 and int(self.blamed[path[-1]]) not in seen:
            nxt = int(self.blamed[path[-1]])
            path.append(nxt)
            seen.add(nxt)
        return path


def assign_blame(broken: np.ndarray, assumes_ptr: np.ndarray, assumes: np.ndarray) -> Blame:
    """Blame every broken guarantee on the agent itself or on its first failing neighbour.

    Parameters
    ----------
    broken : np.ndarray, shape (A,)
        From :func:`first_broken`.
    assumes_ptr, assumes : np.ndarray
        CSR of the adversarial neighbours: ``assumes[assumes_ptr[a]:assumes_ptr[a+1]]``.
    """
    A = len(broken)
    counts = np.diff(assumes_ptr)
    owner = np.repeat(np.arange(A), counts)
    times = broken[assumes]
    assumption = np.full(A, np.inf)
    np.minimum.at(assumption, owner, times)
    # the neighbour that failed first (smallest time, then smallest index) for each agent
    blamed = np.full(A, -1, np.int64)
    if len(assumes):
        order = np.lexsort((assumes, times, owner))
        firsts = order[np.r_[0, np.flatnonzero(np.diff(owner[order])) + 1]]
        candidate = np.full(A, -1, np.int64)
        candidate[owner[firsts]] = assumes[firsts]
        failed = np.isfinite(broken) & (assumption <= broken)
        blamed[failed] = candidate[failed]
    return Blame(broken, assumption, blamed)
