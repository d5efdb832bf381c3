"""Shared plumbing of the benchmarks: run one configuration in a fresh process, so that
its peak memory (``ru_maxrss``) is its own, and collect what it prints as JSON."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def in_subprocess(script: Path, *args: str, timeout: float = 3600) -> dict:
    out = subprocess.run([sys.executable, str(script), "--one", *args], cwd=ROOT, capture_output=True, text=True,
                         timeout=timeout)
    if out.returncode != 0:
        raise SystemExit(f"{script.name} {' '.join(args)} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def peak_rss_mib() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
