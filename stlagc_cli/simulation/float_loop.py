"""The closed loop of a small team on Python floats, bit for bit ``ClosedLoop.__call__``.

Why: for the five robots of Sec. V-B every array of the vector field has a handful of
elements, so numpy's per-call overhead (about 1 us a call, some 60 calls per evaluation
besides the tasks) is most of the cost of a right-hand side, and a stiff run evaluates
it ~4,300 times. This module evaluates one state entirely on floats, in the order
:func:`stlagc_cli.simulation.kernel.vector_field` computes it:

1. ``h``: the coupling batches in order; inside a batch the members' values are summed
   per row from 0 in member order (what ``np.bincount`` does), then added to ``h``; a
   vector term lowered one component at a time is evaluated once (``shared_vectors``);
   all of it written out as one function (:func:`written_coupling`);
2. per family, ``x_dot += f`` and ``G = g(x_i)`` (the models' ``f_floats``/``g_floats``, or
   ``g_floats_block`` for a whole block; a model with ``ZERO_DRIFT`` adds ``0.0``);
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
from ..expr.ops import compile_own_source


class FloatLoop:
    """``x_dot`` of one state on floats; build with :meth:`build` (None when unsupported)."""

    def __init__(self, loop, couplings, families):
        self.loop = loop
        self.couplings = couplings  # [(rows, columns per member and slot, literal, shared key, component)]
        self.families = families  # [(model, x_offset, count, n_state, n_input)]
        self.coupling = written_coupling(couplings, loop.plan.layout.n_state)  # xs -> h, a list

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
            value = value_function(literal) or functools.partial(scalar.value, literal)  # written out if it can be
            columns = [tuple(c[m].tolist() if c.ndim == 2 else int(c[m]) for c in batch.cols)
                       for m in range(len(batch.rows))]
            key, r = (None, None) if shared is None else (shared[0], shared[2])
            couplings.append(([int(v) for v in batch.rows], columns, value, key, r))
        families = []
        for fam in loop.plan.families:
            model = fam.model
            if not (hasattr(model, "f_floats") and hasattr(model, "g_floats")):
                return None
            L = fam.layout
            families.append((model, L.x_offset, L.count, L.n_state, L.n_input))
        return cls(loop, couplings, families)

    def drift(self, xs: list[float]) -> tuple[list[float], list[list]]:
        """``(f + h, G)`` of one state: ``kernel.drift`` on floats (``G`` per family, member)."""
        out = self.coupling(xs)
        for model, off, count, n, _ in self.families:
            if getattr(model, "ZERO_DRIFT", False):  # f = 0: numpy still adds it (-0.0 + 0.0 is 0.0)
                out[off:off + count * n] = [v + 0.0 for v in out[off:off + count * n]]
                continue
            for m in range(count):
                base = off + m * n
                for i, fi in enumerate(model.f_floats(m, xs[base:base + n])):
                    out[base + i] += fi
        return out, self.gains(xs)

    def gains(self, xs: list[float]) -> list[list]:
        """``G`` per family, member (what :meth:`drift` returns beside the drift); a model with
        ``g_floats_block`` takes its whole block at once (one numpy call for its headings)."""
        return [model.g_floats_block(xs[off:off + count * n]) if hasattr(model, "g_floats_block") else
                [model.g_floats(m, xs[off + m * n:off + (m + 1) * n]) for m in range(count)]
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


def written_coupling(couplings, n: int):
    """``h`` of one state (a list of ``n`` floats) as one straight-line function of ``xs``.

    In the order of ``ClosedLoop.coupling``: the batches in turn; in a batch each member's
    literal on its leaves (a vector term that several batches share, one component each,
    evaluated once, by the first), each row's values summed from ``0.0`` in member order
    (``np.bincount``), then added to ``h``. The source holds only integer positions and our
    names; the literals are passed in (``expr.ops.compile_own_source``). Written out because
    the loop that interpreted this layout was 31 of a 190 us deployed right-hand side for
    the robots; the written function takes 18."""
    lines = [f"h = [0.0] * {n}"]
    vectors: set = set()
    for b, (rows, columns, _, key, r) in enumerate(couplings):
        sums: dict[int, str] = {}
        for m, (row, slots) in enumerate(zip(rows, columns)):
            leaves = ", ".join(f"xs[{c}]" if type(c) is int else "(" + "".join(f"xs[{i}], " for i in c) + ")"
                               for c in slots)
            if key is None:
                value = f"lit{b}([{leaves}])"
            else:
                if (key, m) not in vectors:
                    vectors.add((key, m))
                    lines.append(f"V{key}_{m} = lit{b}([{leaves}])")
                value = f"V{key}_{m}[{r}]"
            if row in sums:
                lines.append(f"{sums[row]} = {sums[row]} + {value}")
            else:
                sums[row] = f"s{b}_{row}"
                lines.append(f"{sums[row]} = 0.0 + {value}")
        lines += [f"h[{row}] += {name}" for row, name in sums.items()]
    lines.append("return h")
    body = "".join(f"        {line}\n" for line in lines)
    names = "".join(f"lit{b}, " for b in range(len(couplings)))
    source = f"def make({names}):\n    def coupling(xs):\n{body}    return coupling\n"
    make = compile_own_source(source, "<stlagc float coupling>", {}, "make")
    return make(*(literal for _, _, literal, _, _ in couplings))
