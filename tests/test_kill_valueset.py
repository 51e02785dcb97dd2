"""Tests that kill surviving mutants of folmi.valueset (tools/mutation.py): each asserts a
fact, checked in exact arithmetic (Fractions, arb) or against an analytic answer, or a
capability with a stated slack (boxes whose exact robust-stability margin is known in closed
form, proved a few percent inside it within the default budget, refused a few percent
outside), or a count of the work done (intervals, hull directions) that follows from margins
computed here in closed form, with room to spare; never a wall-clock time."""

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
    # R is the largest ∞-norm of a vertex loop (the norm is convex, so it bounds every
    # member's), not a multiple of it: the frequencies covered are no more than needed
    norm, _ = _exact_loop_norms(box(0.97 * margin), K0, 0.0)
    assert inside.omega_max <= (1 + 1e-6) * float(norm)
    outside = zero_exclusion(box(1.03 * margin), K0)
    assert outside.holds is False and outside.intervals > 0
    assert outside.omega is not None and abs(outside.omega - omega) <= 0.05 * omega
    assert np.isfinite(outside.omega_max) and outside.omega_max > outside.omega
    norm, _ = _exact_loop_norms(box(1.03 * margin), K0, 0.0)
    assert outside.omega_max <= (1 + 1e-6) * float(norm)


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
    assert z.note == "closed-loop entries overflow"  # the first exit: loop_scale is inf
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
    assert z.note == "characteristic polynomial overflows"  # the second exit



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
    assert z.holds is False and 64 <= z.intervals <= MAX_INTERVALS  # the cover it reached
    assert abs(z.omega - math.sqrt(8.75)) <= 1e-6 and z.omega < z.omega_max < np.inf
    assert z.scores.shape == (1,) and abs(z.scores[0] / _one_entry_score(z, one) - 1) <= 1e-9
    assert zero_exclusion(_one_entry(-1.5, 0.25), K0).holds  # below: a1 + a2 <= -0.25


def test_a_search_that_runs_out_of_rounds_or_intervals_refuses(monkeypatch):
    """When the rounds (MAX_ROUNDS) or the interval budget run out first, the box is refused
    with the interval of least margin (near the touching frequency) and its scores."""
    import folmi.valueset as vs

    one = _one_entry()
    z = zero_exclusion(one, K0, max_intervals=100)  # the budget
    # the cover it stopped at: within the budget, and more than half of it (one more
    # bisection of the unproved intervals would have passed it)
    assert z.holds is False and 50 < z.intervals <= 100 and "omega" in z.note
    assert abs(z.omega - math.sqrt(8.75)) <= 0.1 and z.omega < z.omega_max < np.inf
    assert abs(z.scores[0] / _one_entry_score(z, one) - 1) <= 1e-9
    monkeypatch.setattr(vs, "MAX_ROUNDS", 3)  # the rounds
    z = zero_exclusion(one, K0)
    assert z.holds is False and 64 <= z.intervals <= MAX_INTERVALS and "omega" in z.note
    assert abs(z.omega - math.sqrt(8.75)) <= 0.1 and z.omega < z.omega_max < np.inf
    assert abs(z.scores[0] / _one_entry_score(z, one) - 1) <= 1e-9


# ----------------------------------------------------------------- refusals, helpers (issue 20)
def test_a_box_far_outside_its_margin_is_refused_in_the_first_round():
    """[[a1, 3], [−3, a2]], a1, a2 in [−4, 2] (3x the margin): p(iω) = a1 a2 + 9 − ω² −
    iω(a1 + a2) has 0 inside the hull of its vertex values on a band of frequencies wider
    than the first intervals, so a first-round centre falls in it and the search stops
    there: the refusal counts at least the interval it failed on and at most the 64 first,
    and at the frequency it names, 0 is in the hull of the exact vertex values."""
    z = zero_exclusion(_diagonal(-1.0, 3.0), K0)
    assert z.holds is False and 1 <= z.intervals <= 64
    w = _q(z.omega)
    pts = [(a1 * a2 + 9 - w * w, -w * (a1 + a2)) for a1 in (-4, 2) for a2 in (-4, 2)]
    pts = sorted(set(pts))  # three distinct points (a1 = 2, a2 = −4 and a1 = −4, a2 = 2 agree)
    assert len(pts) == 3
    cross = [x1 * y2 - x2 * y1 for (x1, y1), (x2, y2) in zip(pts, pts[1:] + pts[:1], strict=True)]
    assert sum(cross) != 0  # twice the signed area: a proper triangle
    assert all(c >= 0 for c in cross) or all(c <= 0 for c in cross)  # 0 in it
    assert z.scores is not None and z.scores.shape == (2,) and np.all(z.scores > 0)


def test_loop_scale_of_overflowing_data_is_inf_whatever_the_callers_errstate():
    """Entries near 1e300: the bound overflows (and meets 0 · inf in the products), and
    loop_scale says so by returning inf, also when the caller makes floating-point
    exceptions raise (it must not depend on numpy's global error state)."""
    for C in ([[1e300, 0.0]], [[1e300, 1e300]]):
        p = IntervalPlant(1.0, IntervalMatrix([[-1e300, 0.0], [0.0, -1e300]],
                                              [[-0.5e300, 0.0], [0.0, -1e300]]),
                          IntervalMatrix.certain([[1e300], [1e300]]), C)
        with np.errstate(all="raise"):
            assert loop_scale(p, Controller.static([[1e10]]), 0.0) == np.inf
    q = IntervalPlant(1.0, IntervalMatrix.certain([[1e308, 1e308], [1e308, 1e308]]),
                      IntervalMatrix.certain([[0.0], [0.0]]), [[1.0, 0.0]])
    with np.errstate(all="raise"):
        assert loop_scale(q, K0, 0.0) == np.inf  # the row sum alone overflows


def test_blocks_partition_the_vertices_within_the_memory_bound():
    """_blocks(V, G): consecutive, disjoint slices that cover 0..V−1, each of at most
    max(1, BLOCK // G) vertices (at most BLOCK values, or one vertex when the frequencies
    alone exceed BLOCK), and all but the last exactly that many (no more products than
    the bound needs)."""
    from folmi.valueset import BLOCK, _blocks

    for V, G in ((1, 1), (5, 1), (BLOCK + 3, 1), (3 * BLOCK // 2, 2), (1000, 2**10),
                 (7, BLOCK), (3, 2 * BLOCK), (4, 4 * BLOCK + 1), (0, 5)):
        step = max(1, BLOCK // G)
        blocks = [s.indices(V) for s in _blocks(V, G)]  # (start, stop, step) of each
        assert all(b[2] == 1 for b in blocks)
        assert [b[0] for b in blocks] == [0, *(b[1] for b in blocks)][:len(blocks)], (V, G)
        assert (blocks[-1][1] if blocks else 0) == V
        assert all(1 <= b[1] - b[0] <= step for b in blocks)
        assert all(b[1] - b[0] == step for b in blocks[:-1])
        assert len(blocks) == -(-V // step)


def test_octagon_filter_keeps_little_of_a_round_cloud_and_only_a_triangles_corners():
    """_outside_octagon (Akl-Toussaint with 16 evenly spread directions): it keeps every
    hull vertex, and of n points uniform in a disk it keeps the 16 extreme points and the
    points outside their polygon, about 1 − 8 sin(π/8)/π = 2.6 % of n (the area outside an
    inscribed regular 16-gon; here n = 20000, allowed 3.5 %, 7 standard deviations above),
    wherever the disk is.  Of a cloud whose hull is a triangle (its corners among the
    points) it keeps the three corners only."""
    from scipy.spatial import ConvexHull

    from folmi.valueset import _outside_octagon

    rng = np.random.default_rng(7)
    n = 20000
    for centre in ((0.0, 0.0), (5.0, -3.0), (-40.0, 7.0)):
        r, t = np.sqrt(rng.uniform(size=n)), rng.uniform(0, 2 * np.pi, size=n)
        pts = np.column_stack([r * np.cos(t), r * np.sin(t)]) * 2 + np.array(centre)
        kept = _outside_octagon(pts)
        assert len(kept) <= 0.035 * n + 32, centre  # the 16 extreme points, maybe twice
        kept_set = set(map(tuple, kept))
        assert all(tuple(v) in kept_set for v in pts[ConvexHull(pts).vertices])
    corners = np.array([[1.0, 1.0], [4.0, 2.0], [2.0, 5.0]])
    pts = np.vstack([corners, rng.dirichlet(np.ones(3), size=5000) @ corners])
    kept = np.unique(_outside_octagon(pts), axis=0)
    assert np.array_equal(kept, np.unique(corners, axis=0))


def test_hull_direction_is_none_when_0_is_on_the_hulls_boundary():
    """0 = (2/3)·a + (1/3)·(−2a) exactly (−2a is exact in floating point): 0 lies on the
    segment [a, −2a], so no direction separates it from the points, alone or with others
    (0 then on an edge of, or inside, their hull)."""
    rng = np.random.default_rng(201)
    for _ in range(100):
        a = rng.normal(size=2) * 10.0 ** rng.uniform(-3, 3)
        for pts in (np.array([a, -2 * a]), np.vstack([a, -2 * a, rng.normal(size=(2, 2))])):
            assert _hull_direction(pts[:, 0], pts[:, 1]) is None, pts


def test_hull_direction_on_random_clouds_about_0():
    """Clouds around 0, with 0 inside or outside their hull (decided by Qhull's facet
    equations, clouds within 1e-9 of the boundary left out): None exactly when 0 is
    inside, else the best separating direction."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(202)
    seen = {True: 0, False: 0}
    for t in range(600):  # every other one a triangle, nearer 0
        n, shift = (3, 1.5) if t % 2 else (int(rng.integers(4, 12)), 4.0)
        pts = rng.normal(size=(n, 2)) * rng.uniform(0.1, 3, size=2) \
            + rng.normal(size=2) * rng.uniform(0, shift)
        off = ConvexHull(pts).equations[:, 2].max()  # > 0: 0 outside some facet
        if abs(off) < 1e-9:
            continue
        seen[bool(off < 0)] += 1
        if off < 0:
            assert _hull_direction(pts[:, 0], pts[:, 1]) is None
        else:
            _check_direction(pts)
    assert min(seen.values()) >= 100  # both kinds were tried


def test_hull_direction_of_collinear_points_symmetric_about_the_nearest_point():
    """Collinear points on a line at distance d from 0, with the two ends at equal distance
    from 0 and the others on one side of the foot of the perpendicular: the nearest point
    of their hull is that foot, between the ends (distance d), whatever the inner points."""
    rng = np.random.default_rng(203)
    for _ in range(100):
        t = rng.uniform(0, 2 * np.pi)
        along, normal = np.array([np.cos(t), np.sin(t)]), np.array([-np.sin(t), np.cos(t)])
        s = np.concatenate([[-2.0, 2.0], rng.uniform(0.1, 1.5, size=int(rng.integers(1, 8)))])
        d = rng.uniform(0.5, 3)
        pts = normal * d + s[:, None] * along
        u = _hull_direction(pts[:, 0], pts[:, 1])
        assert u is not None
        assert (pts @ u).min() >= d * (1 - 1e-9)


def test_value_set_basis_at_a_worst_case_order():
    """_basis encloses ω^k cos kφ' and ω^k sin kφ' for every order α' within ALPHA_REL·α of
    α (φ' = α'π/2; checked at both ends, arb at 300 bits).  The order α = 1.9759063065286424
    with N = 42 is one of the hardest (found by a search over orders): φ̂ = fl(απ̂/2) and
    fl(42 φ̂) both err away from 42 φ' for α' = α(1 + 16u), where |sin 42φ| is near 1, so
    the true error is about 72 % of the radius there (elsewhere far less)."""
    import flint

    from folmi.lmi.rigorous import ALPHA_REL
    from folmi.valueset import _basis

    alpha, N = 1.9759063065286424, 42
    omega = np.array([1.0, 0.75])
    B = _basis(omega, alpha * np.pi / 2, N)
    G = len(omega)
    flint.ctx.prec = 300
    try:
        for sgn in (-1, 1):
            a2 = Fraction(alpha) * (1 + sgn * _q(ALPHA_REL))
            ph = flint.arb(flint.fmpq(a2.numerator, a2.denominator)) * flint.arb.pi() / 2
            for g, w in enumerate(omega):
                wk = flint.arb(1)
                for k in range(N + 1):
                    for col, val in ((g, wk * (k * ph).cos()), (G + g, wk * (k * ph).sin())):
                        mid = flint.arb(flint.fmpq(*_q(B.mid[k, col]).as_integer_ratio()))
                        rad = flint.arb(flint.fmpq(*_q(B.rad[k, col]).as_integer_ratio()))
                        assert abs(val - mid) <= rad, (sgn, w, k, col)
                    wk = wk * flint.arb(flint.fmpq(*_q(w).as_integer_ratio()))
    finally:
        flint.ctx.prec = 53


def _first_round(alpha: float, lo: float, hi: float):
    """For the 1x1 box a in [lo, hi] (lo < hi < 0, R = |lo|): the 64 first intervals' need
    h·|p'| (p(s) = s − a, so |∂p/∂ω| = 1 and h = R/128), and per interval centre the margin
    of the centre direction (p at the mid value of a) and the distance of the value set (the
    segment s − [lo, hi]) from 0, each divided by the need; closed forms, in doubles."""
    need = abs(lo) / 128
    c = (np.arange(64) + 0.5) * 2 * need
    s = c * np.exp(1j * alpha * np.pi / 2)
    v = np.stack([s - lo, s - hi])
    u = v.mean(axis=0) / np.abs(v.mean(axis=0))
    centre = (v * np.conj(u)).real.min(axis=0) / need
    d = v[1] - v[0]
    t = np.clip(-(v[0] * np.conj(d)).real / np.abs(d) ** 2, 0, 1)
    return centre, np.abs(v[0] + t * d) / need


@pytest.mark.parametrize("alpha, lo, hi, best", [(1.0, -10.0, -0.1, False),
                                                (1.66, -10.0, -0.2, True)])
def test_first_intervals_that_a_direction_proves_are_not_split(alpha, lo, hi, best):
    """An interval is proved at once when the centre direction's margin exceeds h·sup|p'|,
    or, where that margin is at most half of it, when the best direction's is (the hull
    direction is then tried).  On these 1x1 boxes every first interval is of one of these
    kinds with room to spare (checked in closed form: margins >= 1.2x, or <= 0.35x and a
    distance >= 1.4x), so the box is proved by exactly the 64 first intervals.  For α = 1
    the centre direction does it everywhere (margin (0.5 + ω²)/|(5.05, ω)| >= 0.1 against a
    need of 10/128); for α = 1.66 the value set turns across 0 and 27 intervals need the
    best direction."""
    centre, dist = _first_round(alpha, lo, hi)
    assert np.all((centre >= 1.2) | ((centre <= 0.35) & (dist >= 1.4)))
    assert np.any(centre <= 0.35) == best
    p = IntervalPlant(alpha, IntervalMatrix([[lo]], [[hi]]), IntervalMatrix.certain([[0.0]]),
                      [[1.0]])
    z = zero_exclusion(p, K0)
    assert z.holds and z.intervals == 64


def test_the_budget_allows_a_cover_of_exactly_that_many_intervals(monkeypatch):
    """The cover starts with 64 intervals and each bisection adds one; after round r it is
    what the MAX_ROUNDS = r exit reports, and it grows every round (a round that bisects
    nothing has proved the box).  A budget of M intervals lets the search go on while the
    next cover has at most M: with M a cover size it stops exactly there, with M − 1 at the
    cover before.  The MAX_ROUNDS = 1 exit names the least-margin first interval: the
    touching frequency to within the first intervals' spacing (R/64 = 0.07)."""
    import folmi.valueset as vs

    one = _one_entry()
    rounds = vs.MAX_ROUNDS
    covers = [64]
    for r in (1, 2, 3):
        monkeypatch.setattr(vs, "MAX_ROUNDS", r)
        z = zero_exclusion(one, K0)
        assert z.holds is False
        covers.append(z.intervals)
        if r == 1:
            assert abs(z.omega - math.sqrt(8.75)) <= 0.1
    monkeypatch.setattr(vs, "MAX_ROUNDS", rounds)
    assert all(a < b for a, b in zip(covers, covers[1:], strict=False)), covers
    for before, cover in zip(covers, covers[1:], strict=False):
        assert zero_exclusion(one, K0, max_intervals=cover).intervals == cover
        assert zero_exclusion(one, K0, max_intervals=cover - 1).intervals == before


def _segment_nearest(v0: np.ndarray, v1: np.ndarray) -> np.ndarray:
    d = v1 - v0
    return v0 + np.clip(-(v0 * np.conj(d)).real / np.abs(d) ** 2, 0, 1) * d


def test_a_direction_found_for_an_interval_is_handed_to_its_halves(monkeypatch):
    """An interval not proved even by the best direction u (computed from the hull of the
    vertex values at its centre) is bisected, and its halves try u besides their own centre
    direction, so no new hull direction is needed where u still separates.  On the 1x1 box
    a in [−10, −0.08], α = 1.5, in closed form: every first interval is proved by its centre
    direction (margin >= 1.2x the need), or has a centre margin <= 0.35x and is proved by u
    (>= 1.4x), or has a centre margin <= 0.35x and u gives <= 0.9x (bisected); each half of
    those is proved by u (>= 1.4x its need) or by its centre direction, and at least one half
    only by u.  So the proof takes 64 + (bisected) intervals and exactly one hull direction
    per first interval that tried one (none for the halves)."""
    import folmi.valueset as vs

    alpha, lo, hi = 1.5, -10.0, -0.08
    need = abs(lo) / 128
    rot = np.exp(1j * alpha * np.pi / 2)

    def values(w):  # the two vertex values p(s) = s − a at s = w e^{iφ}
        return np.stack([w * rot - lo, w * rot - hi])

    def margin(v, u, need):
        return (v * np.conj(u)).real.min(axis=0) / need

    c = (np.arange(64) + 0.5) * 2 * need
    v = values(c)
    centre = margin(v, v.mean(axis=0) / np.abs(v.mean(axis=0)), need)
    q = _segment_nearest(v[0], v[1])
    best = np.abs(q) / need
    by_centre, by_best = centre >= 1.2, (centre <= 0.35) & (best >= 1.4)
    split = (centre <= 0.35) & (best <= 0.9)
    assert np.all(by_centre | by_best | split) and split.any()
    only_u = 0
    for g in np.flatnonzero(split):
        halves = values(c[g] + np.array([-0.5, 0.5]) * need)
        own = margin(halves, halves.mean(axis=0) / np.abs(halves.mean(axis=0)), need / 2)
        inherited = margin(halves, q[g] / abs(q[g]), need / 2)
        assert np.all((inherited >= 1.4) | (own >= 1.2))
        only_u += int(np.sum((inherited >= 1.4) & (own <= 0.35)))
    assert only_u >= 1
    calls = []
    hull_direction = vs._hull_direction
    monkeypatch.setattr(vs, "_hull_direction", lambda x, y: calls.append(1) or hull_direction(x, y))
    p = IntervalPlant(alpha, IntervalMatrix([[lo]], [[hi]]), IntervalMatrix.certain([[0.0]]),
                      [[1.0]])
    z = zero_exclusion(p, K0)
    assert z.holds and z.intervals == 64 + int(split.sum())
    assert len(calls) == int(by_best.sum() + split.sum())
