"""stlagc: compile multi-agent STL scenarios into distributed funnel controllers.

The pipeline, one module per stage (see ``stlagc_cli.pipeline``)::

    source (YAML + spans) -> scenario (pydantic) -> parser (STL/expr AST)
      -> compile (families, index maps) -> graphs -> conditions -> synthesis
      -> simulate -> verify -> results / report
"""

__version__ = "0.1.0"
