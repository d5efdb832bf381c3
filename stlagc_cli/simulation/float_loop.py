"""The closed loop of a small team on Python floats, bit for bit ``ClosedLoop.__call__``.

Why: for the five robots of Sec. V-B every array of the vector field has a handful of
elements, so numpy's per-call overhead (about 1 us a call, some 60 calls per evaluation
besides the tasks) is most of the cost of a right-hand side, and a stiff run evaluates
it ~4,300 times. This module evaluates one state entirely on floats, in the order
:func:`stlagc_cli.simulation.kernel.vector_field` computes it:

1. ``h``: the coupling batches in order; inside a batch the members' values are summed
   per row from 0 in member order (what ``np.bincount`` does), then added to ``h``; a
   vector term lowered one component at a time is evaluated once (``shared_vectors``);
2. per family, ``x_dot += f`` and ``G = g(x_i)`` (the models' ``f_floats``/``g_floats``);
3. ``u = -g^T sum_j J_j eps_j drho_j/dx`` (eq. ``controller``): the weighted gradient of
   :mod:`stlagc_cli.expr.floats`, then :func:`~stlagc_cli.simulation.kernel.transpose_apply`'s sums,
   left to right; the optional saturation;
4. ``x_dot += g u`` (:func:`~stlagc_cli.simulation.kernel.apply`'s sums).

Every operation is an IEEE ``+ - * /`` or a numpy ufunc on a float, so the result equals
the numpy path's (tested bitwise); a scenario this module cannot mirror (a model without
float forms, per-member constants in a coupling term) keeps the numpy path.
"""

from __future__ import annotations

import functools

import numpy as np

from ..expr import floats as scalar
from ..expr.float_codegen import value_function


class FloatLoop:
    """``x_dot`` of one state on floats; build with :meth:`build` (None when unsupported)."""

    def __init__(self, loop, couplings, families):
        self.loop = loop
        self.couplings = couplings  # [(rows, getters per member, literal, shared key, component)]
        self.families = families  # [(model, x_offset, count, n_state, n_input)]

    @classmethod
    def build(cls, loop) -> FloatLoop | None:
        if loop.float_groups is None or not (loop.saturation is None or isinstance(loop.saturation, tuple)):
            return None  # the families' input limits (kernel.InputLimits) stay on the numpy path
        couplings = []
        for k, batch in enumerate(loop.couplings):
            shared = loop.shared_vectors.get(k)
            node = batch.node if shared is None else shared[1]
            literal = scalar.prepare_node(node, batch.cols)
            if literal is None or any(c.ndim == 2 and c.shape[1] < 2 for c in batch.cols):
                return None
            literal = value_function(literal) or functools.partial(scalar.value, literal)  # written out if it can be
            members = len(batch.rows)
            getters = [tuple(scalar.getter(c[m]) for c in batch.cols) for m in range(members)]
            key, r = (None, None) if shared is None else (shared[0], shared[2])
            couplings.append(([int(v) for v in batch.rows], getters, literal, key, r))
        families = []
        for fam in loop.plan.families:
            model = fam.model
            if not (hasattr(model, "f_floats") and hasattr(model, "g_floats")):
                return None
            L = fam.layout
            families.append((model, L.x_offset, L.count, L.n_state, L.n_input))
        return cls(loop, couplings, families)

    def coupling(self, xs: list[float]) -> list[float]:
        h = [0.0] * len(xs)
        vectors: dict[int, list] = {}
        for rows, getters, literal, key, r in self.couplings:
            if key is None:
                values = [literal([get(xs) for get in g]) for g in getters]
            else:
                if key not in vectors:
                    vectors[key] = [literal([get(xs) for get in g]) for g in getters]
                values = [v[r] for v in vectors[key]]
            local: dict[int, float] = {}
            for row, v in zip(rows, values):
                local[row] = local.get(row, 0.0) + v
            for row, v in local.items():
                h[row] += v
        return h

    def drift(self, xs: list[float]) -> tuple[list[float], list[list]]:
        """``(f + h, G)`` of one state: ``kernel.drift`` on floats (``G`` per family, member)."""
        out = self.coupling(xs)
        blocks = []
        for model, off, count, n, _ in self.families:
            Gs = []
            for m in range(count):
                base = off + m * n
                state = xs[base:base + n]
                for i, fi in enumerate(model.f_floats(m, state)):
                    out[base + i] += fi
                Gs.append(model.g_floats(m, state))
            blocks.append(Gs)
        return out, blocks

    def gains(self, xs: list[float]) -> list[list]:
        """``G`` per family, member (what :meth:`drift` returns beside the drift)."""
        return [[model.g_floats(m, xs[off + m * n:off + (m + 1) * n]) for m in range(count)]
                for model, off, count, n, _ in self.families]

    def inputs(self, xs: list[float], t: float, blocks: list[list]) -> list[list]:
        """``u`` per family, member (eq. ``controller``, ``kernel.family_inputs``'s sums, left
        to right), from this loop's weighted gradient and ``G`` blocks."""
        grad = self.loop.weighted_gradient_list(xs, t)
        sat = self.loop.saturation
        us = []
        for (_, off, _, n, k_in), Gs in zip(self.families, blocks):
            fam_u = []
            for m, G in enumerate(Gs):
                g = grad[off + m * n:off + (m + 1) * n]
                # The omnidirectional robot spelled out: the general loop computes the same sums.
                if n == 3 and k_in == 3 and sat is None:
                    g0, g1, g2 = g
                    fam_u.append([-(a * g0 + b * g1 + c * g2) for a, b, c in zip(*G)])
                    continue
                u = []
                for k in range(k_in):
                    acc = G[0][k] * g[0]
                    for i in range(1, n):
                        acc = acc + G[i][k] * g[i]
                    v = -acc
                    if sat is not None:
                        v = scalar.clip(v, sat[0], sat[1])
                    u.append(v)
                fam_u.append(u)
            us.append(fam_u)
        return us

    def add_input(self, out: list[float], blocks: list[list], us: list[list]) -> list[float]:
        """``out + g u`` (``kernel.add_input``'s sums, left to right), in place."""
        for (_, off, _, n, k_in), Gs, fam_u in zip(self.families, blocks, us):
            for m, (G, u) in enumerate(zip(Gs, fam_u)):
                base = off + m * n
                if k_in == 3:
                    u0, u1, u2 = u
                    for i, row in enumerate(G):
                        out[base + i] += row[0] * u0 + row[1] * u1 + row[2] * u2
                    continue
                for i in range(n):
                    if k_in == 0:
                        out[base + i] += 0.0
                        continue
                    row = G[i]
                    acc = row[0] * u[0]
                    for k in range(1, k_in):
                        acc = acc + row[k] * u[k]
                    out[base + i] += acc
        return out

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        xs = x.tolist()
        out, blocks = self.drift(xs)
        return np.array(self.add_input(out, blocks, self.inputs(xs, t, blocks)))

    def deployed(self, plant: FloatLoop, t: float, x: np.ndarray) -> list[float]:
        """``f_p + g_p u + h_p`` with ``u`` this loop's controller (``plant`` the plant's
        loop): ``DeployedLoop``'s vector field on floats, as ``plant.open_loop(x,
        controller.inputs(x, t))`` computes it."""
        xs = x.tolist()
        us = self.inputs(xs, t, self.gains(xs))
        out, blocks = plant.drift(xs)
        return plant.add_input(out, blocks, us)
