"""stlagc: compile multi-agent STL scenarios into distributed funnel controllers.

The pipeline, one folder per stage (``ARCHITECTURE.md``; the stages in ``stlagc_cli.pipeline``)::

    language (YAML + spans, scenario models, STL/expr AST) -> compiler (the plan)
      -> analysis (graphs, conditions, predicates, synthesis)
      -> simulation (controller, closed loop, integrator) -> monitor (exact STL robustness)
      -> outputs (check document, results directory) / report / emit
"""

__version__ = "0.1.0"

__all__ = ["load", "Scenario", "to_xarray", "__version__"]


def __getattr__(name: str):
    # The Python API (stlagc_cli.api) loads on first use, so that `stlagc --version` and the
    # command line's start-up do not import the whole pipeline.
    if name in ("load", "Scenario", "to_xarray"):
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'stlagc_cli' has no attribute {name!r}")
