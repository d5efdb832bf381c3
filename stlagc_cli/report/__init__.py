"""``stlagc report``: one self-contained HTML page (inline SVG plots, embedded JSON tables,
vanilla JS; no request to any other host).

Public API, used by ``stlagc_cli.run.make_report``::

    html = build_report(check, verdict, trajectory, focus=[1, 2])
    write_report("report.html", html)
    check, verdict, trajectory = load_results("out/")

Above ``CHECK_AGENTS_LISTED`` agents ``check.json`` does not list the agents: the per-agent
data is ``agents.parquet``, which :func:`load_results` reads and hands on with ``check``
(:class:`~stlagc_cli.report.load.CheckDocument`); a caller holding the columns in memory
passes them as ``build_report(..., agent_table=columns)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..limits import LIMITS, Limits
from .report_data import ReportData
from .page import assemble
from .load import CheckDocument, load_results, load_trajectory, read_agent_table, write_report

__all__ = ["build_report", "write_report", "load_results", "load_trajectory", "read_agent_table", "CheckDocument"]


def build_report(check: dict, verdict: dict | None, trajectory: Mapping[str, np.ndarray] | None,
                 *, focus: Sequence[int] = (), agent_table: Mapping[str, object] | None = None,
                 limits: Limits = LIMITS) -> str:
    """The report's HTML text.

    ``check`` is the ``stlagc check --json`` document; ``verdict`` (``verdict.json``) and
    ``trajectory`` (the arrays of ``trajectory.npz``) may be None for a report of the check
    alone. ``focus`` lists agent ids to plot in addition to the four with the smallest
    robustness and the four with the smallest funnel margin (every agent up to 12).
    ``agent_table`` (name -> column, as ``agents.parquet`` holds them) is read when
    ``check["agents"]`` is null; by default the one :func:`load_results` attached to ``check``.
    Raises :class:`~stlagc_cli.report.report_data.FocusError` (a UsageError and a
    ValueError) for a focus id that is not an agent of the scenario. ``limits.table_rows_max``:
    the tables list every agent up to this many (:class:`~stlagc_cli.limits.Limits`).
    """
    if agent_table is None:
        agent_table = getattr(check, "agent_table", None)
    return assemble(ReportData.build(check, verdict, trajectory, focus, agent_table, limits))
