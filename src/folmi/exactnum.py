"""Exact numbers: the rationals a user writes, their doubles and the distance between them.

A number in a plant or controller file (``0.1``, ``2^53 + 1`` as an integer) means the
rational it spells, not the nearest double.  folmi computes with the nearest doubles and
keeps the rationals beside them:

- proofs use balls that contain the rational (centre: the nearest double; radius: an
  upward-rounded bound of the distance, :func:`radius`);
- a counterexample is a rational member inside the box as written (:func:`clamp`);
- a scalar option (``--stability-margin 0.1``) is an :class:`Exact`: a float that remembers
  the rational it was parsed from.

A float given through the Python API is exact as the double it is.
"""

from __future__ import annotations

import math
from decimal import Decimal
from fractions import Fraction

import numpy as np

__all__ = ["Exact", "NotFinite", "fraction", "fractions", "nearest", "down", "up", "radius",
           "clamp", "decimal_string", "decimal_strings", "is_float_exact"]


class NotFinite(ValueError):
    """A number that is NaN, infinite or beyond the double range."""


class Exact(float):
    """A float (the nearest double) that remembers the rational ``q`` it stands for."""

    q: Fraction

    def __new__(cls, value) -> Exact:
        q = fraction(value)
        try:
            f = nearest(q)
        except OverflowError:
            raise NotFinite(f"{value} is beyond the double range") from None
        self = super().__new__(cls, f)
        self.q = q
        return self

    def __reduce__(self):  # pickles (Dask) as the exact rational
        return (Exact, (str(self.q),))


def fraction(x) -> Fraction:
    """The exact rational of x: an :class:`Exact`'s rational, a float as the double it is,
    an int, a Decimal, a Fraction, or a decimal / ``p/q`` string."""
    if isinstance(x, Exact):
        return x.q
    if isinstance(x, Fraction):
        return x
    if isinstance(x, bool):
        raise TypeError("a boolean is not a number")
    if isinstance(x, int | np.integer):
        return Fraction(int(x))
    if isinstance(x, float | np.floating):
        if not math.isfinite(float(x)):
            raise NotFinite(f"not a finite number: {x}")
        return Fraction(float(x))
    if isinstance(x, Decimal):
        if not x.is_finite():
            raise NotFinite(f"not a finite number: {x}")
        return Fraction(x)
    if isinstance(x, str):
        text = x.strip().replace("_", "")
        try:
            d = Decimal(text)
        except ArithmeticError:
            return Fraction(text)  # "p/q" (ValueError if malformed)
        if not d.is_finite():
            raise NotFinite(f"not a finite number: {x}")
        return Fraction(d)
    raise TypeError(f"not a number: {type(x).__name__}")


def fractions(values) -> np.ndarray:
    """An object array of :func:`fraction` of every entry (any nesting of lists / arrays)."""
    arr = np.asarray(values, dtype=object)
    out = np.empty(arr.shape, dtype=object)
    for idx, v in np.ndenumerate(arr):
        out[idx] = fraction(v)
    return out


def nearest(q: Fraction) -> float:
    """The double nearest to q (correctly rounded; OverflowError beyond the float range)."""
    return q.numerator / q.denominator


def down(q: Fraction) -> float:
    """The largest double <= q."""
    f = nearest(q)
    return f if Fraction(f) <= q else math.nextafter(f, -math.inf)


def up(q: Fraction) -> float:
    """The smallest double >= q."""
    f = nearest(q)
    return f if Fraction(f) >= q else math.nextafter(f, math.inf)


def is_float_exact(q: np.ndarray, f: np.ndarray) -> bool:
    """True if every rational of q equals the double beside it in f."""
    return all(Fraction(float(b)) == a for a, b in zip(q.ravel(), np.ravel(f), strict=True))


def radius(q: np.ndarray | None, f: np.ndarray) -> np.ndarray:
    """Upward-rounded |q − f| entrywise (zeros when q is None: f is exact)."""
    f = np.asarray(f, dtype=float)
    out = np.zeros(f.shape)
    if q is None:
        return out
    for idx, a in np.ndenumerate(q):
        d = abs(a - Fraction(float(f[idx])))
        if d:
            out[idx] = up(d)
    return out


def clamp(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, lo_f: np.ndarray,
          hi_f: np.ndarray) -> np.ndarray:
    """The rational member nearest to the doubles x inside [lo, hi] (object arrays): an entry
    equal to the double of a bound is that bound exactly (vertices stay vertices); any other
    is the double itself, clamped into the exact interval."""
    out = np.empty(np.shape(x), dtype=object)
    for idx, v in np.ndenumerate(np.asarray(x, dtype=float)):
        a, b = lo[idx], hi[idx]
        if v == hi_f[idx]:
            out[idx] = b
        elif v == lo_f[idx]:
            out[idx] = a
        else:
            out[idx] = min(max(Fraction(float(v)), a), b)
    return out


def decimal_string(q: Fraction) -> str:
    """q as a finite decimal when its denominator is 2^a 5^b (every double is), else "p/q"."""
    d = q.denominator
    a = b = 0
    while d % 2 == 0:
        d //= 2
        a += 1
    while d % 5 == 0:
        d //= 5
        b += 1
    if d != 1:
        return f"{q.numerator}/{q.denominator}"
    digits = max(a, b)
    scaled = q * 10**digits  # an integer
    sign = "-" if scaled < 0 else ""
    s = str(abs(int(scaled))).rjust(digits + 1, "0")
    whole, frac = s[: len(s) - digits], s[len(s) - digits:]
    return f"{sign}{whole}.{frac}" if digits else f"{sign}{whole}"


def decimal_strings(q: np.ndarray) -> list:
    """Nested lists of :func:`decimal_string` (for JSON)."""
    return np.vectorize(decimal_string, otypes=[object])(q).tolist() if q.size else \
        np.asarray(q).tolist()
