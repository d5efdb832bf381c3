"""Start-up: ``stlagc check specs/example1.yaml`` as a whole process, imports included.

Runs the command ``--runs`` times per configuration, alternating configurations run by run
(so that a machine whose speed drifts affects them alike), and prints the median user+sys
CPU seconds, wall seconds and peak RSS of the child (``os.wait4``'s own accounting):

* ``warm cache``: the parser tables loaded from the cache (every run after a machine's first);
* ``no cache``: ``STLAGC_CACHE_DIR=`` (empty), the tables built in every process, as a
  read-only home would have it;
* ``baseline`` (with ``--baseline DIR``): another checkout of stlagc, e.g. the commit before
  the cache (``git worktree add /tmp/base <commit>``), run from its own directory.

Usage::

    python benchmarks/bench_startup.py [--runs 15] [--baseline /tmp/base]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from _record import write_record  # noqa: E402

ARGS = ["-m", "stlagc_cli", "check", "specs/example1.yaml"]


def one_run(cwd: Path, env: dict[str, str]) -> tuple[float, float, float]:
    """(cpu s, wall s, peak RSS MiB) of one whole process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, *ARGS], cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{cwd}: exit {proc.returncode}")
    return usage.ru_utime + usage.ru_stime, wall, usage.ru_maxrss / 1024


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--baseline", type=Path, help="another stlagc checkout to compare against")
    a = ap.parse_args(argv)
    base_env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    with tempfile.TemporaryDirectory() as cache:
        configs = {"warm cache": (ROOT, dict(base_env, STLAGC_CACHE_DIR=cache)),
                   "no cache": (ROOT, dict(base_env, STLAGC_CACHE_DIR=""))}
        if a.baseline:
            configs["baseline"] = (a.baseline.resolve(), dict(base_env, STLAGC_CACHE_DIR=""))
        for cwd, env in configs.values():  # warm-up: fills the cache, loads the files into the page cache
            one_run(cwd, env)
        runs: dict[str, list] = {name: [] for name in configs}
        for _ in range(a.runs):
            for name, (cwd, env) in configs.items():
                runs[name].append(one_run(cwd, env))
    ref = statistics.median(r[0] for r in runs["baseline" if a.baseline else "no cache"])
    print(f"| configuration | cpu s | wall s | peak RSS MiB | cpu vs {'baseline' if a.baseline else 'no cache'} |")
    print("| --- | ---: | ---: | ---: | ---: |")
    vs = f"cpu vs {'baseline' if a.baseline else 'no cache'}"
    table = []
    for name, rs in runs.items():
        cpu, wall, rss = (statistics.median(r[k] for r in rs) for k in range(3))
        print(f"| {name} | {cpu:.3f} | {wall:.3f} | {rss:.0f} | {cpu / ref:.2f} |")
        table.append({"configuration": name, "cpu s": cpu, "wall s": wall, "peak RSS MiB": rss, vs: cpu / ref})
    write_record("bench_startup", {"medians": table}, notes=f"medians of {a.runs} runs, alternating"
                 + (f"; baseline {a.baseline}" if a.baseline else ""),
                 formats={"medians": {"cpu s": ".3f", "wall s": ".3f", "peak RSS MiB": ".0f", vs: ".2f"}})


if __name__ == "__main__":
    main()
