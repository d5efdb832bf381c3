"""The weighted gradient of a small batch: row by row on floats against the vectorised tape
interpreter (``kernel.weighted_gradient``), on the states a robots run visits.

The coloured Jacobian hands the controller ``colours + 1`` perturbed states at once (13 for
the five robots). ``ClosedLoop.weighted_gradient`` computes such a batch row by row on the
float path when it has at most ``controller.FLOAT_ROWS`` states; this script measures both
ways for several batch sizes, checks they give the same numbers bit for bit, and prints the
times and their ratio, so that the limit rests on a measurement.

    python benchmarks/bench_float_rows.py [--spec specs/robots.yaml] [--sizes 1 4 8 13 16 20 26 32]
"""

from __future__ import annotations

import argparse
import json
import sys
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _record import write_record  # noqa: E402
from _run import ROOT  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "specs" / "robots.yaml"))
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 4, 8, 13, 16, 20, 26, 32])
    ap.add_argument("--horizon", type=float, default=20.0)
    args = ap.parse_args()

    from stlagc_cli.pipeline import check
    from stlagc_cli.simulation import kernel
    from stlagc_cli.simulation.controller import FLOAT_ROWS, ClosedLoop
    from stlagc_cli.simulation.integrate import simulate

    res = check(args.spec)
    opts = res.plan.options.simulation.model_copy(update={"horizon": args.horizon})
    run = simulate(res.plan, res.funnels, options=opts)
    states, times = np.asarray(run.x), np.asarray(run.t)
    loop = ClosedLoop(res.plan, res.funnels, opts.saturation)
    if loop.float_groups is None:
        raise SystemExit(f"{args.spec}: not every task group has one member; the float rows do not apply")
    rows = []
    for B in args.sizes:
        pick = np.linspace(0, len(times) - 1, B).astype(int)
        X, t = states[pick], float(times[pick[-1]])
        vectorised = kernel.weighted_gradient(loop.groups, X, t)
        on_floats = np.array([loop.weighted_gradient_list(r, t) for r in X.tolist()])
        same = bool(np.array_equal(vectorised, on_floats))
        number = max(5, 200 // B)
        tv = min(timeit.repeat(lambda X=X, t=t: kernel.weighted_gradient(loop.groups, X, t),
                               number=number, repeat=7)) / number
        tf = min(timeit.repeat(lambda X=X, t=t: np.array([loop.weighted_gradient_list(r, t) for r in X.tolist()]),
                               number=number, repeat=7)) / number
        rows.append({"states": B, "vectorised_us": round(tv * 1e6, 1), "float_rows_us": round(tf * 1e6, 1),
                     "float_over_vectorised": round(tf / tv, 3), "same": same})
    print(json.dumps({"spec": args.spec, "groups": len(loop.groups), "float_rows_limit": FLOAT_ROWS,
                      "rows": rows}, indent=1))
    write_record("bench_float_rows", {"batches": rows}, notes=f"{args.spec}: {len(loop.groups)} task groups, "
                 f"FLOAT_ROWS = {FLOAT_ROWS}; times in us, best of 7")


if __name__ == "__main__":
    main()
