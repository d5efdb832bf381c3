#!/usr/bin/env python3
"""Install everything the test suite needs, then run it.

    python3 tests/run.py [pytest arguments]

Needs only Python 3.11+. It

1. creates a virtual environment (``.venv-test`` next to ``pyproject.toml``, or
   ``$STLAGC_TEST_VENV``) and installs the package with its ``test`` extra and the optional
   ones (``cvode``: scikit-sundae; ``deploy``: eclipse-zenoh), so that the suite exercises every
   solver and the deployment over Zenoh;
2. installs Debian's Chromium and ChromeDriver (``apt-get``, as root or through
   password-less ``sudo``) when they are missing, for the report's browser tests;
3. runs pytest, one process per core (pytest-xdist, at most 4; ``-n 0`` runs in this
   process); screenshots and other artefacts land in ``tests/artifacts/``.

With ``STLAGC_REQUIRE_BROWSER=1`` (set by ``.ci/run``) a missing browser fails the
browser tests instead of skipping them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(cmd: list[str], **kw) -> None:
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, **kw)


def ensure_venv() -> Path:
    home = Path(os.environ.get("STLAGC_TEST_VENV", ROOT / ".venv-test"))
    python = home / ("Scripts" if os.name == "nt" else "bin") / "python"
    if not python.exists():
        print(f"creating {home}", flush=True)
        venv.EnvBuilder(with_pip=True, clear=True).create(home)
    run([str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
         "-e", f"{ROOT}[test,cvode,deploy]"])
    return python


def ensure_chromium() -> None:
    have = any(shutil.which(b) for b in ("chromium", "chromium-browser")) and shutil.which("chromedriver")
    if have:
        return
    if not shutil.which("apt-get"):
        print("note: no apt-get here; the browser tests need chromium and chromedriver", flush=True)
        return
    prefix: list[str] = []
    if hasattr(os, "geteuid") and os.geteuid() != 0:
        if not shutil.which("sudo") or subprocess.run(["sudo", "-n", "true"], capture_output=True).returncode:
            print("note: not root and no password-less sudo; cannot install chromium", flush=True)
            return
        prefix = ["sudo", "-n"]
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    try:
        run(prefix + ["apt-get", "update", "-q"], env=env, stdout=subprocess.DEVNULL)
        run(prefix + ["apt-get", "install", "-y", "-q", "--no-install-recommends", "chromium", "chromium-driver"],
            env=env, stdout=subprocess.DEVNULL)
    except subprocess.CalledProcessError as exc:
        print(f"note: installing chromium failed ({exc}); the browser tests will say so", flush=True)


def _parallel(argv: list[str]) -> list[str]:
    """pytest-xdist on one process per core (at most 4), a test file per process at a time
    (its module fixtures built once), unless the arguments choose: on the 2-core CI machine
    the suite took 5.1 minutes on 2 processes, about 7.5 on one (2026-12-19)."""
    if any(a == "-n" or a.startswith(("-n=", "--numprocesses")) or a == "no:xdist" for a in argv):
        return []
    return ["-n", str(max(1, min(4, os.cpu_count() or 1))), "--dist", "loadfile"]


def main(argv: list[str]) -> int:
    python = ensure_venv()
    ensure_chromium()
    (ROOT / "tests" / "artifacts").mkdir(exist_ok=True)
    cmd = [str(python), "-m", "pytest", "-p", "no:cacheprovider", *_parallel(argv), *(argv or [str(ROOT / "tests")])]
    print("+", " ".join(cmd), flush=True)
    return subprocess.run(cmd, cwd=ROOT).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
