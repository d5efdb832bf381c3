"""Benchmark of `stlagc report`: size, build time and browser render time.

    python benchmarks/bench_report.py            # rooms N=1000 and N=100,000
    python benchmarks/bench_report.py --check    # exit 1 if rooms N=1000 misses its target
    python benchmarks/bench_report.py --npz      # also time trajectory.npz -> load_results
    python benchmarks/bench_report.py --results out/rooms   # also the report of a real run

Synthetic rooms-like results (``tests/conftest_report_helpers.py``): N=1000 with K=400
samples (A=1000 agents, n=1000 states) and N=100,000 with K=200. Render time is what a
person waits for: ``performance.now()`` in the page when the tables have first rendered
(navigation start to first table render, so it includes parsing, layout of the SVGs and
JSON.parse of the table data); the driver's wall time for ``get`` (until the load event)
is printed too. Target for rooms N=1000: <= 5 MB and render < 2 s.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from conftest_report_helpers import (browser_missing_reason, rooms_result, start_browser,  # noqa: E402
                                     stop_browser)
from stlagc_cli.report import build_report, load_results, write_report  # noqa: E402

TARGET_MB, TARGET_RENDER_S = 5.0, 2.0


def render_times(drv, path: Path, repeats: int) -> tuple[float, float]:
    page, wall = [], []
    for _ in range(repeats):
        drv.get("about:blank")
        drv.get_log("browser")
        t0 = time.perf_counter()
        drv.get(path.as_uri())
        for _ in range(600):
            ms = drv.execute_script("return window.stlagcReport && window.stlagcReport.firstRenderMs")
            if ms is not None:
                break
            time.sleep(0.05)
        wall.append(time.perf_counter() - t0)
        page.append(ms / 1000.0)
        errors = [e for e in drv.get_log("browser") if e["level"] == "SEVERE"]
        if errors:
            raise RuntimeError(f"console errors: {errors[:3]}")
    return statistics.median(page), statistics.median(wall)


def case(name: str, n: int, k: int, drv, tmp: Path, repeats: int, npz: bool, results: Path | None = None) -> dict:
    t0 = time.perf_counter()
    if results is None:
        check, verdict, traj = rooms_result(n, k, diag_per_agent=False)
    else:  # a real results directory of `stlagc simulate`
        check, verdict, traj = load_results(results)
        n, k = len(verdict["agents"]), len(traj["t"])
    gen = time.perf_counter() - t0
    row = {"case": name, "agents": n, "samples": k, "generate_s": gen}
    if npz:
        d = tmp / name
        d.mkdir()
        (d / "check.json").write_text(json.dumps(check))
        (d / "verdict.json").write_text(json.dumps(verdict))
        np.savez(d / "trajectory.npz", **traj)
        t0 = time.perf_counter()
        check, verdict, traj = load_results(d)
        row["load_s"] = time.perf_counter() - t0
    builds = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        html = build_report(check, verdict, traj)
        builds.append(time.perf_counter() - t0)
    row["build_s"] = statistics.median(builds)
    path = tmp / f"{name}.html"
    t0 = time.perf_counter()
    write_report(path, html)
    row["write_s"] = time.perf_counter() - t0
    row["size_mb"] = path.stat().st_size / 1e6
    if drv is not None:
        row["render_s"], row["load_wall_s"] = render_times(drv, path, repeats)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if rooms N=1000 misses the target")
    ap.add_argument("--npz", action="store_true", help="also time writing/reading trajectory.npz")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-browser", action="store_true")
    ap.add_argument("--skip-large", action="store_true", help="only rooms N=1000")
    ap.add_argument("--results", type=Path, nargs="*", default=[],
                    help="also benchmark the reports of these results directories of `stlagc simulate`")
    a = ap.parse_args(argv)
    reason = None if not a.no_browser else "--no-browser"
    reason = reason or browser_missing_reason()
    drv = None if reason else start_browser()
    if reason:
        print(f"(no render times: {reason})")
    rows = []
    try:
        with tempfile.TemporaryDirectory(prefix="bench-report-") as tmp:
            rows.append(case("rooms-1000", 1000, 400, drv, Path(tmp), a.repeats, a.npz))
            for d in a.results:
                rows.append(case(d.name, 0, 0, drv, Path(tmp), a.repeats, False, results=d))
            if not a.skip_large:
                rows.append(case("rooms-100000", 100_000, 200, drv, Path(tmp), max(1, a.repeats - 2), a.npz))
    finally:
        if drv is not None:
            stop_browser(drv)
    keys = ["case", "agents", "samples", "size_mb", "build_s", "write_s", "render_s", "load_wall_s", "load_s"]
    print(" ".join(f"{k:>12}" for k in keys))
    for r in rows:
        print(" ".join(f"{r[k]:>12.3f}" if isinstance(r.get(k), float) else f"{str(r.get(k, '-')):>12}"
                       for k in keys))
    small = rows[0]
    ok = small["size_mb"] <= TARGET_MB and small.get("render_s", 0.0) < TARGET_RENDER_S
    print(f"rooms N=1000 target (<= {TARGET_MB} MB, render < {TARGET_RENDER_S} s): {'met' if ok else 'MISSED'}")
    return 1 if a.check and not ok else 0


if __name__ == "__main__":
    raise SystemExit(main())
