"""Every per-agent and per-sample column, defined once: name, type, unit, meaning, JSON rule.

Three tables, one tuple each; the writers put their columns in the tuple's order and refuse one
it does not define, the readers take the names they read from it (:func:`pick`):

- :data:`CHECK_COLUMNS`: the check's values of every agent, the table ``stlagc check --table
  FILE.parquet`` writes and the first columns of a results directory's ``agents.parquet``
  (:mod:`stlagc_cli.outputs.check_columns` computes them);
- :data:`RUN_COLUMNS`: the verdict of every agent on a run, the last columns of
  ``agents.parquet`` and the numbers of each agent's entry in ``verdict.json``
  (:func:`stlagc_cli.outputs.verdict.build_verdict` computes them);
- :data:`SAMPLE_COLUMNS`: one campaign sample, a row of ``runs.parquet`` and of
  ``falsify.parquet`` (:func:`stlagc_cli.campaign.sample.run_sample` computes them), followed
  by one ``double`` column per sampled dimension, named by the dimension.

A column absent from a file under a stated condition says so in ``when``. Adding a column is
one entry here plus the code that computes it; ``tests/test_columns.py`` checks that the files
written have exactly these columns with these types, and README's column tables are
:func:`markdown_table` of each tuple (``STLAGC_UPDATE_README=1`` rewrites them).

``json`` is how a JSON document writes the column's number
(:class:`~stlagc_cli.json_numbers.NonFinite`; None: not a number, or not in JSON).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from ..json_numbers import NonFinite, json_number

__all__ = ["Column", "CHECK_COLUMNS", "RUN_COLUMNS", "SAMPLE_COLUMNS", "FUNNEL_PARAMETERS", "names", "column", "pick",
           "markdown_table", "TABLES"]

#: The funnel parameters of eqs. ``funnelpara1``-``funnelpara2``, in ``analysis.synthesis.PARAMS``'s
#: order (a copy: the report reads this module and imports no analysis; a test keeps them equal).
FUNNEL_PARAMETERS = ("t_star", "rho_max", "r", "gamma_0", "gamma_inf", "l")


@dataclasses.dataclass(frozen=True)
class Column:
    """One column of a table.

    Attributes
    ----------
    name : str
    dtype : str
        Its Arrow type as pyarrow prints it (``int64``, ``int32``, ``double``, ``bool``,
        ``string``, ``list<element: double>``).
    unit : str
        ``""`` for none; ``s`` (time), ``robustness`` (robustness units of the agent's
        task), ``input`` (the units of the agent's input), ``1/s`` (a rate), ``1`` (a fraction).
    description : str
    json : NonFinite or None
        How a JSON document writes its number (None: not a JSON number).
    when : str
        ``""``: always present; else when it is (``"only with a control period"``).
    """

    name: str
    dtype: str
    unit: str
    description: str
    json: NonFinite | None = None
    when: str = ""

    def arrow_type(self):
        """Its ``pyarrow.DataType``."""
        import pyarrow as pa

        if self.dtype == "list<element: double>":
            return pa.list_(pa.float64())
        return {"double": pa.float64(), "bool": pa.bool_(), "string": pa.string()}.get(self.dtype) or \
            pa.from_numpy_dtype(self.dtype)

    def to_json(self, value) -> object:
        """One cell as a JSON value: a ``bool``, an ``int``, a number by :attr:`json`'s rule, or
        the value itself (a text)."""
        return self.encoder()(value)

    def encoder(self) -> Callable[[Any], object]:
        """The function :meth:`to_json` applies, chosen once (a verdict encodes 10^4 records)."""
        if self.dtype == "bool":
            return bool
        if self.dtype.startswith("int"):
            return int
        rule = self.json
        if rule is not None:
            return lambda v: json_number(v, rule)
        return lambda v: v


_F, _S = "double", NonFinite.STRING
_PARAM_TEXT = {"t_star": "t* of eq. funnelpara1: when the funnel has reached its goal",
               "rho_max": "rho_max of eq. para:rhomax: the funnel's upper bound",
               "r": "r: the robustness level the funnel guarantees at t*",
               "gamma_0": "gamma_0: the funnel's initial width",
               "gamma_inf": "gamma_inf: the funnel's final width",
               "l": "l: the funnel's decay rate"}
_PARAM_UNIT = {"t_star": "s", "rho_max": "robustness", "r": "robustness", "gamma_0": "robustness",
               "gamma_inf": "robustness", "l": "1/s"}


def _parameter_columns(p: str) -> tuple[Column, ...]:
    unit, text = _PARAM_UNIT[p], _PARAM_TEXT[p]
    return (Column(p, _F, unit, f"{text} (NaN: no funnel)", _S),
            Column(p + "_lo", _F, unit, f"the lower end of {p}'s interval (eqs. funnelpara1-funnelpara2; -inf: "
                                         "unbounded)", _S),
            Column(p + "_hi", _F, unit, f"the upper end of {p}'s interval (inf: unbounded)", _S),
            Column(p + "_lo_closed", "bool", "", f"whether {p}_lo belongs to the interval"),
            Column(p + "_hi_closed", "bool", "", f"whether {p}_hi belongs to the interval"))


CHECK_COLUMNS: tuple[Column, ...] = (
    Column("id", "int64", "", "the agent's id"),
    Column("family", "string", "", "its family"),
    Column("task_rule", "int32", "", "index into check.json's tasks (-1: no task)"),
    Column("task", "string", "", "the task rule as written (null: no task)"),
    Column("task_instance", "string", "", "the rule instantiated for the agent (|T[3] - T[5]| <= 2)",
           when="only up to 10,000 agents (CHECK_AGENTS_LISTED); absent beyond"),
    Column("cluster", "int32", "", "0-based index of its dependency cluster"),
    Column("slice_start", "int64", "", "its first state column in x"),
    Column("slice_stop", "int64", "", "one past its last state column in x"),
    Column("rho0", _F, "robustness", "rho(x0) of the smooth psi the controller tracks (NaN: no funnel)", _S),
    Column("rho0_exact", _F, "robustness", "rho(x0) with the exact (min/max) semantics (NaN: no funnel)", _S),
    Column("rho_opt", _F, "robustness", "the largest robustness psi can reach (NaN: no funnel)", _S),
    Column("input_at_start_norm", _F, "input", "|u_i(x0, 0+)| of eq. controller (NaN: not computed)", _S),
    Column("input_at_start", "list<element: double>", "input",
           "the input components u_i(x0, 0+) (null: not computed)", _S),
    Column("relaxed", "bool", "", "the relaxation of eq. para:rhomax (rho_max > rho_opt) is used"),
    Column("active", "bool", "", "the agent has a funnel"),
    Column("max_period", _F, "s", "the slowest control period the funnel tolerates (analysis/sampled_funnels)", _S,
           when="only with a control period"),
    *(c for p in FUNNEL_PARAMETERS for c in _parameter_columns(p)),
)

RUN_COLUMNS: tuple[Column, ...] = (
    Column("robustness", _F, "robustness", "exact STL robustness of the task, refined between the samples "
           "(satisfied: > 0; NaN: the task's window reaches past the end of the run)", _S),
    Column("robustness_sampled", _F, "robustness", "the same on the samples only", _S),
    Column("robustness_at", _F, "s", "the time attaining robustness", _S),
    Column("funnel_margin", _F, "robustness", "the smallest distance of rho to either funnel bound over the "
           "samples (NaN: no funnel)", _S),
    Column("satisfied", "bool", "", "robustness > 0"),
    Column("left_funnel_at", _F, "s", "when the agent left its funnel (NaN: never)", NonFinite.NULL),
    Column("peak_input", _F, "input", "the largest |u_i| over the samples", _S),
    Column("saturated_fraction", _F, "1", "the fraction of samples at which an input limit held u_i", _S,
           when="only when the scenario limits inputs"),
)

SAMPLE_COLUMNS: tuple[Column, ...] = (
    Column("sample", "int64", "", "the sample's index k (its values drawn from SeedSequence(seed, (k,)))"),
    Column("satisfied", "int64", "", "tasks satisfied"),
    Column("total", "int64", "", "tasks"),
    Column("all_satisfied", "bool", "", "every task satisfied"),
    Column("min_robustness", _F, "robustness", "the smallest robustness (NaN: none verified, or refused)",
           NonFinite.NULL),
    Column("min_robustness_agent", "int64", "", "its agent (-1: none)"),
    Column("min_funnel_margin", _F, "robustness", "the smallest funnel margin", NonFinite.NULL),
    Column("first_exit_time", _F, "s", "the first funnel exit (NaN: none)", NonFinite.NULL),
    Column("first_exit_agent", "int64", "", "its agent (-1: none)"),
    Column("peak_input", _F, "input", "the verdict's largest |u_i| over the samples", NonFinite.NULL),
    Column("steps", "int64", "", "integrator steps"),
    Column("rhs_evaluations", "int64", "", "right-hand side evaluations"),
    Column("status", "string", "", "ok, stopped (the run ended early) or refused (the sample fails check)"),
    Column("message", "string", "", "the integrator's or the check's message"),
    Column("inside_domain", "bool", "", "the hypotheses ledger says Theorem theorem covers the run "
           "(the verdict's guarantee.covered)"),
    Column("failed_hypotheses", "string", "", "the ledger's failed hypotheses, comma-separated"),
    Column("violation_inside_domain", "bool", "", "inside_domain and a task violated: the theorem says this "
           "cannot happen"),
    Column("wall_time_s", _F, "s", "the sample's wall time", NonFinite.NULL),
)

#: README's column tables: marker name -> the columns.
TABLES: dict[str, tuple[Column, ...]] = {"check": CHECK_COLUMNS, "run": RUN_COLUMNS, "sample": SAMPLE_COLUMNS}


def names(columns: tuple[Column, ...]) -> tuple[str, ...]:
    """The names of ``columns``, in order."""
    return tuple(c.name for c in columns)


def column(columns: tuple[Column, ...], name: str) -> Column:
    """The column ``name`` of ``columns`` (``KeyError`` when absent)."""
    for c in columns:
        if c.name == name:
            return c
    raise KeyError(name)


def pick(columns: tuple[Column, ...], *wanted: str) -> tuple[Column, ...]:
    """The columns ``wanted`` of ``columns``, in the order asked (``KeyError`` for a name the
    schema does not have: a reader cannot ask for a column nobody writes)."""
    return tuple(column(columns, name) for name in wanted)


def markdown_table(columns: tuple[Column, ...]) -> str:
    """README's table of ``columns``: name, type, unit, how JSON writes a non-finite value,
    meaning (and when it is present)."""
    rule = {NonFinite.STRING: '`"inf"`, NaN `null`', NonFinite.NULL: "`null`", None: ""}
    rows = ["| column | type | unit | JSON inf | what |", "| --- | --- | --- | --- | --- |"]
    for c in columns:
        what = c.description + (f"; {c.when}" if c.when else "")
        rows.append(f"| `{c.name}` | {c.dtype} | {c.unit} | {rule[c.json]} | {what.replace('|', chr(92) + '|')} |")
    return "\n".join(rows) + "\n"
