"""A verdict's contracts part applied to a small verdict dict, as ``outputs/verdict.build_verdict``
applies it: for the blame tests (``tests/test_blame_root.py``, ``tests/test_contract_monitor.py``)."""

from __future__ import annotations

from stlagc_cli.outputs.contract_verdict import contracts_part


def with_contracts(verdict: dict, result, sim, robustness, causes=None, covered: bool = False) -> dict:
    """``verdict`` (a ``summary`` and ``warnings``) with the contracts section, the warnings they
    raise and the summary's blame fields."""
    part = contracts_part(result, sim, robustness, causes, covered)
    return {"contracts": part.section.to_json(), "warnings": verdict["warnings"] + list(part.warnings),
            "summary": dict(verdict["summary"], contracts_broken=part.broken,
                            first_broken_contract=part.first_broken, unexplained_roots=part.unexplained_roots)}
