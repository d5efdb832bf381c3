"""Benchmark of `stlagc report`: size, build time and browser render time.

    python benchmarks/bench_report.py            # rooms N=1000 and N=100,000
    python benchmarks/bench_report.py --check    # exit 1 if rooms N=1000 misses its target
    python benchmarks/bench_report.py --npz      # also time trajectory.npz -> load_results
    python benchmarks/bench_report.py --results out/rooms   # also the report of a real run
    python benchmarks/bench_report.py --table 100000 1000000 --skip-large   # table-form directories

Synthetic rooms-like results (``tests/helpers/report.py``): N=1000 with K=400
samples (A=1000 agents, n=1000 states) and N=100,000 with K=200. Render time is what a
person waits for: ``performance.now()`` in the page when the tables have first rendered
(navigation start to first table render, so it includes parsing, layout of the SVGs and
JSON.parse of the table data); the driver's wall time for ``get`` (until the load event)
is printed too. Target for rooms N=1000: <= 5 MB and render < 2 s.

``--table N ...`` writes, for each N, a results directory in the form ``stlagc simulate``
writes above ``CHECK_AGENTS_LISTED`` agents (check.json "stlagc check 2" with null agent
lists, verdict.json listing 10,000 agents, agents.parquet with one row per agent, a
trajectory.zarr of ~1,000 saved agents; rooms-like, 30 violated tasks) and times
``stlagc report DIR -o x.html`` as a whole process (``/usr/bin/time -v``: wall, peak RSS).
Target for N = 10^6 (issue 11): <= 60 s, page <= 10 MB.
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
sys.path.insert(0, str(ROOT))  # the checkout: its package and its tests' helpers

from tests.helpers.report import browser_missing_reason, rooms_result, start_browser, stop_browser  # noqa: E402
from stlagc_cli.report import build_report, load_results, write_report  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
from _record import write_record  # noqa: E402

TARGET_MB, TARGET_RENDER_S = 5.0, 2.0
TABLE_TARGET_S, TABLE_TARGET_MB = 60.0, 10.0
VERDICT_LISTED, SAVED_AGENTS, TABLE_SAMPLES, VIOLATED = 10_000, 1_000, 200, 30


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


# ---------------------------------------------------------------- table-form results directories
def _rooms_rules(n: int) -> tuple[np.ndarray, list[str]]:
    """Each agent's task rule (0..4, as specs/rooms.yaml) and the rules' texts."""
    ids = np.arange(1, n + 1)
    rule = np.where(ids == 1, 0, np.where(ids == 2, 1, np.where(ids <= n - 2, 2, np.where(ids == n - 1, 3, 4))))
    texts = ["F[0,5] G[10,20] (|T[1] - T[N-1]| <= 2) and (|T[1] - T[3]| <= 2) and (|T[1] - 23| <= 0.5)",
             "F[0,5] G[10,20] (|T[2] - T[N]| <= 2) and (|T[2] - T[4]| <= 2) and (|T[2] - 29| <= 0.5)",
             "F[0,5] G[10,20] (|T[i] - T[i+2]| <= 2)", "F[0,25] (|T[N-1] - 23| <= 0.5)", "F[0,25] (|T[N] - 29| <= 0.5)"]
    return rule.astype(np.int32), texts


def table_columns(n: int) -> dict[str, np.ndarray]:
    """The numeric columns of a rooms-like agents.parquet (the contract of issue 11), vectorised."""
    from stlagc_cli.analysis.synthesis import PARAMS

    ids = np.arange(1, n + 1, dtype=np.int64)
    rule, _texts = _rooms_rules(n)
    inner = rule == 2  # rho(x0) = rho_opt: the relaxed funnels of Sec. V-A
    t_star = np.where(rule >= 3, 20.0, 12.0)
    rho_max = np.where(inner, 2.05, 0.45)
    r = np.full(n, 0.1)
    spread = ((ids * 0.6180339887498949) % 1.0)  # per-agent values, as x(0) gives them: no two rows alike
    g0 = np.where(inner, 2.5, 3.5) + 0.5 * spread
    ginf = np.where(inner, 1.9, 0.3)
    ll = -np.log((r + ginf - rho_max) / (ginf - g0)) / t_star
    values = {"t_star": t_star, "rho_max": rho_max, "r": r, "gamma_0": g0, "gamma_inf": ginf, "l": ll}
    lo = {"t_star": np.where(rule >= 3, 0.0, 10.0), "rho_max": np.where(inner, 2.0, 0.0), "r": np.zeros(n),
          "gamma_0": rho_max - np.where(inner, 2.0, -2.5 - spread), "gamma_inf": np.zeros(n), "l": ll}
    hi = {"t_star": np.where(rule >= 3, 25.0, 15.0), "rho_max": np.where(inner, 2.0, 0.5), "r": rho_max,
          "gamma_0": np.full(n, np.inf), "gamma_inf": np.minimum(g0, rho_max - r), "l": np.full(n, np.inf)}
    rob = 0.14 + 0.5 * ((ids * 7919) % 1000) / 1000.0 + 1e-4 * spread
    bad = np.linspace(1, n, VIOLATED + 2).astype(np.int64)[1:-1] - 1  # spread over the ring
    rob[bad] = -0.3 - 0.001 * np.arange(VIOLATED)
    margin = 0.05 + 0.3 * ((ids * 104729) % 997) / 997.0 + 1e-4 * spread
    left = np.full(n, np.nan)
    left[bad] = 12.5
    cols: dict[str, np.ndarray] = {
        "id": ids, "task_rule": rule, "cluster": ((ids + 1) % 2).astype(np.int32),
        "slice_start": ids - 1, "slice_stop": ids.copy(),
        "rho0": np.where(inner, 2.0, -2.5 - spread), "rho0_exact": np.where(inner, 2.0, -2.5 - spread),
        "rho_opt": np.where(inner, 2.0, 0.5), "input_at_start_norm": 0.55 + 0.1 * spread, "relaxed": inner,
        "active": np.ones(n, bool)}
    for p in PARAMS:
        cols[p], cols[p + "_lo"], cols[p + "_hi"] = values[p], lo[p], hi[p]
        cols[p + "_lo_closed"] = np.full(n, p in ("t_star", "l"))
        cols[p + "_hi_closed"] = np.full(n, p in ("t_star", "gamma_inf"))
    cols.update(robustness=rob, robustness_at=np.full(n, 15.0), funnel_margin=margin,
                satisfied=rob > 0, left_funnel_at=left,
                peak_input=0.3 + 0.4 * ((ids * 31) % 101) / 101.0 + 1e-3 * spread)
    return cols


def write_table_dir(d: Path, n: int) -> Path:
    """A rooms-like results directory of ``n`` agents in the table form (see the module doc)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from stlagc_cli.outputs.store import write_store

    d.mkdir(parents=True)
    cols = table_columns(n)
    rule, texts = _rooms_rules(n)
    arrow = {k: pa.array(v) for k, v in cols.items()}
    arrow["family"] = pa.DictionaryArray.from_arrays(pa.array(np.zeros(n, np.int32)), pa.array(["room"]))
    arrow["task"] = pa.DictionaryArray.from_arrays(pa.array(rule), pa.array(texts))
    arrow["input_at_start"] = pa.ListArray.from_arrays(pa.array(np.arange(n + 1, dtype=np.int32)),
                                                       pa.array(np.full(n, 0.55)))
    pq.write_table(pa.table(arrow), d / "agents.parquet", compression="zstd")

    template, verdict, _ = rooms_result(12, 10, diag_per_agent=False)

    def record(row: int) -> dict:
        a = {"id": int(cols["id"][row]), "family": "room", "state": ["T"], "slice": [row, row + 1],
             "task": texts[rule[row]], "cluster": int(cols["cluster"][row]), "planar": False}
        return a | {p: float(cols[p][row]) for p in ("t_star", "rho_max", "r", "gamma_0", "gamma_inf", "l", "rho0",
                                                     "rho_opt")} | {"relaxed": bool(cols["relaxed"][row])}

    tasks = []
    for k, text in enumerate(texts):
        rows = np.flatnonzero(rule == k)
        tasks.append({"family": "room", "text": text, "ids": [int(rows[0]) + 1, int(rows[-1]) + 1],
                      "count": len(rows), "kind": "F" if k >= 3 else "FG", "line": 71 + 2 * k,
                      "rho_opt_method": "closed form", "index": k,
                      "funnels": {"active": len(rows), "relaxed": int(cols["relaxed"][rows].sum())},
                      "first_agent": record(int(rows[0])), "last_agent": record(int(rows[-1]))})
    check = dict(template, format="stlagc check 2", agents=None, funnels=None, clusters=None,
                 graphs={"task": None, "communication": None, "coupling": None},
                 graph_sizes={"task": n + 2, "communication": 2 * n - 2, "coupling": 2 * n},
                 cluster_graph={"edges": [[0, 1], [1, 0]], "cyclic": True},
                 cluster_sizes={"count": 2, "min": n // 2, "max": n - n // 2}, tasks=tasks,
                 contracts={"theorem": "thm:main", "satisfaction": "uniform strong", "agents": None,
                            "compatibility": "condition (iii)", "composition": "cyclic",
                            "cluster_dependencies": [[2], [1]]},
                 summary={"agents": n, "clusters": 2, "ok": True, "agents_listed": 0, "agents_table": "agents.parquet"})
    check["scenario"] = dict(check["scenario"], description=f"Sec. V-A: N = {n:,} rooms (synthetic, table form)")
    (d / "check.json").write_text(json.dumps(check))
    rob, ok = cols["robustness"], cols["satisfied"]
    listed = np.sort(np.argsort(rob, kind="stable")[:VERDICT_LISTED])
    worst = int(np.argmin(rob))
    summary = dict(verdict["summary"], satisfied=int(ok.sum()), total=n, all_satisfied=bool(ok.all()),
                   min_robustness=float(rob[worst]), min_robustness_agent=worst + 1,
                   min_funnel_margin=float(cols["funnel_margin"].min()), samples=TABLE_SAMPLES,
                   agents_listed=VERDICT_LISTED, agents_table="agents.parquet")
    vagents = [{"id": int(i) + 1, "task": texts[rule[i]], "robustness": float(rob[i]),
                "funnel_margin": float(cols["funnel_margin"][i]), "satisfied": bool(ok[i]),
                "left_funnel_at": None if ok[i] else 12.5} for i in listed.tolist()]
    (d / "verdict.json").write_text(json.dumps(dict(verdict, summary=summary, agents=vagents)))
    # the store keeps ~1,000 agents: the worst by robustness and by funnel margin (the report's plots)
    saved = np.union1d(np.argsort(rob)[:SAVED_AGENTS // 2], np.argsort(cols["funnel_margin"])[:SAVED_AGENTS // 2])
    t = np.linspace(0.0, 25.0, TABLE_SAMPLES)
    T = 23.0 + np.outer(np.exp(-0.25 * t), np.where(saved % 2, 4.0, -3.0))
    gam = (cols["gamma_0"][saved] - cols["gamma_inf"][saved]) * np.exp(-np.outer(t, cols["l"][saved])) \
        + cols["gamma_inf"][saved]
    upper = np.broadcast_to(cols["rho_max"][saved], gam.shape).copy()
    lower = upper - gam
    rho = upper - (0.4 + 0.2 * np.exp(-0.2 * t))[:, None] * gam
    col = saved.astype(np.int64)
    write_store(d / "trajectory.zarr",
                {"time": t, "x": T, "u": np.clip(0.5 + 0.0 * T, 0, 1), "rho_psi": rho, "rho_smooth": rho,
                 "funnel_lower": lower, "funnel_upper": upper, "agent": col + 1, "state": col, "input": col,
                 "x_slices": np.stack([col, col + 1], 1), "u_slices": np.stack([col, col + 1], 1)},
                {"format": "stlagc trajectory store 1", "scenario": "rooms", "saved_agents": len(saved),
                 "n_agents": n, "n_states": n, "n_inputs": n, "samples": TABLE_SAMPLES, "column_names": None})
    return d


def _time_v(args: list[str]) -> tuple[float, float, int]:
    """(wall s, peak RSS MiB, exit code) of a whole process under ``/usr/bin/time -v``
    (this checkout first on its path)."""
    import os
    import re
    import subprocess

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
    r = subprocess.run(["/usr/bin/time", "-v", *args], capture_output=True, text=True, cwd=ROOT, env=env)
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", r.stderr).group(1)
    parts = [float(p) for p in wall.split(":")]
    secs = sum(p * 60 ** k for k, p in enumerate(reversed(parts)))
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", r.stderr).group(1)) / 1024
    if r.returncode not in (0, 1):
        print(r.stderr[-2000:], file=sys.stderr)
    return secs, rss, r.returncode


def table_case(n: int, drv, tmp: Path) -> dict:
    t0 = time.perf_counter()
    d = write_table_dir(tmp / f"table-{n}", n)
    row = {"case": f"table-{n}", "agents": n, "samples": TABLE_SAMPLES, "generate_s": time.perf_counter() - t0}
    out = tmp / f"table-{n}.html"
    row["build_s"], row["rss_mib"], rc = _time_v([sys.executable, "-m", "stlagc_cli", "report", str(d), "-o", str(out)])
    if rc not in (0, 1) or not out.is_file():  # 1: written, and (as here) not every task satisfied
        raise RuntimeError(f"stlagc report exited {rc}")
    row["size_mb"] = out.stat().st_size / 1e6
    row["check_json_mb"] = (d / "check.json").stat().st_size / 1e6
    row["parquet_mb"] = (d / "agents.parquet").stat().st_size / 1e6
    if drv is not None:
        row["render_s"], row["load_wall_s"] = render_times(drv, out, 1)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if rooms N=1000 misses the target")
    ap.add_argument("--npz", action="store_true", help="also time writing/reading trajectory.npz")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-browser", action="store_true")
    ap.add_argument("--skip-large", action="store_true", help="only rooms N=1000")
    ap.add_argument("--table", type=int, nargs="*", default=[], metavar="N",
                    help="also write table-form results directories of N agents and time `stlagc report DIR`")
    ap.add_argument("--skip-small", action="store_true", help="not rooms N=1000 (with --table)")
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
            if not a.skip_small:
                rows.append(case("rooms-1000", 1000, 400, drv, Path(tmp), a.repeats, a.npz))
            for d in a.results:
                rows.append(case(d.name, 0, 0, drv, Path(tmp), a.repeats, False, results=d))
            if not a.skip_large:
                rows.append(case("rooms-100000", 100_000, 200, drv, Path(tmp), max(1, a.repeats - 2), a.npz))
            for n in a.table:
                rows.append(table_case(n, drv, Path(tmp)))
    finally:
        if drv is not None:
            stop_browser(drv)
    keys = ["case", "agents", "samples", "size_mb", "build_s", "write_s", "render_s", "load_wall_s", "load_s",
            "rss_mib"]
    print(" ".join(f"{k:>12}" for k in keys))
    for r in rows:
        print(" ".join(f"{r[k]:>12.3f}" if isinstance(r.get(k), float) else f"{str(r.get(k, '-')):>12}"
                       for k in keys))
    import os

    print(f"load average: {' '.join(f'{v:.2f}' for v in os.getloadavg())} (a shared machine)")
    ok = True
    if not a.skip_small:
        small = rows[0]
        ok = small["size_mb"] <= TARGET_MB and small.get("render_s", 0.0) < TARGET_RENDER_S
        print(f"rooms N=1000 target (<= {TARGET_MB} MB, render < {TARGET_RENDER_S} s): {'met' if ok else 'MISSED'}")
    for r in rows:
        if r["case"].startswith("table-"):
            print(f"{r['case']}: check.json {r['check_json_mb']:.2f} MB, agents.parquet {r['parquet_mb']:.1f} MB")
            if r["agents"] >= 1_000_000:
                met = r["build_s"] <= TABLE_TARGET_S and r["size_mb"] <= TABLE_TARGET_MB
                ok &= met
                print(f"N=10^6 target (stlagc report <= {TABLE_TARGET_S:.0f} s, page <= {TABLE_TARGET_MB:.0f} MB): "
                      f"{'met' if met else 'MISSED'}")
    table = [{k: r.get(k) for k in keys} for r in rows]
    write_record("bench_report", {"cases": table}, notes="render times " + (f"not measured: {reason}" if reason else
                 "in headless Chromium"), formats={"cases": {k: ".3f" for k in keys[3:]}})
    return 1 if a.check and not ok else 0


if __name__ == "__main__":
    raise SystemExit(main())
