"""The sizes at which a run changes how it works, as one frozen value.

Each limit changes *how* a run is carried out or how much a page lists, never its numbers:
a run held in memory and one streamed to disk publish the same store, a run sampled on a
second thread the same arrays. The defaults are :data:`LIMITS`; a caller (a test, a benchmark) passes its own
:class:`Limits` to :func:`stlagc_cli.run.run` (``RunOptions.limits``) or to
:func:`stlagc_cli.simulation.integrate.simulate` (``limits=``), or to
:func:`stlagc_cli.report.build_report` (``limits=``), instead of changing a module's
globals. Plain data, importing nothing of the package.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Limits:
    """Attributes
    ----------
    held_bytes : a run's samples are held in memory up to this many bytes, then its store
        streams to disk (``outputs/streaming.RunStore``; 64 MiB: rooms up to ~5,000 agents).
    interpolant_bytes : every solver step's interpolant is kept for the verdict up to this
        many bytes (``simulation/between.StepInterpolants``); beyond, the samples decide.
    background_min_states : from this many states a streamed run's samples are computed and
        written on a second thread (``simulation/background``).
    table_rows_max : the report's agent and funnel tables list every agent up to this many,
        a selection beyond (``report/report_data.ReportData.table_rows``).
    """

    held_bytes: int = 64 << 20
    interpolant_bytes: int = 64 << 20
    background_min_states: int = 10_000
    table_rows_max: int = 20_000


#: The defaults.
LIMITS = Limits()
