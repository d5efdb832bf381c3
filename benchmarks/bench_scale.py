"""Benchmark of a whole ``stlagc simulate`` process as the rooms grow (issue 11).

Each N runs the command line in a fresh process under GNU ``time``: wall time and peak
RSS of the whole process (start-up, check, simulation, verdict, every file written), the
solver's own wall time (``summary.solver.wall_time_s``), and the size of the results
directory (``du``). ``us/agent`` and ``KiB/agent`` are per agent, for the growth table.

Targets: N = 10^5 <= 30 s and <= 1.5 GiB; N = 10^6 <= 10 min and <= 8 GiB; the results
of 10^6 agents under 2 GB on disk (default ``--save``).

Usage::

    python benchmarks/bench_scale.py [--sizes 1000 10000 100000] [--out /tmp/scale] [--keep]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from _record import write_record  # noqa: E402


def one(n: int, out: Path, extra: list[str]) -> dict:
    stlagc = Path(sys.executable).with_name("stlagc")
    cmd = ["/usr/bin/time", "-v", str(stlagc), "simulate", "specs/rooms.yaml", "--set", f"N={n}", "--out",
           str(out), "--json", *extra]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    err = proc.stderr
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (?:(\d+):)?(\d+):([\d.]+)", err)
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", err)
    if proc.returncode not in (0, 1) or wall is None:
        raise SystemExit(f"N={n} failed ({proc.returncode}):\n{err[-3000:]}")
    seconds = int(wall.group(1) or 0) * 3600 + int(wall.group(2)) * 60 + float(wall.group(3))
    summary = json.loads(proc.stdout)
    size = int(subprocess.run(["du", "-sb", str(out)], capture_output=True, text=True).stdout.split()[0])
    phases = summary["solver"].get("phases_s") or {}
    return {"N": n, "wall_s": seconds, "peak_rss_mib": int(rss.group(1)) / 1024,
            "solver_s": summary["solver"]["wall_time_s"], "steps": summary["solver"]["steps"], "phases_s": phases,
            "satisfied": f"{summary['satisfied']}/{summary['total']}", "disk_mb": size / 1e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--out", type=Path, default=None, help="where the results directories go (default: a temp dir)")
    ap.add_argument("--keep", action="store_true", help="keep the results directories")
    ap.add_argument("--save", default=None, help="the --save of every run (default: the command's)")
    args = ap.parse_args()
    base = args.out or Path(tempfile.mkdtemp(prefix="stlagc-scale-"))
    extra = ["--save", args.save] if args.save else []
    rows = []
    print("| N | wall s | solver s | steps | peak RSS MiB | disk MB | us/agent | KiB/agent | satisfied |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    for n in args.sizes:
        out = base / f"rooms{n}"
        r = one(n, out, extra)
        rows.append(r)
        print(f"| {n:,} | {r['wall_s']:.1f} | {r['solver_s']:.1f} | {r['steps']} | {r['peak_rss_mib']:.0f} | "
              f"{r['disk_mb']:.1f} | {1e6 * r['wall_s'] / n:.0f} | {1024 * r['peak_rss_mib'] / n:.2f} | "
              f"{r['satisfied']} |", flush=True)
        ph = r["phases_s"]
        print("   where the solver's time went (s): " + ", ".join(f"{k} {v:.1f}" for k, v in ph.items())
              + f"; outside the solver (start-up, check, verdict, files): {r['wall_s'] - r['solver_s']:.1f}",
              flush=True)
        if not args.keep:
            shutil.rmtree(out, ignore_errors=True)
    print(json.dumps(rows))
    table = [{"N": r["N"], "wall s": r["wall_s"], "solver s": r["solver_s"], "steps": r["steps"],
              "peak RSS MiB": r["peak_rss_mib"], "disk MB": r["disk_mb"], "us/agent": 1e6 * r["wall_s"] / r["N"],
              "KiB/agent": 1024 * r["peak_rss_mib"] / r["N"], "satisfied": r["satisfied"],
              "outside the solver s": r["wall_s"] - r["solver_s"], "phases (s)": r["phases_s"]} for r in rows]
    write_record("bench_scale", {"sizes": table}, notes="whole `stlagc simulate specs/rooms.yaml --set N=... --out "
                 "DIR --json` process under GNU time, one per N",
                 formats={"sizes": {"N": ",d", "wall s": ".1f", "solver s": ".1f", "peak RSS MiB": ".0f",
                                    "disk MB": ".1f", "us/agent": ".0f", "KiB/agent": ".2f",
                                    "outside the solver s": ".1f"}})


if __name__ == "__main__":
    main()
