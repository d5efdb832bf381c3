"""``stlagc export``: tasks in rtamt's syntax (parsed and evaluated by rtamt on real runs), and as JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stlagc_cli.outputs.export import rtamt_tasks, rtamt_text, to_json
from stlagc_cli.pipeline import check
from stlagc_cli.simulation.integrate import simulate
from stlagc_cli.outputs.results_dir import make_verdict

ROOT = Path(__file__).resolve().parent.parent
rtamt = pytest.importorskip("rtamt")


def _evaluate_block(block: str, t: np.ndarray, x: np.ndarray) -> float:
    """Run one exported rtamt specification as a user would: declarations come from the text."""
    from tests.helpers.rtamt_oracle import rescale_bounds, uniform_step

    h = uniform_step(t)
    signals = {}
    for line in block.splitlines():
        if line.startswith("// signals: "):
            for item in line[len("// signals: "):].split(", "):
                name, _, col = item.partition(" = x[")
                signals[name] = int(col.rstrip("]"))
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    spec.spec = rescale_bounds(block, h)  # bounds in sample counts: rtamt's own index arithmetic
    spec.parse()
    data = {"time": [float(v) for v in t]} | {k: [float(v) for v in x[:, c]] for k, c in signals.items()}
    return float(spec.evaluate(data)[0][1])


# resolutions that divide every task bound and the horizon: the uniform grid rtamt's discrete-time monitor needs
@pytest.mark.parametrize("spec,resolution", [("example1", 0.125), ("robots", 0.25)])
def test_rtamt_parses_every_exported_task_and_agrees_with_the_monitor(spec, resolution):
    result = check(ROOT / "specs" / f"{spec}.yaml")
    options = result.plan.options.simulation.model_copy(update={"resolution": resolution})
    sim = simulate(result.plan, result.funnels, options=options)
    verdict = make_verdict(result, sim)
    ours = {a["id"]: a["robustness_sampled"] for a in verdict["agents"]}  # rtamt reads the same samples
    blocks = rtamt_text(result.plan).strip().split("\n\n")
    assert len(blocks) == len(ours)
    for block in blocks:
        agent = int(block.split(":", 1)[0].removeprefix("// agent "))
        theirs = _evaluate_block(block, sim.t, sim.x)
        assert abs(theirs - ours[agent]) <= 1e-6, (agent, theirs, ours[agent], block)


def test_the_export_parenthesises_what_rtamt_would_bind_differently():
    # this grammar: F[0,40] G[0,20] (a and b) == F (G (a and b)); rtamt binds `always` tighter than `and`
    result = check(ROOT / "specs" / "robots.yaml")
    first = next(rtamt_tasks(result.plan))
    assert first.formula.startswith("eventually[0.0,40.0]((always[0.0,20.0](")
    assert first.formula.count("(") == first.formula.count(")")
    assert " and " in first.formula and all(name in first.signals for name in ("p1_0", "p2_1", "p3_0"))


def test_ring_indices_are_wrapped_and_parameters_substituted():
    result = check(ROOT / "specs" / "rooms.yaml", {"N": 20.0})
    by_agent = {t.agent_id: t for t in rtamt_tasks(result.plan)}
    assert sorted(by_agent) == list(range(1, 21))
    # room 1 reads T[N-1] = T[19]: its signal names the wrapped agent and that agent's column
    t1 = by_agent[1]
    assert "T19_0" in t1.signals and t1.signals["T19_0"] == 18
    assert "N" not in t1.formula and "alpha" not in t1.formula


def test_an_operator_rtamt_lacks_is_a_located_diagnostic(tmp_path):
    from stlagc_cli.diagnostics import StlagcError

    text = (ROOT / "specs" / "example1.yaml").read_text()
    old = "F[5,10] (norm(x[2] - [50, 20]) <= 5)"
    assert old in text
    bad = tmp_path / "sin.yaml"
    bad.write_text(text.replace(old, "F[5,10] (0.1*sin(norm(x[2])) + norm(x[2] - [50, 20]) <= 5)"))
    result = check(bad)  # not concave, so check reports an error; the plan is still there to export
    with pytest.raises(StlagcError) as exc:
        list(rtamt_tasks(result.plan))
    (d,) = exc.value.diagnostics
    assert d.code == "export-unsupported" and "sin" in d.message and d.span.line > 1


def test_json_export_is_the_typed_ast_with_locations():
    result = check(ROOT / "specs" / "example1.yaml")
    doc = json.loads(json.dumps(to_json(result.plan)))
    rule = doc["rules"][0]
    assert rule["ids"] == [1] and rule["ast"]["node"] == "Always"
    assert rule["ast"]["body"]["node"] == "Predicate" and rule["ast"]["body"]["op"] == "<="
    assert rule["line"] > 1 and rule["ast"]["line"] == rule["line"]
