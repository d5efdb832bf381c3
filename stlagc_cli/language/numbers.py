"""The number types of the scenario format, shared by its models (``scenario``, ``sweep``).

A number in a scenario is finite, is not ``true``/``false`` (YAML reads them as 1/0), and
stays within :data:`~stlagc_cli.language.parser.MAX_MAGNITUDE`; an integer stays within
2**53, where a float still holds every integer. ``Finite`` and ``Count`` say so once, so that
``sweep:`` and ``deployment:`` are checked as strictly as the rest of the file.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import AllowInfNan, BeforeValidator
from pydantic_core import PydanticCustomError

from .parser import MAX_MAGNITUDE

__all__ = ["MAX_INTEGER", "Finite", "Count", "Scalar", "plain_number", "out_of_range"]

#: Largest integer a scenario may write: beyond 2**53 a float no longer holds every integer.
MAX_INTEGER = 2 ** 53


def plain_number(value: Any) -> Any:
    """Refuse what YAML or pydantic would quietly turn into a number: true/false (read as 1/0),
    inf/nan, and integers too large for a float (a 401-digit literal)."""
    if isinstance(value, bool):
        raise ValueError(f"expected a number, not {str(value).lower()}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"must be a finite number, not {value}")
    if isinstance(value, float) and abs(value) > MAX_MAGNITUDE:
        raise ValueError(f"{value:g} is too large (at most {MAX_MAGNITUDE:g} in magnitude)")
    if isinstance(value, int) and abs(value) > MAX_INTEGER:
        raise ValueError(f"the integer {str(value)[:20]}{'...' if len(str(value)) > 20 else ''} is too large "
                         f"(at most 2^53 = {MAX_INTEGER})")
    return value


def out_of_range(message: str) -> PydanticCustomError:
    """A model validator's error that the loader reports as ``[out-of-range]`` (a value of the
    right type outside what the field allows, such as a reversed ``[lo, hi]``)."""
    return PydanticCustomError("out_of_range", message)


#: A finite float: the one number type of the scenario's models (no bool, inf, nan).
Finite = Annotated[float, BeforeValidator(plain_number), AllowInfNan(False)]
#: A non-negative integer of a plain size or count (no bool, no float).
Count = Annotated[int, BeforeValidator(plain_number)]
#: A finite number or an expression string (parsed later by our grammar).
Scalar = Annotated[float | int | str, BeforeValidator(plain_number)]
