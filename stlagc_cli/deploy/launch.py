"""``stlagc launch SPEC --out DIR``: the plant and one process per agent on this machine.

The plant listens on a free port of 127.0.0.1; every agent connects to it
(``sys.executable -m stlagc_cli agent ...``). The launcher waits for the plant, kills an agent
when the plant's status asks for it (``--kill ID@T``: the plant raises ``kill_request`` at
that agent's first instant at or after ``T``), and stops every process it started when the
plant is done, fails, or the user presses Ctrl-C (then ``KeyboardInterrupt`` propagates:
exit 130). No process outlives it.
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import time

from . import wire
from .bus import deploy_error, free_port, inbox, open_session


def parse_kill(text: str) -> tuple[int, float]:
    """``ID@T`` -> ``(id, t)``; a ``deploy-failed`` error otherwise."""
    try:
        who, when = text.split("@")
        return int(who), float(when)
    except ValueError:
        raise deploy_error(f"--kill {text}: expected ID@T, e.g. --kill 3@5.0") from None


def _stop(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    end = time.monotonic() + 3.0
    for p in procs:
        try:
            p.wait(timeout=max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def launch(spec, out, sets: list[str] | None = None, lockstep: bool = True, speed: float = 1.0, kills=(),
           timeout: float = 600.0, late: dict | None = None, log=None):
    """Run the deployment of ``spec`` on this machine; returns ``(plant exit code, plant's
    stderr text)``. ``sets``: ``NAME=VALUE`` strings (``--set``), passed on to every process;
    ``kills``: ``(id, t)`` pairs; ``late``: agent id -> seconds its process starts after the others
    (the tests' late agent); ``timeout``: wall seconds for the whole run."""
    from ..language.overrides import parse_sets
    from .common import checked

    from .slice import refuse

    result = checked(spec, parse_sets(list(sets or [])))
    plan = result.plan
    for i in range(plan.layout.n_agents):  # refused here, before a single process starts
        refuse(result, i)
    ids = [int(i) for i in plan.layout.agent_ids()]
    kills = dict(kills)
    for k in kills:
        if k not in ids:
            raise deploy_error(f"--kill {k}@...: the scenario has no agent {k}")
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    sets_args = [a for item in (sets or []) for a in ("--set", item)]
    python = [sys.executable, "-m", "stlagc_cli"]
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    procs: list[subprocess.Popen] = []
    agents: dict[int, subprocess.Popen] = {}
    session = None
    try:
        plant_cmd = python + ["plant", str(spec), "--out", str(out), "--listen", endpoint, *sets_args]
        plant_cmd += ["--lockstep"] if lockstep else ["--realtime", "--speed", repr(speed)]
        for k, t in kills.items():
            plant_cmd += ["--kill", f"{k}@{t!r}"]
        plant = subprocess.Popen(plant_cmd, env=env, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
        procs.append(plant)
        session = open_session(connect=[endpoint])
        status = inbox(session, [wire.key(plan.name, wire.PLANT_ID, "status")])
        start = time.monotonic()
        waiting = dict(late or {})
        for i in ids:
            if i not in waiting:
                agents[i] = subprocess.Popen(python + ["agent", str(spec), "--id", str(i), "--connect", endpoint,
                                                       *sets_args], env=env, stdout=subprocess.DEVNULL,
                                             stderr=subprocess.DEVNULL)
                procs.append(agents[i])
        killed = set()
        while plant.poll() is None:
            now = time.monotonic()
            if now - start > timeout:
                raise deploy_error(f"the deployment did not finish within {timeout:g} s")
            for i, delay in list(waiting.items()):
                if now - start >= delay:
                    del waiting[i]
                    agents[i] = subprocess.Popen(python + ["agent", str(spec), "--id", str(i), "--connect", endpoint,
                                                           *sets_args], env=env, stdout=subprocess.DEVNULL,
                                                 stderr=subprocess.DEVNULL)
                    procs.append(agents[i])
            try:
                _, payload = status.get(timeout=0.02)
            except queue.Empty:
                continue
            request = int(wire.decode(payload).values[2])
            if request in agents and request not in killed:
                agents[request].send_signal(signal.SIGKILL)
                killed.add(request)
        err = plant.stderr.read() if plant.stderr else ""
        return plant.returncode, err
    finally:
        if session is not None:
            session.close()
        _stop(procs)
        if procs and procs[0].stderr:
            procs[0].stderr.close()
