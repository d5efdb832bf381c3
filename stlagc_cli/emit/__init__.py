"""``stlagc compile SPEC.yaml --emit sim.py``: a standalone simulation program (numpy + scipy only).

:func:`emit_program` (:mod:`.program`) assembles the program from the generated expression
code (:mod:`.exprgen`, :mod:`.models`, :mod:`.tasks`), the library's own source copied in
(:mod:`.runtime`) and the baked data (:mod:`.data`).
"""

from .program import emit_program

__all__ = ["emit_program"]
