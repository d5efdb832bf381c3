"""``stlagc sweep`` throughput: the same robots samples on Dask (1 and 2 local workers), in an
in-process sequential loop (``campaign.engine.sequential``) and as a shell loop of
``stlagc simulate`` processes on the samples' scenarios (``stlagc sweep --sample K``).

    python benchmarks/bench_sweep.py --samples 30 [--spec specs/robots.yaml] [--shell-samples 30]

Prints one JSON document: wall times, the ratios, and the scheduling/IO overhead of each
Dask run, ``wall - sum(sample time) / workers`` (what is not simulating: cluster start,
shipping the context, scheduling, Parquet writes, the final table), as a fraction of the
ideal ``sum(sample time) / workers``. The Dask tables are checked equal to the sequential one.

    python benchmarks/bench_sweep.py --samples 200 --rounds 10

interleaves the configurations instead: the samples are split into ``rounds`` campaigns
(seeds ``seed``, ``seed + 1``, ...) and each round runs the sequential loop (in a fresh
process: this one holds the clusters' schedulers), every Dask configuration and the shell
loop on its samples, one after another (round r starting with the r-th configuration), so
that every ratio compares runs minutes apart, not half an hour (this host's speed drifts by
tens of per cent over half an hour). The Dask clusters are started once (their start is
counted once in the overhead) and every round submits to them by address, as ``--scheduler``
does. With ``--pair`` each round also runs two plain sequential processes at once, each on
half of its samples: no engine at all, so their speed-up over the sequential loop is what
these two vCPUs allow two processes (``plain_pair``), and ``fraction_of_plain_pair`` is the
share of it a Dask configuration reaches.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _record import write_record  # noqa: E402


def _flat(row: dict, prefix: str = "") -> dict:
    """A nested JSON row as one level of columns (``dask_2w.wall_s``)."""
    out: dict = {}
    for k, v in row.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        elif not isinstance(v, list):
            out[prefix + k] = v
    return out


def record(doc: dict) -> None:
    """The printed document as a record: one row per configuration (the campaign's own figures
    first), and with ``--rounds`` one row per round."""
    campaign = {k: v for k, v in doc.items() if not isinstance(v, (dict, list))}
    configurations = [{"configuration": "campaign", **campaign}]
    configurations += [{"configuration": k, **_flat(v)} for k, v in doc.items() if isinstance(v, dict)]
    tables = {"configurations": configurations}
    if doc.get("per_round"):
        tables["rounds"] = [dict(_flat(r), order=" ".join(r["order"])) for r in doc["per_round"]]
    write_record("bench_sweep", tables)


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
    ap.add_argument("--rounds", type=int, default=1, help="interleave the configurations in this many rounds")
    ap.add_argument("--pair", action="store_true", help="with --rounds: also two plain sequential processes at "
                    "once, each on half of a round's samples (the host's ceiling for 2 workers)")
    args = ap.parse_args()
    if args.rounds > 1:
        doc = interleaved(args)
        print(json.dumps(doc, indent=1))
        record(doc)
        return

    import pyarrow.parquet as pq
    from distributed import LocalCluster

    from stlagc_cli.campaign import prepare
    from stlagc_cli.campaign.engine import RUNS, run_campaign, sequential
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
        shell = _shell_loop(ctx, range(m), Path(d))
    same = sum(r["wall_time_s"] for r in seq[:m])  # the in-process loop's time on the shell loop's samples
    out["shell_loop"] = {"samples": m, "wall_s": shell, "per_sample_s": shell / m, "extrapolated_s": shell / m * n,
                         "sequential_same_samples_s": same, "over_sequential_same_samples": shell / same}
    for w in [int(x) for x in args.workers.split(",")]:
        out[f"dask_{w}w"]["speedup_vs_shell"] = out["shell_loop"]["extrapolated_s"] / out[f"dask_{w}w"]["wall_s"]
    print(json.dumps(out, indent=1))
    record(out)


def _shell_loop(ctx, indices, d: Path) -> float:
    """Seconds of a bash loop of ``stlagc simulate`` on the scenarios of samples ``indices``."""
    from stlagc_cli.campaign.scenario_out import sample_scenario

    files = []
    for k in indices:
        f = d / f"sample{k}.yaml"
        f.write_text(sample_scenario(ctx, k, ctx.design.draw(k)))
        files.append(f)
    script = "; ".join(f"{sys.executable} -m stlagc_cli simulate {f} --out {d / f.stem} --json > /dev/null"
                       for f in files)
    t = time.perf_counter()
    subprocess.run(["bash", "-c", script], cwd=ROOT, check=False)
    wall = time.perf_counter() - t
    missing = [f.stem for f in files if not (d / f.stem / "verdict.json").is_file()]
    if missing:
        raise RuntimeError(f"the shell loop did not finish {missing}")
    return wall


_LOOP = """
import dataclasses, json, sys, time
sys.path.insert(0, {root!r})
from stlagc_cli.campaign import prepare
from stlagc_cli.campaign.engine import sequential
ctx = prepare({spec!r})
ctx = dataclasses.replace(ctx, design=dataclasses.replace(ctx.design, samples={samples}, seed={seed}))
print("ready", flush=True)
sys.stdin.readline()  # "go": the pair's two loops start together
start = time.time()
rows = sequential(ctx, {indices!r})
print(json.dumps({{"rows": rows, "start": start, "end": time.time()}}), flush=True)
"""


def _loops_elsewhere(spec: str, samples: int, seed: int, parts: list[list[int]]) -> tuple[list[dict], float]:
    """The in-process loop in fresh processes, one per part of the samples, started together
    once every process has checked the scenario: (rows in sample order, seconds from the
    first loop's start to the last one's end). One part is the sequential loop. The
    processes are fresh because this one holds the clusters' schedulers and clients, whose
    event loops would take the GIL from a loop here as a worker's took it from its task
    (campaign.engine.WORKER_CONFIG)."""
    procs = [subprocess.Popen([sys.executable, "-c", _LOOP.format(root=str(ROOT), spec=spec, samples=samples,
                                                                   seed=seed, indices=part)],
                              cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
             for part in parts]
    for p in procs:
        if p.stdout.readline().strip() != "ready":
            raise RuntimeError("a sequential loop did not start")
    for p in procs:
        p.stdin.write("go\n")
        p.stdin.flush()
    docs = []
    for p in procs:
        out, _ = p.communicate()
        if p.returncode:
            raise RuntimeError(f"a sequential loop failed ({p.returncode})")
        docs.append(json.loads(out.strip().splitlines()[-1]))
    rows = sorted((r for d in docs for r in d["rows"]), key=lambda r: r["sample"])
    return rows, max(d["end"] for d in docs) - min(d["start"] for d in docs)


def interleaved(args) -> dict:
    """The configurations in rounds (module docstring): totals, ratios of the totals and the
    median of the per-round ratios."""
    import statistics

    import pyarrow.parquet as pq

    from stlagc_cli.campaign import prepare
    from stlagc_cli.campaign.engine import RUNS, _client, run_campaign

    base = prepare(args.spec)
    workers = [int(x) for x in args.workers.split(",")]
    per_round = args.samples // args.rounds
    clusters, starts = {}, {}
    for w in workers:
        t = time.perf_counter()
        clusters[w] = _client(None, w)  # (client, LocalCluster) with the engine's worker settings
        starts[w] = time.perf_counter() - t
    rounds = []
    try:
        for r in range(args.rounds):
            ctx = dataclasses.replace(base, design=dataclasses.replace(base.design, samples=per_round,
                                                                       seed=base.design.seed + r))
            row: dict = {"seed": ctx.design.seed}
            tables: dict = {}

            def sequential_loop(ctx=ctx, row=row, tables=tables):
                tables["seq"], row["sequential_s"] = _loops_elsewhere(args.spec, per_round, ctx.design.seed,
                                                                      [list(range(per_round))])
                row["sample_time_sum_s"] = sum(x["wall_time_s"] for x in tables["seq"])

            def plain_pair(ctx=ctx, row=row, tables=tables):
                # the host's own ceiling: two plain processes, no engine, the samples split
                # alternately between them (so their halves cost about the same)
                parts = [list(range(0, per_round, 2)), list(range(1, per_round, 2))]
                tables["pair"], row["pair_s"] = _loops_elsewhere(args.spec, per_round, ctx.design.seed, parts)
                row["pair_sample_time_sum_s"] = sum(x["wall_time_s"] for x in tables["pair"])

            def on_dask(w, ctx=ctx, row=row, tables=tables):
                with tempfile.TemporaryDirectory() as d:
                    t = time.perf_counter()
                    run_campaign(ctx, d, scheduler=clusters[w][1].scheduler_address)
                    wall = time.perf_counter() - t
                    tables[w] = pq.read_table(Path(d) / RUNS).to_pylist()
                row[f"dask_{w}w"] = {"wall_s": wall, "sample_time_sum_s": sum(x["wall_time_s"] for x in tables[w])}

            def shell_loop(ctx=ctx, row=row):
                with tempfile.TemporaryDirectory() as d:
                    row["shell_s"] = _shell_loop(ctx, range(per_round), Path(d))

            # each round starts with another configuration, so that a drift of the host's speed
            # within a round does not always favour the same one
            steps = ([sequential_loop] + [functools.partial(on_dask, w) for w in workers] + [shell_loop]
                     + ([plain_pair] if args.pair else []))
            row["order"] = [getattr(f, "__name__", None) or f"dask_{f.args[0]}w" for f in steps]
            k = r % len(steps)
            row["order"] = row["order"][k:] + row["order"][:k]
            for step in steps[k:] + steps[:k]:
                step()
            for w in workers:
                row[f"dask_{w}w"]["same_table"] = _same(tables["seq"], tables[w])
            if args.pair:
                row["pair_same_table"] = _same(tables["seq"], tables["pair"])
            rounds.append(row)
            print(json.dumps({"round": r, **row}), file=sys.stderr, flush=True)
    finally:
        for client, cluster in clusters.values():
            client.close()
            cluster.close()
    seq_total = sum(x["sequential_s"] for x in rounds)
    shell_total = sum(x["shell_s"] for x in rounds)
    out: dict = {"spec": args.spec, "samples": per_round * args.rounds, "rounds": args.rounds,
                 "sequential_s": seq_total, "per_sample_s": seq_total / (per_round * args.rounds),
                 "shell_loop_s": shell_total, "shell_per_sample_s": shell_total / (per_round * args.rounds)}
    for w in workers:
        walls = [x[f"dask_{w}w"]["wall_s"] for x in rounds]
        sim = sum(x[f"dask_{w}w"]["sample_time_sum_s"] for x in rounds)
        wall = sum(walls) + starts[w]  # one cluster start for the whole campaign
        ideal = sim / w
        out[f"dask_{w}w"] = {
            "wall_s": wall, "cluster_start_s": starts[w], "sample_time_sum_s": sim, "overhead_s": wall - ideal,
            "overhead_fraction": (wall - ideal) / ideal, "speedup_vs_sequential": seq_total / wall,
            "speedup_vs_shell": shell_total / wall,
            "median_round_speedup_vs_sequential": statistics.median(x["sequential_s"] / x[f"dask_{w}w"]["wall_s"]
                                                                    for x in rounds),
            "median_round_speedup_vs_shell": statistics.median(x["shell_s"] / x[f"dask_{w}w"]["wall_s"]
                                                               for x in rounds),
            "same_tables": all(x[f"dask_{w}w"]["same_table"] for x in rounds)}
    if args.pair:
        pair = sum(x["pair_s"] for x in rounds)
        out["plain_pair"] = {
            "wall_s": pair, "sample_time_sum_s": sum(x["pair_sample_time_sum_s"] for x in rounds),
            "speedup_vs_sequential": seq_total / pair,
            "median_round_speedup_vs_sequential": statistics.median(x["sequential_s"] / x["pair_s"] for x in rounds),
            "same_tables": all(x["pair_same_table"] for x in rounds)}
        for w in workers:  # the engine against the host's ceiling
            out[f"dask_{w}w"]["fraction_of_plain_pair"] = pair / out[f"dask_{w}w"]["wall_s"]
    out["per_round"] = rounds
    return out


if __name__ == "__main__":
    main()
