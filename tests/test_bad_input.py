"""Bad input never breaks the contract (issue 10, item 3): a hand-written corpus.

A mistake in a scenario is exit 1 with a located diagnostic (exit 2 for a usage error),
never exit 3 (an internal error), a hang, a Python warning on the terminal, or a silently
accepted value. Each case below is one way the contract was broken; it asserts the exit
code, the code in brackets and, where it matters, the line and column reported.
"""

from __future__ import annotations

import re
import time
import warnings
from pathlib import Path

import pytest
from typer.testing import CliRunner

from stlagc_cli.cli import app

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
ROOMS = (SPECS / "rooms.yaml").read_text(encoding="utf-8")
ROBOTS = (SPECS / "robots.yaml").read_text(encoding="utf-8")
HOT = (ROOT / "tests" / "data" / "hotter_than_heater.yaml").read_text(encoding="utf-8")

BASE = """scenario: {name: t}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (x[1] >= 1)"
"""
TASK = '"F[0,10] (x[1] >= 1)"'


def line_of(text: str, needle: str, column: int) -> str:
    """``"line:column"`` of the first line of ``text`` holding ``needle`` (so that a comment or
    a note added to a shipped spec does not break the expected location)."""
    line = next(n for n, ln in enumerate(text.splitlines(), start=1) if needle in ln)
    return f"{line}:{column}"


def task(text: str) -> str:
    return BASE.replace(TASK, f'"{text}"')


def initial(value: str) -> str:
    return BASE.replace("initial: {x: 0}", f"initial: {value}")


def _bomb() -> str:
    levels = "a: &a [x, x, x, x, x, x, x, x, x]\n"
    for k in range(1, 9):
        name, prev = chr(97 + k), chr(96 + k)
        levels += f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]\n"
    return levels + BASE


SECOND_FAMILY = """  - name: b
    ids: 2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (x[2] >= 1)"
"""

#: name -> (scenario text or bytes, extra arguments, exit code, diagnostic code, "line:col" or None)
CASES: dict[str, tuple[str | bytes, list[str], int, str, str | None]] = {
    # recursion
    "sum_nested_3000": (task("F[0,10] (" + "(1 + " * 3000 + "x[1]" + ")" * 3000 + " >= -1)"), [], 1, "too-deep", None),
    "unary_minus_3000": (task("F[0,10] (" + "-" * 3000 + "x[1] >= -1)"), [], 1, "too-deep", None),
    "abs_nested_2000": (task("F[0,10] (" + "abs(" * 2000 + "x[1]" + ")" * 2000 + " <= 1)"), [], 1, "too-deep", None),
    "yaml_nested_10000": (initial("{x: " + "[" * 10000 + "]" * 10000 + "}"), [], 1, "yaml-depth", None),
    # sizes
    "N_1e12": (ROOMS.replace("N: 1000", "N: 1e12"), [], 1, "too-large", line_of(ROOMS, "ids: 1..N", 10)),
    "set_N_1e12": (ROOMS, ["--set", "N=1e12"], 1, "too-large", line_of(ROOMS, "ids: 1..N", 10)),
    "state_size_1e11": (BASE.replace("state: {x: 1}", "state: {x: 100000000000}"), [], 1, "too-large", None),
    # empty selections
    "empty_range": (ROOMS.replace('for: "3..N-2"', 'for: "3..2"'), [], 1, "empty-selector",
                    line_of(ROOMS, 'for: "3..N-2"', 15)),
    "rooms_N4": (ROOMS, ["--set", "N=4"], 1, "unmet-requirement", None),
    "rooms_N3": (ROOMS, ["--set", "N=3"], 1, "unmet-requirement", None),
    "rooms_N2": (ROOMS, ["--set", "N=2"], 1, "unmet-requirement", None),
    "rooms_N1": (ROOMS, ["--set", "N=1"], 1, "unmet-requirement", None),
    "ids_reversed": (BASE.replace("ids: 1", "ids: 5..1"), [], 1, "empty-selector", "4:10"),
    # YAML beyond plain data
    "tag_python_name": (initial("{x: !!python/name:os.system }"), [], 1, "yaml-tag", "7:18"),
    "tag_include": (initial("{x: !include other.yaml}"), [], 1, "yaml-tag", "7:18"),
    "tag_int_one": (initial('{x: !!int "one"}'), [], 1, "yaml-tag", "7:18"),
    "tag_timestamp": (initial("{x: !!timestamp 1}"), [], 1, "yaml-tag", "7:18"),
    "complex_key": (initial("{? {x: 1} : 0}"), [], 1, "yaml-key", "7:17"),
    "key_like_a_tag": (BASE + '"x[1]": 3\n', [], 1, "unknown-key", "9:1"),
    "recursive_alias": (initial("&r {x: *r}"), [], 1, "yaml-alias", "7:21"),
    "alias_bomb": (_bomb(), [], 1, "yaml-alias", None),
    "duplicate_key": (initial("{x: 0, x: 5}"), [], 1, "duplicate-key", "7:21"),
    "duplicate_agents": (BASE + "agents:\n" + SECOND_FAMILY, [], 1, "duplicate-key", "9:1"),
    "duplicate_state": (BASE.replace("state: {x: 1}", "state: {x: 1}\n    state: {y: 1}"), [], 1, "duplicate-key",
                        "6:5"),
    # non-finite and out-of-range values
    "literal_1e400": (task("F[0,10] (x[1] >= -1e400)"), [], 1, "non-finite", "8:30"),
    "literal_401_digits": (task("F[0,10] (x[1] >= -" + "9" * 401 + ")"), [], 1, "non-finite", "8:30"),
    "yaml_int_401_digits": (initial("{x: " + "9" * 401 + "}"), [], 1, "out-of-range", "7:18"),
    "saturation_inf": (BASE + "options: {simulation: {saturation: [.inf, 0.5]}}\n", [], 1, "non-finite", "9:37"),
    "saturation_reversed": (BASE + "options: {simulation: {saturation: [1, -1]}}\n", [], 1, "out-of-range", "9:36"),
    "soft_min_inf": (BASE + "options: {soft_min: .inf}\n", [], 1, "non-finite", "9:21"),
    "soft_min_negative": (BASE + "options: {soft_min: -1}\n", [], 1, "out-of-range", "9:21"),
    "T_e_inf": (HOT.replace("T_e: -20", "T_e: .inf"), [], 1, "non-finite", None),
    "rho_max_nan": (initial("{x: 0}\n    funnel: {rho_max: .nan}"), [], 1, "non-finite", "8:23"),
    "initial_true": (initial("{x: true}"), [], 1, "wrong-type", "7:18"),
    "initial_nan": (initial("{x: .nan}"), [], 1, "non-finite", "7:18"),
    "N_inf": (ROOMS.replace("N: 1000", "N: .inf"), [], 1, "non-finite", None),
    "N_1e30": (ROOMS.replace("N: 1000", "N: 1e30"), [], 1, "index-out-of-range", None),
    "set_N_inf": (ROOMS, ["--set", "N=inf"], 2, "bad-set", None),
    "wheel_radius_inf": (ROBOTS.replace("R: 0.02 ", "R: .inf "), [], 1, "non-finite", None),
    "wheel_radius_1e308": (ROBOTS.replace("R: 0.02 ", "R: 1.0e+308 "), [], 1, "out-of-range",
                           None),
    "body_radius_zero": (ROBOTS.replace("body_radius: 0.2", "body_radius: 0"), [], 1, "out-of-range", None),
    "literal_1e200": (task("F[0,10] (x[1] >= -1e200)"), [], 1, "out-of-range", "8:30"),
    # shapes
    "ragged_matrix": (BASE.replace("dynamics: {model: single_integrator}",
                                   "dynamics: {model: linear, A: [[0], [0, 0]], B: [[1]]}"), [], 1, "shape-mismatch",
                      None),
    "vector_in_a_vector": (BASE.replace("state: {x: 1}", "state: {x: 2}").replace("initial: {x: 0}",
                                                                                  'initial: {x: [0, "[1, 2]"]}')
                           .replace("x[1] >= 1", "norm(x[1]) >= 1"), [], 1, "shape-mismatch", "7:22"),
    "constant_predicate": (task("F[0,10] (1 <= 2)"), [], 1, "constant-predicate", "8:21"),
    # links
    "self_link": (ROBOTS.replace("  - [1, 2]\n", "  - [1, 2]\n  - [2, 2]\n"), [], 1, "self-link", None),
    "one_member_ring": (BASE.replace("ids: 1", "ids: 1\n    ring: true\n    communicates_with: [\"i+1\"]"), [], 1,
                        "self-link", "6:25"),
    # locations and messages
    "unterminated_quote": (BASE.replace(TASK, TASK[:-1]) + "\n\n\n\n\n", [], 1, "yaml-syntax", "8:11"),
    "quote_closed_by_a_later_string": (BASE.replace(TASK, TASK[:-1]) + '    funnel: {rho_max: "0.5"}\n', [], 1,
                                       "yaml-syntax", "8:11"),
    "single_quote_closed_later": (BASE.replace("- name: a", "- name: 'a") + "    funnel: {rho_max: '0.5'}\n", [], 1,
                                  "yaml-syntax", "3:11"),
    "control_character": (BASE.replace("x[1] >= 1", "x[1] >= \x01 1"), [], 1, "yaml-syntax", "8:29"),
    "nul_character": (BASE.replace("x[1] >= 1", "x[1] >= \x00 1"), [], 1, "yaml-syntax", "8:29"),
    "invalid_utf8": (BASE.encode().replace(b"x[1] >= 1", b"x[1] >= \xff 1"), [], 1, "invalid-encoding", "8:29"),
    "utf16": (BASE.encode("utf-16"), [], 1, "invalid-encoding", "1:1"),
    "link_of_three": (ROBOTS.replace("  - [1, 2]\n", "  - [1, 2, 3]\n"), [], 1, "wrong-type", None),
    "misspelt_for": (ROOMS.replace("- for: N-1", "- fro: N-1"), [], 1, "unknown-key", None),
    "misspelt_for_in_initial": (ROOMS.replace("- {for: 2, T: 25.5}", "- {fro: 2, T: 25.5}"), [], 1, "unknown-key",
                                line_of(ROOMS, "- {for: 2, T: 25.5}", 10)),
    "folded_task_location": (BASE.replace(TASK, ">\n      F[0,10]\n      (x[1] >= 1) or (x[1] <= 3)"), [], 1,
                             "fragment-disjunction", "10:19"),
    "literal_block_extra_indent": (BASE.replace(TASK, "|\n      F[0,10]\n        (x[1] >= 1) or (x[1] <= 3)"), [], 1,
                                   "fragment-disjunction", "10:21"),
}


#: The sweep: and deployment: sections (issue 23): the format's own types and checks, one located
#: error per mistake. Resolving the sections against the plan is a late stage, after the
#: report of the analysis, so the error is not always the first line: name -> as CASES.
CAMPAIGN_CASES: dict[str, tuple[str, list[str], int, str, str | None]] = {
    "sweep_plant_inf": (ROBOTS.replace("R: {relative: 0.1}", "R: .inf"), [], 1, "non-finite",
                        line_of(ROBOTS, "R: {relative: 0.1}", 8)),
    "sweep_plant_true": (ROBOTS.replace("R: {relative: 0.1}", "R: true"), [], 1, "wrong-type",
                         line_of(ROBOTS, "R: {relative: 0.1}", 8)),
    "sweep_uniform_reversed": (ROBOTS.replace("R: {relative: 0.1}", "R: {uniform: [2, 1]}"), [], 1, "out-of-range",
                               line_of(ROBOTS, "R: {relative: 0.1}", 18)),
    "sweep_disturbance_inf": (ROBOTS.replace("bound: 0.01", "bound: .inf"), [], 1, "non-finite",
                              line_of(ROBOTS, "bound: 0.01", 34)),
    "sweep_saturation_dict_reversed": (ROBOTS + "  saturation: {lower: 1, upper: 0}\n", [], 1, "bad-saturation", None),
    "sweep_samples_N": (ROOMS.replace("    alpha: {relative: 0.2}", "    N: {uniform: [5, 6]}"), [], 1,
                        "shaping-parameter", line_of(ROOMS, "alpha: {relative: 0.2}", 5)),
    "deployment_parameter_inf": (ROBOTS + "deployment: {parameters: {R: .inf}}\n", [], 1, "non-finite", None),
    "deployment_initial_inf": (ROBOTS + "deployment: {initial: [{family: robot, for: 1, p: [.inf, 0]}]}\n", [], 1,
                               "non-finite", None),
    "deployment_N": (ROOMS + "deployment: {parameters: {N: 5}}\n", [], 1, "shaping-parameter", None),
    "deployment_plant_refused": (ROBOTS.replace("R: 0.02 ", "R: 0.02\n  L: 0.2 ").replace("body_radius: 0.2",
                                 "body_radius: L") + "deployment: {parameters: {L: -1}}\n", [], 1, "out-of-range",
                                 None),
}


def _write(tmp_path: Path, name: str, content: str | bytes) -> Path:
    path = tmp_path / f"{name}.yaml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


def run_cli(args: list[str]):
    """Run the CLI in process; return (result, Python warnings raised, seconds)."""
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = CliRunner().invoke(app, args)
    return result, caught, time.perf_counter() - t0


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input(name: str, tmp_path: Path) -> None:
    content, extra, exit_code, code, where = CASES[name]
    path = _write(tmp_path, name, content)
    result, caught, seconds = run_cli(["check", str(path), *extra])
    out = result.output
    assert "Traceback" not in out and "internal error" not in out, out
    assert not caught, [str(w.message) for w in caught]
    assert result.exit_code == exit_code, out
    first = out.splitlines()[0]
    assert first.endswith(f"[{code}]"), out  # the code is on the first line: one-line messages
    if where is not None:
        assert first.startswith(f"{path}:{where}: error: "), out
    assert seconds < 30, f"{name} took {seconds:.1f} s"


@pytest.mark.parametrize("name", sorted(CAMPAIGN_CASES))
def test_a_campaign_mistake_is_one_located_error(name: str, tmp_path: Path) -> None:
    content, extra, exit_code, code, where = CAMPAIGN_CASES[name]
    path = _write(tmp_path, name, content)
    result, caught, _ = run_cli(["check", str(path), *extra])
    out = result.output
    assert "Traceback" not in out and "internal error" not in out and not caught, out
    assert result.exit_code == exit_code, out
    errors = [line for line in out.splitlines() if ": error: " in line]
    assert len(errors) == 1 and errors[0].endswith(f"[{code}]"), out
    assert re.match(rf"{re.escape(str(path))}:\d+:\d+: error: ", errors[0]), errors[0]
    if where is not None:
        assert errors[0].startswith(f"{path}:{where}: error: "), errors[0]


def test_a_flat_sum_of_5000_terms_is_not_nesting(tmp_path: Path) -> None:
    """``x[1] + x[1] + ... + x[1]`` (120 terms, past the old limit of 100 levels; 5000 in
    tests/test_flat_chains.py) nests nothing: it checks (issue 23), and its unbounded affine
    literal is seen unbounded by one linear programme, not by BFGS walking to 1e8."""
    path = _write(tmp_path, "flat", task("F[0,10] ((" + " + ".join(["x[1]"] * 120) + ") / 120 >= 1)"))
    result, caught, seconds = run_cli(["check", str(path)])
    assert result.exit_code == 0, result.output
    assert not caught and seconds < 60, seconds


def test_long_conjunction_is_linear(tmp_path: Path) -> None:
    """450 conjuncts parse and lower in well under a second each way (linear, not quadratic)."""
    from stlagc_cli.pipeline import check

    conj = " and ".join(f"(abs(x[1] - {k / 1000}) <= 1)" for k in range(450))
    path = _write(tmp_path, "conj", task(f"F[0,10] {conj}"))
    result = check(path)
    assert result.ok, result.message
    assert len(result.plan.tasks[0].literals) == 450
    assert result.timings["load"] + result.timings["compile"] < 5.0, result.timings


def test_out_naming_a_file_is_a_usage_error(tmp_path: Path) -> None:
    path = _write(tmp_path, "ok", BASE)
    (tmp_path / "taken").write_text("x")
    result, caught, _ = run_cli(["simulate", str(path), "--out", str(tmp_path / "taken")])
    assert result.exit_code == 2 and "[file-unwritable]" in result.output, result.output
    assert "Traceback" not in result.output and not caught


def test_atol_inf_is_a_usage_error(tmp_path: Path) -> None:
    path = _write(tmp_path, "ok", BASE)
    result, _, _ = run_cli(["simulate", str(path), "--out", str(tmp_path / "out"), "--atol", "inf"])
    assert result.exit_code == 2 and "[bad-option]" in result.output, result.output
    assert "Value error" not in result.output


def test_resolution_too_fine_is_refused_with_the_estimate(tmp_path: Path) -> None:
    path = _write(tmp_path, "fine", BASE + "options: {simulation: {resolution: 1e-10}}\n")
    result, caught, _ = run_cli(["simulate", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 1 and "[too-large]" in result.output, result.output
    assert re.search(r"need about [\d.e+]+ [kMGT]B", result.output), result.output
    assert not (tmp_path / "out" / "trajectory.zarr").exists()
    # located at the resolution the file sets (issue 23): line 9, the value's column
    assert result.output.startswith(f"{path}:9:36: error: "), result.output


def test_too_many_samples_of_a_long_horizon_point_at_the_resolution_the_file_sets(tmp_path: Path) -> None:
    path = _write(tmp_path, "long", BASE + "options: {simulation: {horizon: 1e12, resolution: 0.001}}\n")
    result, _, _ = run_cli(["simulate", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 1 and "[too-large]" in result.output, result.output
    assert result.output.startswith(f"{path}:9:51: error: "), result.output
    result, _, _ = run_cli(["simulate", str(path), "--out", str(tmp_path / "out"), "--horizon", "1e12"])
    assert result.output.startswith(f"{path}:9:51: error: "), result.output  # the same resolution


def test_crawling_run_stops_at_the_step_budget(tmp_path: Path) -> None:
    """The hotter-than-heater room with T_e = 3 crawled along its funnel edge for 401,342 BDF
    steps; with a step budget the run stops, says so, and exits 1 (the task is not verified)."""
    spec = HOT.replace("T_e: -20", "T_e: 3") + "options: {simulation: {max_steps: 2000}}\n"
    path = _write(tmp_path, "crawl", spec)
    result, caught, seconds = run_cli(["simulate", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 1, result.output
    assert "2,000 solver steps (simulation.max_steps)" in result.output, result.output
    assert "Traceback" not in result.output and not caught


def test_square_is_convex_so_its_upper_bound_is_concave(tmp_path: Path) -> None:
    """``x[1]*x[1] <= 4`` (super-level set [-2, 2]) is concave: accepted, with rho_opt = 4."""
    from stlagc_cli.pipeline import check

    path = _write(tmp_path, "square", task("F[0,10] (x[1]*x[1] <= 4)").replace("initial: {x: 0}", "initial: {x: 1}"))
    result = check(path)
    assert result.ok, result.message
    assert result.analyses[0].curvatures[0].curvature == "concave"
    assert abs(result.analyses[0].rho_opt_exact[0] - 4.0) < 1e-6
