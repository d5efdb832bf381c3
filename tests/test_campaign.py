"""Campaigns on real Dask parts: a LocalCluster, a `dask scheduler` with `dask worker` processes on
127.0.0.1, a worker killed mid-sweep, an interrupted campaign resumed; all bounded and cleaned up."""

from __future__ import annotations

import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

from stlagc_cli.campaign import prepare  # noqa: E402
from stlagc_cli.compiler.sweep_design import sample_rng  # noqa: E402
from stlagc_cli.campaign.engine import RUNS, done_batches, run_campaign, sequential  # noqa: E402
from stlagc_cli.campaign.summary import wilson_interval  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "tests" / "data" / "sweep_example1.yaml"
VOLATILE = {"wall_time_s"}


@pytest.fixture(scope="module")
def ctx():
    return prepare(SPEC)


@pytest.fixture(scope="module")
def reference(ctx):
    """The campaign run sample by sample in this process: what every engine must reproduce."""
    return sequential(ctx, range(ctx.design.samples))


def _same_table(rows: list[dict], table) -> None:
    got = table.sort_by("sample").to_pylist()
    assert [r["sample"] for r in got] == list(range(len(rows)))
    for want, have in zip(rows, got):
        for key, value in want.items():
            if key in VOLATILE:
                continue
            other = have[key]
            if isinstance(value, float) and math.isnan(value):
                assert isinstance(other, float) and math.isnan(other), (key, value, other)
            else:
                assert other == value, (want["sample"], key, value, other)


def test_sample_randomness_depends_on_seed_and_index_only(ctx):
    a = ctx.design.draw(5)
    assert np.array_equal(a, ctx.design.draw(5))
    assert not np.array_equal(a, ctx.design.draw(6))
    assert np.array_equal(sample_rng(3, 5).random(3), sample_rng(3, 5).random(3))


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(12, 12)
    assert abs(lo - 0.757506) < 1e-6 and hi == 1.0
    lo, hi = wilson_interval(5, 10)
    assert abs(lo - 0.236593) < 1e-6 and abs(hi - 0.763407) < 1e-6
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_a_local_cluster_of_two_workers_gives_the_sequential_table(ctx, reference, tmp_path):
    summary = run_campaign(ctx, tmp_path, workers=2)
    _same_table(reference, pq.read_table(tmp_path / RUNS))
    assert summary["samples"] == ctx.design.samples
    assert summary["satisfied"] == sum(r["all_satisfied"] for r in reference)
    assert (tmp_path / "summary.json").is_file()


def _worker_timers(dask_worker):
    w = dask_worker
    return {"profile": "profile" in w.periodic_callbacks,
            "tick_ms": w.periodic_callbacks["tick"].callback_time}


def test_local_workers_run_without_the_profiler_and_with_slow_loop_timers():
    """Each event-loop wake-up of a worker takes the GIL from its task (engine.WORKER_CONFIG)."""
    from stlagc_cli.campaign.engine import _client

    client, cluster = _client(None, 1)
    try:
        timers = list(client.run(_worker_timers).values())
    finally:
        client.close()
        cluster.close()
    assert timers == [{"profile": False, "tick_ms": 1000}]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask_bin(name: str) -> list[str]:
    exe = shutil.which("dask", path=os.path.dirname(sys.executable)) or shutil.which("dask")
    if exe is None:
        pytest.skip("the dask command is not installed")
    return [exe, name]


@pytest.fixture
def real_cluster(tmp_path):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1, killed at the end whatever happens."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    procs = [subprocess.Popen(_dask_bin("scheduler") + ["--host", "127.0.0.1", "--port", str(port),
                                                        "--dashboard-address", ":0", "--no-show"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                              start_new_session=True)]
    try:
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:
            try:
                Client(address, timeout="2s").close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    pytest.fail("the dask scheduler did not start within 60 s")
                time.sleep(0.5)
        for k in range(2):
            procs.append(subprocess.Popen(_dask_bin("worker") + [address, "--nthreads", "1", "--nworkers", "1",
                                                                 "--no-dashboard", "--name", f"w{k}",
                                                                 "--local-directory", str(tmp_path / f"w{k}")],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                                          start_new_session=True))
        with Client(address, timeout="10s") as c:
            c.wait_for_workers(2, timeout=90)
        yield address, procs
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
        for p in procs:
            p.wait(timeout=30)


@pytest.mark.slow
def test_a_real_scheduler_survives_a_killed_worker_and_every_sample_arrives_once(ctx, reference, real_cluster,
                                                                                 tmp_path):
    address, procs = real_cluster
    killed = []

    def kill_one(batch, rows):
        if not killed:
            os.killpg(procs[1].pid, signal.SIGKILL)  # worker w0 dies mid-campaign
            killed.append(batch)

    out = tmp_path / "camp"
    run_campaign(ctx, out, scheduler=address, on_batch=kill_one)
    assert killed
    table = pq.read_table(out / RUNS)
    assert sorted(table.column("sample").to_pylist()) == list(range(ctx.design.samples))  # once each
    _same_table(reference, table)


def test_an_interrupted_campaign_resumes_without_redoing_or_duplicating(ctx, reference, tmp_path):
    class Stop(KeyboardInterrupt):
        pass

    seen = []

    def interrupt(batch, rows):
        seen.append(batch)
        if len(seen) == 2:
            raise Stop

    with pytest.raises(Stop):
        run_campaign(ctx, tmp_path, workers=1, on_batch=interrupt)
    first = done_batches(tmp_path)
    assert len(first) == 2 and not (tmp_path / "summary.json").exists()
    from stlagc_cli.diagnostics import UsageError

    with pytest.raises(UsageError):
        run_campaign(ctx, tmp_path, workers=1)  # not without --resume
    redone = []
    run_campaign(ctx, tmp_path, workers=1, resume=True, on_batch=lambda b, rows: redone.append(b))
    assert not set(redone) & first
    _same_table(reference, pq.read_table(tmp_path / RUNS))


def test_the_falsifier_spends_its_budget_and_keeps_the_worst(ctx):
    import dataclasses

    from stlagc_cli.campaign.falsify import falsify, local_evaluator, objective
    from stlagc_cli.language.sweep import Falsify

    design = dataclasses.replace(ctx.design, falsify=Falsify(budget=10, population=5, sigma0=0.5))
    c = dataclasses.replace(ctx, design=design)
    out = falsify(c, local_evaluator(c))
    assert out["evaluations"] == 10 == len(out["rows"]) == len(out["curve"])
    assert all(b <= a for a, b in zip(out["curve"], out["curve"][1:]))
    scores = [objective(r, "robustness") for r in out["rows"]]
    assert out["best_objective"] == min(scores) == out["curve"][-1]
    # candidates stay inside the declared box, and the search is reproducible from the seed
    lo, hi = design.box()
    for r in out["rows"]:
        v = np.array([r[d.name] for d in design.dimensions])
        assert np.all(v >= lo - 1e-12) and np.all(v <= hi + 1e-12)
    again = falsify(c, local_evaluator(c))
    assert again["curve"] == out["curve"]
