"""The thresholds are one frozen value (``stlagc_cli/limits.py``); the modules' named constants
are its defaults, so ARCHITECTURE.md's ``HELD_BYTES`` and the rest say what a run does."""

from __future__ import annotations

import dataclasses

import pytest

from stlagc_cli.limits import LIMITS, Limits
from stlagc_cli.outputs import streaming
from stlagc_cli.report import report_data
from stlagc_cli.simulation import background, between


def test_the_module_constants_are_the_defaults():
    assert (streaming.HELD_BYTES, between.INTERPOLANT_BYTES, background.BACKGROUND_MIN_STATES,
            report_data.TABLE_ROWS_MAX) == (LIMITS.held_bytes, LIMITS.interpolant_bytes,
                                            LIMITS.background_min_states, LIMITS.table_rows_max)
    assert LIMITS == Limits() and LIMITS.held_bytes == 64 << 20


def test_limits_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        LIMITS.held_bytes = 0  # type: ignore[misc]
    assert dataclasses.replace(LIMITS, held_bytes=0).held_bytes == 0 and LIMITS.held_bytes == 64 << 20
