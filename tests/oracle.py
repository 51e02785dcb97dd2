"""An exact stability oracle for the soundness tests, independent of folmi's own code.

Plant and controller files are parsed here (numbers read as Decimal, then Fraction, so a
decimal such as 0.1 is the rational 1/10, not the double nearest to it).  The closed loop
A_cl = [[A + B D_C C, B C_C], [B_C C, A_C]] is formed in Fractions, its characteristic
polynomial is computed exactly (python-flint), and its roots are enclosed in certified
balls (Arb) and compared with the sector |arg λ| > απ/2 + δ, φ = απ/2 + δ computed in ball
arithmetic from the exact rationals α and δ.
"""

from __future__ import annotations

import json
import random
import tomllib
from decimal import Decimal
from fractions import Fraction
from itertools import product

from flint import acb, arb, ctx, fmpq, fmpq_mat, fmpz_poly

Matrix = list[list[Fraction]]

STABLE, UNSTABLE, UNDECIDED = "stable", "unstable", "undecided"
PRECISIONS = (200, 500, 1000)


# ----------------------------------------------------------------------------- numbers
def frac(x) -> Fraction:
    """An exact Fraction of an int, Decimal, float (its exact binary value) or string."""
    if isinstance(x, bool):
        raise TypeError("a boolean is not a number")
    if isinstance(x, Fraction):
        return x
    if isinstance(x, int | Decimal | float):
        return Fraction(x)
    if isinstance(x, str):
        return Fraction(x)
    raise TypeError(f"not a number: {x!r}")


def matrix(value) -> Matrix:
    """A matrix of Fractions from a bare number or a list of rows."""
    if isinstance(value, int | float | Decimal | Fraction) and not isinstance(value, bool):
        return [[frac(value)]]
    return [[frac(x) for x in row] for row in value]


def parse_text(text: str, suffix: str = ".toml") -> dict:
    """The top-level table of a TOML or JSON text, every float read as a Decimal."""
    if suffix == ".json":
        return json.loads(text, parse_float=Decimal)
    return tomllib.loads(text, parse_float=Decimal)


# ------------------------------------------------------------------------ plants, boxes
class Box:
    """An exact interval plant: α, A in [Alo, Ahi], B in [Blo, Bhi], C."""

    def __init__(self, alpha, Alo, Ahi, Blo, Bhi, C):
        self.alpha = frac(alpha)
        self.Alo, self.Ahi = matrix(Alo), matrix(Ahi)
        self.Blo, self.Bhi = matrix(Blo), matrix(Bhi)
        self.C = matrix(C)
        for lo, hi in ((self.Alo, self.Ahi), (self.Blo, self.Bhi)):
            assert all(a <= b for ra, rb in zip(lo, hi, strict=True)
                       for a, b in zip(ra, rb, strict=True)), "lower > upper"

    @property
    def n(self) -> int:
        return len(self.Alo)

    def uncertain(self) -> list[tuple[str, int, int]]:
        """The uncertain entries, A then B, row-major (folmi's order)."""
        out = []
        for key, lo, hi in (("A", self.Alo, self.Ahi), ("B", self.Blo, self.Bhi)):
            for i, row in enumerate(lo):
                for j, x in enumerate(row):
                    if x < hi[i][j]:
                        out.append((key, i, j))
        return out

    def midpoint(self) -> tuple[Matrix, Matrix]:
        return (_combine(self.Alo, self.Ahi, lambda a, b: (a + b) / 2),
                _combine(self.Blo, self.Bhi, lambda a, b: (a + b) / 2))

    def scaled(self, rho) -> Box:
        """The box mid ± ρ·radius about the exact midpoint (certain entries stay certain)."""
        rho = frac(rho)
        A0, B0 = self.midpoint()
        rA = _combine(self.Alo, self.Ahi, lambda a, b: (b - a) / 2)
        rB = _combine(self.Blo, self.Bhi, lambda a, b: (b - a) / 2)
        return Box(self.alpha, _combine(A0, rA, lambda m, r: m - rho * r),
                   _combine(A0, rA, lambda m, r: m + rho * r),
                   _combine(B0, rB, lambda m, r: m - rho * r),
                   _combine(B0, rB, lambda m, r: m + rho * r), self.C)

    def member(self, t: dict) -> tuple[Matrix, Matrix]:
        """The member with entry e at lo + t[e]·(hi − lo), t[e] in [0, 1] (default 0)."""
        A = [[self.Alo[i][j] + t.get(("A", i, j), 0) * (self.Ahi[i][j] - self.Alo[i][j])
              for j in range(len(self.Alo[i]))] for i in range(len(self.Alo))]
        B = [[self.Blo[i][j] + t.get(("B", i, j), 0) * (self.Bhi[i][j] - self.Blo[i][j])
              for j in range(len(self.Blo[i]))] for i in range(len(self.Blo))]
        return A, B

    def vertices(self, limit: int = 256):
        """Up to ``limit`` vertices (all of them when 2^k <= limit)."""
        entries = self.uncertain()
        for count, bits in enumerate(product((0, 1), repeat=len(entries))):
            if count >= limit:
                return
            yield self.member(dict(zip(entries, bits, strict=True)))

    def random_members(self, count: int, seed: int = 0):
        rng = random.Random(seed)
        entries = self.uncertain()
        for _ in range(count):
            yield self.member({e: Fraction(rng.randint(0, 2**20), 2**20) for e in entries})

    def members(self, vertex_limit: int = 256, samples: int = 8, seed: int = 0):
        """The midpoint, the vertices (up to a limit) and a few random rational members."""
        yield self.midpoint()
        yield from self.vertices(vertex_limit)
        yield from self.random_members(samples, seed)

    def contains(self, A, B) -> bool:
        """True iff (A, B) (exact rationals) lies in the box exactly."""
        A, B = matrix(A), matrix(B)
        return _inside(A, self.Alo, self.Ahi) and _inside(B, self.Blo, self.Bhi)


def _combine(X: Matrix, Y: Matrix, f) -> Matrix:
    return [[f(x, y) for x, y in zip(rx, ry, strict=True)] for rx, ry in zip(X, Y, strict=True)]


def _inside(M: Matrix, lo: Matrix, hi: Matrix) -> bool:
    if len(M) != len(lo) or any(len(r) != len(s) for r, s in zip(M, lo, strict=True)):
        return False
    return all(a <= x <= b for rm, ra, rb in zip(M, lo, hi, strict=True)
               for x, a, b in zip(rm, ra, rb, strict=True))


def inside(member, box: Box) -> bool:
    """``member`` = (A, B) of exact numbers (Fractions, ints, Decimals, floats as their exact
    binary value) lies in ``box`` exactly."""
    return box.contains(*member)


def _interval(value) -> tuple[Matrix, Matrix]:
    if isinstance(value, dict):
        if "nominal" in value:
            raise NotImplementedError("the oracle reads lower/upper boxes only")
        return matrix(value["lower"]), matrix(value["upper"])
    M = matrix(value)
    return M, [row[:] for row in M]


def plant_from_data(data: dict) -> Box:
    Alo, Ahi = _interval(data["A"])
    Blo, Bhi = _interval(data["B"])
    return Box(data["alpha"], Alo, Ahi, Blo, Bhi, data["C"])


def plant_from_text(text: str, suffix: str = ".toml") -> Box:
    return plant_from_data(parse_text(text, suffix))


class Ctrl:
    """An exact controller (A_C, B_C, C_C, D_C) of order n_c."""

    def __init__(self, D_C, A_C=None, B_C=None, C_C=None):
        self.D_C = matrix(D_C)
        l, m = len(self.D_C), len(self.D_C[0])
        self.A_C = matrix(A_C) if A_C not in (None, [], [[]]) else []
        nc = len(self.A_C)
        self.B_C = matrix(B_C) if nc else []
        self.C_C = matrix(C_C) if nc else [[] for _ in range(l)]
        assert all(len(r) == nc for r in self.A_C) and len(self.B_C) == nc
        assert all(len(r) == m for r in self.B_C) and all(len(r) == nc for r in self.C_C)

    @property
    def order(self) -> int:
        return len(self.A_C)


def controller_from_data(data: dict) -> Ctrl:
    if isinstance(data.get("controller"), dict):
        data = data["controller"]
    return Ctrl(data["D_C"], data.get("A_C"), data.get("B_C"), data.get("C_C"))


def controller_from_text(text: str, suffix: str = ".toml") -> Ctrl:
    return controller_from_data(parse_text(text, suffix))


# ----------------------------------------------------------------------- closed loop
def _mul(X: Matrix, Y: Matrix, rows: int, cols: int) -> Matrix:
    inner = len(Y)
    return [[sum((X[i][k] * Y[k][j] for k in range(inner)), Fraction(0)) for j in range(cols)]
            for i in range(rows)]


def closed_loop(A, B, C, ctrl: Ctrl) -> Matrix:
    """[[A + B D_C C, B C_C], [B_C C, A_C]] in exact rationals."""
    A, B, C = matrix(A), matrix(B), matrix(C)
    n, nc = len(A), ctrl.order
    l = len(B[0]) if B else 0
    m = len(C)
    BD = _mul(B, ctrl.D_C, n, m)
    top_left = _combine(A, _mul(BD, C, n, n), lambda a, b: a + b)
    top_right = _mul(B, ctrl.C_C, n, nc) if nc else [[] for _ in range(n)]
    bottom_left = _mul(ctrl.B_C, C, nc, n) if nc else []
    assert l == len(ctrl.D_C)
    rows = [top_left[i] + top_right[i] for i in range(n)]
    rows += [bottom_left[i] + list(ctrl.A_C[i]) for i in range(nc)]
    return rows


# ------------------------------------------------------------------- classification
def _fmpq(x: Fraction) -> fmpq:
    return fmpq(x.numerator, x.denominator)


def charpoly(M: Matrix) -> fmpz_poly:
    """A primitive integer multiple of det(sI − M) (same roots, same multiplicities)."""
    N = len(M)
    p = fmpq_mat(N, N, [_fmpq(frac(x)) for row in M for x in row]).charpoly()
    return p.numer()


def _ray_direction(phi_over_pi: Fraction):
    """(re, im) of a Gaussian-integer multiple of e^{iφ}, when φ/π is 1/4, 1/2 or 3/4."""
    return {Fraction(1, 4): (1, 1), Fraction(1, 2): (0, 1), Fraction(3, 4): (-1, 1)}.get(
        phi_over_pi)


def _root_on_ray(p: fmpz_poly, direction) -> bool:
    """p(t·d) = 0 for some real t > 0, d a Gaussian integer: exactly, with gcds."""
    dr, di = direction
    re, im = [], []
    pr, pi = 1, 0  # d^k as a Gaussian integer
    for c in p.coeffs():
        re.append(int(c) * pr)
        im.append(int(c) * pi)
        pr, pi = pr * dr - pi * di, pr * di + pi * dr
    g = fmpz_poly(re).gcd(fmpz_poly(im))
    if g.degree() < 1:
        return False
    for r, _ in g.complex_roots():
        if r.imag == 0 and r.real > 0:
            return True
    return False


def classify(M: Matrix, alpha, stability_margin=0, decay=0) -> str:
    """``stable`` iff every eigenvalue λ of M + σI has |arg λ| > απ/2 + δ (exactly);
    ``unstable`` iff one is proved to have |arg λ| <= απ/2 + δ (λ = 0 included);
    ``undecided`` if 1000-bit enclosures cannot tell."""
    alpha, delta, sigma = frac(alpha), frac(stability_margin), frac(decay)
    N = len(M)
    M = [[frac(x) + (sigma if i == j else 0) for j, x in enumerate(row)]
         for i, row in enumerate(M)]
    saved = ctx.prec
    try:
        for prec in PRECISIONS:
            ctx.prec = prec
            phi = arb(_fmpq(alpha)) * arb.pi() / 2 + arb(_fmpq(delta))
            if phi >= arb.pi():
                return UNSTABLE  # the region is empty (a real matrix always has a root)
            if not phi < arb.pi():
                continue
            if N == 0:
                return STABLE
            break
        else:
            return UNDECIDED
        p = charpoly(M)
        if p.coeffs()[0] == 0:
            return UNSTABLE  # λ = 0 is never inside the open sector
        if delta == 0:
            d = _ray_direction(alpha / 2)
            if d is not None and _root_on_ray(p, d):
                return UNSTABLE  # a root exactly on the boundary ray
        for prec in PRECISIONS:
            ctx.prec = prec
            phi = arb(_fmpq(alpha)) * arb.pi() / 2 + arb(_fmpq(delta))
            verdicts = [_root_verdict(r, phi) for r, _ in p.complex_roots()]
            if UNSTABLE in verdicts:
                return UNSTABLE
            if all(v == STABLE for v in verdicts):
                return STABLE
        return UNDECIDED
    finally:
        ctx.prec = saved


def _root_verdict(r: acb, phi: arb) -> str:
    if r.imag == 0:  # real roots come with an exactly zero imaginary part
        if r.real > 0:
            return UNSTABLE  # arg 0 <= φ
        if r.real < 0:
            return STABLE  # arg π > φ (φ < π was checked)
        return UNDECIDED
    if r.imag < 0:
        r = r.conjugate()
    if not r.imag > 0:
        return UNDECIDED
    theta = r.arg()
    if theta > phi:
        return STABLE
    if theta <= phi:
        return UNSTABLE
    return UNDECIDED


def classify_member(A, B, box: Box, ctrl: Ctrl, stability_margin=0, decay=0,
                    alpha=None) -> str:
    """:func:`classify` of the member (A, B)'s exact closed loop."""
    return classify(closed_loop(A, B, box.C, ctrl), box.alpha if alpha is None else alpha,
                    stability_margin, decay)


def find_unstable(box: Box, ctrl: Ctrl, stability_margin=0, decay=0, vertex_limit: int = 256,
                  samples: int = 8, seed: int = 0):
    """The first member (midpoint, vertices, random members) proved unstable, or None."""
    for A, B in box.members(vertex_limit, samples, seed):
        if classify_member(A, B, box, ctrl, stability_margin, decay) == UNSTABLE:
            return A, B
    return None
