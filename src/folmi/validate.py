"""The one validator of numbers, matrices and orders at folmi's public boundary.

Every function raises TypeError (wrong kind of object) or ValueError (wrong value) with a
message that names the argument; file readers turn these into one-line input errors.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["matrix", "vector", "alpha", "real", "integer", "text", "loop_magnitude"]


def _show(value) -> str:
    """A short repr for messages; integers too long to print (4300 digits) by their size."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool) and \
            abs(int(value)).bit_length() > 100:
        return f"an integer of about {int(abs(int(value)).bit_length() * 0.30103)} digits"
    text = repr(value)
    return text if len(text) <= 40 else text[:36] + "..."


def _float(value, name: str) -> float:
    try:
        return float(value)
    except OverflowError:
        raise ValueError(f"{name} is too large ({_show(value)})") from None


def _numeric_array(value, name: str) -> np.ndarray:
    if isinstance(value, str | bytes | bool):
        raise TypeError(f"{name} must be numeric, got {type(value).__name__} {_show(value)}")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real matrix of numbers") from None
    if arr.dtype.kind not in "iuf" or arr.dtype == object:
        kind = {"b": "booleans", "U": "strings", "S": "strings", "c": "complex numbers"}.get(
            arr.dtype.kind, "non-numeric entries")
        raise TypeError(f"{name} must hold real numbers, got {kind}")
    return arr.astype(float)


def matrix(value, name: str, rows: int | None = None, cols: int | None = None,
           allow_empty: bool = False) -> np.ndarray:
    """A finite real 2-D float array (a new array), or TypeError / ValueError naming it."""
    if isinstance(value, list | tuple) and len(value) == 0:
        value = np.zeros((0, 0))
    arr = _numeric_array(value, name)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a 2-D matrix, got shape {arr.shape}")
    if rows is not None and arr.shape[0] != rows:
        raise ValueError(f"{name} must have {rows} rows, got shape {arr.shape}")
    if cols is not None and arr.shape[1] != cols:
        raise ValueError(f"{name} must have {cols} columns, got shape {arr.shape}")
    if not allow_empty and arr.size == 0:
        raise ValueError(f"{name} must not be empty, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has a non-finite entry (NaN or Inf)")
    return arr


def vector(value, name: str, n: int) -> np.ndarray:
    """A finite real vector of n entries (any shape with n entries is flattened)."""
    arr = _numeric_array(value, name).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has a non-finite entry (NaN or Inf)")
    return arr


def real(value, name: str, low: float | None = None, high: float | None = None,
         low_open: bool = False, high_open: bool = False) -> float:
    """A finite real number in [low, high] (open ends on request), as float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {_show(value)}")
    x = _float(value, name)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {_show(value)}")
    if low is not None and (x <= low if low_open else x < low):
        raise ValueError(f"{name} must be {'>' if low_open else '>='} {low:g}, got {x:g}")
    if high is not None and (x >= high if high_open else x > high):
        raise ValueError(f"{name} must be {'<' if high_open else '<='} {high:g}, got {x:g}")
    from .exactnum import Exact

    return value if isinstance(value, Exact) else x  # an Exact keeps its rational


def alpha(value, name: str = "alpha") -> float:
    """The fractional order: a real number with 0 < α < 2."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {_show(value)}")
    a = _float(value, name)
    if not math.isfinite(a) or not 0 < a < 2:
        raise ValueError(f"{name} must satisfy 0 < alpha < 2, got {_show(value)}")
    return a


def integer(value, name: str, low: int | None = None, high: int | None = None) -> int:
    """An integer (not a bool) in [low, high]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {_show(value)}")
    v = int(value)
    if low is not None and v < low:
        raise ValueError(f"{name} must be >= {low}, got {_show(v)}")
    if high is not None and v > high:
        raise ValueError(f"{name} must be <= {high:,}, got {_show(v)}")
    return v


def text(value, name: str) -> str:
    """A string (``name``, ``description``): TypeError for anything else."""
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a string, got {type(value).__name__}")
    return value


def loop_magnitude(plant, controller, src: str = "plant/controller") -> None:
    """InputError (naming ``src``) if the closed loop's entries (every block of eq. 20:
    A + B D_C C, B C_C, B_C C, A_C) could pass 1e150, where double precision cannot
    analyse them."""
    from .defaults import MAX_ENTRY
    from .errors import InputError

    def top(*arrays) -> float:
        return max((float(np.abs(a).max(initial=0.0)) for a in arrays), default=0.0)

    a = top(plant.A.lower, plant.A.upper)
    b = max(top(plant.B.lower, plant.B.upper), 1.0)
    c = max(top(plant.C), 1.0)
    k = top(controller.matrix())
    width = plant.n + plant.l + plant.m + controller.order
    with np.errstate(over="ignore", invalid="ignore"):
        est = a + width**2 * b * k * c + k
    if not np.isfinite(est) or est > MAX_ENTRY:
        raise InputError(src, "", "entries too large to analyse in double precision "
                         f"(closed-loop entries up to about {est:.3g}: plant entries up to "
                         f"{max(a, top(plant.B.lower, plant.B.upper), top(plant.C)):.3g}, "
                         f"controller entries up to {k:.3g})")
