"""The closed loop's Jacobian sparsity (from the graphs) and a graph-coloured finite difference.

DESIGN.md measured that scipy's own sparse finite differences spend most of a large run
in Python-level bookkeeping. We build the pattern once from what the compiler knows:

* an agent's rows depend on its own block (f, g and its input);
* on the columns its coupling terms read (h_i);
* on every column read by a task that reads the agent (``d rho_j/d x_i`` and ``eps_j``).

Columns that share no row get one colour (greedy colouring of the column intersection
graph); a Jacobian then costs one right-hand side per colour, about 5 for a ring of
rooms whatever N is, and its values are scattered with one fancy-indexing pass.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..compiler.plan import Plan


def sparsity(plan: Plan) -> sp.csr_matrix:
    """Boolean ``(n, n)`` pattern of ``d x_dot / d x``."""
    L = plan.layout
    n, A = L.n_state, L.n_agents
    col_agent = L.column_agents()
    P = sp.csr_matrix((np.ones(n), (col_agent, np.arange(n))), shape=(A, n))  # agent -> its columns
    rows, cols = [], []
    for t in plan.tasks:
        for c in t.cols:
            c2 = c if c.ndim == 2 else c[:, None]
            rows.append(np.repeat(t.agents, c2.shape[1]))
            cols.append(c2.ravel())
    n_inst = sum(t.size for t in plan.tasks)
    if rows:
        inst = np.concatenate([np.repeat(np.arange(t.size) + off, c.shape[1] if c.ndim == 2 else 1)
                               for off, t in zip(np.cumsum([0] + [t.size for t in plan.tasks])[:-1], plan.tasks)
                               for c in t.cols])
        T = sp.csr_matrix((np.ones(len(inst)), (inst, np.concatenate(cols))), shape=(n_inst, n))
        # agent a is read by task instance j  <=>  (T P^T)[j, a] != 0
        reads = (T @ P.T).T.tocsr()  # (A, n_inst)
        reads.data[:] = 1.0
        dep = reads @ T  # (A, n): columns of every task that reads agent a
    else:
        dep = sp.csr_matrix((A, n))
    crow, ccol = [], []
    for fam in plan.families:
        for term in fam.coupling:
            for c in term.cols:
                c2 = c if c.ndim == 2 else c[:, None]
                crow.append(np.repeat(term.agents, c2.shape[1]))
                ccol.append(c2.ravel())
    if crow:
        dep = dep + sp.csr_matrix((np.ones(sum(len(r) for r in crow)), (np.concatenate(crow), np.concatenate(ccol))),
                                  shape=(A, n))
    dep = dep + P
    dep.data[:] = 1.0
    S = (P.T @ dep).tocsr()  # expand agent rows to state rows
    S.data[:] = 1.0
    S.eliminate_zeros()
    return S


def colour_columns(S: sp.csr_matrix) -> np.ndarray:
    """Greedy colouring: columns sharing a row get different colours. ``(n,)`` int array."""
    n = S.shape[1]
    Sc = S.tocsc()
    colour = np.full(n, -1, np.int64)
    # A column's conflicts are the columns of the rows it appears in.
    indptr_c, rows_c = Sc.indptr, Sc.indices
    indptr_r, cols_r = S.indptr, S.indices
    for c in range(n):
        rr = rows_c[indptr_c[c]:indptr_c[c + 1]]
        if rr.size == 1:
            neigh = cols_r[indptr_r[rr[0]]:indptr_r[rr[0] + 1]]
        else:
            neigh = np.concatenate([cols_r[indptr_r[r]:indptr_r[r + 1]] for r in rr]) if rr.size else rr
        used = colour[neigh]
        used = used[used >= 0]
        if used.size == 0:
            colour[c] = 0
            continue
        taken = np.zeros(used.max() + 2, bool)
        taken[used] = True
        colour[c] = int(np.argmin(taken))
    return colour


class ColouredJacobian:
    """Finite-difference Jacobian of ``fun(t, x)`` on the pattern ``(rows, cols)`` of ``shape``,
    one evaluation per colour (``colour``: one per column). Build it from a pattern with
    :meth:`of_pattern`; self-contained: ``stlagc compile --emit`` copies it with the pattern
    and colouring baked in."""

    def __init__(self, fun, rows, cols, colour, shape, dense=False, batched=False):
        self.fun = fun
        self.dense = dense  # LSODA wants a dense array
        self.rows, self.cols, self.colour = rows, cols, colour
        self.n_colours = int(colour.max()) + 1 if colour.size else 0
        self.shape = shape
        self.batched = bool(batched)
        self.evaluations = 0

    @classmethod
    def of_pattern(cls, fun, S: sp.csr_matrix, dense: bool = False, batched: bool | None = None):
        """The Jacobian on the pattern ``S``, its columns coloured greedily.

        All perturbed states go in one call of ``fun`` (which must accept ``(B, n)``) when the
        batch is small (``batched`` None: up to :data:`BATCH_LIMIT`): for a team of a few
        agents numpy's per-call overhead, not the arithmetic, is the cost, so the whole
        Jacobian then costs about one evaluation."""
        coo = S.tocoo()
        colour = colour_columns(S)
        n_colours = int(colour.max()) + 1 if colour.size else 0
        if batched is None:
            batched = S.shape[0] * (n_colours + 1) <= BATCH_LIMIT
        return cls(fun, coo.row.astype(np.int64), coo.col.astype(np.int64), colour, S.shape, dense, batched)

    def __call__(self, t, x):
        self.evaluations += 1
        return coloured_difference(self.fun, t, x, self.colour, self.n_colours, self.rows, self.cols, self.shape,
                                   self.dense, self.batched)


#: largest ``n * (colours + 1)`` for which the Jacobian's states are evaluated as one batch
BATCH_LIMIT = 20_000

#: up to this many states the Jacobian is handed to the solver as a dense array: for a team
#: of a few agents scipy's sparse matrix arithmetic and SuperLU cost more than dense LAPACK
#: (measured on the five robots: 5 % of the run); beyond it, sparse LU keeps memory at O(nnz).
DENSE_LIMIT = 64


def dense_jacobian(solver: str, n: int) -> bool:
    """Whether the coloured Jacobian is returned dense (LSODA always wants it dense)."""
    return solver == "LSODA" or n <= DENSE_LIMIT


def coloured_difference(fun, t, x, colour, n_colours, rows, cols, shape, dense=False, batched=False):
    """Forward differences of ``fun(t, x)``, one perturbed state per colour (all in one call
    of ``fun`` on a ``(colours + 1, n)`` batch when ``batched``), values scattered to the
    pattern ``(rows, cols)``. Self-contained: ``stlagc compile --emit`` copies it."""
    h = np.sqrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x))
    h = (x + h) - x  # exactly representable steps, so (x + h) - x == h
    steps = np.where(colour[None, :] == np.arange(n_colours)[:, None], h[None, :], 0.0)
    if batched:
        F = fun(t, np.vstack([x[None, :], x[None, :] + steps]))
        f0, diffs = F[0], F[1:] - F[0]
    else:
        f0 = fun(t, x)
        diffs = np.empty((n_colours, len(x)))
        for k in range(n_colours):
            diffs[k] = fun(t, x + steps[k]) - f0
    vals = diffs[colour[cols], rows] / h[cols]
    if dense:  # each (row, col) of the pattern appears once: plain assignment
        J = np.zeros(shape)
        J[rows, cols] = vals
        return J
    return sp.csc_matrix((vals, (rows, cols)), shape=shape)
