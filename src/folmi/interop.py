"""python-control interop: interval plants from state-space models and back.

:func:`plant_from_statespace` and :func:`plant_from_arrays` build an
:class:`~folmi.models.IntervalPlant` around a nominal model, with the uncertainty given as
relative radii (``rel``), absolute radii (``abs``) or explicit bounds (``lower`` /
``upper``).  :func:`nominal_statespace` returns the plant's nominal model (the midpoints
A0, B0 of eq. 4) as a ``control.StateSpace``.  They are also reachable as
``IntervalPlant.from_statespace``, ``IntervalPlant.from_arrays`` and
``IntervalPlant.nominal_statespace``.

A ``control.StateSpace`` has no fractional order: the order α is an argument of the
constructors and stays in the plant (``plant.alpha``); :func:`nominal_statespace` drops it,
so the StateSpace it returns is the plant with s^α read as s.

Bounds are exact.  For a radius r (``rel * |a0|`` or ``abs``) the bounds are a0 − r and
a0 + r as rationals, for the exact values of the doubles a0, ``rel`` and ``abs``; the plant
keeps them (``IntervalMatrix.exact``), its doubles are the nearest ones, and every proof
covers the exact box.  python-control is imported only by the
functions that need it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from . import validate
from .models import IntervalMatrix, IntervalPlant

if TYPE_CHECKING:  # pragma: no cover
    import control

__all__ = ["plant_from_statespace", "plant_from_arrays", "nominal_statespace"]

_KEYS = ("A", "B")


def _per_matrix(spec: Any, option: str, nominal: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``rel`` / ``abs``: a number for A and B, or {"A": ..., "B": ...} of numbers or
    matrices; the radius factors as arrays of the shapes of A and B (0 where not given)."""
    if isinstance(spec, Mapping):
        unknown = sorted(str(k) for k in spec if k not in _KEYS)
        if unknown:
            raise ValueError(f"{option} has an unknown key {unknown[0]!r} (use 'A' and 'B')")
        items = {k: spec.get(k, 0.0) for k in _KEYS}
    elif isinstance(spec, bool) or not isinstance(spec, int | float | np.integer | np.floating):
        raise TypeError(f"{option} must be a number or a dict {{'A': ..., 'B': ...}} of numbers "
                        f"or matrices, got {type(spec).__name__}")
    else:
        items = {k: spec for k in _KEYS}
    out = {}
    for key, value in items.items():
        name = f"{option}[{key!r}]" if isinstance(spec, Mapping) else option
        shape = nominal[key].shape
        if np.ndim(value) == 0:
            x = validate.real(value.item() if isinstance(value, np.generic) else value, name,
                              low=0.0)
            arr = np.full(shape, x)
        else:
            arr = validate.matrix(value, name, rows=shape[0], cols=shape[1])
            if np.any(arr < 0):
                raise ValueError(f"{name} must be >= 0 entry-wise")
        out[key] = arr
    return out


def _bounds_dict(value: Any, option: str, nominal: dict[str, np.ndarray]
                 ) -> dict[str, np.ndarray]:
    """``lower`` / ``upper``: {"A": matrix, "B": matrix} (either key may be left out)."""
    if not isinstance(value, Mapping):
        raise TypeError(f"{option} must be a dict {{'A': matrix, 'B': matrix}}, got "
                        f"{type(value).__name__}")
    unknown = sorted(str(k) for k in value if k not in _KEYS)
    if unknown:
        raise ValueError(f"{option} has an unknown key {unknown[0]!r} (use 'A' and 'B')")
    out = {}
    for key in _KEYS:
        if key in value:
            shape = nominal[key].shape
            out[key] = validate.matrix(value[key], f"{option}[{key!r}]", rows=shape[0],
                                       cols=shape[1])
    return out


def _box(nominal: np.ndarray, factor: np.ndarray, relative: bool) -> IntervalMatrix:
    """[a0 − r, a0 + r] exactly (rationals), r = factor·abs(a0) (relative) or factor
    (absolute); doubles are exact as they are, Fractions and Decimals as written."""
    from .exactnum import fractions

    a, s = fractions(nominal), fractions(factor)
    r = s * abs(a) if relative else s
    return IntervalMatrix.from_exact(a - r, a + r)


def plant_from_arrays(
    alpha: float,
    A: Any,
    B: Any,
    C: Any,
    *,
    rel: float | Mapping[str, Any] | None = None,
    abs: float | Mapping[str, Any] | None = None,  # shadows the builtin: the documented name
    lower: Mapping[str, Any] | None = None,
    upper: Mapping[str, Any] | None = None,
    name: str = "",
) -> IntervalPlant:
    """An interval plant around the nominal matrices (A, B, C).

    Give at most one kind of uncertainty: ``rel`` (radius ``rel * abs(a0)`` per entry, so a
    negative entry gets the same relative spread as a positive one), ``abs`` (radius =
    abs), or explicit ``lower`` and ``upper`` bounds.  With none of them the plant is
    certain.  Bounds from ``rel`` / ``abs`` are exact rationals (see :mod:`folmi.interop`).

    Parameters
    ----------
    alpha : float
        The fractional order, 0 < α < 2.
    A, B, C : array_like
        The nominal matrices: A n × n, B n × l, C m × n.  C is certain.
    rel : float or dict, optional
        Relative radii.  A number applies to every entry of A and B; a dict
        ``{"A": ..., "B": ...}`` gives a number or a matrix of the shape of A (of B) for
        each, and a key left out means that matrix is certain.  Entries must be >= 0.
    abs : float or dict, optional
        Absolute radii, in the same forms as ``rel``.
    lower, upper : dict, optional
        Explicit bounds ``{"A": matrix, "B": matrix}``; give both, with the same keys (a
        matrix left out is certain).  The nominal matrices must lie inside them.
    name : str, optional
        The plant's name (shown by the CLI and written to plant files).

    Returns
    -------
    IntervalPlant
        The plant D^α x = A x + B u, y = C x with A and B in the box.

    Raises
    ------
    TypeError
        A matrix or radius of the wrong kind, or ``name`` not a string.
    ValueError
        Wrong shapes, negative or non-finite radii, more than one kind of uncertainty,
        ``lower`` without ``upper`` (or different keys), a nominal entry outside its bounds,
        or α outside (0, 2).

    Examples
    --------
    >>> from folmi.interop import plant_from_arrays
    >>> p = plant_from_arrays(0.9, [[-1.0, 2.0], [0.0, -3.0]], [[1.0], [0.5]], [[1.0, 0.0]],
    ...                       rel=0.25)
    >>> p.A.lower.tolist(), p.A.upper.tolist()
    ([[-1.25, 1.5], [0.0, -3.75]], [[-0.75, 2.5], [0.0, -2.25]])
    >>> p.uncertain_entries  # the zero entry of A has no relative spread
    5
    """
    A0 = validate.matrix(A, "A")
    B0 = validate.matrix(B, "B")
    C0 = validate.matrix(C, "C")
    if not isinstance(name, str):
        raise TypeError(f"name must be a string, got {type(name).__name__}")
    nominal = {"A": A0, "B": B0}
    if A0.shape[0] != A0.shape[1]:
        raise ValueError(f"A must be square, got shape {A0.shape}")
    if B0.shape[0] != A0.shape[0]:
        raise ValueError(f"B must have {A0.shape[0]} rows (as A), got shape {B0.shape}")
    given = [k for k, v in (("rel", rel), ("abs", abs), ("lower", lower), ("upper", upper))
             if v is not None]
    kinds = {"lower/upper" if k in ("lower", "upper") else k for k in given}
    if len(kinds) > 1:
        raise ValueError(f"give one kind of uncertainty, got {' and '.join(sorted(kinds))}")
    if rel is not None or abs is not None:
        relative = rel is not None
        factors = _per_matrix(rel if relative else abs, "rel" if relative else "abs", nominal)
        boxes = {k: _box(nominal[k], factors[k], relative) for k in _KEYS}
    elif lower is not None or upper is not None:
        if lower is None or upper is None:
            raise ValueError("lower and upper must be given together")
        lo, hi = _bounds_dict(lower, "lower", nominal), _bounds_dict(upper, "upper", nominal)
        if set(lo) != set(hi):
            raise ValueError(f"lower and upper must have the same keys, got {sorted(lo)} and "
                             f"{sorted(hi)}")
        boxes = {}
        for key in _KEYS:
            if key not in lo:
                boxes[key] = IntervalMatrix.certain(nominal[key])
                continue
            outside = np.argwhere((nominal[key] < lo[key]) | (nominal[key] > hi[key]))
            if outside.size:
                i, j = outside[0]
                raise ValueError(f"the nominal {key}[{i + 1}, {j + 1}] = "
                                 f"{float(nominal[key][i, j])!r} is outside [lower, upper] = "
                                 f"[{float(lo[key][i, j])!r}, {float(hi[key][i, j])!r}]")
            boxes[key] = IntervalMatrix(lo[key], hi[key])
    else:
        boxes = {k: IntervalMatrix.certain(nominal[k]) for k in _KEYS}
    return IntervalPlant(alpha, boxes["A"], boxes["B"], C0, name)


def plant_from_statespace(
    sys: control.StateSpace,
    alpha: float,
    *,
    rel: float | Mapping[str, Any] | None = None,
    abs: float | Mapping[str, Any] | None = None,  # shadows the builtin: the documented name
    lower: Mapping[str, Any] | None = None,
    upper: Mapping[str, Any] | None = None,
    name: str = "",
) -> IntervalPlant:
    """An interval plant around the A, B, C of a continuous python-control StateSpace.

    The model is read as D^α x = A x + B u, y = C x (s^α in place of s); the uncertainty
    is given as in :func:`plant_from_arrays`.

    Parameters
    ----------
    sys : control.StateSpace
        A continuous-time model (``dt`` 0 or None) with D = 0.
    alpha : float
        The fractional order, 0 < α < 2 (a StateSpace does not carry one).
    rel, abs, lower, upper : optional
        The uncertainty, as in :func:`plant_from_arrays`.
    name : str, optional
        The plant's name; by default the system's own name when it was given one.

    Returns
    -------
    IntervalPlant
        The interval plant with nominal matrices sys.A, sys.B and output matrix sys.C.

    Raises
    ------
    TypeError
        ``sys`` is not a ``control.StateSpace``, or as in :func:`plant_from_arrays`.
    ValueError
        ``sys`` is discrete-time, has no states, or has a non-zero D (folmi's plants are
        strictly proper), or as in :func:`plant_from_arrays`.

    Examples
    --------
    >>> import control
    >>> from folmi import IntervalPlant
    >>> G = control.ss([[-1.0, 1.0], [0.0, -2.0]], [[0.0], [1.0]], [[1.0, 0.0]], 0)
    >>> p = IntervalPlant.from_statespace(G, 0.8, abs={"A": 0.5})
    >>> p.A.lower.tolist(), p.is_certain, p.B.is_certain
    ([[-1.5, 0.5], [-0.5, -2.5]], False, True)
    """
    import control

    if not isinstance(sys, control.StateSpace):
        raise TypeError(f"sys must be a control.StateSpace, got {type(sys).__name__}")
    if control.isdtime(sys, strict=True):
        raise ValueError(f"sys must be continuous-time, got a discrete system (dt = {sys.dt})")
    if sys.nstates == 0:
        raise ValueError("sys has no states (a static gain is not a plant)")
    D = np.asarray(sys.D, dtype=float)
    if np.any(D != 0):
        raise ValueError("sys has a non-zero D (feedthrough); folmi's plants are y = C x")
    if not name and not _default_name(sys):
        name = str(sys.name)
    return plant_from_arrays(alpha, sys.A, sys.B, sys.C, rel=rel, abs=abs, lower=lower,
                             upper=upper, name=name)


def _default_name(sys: control.StateSpace) -> bool:
    """True for python-control's generated names (``sys[3]``), which are not worth keeping."""
    text = str(sys.name or "")
    return not text or (text.startswith("sys[") and text.endswith("]"))


def nominal_statespace(plant: IntervalPlant) -> control.StateSpace:
    """The nominal plant as ``control.ss(A0, B0, C, 0)``, A0 and B0 the midpoints (eq. 4).

    The order α is not part of a StateSpace: it stays in ``plant.alpha``.  The returned
    system is the nominal plant with s^α read as s (exact for α = 1).  Inputs are named
    u1..ul, outputs y1..ym and states x1..xn (the plant's name is not used: python-control
    refuses some characters in system names), matching the controller's StateSpace
    (:meth:`folmi.models.Controller.to_statespace`: inputs y, outputs u).  For
    ``G = nominal_statespace(plant)`` and ``K = controller.to_statespace()``,
    ``control.feedback(G, K, sign=+1).A`` is :func:`folmi.closed_loop` of the nominal
    plant (folmi's loop is u = K y, positive feedback).

    Parameters
    ----------
    plant : IntervalPlant
        The interval plant.

    Returns
    -------
    control.StateSpace
        The continuous-time nominal model, D = 0 (m × l).

    Raises
    ------
    TypeError
        ``plant`` is not an :class:`~folmi.models.IntervalPlant`.

    Examples
    --------
    >>> import folmi
    >>> plant = folmi.load_plant("examples/paper-example-1.toml")
    >>> G = plant.nominal_statespace()
    >>> G.nstates, G.ninputs, G.noutputs, plant.alpha
    (3, 1, 1, 0.75)
    """
    import control

    if not isinstance(plant, IntervalPlant):
        raise TypeError(f"plant must be an IntervalPlant, got {type(plant).__name__}")
    A0, B0 = plant.nominal()
    return control.ss(A0, B0, plant.C, np.zeros((plant.m, plant.l)),
                      inputs=[f"u{i + 1}" for i in range(plant.l)],
                      outputs=[f"y{i + 1}" for i in range(plant.m)],
                      states=[f"x{i + 1}" for i in range(plant.n)])
