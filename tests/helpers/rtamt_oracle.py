"""Test helper: robustness at time 0 from rtamt, the established STL monitor (PyPI ``rtamt``).

How rtamt (checked against 0.4.10) is driven here
-------------------------------------------------
Discrete time (``semantics="discrete"``, the default): ``rtamt.StlDiscreteTimeOfflineSpecification()``,
``declare_var(name, 'float')`` per column, ``spec.spec = formula``, ``spec.parse()``,
``spec.evaluate({'time': [...], name: [...], ...})``, which returns ``[[time, rob], ...]``, one
entry per sample; we return the first entry's robustness.

* rtamt's discrete-time monitor works on sample *indices*: it converts every bound to a
  count of sampling periods and raises ``'The operator bound must be a multiple of the
  sampling period'`` unless the count is an integer. Bounds are parsed exactly from the
  formula text (``Fraction(Decimal('0.2'))``), but the period is taken as
  ``Fraction(period * 10**9)`` of the *float* ``period`` (ns). The ``time`` column is not
  used for the semantics at all (only for a sampling-violation counter). The default
  sampling period is 1 s (``set_sampling_period(period, unit='s', tolerance=0.1)``; units
  ``s, ms, us, ns``) and the default time unit of bounds is ``s``.
* Hence the requirement: the samples must form a **uniform grid** ``t_k = t_0 + k h`` and
  every bound must be a multiple of ``h``. A step estimated from float samples breaks
  rtamt: for ``t = np.arange(7) * 0.1`` the step is ``0.10000000000000002``, its ``ns``
  value ``100000000.00000001``, and ``always[0,0.2]`` is rejected. We therefore rewrite the
  bounds of the formula into sample counts (``round(bound / h)``, checked to be within
  1e-6 of an integer) and keep rtamt's default period of 1 s, which is exactly the
  index arithmetic rtamt itself does. ``rescale=False`` passes the formula unchanged with
  ``set_sampling_period(h, 's')`` instead.
* Finite traces: a bounded future window that runs past the last sample is *truncated*
  (``always`` pads with ``+inf``, ``eventually`` with ``-inf``), i.e. rtamt reports the
  min/max of the observed part, whereas ``stlagc_cli.monitor.temporal_robustness`` reports an error. Callers
  must sample up to the formula's horizon.
* ``evaluate`` needs at least 2 samples (with one it fails with ``UnboundLocalError``
  on ``duration``), and it mutates the lists it is given for some operators
  (``sample += [inf] * n``), so we pass fresh Python lists, never numpy arrays (``+=`` on an
  array would add element-wise).
* ``pastify()`` / ``set_sampling_period`` on the online monitors are not needed offline.

Dense time (``semantics="dense"``): ``rtamt.StlDenseTimeOfflineSpecification()``; each
column is passed as ``[name, [[t_k, x_k], ...]]`` positional arguments of ``evaluate``, which
returns the output signal as ``[[time, rob], ...]`` change points. rtamt's dense-time
monitor interprets a sampled signal as **piecewise constant** (``x(t) = x_k`` on
``[t_k, t_{k+1})``, the last value held forever), with bounds in the spec's time unit (s)
and no sampling period. On such signals the discrete-time sample semantics and rtamt's
dense semantics coincide for ``G[a,b]`` and ``F[a,b]`` whenever ``a`` and ``b`` are sample
times (any grid), and for ``F[a,b]G[c,d]`` on uniform grids with all bounds multiples of
the step; in general (a non-uniform grid for ``F G``) the dense value can be larger.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np

_BOUNDS = re.compile(
    r"\[\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([,:])\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*\]"
)


def uniform_step(t: np.ndarray, rtol: float = 1e-9) -> float:
    """The step ``h`` of a uniform grid ``t`` (K >= 2), or ``ValueError``."""
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise ValueError("rtamt needs at least 2 samples")
    h = (t[-1] - t[0]) / (t.size - 1)
    if not np.allclose(np.diff(t), h, rtol=rtol, atol=rtol * max(1.0, abs(t[-1]))):
        raise ValueError("rtamt's discrete-time monitor needs a uniform grid")
    return float(h)


def rescale_bounds(formula: str, h: float, tol: float = 1e-6) -> str:
    """Rewrite every interval ``[a,b]`` of ``formula`` into sample counts ``[a/h, b/h]``."""

    def sub(m: re.Match) -> str:
        out = []
        for s in (m.group(1), m.group(3)):
            n = float(s) / h
            if abs(n - round(n)) > tol:
                raise ValueError(f"bound {s} is not a multiple of the sampling period {h}")
            out.append(str(int(round(n))))
        return f"[{out[0]}{m.group(2)}{out[1]}]"

    return _BOUNDS.sub(sub, formula)


def rtamt_robustness(
    t: np.ndarray,
    value_columns: Mapping[str, np.ndarray],
    formula: str,
    *,
    semantics: str = "discrete",
    rescale: bool = True,
) -> float:
    """Robustness of ``formula`` at the first sample, computed by rtamt.

    Parameters
    ----------
    t : np.ndarray, shape (K,)
        Sample times (unit: the formula's bounds' unit, seconds for rtamt). Uniform for
        ``semantics="discrete"``; any strictly increasing times for ``"dense"``.
    value_columns : mapping str -> np.ndarray, shape (K,)
        The raw signals, one per variable of ``formula``.
    formula : str
        rtamt STL, e.g. ``'eventually[0,2] always[1,3] ((x1 >= 0.5) and (x2 <= 1.0))'``.
    semantics : {"discrete", "dense"}
        rtamt's discrete-time or dense-time offline monitor.
    rescale : bool
        Discrete time only: rewrite bounds into sample counts (default) instead of
        ``set_sampling_period(h)``; see the module docstring.

    Returns
    -------
    float
        rtamt's robustness at ``t[0]``.
    """
    import rtamt

    t = np.asarray(t, dtype=np.float64)
    cols = {k: [float(x) for x in np.asarray(v, dtype=np.float64)] for k, v in value_columns.items()}
    for k, v in cols.items():
        if len(v) != t.size:
            raise ValueError(f"column {k!r} has {len(v)} samples, t has {t.size}")
    if semantics == "discrete":
        h = uniform_step(t)
        spec = rtamt.StlDiscreteTimeOfflineSpecification()
        for k in cols:
            spec.declare_var(k, "float")
        if rescale:
            spec.spec = rescale_bounds(formula, h)
        else:
            spec.spec = formula
            spec.set_sampling_period(h, "s", 0.1)
        spec.parse()
        data = {"time": [float(x) for x in t]}
        data.update(cols)
        out = spec.evaluate(data)
        return float(out[0][1])
    if semantics == "dense":
        spec = rtamt.StlDenseTimeOfflineSpecification()
        for k in cols:
            spec.declare_var(k, "float")
        spec.spec = formula
        spec.parse()
        args = [[k, [[float(tk), xk] for tk, xk in zip(t, v)]] for k, v in cols.items()]
        out = spec.evaluate(*args)
        if not out or abs(out[0][0] - t[0]) > 1e-12:
            raise RuntimeError(f"rtamt dense-time output does not start at t[0]: {out[:2]}")
        return float(out[0][1])
    raise ValueError(f"semantics must be 'discrete' or 'dense', got {semantics!r}")


# ---------------------------------------------------------------------------------------
# Translating a compiled task into an rtamt formula over raw state columns
#
# The translation is the library's own exporter (``stlagc export --to rtamt``,
# ``stlagc_cli.outputs.export``): it walks the task's *parsed* AST (``TaskGroup.phi``), not
# the compiler's lowered expressions, and resolves state references itself, so rtamt
# recomputes the predicates, the conjunctions (exact ``min``) and the temporal operators
# from the raw states, and a test that compares rtamt's number with our monitor's checks
# the export and the monitor at once.


def task_formula(plan, task, member_id: int) -> tuple[str, dict[str, int]]:
    """rtamt formula of agent ``member_id``'s task, and its variables' state columns."""
    from stlagc_cli.outputs.export import rtamt_task

    exported = rtamt_task(plan, task, member_id)
    return exported.formula, exported.signals


def plan_robustness(plan, t: np.ndarray, x: np.ndarray, agent_ids=None, **kw) -> dict[int, float]:
    """rtamt robustness at time 0 of every agent's task (``agent_ids`` to restrict), from states ``x`` (K, n)."""
    out = {}
    for task in plan.tasks:
        if task.phi is None:
            continue
        for member in task.ids:
            member = int(member)
            if agent_ids is not None and member not in agent_ids:
                continue
            formula, columns = task_formula(plan, task, member)
            out[member] = rtamt_robustness(t, {k: x[:, c] for k, c in columns.items()}, formula, **kw)
    return out
