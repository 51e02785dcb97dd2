"""Tests of folmi.lmi.rigorous written to kill the mutants that tools/mutation.py found
surviving.  Each checks an enclosure with exact rationals (Fractions, flint's arb) at inputs
where a rounding term matters: balls of radius 1 about 0 (the inflation of the radius is
all that covers its own rounding), exact zeros (a radius must not be negative), products
that underflow (the subnormal term), products rounded by nearly a full u, and orders at
the far end of the ALPHA_REL widening."""

from __future__ import annotations

import math
from fractions import Fraction

import flint
import numpy as np
import pytest

from folmi.exactnum import Exact
from folmi.lmi.rigorous import (
    ALPHA_REL,
    ETA,
    Ball,
    U,
    as_ball,
    ball,
    bmatmul,
    cos_sin_ball,
    gamma,
    scalar_ball,
    spd_proof,
)

F = Fraction


def _q(x) -> Fraction:
    return F(float(x))


def _contains(b: Ball, idx, exact: Fraction) -> bool:
    return abs(exact - _q(b.mid[idx])) <= _q(b.rad[idx])


# ---------------------------------------------------------------------------- balls
def test_operations_on_exact_zeros_contain_zero():
    """0 + 0, 0 · 0 and a product of zero matrices: the radius must not be negative (a
    ball of negative radius contains nothing)."""
    z = ball(np.zeros((2, 2)))
    for b in (z + z, z - z, z.scale(scalar_ball(0.0)), bmatmul(z, z),
              z.scale(Ball(np.float64(0.0), np.float64(0.0)))):
        for idx in np.ndindex(2, 2):
            assert _contains(b, idx, F(0)), b


def test_radius_one_balls_about_zero_contain_their_corners():
    """Ball(0, 1) + Ball(0, 1) contains 2, Ball(0, 1) · Ball(0, 1) contains 1 (scalar and
    matrix products): the radius is the only bound, so it must not be rounded down."""
    one = Ball(np.zeros((1, 1)), np.ones((1, 1)))
    s = Ball(np.float64(0.0), np.float64(1.0))
    assert _contains(one + one, (0, 0), F(2)) and _contains(one - one, (0, 0), F(-2))
    assert _contains(one.scale(s), (0, 0), F(1)) and _contains(one.scale(s), (0, 0), F(-1))
    P = bmatmul(one, one)
    assert _contains(P, (0, 0), F(1)) and _contains(P, (0, 0), F(-1))
    # a centre that is exact and a radius: |a| (b.rad) + a.rad (|b| + b.rad)
    a = Ball(np.full((1, 1), 3.0), np.full((1, 1), 0.5))
    b = Ball(np.full((1, 1), 0.0), np.full((1, 1), 2.0))
    P = bmatmul(a, b)
    for x in (F(5, 2), F(7, 2)):
        for y in (F(-2), F(2)):
            assert _contains(P, (0, 0), x * y)
    # radii whose sum rounds down: 1 + (2^-53 − 2^-106) is 1 in floating point
    c = Ball(np.zeros(1), np.ones(1))
    d = Ball(np.zeros(1), np.full(1, 2.0**-53 - 2.0**-106))
    assert float(c.rad[0] + d.rad[0]) == 1.0
    assert _contains(c + d, (0,), 1 + F(2.0**-53 - 2.0**-106))


def test_sums_and_products_that_round_by_nearly_u():
    """Exact doubles x, y in [1, 2) whose product (or sum) rounds by up to 0.97 u|xy|:
    every exact result lies in its ball (so the rounding term is at least u·|m|, and
    γ_1 >= u for a 1-term product)."""
    rng = np.random.default_rng(0)
    x = rng.uniform(1, 2, 3000)
    y = rng.uniform(1, 2, 3000)
    P = bmatmul(ball(x[:, None, None]), ball(y[:, None, None]))
    sc = [ball(x[i:i + 1]).scale(Ball(np.float64(y[i]), np.float64(0.0))) for i in range(300)]
    worst = 0.0
    for i in range(len(x)):
        exact = _q(x[i]) * _q(y[i])
        assert _contains(P, (i, 0, 0), exact)
        worst = max(worst, float(abs(exact - _q(P.mid[i, 0, 0])) / (F(U) * exact)))
        if i < len(sc):
            assert _contains(sc[i], (0,), exact)
    ys = y * 2.0**-rng.integers(0, 60, 3000)
    S = ball(x) + ball(ys)
    for i in range(len(x)):
        assert _contains(S, (i,), _q(x[i]) + _q(ys[i]))
    assert worst > 0.9  # the sample has products rounded by nearly u


def test_gamma_is_at_least_k_u():
    """γ_k >= k u / (1 − k u) (Higham's constant, which bounds a k-term dot product's
    rounding), as an exact rational."""
    for k in (1, 2, 3, 10, 1000, 10**6):
        g = F(gamma(k))
        assert g >= F(k) * F(U) / (1 - F(k) * F(U))
        assert g <= F(k) * F(U) / (1 - F(k) * F(U)) * (1 + F(1, 10**9))  # and not much more


def test_products_that_underflow():
    """Products below the smallest subnormal round to 0 (or to it): a 1 x 1 product of
    0.45 η and a length-8 dot product of eight such terms (a (1, 1, 8) stack, whose last
    axis, not its second, is the inner dimension) lie in their balls."""
    a = 2.0**-538 * 0.9
    b = 2.0**-537
    exact = _q(a) * _q(b)
    assert exact < F(ETA) / 2 and a * b == 0.0
    P = bmatmul(ball(np.array([[a]])), ball(np.array([[b]])))
    assert _contains(P, (0, 0), exact)
    A = ball(np.full((1, 1, 8), a))
    B = ball(np.full((1, 8, 1), b))
    P = bmatmul(A, B)
    assert P.mid.shape == (1, 1, 1)
    assert _contains(P, (0, 0, 0), 8 * exact)
    A = ball(np.full((3, 1, 8), a))  # a stack of row vectors: the stack axis is not k
    B = ball(np.full((3, 8, 2), b))
    P = bmatmul(A, B)
    for idx in np.ndindex(3, 1, 2):
        assert _contains(P, idx, 8 * exact)


def test_large_integers_are_balls_of_doubles():
    """ball() of an integer array holds doubles: 2^62 + 2^62 = 2^63 (an int64 sum would
    wrap to −2^63), and as_ball of an array is that array."""
    x = np.array([2**62, 3], dtype=np.int64)
    s = ball(x) + ball(x)
    assert _contains(s, (0,), F(2**63)) and _contains(s, (1,), F(6))
    b = as_ball(x)
    assert np.array_equal(b.mid, [2.0**62, 3.0]) and not b.rad.any()
    sq = ball(np.array([[2**62]], dtype=np.int64))
    assert _contains(bmatmul(sq, ball(np.array([[4]]))), (0, 0), F(2**64))


# ---------------------------------------------------------------------- cos θ, sin θ
@pytest.mark.parametrize("alpha", [0.05, 0.9, 0.999, 1.0, 1.3, 1.9, 1.99, 1.9999])
def test_cos_sin_balls_hold_at_the_exact_ends_of_the_order_interval(alpha):
    """Every order α' with |α' − α| <= ALPHA_REL·α, taken exactly (rationals, not their
    doubles), has cos θ(α') and sin θ(α') in the balls.  Near α = 2, sin θ moves by the
    whole ALPHA_REL·απ/2."""
    c, s = cos_sin_ball(alpha)
    saved = flint.ctx.prec
    flint.ctx.prec = 300
    try:
        pi = flint.arb.pi()
        for a in (F(alpha) * (1 - F(ALPHA_REL)), F(alpha), F(alpha) * (1 + F(ALPHA_REL))):
            aq = flint.arb(flint.fmpq(a.numerator, a.denominator))
            th = (1 - aq) * pi / 2 if alpha < 1 else pi - aq * pi / 2
            for val, b in ((th.cos(), c), (th.sin(), s)):
                mid = flint.arb(flint.fmpq(*_q(b.mid).as_integer_ratio()))
                rad = flint.arb(flint.fmpq(*_q(b.rad).as_integer_ratio()))
                assert abs(val - mid) < rad, (alpha, a)
    finally:
        flint.ctx.prec = saved


def test_lemma_2_is_refused_when_the_order_interval_reaches_one():
    """α = 1 − 15u: α(1 + ALPHA_REL) = 1 + u − 240u² > 1 exactly (it rounds to 1), so
    orders >= 1 are within the interval and Lemma 2 must prove nothing."""
    alpha = 1 - 15 * U
    assert F(alpha) * (1 + F(ALPHA_REL)) > 1
    c, s = cos_sin_ball(alpha)
    assert math.isnan(c.mid) and math.isnan(s.mid)
    assert math.isnan(c.rad) or math.isnan(c.mid)
    alpha = 1 - 40 * U  # the whole interval is below 1: Lemma 2 applies
    assert F(alpha) * (1 + F(ALPHA_REL)) < 1 and math.isfinite(cos_sin_ball(alpha)[0].mid)


def test_scalar_ball_of_an_exact_rational():
    for text in ("0.1", "1/3", "-2.5", "1e-310", "7"):
        b = scalar_ball(Exact(text))
        assert abs(F(text) - _q(b.mid)) <= _q(b.rad)
    assert scalar_ball(Exact("0.5")).rad == 0 and scalar_ball(2.0).rad == 0


# ----------------------------------------------------------------------- spd_proof
def test_spd_proof_never_proves_an_integer_matrix_that_is_not_definite():
    """[[2, b], [b, 2]] with b = 2^63 − 1 given as int64 is indefinite: nothing is proved
    (the centre is taken as doubles; an int64 sum b + b would wrap around to −2)."""
    b = 2**63 - 1
    M = np.array([[2, b], [b, 2]], dtype=np.int64)
    assert not spd_proof(Ball(M, np.zeros((2, 2)))).ok[0]
    assert spd_proof(Ball(np.array([[2, 1], [1, 2]]), np.zeros((2, 2)))).ok[0]


def _pow2_scaling(diag: np.ndarray) -> np.ndarray:
    """d_i = 2^-⌈log2(a_ii)/2⌉: the documented exact scaling (scaled diagonal in [1/4, 1))."""
    return np.array([2.0 ** -math.ceil(math.log2(float(a)) / 2) for a in diag])


def _rump_bound(A: np.ndarray, R: np.ndarray) -> Fraction:
    """Σ_j (j + 2) u a_jj + ‖R‖₂ + 6n(n + max a_jj) η exactly, for a scaled centre A and a
    radius R = r·11ᵀ (rank one: ‖R‖₂ = ‖R‖_F = n r), as the theorem needs it."""
    n = len(A)
    diag = [_q(A[j, j]) for j in range(n)]
    return (sum((j + 3) * F(U) * a for j, a in enumerate(diag)) + n * _q(R[0, 0])
            + 6 * n * (n + max(diag)) * F(ETA))


def test_spd_proof_shift_meets_rumps_condition():
    """The shift c (in scaled units: shift · min d²) is at least Rump's bound for the
    scaled matrix, computed exactly: for exact centres (radius 0) and for rank-one radii,
    where ‖ΔA‖₂ reaches ‖R‖_F."""
    rng = np.random.default_rng(4)
    seen = 0
    for trial in range(200):
        n = int(rng.integers(2, 9))
        Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        S = (Q * rng.uniform(1, 3, n)) @ Q.T
        S = (S + S.T) / 2
        e = np.exp2(rng.integers(-8, 9, n))
        S = S * np.outer(e, e)  # D S D, exact: still symmetric
        d = _pow2_scaling(np.diagonal(S))
        A = S * np.outer(d, d)
        r = 0.0 if trial % 2 else float(rng.uniform(0, 0.05)) * float(np.min(np.diagonal(A)))
        R = np.full((n, n), r) / np.outer(d, d)  # radius r·11ᵀ in scaled units
        proof = spd_proof(Ball(S, R))
        shift = _q(proof.shift[0]) * min(_q(x) ** 2 for x in d)
        assert shift >= _rump_bound(A, R * np.outer(d, d)), trial
        seen += bool(proof.ok[0])
    assert seen > 150  # and these well-conditioned matrices are proved


def test_spd_proof_shift_is_in_the_units_of_the_matrix():
    """Scaling a matrix by 4^k scales the shift by 4^k exactly (the scaled problem is the
    same): the shift is reported in the units of the unscaled matrix."""
    base = spd_proof(ball(np.array([[2.0, 0.5], [0.5, 1.0]])))
    for k in (-6, -1, 1, 5):
        p = spd_proof(ball(np.array([[2.0, 0.5], [0.5, 1.0]]) * 4.0**k))
        assert p.ok[0] and p.shift[0] == base.shift[0] * 4.0**k


def test_spd_proof_of_a_badly_scaled_matrix():
    """diag(1e10, 1, 1e-10) with off-diagonal entries at half the geometric mean: positive
    definite with a scaled margin of 1/2; unscaled, Rump's shift (about 3u·1e10) would
    exceed 1e-10.  The proof must scale it."""
    a = np.array([1e10, 1.0, 1e-10])
    M = np.diag(a)
    for i, j in ((0, 1), (1, 2)):
        M[i, j] = M[j, i] = 0.5 * math.sqrt(a[i] * a[j])
    assert spd_proof(ball(M)).ok[0]
    assert spd_proof(ball(M[None] * np.array([1.0, 2.0**40])[:, None, None])).ok.all()


def test_spd_proof_of_an_asymmetric_centre():
    """Centre [[1, 1/2], [−1/2, 1]] with radius 1/2 off the diagonal: its only symmetric
    member is I (t within 1/2 of both 1/2 and −1/2), margin 1 against a Frobenius radius
    0.71: proved.  (Taking the lower triangle [[1, −1/2], [−1/2, 1]] as the centre would
    not prove it.)"""
    mid = np.array([[1.0, 0.5], [-0.5, 1.0]])
    rad = np.array([[0.0, 0.5], [0.5, 0.0]])
    assert spd_proof(Ball(mid, rad)).ok[0]
    assert spd_proof(Ball(mid.T, rad)).ok[0]


def test_spd_proof_proves_a_margin_just_above_rumps_shift():
    """[[1/2, 1/2 − 5u], [1/2 − 5u, 1/2]] has the exact eigenvalues 5u and 1 − 5u; Rump's
    shift for it is (3u + 4u)/2 = 3.5u (plus η terms): a margin 1.4 times the shift is
    proved, at every scale 4^k (the scaling is exact)."""
    b = 0.5 - 5 * U
    M = np.array([[0.5, b], [b, 0.5]])
    assert F(0.5) - F(b) == 5 * F(U)
    for k in (0, -3, 4):
        p = spd_proof(ball(M * 4.0**k))
        assert p.ok[0], k
        assert p.shift[0] < 3.6 * U * 4.0**k
    assert not spd_proof(ball(np.array([[0.5, 0.5], [0.5, 0.5]]))).ok[0]  # singular


def test_scale_eye_on_a_deeper_stack():
    s = scalar_ball(Exact("0.3"))
    E = s.scale_eye((2, 4, 3, 3))
    assert E.mid.shape == (2, 4, 3, 3)
    assert np.array_equal(E.mid, np.broadcast_to(0.3 * np.eye(3), (2, 4, 3, 3)))
    assert np.array_equal(E.rad, np.broadcast_to(s.rad * np.eye(3), (2, 4, 3, 3)))


def test_spd_proof_shift_of_a_refused_stack_is_a_float_array():
    """SpdProof.shift is (K,) float: also when nothing is proved (a negative diagonal) and
    for the refused matrices of a mixed stack (no finite shift proves anything there)."""
    none = spd_proof(ball(-np.eye(2)[None].repeat(3, axis=0)))
    assert not none.ok.any() and none.shift.shape == (3,) and none.shift.dtype == np.float64
    assert np.all(np.isinf(none.shift))
    mixed = spd_proof(ball(np.array([np.eye(2), -np.eye(2)])))
    assert mixed.ok.tolist() == [True, False] and mixed.shift.dtype == np.float64
    assert np.isfinite(mixed.shift[0]) and np.isinf(mixed.shift[1])
