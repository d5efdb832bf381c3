"""`stlagc sweep` as a user runs it: the real CLI process interrupted with SIGINT and resumed,
`--falsify` with `DIR/worst.yaml` reproduced by `stlagc simulate` bit for bit, `--sample K -o`,
and the command's usage errors."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

from stlagc_cli.campaign import prepare  # noqa: E402
from stlagc_cli.campaign.engine import BATCHES, FALSIFY, RUNS, WORST, done_batches  # noqa: E402
from stlagc_cli.campaign.sample import run_sample  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "tests" / "data" / "sweep_example1.yaml"
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _stlagc(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stlagc_cli", *args], capture_output=True, text=True, env=ENV,
                          timeout=timeout, cwd=ROOT)


def _simulated_min_robustness(scenario: Path, out: Path) -> float:
    got = _stlagc("simulate", str(scenario), "--out", str(out), "--json")
    assert got.returncode in (0, 1), got.stderr
    return json.loads(got.stdout)["min_robustness"]


@pytest.mark.slow
def test_ctrl_c_stops_the_cli_cleanly_and_resume_completes_each_sample_once(tmp_path):
    out = tmp_path / "camp"
    samples = 160  # 80 batches of 2 (~0.1 s a sample): the run would last ~40x the time to its second batch
    proc = subprocess.Popen([sys.executable, "-m", "stlagc_cli", "sweep", str(SPEC), "--out", str(out),
                             "--workers", "1", "--samples", str(samples)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(done_batches(out)) < 2:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no batch finished within 120 s"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C on a terminal does: the whole group, workers included
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err, err  # no worker prints its KeyboardInterrupt
    kept = done_batches(out)
    assert kept and len(kept) < samples // 2, "the interrupt came after the end"
    assert not (out / "summary.json").exists() and not (out / RUNS).exists()
    assert not list((out / BATCHES).glob("*.tmp*")), "a partial batch file was left behind"
    again = _stlagc("sweep", str(SPEC), "--out", str(out), "--workers", "1", "--samples", str(samples))
    assert again.returncode == 2 and "[campaign-exists]" in again.stderr  # not without --resume
    resumed = _stlagc("sweep", str(SPEC), "--out", str(out), "--workers", "2", "--samples", str(samples),
                      "--resume")
    assert resumed.returncode == 0, resumed.stderr
    table = pq.read_table(out / RUNS)
    assert table.column("sample").to_pylist() == list(range(samples))  # each exactly once, in order
    ctx = prepare(SPEC)
    rows = table.to_pylist()
    for k in (0, 1, samples // 2, samples - 1):  # kept before the interrupt, and computed after it
        want = run_sample(ctx, k)
        assert rows[k]["min_robustness"] == want["min_robustness"] and rows[k]["steps"] == want["steps"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["samples"] == samples == summary["satisfied"]


def test_falsify_writes_its_table_curve_and_a_worst_yaml_that_simulate_reproduces_bit_for_bit(tmp_path):
    out = tmp_path / "camp"
    got = _stlagc("sweep", str(SPEC), "--out", str(out), "--workers", "2", "--samples", "6", "--falsify")
    assert got.returncode == 0, got.stderr
    assert "falsification:" in got.stdout
    summary = json.loads((out / "summary.json").read_text())
    fals = summary["falsification"]
    candidates = pq.read_table(out / FALSIFY).to_pylist()
    assert fals["evaluations"] == len(candidates) == len(fals["curve"]) == 60  # the default budget
    curve = [math.inf if v is None else v for v in fals["curve"]]
    assert all(b <= a for a, b in zip(curve, curve[1:]))
    runs = pq.read_table(out / RUNS).to_pylist()
    assert [r["sample"] for r in candidates] == list(range(6, 66))  # numbered after the samples
    scored = [r for r in runs + candidates if r["min_robustness"] is not None and math.isfinite(r["min_robustness"])]
    worst = min(scored, key=lambda r: r["min_robustness"])
    # started at the worst Monte-Carlo sample, the search can only improve on it
    assert fals["best_objective"] <= min(r["min_robustness"] for r in runs)
    assert fals["best_objective"] == worst["min_robustness"] and fals["best_sample"] == worst["sample"]
    assert _simulated_min_robustness(out / WORST, tmp_path / "worst") == worst["min_robustness"]  # bitwise


def test_sample_k_writes_a_scenario_simulate_reproduces(tmp_path):
    ctx = prepare(SPEC)
    k = 7
    got = _stlagc("sweep", str(SPEC), "--sample", str(k), "-o", str(tmp_path / "s.yaml"))
    assert got.returncode == 0, got.stderr
    assert _simulated_min_robustness(tmp_path / "s.yaml", tmp_path / "s") == run_sample(ctx, k)["min_robustness"]


@pytest.mark.parametrize("args, needle", [
    (["--sample", "3"], "needs -o FILE"),
    (["-o", "x.yaml"], "needs --sample K"),
    ([], "needs --out DIR"),
    (["--out", "d", "--samples", "0"], "without --falsify"),
])
def test_contradictory_options_are_usage_errors(args, needle, tmp_path):
    got = _stlagc("sweep", str(SPEC), *args)
    assert got.returncode == 2 and needle in got.stderr and "[bad-option]" in got.stderr, got.stderr


def test_a_scenario_without_a_campaign_is_no_sweep():
    got = _stlagc("sweep", str(ROOT / "specs" / "example1.yaml"), "--out", "unused")
    assert got.returncode == 1 and "[no-sweep]" in got.stderr, got.stderr
