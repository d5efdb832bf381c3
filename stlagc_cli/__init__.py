"""stlagc: compile multi-agent STL scenarios into distributed funnel controllers.

The pipeline, one folder per stage (``ARCHITECTURE.md``; the stages in ``stlagc_cli.pipeline``)::

    language (YAML + spans, scenario models, STL/expr AST) -> compiler (the plan)
      -> analysis (graphs, conditions, predicates, synthesis)
      -> simulation (controller, closed loop, integrator) -> monitor (exact STL robustness)
      -> outputs (check document, results directory) / report / emit
"""

__version__ = "0.1.0"
