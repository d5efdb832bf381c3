"""Benchmark of ``stlagc check`` on the rooms scenario as N grows.

Every N runs in a fresh process; ``wall s`` is the time of ``pipeline.check`` after
start-up (imports done), ``peak RSS`` the process's high-water mark. ``us/agent`` and the
growth ratio (cost per agent relative to the smallest N of the same command) show whether
families are compiled once per template: a ratio near 1 means linear cost.

Targets (issue #2): N = 1000 in at most 1 s, N = 100,000 in at most 30 s.

Usage::

    python benchmarks/bench_check.py [--sizes 1000 10000 100000] [--spec specs/rooms.yaml]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _record import write_record  # noqa: E402
from _run import ROOT, in_subprocess, peak_rss_mib  # noqa: E402


def one(spec: str, n: int) -> dict:
    from stlagc_cli import pipeline

    t0 = time.perf_counter()
    res = pipeline.check(ROOT / spec, {"N": float(n)})
    wall = time.perf_counter() - t0
    return {"N": n, "wall": wall, "ok": bool(res.ok), "agents": int(res.plan.layout.n_agents),
            "task_groups": len(res.plan.tasks), "stages": {k: round(v, 4) for k, v in res.timings.items()},
            "rss": peak_rss_mib()}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--spec", default="specs/rooms.yaml")
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args, rest = ap.parse_known_args(argv)
    if args.one:
        print(json.dumps(one(args.spec, args.sizes[0])))
        return
    rows = [in_subprocess(Path(__file__), "--spec", args.spec, "--sizes", str(n)) for n in args.sizes]
    base = rows[0]["wall"] / rows[0]["N"]
    print(f"stlagc check {args.spec}")
    print(f"{'N':>8} {'ok':>3} {'groups':>6} {'wall s':>8} {'us/agent':>9} {'growth':>7} "
          f"{'peak RSS MiB':>13}  stages (s)")
    table = []
    for r in rows:
        per = r["wall"] / r["N"]
        print(f"{r['N']:>8} {'y' if r['ok'] else 'n':>3} {r['task_groups']:>6} {r['wall']:>8.3f} {per * 1e6:>9.2f} "
              f"{per / base:>7.2f} {r['rss']:>13.0f}  {r['stages']}")
        table.append({"N": r["N"], "ok": "y" if r["ok"] else "n", "groups": r["task_groups"], "wall s": r["wall"],
                      "us/agent": per * 1e6, "growth": per / base, "peak RSS MiB": r["rss"], "stages (s)": r["stages"]})
    write_record("bench_check", {"sizes": table}, notes=f"stlagc check {args.spec}",
                 formats={"sizes": {"wall s": ".3f", "us/agent": ".2f", "growth": ".2f", "peak RSS MiB": ".0f"}})


if __name__ == "__main__":
    main()
