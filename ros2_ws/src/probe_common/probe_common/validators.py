"""Validators of plain numbers at the boundary (no ROS): one policy for every package.

Policy: a number is an ``int`` or ``float`` (or anything ``float()`` accepts, such as a
numpy scalar or a numeric string from YAML), **never a bool** (``True`` is not a speed);
it must be finite, and ``> 0`` (or ``>= 0`` with ``allow_zero``). The error names the
value: ``"<name> must be a number, got ..."`` or ``"<name> must be finite and > 0, got
..."``. Callers choose the exception class (their boundary's error type). :func:`checked_array`
is the one shape check of arrays (fixed shapes, any length on an axis, any leading axes;
finite on request); :func:`dataclass_from_mapping` builds a
settings record from a flat mapping, refusing keys it does not know.

numpy is imported by :func:`checked_array` only: the number checks are what the command
lines' argument parsers use, and ``--help`` must not pay for numpy (docs/benchmarks.md).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

__all__ = ["checked_array", "dataclass_from_mapping", "is_integer", "positive_number"]


def is_integer(value: Any) -> bool:
    """Whether ``value`` is an integer (``int`` or a numpy integer), **never a bool**.

    The one test of "an integer" at every boundary: ``True`` is not a count, a seed or a
    number of generations, although Python's ``bool`` is an ``int``.
    """
    # numpy's integer types register as numbers.Integral
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def positive_number(
    value: Any, name: str, *, allow_zero: bool = False, error: type[Exception] = ValueError
) -> float:
    """Coerce to a finite float ``> 0`` (``>= 0`` with ``allow_zero``), or raise ``error``.

    Parameters
    ----------
    value : any
        What the caller was given.
    name : str
        Named in the message.
    allow_zero : bool
        Accept 0.
    error : exception type
        Raised (with one message argument) when the value is refused.

    Returns
    -------
    float
    """
    if isinstance(value, bool):
        raise error(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be a number, got {value!r}") from exc
    ok = math.isfinite(number) and (number >= 0 if allow_zero else number > 0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise error(f"{name} must be finite and {bound}, got {value!r}")
    return number


def checked_array(
    value: Any,
    shape: tuple[Any, ...],
    name: str,
    *,
    error: Callable[[str], Exception] = ValueError,
    finite: bool = False,
    copy: bool = True,
) -> np.ndarray:
    """Coerce to a float64 array of ``shape``, or raise ``error(message)``: the one shape check.

    Parameters
    ----------
    value : array_like
    shape : tuple
        The expected shape. An entry ``None`` matches any length on that axis; a leading
        ``...`` matches any number of leading axes (``(..., 3)``: any stack of 3-vectors).
    name : str
        Named in the message (``"axes_world must have shape (n, 3), got (2, 4)"``).
    error : callable
        Exception class (or factory taking the message) raised when the value is refused.
    finite : bool
        Also refuse NaN and infinities (``"<name> must be finite, got non-finite values"``).
    copy : bool
        Return a new array (default) or, where the input already is one, the input itself.

    Returns
    -------
    ndarray, float64, of the expected shape
    """
    import numpy as np

    arr = np.array(value, dtype=float) if copy else np.asarray(value, dtype=float)
    if not _shape_matches(arr.shape, shape):
        shown = f": {value!r}" if arr.size <= 16 else ""
        raise error(f"{name} must have shape {_shape_text(shape)}, got {arr.shape}{shown}")
    if finite and not np.all(np.isfinite(arr)):
        raise error(f"{name} must be finite, got non-finite values")
    return arr


def _shape_matches(actual: tuple[int, ...], expected: tuple[Any, ...]) -> bool:
    if expected[:1] == (...,):
        tail = expected[1:]
        if len(actual) < len(tail):
            return False
        actual = actual[len(actual) - len(tail) :]
        expected = tail
    return len(actual) == len(expected) and all(
        e is None or a == e for a, e in zip(actual, expected, strict=True)
    )


def _shape_text(shape: tuple[Any, ...]) -> str:
    if all(isinstance(e, int) for e in shape):
        return str(tuple(shape))
    words = ["..." if e is ... else "n" if e is None else str(e) for e in shape]
    return "(" + ", ".join(words) + ")"


def dataclass_from_mapping(
    cls: type, data: Mapping[str, Any], what: str, *, error: Callable[[str], Exception]
) -> Any:
    """``cls(**data)`` for a dataclass ``cls``, refusing unknown keys by name.

    Parameters
    ----------
    cls : dataclass type
    data : mapping
        Flat mapping of field names to values (a YAML file's, a node's parameters).
    what : str
        What the fields are, for the message (``"driver setting"``).
    error : callable
        Exception class (or factory taking the message) raised for unknown keys; what
        ``cls`` itself raises passes through unchanged.
    """
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise error(f"unknown {what}(s): {', '.join(unknown)}")
    return cls(**dict(data))
