"""Deployment over Zenoh against ``stlagc simulate`` (issue 25, item 7).

    python benchmarks/bench_deploy.py [--rooms 50] [--skip-realtime]

Lockstep (``stlagc launch --lockstep``, one process per agent on this machine) of the robots
at 30 Hz (``options.control.period: 1/30``; the run stops at the robots' funnel exit at
t = 1.71 s, as ``simulate``'s does) and of N rooms at 500 Hz for 0.1 s (with the links
rooms 3-(N-1), 4-N the tasks need), wall time against ``simulate`` of the same scenario (a
process each, as a user runs them), and the largest difference of the states. Then the
robots in real time at ``--speed 1``: the fraction of control instants met and the
percentiles of the input latency (plant publishes -> input back, wall) from ``messages.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from _record import write_record  # noqa: E402


def robots(tmp: Path) -> Path:
    path = tmp / "robots30.yaml"
    path.write_text((ROOT / "specs" / "robots.yaml").read_text().replace(
        "\noptions:\n", "\noptions:\n  control: {period: 0.03333333333333333}\n", 1))
    return path


def rooms(tmp: Path, n: int) -> Path:
    path = tmp / "rooms500.yaml"
    path.write_text((ROOT / "specs" / "rooms.yaml").read_text().replace(
        "\noptions:\n", "\noptions:\n  control: {period: 0.002}\n  simulation: {horizon: 0.1}\n", 1)
        + f"\ncommunication:\n  - [3, {n - 1}]\n  - [4, {n}]\n")
    return path


def timed(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "stlagc_cli", *args], check=False, capture_output=True, timeout=1800)
    return time.perf_counter() - start


def states(out: Path) -> np.ndarray:
    from stlagc_cli.results import load_directory

    return np.asarray(load_directory(out).arrays["x"][:])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rooms", type=int, default=50)
    parser.add_argument("--skip-realtime", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        cases = [("robots (5 agents, 30 Hz)", robots(tmp), []),
                 (f"rooms (N = {args.rooms}, 500 Hz, 0.1 s)", rooms(tmp, args.rooms), ["--set", f"N={args.rooms}"])]
        print("| scenario | simulate [s] | launch --lockstep [s] | ratio | instants | max abs state difference |")
        print("| --- | --- | --- | --- | --- | --- |")
        table, realtime = [], []
        for k, (label, spec, sets) in enumerate(cases):
            sim, dep = tmp / f"sim{k}", tmp / f"dep{k}"
            t_sim = timed(["simulate", str(spec), "--out", str(sim), *sets])
            t_dep = timed(["launch", str(spec), "--out", str(dep), "--lockstep", *sets])
            diff = float(np.max(np.abs(states(sim) - states(dep))))
            instants = json.loads((dep / "messages.json").read_text())["instants"]
            print(f"| {label} | {t_sim:.1f} | {t_dep:.1f} | {t_dep / t_sim:.1f} | {instants} | {diff:.1e} |")
            table.append({"scenario": label, "simulate [s]": t_sim, "launch --lockstep [s]": t_dep,
                          "ratio": t_dep / t_sim, "instants": instants, "max abs state difference": diff})
        if not args.skip_realtime:
            out = tmp / "rt"
            t_rt = timed(["launch", str(cases[0][1]), "--out", str(out), "--realtime", "--speed", "1"])
            m = json.loads((out / "messages.json").read_text())
            instants = m["instants"]
            met = 1 - sum(a["deadline_misses"] for a in m["agents"]) / (instants * len(m["agents"]))
            lat = np.array([[a["input_latency_s"][p] for p in ("p50", "p90", "p99")] for a in m["agents"]])
            print(f"\nrobots in real time at --speed 1 ({t_rt:.1f} s wall with start-up): {instants} instants, "
                  f"{100 * met:.1f} % of the agents' instants met; input latency (plant -> input back) "
                  f"p50 {1e3 * lat[:, 0].max():.1f} ms, p90 {1e3 * lat[:, 1].max():.1f} ms, "
                  f"p99 {1e3 * lat[:, 2].max():.1f} ms (worst agent); publish lag p99 "
                  f"{1e3 * m['publish_lag_s']['p99']:.2f} ms")
            realtime.append({"run": "robots in real time at --speed 1", "wall s": t_rt, "instants": instants,
                             "instants met %": 100 * met, "latency p50 ms": 1e3 * lat[:, 0].max(),
                             "latency p90 ms": 1e3 * lat[:, 1].max(), "latency p99 ms": 1e3 * lat[:, 2].max(),
                             "publish lag p99 ms": 1e3 * m["publish_lag_s"]["p99"]})
    write_record("bench_deploy", {"lockstep": table, **({"real time": realtime} if realtime else {})},
                 formats={"lockstep": {"simulate [s]": ".1f", "launch --lockstep [s]": ".1f", "ratio": ".1f",
                                       "max abs state difference": ".1e"},
                          "real time": {"wall s": ".1f", "instants met %": ".1f", "latency p50 ms": ".1f",
                                        "latency p90 ms": ".1f", "latency p99 ms": ".1f",
                                        "publish lag p99 ms": ".2f"}})


if __name__ == "__main__":
    main()
