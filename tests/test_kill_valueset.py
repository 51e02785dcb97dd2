"""Tests that kill surviving mutants of folmi.valueset (tools/mutation.py): each asserts a
fact, checked in exact arithmetic (Fractions) or against an analytic answer, or a capability
with a stated slack (boxes whose exact robust-stability margin is known in closed form,
proved a few percent inside it within the default budget, refused a few percent outside)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.lmi.rigorous import Ball, U
from folmi.valueset import (
    MAX_INTERVALS,
    _hull_direction,
    _margins,
    _unit,
    loop_scale,
    zero_exclusion,
)

RNG = np.random.default_rng(20261217)
K0 = Controller.static([[0.0]])


def _q(x) -> Fraction:
    return Fraction(float(x))


# ----------------------------------------------------------------- analytic boxes
def _rotation(alpha: float, a: float, b0: float, rho: float, r2: float | None = None):
    """[[a, −b1], [b2, a]] with b1 in b0 ± ρ and b2 in b0 ± r2 (default ρ), b1 b2 > 0: the
    eigenvalues are a ± i·sqrt(b1 b2), so only the extreme imaginary part matters."""
    r2 = rho if r2 is None else r2
    A = IntervalMatrix([[a, -(b0 + rho)], [b0 - r2, a]], [[a, -(b0 - rho)], [b0 + r2, a]])
    return IntervalPlant(alpha, A, IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]])


def _diagonal(c: float, rho: float, b: float = 3.0, alpha: float = 1.0):
    """[[a1, b], [−b, a2]], a1, a2 in c ± ρ (independent): trace < 0 and det = a1 a2 + b² > 0
    for every member iff c + ρ < 0, so for c < 0 the exact margin is ρ = |c|; at ρ = |c| the
    member a1 = a2 = 0 has the eigenvalues ±ib."""
    A = IntervalMatrix([[c - rho, b], [-b, c - rho]], [[c + rho, b], [-b, c + rho]])
    return IntervalPlant(alpha, A, IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]])


# (name, box(ρ), exact margin ρ*, crossing frequency |λ| at the margin)
ANALYTIC = [
    # α = 0.5, a = 1: stable iff sqrt(b1 b2) > tan(π/4) = 1, i.e. ρ < 1 (b0 = 2); at ρ = 1
    # the member b1 = b2 = 1 has λ = 1 ± i, |λ| = √2.
    ("alpha 0.5", lambda r: _rotation(0.5, 1.0, 2.0, r), 1.0, math.sqrt(2)),
    # α = 1.5, a = −1: stable iff sqrt(b1 b2) < tan(π/4) = 1, i.e. ρ < 0.5 (b0 = 0.5).
    ("alpha 1.5", lambda r: _rotation(1.5, -1.0, 0.5, r), 0.5, math.sqrt(2)),
    # α = 1: the diagonal box, margin |c| = 1, crossing at ω = b = 3.
    ("alpha 1", lambda r: _diagonal(-1.0, r), 1.0, 3.0),
    # α = 0.8 (φ = 0.4π): a = 1, b0 = 5, ρ* = 5 − tan(0.4π) = 1.9223.
    ("alpha 0.8", lambda r: _rotation(0.8, 1.0, 5.0, r), 5.0 - math.tan(0.4 * math.pi),
     1.0 / math.cos(0.4 * math.pi)),
]


@pytest.mark.parametrize("name, box, margin, omega", ANALYTIC, ids=[a[0] for a in ANALYTIC])
def test_analytic_boxes_are_proved_just_inside_their_margin(name, box, margin, omega):
    """Capability: 3 % inside the exact margin the box is proved within the default budget,
    with R above every member's spectral radius; 3 % outside it is refused, and the
    reported frequency is within 5 % of the one where the boundary is crossed."""
    inside = zero_exclusion(box(0.97 * margin), K0)
    assert inside.holds is True
    assert 64 <= inside.intervals <= MAX_INTERVALS  # at least the 64 first intervals
    assert np.isfinite(inside.omega_max) and inside.omega_max >= 1.01 * omega
    outside = zero_exclusion(box(1.03 * margin), K0)
    assert outside.holds is False and outside.intervals > 0
    assert outside.omega is not None and abs(outside.omega - omega) <= 0.05 * omega
    assert np.isfinite(outside.omega_max) and outside.omega_max > outside.omega


def test_the_order_argument_overrides_the_plants():
    """``alpha`` replaces the plant's order.  At ρ = 0.9 the α = 0.5 box has sqrt(b1 b2) in
    [1.1, 2.9]: no member on the boundary for α = 0.5 (it is at sqrt(b1 b2) = 1), but for
    α = 0.7 the boundary tan(0.35π) = 1.96 lies inside that range."""
    p = _rotation(0.5, 1.0, 2.0, 0.9)
    assert zero_exclusion(p, K0, alpha=0.5).holds
    assert not zero_exclusion(p, K0, alpha=0.7).holds
    q = _rotation(0.7, 1.0, 2.0, 0.9)
    assert not zero_exclusion(q, K0).holds
    assert zero_exclusion(q, K0, alpha=0.5).holds


def _diagonal2(c: float, r1: float, r2: float, b: float = 3.0):
    A = IntervalMatrix([[c - r1, b], [-b, c - r2]], [[c + r1, b], [-b, c + r2]])
    return IntervalPlant(1.0, A, IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]])


def test_failure_scores_are_the_vertex_spreads():
    """On a refused box the split scores are, per uncertain entry, the largest change of
    p(s, v) between vertices differing in that entry only (of the scaled loop: up to one
    common factor).  For [[a1, b], [−b, a2]], p = (s − a1)(s − a2) + b², so flipping a1
    changes p by 2ρ1 |s − a2|: at s = iω the scores are 2ρ1 max|iω − a2| and
    2ρ2 max|iω − a1|, at the frequency the failure reports."""
    c, r1, r2 = -1.0, 1.5, 0.8  # a1 + a2 reaches 0.3 > 0: refused
    z = zero_exclusion(_diagonal2(c, r1, r2), K0)
    assert not z.holds
    assert z.scores is not None and z.scores.shape == (2,) and np.all(z.scores > 0)
    w = z.omega
    expected = np.array([2 * r1 * max(abs(1j * w - (c + e * r2)) for e in (-1, 1)),
                         2 * r2 * max(abs(1j * w - (c + e * r1)) for e in (-1, 1))])
    ratio = z.scores / expected
    assert abs(ratio[0] / ratio[1] - 1) <= 1e-9
    assert 0 <= z.omega <= z.omega_max and "omega" in z.note


def test_a_certain_box_far_from_the_boundary_needs_only_the_first_intervals():
    """a = −1 (1x1, α = 1): p(iω) = iω + 1, |p| >= 1 and |p'| = 1 on [0, R] (R <= 2 after
    scaling), so each of the 64 first intervals (half-width <= 1/64) is proved at once."""
    p = IntervalPlant(1.0, IntervalMatrix([[-1.0]], [[-1.0]]), IntervalMatrix.certain([[0.0]]),
                      [[1.0]])
    z = zero_exclusion(p, K0)
    assert z.holds and z.intervals == 64
    assert 1.0 <= z.omega_max <= 4.0  # R bounds |λ| = 1 (the scale is 2; R <= 2 scaled)


# ----------------------------------------------------------------- loop_scale
def _exact_loop_norms(plant, controller, decay) -> tuple[Fraction, Fraction]:
    """max over the vertices of ‖A_cl + σI‖_∞ in exact arithmetic (static controller:
    A_cl = A + B D C; the norm is convex and A_cl affine in δ, so vertices suffice), and the
    ∞-norm of the entrywise bound max|A| + max|B| |D| |C| (plus σ)."""
    from folmi.models import sign_patterns

    D = [[_q(x) for x in row] for row in controller.matrix()]
    C = [[_q(x) for x in row] for row in plant.C]
    best = Fraction(0)
    for s in sign_patterns(plant.uncertain_entries):
        Av, Bv = plant.members_from_signs(s[None])
        A = [[_q(x) for x in row] for row in Av[0]]
        B = [[_q(x) for x in row] for row in Bv[0]]
        n, m, l = len(A), len(C), len(B[0])
        BDC = [[sum(B[i][a] * D[a][b] * C[b][j] for a in range(l) for b in range(m))
                for j in range(n)] for i in range(n)]
        for i in range(n):
            row = sum(abs(A[i][j] + BDC[i][j] + (_q(decay) if i == j else 0)) for j in range(n))
            best = max(best, row)
    n, m, l = plant.n, len(C), plant.B.lower.shape[1]
    Am = [[max(abs(_q(a)), abs(_q(b))) for a, b in zip(r1, r2, strict=True)]
          for r1, r2 in zip(plant.A.lower, plant.A.upper, strict=True)]
    Bm = [[max(abs(_q(a)), abs(_q(b))) for a, b in zip(r1, r2, strict=True)]
          for r1, r2 in zip(plant.B.lower, plant.B.upper, strict=True)]
    entrywise = max(sum(Am[i][j] + sum(Bm[i][a] * abs(D[a][b]) * abs(C[b][j])
                                       for a in range(l) for b in range(m)) for j in range(n))
                    for i in range(n)) + _q(decay)
    return best, entrywise


SCALE_CASES = [
    # rows, not columns: row sum 4, column sums 1 (and B D C = 0)
    (IntervalPlant(1.0, IntervalMatrix.certain([[1.0, 1.0, 1.0, 1.0]] + [[0.0] * 4] * 3),
                   IntervalMatrix.certain([[0.0]] * 4), [[1.0, 0.0, 0.0, 0.0]]), 0.0, 0.0),
    # two rows of 1.5: the largest row, not their total
    (IntervalPlant(1.0, IntervalMatrix.certain([[1.5, 0.0], [0.0, -1.5]]),
                   IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]]), 0.0, 0.0),
    # the loop is all B D C: ‖A_cl‖ = 1.5 (also with the default decay)
    (IntervalPlant(1.0, IntervalMatrix.certain([[0.0]]), IntervalMatrix.certain([[1.0]]),
                   [[1.0]]), 1.5, None),
    # the decay dominates: ‖A_cl + σI‖ = 10.1, and σ = 1.5 alone
    (IntervalPlant(1.0, IntervalMatrix([[-0.1]], [[0.1]]), IntervalMatrix.certain([[0.0]]),
                   [[1.0]]), 0.0, 10.0),
    (IntervalPlant(1.0, IntervalMatrix.certain([[0.0]]), IntervalMatrix.certain([[0.0]]),
                   [[1.0]]), 0.0, 1.5),
    # an uncertain box with a controller
    (IntervalPlant(0.8, IntervalMatrix([[-3.0, 0.5], [-2.0, -1.0]], [[-1.0, 0.7], [2.0, -1.0]]),
                   IntervalMatrix([[0.0], [1.0]], [[0.0], [2.5]]), [[1.0, -3.0]]), -0.7, 0.25),
]


@pytest.mark.parametrize("plant, gain, decay", SCALE_CASES)
def test_loop_scale_is_a_power_of_two_above_every_closed_loop_norm(plant, gain, decay):
    """loop_scale: a power of two at or above ‖A_cl + σI‖_∞ of every member (exact), and
    at most 4x the entrywise bound it is computed from (2x the bound, rounded up to a power
    of two: a larger scale would only push small coefficients toward underflow).  Without
    a decay argument σ = 0."""
    controller = Controller.static([[gain]])
    s = loop_scale(plant, controller) if decay is None else loop_scale(plant, controller, decay)
    exact, entrywise = _exact_loop_norms(plant, controller, 0.0 if decay is None else decay)
    assert s > 0 and math.frexp(s)[0] == 0.5  # a power of two
    assert exact <= _q(s) < 4 * entrywise


def test_loop_scale_of_a_zero_loop_is_still_a_power_of_two():
    p = IntervalPlant(1.0, IntervalMatrix.certain([[0.0]]), IntervalMatrix.certain([[0.0]]),
                      [[1.0]])
    s = loop_scale(p, K0, 0.0)
    assert s > 0 and math.frexp(s)[0] == 0.5


# ----------------------------------------------------------------- _unit and _margins
def test_unit_gives_a_direction_of_length_at_most_one_along_the_point():
    """_unit: (x, y)/|(x, y)| shrunk below length 1 (checked exactly), within 16u of unit
    length, parallel to (x, y) and pointing its way, at every magnitude; (1, 0) for 0."""
    x = RNG.normal(size=400) * 10.0 ** RNG.integers(-300, 300, size=400)
    y = RNG.normal(size=400) * 10.0 ** RNG.integers(-300, 300, size=400)
    x[:50] = RNG.normal(size=50) * 1e-3  # norms below 1
    y[:50] = RNG.normal(size=50) * 1e-3
    y[50:60] = 0.0
    x[60:70] = 0.0
    ux, uy = _unit(x, y)
    for a, b, p, q in zip(ux, uy, x, y, strict=True):
        n2 = _q(a) ** 2 + _q(b) ** 2
        assert n2 <= 1 and n2 >= 1 - 32 * _q(U)
        assert _q(a) * _q(p) + _q(b) * _q(q) > 0
        assert abs(a * q - b * p) <= 1e-15 * math.hypot(p, q)
    zx, zy = _unit(np.array([0.0, -0.0, np.nan]), np.array([0.0, 0.0, np.nan]))
    assert zx.tolist() == [1.0, 1.0, 1.0] and zy.tolist() == [0.0, 0.0, 0.0]


def test_margins_of_exact_points_bound_the_exact_minimum():
    """_margins with radius-0 balls: the rounding of ū·p alone must be covered (exact
    minimum over the vertices, in Fractions), for thousands of columns."""
    V, G = 3, 3000
    Pr = Ball(RNG.normal(size=(V, G)), np.zeros((V, G)))
    Pi = Ball(RNG.normal(size=(V, G)), np.zeros((V, G)))
    ur, ui = _unit(RNG.normal(size=G), RNG.normal(size=G))
    m = _margins(Pr, Pi, ur, ui)
    for g in range(G):
        exact = min(_q(Pr.mid[v, g]) * _q(ur[g]) + _q(Pi.mid[v, g]) * _q(ui[g])
                    for v in range(V))
        assert _q(m[g]) <= exact
        assert exact - _q(m[g]) <= 1e-14 * (1 + abs(exact))
    # |u|² = 1 + 2^-52 exactly (> 1, though within rounding of 1): not a unit direction
    long_u = _margins(Pr, Pi, np.full(G, 1.0), np.full(G, 2.0**-26))
    assert np.all(np.isneginf(long_u))
    # centres 0, radii only: the bound is −(r_re |u_r| + r_im |u_i|) exactly, and the
    # rounding of that sum must be covered as well
    Pr = Ball(np.zeros((V, G)), np.abs(RNG.normal(size=(V, G))))
    Pi = Ball(np.zeros((V, G)), np.abs(RNG.normal(size=(V, G))))
    m = _margins(Pr, Pi, ur, ui)
    for g in range(G):
        exact = -max(_q(Pr.rad[v, g]) * abs(_q(ur[g])) + _q(Pi.rad[v, g]) * abs(_q(ui[g]))
                     for v in range(V))
        assert _q(m[g]) <= exact


# ----------------------------------------------------------------- _hull_direction
def _segment_distance(p: np.ndarray, q: np.ndarray) -> float:
    d = q - p
    dd = float(d @ d)
    t = 0.0 if dd == 0 else min(1.0, max(0.0, -float(p @ d) / dd))
    return float(np.hypot(*(p + t * d)))


def _hull_distance(pts: np.ndarray) -> float:
    """dist(0, conv pts) for 0 outside: the nearest point lies on a segment between two of
    the points (brute force over the hull vertices, or all pairs if degenerate)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        cand = pts[ConvexHull(pts).vertices]
    except QhullError:
        cand = pts
    return min(_segment_distance(cand[i], cand[j])
               for i in range(len(cand)) for j in range(i, len(cand)))


def _check_direction(pts: np.ndarray) -> None:
    u = _hull_direction(pts[:, 0], pts[:, 1])
    assert u is not None
    assert abs(math.hypot(*u) - 1) <= 1e-14
    d = _hull_distance(pts)
    assert (pts @ u).min() >= d * (1 - 1e-9)  # the best direction (no unit u does better)


def test_hull_direction_is_the_best_separating_direction():
    """Point clouds not containing 0: u is the direction of the hull's nearest point, so
    min_v u·p_v is dist(0, hull) (the largest any unit vector gives)."""
    for t in range(60):
        n = int(RNG.integers(3, 30))
        pts = RNG.normal(size=(n, 2)) * RNG.uniform(0.1, 3, size=2)
        w = RNG.normal(size=2)
        w /= np.hypot(*w)
        pts += w * (RNG.uniform(0.01, 5) - (pts @ w).min())  # min_v w·p_v > 0: 0 outside
        if t % 4 == 0:
            pts = np.round(pts * 4) / 4  # duplicates (0 may be a point: then skip)
            if (pts @ w).min() <= 0:
                continue
        _check_direction(pts)
    big = RNG.normal(size=(5000, 2)) + np.array([5.0, -3.0])  # > 4096: the octagon filter
    _check_direction(big)


def test_hull_direction_of_collinear_points_uses_the_segments_ends():
    """Collinear points (no 2-D hull): the nearest point of the segment between the two
    extreme points; for these the interior point (1, 0) is the nearest, at distance 1."""
    for pts in ([[1.0, 0.5], [1.0, -1.0], [1.0, 2.0]],
                [[1.0, 2.0], [1.0, 0.5], [1.0, -1.0], [1.0, 1.5]],
                [[1.0, 3.0], [1.0, -2.0], [1.0, -1.0]],
                [[3.0, -2.0], [-1.0, 2.0], [0.0, 1.0], [2.0, -1.0]]):  # x + y = 1
        pts = np.array(pts)
        u = _hull_direction(pts[:, 0], pts[:, 1])
        assert u is not None
        _check_direction(pts)
    one = np.array([[2.0, -1.0], [2.0, -1.0]])  # a single point, twice
    u = _hull_direction(one[:, 0], one[:, 1])
    assert u is not None and np.allclose(u, np.array([2.0, -1.0]) / math.sqrt(5), atol=1e-15)


def test_hull_direction_is_none_when_0_is_in_the_hull():
    cases = [
        [[1.0, 0.0], [-1.0, 1.0], [-1.0, -1.0]],  # a triangle about 0
        [[1.0, 1.0], [-1.0, -1.0]],  # a segment through 0
        [[2.0, 2.0], [-1.0, -1.0], [0.5, 0.5]],  # collinear, 0 between
        [[0.0, 0.0], [1.0, 3.0], [2.0, -1.0]],  # 0 is a point
        [[1.0, -1.0], [1.0, 1.0], [-1.0, 0.0], [0.0, 0.0]],
    ]
    for pts in cases:
        pts = np.array(pts)
        assert _hull_direction(pts[:, 0], pts[:, 1]) is None, pts
    ring = np.column_stack([np.cos(np.arange(5000)), np.sin(np.arange(5000))]) * 3 + 0.5
    assert _hull_direction(ring[:, 0], ring[:, 1]) is None


# ----------------------------------------------------------------- coefficients and values
def _exact_charpoly(rows) -> list:
    import flint

    n = len(rows)
    M = flint.fmpq_mat(n, n, [flint.fmpq(*_q(x).as_integer_ratio()) for r in rows for x in r])
    return [Fraction(int(c.p), int(c.q)) for c in M.charpoly().coeffs()]  # c_0 .. c_n


def test_charpoly_balls_enclose_the_coefficients_of_small_matrices():
    """charpoly_ball on entries from 1e-2 down to 1e-9 (scaled loops are small): every
    coefficient ball contains the exact coefficient (flint, exact rationals)."""
    from folmi.lmi.rigorous import ball
    from folmi.valueset import charpoly_ball

    for n in (2, 4, 6):
        A = RNG.normal(size=(12, n, n)) * 10.0 ** RNG.uniform(-9, -2, size=(12, 1, 1))
        c = charpoly_ball(ball(A))
        for v in range(len(A)):
            for k, e in enumerate(_exact_charpoly(A[v].tolist())):
                assert abs(e - _q(c.mid[v, k])) <= _q(c.rad[v, k]), (n, v, k)


def test_coefficients_bound_the_exact_vertex_polynomials_and_norms():
    """_coefficients: balls of the exact c_k of every scaled vertex loop, K_k >= max_v |c_k|,
    and ``row`` >= the largest ∞-norm of a scaled vertex loop (a box whose rows are longer
    than its columns, so a column sum would not do)."""
    import folmi.valueset as vs
    from folmi.models import sign_patterns

    A = IntervalMatrix([[-1.0, 0.75, 0.5], [0.0, -0.5, 0.0], [0.0, 0.0, -0.25]],
                       [[-0.5, 1.0, 0.5], [0.0, -0.5, 0.25], [0.0, 0.0, -0.25]])
    p = IntervalPlant(0.9, A, IntervalMatrix([[0.0], [1.0], [0.0]], [[0.0], [1.5], [0.0]]),
                      [[1.0, 0.0, 1.0]])
    k = Controller.static([[-0.375]])
    scale = 8.0
    coef, K, row = vs._coefficients(p, k, 0.0, scale)
    norms = []
    for v, s in enumerate(sign_patterns(p.uncertain_entries)):
        Av, Bv = p.members_from_signs(s[None])
        Acl = [[(_q(Av[0][i][j]) + _q(Bv[0][i][0]) * _q(-0.375) * _q(p.C[0][j])) / _q(scale)
                for j in range(3)] for i in range(3)]
        norms.append(max(sum(abs(x) for x in r) for r in Acl))
        import flint

        M = flint.fmpq_mat(3, 3, [flint.fmpq(x.numerator, x.denominator) for r in Acl for x in r])
        for j, e in enumerate(M.charpoly().coeffs()):
            e = Fraction(int(e.p), int(e.q))
            assert abs(e - _q(coef.mid[v, j])) <= _q(coef.rad[v, j])
            assert abs(e) <= _q(K[j])
    assert _q(row) >= max(norms)


def _check_degree_one_basis():
    """_basis with N = 1 (a 1x1 loop): the balls of 1, ω cos φ, ω sin φ (arb, 200 bits),
    ω = 0 included (exact zeros: the radius must still be >= 0)."""
    import flint

    from folmi.valueset import _basis

    omega = np.array([0.0, 1e-310, 0.5, 1.0, 7.0])
    for alpha in (0.3, 1.0, 1.7):
        B = _basis(omega, alpha * np.pi / 2, 1)
        assert np.all(B.rad >= 0)
        flint.ctx.prec = 200
        try:
            phi = flint.arb(flint.fmpq(*Fraction(alpha).as_integer_ratio())) * flint.arb.pi() / 2
            G = len(omega)
            for k in (0, 1):
                for g, w in enumerate(omega):
                    wk = flint.arb(flint.fmpq(*_q(w).as_integer_ratio())) ** k
                    for col, val in ((g, wk * (k * phi).cos()), (G + g, wk * (k * phi).sin())):
                        mid = flint.arb(flint.fmpq(*_q(B.mid[k, col]).as_integer_ratio()))
                        rad = flint.arb(flint.fmpq(*_q(B.rad[k, col]).as_integer_ratio()))
                        assert abs(val - mid) <= rad, (alpha, k, w)
        finally:
            flint.ctx.prec = 53


def test_frequency_column_encloses_the_exact_polynomial_values():
    """_column (α = 1, s = iω): Re and Im of Σ c_k (iω)^k over every coefficient vector in
    the balls (its extreme corners, exact), with radii on the even (real) coefficients only
    so that the Re and Im radii differ; and its _basis for N = 1."""
    _check_degree_one_basis()
    from folmi.valueset import _column

    V, N = 6, 5
    mid = RNG.normal(size=(V, N + 1))
    rad = np.zeros((V, N + 1))
    rad[:, ::2] = np.abs(RNG.normal(size=(V, (N + 2) // 2))) * 1e-3
    coef = Ball(mid, rad)
    for omega in (0.3, 1.0, 2.5):
        Pr, Pi = _column(coef, omega, np.pi / 2)
        assert Pr.mid.shape == (V, 1) and Pi.mid.shape == (V, 1)
        w = _q(omega)
        re = [(w**k if k % 4 == 0 else -(w**k)) if k % 2 == 0 else 0 for k in range(N + 1)]
        im = [(w**k if k % 4 == 1 else -(w**k)) if k % 2 == 1 else 0 for k in range(N + 1)]
        for v in range(V):
            for part, ball_, basis in ((0, Pr, re), (1, Pi, im)):
                for sgn in (-1, 1):  # the corners that extremise this linear function
                    val = sum((_q(mid[v, k]) + sgn * (1 if b >= 0 else -1) * _q(rad[v, k])) * b
                              for k, b in enumerate(basis))
                    assert abs(val - _q(ball_.mid[v, 0])) <= _q(ball_.rad[v, 0]), (v, part)


def test_overflow_failures_report_no_interval_and_an_infinite_bound(monkeypatch):
    """Fail-closed returns: nothing proved, no interval, R = inf ("inf: overflow")."""
    import folmi.valueset as vs

    p = IntervalPlant(1.0, IntervalMatrix([[-1e300, 0.0], [0.0, -1e300]],
                                          [[-0.5e300, 0.0], [0.0, -1e300]]),
                      IntervalMatrix.certain([[1e300], [1e300]]), [[1e300, 1e300]])
    z = zero_exclusion(p, Controller.static([[1e10]]))
    assert z.holds is False and z.intervals == 0 and z.omega_max == np.inf
    assert "overflow" in z.note
    monkeypatch.setattr(vs, "loop_scale", lambda *a, **kw: 1.0)
    n, e = 3, 350
    A0 = RNG.normal(size=(n, n)) * 2.0**e
    hi = A0.copy()
    hi[0, 0] += 2.0 ** (e - 20)
    q = IntervalPlant(0.8, IntervalMatrix(A0, hi), IntervalMatrix.certain(np.ones((n, 1))),
                      np.ones((1, n)))
    with np.errstate(all="ignore"):
        z = zero_exclusion(q, K0)
    assert z.holds is False and z.intervals == 0 and z.omega_max == np.inf
    assert "overflow" in z.note



# ----------------------------------------------------------------- boxes on the boundary
def _one_entry(lo: float = -1.5, hi: float = 0.5):
    """[[a1, 3], [−3, −0.5]], a1 in [lo, hi] (one uncertain entry: the hull of the two vertex
    values is the exact value set).  At a1 = 0.5 the trace is 0 and the eigenvalues are
    ±i·sqrt(9 − 0.25): the box with hi = 0.5 touches the imaginary axis there, and only there."""
    A = IntervalMatrix([[lo, 3.0], [-3.0, -0.5]], [[hi, 3.0], [-3.0, -0.5]])
    return IntervalPlant(1.0, A, IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]])


def _one_entry_score(z, plant) -> float:
    """|p(s, a1 = hi) − p(s, a1 = lo)| = (hi − lo)|s + 0.5| at s = iω, for the loop divided by
    its scale (p of degree 2: divided by scale²)."""
    s = loop_scale(plant, K0)
    return 2.0 * abs(1j * z.omega + 0.5) / s**2


def test_boxes_touching_the_boundary_are_refused_where_they_touch():
    """A member on the boundary: nothing can be proved.  The refusal reports the touching
    frequency (to 1e-6), a finite R above it, and the split scores in closed form (the
    rotation box: 2ρ1(b0 + ρ2) : 2ρ2(b0 + ρ1) = 20 : 11; the one-entry box: (hi − lo)|iω + 0.5|
    of the scaled loop)."""
    rot = _rotation(0.5, 1.0, 3.0, 2.5, 1.0)  # b1 in [0.5, 5.5], b2 in [2, 4]: b1 b2 = 1
    z = zero_exclusion(rot, K0)
    assert z.holds is False and z.intervals > 0
    assert abs(z.omega - math.sqrt(2)) <= 1e-6 and z.omega < z.omega_max < np.inf
    assert abs(z.scores[0] / z.scores[1] - 20 / 11) <= 1e-9
    one = _one_entry()
    z = zero_exclusion(one, K0)
    assert z.holds is False and z.intervals > 0
    assert abs(z.omega - math.sqrt(8.75)) <= 1e-6 and z.omega < z.omega_max < np.inf
    assert z.scores.shape == (1,) and abs(z.scores[0] / _one_entry_score(z, one) - 1) <= 1e-9
    assert zero_exclusion(_one_entry(-1.5, 0.25), K0).holds  # below: a1 + a2 <= -0.25


def test_a_search_that_runs_out_of_rounds_or_intervals_refuses(monkeypatch):
    """When the rounds (MAX_ROUNDS) or the interval budget run out first, the box is refused
    with the interval of least margin (near the touching frequency) and its scores."""
    import folmi.valueset as vs

    one = _one_entry()
    z = zero_exclusion(one, K0, max_intervals=100)  # the budget
    assert z.holds is False and 0 < z.intervals <= 100 and "omega" in z.note
    assert abs(z.omega - math.sqrt(8.75)) <= 0.1 and z.omega < z.omega_max < np.inf
    assert abs(z.scores[0] / _one_entry_score(z, one) - 1) <= 1e-9
    monkeypatch.setattr(vs, "MAX_ROUNDS", 3)  # the rounds
    z = zero_exclusion(one, K0)
    assert z.holds is False and z.intervals > 0 and "omega" in z.note
    assert abs(z.omega - math.sqrt(8.75)) <= 0.1 and z.omega < z.omega_max < np.inf
    assert abs(z.scores[0] / _one_entry_score(z, one) - 1) <= 1e-9
