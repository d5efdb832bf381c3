"""The results directory at scale: trajectory.zarr, agents.parquet, --save, the listed
verdict, stlagc_cli.results.open, a full disk and a killed run (issue 11)."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from typer.testing import CliRunner

from stlagc_cli import results
from stlagc_cli.cli import app
from stlagc_cli.limits import Limits
from stlagc_cli.outputs import results_dir as results_mod
from stlagc_cli.outputs import store as store_mod
from stlagc_cli.outputs import streaming as streaming_mod
from stlagc_cli.outputs.results_dir import write_results
from stlagc_cli.outputs.save import SaveSpec, parse_save, saved_columns, select_agents
from stlagc_cli.pipeline import check
from stlagc_cli.report import build_report, load_results
from stlagc_cli.simulation.integrate import simulate

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
runner = CliRunner()


@pytest.fixture(scope="module")
def rooms30(tmp_path_factory):
    result = check(SPECS / "rooms.yaml", {"N": 30})
    sim = simulate(result.plan, result.funnels)
    return result, sim, tmp_path_factory.mktemp("rooms30")


# ----------------------------------------------------------------------------- --save
def test_parse_save_known_answers():
    assert parse_save(None) == SaveSpec()
    assert parse_save("all") == SaveSpec(("x", "u", "rho", "funnel"), ("auto",))
    assert parse_save("rho,x@focus+worst:5+3..7") == SaveSpec(("x", "rho"), ("focus", "worst:5", "3..7"))
    assert parse_save("none@all").arrays == ()
    for bad in ("y", "x@worst", "x@1..", "x@first:3", ","):
        with pytest.raises(ValueError):
            parse_save(bad)


def test_select_agents_known_answers():
    ids = np.arange(1, 11)
    rob = np.array([5, 4, 3, 2, 1, 0.5, np.nan, 7, 8, 9], float)
    pick = lambda text, focus=(): list(ids[select_agents(parse_save(text), ids, rob, list(focus))])  # noqa: E731
    assert pick("x@all") == list(range(1, 11))
    assert pick("x@auto") == list(range(1, 11))  # 10 agents <= FULL_AGENTS
    assert pick("x@worst:3") == [5, 6, 7]  # NaN (unverified) counts as worst
    assert pick("x@focus+2..3", focus=[9]) == [2, 3, 9]
    assert pick("x@4") == [4]


def test_auto_keeps_focus_and_worst_beyond_full_agents(monkeypatch):
    monkeypatch.setattr("stlagc_cli.outputs.save.FULL_AGENTS", 5)
    monkeypatch.setattr("stlagc_cli.outputs.save.LARGE_DEFAULT", "focus+worst:2")
    ids = np.arange(1, 11)
    rob = np.arange(10.0)[::-1]
    assert list(ids[select_agents(SaveSpec(), ids, rob, [1])]) == [1, 9, 10]


@given(st.lists(st.integers(0, 3), min_size=1, max_size=30), st.data())
@settings(max_examples=60, deadline=None)
def test_saved_columns_concatenate_the_slices(widths, data):
    stops = np.cumsum(widths)
    slices = np.column_stack([stops - widths, stops])
    agents = np.array(sorted(data.draw(st.sets(st.integers(0, len(widths) - 1), min_size=1))))
    expect = [c for a in agents for c in range(slices[a, 0], slices[a, 1])]
    assert saved_columns(slices, agents).tolist() == expect


# ----------------------------------------------------------------------------- the store
def test_store_round_trip_full(rooms30):
    result, sim, tmp = rooms30
    out = tmp / "full"
    verdict = write_results(out, result, sim)
    r = results.open(out)
    assert r.complete and r.attrs["saved_agents"] == 30 and r.attrs["n_agents"] == 30
    np.testing.assert_array_equal(r.array("time"), sim.t)
    np.testing.assert_array_equal(r.array("x"), sim.x)
    np.testing.assert_array_equal(r.array("u"), sim.u)
    np.testing.assert_array_equal(r.array("rho_psi"), sim.rho_exact)
    np.testing.assert_array_equal(r.array("funnel_upper"), sim.upper)
    table = r.agents
    assert table["id"].tolist() == [a["id"] for a in verdict["agents"]]
    np.testing.assert_array_equal(table["robustness"], [a["robustness"] for a in verdict["agents"]])
    np.testing.assert_array_equal(table["gamma_0"], result.funnels.values["gamma_0"])
    np.testing.assert_array_equal(table["gamma_0_lo"], result.funnels.lo["gamma_0"])
    assert table["satisfied"].tolist() == [a["satisfied"] for a in verdict["agents"]]


def test_store_is_xarray_readable_with_named_dimensions(rooms30):
    pytest.importorskip("xarray")
    result, sim, tmp = rooms30
    out = tmp / "xr"
    write_results(out, result, sim, save=parse_save("x,rho@worst:4"))
    ds = results.open(out).to_xarray()
    assert ds["x"].dims == ("time", "state") and ds["rho_psi"].dims == ("time", "agent")
    assert ds.sizes["agent"] == 4 and "u" not in ds and "funnel_lower" not in ds
    kept = ds["agent"].values
    cols = result.plan.layout.agent_ids().tolist()
    np.testing.assert_array_equal(ds["rho_psi"].values, sim.rho_exact[:, [cols.index(i) for i in kept]])
    np.testing.assert_array_equal(ds["x"].values, sim.x[:, ds["state"].values])


def test_subset_store_feeds_the_report(rooms30):
    result, sim, tmp = rooms30
    out = tmp / "subset"
    write_results(out, result, sim, save=parse_save("all@2..4"))
    check_json, verdict, traj = load_results(out)
    assert traj["agent_ids"].tolist() == [2, 3, 4]
    # x is indexed by full-layout column: agent 3's own columns
    L = result.plan.layout
    a = L.agent_ids().tolist().index(3)
    lo, hi = L.agent_slices()[a]
    np.testing.assert_array_equal(traj["x"][:, list(range(lo, hi))], sim.x[:, lo:hi])
    with pytest.raises(KeyError, match="not saved"):
        traj["x"][:, [int(L.agent_slices()[0, 0])]]
    html = build_report(check_json, verdict, traj, focus=[3])
    assert "<svg" in html


def test_verdict_json_lists_the_worst_agents_beyond_the_limit(rooms30):
    result, sim, tmp = rooms30
    verdict = results_mod.make_verdict(result, sim)
    rob = np.array([a["robustness"] for a in verdict["agents"]], float)
    listed, columns = results_mod.verdict_and_columns(result, sim, limit=5)
    assert listed["summary"]["agents_listed"] == 5 and listed["summary"]["agents_table"] == "agents.parquet"
    got = sorted(a["robustness"] for a in listed["agents"])
    assert got == sorted(rob)[:5]
    ids = [a["id"] for a in listed["agents"]]
    assert ids == sorted(ids)
    by_id = {a["id"]: a for a in verdict["agents"]}
    assert all(a == by_id[a["id"]] for a in listed["agents"])  # the listed records are the full verdict's
    np.testing.assert_array_equal(columns["robustness"], rob)
    assert {k: v for k, v in listed["summary"].items() if k not in ("agents_listed", "agents_table")} \
        == verdict["summary"]
    whole, _ = results_mod.verdict_and_columns(result, sim, limit=100)
    assert whole["agents"] == verdict["agents"] and "agents_listed" not in whole["summary"]
    assert set(verdict) == {"scenario", "theorem", "guarantee", "summary", "agents", "warnings", "events", "contracts"}


def test_cli_save_option_and_bad_save(tmp_path):
    out = tmp_path / "o"
    res = runner.invoke(app, ["simulate", str(SPECS / "example1.yaml"), "--out", str(out), "--save", "rho@1"])
    assert res.exit_code == 0, res.output
    r = results.open(out)
    assert set(r.arrays) >= {"rho_psi", "rho_smooth"} and "x" not in r.arrays and r.attrs["saved_agents"] == 1
    res = runner.invoke(app, ["simulate", str(SPECS / "example1.yaml"), "--out", str(out), "--save", "y@all"])
    assert res.exit_code == 2 and "[bad-option]" in res.output and "Traceback" not in res.output


# ----------------------------------------------------------------------------- faults
def _disk_full_after_the_first_chunk(monkeypatch) -> None:
    """The store's writes fail with ENOSPC once the first chunk (4 samples) is on disk."""
    real = streaming_mod.RunStore.write

    def nearly_full(self, *rows):
        if self.rows:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(self, *rows)

    monkeypatch.setattr(streaming_mod.RunStore, "write", nearly_full)
    monkeypatch.setattr(streaming_mod, "time_chunk_for", lambda width: 4)


@pytest.mark.parametrize("where", ["stream", "table"])
def test_a_full_disk_is_exit_4_and_leaves_no_verdict(tmp_path, monkeypatch, where):
    out = tmp_path / "full"
    assert runner.invoke(app, ["simulate", str(SPECS / "example1.yaml"), "--out", str(out)]).exit_code == 0
    if where == "stream":  # the disk fills up after the first chunk of samples
        _disk_full_after_the_first_chunk(monkeypatch)
    else:  # ... or while the per-agent table is written, after the store
        def no_space(path, columns, writer=None):
            raise OSError(errno.ENOSPC, "No space left on device")

        monkeypatch.setattr(results_mod, "write_table", no_space)
    res = runner.invoke(app, ["simulate", str(SPECS / "example1.yaml"), "--out", str(out)])
    assert res.exit_code == 4, res.output
    assert "[disk-full]" in res.output and "Traceback" not in res.output
    assert not (out / "verdict.json").exists()
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]  # the half store is removed
    monkeypatch.undo()
    assert results.open(out).verdict is None


def test_sigkill_mid_run_never_leaves_a_complete_looking_directory(tmp_path):
    out = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "stlagc_cli", "simulate", str(SPECS / "rooms.yaml"),
                             "--set", "N=3000", "--out", str(out)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # Kill as soon as the run starts writing (the store's temporary directory appears), or
    # after a while if the machine is slow; either way the directory must not claim completeness.
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.is_dir() and any(p.name.startswith(".trajectory.zarr.") for p in out.iterdir()):
            break
        time.sleep(0.01)
    if proc.poll() is not None:
        pytest.skip("the run finished before it could be killed")
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    assert not (out / "verdict.json").exists()
    assert not (out / "trajectory.zarr").exists()  # still under its temporary name


def test_replace_directory_keeps_the_old_store_on_failure(tmp_path):
    target = tmp_path / "s"
    store_mod.replace_directory(target, lambda d: (d / "a").write_text("old"))

    def boom(d):
        (d / "a").write_text("new")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        store_mod.replace_directory(target, boom)
    assert (target / "a").read_text() == "old" and len(list(tmp_path.iterdir())) == 1
    store_mod.replace_directory(target, lambda d: (d / "b").write_text("new"))
    assert [p.name for p in target.iterdir()] == ["b"] and len(list(tmp_path.iterdir())) == 1


def test_old_npz_directories_still_load(tmp_path):
    (tmp_path / "check.json").write_text(json.dumps({"summary": {"ok": True}}))
    np.savez(tmp_path / "trajectory.npz", t=np.arange(3.0), x=np.zeros((3, 2)))
    _, verdict, traj = load_results(tmp_path)
    assert verdict is None and traj["t"].tolist() == [0.0, 1.0, 2.0]


# ----------------------------------------------------------------------------- streaming = in memory
def _strip_wall_time(verdict: dict) -> str:
    s = {k: v for k, v in verdict["summary"].items() if k not in ("agents_listed", "agents_table")}
    solver = {**s["solver"], "wall_time_s": 0, "phases_s": 0}
    return json.dumps({**verdict, "summary": {**s, "solver": solver}}, sort_keys=True)


@pytest.mark.parametrize("spec,sets", [("example1.yaml", None), ("robots.yaml", None), ("rooms.yaml", {"N": 40}),
                                       ("unicycles.yaml", None)])
def test_streamed_run_equals_the_in_memory_run(tmp_path, monkeypatch, spec, sets):
    """The streamed run (chunks of 8 samples, to disk from the first: HELD_BYTES 0) writes the
    very arrays and verdict of simulate()."""
    from stlagc_cli.run import RunOptions, run

    monkeypatch.setattr(streaming_mod, "time_chunk_for", lambda width: 8)
    streamed = run(SPECS / spec, sets, RunOptions(out=tmp_path / "s", limits=Limits(held_bytes=0)))
    result = check(SPECS / spec, sets)
    sim = simulate(result.plan, result.funnels)
    assert _strip_wall_time(streamed.verdict) == _strip_wall_time(results_mod.make_verdict(result, sim))
    r = results.open(tmp_path / "s")
    for name, field in (("x", "x"), ("u", "u"), ("rho_psi", "rho_exact"), ("rho_smooth", "rho_smooth"),
                        ("funnel_lower", "lower"), ("funnel_upper", "upper")):
        np.testing.assert_array_equal(r.array(name), np.asarray(getattr(sim, field)), err_msg=name)
    np.testing.assert_array_equal(r.array("time"), sim.t)
    assert r.trajectory()["x"].shape == sim.x.shape


@given(st.integers(1, 60), st.integers(1, 40), st.integers(0, 2**31 - 1), st.sampled_from([0, 1, 2]))
@settings(max_examples=40, deadline=None)
def test_robustness_from_a_store_equals_in_memory(K, A, seed, kind):
    """temporal_robustness reads a Zarr array in agent blocks: the same result as numpy."""
    import tempfile

    import zarr

    from stlagc_cli.monitor import temporal_robustness as verify

    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.1, 1.0, K)) - 0.1
    t[0] = 0.0
    values = rng.normal(size=(K, A))
    values[rng.random((K, A)) < 0.05] = np.inf
    a = rng.uniform(0, t[-1], A)
    b = a + rng.uniform(0, t[-1] / 2, A)
    spec = verify.TemporalSpec(np.full(A, kind, np.int8), a, b, np.zeros(A), rng.uniform(0, 2, A))
    with tempfile.TemporaryDirectory() as d:
        z = zarr.open_array(store=d, mode="w", shape=values.shape, chunks=(7, 5), dtype="float64", zarr_format=3)
        z[...] = values
        want = verify.temporal_robustness(t, values, spec, chunk_elems=50)
        got = verify.temporal_robustness(t, z, spec, chunk_elems=50)
    np.testing.assert_array_equal(got.robustness, want.robustness)
    np.testing.assert_array_equal(got.argtime, want.argtime)
    np.testing.assert_array_equal(got.empty_window, want.empty_window)
    assert got.message == want.message


def test_integrate_sink_streams_the_same_samples():
    """_integrate with a sink hands over exactly the rows it would have kept, in order."""
    from stlagc_cli.simulation import integrate as integ

    result = check(SPECS / "rooms.yaml", {"N": 5})
    sim = simulate(result.plan, result.funnels)
    rows = []
    sim2 = simulate(result.plan, result.funnels, stream=_ListStream(rows, 3))
    assert sim2.stats.steps == sim.stats.steps
    np.testing.assert_array_equal(np.concatenate([r[0] for r in rows]), sim.t)
    np.testing.assert_array_equal(np.concatenate([r[1] for r in rows]), sim.x)
    np.testing.assert_array_equal(np.concatenate([r[3] for r in rows]), sim.rho_exact)
    assert all(len(r[0]) == 3 for r in rows[:-1]) and integ  # chunks of time_chunk samples


class _ListStream:
    def __init__(self, rows, time_chunk):
        self.rows, self.time_chunk = rows, time_chunk

    def write(self, *arrays):
        self.rows.append([np.array(a) for a in arrays])

    def finish(self, samples):
        assert sum(len(r[0]) for r in self.rows) == samples
        keys = ("x", "u", "rho_psi", "rho_smooth")
        return {k: np.concatenate([r[i + 1] for r in self.rows]) for i, k in enumerate(keys)}


# ----------------------------------------------------------------------------- funnel bounds on demand
@given(st.integers(1, 30), st.integers(1, 25), st.integers(0, 2**31 - 1))
@settings(max_examples=40, deadline=None)
def test_funnel_bound_indexes_like_the_in_memory_arrays(K, A, seed):
    """FunnelBound, indexed by rows, columns, index arrays or ints, gives the very values of
    the (K, A) arrays an in-memory run computes (Funnels.gamma, then rho_max minus it)."""
    from stlagc_cli.simulation.funnel_bounds import funnel_bounds

    rng = np.random.default_rng(seed)
    g0 = rng.uniform(0.1, 5, A)
    values = {"rho_max": rng.uniform(0, 3, A), "gamma_0": g0, "gamma_inf": g0 * rng.uniform(0.01, 1, A),
              "l": rng.uniform(0, 2, A)}
    values["rho_max"][rng.random(A) < 0.2] = np.nan  # agents without a funnel
    t = np.sort(rng.uniform(0, 50, K))
    gamma = (values["gamma_0"] - values["gamma_inf"]) * np.exp(-values["l"] * t[:, None]) + values["gamma_inf"]
    want_lower = np.broadcast_to(values["rho_max"], (K, A)) - gamma
    want_upper = np.broadcast_to(values["rho_max"], (K, A))
    lower, upper = funnel_bounds(values, t)
    cols = rng.choice(A, size=rng.integers(1, A + 1), replace=False)
    k, a = int(rng.integers(K)), int(rng.integers(A))
    for got, want in ((lower, want_lower), (upper, want_upper)):
        assert got.shape == (K, A)
        np.testing.assert_array_equal(np.asarray(got), want)
        np.testing.assert_array_equal(got[k:], want[k:])
        np.testing.assert_array_equal(got[:, a:], want[:, a:])
        np.testing.assert_array_equal(got[:, cols], want[:, cols])
        np.testing.assert_array_equal(got.get_orthogonal_selection((slice(None), cols)), want[:, cols])
        np.testing.assert_array_equal(got[k], want[k])
        np.testing.assert_array_equal(got[k, a], want[k, a])
        np.testing.assert_array_equal(got[:, a], want[:, a])


def test_a_subset_run_streams_raw_and_publishes_compressed(tmp_path):
    """A run that keeps some agents streams into a raw (uncompressed) scratch group and
    publishes the kept ones compressed, funnel bounds included, with the in-memory values."""
    import zarr

    from stlagc_cli.run import RunOptions, run

    seen = {}
    real = streaming_mod.RunStore._open_group

    def spy(self):
        real(self)
        seen["codecs"] = [a.compressors for a in self.arrays.values()]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(streaming_mod.RunStore, "_open_group", spy)
        run(SPECS / "rooms.yaml", {"N": 20},  # streamed from the first chunk, as a big run is
            RunOptions(out=tmp_path / "s", save="all@3..7", limits=Limits(held_bytes=0)))
    assert seen["codecs"] == [()] * 4  # x, u, rho_psi, rho_smooth: scratch, raw
    result = check(SPECS / "rooms.yaml", {"N": 20})
    sim = simulate(result.plan, result.funnels)
    group = zarr.open_group(str(tmp_path / "s" / "trajectory.zarr"), mode="r", zarr_format=3)
    agents = np.flatnonzero(np.isin(result.plan.layout.agent_ids(), np.arange(3, 8)))
    for name, full in (("funnel_lower", sim.lower), ("funnel_upper", sim.upper), ("rho_psi", sim.rho_exact)):
        assert "blosc" in type(group[name].compressors[0]).__name__.lower()
        np.testing.assert_array_equal(group[name][...], np.asarray(full)[:, agents], err_msg=name)


def test_the_solver_statistics_split_the_run_time_into_phases(tmp_path):
    """stats.phases_s: the RHS, Jacobian, LU, solves, sampling and writing of a streamed
    run, each measured, none negative, summing to the integration's wall time."""
    from stlagc_cli.run import RunOptions, run
    from stlagc_cli.simulation.integrate import PHASES

    streamed = run(SPECS / "rooms.yaml", {"N": 30}, RunOptions(out=tmp_path / "s"))
    st = streamed.verdict["summary"]["solver"]
    phases = st["phases_s"]
    assert set(phases) == set(PHASES) | {"other"} and phases["waiting"] == 0.0
    assert all(v >= 0 for v in phases.values())
    assert sum(phases.values()) == pytest.approx(st["wall_time_s"], rel=1e-6, abs=1e-9)
    for name in ("rhs", "jacobian", "lu", "linear_solves", "samples", "writing"):  # a sparse BDF run does each
        assert phases[name] > 0, name
    in_memory = simulate(*(lambda r: (r.plan, r.funnels))(check(SPECS / "rooms.yaml", {"N": 30})))
    assert in_memory.stats.phases_s["writing"] == 0.0 and in_memory.stats.phases_s["rhs"] > 0


# ----------------------------------------------------------------------------- sampling in the background
@pytest.mark.parametrize("spec,sets", [("robots.yaml", None), ("rooms.yaml", {"N": 40})])
def test_background_sampling_writes_the_inline_runs_arrays(tmp_path, monkeypatch, spec, sets):
    """Sampled on a second thread (forced here at any size) in pieces of 8 samples that are
    written 24 at a time, a streamed run writes the very arrays and verdict of the inline
    run (24 samples a chunk), and says how it was sampled."""
    from stlagc_cli.run import RunOptions, run

    monkeypatch.setattr(streaming_mod, "time_chunk_for", lambda width: 24)
    writes = []
    real_write = streaming_mod.RunStore.write
    monkeypatch.setattr(streaming_mod.RunStore, "write", lambda self, t, *rows: (writes.append(len(t)),
                                                                                 real_write(self, t, *rows)))
    inline = run(SPECS / spec, sets, RunOptions(out=tmp_path / "inline"))
    threaded = run(SPECS / spec, sets, RunOptions(out=tmp_path / "threaded", limits=Limits(background_min_states=0)))
    assert inline.verdict["summary"]["solver"]["sampling"] == "inline"
    st = threaded.verdict["summary"]["solver"]
    assert st["sampling"] == "background" and st["phases_s"]["samples"] > 0 and st["phases_s"]["writing"] > 0
    main_thread = sum(v for k, v in st["phases_s"].items() if k not in ("samples", "writing"))
    assert main_thread == pytest.approx(st["wall_time_s"], rel=1e-6, abs=1e-9)
    strip = lambda v: {**v, "summary": {**v["summary"], "solver": {  # noqa: E731
        k: x for k, x in v["summary"]["solver"].items() if k not in ("wall_time_s", "phases_s", "sampling")}}}
    assert strip(threaded.verdict) == strip(inline.verdict)
    inline_writes = writes[:len(writes) // 2]
    assert writes == inline_writes * 2 and set(inline_writes[:-1]) == {24}  # the same writes, whole chunks
    a, b = results.open(tmp_path / "inline"), results.open(tmp_path / "threaded")
    for name in ("time", "x", "u", "rho_psi", "rho_smooth", "funnel_lower", "funnel_upper"):
        np.testing.assert_array_equal(b.array(name), a.array(name), err_msg=name)


def test_a_full_disk_while_sampling_in_the_background_is_disk_full(tmp_path, monkeypatch):
    """The worker thread's OSError (disk full) reaches the run as the located ``disk-full``
    (the command's exit 4, test_a_full_disk_is_exit_4_and_leaves_no_verdict), no verdict."""
    from stlagc_cli.diagnostics import StlagcError
    from stlagc_cli.run import RunOptions, run

    _disk_full_after_the_first_chunk(monkeypatch)
    out = tmp_path / "full"
    with pytest.raises(StlagcError) as caught:
        run(SPECS / "example1.yaml", None, RunOptions(out=out, limits=Limits(background_min_states=0)))
    assert caught.value.codes == ["disk-full"]
    assert not (out / "verdict.json").exists() and not list(out.glob(".trajectory.zarr.*"))


def test_background_sink_keeps_order_and_hands_over_the_first_error():
    from stlagc_cli.simulation.background import BackgroundSink

    seen = []

    def work(t, x):
        if t[0] == 3:
            raise ValueError("chunk 3")
        seen.append((t.copy(), x.copy()))

    sink = BackgroundSink(work, depth=1)
    buf = np.zeros((2, 3))
    for k in range(3):
        buf[:] = k  # the caller reuses its buffer: the sink must have copied it
        sink.put(np.array([k, k + 0.5]), buf)
    sink.close()
    assert [int(t[0]) for t, _ in seen] == [0, 1, 2] and all((x == k).all() for k, (_, x) in enumerate(seen))
    sink = BackgroundSink(work, depth=1)
    with pytest.raises(ValueError, match="chunk 3"):
        for k in range(3, 50):
            sink.put(np.array([k]), np.zeros((1, 1)))
        sink.close()
