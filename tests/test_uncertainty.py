"""Lemma 1: the decomposition X0 + M diag(δ) R, |δ| <= 1, is exactly the interval box."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from folmi import Controller, IntervalMatrix, IntervalPlant, closed_loop, decompose
from folmi.uncertainty import closed_loop_factors, factor

SETTINGS = settings(max_examples=60, deadline=None)
finite = st.floats(-5, 5, allow_nan=False, allow_infinity=False)
radii = st.floats(0.01, 2, allow_nan=False, allow_infinity=False)


@st.composite
def interval_matrices(draw, rows=None, cols=None):
    r = draw(st.integers(1, 4)) if rows is None else rows
    c = draw(st.integers(1, 3)) if cols is None else cols
    lo = draw(arrays(np.float64, (r, c), elements=finite))
    rad = draw(arrays(np.float64, (r, c), elements=radii))
    mask = draw(arrays(np.bool_, (r, c)))  # False: a certain (zero-radius) entry
    rad = np.where(mask, rad, 0.0)
    return IntervalMatrix(lo, lo + 2 * rad)


def perturbation(M, delta, R):
    return M @ np.diag(delta) @ R


def check_lemma1(X: IntervalMatrix, seed: int) -> None:
    f = factor(X)
    rng = np.random.default_rng(seed)
    rows, cols = X.shape
    q = int(np.count_nonzero(X.radius > 0))
    # sizes: one column of M / row of R per uncertain entry, zero-radius entries dropped
    assert f.M.shape == (rows, q) and f.R.shape == (q, cols) and f.q == q
    np.testing.assert_array_equal(f.X0, X.midpoint)
    # eq. (10)-(11): M Mᵀ = diag(row sums of ΔX), Rᵀ R = diag(column sums of ΔX)
    np.testing.assert_allclose(f.M @ f.M.T, np.diag(X.radius.sum(axis=1)), atol=1e-12)
    np.testing.assert_allclose(f.R.T @ f.R, np.diag(X.radius.sum(axis=0)), atol=1e-12)
    # each δ_k moves exactly its own entry (i, j) by δ_k γ_ij
    for k, (i, j) in enumerate(f.indices):
        E = np.zeros((rows, cols))
        E[i, j] = X.radius[i, j]
        np.testing.assert_allclose(perturbation(f.M, np.eye(q)[k], f.R), E, atol=1e-12)
    # every |δ| <= 1 (interior and corners) gives a member of the box
    deltas = np.vstack([rng.uniform(-1, 1, size=(20, q)), rng.choice([-1.0, 1.0], size=(20, q)),
                        np.ones((1, q)), -np.ones((1, q))])
    for d in deltas:
        Y = X.midpoint + perturbation(f.M, d, f.R)
        assert X.contains(Y, tol=1e-9)
        np.testing.assert_allclose(f.member(d), Y, atol=1e-12)
    np.testing.assert_allclose(f.member(np.ones(q)), X.upper, atol=1e-12)
    np.testing.assert_allclose(f.member(-np.ones(q)), X.lower, atol=1e-12)
    # every member of the box is reached, by δ = (Y − X0) / radius on the uncertain entries
    for Y in np.concatenate([X.sample(20, seed), X.vertices()[:8]]):
        i, j = f.indices[:, 0], f.indices[:, 1]
        d = (Y[i, j] - f.X0[i, j]) / X.radius[i, j]
        assert np.all(np.abs(d) <= 1 + 1e-9)
        np.testing.assert_allclose(f.X0 + perturbation(f.M, d, f.R), Y, atol=1e-9)


@SETTINGS
@given(X=interval_matrices(), seed=st.integers(0, 2**32 - 1))
def test_lemma1_any_shape(X, seed):
    check_lemma1(X, seed)


@st.composite
def square_and_input(draw):
    n = draw(st.integers(1, 4))
    l = draw(st.integers(1, 3))
    return draw(interval_matrices(n, n)), draw(interval_matrices(n, l))


@SETTINGS
@given(AB=square_and_input(), seed=st.integers(0, 2**32 - 1))
def test_lemma1_decompose_A_and_B(AB, seed):
    A, B = AB
    n, l = B.shape
    plant = IntervalPlant(0.5, A, B, np.ones((1, n)))
    d = decompose(plant)
    assert d.M_A.shape == (n, d.A.q) and d.R_A.shape == (d.A.q, n)
    assert d.M_B.shape == (n, d.B.q) and d.R_B.shape == (d.B.q, l)
    assert d.q == plant.uncertain_entries
    np.testing.assert_array_equal(d.A0, A.midpoint)
    np.testing.assert_array_equal(d.dA, A.radius)
    np.testing.assert_array_equal(d.B0, B.midpoint)
    np.testing.assert_array_equal(d.dB, B.radius)
    check_lemma1(A, seed)
    check_lemma1(B, seed + 1)


@st.composite
def plants_and_controllers(draw):
    n = draw(st.integers(1, 4))
    l = draw(st.integers(1, 2))
    m = draw(st.integers(1, 2))
    nc = draw(st.integers(0, 3))
    A, B = draw(interval_matrices(n, n)), draw(interval_matrices(n, l))
    C = draw(arrays(np.float64, (m, n), elements=finite))
    plant = IntervalPlant(draw(st.floats(0.1, 1.9)), A, B, C)
    D = draw(arrays(np.float64, (l, m), elements=finite))
    if nc == 0:
        ctrl = Controller.static(D)
    else:
        ctrl = Controller(draw(arrays(np.float64, (nc, nc), elements=finite)),
                          draw(arrays(np.float64, (nc, m), elements=finite)),
                          draw(arrays(np.float64, (l, nc), elements=finite)), D)
    return plant, ctrl


@SETTINGS
@given(pc=plants_and_controllers(), seed=st.integers(0, 2**32 - 1))
def test_closed_loop_factors(pc, seed):
    plant, ctrl = pc
    rng = np.random.default_rng(seed)
    A_cl0, M, R = closed_loop_factors(plant, ctrl)
    N, q = plant.n + ctrl.order, plant.uncertain_entries
    assert A_cl0.shape == (N, N) and M.shape == (N, q) and R.shape == (q, N)
    np.testing.assert_array_equal(M[plant.n:], 0.0)  # the controller state is certain
    A0, B0 = plant.nominal()
    np.testing.assert_allclose(A_cl0, closed_loop(A0, B0, plant.C, ctrl), atol=1e-12)
    d = decompose(plant)
    scale = 1 + np.abs(A_cl0).max()
    for delta in np.vstack([rng.uniform(-1, 1, size=(10, q)), rng.choice([-1.0, 1.0], (5, q))]):
        dA, dB = delta[: d.A.q], delta[d.A.q:]
        A = d.A0 + perturbation(d.M_A, dA, d.R_A)
        B = d.B0 + perturbation(d.M_B, dB, d.R_B)
        assert plant.contains(A, B, tol=1e-9)
        # the same δ through the plant's own parametrisation gives the same member
        As, Bs = plant.members_from_signs(delta[None])
        np.testing.assert_allclose(As[0], A, atol=1e-12)
        np.testing.assert_allclose(Bs[0], B, atol=1e-12)
        np.testing.assert_allclose(A_cl0 + perturbation(M, delta, R),
                                   closed_loop(A, B, plant.C, ctrl), atol=1e-10 * scale ** 2)
