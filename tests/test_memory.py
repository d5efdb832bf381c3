"""Memory stays flat across runs in one process (issue 8 item 5).

A sweep calls check + simulate thousands of times in one process. No cache may then keep
an old plan alive: the lowered expression nodes (the tape of ``expr.lowered.tape_of`` and
the constness of every node live on the nodes themselves) must die with their plan. The
1000-run loop with RSS figures is ``benchmarks/bench_memory_loop.py``.
"""

from __future__ import annotations

import gc
import pickle
import types
from pathlib import Path

import numpy as np

from stlagc_cli.expr import lowered as exprs
from stlagc_cli.expr.lowered import Const, Leaf, Op
from stlagc_cli.pipeline import check
from stlagc_cli.simulation import integrate

ROOT = Path(__file__).resolve().parents[1]


def _check_and_simulate() -> None:
    res = check(ROOT / "specs" / "example1.yaml")
    assert res.ok
    options = res.plan.options.simulation.model_copy(update={"horizon": 1.0})
    run = integrate.simulate(res.plan, res.funnels, options=options)
    assert run.stats.steps > 0


def _ours(o) -> bool:
    """An instance of a package class, or a function the package generated (``<stlagc ...>``)."""
    if isinstance(o, types.FunctionType):
        return o.__code__.co_filename.startswith("<stlagc")
    module = type(o).__dict__.get("__module__") or getattr(type(o), "__module__", "")
    return isinstance(module, str) and module.startswith("stlagc_cli")


def _live() -> tuple[int, int]:
    """(lowered nodes alive, the package's objects alive), after a full collection. Only the
    package's own objects are counted: under pytest-xdist an earlier test file's threads
    (a Dask client's event loop, say) may allocate meanwhile."""
    gc.collect()
    objects = gc.get_objects()
    return sum(1 for o in objects if isinstance(o, (Op, Leaf, Const))), sum(1 for o in objects if _ours(o))


def test_check_and_simulate_in_a_loop_keeps_no_plan_alive():
    for _ in range(2):  # warm-up: lazily built parsers, compiled operator templates, imports
        _check_and_simulate()
    nodes_before, objects_before = _live()
    for _ in range(5):
        _check_and_simulate()
    nodes_after, objects_after = _live()
    # each run builds ~60 nodes: any that survive their run mean a cache holds the plans
    assert nodes_after == nodes_before, (nodes_before, nodes_after)
    assert objects_after == objects_before, (objects_before, objects_after)


def test_the_tape_lives_on_its_root_and_stays_out_of_pickles():
    x = Leaf(0, 1)
    root = Op("add", (Op("mul", (x, Const(2.0))), Op("sin", (x,))))
    leaves = [np.array([0.25, -1.0])]
    value = exprs.evaluate_taped(root, leaves)
    assert "_tape" in root.__dict__
    copy = pickle.loads(pickle.dumps(root))
    assert "_tape" not in copy.__dict__
    assert not copy.constant and copy.rules[0].name == "add"
    np.testing.assert_array_equal(exprs.evaluate_taped(copy, leaves), value)
    np.testing.assert_array_equal(value, 2.0 * leaves[0] + np.sin(leaves[0]))
