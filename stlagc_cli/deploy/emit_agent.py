"""``stlagc compile SPEC.yaml --emit-agent ID -o agent.py``: one agent's controller, standalone.

It sits in deploy/ (above emit/, which it reads) because it is one agent's slice (:mod:`.slice`).

The program is the one ``--emit`` writes (the library's own ``kernel`` source, the task
groups' robustness and gradients, the baked funnels), with its scipy imports made optional
(the controller needs numpy only; the program's ``main``, a whole simulation, still needs
scipy) and, appended, the agent's interface for a user's own ROS 2 node or robot loop::

    NEIGHBOURS   ids of the agents whose states the controller reads (communication neighbours)
    PERIOD       seconds between the agent's control instants
    Controller().step(t, own_state, neighbour_states) -> input

``step`` evaluates eq. ``controller`` on the agent's view (own block ``own_state``, each
neighbour's block ``neighbour_states[id]``, every other block NaN), as ``stlagc agent`` does.
"""

from __future__ import annotations

import numpy as np

from ..diagnostics import StlagcError, error
from ..emit import emit_program

_SCIPY_FALLBACK = """try:  # the simulation (main) needs scipy; the agent's Controller needs numpy only
@@IMPORTS@@
except ImportError:
    sp = get_lapack_funcs = brentq = reverse_cuthill_mckee = splu = None
    BDF = Radau = LSODA = RK45 = DOP853 = object  # base classes of the copied integrator, unused by Controller"""


def emit_agent_program(result, agent_id: int, options=None) -> str:
    """Source of agent ``agent_id``'s standalone controller (module docstring); the same
    refusals as ``stlagc agent`` (``deploy-failed``: continuous, a state it cannot receive)."""
    from .slice import agent_slice

    sl = agent_slice(result, int(agent_id))
    source = emit_program(result, options)
    lines = source.splitlines()
    first = next(k for k, line in enumerate(lines) if line.startswith("import scipy.sparse as sp"))
    last = next(k for k, line in enumerate(lines) if line.startswith("from scipy.sparse.linalg import splu"))
    if not all(line.startswith(("import scipy", "from scipy")) for line in lines[first:last + 1]):
        raise StlagcError(error("emit-unsupported", "the emitted program's scipy imports are not one block"))
    block = "\n".join("    " + line for line in lines[first:last + 1])
    lines[first:last + 1] = _SCIPY_FALLBACK.replace("@@IMPORTS@@", block).splitlines()
    main_at = max(k for k, line in enumerate(lines) if line.startswith('if __name__ == "__main__":'))
    body, tail = lines[:main_at], lines[main_at:]
    return "\n".join(body) + "\n\n" + _interface(result.plan, sl) + "\n\n" + "\n".join(tail) + "\n"


def _layout_text(plan, index: int) -> str:
    fam = next(f for f in plan.layout.families if f.agent_offset <= index < f.agent_offset + f.count)
    parts = ", ".join(f"{c.name} ({c.size})" for c in fam.components)
    return f"family '{fam.name}': {parts}"


def _interface(plan, sl) -> str:
    ids = plan.layout.agent_ids()
    index_of = {int(i): k for k, i in enumerate(ids)}
    fam_inputs = next(f for f in plan.layout.families if f.agent_offset <= sl.index < f.agent_offset + f.count)
    doc = [f"# agent {sl.agent_id}'s controller (stlagc compile --emit-agent {sl.agent_id})",
           f"#   own_state: ({len(sl.state_cols)},) float, agent {sl.agent_id}'s state, {_layout_text(plan, sl.index)}",
           "#   neighbour_states: {id: state}, for every id of NEIGHBOURS:"]
    doc += [f"#     {j}: ({len(sl.neighbour_cols[j])},) {_layout_text(plan, index_of[j])}" for j in sl.neighbours]
    doc += [f"#   returns: ({len(sl.input_cols)},) float, agent {sl.agent_id}'s input (family "
            f"'{fam_inputs.name}', {fam_inputs.n_input} input component(s)), to hold until the next instant",
            f"#   call step at t = phase + k PERIOD (phase {sl.clocks[sl.agent_id][1]!r} s); a neighbour never "
            "heard from: pass its initial state (NEIGHBOUR_X0)"]
    own = np.asarray(sl.state_cols).tolist()
    return "\n".join(doc + [
        f"AGENT = {sl.agent_id}",
        f"NEIGHBOURS = {tuple(sl.neighbours)!r}",
        f"PERIOD = {sl.period!r}",
        f"DELAY = {sl.delay!r}  # the measurement-to-actuation latency the funnels were checked with",
        f"OWN_COLUMNS = np.array({own!r}, dtype=np.int64)",
        "NEIGHBOUR_COLUMNS = {" + ", ".join(f"{j}: np.array({np.asarray(c).tolist()!r}, dtype=np.int64)"
                                            for j, c in sl.neighbour_cols.items()) + "}",
        "NEIGHBOUR_X0 = {" + ", ".join(f"{j}: np.array({[float(v) for v in x]!r})" for j, x in sl.neighbour_x0.items())
        + "}",
        f"INPUT_COLUMNS = np.array({np.asarray(sl.input_cols).tolist()!r}, dtype=np.int64)",
        "",
        "",
        "class Controller:",
        '    """Agent AGENT\'s input of eq. controller from its own state and its neighbours\'."""',
        "",
        "    def step(self, t, own_state, neighbour_states):",
        '        """The input (len(INPUT_COLUMNS),) at time t [s]; the layouts: the comment above."""',
        "        view = np.full(N_STATE, np.nan)  # the states the controller does not read stay NaN",
        "        view[OWN_COLUMNS] = np.asarray(own_state, dtype=float)",
        "        for j in NEIGHBOURS:",
        "            view[NEIGHBOUR_COLUMNS[j]] = np.asarray(neighbour_states[j], dtype=float)",
        "        with np.errstate(all='ignore'):",
        "            return np.asarray(inputs(view, float(t)), dtype=float)[INPUT_COLUMNS]",
    ])
