"""Deployment over Zenoh (stlagc_cli/deploy): the wire, the slices' refusals, and real runs.

The runs start real processes (``stlagc launch``, ``stlagc agent``) talking over real Zenoh
sessions on 127.0.0.1, on ports the kernel picks; every process is bounded in time and reaped.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stlagc_cli.deploy import wire
from stlagc_cli.diagnostics import StlagcError

ROOT = Path(__file__).resolve().parents[1]
PYTHON = [sys.executable, "-m", "stlagc_cli"]


# ------------------------------------------------------------------------------ the wire
def test_wire_round_trip() -> None:
    values = np.array([1.5, -2.25, np.pi, 1e-300])
    payload = wire.encode(7, 0.1 + 0.2, 2**40 + 3, values)
    assert len(payload) == wire.HEADER.size + 8 * len(values) and payload[:4] == b"STLG"
    m = wire.decode(payload)
    assert (m.agent, m.t, m.seq) == (7, 0.1 + 0.2, 2**40 + 3)
    assert np.array_equal(m.values, values)
    assert wire.key("rooms", 3, "state") == "stlagc/rooms/3/state"
    assert wire.key("rooms", wire.PLANT_ID, "status") == "stlagc/rooms/plant/status"


def test_wire_refuses_another_version_or_format() -> None:
    payload = bytearray(wire.encode(1, 0.0, 0, [1.0]))
    payload[4] = wire.VERSION + 1
    with pytest.raises(wire.WireError, match="version 2"):
        wire.decode(bytes(payload))
    with pytest.raises(wire.WireError, match="magic"):
        wire.decode(b"XXXX" + bytes(payload[4:]))
    with pytest.raises(wire.WireError, match="does not hold"):
        wire.decode(wire.encode(1, 0.0, 0, [1.0, 2.0])[:-8])


# ------------------------------------------------------------------------------ scenarios
def _robots(tmp: Path, period: float = 1 / 30, network: str | None = None) -> Path:
    text = (ROOT / "specs" / "robots.yaml").read_text().replace(
        "\noptions:\n", f"\noptions:\n  control: {{period: {period!r}}}\n  simulation: {{resolution: 0.01}}\n", 1)
    if network:
        text += f"\nnetwork: {network}\n"
    path = tmp / "robots_deployed.yaml"
    path.write_text(text)
    return path


def _rooms(tmp: Path, linked: bool = True) -> Path:
    """20 rooms at 500 Hz for 0.1 s; ``linked``: with the links the tasks need (rooms 3-19, 4-20)."""
    text = (ROOT / "specs" / "rooms.yaml").read_text().replace(
        "\noptions:\n", "\noptions:\n  control: {period: 0.002}\n  simulation: {horizon: 0.1, resolution: 0.001}\n", 1)
    if linked:
        text += "\ncommunication:\n  - [3, 19]\n  - [4, 20]\n"
    path = tmp / "rooms_deployed.yaml"
    path.write_text(text)
    return path


def _simulate(spec: Path, out: Path, sets=()) -> None:
    from stlagc_cli.language.overrides import parse_sets
    from stlagc_cli.run import RunOptions, run

    run(spec, parse_sets(list(sets)), RunOptions(out=out))


def _arrays(out: Path) -> dict:
    from stlagc_cli.results import load_directory

    r = load_directory(out)
    return {k: np.asarray(r.arrays[k][:]) for k in ("time", "x", "u")} | {"verdict": r.verdict}


def _launch(spec: Path, out: Path, *args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(PYTHON + ["launch", str(spec), "--out", str(out), *args, "--timeout", str(timeout)],
                          capture_output=True, text=True, timeout=timeout + 30)


# ------------------------------------------------------------------------------ refusals
def test_an_agent_reading_a_state_it_cannot_receive_is_refused(tmp_path: Path) -> None:
    from stlagc_cli.deploy.common import checked
    from stlagc_cli.deploy.slice import agent_slice

    result = checked(_rooms(tmp_path, linked=False), {"N": 20.0})
    with pytest.raises(StlagcError) as info:
        agent_slice(result, 3)
    d = info.value.diagnostics[0]
    assert d.code == "deploy-failed" and "agent 3's controller needs agent 19's state" in d.message
    assert "[3, 19]" in d.hint and d.span.line > 0
    agent_slice(checked(_rooms(tmp_path), {"N": 20.0}), 3)  # the links added: deployable


def test_a_continuous_agent_is_refused() -> None:
    from stlagc_cli.deploy.common import checked
    from stlagc_cli.deploy.slice import agent_slice

    with pytest.raises(StlagcError, match="agent 2's controller is continuous") as info:
        agent_slice(checked(ROOT / "specs" / "robots.yaml", None), 2)
    assert info.value.diagnostics[0].code == "deploy-failed"


# ------------------------------------------------------------------------------ real runs
pytest.importorskip("zenoh")


def test_lockstep_robots_over_a_lossy_network_equal_simulate(tmp_path: Path) -> None:
    spec = _robots(tmp_path, 0.02, "{delay: 0.01, jitter: 0.03, loss: 0.3, seed: 11}")
    _simulate(spec, tmp_path / "sim")
    run = _launch(spec, tmp_path / "dep", "--lockstep")
    assert run.returncode in (0, 1), run.stderr
    a, b = _arrays(tmp_path / "sim"), _arrays(tmp_path / "dep")
    assert a["x"].shape == b["x"].shape and len(a["time"]) > 50
    assert np.max(np.abs(a["x"] - b["x"])) <= 1e-9 and np.max(np.abs(a["u"] - b["u"])) <= 1e-9
    messages = json.loads((tmp_path / "dep" / "messages.json").read_text())
    sent = sum(link["sent"] for link in messages["links"])
    lost = sum(link["lost"] for link in messages["links"])
    assert sent > 500 and sent - lost == sum(link["received"] for link in messages["links"])
    assert abs(lost / sent - 0.3) <= 3 * math.sqrt(0.3 * 0.7 / sent)  # the declared rate, within 3 sigma
    assert all(link["age_s"]["p50"] >= 0.01 for link in messages["links"])  # never younger than the delay
    codes = {f["code"] for f in b["verdict"]["guarantee"]["failed"]}
    assert "sampled-control" in codes and "deployed" not in codes  # nobody was killed


def test_lockstep_twenty_rooms_equal_simulate(tmp_path: Path) -> None:
    spec = _rooms(tmp_path)
    _simulate(spec, tmp_path / "sim", ["N=20"])
    run = _launch(spec, tmp_path / "dep", "--lockstep", "--set", "N=20")
    assert run.returncode in (0, 1), run.stderr
    a, b = _arrays(tmp_path / "sim"), _arrays(tmp_path / "dep")
    assert a["x"].shape == b["x"].shape == (len(a["time"]), 20)
    assert np.max(np.abs(a["x"] - b["x"])) <= 1e-9


def test_a_killed_agent_is_held_and_named_and_a_late_agent_is_waited_for(tmp_path: Path) -> None:
    """In real time (``--realtime --speed 2``): the kill, the late agent and the message log."""
    from stlagc_cli.deploy.launch import launch

    spec = _robots(tmp_path)
    code, err = launch(spec, tmp_path / "dep", [], False, 2.0, [(3, 0.5)], 120.0, late={2: 1.0})
    assert code in (0, 1), err
    b = _arrays(tmp_path / "dep")
    assert np.isfinite(b["x"]).all() and np.isfinite(b["u"]).all()  # the late agent: no NaN, the others waited
    failed = {f["code"]: f for f in b["verdict"]["guarantee"]["failed"]}
    assert failed["deployed"]["agents"] == [3] and 0.5 <= failed["deployed"]["t_first"] < 0.5 + 1 / 30 + 1e-9
    messages = json.loads((tmp_path / "dep" / "messages.json").read_text())
    # real time is not reproducible (a late input is a miss, the previous input held): the run's length varies
    n = messages["instants"]
    assert messages["mode"] == "realtime" and n > 20 and messages["publish_lag_s"]["p50"] >= 0
    for agent in messages["agents"]:  # every agent's instants: met or counted as missed
        assert 0 <= agent["deadline_misses"] <= n and agent["input_latency_s"]["p50"] > 0
    three = next(a for a in messages["agents"] if a["id"] == 3)
    assert three["status_timed_out"] and three["gone_at"] == failed["deployed"]["t_first"]
    # agent 3's input is held from its death on (robot inputs: 3 columns per robot)
    after = b["time"] > three["gone_at"] + 1e-9
    held = b["u"][after][:, 6:9]
    assert after.sum() > 2 and np.ptp(held, axis=0).max() == 0.0


def test_an_unreachable_plant_is_a_clear_error_not_a_hang(tmp_path: Path) -> None:
    from stlagc_cli.deploy.bus import free_port

    spec = _robots(tmp_path)
    start = time.monotonic()
    run = subprocess.run(PYTHON + ["agent", str(spec), "--id", "1", "--connect", f"tcp/127.0.0.1:{free_port()}",
                                   "--timeout", "1.5"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 1 and "no plant answered within 1.5 s" in run.stderr and "deploy-failed" in run.stderr
    assert "Traceback" not in run.stderr and time.monotonic() - start < 30
    bad = subprocess.run(PYTHON + ["agent", str(spec), "--id", "1", "--connect", "nonsense"], capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 1 and "'nonsense' is not a Zenoh endpoint" in bad.stderr
    none = subprocess.run(PYTHON + ["agent", str(spec), "--id", "1"], capture_output=True, text=True, timeout=60)
    assert none.returncode == 1 and "no --listen and no --connect" in none.stderr
    # without the optional extra: the install hint, not a traceback
    blocked = (f"import sys; sys.modules['zenoh'] = None; sys.argv = ['stlagc', 'agent', {str(spec)!r}, '--id', '1', "
               "'--connect', 'tcp/127.0.0.1:9']; from stlagc_cli.cli import main; main()")
    missing = subprocess.run([sys.executable, "-c", blocked], capture_output=True, text=True, timeout=60)
    assert missing.returncode == 1 and "pip install 'stlagc[deploy]'" in missing.stderr, missing.stderr


def test_emitted_agent_controller_is_the_library_s_on_a_recorded_run(tmp_path: Path) -> None:
    import importlib.util

    from stlagc_cli.deploy.common import checked
    from stlagc_cli.deploy.slice import agent_slice

    spec = _robots(tmp_path)
    _simulate(spec, tmp_path / "sim")
    run = _arrays(tmp_path / "sim")
    result = checked(spec, None)
    for agent in (1, 3):
        target = tmp_path / f"agent{agent}.py"
        cli = subprocess.run(PYTHON + ["compile", str(spec), "--emit-agent", str(agent), "-o", str(target)],
                             capture_output=True, text=True, timeout=120)
        assert cli.returncode == 0, cli.stderr
        text = target.read_text()
        assert "import stlagc" not in text and "from stlagc" not in text
        # numpy only: the program loads with scipy blocked
        probe = ("import sys, importlib.util\nsys.modules['scipy'] = None\n"
                 f"s = importlib.util.spec_from_file_location('a', {str(target)!r}); "
                 "m = importlib.util.module_from_spec(s)\n"
                 "sys.modules['a'] = m; s.loader.exec_module(m); print(m.NEIGHBOURS, m.PERIOD)")
        out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
        sl = agent_slice(result, agent)
        assert out.returncode == 0 and out.stdout.split() == [*str(sl.neighbours).split(), repr(sl.period)], out.stderr
        s = importlib.util.spec_from_file_location(f"agent{agent}", target)
        module = importlib.util.module_from_spec(s)
        sys.modules[s.name] = module
        s.loader.exec_module(module)
        controller, worst, moving = module.Controller(), 0.0, 0
        for t, x in zip(run["time"], run["x"]):
            mine = controller.step(t, x[sl.state_cols], {j: x[c] for j, c in sl.neighbour_cols.items()})
            library = sl.input(t, x[sl.state_cols], {j: x[c] for j, c in sl.neighbour_cols.items()})
            worst = max(worst, float(np.max(np.abs(mine - library))))
            moving += bool(np.any(library != 0))
        assert worst <= 1e-12 and moving > len(run["time"]) // 2


def test_ctrl_c_stops_every_process_with_exit_130(tmp_path: Path) -> None:
    import signal

    spec = _robots(tmp_path)
    out = tmp_path / "dep"
    launch = subprocess.Popen(PYTHON + ["launch", str(spec), "--out", str(out), "--realtime", "--speed", "0.05",
                                        "--timeout", "120"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end and len(_processes_of(spec)) < 7:  # launch, the plant, five agents
            time.sleep(0.2)
        assert len(_processes_of(spec)) == 7
        time.sleep(1.0)
        launch.send_signal(signal.SIGINT)
        _, err = launch.communicate(timeout=30)
        assert launch.returncode == 130, err
        assert "Traceback" not in err
        end = time.monotonic() + 10
        while time.monotonic() < end and _processes_of(spec):
            time.sleep(0.1)
        assert _processes_of(spec) == []  # no orphan
    finally:
        if launch.poll() is None:
            launch.kill()
            launch.wait()
        for pid in _processes_of(spec):
            import os

            os.kill(pid, signal.SIGKILL)


def _processes_of(spec: Path) -> list[int]:
    """Pids of the running processes whose command line names ``spec`` (this test's own file)."""
    found = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                cmd = (proc / "cmdline").read_bytes().split(b"\0")
                state = (proc / "stat").read_text().split(") ")[-1][0]
            except OSError:
                continue
            if str(spec).encode() in cmd and state != "Z":
                found.append(int(proc.name))
    return found
