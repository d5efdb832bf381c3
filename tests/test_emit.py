"""``stlagc compile SPEC.yaml --emit sim.py``: the standalone program reproduces ``simulate``.

Every emitted program is run for real in a subprocess, under an import blocker that makes
``import stlagc_cli`` fail (so it provably needs only numpy and scipy), and its ``t, x, u``
are compared with :func:`stlagc_cli.simulation.integrate.simulate` run in this process, to 1e-6
relative, and bit for bit (the program runs the library's closed loop, its source copied).
The subprocesses of all scenarios start together and run while the in-process simulations
do, so the slowest (robots) sets the wall time.
"""

from __future__ import annotations

import ast
import dataclasses
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from stlagc_cli import pipeline
from stlagc_cli.cli import app
from stlagc_cli.diagnostics import StlagcError, UsageError
from stlagc_cli.emit import emit_program
from stlagc_cli.simulation.integrate import simulate

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"

#: Runs the program with ``stlagc_cli`` unimportable: sys.argv[1] is the program, the rest its arguments.
BLOCKER = ("import runpy, sys; sys.modules['stlagc_cli'] = None; prog = sys.argv[1]; sys.argv = sys.argv[1:]; "
           "runpy.run_path(prog, run_name='__main__')")

MIXED = textwrap.dedent("""\
    # Emitter coverage: an expression model, a linear model, a single integrator with a 'true'
    # task, per-member constants, min/sqrt/pow/exp/sin/cos, smoothing, F, G and F G tasks.
    scenario:
      name: mixed
      description: emitter coverage
    parameters:
      c: 0.01
    options:
      smoothing: 0.02
    agents:
      - name: a
        ids: 1..3
        state: {x: 1}
        dynamics:
          model: expression
          f: {x: "-0.1*x + 0.05*sin(x)"}
          g: [["1 + 0.1*exp(-x^2)"]]
        initial:
          - {for: 1, x: 0.5}
          - {for: 2, x: 0.6}
          - {for: 3, x: 0.1}
        tasks:
          - for: 1
            task: "F[0,8] (x[1] - x[2] <= 1) and (sqrt(4 - (x[1] - 2)^2) >= 1) and (min(x[1], 3 - x[1]) >= 0.2)"
          - {for: "2..3", task: "G[0,10] (abs(x[i] - 0.1*i) <= 1 + 0.5*i)"}
      - name: b
        ids: 4..5
        state: {y: 2}
        dynamics:
          model: linear
          A: [[-0.1, 0], [0, -0.2]]
          B: [[1, 0], [0, 1]]
        coupling: {terms: {y: ["c*x[1]", "c*cos(x[2])"]}}
        initial: {y: [0.5, 1.5]}
        task: "F[0,10] G[0,2] (norm(y[i] - [1, 2]) <= 1.5 + 0.1*i)"
      - name: c
        ids: 6
        state: {z: 1}
        dynamics: {model: single_integrator, params: {gain: 1.5}}
        initial: {z: 0}
        task: "G[0,10] true"
    communication:
      - [1, 2]
    """)

# (case name, spec, --set, perturbation of x0 passed with --x0 or None); robots first: it is the slowest.
CASES = [
    ("robots", SPECS / "robots.yaml", {}, None),
    ("rooms20", SPECS / "rooms.yaml", {"N": 20.0}, None),
    ("example1", SPECS / "example1.yaml", {}, None),
    ("example1-x0", SPECS / "example1.yaml", {}, 0.05),
    ("unicycles", SPECS / "unicycles.yaml", {}, None),
    ("mixed", None, {}, None),
    # stops where g g^T becomes singular (a room driven to its heater's temperature)
    ("singular", Path(__file__).resolve().parent / "data" / "hotter_than_heater.yaml", {}, None),
    # the same room with a looser Newton tolerance (options.simulation.newton_tol, carried
    # into the program): an implicit step now lands on the funnel's edge first
    ("heater-exit", None, {}, None),
    # on_funnel_exit: continue, carried into the program: saturated inputs, three funnel exits, no stop
    ("cascade", Path(__file__).resolve().parent / "data" / "cascade.yaml", {}, None),
    # the families' input limits (kernel.InputLimits baked in): the rooms' valve in [0, 1], saturated
    ("valve", None, {"N": 6.0}, None),
    # a norm bound on top of the global clip (options.simulation.saturation, applied first)
    ("norm", None, {}, None),
]
HEATER = (Path(__file__).resolve().parent / "data" / "hotter_than_heater.yaml").read_text(encoding="utf-8")
HEATER_EXIT = HEATER + "\noptions:\n  simulation: {newton_tol: 0.003}\n"
_ROOMS = (SPECS / "rooms.yaml").read_text(encoding="utf-8")
_AFTER = _ROOMS.index("\n", _ROOMS.index("    dynamics: {model: thermal_room}")) + 1
VALVE = _ROOMS[:_AFTER] + "    inputs: {lower: [0], upper: [1]}\n" + _ROOMS[_AFTER:]
NORM = textwrap.dedent("""\
    scenario: {name: norm}
    options: {simulation: {saturation: [-0.45, 0.45]}}
    agents:
      - name: a
        ids: 1..2
        state: {x: 2}
        dynamics: {model: single_integrator}
        inputs: {norm: 0.5}
        initial:
          - {for: 1, x: [0, 0]}
          - {for: 2, x: [1, 0]}
        task: "F[0,10] (norm(x[i] - [3, 4]) <= 1)"
    """)


@dataclasses.dataclass
class Run:
    result: pipeline.CheckResult
    source: str
    program: Path
    proc: subprocess.CompletedProcess
    emitted: dict
    reference: object


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Run]:
    tmp = tmp_path_factory.mktemp("emit")
    (tmp / "mixed.yaml").write_text(MIXED, encoding="utf-8")
    (tmp / "heater-exit.yaml").write_text(HEATER_EXIT, encoding="utf-8")
    (tmp / "valve.yaml").write_text(VALVE, encoding="utf-8")
    (tmp / "norm.yaml").write_text(NORM, encoding="utf-8")
    started = []
    for name, spec, sets, shift in CASES:
        result = pipeline.check(spec if spec is not None else tmp / f"{name}.yaml", sets)
        assert result.ok, result.message
        source = emit_program(result)
        program = tmp / f"{name}.py"
        program.write_text(source, encoding="utf-8")
        args = [sys.executable, "-c", BLOCKER, str(program), "--out", str(tmp / f"{name}.npz")]
        x0 = None
        if shift is not None:
            x0 = result.plan.x0 + shift
            np.save(tmp / f"{name}-x0.npy", x0)
            args += ["--x0", str(tmp / f"{name}-x0.npy")]
        popen = subprocess.Popen(args, cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        started.append((name, result, source, program, popen, x0))
    out = {}
    for name, result, source, program, popen, x0 in started:  # in-process runs overlap the subprocesses
        reference = simulate(result.plan, result.funnels, x0=x0)
        stdout, stderr = popen.communicate(timeout=300)
        proc = subprocess.CompletedProcess(popen.args, popen.returncode, stdout, stderr)
        npz = tmp / f"{name}.npz"
        emitted = dict(np.load(npz)) if npz.exists() else {}
        out[name] = Run(result, source, program, proc, emitted, reference)
    return out


@pytest.mark.parametrize("name", [c[0] for c in CASES])
def test_emitted_program_reproduces_simulate(runs, name):
    run = runs[name]
    assert run.proc.returncode == (0 if run.reference.success else 1), run.proc.stderr
    assert set(run.emitted) == {"t", "x", "u"}
    for key in ("t", "x", "u"):
        got, want = run.emitted[key], getattr(run.reference, key)
        assert got.shape == want.shape, key
        scale = max(1.0, float(np.max(np.abs(want)))) if want.size else 1.0
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9 * scale, err_msg=f"{name}: {key}")


@pytest.mark.parametrize("name", [c[0] for c in CASES])
def test_emitted_trajectory_is_bit_for_bit(runs, name):
    """The program runs the library's own closed loop (copied source) on the same data: the
    same floating-point operations in the same order, so the same bits, not just 1e-6."""
    run = runs[name]
    for key in ("t", "x", "u"):
        np.testing.assert_array_equal(run.emitted[key], getattr(run.reference, key), err_msg=f"{name}: {key}")


def test_input_limits_are_baked_and_bite(runs):
    """The valve and norm cases are not vacuous: the program carries the library's
    InputLimits record and the reference run's inputs sit on the limits at some samples."""
    valve, norm = runs["valve"], runs["norm"]
    for run in (valve, norm):
        assert "SATURATION = InputLimits(INPUT_LOWER, INPUT_UPPER, INPUT_WIDTH," in run.source
        assert "saturated by the families' input limits" in run.source
    u = valve.reference.u
    assert u.min() >= 0.0 and u.max() <= 1.0 and np.isclose(u, 1.0).any()
    norms = np.linalg.norm(norm.reference.u.reshape(len(norm.reference.t), 2, 2), axis=2)
    assert norms.max() <= 0.5 + 1e-12 and np.abs(norm.reference.u).max() <= 0.45 + 1e-12
    assert np.isclose(norms, 0.5, atol=1e-6).any() or np.isclose(np.abs(norm.reference.u), 0.45).any()


def test_singular_input_stop_is_reproduced(runs):
    run = runs["singular"]
    assert not run.reference.success and any("singular" in e for e in run.reference.events)
    assert "g g^T became singular" in run.proc.stdout
    # the library's own event text, with the location and the assumption that fails
    singular = [e for e in run.reference.events if "singular" in e]
    assert all(f"event: {e}" in run.proc.stdout.splitlines() for e in singular), run.proc.stdout
    assert "assmp:lipschitz" in singular[0] and "(T = T_h" in singular[0]
    assert "NEWTON_TOL = None" in run.source


def test_newton_tolerance_and_funnel_exit_are_reproduced(runs):
    run = runs["heater-exit"]
    assert "NEWTON_TOL = 0.003" in run.source
    assert not run.reference.success and run.reference.left_funnel[0][0] == 1, run.reference.message
    te = run.reference.left_funnel[0][1]
    assert f"agent 1 left its funnel at t = {te:.6g}" in run.proc.stdout, run.proc.stdout


def test_summary_is_printed(runs):
    out = runs["rooms20"].proc.stdout
    assert "rooms: 20 agents, 20 states, 20 inputs" in out
    assert "reached the horizon at t = 30" in out
    assert "smallest funnel margin" in out and "wrote " in out


def test_the_printed_funnel_margin_is_the_verdicts(runs):
    """One definition of the funnel margin (robustness units; the README's): the program's
    line and verdict.json's min_funnel_margin agree."""
    from stlagc_cli.outputs.results_dir import make_verdict

    run = runs["rooms20"]
    line = next(l for l in run.proc.stdout.splitlines() if l.startswith("smallest funnel margin "))
    printed = float(line.rsplit(" ", 1)[1])
    want = make_verdict(run.result, run.reference)["summary"]["min_funnel_margin"]
    assert abs(printed - want) <= 1e-5 * max(1.0, abs(want)), (printed, want)  # %.6g on the line


def test_the_closed_loop_is_the_librarys_source(runs):
    """No statement twice: each copied function or class is the library's text, defined once."""
    import inspect

    from stlagc_cli.analysis.psi_robustness import soft_min
    from stlagc_cli.emit.runtime import RUNTIME
    from stlagc_cli.simulation import kernel

    source = runs["robots"].source
    for obj in (*kernel.COPIED, soft_min):
        text = textwrap.dedent(inspect.getsource(obj))
        assert text.strip("\n") in source, obj.__name__
        definition = re.compile(rf"^(class|def) {obj.__name__}\b", re.M)
        assert len(definition.findall(source)) == 1, obj.__name__
        assert not definition.search(RUNTIME), f"{obj.__name__} is written out in runtime.py"
    defined = {n.name for n in ast.parse(RUNTIME.replace("@@LIBRARY@@", "")).body
               if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    assert defined == {"_vec", "closed_loop", "inputs", "margin_of_funnels", "measures", "pattern", "simulate",
                       "main"}


def _imports(source: str) -> set[str]:
    mods = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            mods.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, "relative import in the emitted program"
            mods.add((node.module or "").split(".")[0])
    return mods


@pytest.mark.parametrize("name", ["robots", "rooms20", "mixed", "unicycles"])
def test_emitted_source_needs_only_numpy_and_scipy(runs, name):
    source = runs[name].source
    assert _imports(source) <= {"__future__", "argparse", "base64", "collections", "dataclasses", "functools", "sys",
                                "time", "zlib", "numpy", "scipy"}  # collections.abc: the copied annotations
    assert "stlagc_cli" not in _imports(source)
    assert "eval(" not in source and "exec(" not in source
    header = source.split("\n\n", 1)[0]
    assert "stlagc 0." in header and "eq. controller" in header and "eq:epsilon" in header and "eq:J" in header


def test_funnel_parameters_are_baked_in_exactly(runs):
    run = runs["example1"]
    f = run.result.funnels.values
    for name, key in (("RHO_MAX", "rho_max"), ("GAMMA_0", "gamma_0"), ("GAMMA_INF", "gamma_inf"), ("L", "l"),
                      ("R", "r"), ("T_STAR", "t_star")):
        line = next(ln for ln in run.source.splitlines() if ln.startswith(f"{name} = "))
        assert all(repr(float(v)) in line for v in f[key]), (name, line)


def test_emission_is_deterministic_and_small():
    big = pipeline.check(SPECS / "rooms.yaml", {})  # N = 1000
    a, b = emit_program(big), emit_program(big)
    assert a == b
    assert len(a.encode()) < 2_000_000
    compile(a, "sim.py", "exec")  # syntax only; nothing is run in this process


def test_cli_compile_writes_the_program(tmp_path):
    target = tmp_path / "sim.py"
    res = CliRunner().invoke(app, ["compile", str(SPECS / "example1.yaml"), "--emit", str(target)])
    assert res.exit_code == 0, res.output
    assert f"wrote {target}" in res.output
    text = target.read_text(encoding="utf-8")
    assert text == emit_program(pipeline.check(SPECS / "example1.yaml", {}))
    assert not list(tmp_path.glob(".*.tmp"))


def test_cli_compile_passes_simulation_options(tmp_path):
    target = tmp_path / "sim.py"
    res = CliRunner().invoke(app, ["compile", str(SPECS / "example1.yaml"), "--emit", str(target), "--solver",
                                   "LSODA", "--rtol", "1e-7"])
    assert res.exit_code == 0, res.output
    text = target.read_text(encoding="utf-8")
    assert "from scipy.integrate import BDF, LSODA" in text and "RTOL, ATOL = 1e-07, 1e-08" in text


def test_cli_compile_usage_errors(tmp_path):
    res = CliRunner().invoke(app, ["compile", str(SPECS / "example1.yaml"), "--emit", str(tmp_path / "no" / "s.py")])
    assert res.exit_code == 2 and "cannot write" in res.output
    res = CliRunner().invoke(app, ["compile", str(SPECS / "example1.yaml"), "--emit", str(tmp_path / "s.py"),
                                   "--horizon", "-3"])
    assert res.exit_code == 2 and "horizon" in res.output


def test_scenario_text_stays_in_comments(tmp_path):
    """Names, descriptions and task texts are data: newlines or quotes cannot make them code."""
    lines = (SPECS / "example1.yaml").read_text(encoding="utf-8").splitlines()
    for k, line in enumerate(lines):
        if line.startswith("  name: example1"):
            lines[k] = '  name: "evil\\nimport os\\n\\"\\"\\"\\u2028x"'
        elif line.startswith("  description:"):
            lines[k] = '  description: "\\"\\"\\"\\rimport shutil #"'
    spec = "\n".join(lines) + "\n"
    path = tmp_path / "evil.yaml"
    path.write_text(spec, encoding="utf-8")
    result = pipeline.check(path, {})
    assert result.ok, result.message
    source = emit_program(result)
    assert _imports(source).isdisjoint({"os", "shutil"})
    for line in source.splitlines():
        assert not line.lstrip().startswith(("import os", "import shutil")), line


class _Unknown:
    n_input = 2

    def f(self, X):  # pragma: no cover - never called
        return X

    def g(self, X):  # pragma: no cover
        return X


def test_unsupported_model_is_refused():
    result = pipeline.check(SPECS / "example1.yaml", {})
    fams = list(result.plan.families)
    fams[0] = dataclasses.replace(fams[0], model=_Unknown())
    bad = dataclasses.replace(result, plan=dataclasses.replace(result.plan, families=tuple(fams)))
    with pytest.raises(StlagcError) as err:
        emit_program(bad)
    assert "emit-unsupported" in err.value.codes
    assert not isinstance(err.value, UsageError)


def test_a_banded_run_is_reproduced_bit_for_bit(tmp_path, monkeypatch):
    """With the band factorisation on (its threshold lowered for a 40-room run), the emitted
    program, which bakes the threshold in and copies BandedLU, gives simulate's very bits."""
    from stlagc_cli.simulation import integrate as integ

    monkeypatch.setattr(integ, "BANDED_MIN_STATES", 10)
    result = pipeline.check(SPECS / "rooms.yaml", {"N": 40.0})
    program = tmp_path / "rooms40.py"
    program.write_text(emit_program(result), encoding="utf-8")
    assert "BANDED_MIN_STATES, BANDED_MAX_WIDTH = 10, 64" in program.read_text()
    subprocess.run([sys.executable, "-c", BLOCKER, str(program), "--out", str(tmp_path / "r.npz")], cwd=tmp_path,
                   check=True, capture_output=True, timeout=300)
    emitted = dict(np.load(tmp_path / "r.npz"))
    reference = simulate(result.plan, result.funnels)
    for key in ("t", "x", "u"):
        np.testing.assert_array_equal(emitted[key], getattr(reference, key), err_msg=key)
