"""Two Dask workers against two plain processes, on the same samples at the same time.

    python benchmarks/bench_worker_pair.py [--spec specs/robots.yaml] [--per-side 8] [--repeats 3]

``bench_sweep.py`` compares configurations run minutes apart, and this host's speed drifts
by tens of per cent over minutes. This script pairs them tightly instead: in each repeat
the local cluster's two workers (``campaign.engine``'s settings) simulate ``2 x per-side``
samples, one half each, and right after two fresh Python processes that only import the
package simulate the same halves, started together. It prints, per repeat and in total,
the wall time and the sums of the samples' wall and thread-CPU times. A ratio of the
workers' sums to the plain processes' near 1 means that a sample costs the same in a
worker as in a plain process when two run at once: what the engine adds is then only its
overhead (``bench_sweep.py``), and the rest of the gap to 2x is the host's.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _record import write_record  # noqa: E402


def timed_samples(ctx, indices: list[int]) -> list[tuple[float, float]]:
    """(wall s, thread CPU s) of each sample ``indices`` of ``ctx``: run on a worker or here."""
    from stlagc_cli.campaign.sample import run_sample

    out = []
    for k in indices:
        wall, cpu = time.perf_counter(), time.thread_time()
        run_sample(ctx, k)
        out.append((time.perf_counter() - wall, time.thread_time() - cpu))
    return out


_PLAIN = """
import json, sys
sys.path.insert(0, {root!r})
sys.path.insert(0, {here!r})
from bench_worker_pair import timed_samples
from stlagc_cli.campaign import prepare
ctx = prepare({spec!r})
timed_samples(ctx, [10**6])  # warmed as the workers are
print("ready", flush=True)
print(json.dumps(timed_samples(ctx, json.loads(sys.stdin.readline()))), flush=True)
"""


def plain_pair(spec: str, halves: list[list[int]]) -> tuple[float, list]:
    procs = [subprocess.Popen([sys.executable, "-c", _PLAIN.format(root=str(ROOT), here=str(Path(__file__).parent),
                                                                    spec=spec)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT) for _ in halves]
    for p in procs:
        if p.stdout.readline().strip() != "ready":
            raise RuntimeError("a plain process did not start")
    t = time.perf_counter()
    for p, half in zip(procs, halves):
        p.stdin.write(json.dumps(half) + "\n")
        p.stdin.flush()
    rows = [x for p in procs for x in json.loads(p.stdout.readline())]
    wall = time.perf_counter() - t
    for p in procs:
        p.communicate()
    return wall, rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "specs" / "robots.yaml"))
    ap.add_argument("--per-side", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    from stlagc_cli.campaign import prepare
    from stlagc_cli.campaign.engine import _client

    ctx = prepare(args.spec)
    client, cluster = _client(None, 2)
    out: dict = {"spec": args.spec, "per_side": args.per_side, "repeats": []}
    try:
        workers = list(client.scheduler_info()["workers"])
        shipped = client.scatter(ctx, broadcast=True)
        client.gather([client.submit(timed_samples, shipped, [10**6], workers=[w], pure=False) for w in workers])
        n = 2 * args.per_side
        for rep in range(args.repeats):
            ks = list(range(rep * n, rep * n + n))
            halves = [ks[0::2], ks[1::2]]
            t = time.perf_counter()
            futures = [client.submit(timed_samples, shipped, h, workers=[w], pure=False)
                       for h, w in zip(halves, workers)]
            dask_rows = [x for r in client.gather(futures) for x in r]
            dask_wall = time.perf_counter() - t
            plain_wall, plain_rows = plain_pair(args.spec, halves)
            row = {"dask_wall_s": dask_wall, "dask_sample_wall_s": sum(r[0] for r in dask_rows),
                   "dask_sample_cpu_s": sum(r[1] for r in dask_rows), "plain_wall_s": plain_wall,
                   "plain_sample_wall_s": sum(r[0] for r in plain_rows),
                   "plain_sample_cpu_s": sum(r[1] for r in plain_rows)}
            out["repeats"].append(row)
            print(json.dumps({"repeat": rep, **row}), file=sys.stderr, flush=True)
    finally:
        client.close()
        cluster.close()
    total = {k: sum(r[k] for r in out["repeats"]) for k in out["repeats"][0]}
    out["total"] = total
    out["workers_over_plain_sample_wall"] = total["dask_sample_wall_s"] / total["plain_sample_wall_s"]
    out["workers_over_plain_sample_cpu"] = total["dask_sample_cpu_s"] / total["plain_sample_cpu_s"]
    print(json.dumps(out, indent=1))
    ratios = {"workers / plain, sample wall": out["workers_over_plain_sample_wall"],
              "workers / plain, sample CPU": out["workers_over_plain_sample_cpu"]}
    write_record("bench_worker_pair", {"repeats": [dict(r, repeat=k) for k, r in enumerate(out["repeats"])],
                                       "total": [dict(total, **ratios)]},
                 notes=f"{args.spec}: {args.per_side} samples a side, {args.repeats} repeats",
                 formats={"repeats": {k: ".2f" for k in total}, "total": {k: ".2f" for k in total}
                          | {k: ".3f" for k in ratios}})


if __name__ == "__main__":
    main()
