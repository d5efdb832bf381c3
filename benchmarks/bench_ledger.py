"""What the hypotheses ledger costs (``stlagc_cli.outputs.ledger``, issue 22).

For each scenario, in one process and after ``check``: one ``simulate``, then
``hypotheses_ledger`` on its result (best of ``--repeat``), the ledger's time as a ratio of
the simulation's. The ledger reads every sample once (inputs, ``g``'s measure, the own
gradient of every task, the ill-posed tasks' states), so its cost grows with samples x
agents like the verdict's, not with the solver's steps; CPU time with ``--cpu`` (a shared
machine's wall clock varies by more than the share measured).

Usage::

    python benchmarks/bench_ledger.py [--repeat 3] [--cpu] [--large]

``--large`` adds the rooms at N = 10^5.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _record import write_record  # noqa: E402
from stlagc_cli.outputs.ledger import hypotheses_ledger  # noqa: E402
from stlagc_cli.pipeline import check  # noqa: E402
from stlagc_cli.simulation.integrate import simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = [("example1", "specs/example1.yaml", {}), ("robots", "specs/robots.yaml", {}),
             ("rooms N=1000", "specs/rooms.yaml", {"N": 1000}),
             ("rooms N=1000, valve in [0, 1]", "valve", {"N": 1000})]
LARGE = [("rooms N=100000", "specs/rooms.yaml", {"N": 100000})]


def _valve() -> Path:
    """specs/rooms.yaml with the valve limited to [0, 1] (the paper's range), as tests/test_inputs.py builds it."""
    text = (ROOT / "specs" / "rooms.yaml").read_text(encoding="utf-8")
    marker = "    dynamics: {model: thermal_room}"
    j = text.index("\n", text.index(marker)) + 1
    path = Path(tempfile.mkdtemp()) / "rooms_valve.yaml"
    path.write_text(text[:j] + "    inputs: {lower: [0], upper: [1]}\n" + text[j:], encoding="utf-8")
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cpu", action="store_true", help="CPU time of the process instead of the wall clock")
    ap.add_argument("--large", action="store_true", help="also the rooms at N = 10^5")
    args = ap.parse_args(argv)
    clock = time.process_time if args.cpu else time.perf_counter
    print(f"{'scenario':<32} {'simulate s':>11} {'ledger s':>9} {'ratio':>7}  covered  failed")
    table = []
    for name, spec, sets in SCENARIOS + (LARGE if args.large else []):
        result = check(_valve() if spec == "valve" else ROOT / spec, {k: float(v) for k, v in sets.items()} or None)
        t0 = clock()
        sim = simulate(result.plan, result.funnels)
        t_sim = clock() - t0
        best = float("inf")
        for _ in range(args.repeat):
            t0 = clock()
            ledger = hypotheses_ledger(result, sim)
            best = min(best, clock() - t0)
        failed = ",".join(f.code for f in ledger.failed) or "-"
        print(f"{name:<32} {t_sim:>11.3f} {best:>9.4f} {best / t_sim:>7.3f}  {str(ledger.covered):<7}  {failed}")
        table.append({"scenario": name, "simulate s": t_sim, "ledger s": best, "ratio": best / t_sim,
                      "covered": str(ledger.covered), "failed": failed})
    write_record("bench_ledger", {"scenarios": table}, notes=("CPU" if args.cpu else "wall") + " time, ledger best of "
                 f"{args.repeat}", formats={"scenarios": {"simulate s": ".3f", "ledger s": ".4f", "ratio": ".3f"}})
    return 0


if __name__ == "__main__":
    sys.exit(main())
