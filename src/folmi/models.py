"""Interval matrices, interval fractional-order plants, controllers and the closed loop.

Models know nothing about solvers.  Shapes follow python-control: ``A`` is n x n,
``B`` is n x l, ``C`` is m x n; a controller has ``A_C`` (n_c x n_c), ``B_C`` (n_c x m),
``C_C`` (l x n_c) and ``D_C`` (l x m).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, fields
from fractions import Fraction

import numpy as np

from . import validate

__all__ = ["IntervalMatrix", "IntervalPlant", "Controller", "closed_loop", "closed_loop_batch",
           "augmented"]


def _key(value) -> object:
    """A hashable, exact key of a field: arrays by shape and bytes (object arrays by their
    values), the rest as they are."""
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            return (value.shape, tuple(value.ravel()))
        return (value.shape, value.dtype.str, value.tobytes())
    if isinstance(value, tuple):
        return tuple(_key(v) for v in value)
    if isinstance(value, IntervalMatrix | IntervalPlant | Controller):
        return value._key()
    return value


class _ArrayValue:
    """Exact, array-safe ``==`` and ``hash`` for frozen dataclasses with ndarray fields."""

    def _key(self) -> tuple:
        return (type(self).__name__, *(_key(getattr(self, f.name)) for f in fields(self)))

    def __eq__(self, other) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())


def _as_matrix(value, name: str) -> np.ndarray:
    return validate.matrix(value, name)


@dataclass(frozen=True, eq=False)
class IntervalMatrix(_ArrayValue):
    """Element-wise interval matrix [lower, upper] (eq. 2-3).

    ``lower`` and ``upper`` are doubles.  ``exact`` (optional) holds the bounds as written,
    object arrays of :class:`fractions.Fraction` (a file's decimals); the doubles are then
    their nearest doubles, and every proof covers the exact box (:meth:`bound_radii`).
    Without ``exact`` the doubles are the exact bounds.  An entry is uncertain iff its
    exact lower bound is below its exact upper bound.
    """

    lower: np.ndarray
    upper: np.ndarray
    exact: tuple | None = None

    def __post_init__(self) -> None:
        if self.exact is not None:
            qlo, qhi = (np.asarray(q, dtype=object) for q in self.exact)
            if qlo.shape != qhi.shape:
                raise ValueError(f"lower has shape {qlo.shape} but upper has shape {qhi.shape}")
            from .exactnum import fractions, is_float_exact, nearest

            qlo, qhi = fractions(qlo), fractions(qhi)
            bad = np.argwhere(qlo > qhi) if qlo.size else np.zeros((0, 2))
            if bad.size:
                i, j = bad[0]
                raise ValueError(f"lower > upper at entry ({i + 1}, {j + 1})")
            try:
                lo = np.vectorize(nearest, otypes=[float])(qlo) if qlo.size else \
                    np.zeros(qlo.shape)
                hi = np.vectorize(nearest, otypes=[float])(qhi) if qhi.size else \
                    np.zeros(qhi.shape)
            except OverflowError:
                raise ValueError("a bound overflows double precision") from None
            lo, hi = validate.matrix(lo, "lower") + 0.0, validate.matrix(hi, "upper") + 0.0
            exact = None if is_float_exact(qlo, lo) and is_float_exact(qhi, hi) else (qlo, qhi)
            object.__setattr__(self, "exact", exact)
        else:
            lo = _as_matrix(self.lower, "lower") + 0.0  # + 0.0 turns -0.0 into 0.0
            hi = _as_matrix(self.upper, "upper") + 0.0
        if lo.shape != hi.shape:
            raise ValueError(f"lower has shape {lo.shape} but upper has shape {hi.shape}")
        bad = np.argwhere(lo > hi)
        if bad.size:
            i, j = bad[0]
            raise ValueError(f"lower > upper at entry ({i + 1}, {j + 1})")
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def certain(cls, value) -> IntervalMatrix:
        """A degenerate interval matrix with lower = upper = value."""
        arr = _as_matrix(value, "matrix")
        return cls(arr, arr.copy())

    @classmethod
    def from_exact(cls, lower, upper) -> IntervalMatrix:
        """The box [lower, upper] of exact rationals (anything :func:`folmi.exactnum.fraction`
        reads: Fractions, Decimals, ints, decimal strings, floats as the doubles they are)."""
        return cls(None, None, (np.asarray(lower, dtype=object), np.asarray(upper, dtype=object)))

    def as_doubles(self) -> IntervalMatrix:
        """The box of the nearest doubles, taken as exact (what a double-only tool sees)."""
        return IntervalMatrix(self.lower, self.upper)

    @property
    def qlower(self) -> np.ndarray:
        """The exact lower bounds (object array of Fraction)."""
        from .exactnum import fractions

        return self.exact[0] if self.exact is not None else fractions(self.lower)

    @property
    def qupper(self) -> np.ndarray:
        """The exact upper bounds (object array of Fraction)."""
        from .exactnum import fractions

        return self.exact[1] if self.exact is not None else fractions(self.upper)

    def bound_radii(self) -> tuple[np.ndarray, np.ndarray]:
        """Upward-rounded distances of ``lower`` and ``upper`` from the exact bounds."""
        from .exactnum import radius

        if self.exact is None:
            z = np.zeros(self.shape)
            return z, z
        return radius(self.exact[0], self.lower), radius(self.exact[1], self.upper)

    @property
    def shape(self) -> tuple[int, int]:
        return self.lower.shape  # type: ignore[return-value]

    @property
    def midpoint(self) -> np.ndarray:
        """A0 = (lower + upper) / 2 (eq. 4)."""
        return (self.lower + self.upper) / 2

    @property
    def radius(self) -> np.ndarray:
        """ΔA = (upper - lower) / 2 (eq. 4)."""
        return (self.upper - self.lower) / 2

    @property
    def uncertain_mask(self) -> np.ndarray:
        """Which entries are uncertain: exact lower < exact upper (a subnormal width too)."""
        if self.exact is not None:
            return np.asarray(self.exact[0] < self.exact[1], dtype=bool).reshape(self.shape)
        return self.lower < self.upper

    @property
    def uncertain_indices(self) -> np.ndarray:
        """Row-major (i, j) pairs of the uncertain entries, shape (k, 2)."""
        return np.argwhere(self.uncertain_mask)

    @property
    def is_certain(self) -> bool:
        return not np.any(self.uncertain_mask)

    def contains(self, X, tol: float = 1e-12) -> bool:
        """True if every entry of X lies in its interval (up to tol)."""
        X = np.asarray(X, dtype=float)
        return bool(
            X.shape == self.shape
            and np.all(X >= self.lower - tol)
            and np.all(X <= self.upper + tol)
        )

    def contains_exactly(self, Xq) -> bool:
        """True if every entry of the rational (or float) matrix Xq lies in its exact
        interval."""
        from .exactnum import fractions

        Xq = fractions(Xq)
        return bool(Xq.shape == self.shape and np.all(self.qlower <= Xq)
                    and np.all(Xq <= self.qupper))

    def exact_member(self, X) -> np.ndarray:
        """The rational member for the doubles X (r, c): entries equal to a bound's double are
        that bound exactly, others are clamped into the exact box (object array)."""
        from .exactnum import clamp

        return clamp(X, self.qlower, self.qupper, self.lower, self.upper)

    def from_signs(self, delta: np.ndarray) -> np.ndarray:
        """Members A0 + Σ δ_ij γ_ij e_i e_jᵀ for δ of shape (K, k) in [-1, 1]: (K, r, c).

        δ = ±1 gives the exact upper / lower bound and every member is clipped into
        [lower, upper], so no member lies outside the box by rounding.
        """
        delta = np.atleast_2d(np.asarray(delta, dtype=float))
        out = np.repeat(self.midpoint[None], delta.shape[0], axis=0)
        idx = self.uncertain_indices
        if idx.size:
            i, j = idx[:, 0], idx[:, 1]
            lo, hi = self.lower[i, j], self.upper[i, j]
            vals = np.clip(self.midpoint[i, j] + delta * self.radius[i, j], lo, hi)
            vals = np.where(delta >= 1, hi, np.where(delta <= -1, lo, vals))
            out[:, i, j] = vals
        return out

    def vertex_radii(self, signs: np.ndarray) -> np.ndarray:
        """Radii (K, r, c) of balls about :meth:`from_signs` (signs ±1) that contain the exact
        vertices: the bounds' rounding radii (zeros when the doubles are exact)."""
        signs = np.atleast_2d(np.asarray(signs, dtype=float))
        if self.exact is None:
            return np.zeros((signs.shape[0], *self.shape))
        rlo, rhi = self.bound_radii()
        out = np.repeat(np.maximum(rlo, rhi)[None], signs.shape[0], axis=0)  # certain: equal
        idx = self.uncertain_indices
        if idx.size:
            i, j = idx[:, 0], idx[:, 1]
            out[:, i, j] = np.where(signs >= 1, rhi[i, j], rlo[i, j])
        return out

    def vertices(self) -> np.ndarray:
        """All 2^k vertices (corners of the uncertain entries), shape (2^k, r, c)."""
        return self.from_signs(sign_patterns(len(self.uncertain_indices)))

    def sample(self, count: int, seed: int | np.random.Generator | None = 0) -> np.ndarray:
        """``count`` members drawn uniformly from the box, shape (count, r, c)."""
        rng = np.random.default_rng(seed)
        out = rng.uniform(self.lower, self.upper, size=(count, *self.shape))
        return np.clip(out, self.lower, self.upper)  # uniform() may round onto upper + ulp

    def scaled(self, rho) -> IntervalMatrix:
        """The box mid ± ρ·rad about the exact midpoint, computed exactly (ρ as the double,
        or the :class:`folmi.exactnum.Exact`, it is); certain entries stay as they are."""
        from .exactnum import fraction

        r = fraction(rho)
        qlo, qhi = self.qlower, self.qupper
        mid, rad = (qlo + qhi) / 2, (qhi - qlo) / 2
        return IntervalMatrix.from_exact(mid - r * rad, mid + r * rad)

    def sub_box(self, lo: np.ndarray, hi: np.ndarray) -> IntervalMatrix:
        """The sub-box [lo, hi] (doubles) of this box: a face at a bound's double is that
        exact bound (so sub-boxes cover the exact box), any other face is the double."""
        if self.exact is None:
            return IntervalMatrix(lo, hi)
        from .exactnum import fractions

        qlo = np.where(lo == self.lower, self.qlower, fractions(lo))
        qhi = np.where(hi == self.upper, self.qupper, fractions(hi))
        return IntervalMatrix.from_exact(qlo, qhi)


def split_box(box: IntervalMatrix, i: int, j: int, at) -> tuple[IntervalMatrix, IntervalMatrix]:
    """The two halves of ``box`` cut at entry (i, j) = ``at`` (exact as given): [lo, at] and
    [at, hi]; ValueError if ``at`` is not in the entry's exact interval."""
    from .exactnum import fraction

    q = fraction(at)
    lo, hi = box.qlower.copy(), box.qupper.copy()
    if not lo[i, j] <= q <= hi[i, j]:
        raise ValueError(f"the cut {float(q):.17g} lies outside the entry's interval")
    hi1, lo2 = hi.copy(), lo.copy()
    hi1[i, j] = q
    lo2[i, j] = q
    return IntervalMatrix.from_exact(lo, hi1), IntervalMatrix.from_exact(lo2, hi)


def sign_patterns(k: int) -> np.ndarray:
    """All 2^k vectors in {-1, +1}^k, shape (2^k, k); row i has bit j of i as entry j."""
    bits = (np.arange(2**k)[:, None] >> np.arange(k)[None, :]) & 1
    return (2.0 * bits - 1.0).reshape(2**k, k)


def face_spread(values: np.ndarray, k: int) -> np.ndarray:
    """Per uncertain entry j, the largest |values[v] − values[w]| over the vertex pairs that
    differ in entry j only; ``values`` (2^k,) in the order of :func:`sign_patterns`."""
    per = np.asarray(values).reshape([2] * k)  # C order: axis k − 1 − j holds bit j
    return np.array([np.abs(per.take(1, axis=k - 1 - j) - per.take(0, axis=k - 1 - j)).max()
                     for j in range(k)])


@dataclass(frozen=True, eq=False)
class IntervalPlant(_ArrayValue):
    """D^α x = A x + B u, y = C x with A in [A_lower, A_upper], B in [B_lower, B_upper]."""

    alpha: float
    A: IntervalMatrix
    B: IntervalMatrix
    C: np.ndarray
    name: str = ""
    exact_C: np.ndarray | None = None  # C as written (Fractions), if not the doubles of C
    exact_alpha: object = None  # α as written (a Fraction), if not the double alpha
    sector: tuple | None = None  # (α, δ) exactly, when alpha is α' = α + 2δ/π (a margin δ)

    def __post_init__(self) -> None:
        from .exactnum import fraction, fractions, is_float_exact

        if self.exact_alpha is not None:
            q = fraction(self.exact_alpha)
            object.__setattr__(self, "exact_alpha", None if Fraction(float(self.alpha)) == q
                               else q)
        object.__setattr__(self, "alpha", validate.alpha(self.alpha))
        for key in ("A", "B"):
            if not isinstance(getattr(self, key), IntervalMatrix):
                raise TypeError(f"{key} must be an IntervalMatrix, got "
                                f"{type(getattr(self, key)).__name__} (use "
                                "IntervalMatrix.certain(M) for a certain matrix)")
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a string, got {type(self.name).__name__}")
        C = _as_matrix(self.C, "C")
        n = self.A.shape[0]
        if self.A.shape != (n, n):
            raise ValueError(f"A must be square, got shape {self.A.shape}")
        if self.B.shape[0] != n:
            raise ValueError(f"B must have {n} rows (as A), got shape {self.B.shape}")
        if C.shape[1] != n:
            raise ValueError(f"C must have {n} columns (as A), got shape {C.shape}")
        C.setflags(write=False)
        object.__setattr__(self, "C", C)
        if self.exact_C is not None:
            qC = fractions(self.exact_C)
            if qC.shape != C.shape:
                raise ValueError(f"exact_C has shape {qC.shape} but C has shape {C.shape}")
            object.__setattr__(self, "exact_C", None if is_float_exact(qC, C) else qC)

    # --- exact semantics (the numbers as written) ---------------------------------------
    @property
    def qalpha(self) -> Fraction:
        """α as written (exact)."""
        return self.exact_alpha if self.exact_alpha is not None else Fraction(self.alpha)

    @property
    def qC(self) -> np.ndarray:
        """C as written (object array of Fraction)."""
        from .exactnum import fractions

        return self.exact_C if self.exact_C is not None else fractions(self.C)

    @property
    def C_radius(self) -> np.ndarray:
        """Upward-rounded distance of the doubles C from C as written."""
        from .exactnum import radius

        return radius(self.exact_C, self.C)

    def exact_sector(self) -> tuple[Fraction, Fraction]:
        """(α, δ) exactly: the region |arg λ| > απ/2 + δ this plant's ``alpha`` stands for."""
        if self.sector is not None:
            return self.sector
        return self.qalpha, Fraction(0)

    def as_doubles(self) -> IntervalPlant:
        """The same plant with every number replaced by its nearest double, taken as exact."""
        return IntervalPlant(self.alpha, self.A.as_doubles(), self.B.as_doubles(), self.C,
                             self.name)

    def with_stability_margin(self, delta) -> IntervalPlant:
        """The same box with the region |arg λ| > απ/2 + δ (δ radians, exact as given): its
        ``alpha`` is α' = α + 2δ/π (rounded; proofs allow for it) and ``sector`` is exact."""
        from .exactnum import fraction
        from .lmi.region import sector_alpha

        q = fraction(delta)
        if not q:
            return self
        a = sector_alpha(self.alpha, float(delta))
        base, d0 = self.exact_sector()  # margins add up: απ/2 + δ0 + δ
        return IntervalPlant(a, self.A, self.B, self.C, self.name, self.exact_C, None,
                             (base, d0 + q))

    def _replace_boxes(self, A: IntervalMatrix, B: IntervalMatrix) -> IntervalPlant:
        return IntervalPlant(self.alpha, A, B, self.C, self.name, self.exact_C,
                             self.exact_alpha, self.sector)

    def scaled(self, rho) -> IntervalPlant:
        """The box A0 ± ρΔA, B0 ± ρΔB about the exact midpoint, computed exactly."""
        if rho == 1:
            return self
        return self._replace_boxes(self.A.scaled(rho), self.B.scaled(rho))

    def sub_box(self, loA, hiA, loB, hiB) -> IntervalPlant:
        """A sub-box given by doubles; faces at the bounds' doubles are the exact bounds."""
        return self._replace_boxes(self.A.sub_box(loA, hiA), self.B.sub_box(loB, hiB))

    def split(self, which: str, i: int, j: int, at) -> tuple[IntervalPlant, IntervalPlant]:
        """The two halves of the box cut at entry (i, j) of ``which`` ("A" or "B"), exactly."""
        box = self.A if which == "A" else self.B
        low, high = split_box(box, i, j, at)
        if which == "A":
            return self._replace_boxes(low, self.B), self._replace_boxes(high, self.B)
        return self._replace_boxes(self.A, low), self._replace_boxes(self.A, high)

    def exact_member(self, A, B) -> tuple[np.ndarray, np.ndarray]:
        """The rational member (A, B) of the exact box for doubles A, B: see
        :meth:`IntervalMatrix.exact_member`."""
        return self.A.exact_member(A), self.B.exact_member(B)

    def vertex_balls(self, signs: np.ndarray):
        """Balls (:class:`folmi.lmi.rigorous.Ball`) of the vertices for signs (K, k) in
        {−1, 1}: they contain the exact vertices of the box as written."""
        from .lmi.rigorous import Ball

        signs = np.atleast_2d(np.asarray(signs, dtype=float))
        kA = len(self.A.uncertain_indices)
        Av, Bv = self.members_from_signs(signs)
        return (Ball(Av, self.A.vertex_radii(signs[:, :kA])),
                Ball(Bv, self.B.vertex_radii(signs[:, kA:])))

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def l(self) -> int:
        return self.B.shape[1]

    @property
    def m(self) -> int:
        return self.C.shape[0]

    @property
    def uncertain_entries(self) -> int:
        """k: the number of entries of A and B with a positive radius."""
        return len(self.A.uncertain_indices) + len(self.B.uncertain_indices)

    @property
    def is_certain(self) -> bool:
        return self.uncertain_entries == 0

    @property
    def vertex_count(self) -> int:
        return 2**self.uncertain_entries

    def nominal(self) -> tuple[np.ndarray, np.ndarray]:
        """(A0, B0), the midpoints (eq. 4-5)."""
        return self.A.midpoint, self.B.midpoint

    def members_from_signs(self, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Members for normalised perturbations δ (K, k), first k_A for A, rest for B."""
        delta = np.atleast_2d(np.asarray(delta, dtype=float))
        kA = len(self.A.uncertain_indices)
        return self.A.from_signs(delta[:, :kA]), self.B.from_signs(delta[:, kA:])

    def vertex(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Vertex number ``index`` in the order of :meth:`vertices` (bit j = sign of δ_j)."""
        k = self.uncertain_entries
        if not 0 <= index < 2**k:
            raise IndexError(f"vertex index must be in [0, {2**k - 1}], got {index}")
        signs = 2.0 * ((index >> np.arange(k)) & 1) - 1.0
        As, Bs = self.members_from_signs(signs[None, :])
        return As[0], Bs[0]

    def vertices(self) -> tuple[np.ndarray, np.ndarray]:
        """All 2^k joint vertices of (A, B): arrays (2^k, n, n) and (2^k, n, l)."""
        return self.members_from_signs(sign_patterns(self.uncertain_entries))

    def sample(
        self, count: int, seed: int | np.random.Generator | None = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """``count`` members drawn uniformly from the box: (count, n, n), (count, n, l)."""
        rng = np.random.default_rng(seed)
        return self.A.sample(count, rng), self.B.sample(count, rng)

    def contains(self, A, B, tol: float = 1e-12) -> bool:
        return self.A.contains(A, tol) and self.B.contains(B, tol)

    def summary(self) -> dict:
        """Name, α, sizes and number of uncertain entries (the ``plant`` object of the JSON)."""
        return {"name": self.name, "alpha": self.alpha, "n": self.n, "l": self.l, "m": self.m,
                "uncertain_entries": self.uncertain_entries}

    def to_dict(self) -> dict:
        """The plant-file structure (lower / upper bounds as lists of rows)."""
        return {"name": self.name, "alpha": self.alpha,
                "A": {"lower": self.A.lower.tolist(), "upper": self.A.upper.tolist()},
                "B": {"lower": self.B.lower.tolist(), "upper": self.B.upper.tolist()},
                "C": self.C.tolist()}

    # --- python-control interop: thin wrappers of folmi.interop (issue 13) ---------------
    @classmethod
    def from_statespace(cls, sys: control.StateSpace, alpha: float, *,  # noqa: F821
                        rel: float | dict | None = None, abs: float | dict | None = None,
                        lower: dict | None = None, upper: dict | None = None,
                        name: str = "") -> IntervalPlant:
        """An interval plant around a continuous ``control.StateSpace`` with D = 0.

        Parameters
        ----------
        sys : control.StateSpace
            The nominal model (A, B, C); α is not part of it.
        alpha : float
            The fractional order, 0 < α < 2.
        rel, abs, lower, upper : optional
            The uncertainty: relative or absolute radii, or explicit bounds (at most one
            kind), as in :func:`folmi.interop.plant_from_arrays`.
        name : str, optional
            The plant's name.

        Returns
        -------
        IntervalPlant
            The plant; see :func:`folmi.interop.plant_from_statespace`.

        Raises
        ------
        TypeError, ValueError
            As :func:`folmi.interop.plant_from_statespace` (a non-zero D is a ValueError).

        Examples
        --------
        >>> import control
        >>> G = control.ss([[-1.0]], [[2.0]], [[1.0]], 0)
        >>> IntervalPlant.from_statespace(G, 0.5, rel=0.5).A.lower.tolist()
        [[-1.5]]
        """
        from .interop import plant_from_statespace

        return plant_from_statespace(sys, alpha, rel=rel, abs=abs, lower=lower, upper=upper,
                                     name=name)

    @classmethod
    def from_arrays(cls, alpha: float, A, B, C, *, rel: float | dict | None = None,
                    abs: float | dict | None = None, lower: dict | None = None,
                    upper: dict | None = None, name: str = "") -> IntervalPlant:
        """An interval plant around the nominal arrays A (n × n), B (n × l), C (m × n).

        Parameters
        ----------
        alpha : float
            The fractional order, 0 < α < 2.
        A, B, C : array_like
            The nominal matrices; C is certain.
        rel, abs, lower, upper : optional
            The uncertainty (at most one kind), as in
            :func:`folmi.interop.plant_from_arrays`.
        name : str, optional
            The plant's name.

        Returns
        -------
        IntervalPlant
            The plant; see :func:`folmi.interop.plant_from_arrays`.

        Raises
        ------
        TypeError, ValueError
            As :func:`folmi.interop.plant_from_arrays`.

        Examples
        --------
        >>> p = IntervalPlant.from_arrays(1.0, [[-2.0]], [[1.0]], [[1.0]], abs={"A": 0.5})
        >>> p.A.lower.tolist(), p.A.upper.tolist(), p.B.is_certain
        ([[-2.5]], [[-1.5]], True)
        """
        from .interop import plant_from_arrays

        return plant_from_arrays(alpha, A, B, C, rel=rel, abs=abs, lower=lower, upper=upper,
                                 name=name)

    def nominal_statespace(self) -> control.StateSpace:  # noqa: F821
        """``control.ss(A0, B0, C, 0)``: the nominal (midpoint) plant; α stays in ``alpha``.

        Returns
        -------
        control.StateSpace
            Continuous-time, inputs u1..ul, outputs y1..ym; see
            :func:`folmi.interop.nominal_statespace`.

        Raises
        ------
        ImportError
            python-control is not installed (it is a dependency of folmi).

        Examples
        --------
        >>> p = IntervalPlant.from_arrays(1.0, [[-2.0]], [[1.0]], [[1.0]], abs=0.5)
        >>> p.nominal_statespace().A.tolist()
        [[-2.0]]
        """
        from .interop import nominal_statespace

        return nominal_statespace(self)
    # --- end of python-control interop -----------------------------------------------------


@dataclass(frozen=True, eq=False)
class Controller(_ArrayValue):
    """D^α x_C = A_C x_C + B_C y, u = C_C x_C + D_C y (eq. 18); order 0 is static D_C."""

    A_C: np.ndarray
    B_C: np.ndarray
    C_C: np.ndarray
    D_C: np.ndarray
    exact: np.ndarray | None = None  # K = matrix() as written (Fractions), if not its doubles

    def __post_init__(self) -> None:
        D = _as_matrix(self.D_C, "D_C")
        l, m = D.shape
        if self.A_C is None or np.size(self.A_C) == 0:  # order 0: static output feedback
            for key in ("B_C", "C_C"):
                v = getattr(self, key)
                if v is not None and (isinstance(v, str) or np.size(v) != 0):
                    raise ValueError(f"{key} must be empty for a controller of order 0 "
                                     f"(A_C is empty), got {v!r}")
            A = np.zeros((0, 0))
            B = np.zeros((0, m))
            C = np.zeros((l, 0))
        else:
            A = _as_matrix(self.A_C, "A_C")
            B = _as_matrix(self.B_C, "B_C")
            C = _as_matrix(self.C_C, "C_C")
            nc = A.shape[0]
            if A.shape != (nc, nc):
                raise ValueError(f"A_C must be square, got shape {A.shape}")
            if B.shape != (nc, m):
                raise ValueError(f"B_C must be {nc} x {m} (order x outputs), got {B.shape}")
            if C.shape != (l, nc):
                raise ValueError(f"C_C must be {l} x {nc} (inputs x order), got {C.shape}")
        for name, arr in (("A_C", A), ("B_C", B), ("C_C", C), ("D_C", D)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.exact is not None:
            from .exactnum import fractions, is_float_exact

            q = fractions(self.exact)
            K = self.matrix()
            if q.shape != K.shape:
                raise ValueError(f"exact has shape {q.shape} but the controller matrix K has "
                                 f"shape {K.shape}")
            object.__setattr__(self, "exact", None if is_float_exact(q, K) else q)

    def as_doubles(self) -> Controller:
        """The same controller with its nearest doubles, taken as exact."""
        return Controller(self.A_C, self.B_C, self.C_C, self.D_C)

    def exact_matrix(self) -> np.ndarray:
        """K = [[D_C, C_C], [B_C, A_C]] as written (object array of Fraction)."""
        from .exactnum import fractions

        return self.exact if self.exact is not None else fractions(self.matrix())

    def matrix_radius(self) -> np.ndarray:
        """Upward-rounded distance of :meth:`matrix` from K as written."""
        from .exactnum import radius

        return radius(self.exact, self.matrix())

    @classmethod
    def static(cls, D_C) -> Controller:
        """Static output feedback u = D_C y (n_c = 0)."""
        D = _as_matrix(D_C, "D_C")
        return cls(np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0)), D)

    @property
    def order(self) -> int:
        return self.A_C.shape[0]

    @property
    def inputs(self) -> int:
        """m: the number of plant outputs the controller reads."""
        return self.D_C.shape[1]

    @property
    def outputs(self) -> int:
        """l: the number of plant inputs the controller drives."""
        return self.D_C.shape[0]

    def check_fits(self, plant: IntervalPlant) -> None:
        """Raise ValueError if the controller's sizes do not fit the plant."""
        if self.D_C.shape != (plant.l, plant.m):
            raise ValueError(
                f"D_C is {self.D_C.shape[0]} x {self.D_C.shape[1]} but the plant needs "
                f"{plant.l} x {plant.m} (inputs x outputs)"
            )

    def matrix(self) -> np.ndarray:
        """K = [[D_C, C_C], [B_C, A_C]], (l + n_c) x (m + n_c): A_cl = Â + B̂ K Ĉ (eq. 20)."""
        return np.block([[self.D_C, self.C_C], [self.B_C, self.A_C]])

    @classmethod
    def from_matrix(cls, K, l: int, m: int) -> Controller:
        """Inverse of :meth:`matrix` for l plant inputs and m plant outputs."""
        K = np.asarray(K, dtype=float)
        nc = K.shape[0] - l
        if nc == 0:
            return cls.static(K)
        return cls(K[l:, m:], K[l:, :m], K[:l, m:], K[:l, :m])

    def gain_norm(self) -> float:
        """Spectral norm ‖[[D_C, C_C], [B_C, A_C]]‖₂ (what ``gain_bound`` bounds)."""
        return float(np.linalg.norm(self.matrix(), 2))

    def padded(self, order: int, pole: float = -1.0) -> Controller:
        """The same controller with decoupled modes at ``pole`` < 0 raising it to ``order``.

        The closed loop is block-diagonal with the added modes (real, margin π − απ/2),
        so margins and a common Lyapunov matrix diag(P, p I) carry over.
        """
        if order < self.order:
            raise ValueError(f"cannot lower a controller's order ({self.order} -> {order})")
        if order == self.order:
            return self
        l, m, k = self.outputs, self.inputs, order - self.order
        A = np.block([[self.A_C, np.zeros((self.order, k))],
                      [np.zeros((k, self.order)), pole * np.eye(k)]])
        B = np.vstack([self.B_C, np.zeros((k, m))])
        C = np.hstack([self.C_C, np.zeros((l, k))])
        return Controller(A, B, C, self.D_C.copy())

    def minimal(self, tol: float = 1e-9) -> Controller:
        """An equivalent controller of the lowest order found: uncontrollable or unobservable
        modes removed (a Kalman decomposition, valid in the variable s^α), or a static
        gain when the dynamic part C_C (s^α I − A_C)⁻¹ B_C is negligible against D_C
        (‖B_C‖‖C_C‖ <= tol·max(‖D_C‖, 1)·min |λ(A_C)|)."""
        if not self.order:
            return self
        eig = np.linalg.eigvals(self.A_C)
        scale = max(float(np.linalg.norm(self.D_C, 2)), 1.0) * float(np.abs(eig).min())
        if np.linalg.norm(self.B_C, 2) * np.linalg.norm(self.C_C, 2) <= tol * scale:
            return Controller.static(self.D_C)
        A, B, C = _minimal_part(self.A_C, self.B_C, self.C_C, tol)
        if A.shape[0] >= self.order:
            return self
        if A.shape[0] == 0:
            return Controller.static(self.D_C)
        return Controller(A, B, C, self.D_C)

    def to_dict(self) -> dict:
        """All four matrices as lists of rows (empty lists of rows for order 0)."""
        return {"order": self.order, "A_C": self.A_C.tolist(), "B_C": self.B_C.tolist(),
                "C_C": self.C_C.tolist(), "D_C": self.D_C.tolist()}

    # --- realisations: thin wrappers of folmi.realization (issue 14) ---------------------
    def realize(self, method: str = "oustaloup", alpha: float | None = None, band=None,
                order: int = 4, **kwargs):
        """Integer-order or discrete realisation; see :func:`folmi.realization.realize`."""
        from .realization import realize

        return realize(self, method, alpha, band, order, **kwargs)

    def to_statespace(self):
        """control.StateSpace(A_C, B_C, C_C, D_C): the controller itself when α = 1."""
        from .realization import controller_to_statespace

        return controller_to_statespace(self)

    @classmethod
    def from_statespace(cls, sys) -> Controller:
        """The Controller with the matrices of a continuous python-control StateSpace."""
        from .realization import controller_from_statespace

        return controller_from_statespace(sys)
    # --- end of realisations ---------------------------------------------------------------


def _minimal_part(A: np.ndarray, B: np.ndarray, C: np.ndarray, tol: float):
    """(A, B, C) restricted to the controllable, then observable, subspace (orthonormal
    bases from SVDs of the Krylov matrices; the transfer function is unchanged)."""
    n = A.shape[0]
    K = np.hstack([np.linalg.matrix_power(A, i) @ B for i in range(n)])
    U, s, _ = np.linalg.svd(K)
    r = int(np.sum(s > tol * max(float(s[0]) if s.size else 0.0, 1.0)))
    T = U[:, :r]
    A, B, C = T.T @ A @ T, T.T @ B, C @ T
    O = np.vstack([C @ np.linalg.matrix_power(A, i) for i in range(r)]) if r else \
        np.zeros((0, 0))
    if r == 0:
        return A, B, C
    _, s, Vt = np.linalg.svd(O)
    q = int(np.sum(s > tol * max(float(s[0]) if s.size else 0.0, 1.0)))
    T = Vt[:q].T
    return T.T @ A @ T, T.T @ B, C @ T


def closed_loop(A, B, C, controller: Controller) -> np.ndarray:
    """A_cl = [[A + B D_C C, B C_C], [B_C C, A_C]] (eq. 20), shape (N, N).

    A (n, n), B (n, l), C (m, n): finite real matrices; ``controller`` a :class:`Controller`
    whose D_C is (l, m).  TypeError / ValueError naming the argument otherwise.
    """
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a folmi Controller, got "
                        f"{type(controller).__name__} (folmi.stability.as_controller converts "
                        "python-control systems)")
    A = validate.matrix(A, "A")
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"A must be square, got shape {A.shape}")
    B = validate.matrix(B, "B", rows=n, allow_empty=True)
    C = validate.matrix(C, "C", cols=n)
    if controller.D_C.shape != (B.shape[1], C.shape[0]):
        raise ValueError(f"controller D_C is {controller.D_C.shape[0]} x "
                         f"{controller.D_C.shape[1]} but B and C need {B.shape[1]} x "
                         f"{C.shape[0]}")
    return closed_loop_batch(A[None], B[None], C, controller)[0]


def closed_loop_batch(As: np.ndarray, Bs: np.ndarray, C, controller: Controller) -> np.ndarray:
    """eq. (20) for stacks As (K, n, n), Bs (K, n, l): returns (K, N, N)."""
    C = np.asarray(C, dtype=float)
    K, n, _ = As.shape
    nc = controller.order
    out = np.empty((K, n + nc, n + nc))
    out[:, :n, :n] = As + Bs @ (controller.D_C @ C)
    if nc:
        out[:, :n, n:] = Bs @ controller.C_C
        out[:, n:, :n] = controller.B_C @ C
        out[:, n:, n:] = controller.A_C
    return out


def augmented(As: np.ndarray, Bs: np.ndarray, C, nc: int):
    """Â (K, N, N), B̂ (K, N, l + n_c), Ĉ (m + n_c, N) with A_cl = Â + B̂ K Ĉ (eq. 20).

    Â = [[A, 0], [0, 0]], B̂ = [[B, 0], [0, I]], Ĉ = [[C, 0], [0, I]], K = controller.matrix().
    """
    As, Bs, C = np.asarray(As, dtype=float), np.asarray(Bs, dtype=float), np.asarray(C, float)
    K, n, l = Bs.shape
    N = n + nc
    Ah = np.zeros((K, N, N))
    Ah[:, :n, :n] = As
    Bh = np.zeros((K, N, l + nc))
    Bh[:, :n, :l] = Bs
    Bh[:, n:, l:] = np.eye(nc)
    m = C.shape[0]
    Ch = np.zeros((m + nc, N))
    Ch[:m, :n] = C
    Ch[m:, n:] = np.eye(nc)
    return Ah, Bh, Ch


def iter_chunks(total: int, size: int) -> Iterator[slice]:
    """Slices covering range(total) in pieces of at most ``size``."""
    for start in range(0, total, size):
        yield slice(start, min(start + size, total))
