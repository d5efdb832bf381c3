"""``stlagc sweep`` throughput: the same robots samples on Dask (1 and 2 local workers), in an
in-process sequential loop (``campaign.engine.sequential``) and as a shell loop of
``stlagc simulate`` processes on the samples' scenarios (``stlagc sweep --sample K``).

    python benchmarks/bench_sweep.py --samples 30 [--spec specs/robots.yaml] [--shell-samples 30]

Prints one JSON document: wall times, the ratios, and the scheduling/IO overhead of each
Dask run, ``wall - sum(sample time) / workers`` (what is not simulating: cluster start,
shipping the context, scheduling, Parquet writes, the final table), as a fraction of the
ideal ``sum(sample time) / workers``. The Dask tables are checked equal to the sequential one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _same(a: list[dict], b: list[dict]) -> bool:
    def clean(r):
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items() if k != "wall_time_s"}
    return [clean(r) for r in a] == [clean(r) for r in b]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "specs" / "robots.yaml"))
    ap.add_argument("--samples", type=int, default=30)
    ap.add_argument("--shell-samples", type=int, default=None, help="samples of the shell loop (default: all)")
    ap.add_argument("--workers", default="1,2")
    args = ap.parse_args()

    import pyarrow.parquet as pq
    from distributed import LocalCluster

    from stlagc_cli.campaign import prepare
    from stlagc_cli.campaign.engine import RUNS, run_campaign, sequential
    from stlagc_cli.campaign.scenario_out import sample_scenario

    t = time.perf_counter()
    ctx = prepare(args.spec)
    prepare_s = time.perf_counter() - t
    ctx = dataclasses.replace(ctx, design=dataclasses.replace(ctx.design, samples=args.samples))
    n = args.samples
    out: dict = {"spec": args.spec, "samples": n, "prepare_s": prepare_s}

    t = time.perf_counter()
    seq = sequential(ctx, range(n))
    out["sequential_s"] = time.perf_counter() - t
    sim_total = sum(r["wall_time_s"] for r in seq)
    out["sample_time_sum_s"] = sim_total
    out["per_sample_s"] = sim_total / n

    t = time.perf_counter()
    LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=40).close()
    out["cluster_start_2_workers_s"] = time.perf_counter() - t

    for w in [int(x) for x in args.workers.split(",")]:
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            run_campaign(ctx, d, workers=w)
            wall = time.perf_counter() - t
            rows = pq.read_table(Path(d) / RUNS).to_pylist()
        dask_sim = sum(r["wall_time_s"] for r in rows)
        ideal = dask_sim / w
        out[f"dask_{w}w"] = {"wall_s": wall, "sample_time_sum_s": dask_sim, "overhead_s": wall - ideal,
                             "overhead_fraction": (wall - ideal) / ideal, "speedup_vs_sequential":
                             out["sequential_s"] / wall, "same_table": _same(seq, rows)}

    m = args.shell_samples or n
    with tempfile.TemporaryDirectory() as d:
        files = []
        for k in range(m):
            f = Path(d) / f"sample{k}.yaml"
            f.write_text(sample_scenario(ctx, k, ctx.design.draw(k)))
            files.append(f)
        script = "; ".join(f"{sys.executable} -m stlagc_cli simulate {f} --out {Path(d) / f.stem} --json > /dev/null"
                           for f in files)
        t = time.perf_counter()
        subprocess.run(["bash", "-c", script], cwd=ROOT, check=False)
        shell = time.perf_counter() - t
    same = sum(r["wall_time_s"] for r in seq[:m])  # the in-process loop's time on the shell loop's samples
    out["shell_loop"] = {"samples": m, "wall_s": shell, "per_sample_s": shell / m, "extrapolated_s": shell / m * n,
                         "sequential_same_samples_s": same, "over_sequential_same_samples": shell / same}
    for w in [int(x) for x in args.workers.split(",")]:
        out[f"dask_{w}w"]["speedup_vs_shell"] = out["shell_loop"]["extrapolated_s"] / out[f"dask_{w}w"]["wall_s"]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
