"""Properties over random inputs: files, the closed loop against python-control, the LMI
kernel (conventions, feasibility for stable matrices, invariance of certificates)."""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import folmi
from folmi import Controller, IntervalMatrix, IntervalPlant, closed_loop
from folmi.certificates import lyapunov_test, vertex_certificate
from folmi.io import dump_controller_toml, dump_plant_toml
from folmi.lmi import LyapunovBlock, lmi_matrices, q_matrix, sector, theta_matrix
from folmi.stability import matignon_margin

FAST = settings(max_examples=25, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
floats = st.floats(-5, 5, allow_nan=False, allow_infinity=False, width=64)


@st.composite
def plants(draw):
    n, l, m = draw(st.integers(1, 3)), draw(st.integers(1, 2)), draw(st.integers(1, 2))
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    A0, B0 = rng.normal(size=(n, n)), rng.normal(size=(n, l))
    rA = rng.uniform(0, 0.5, size=(n, n)) * (rng.random((n, n)) < 0.6)
    rB = rng.uniform(0, 0.5, size=(n, l)) * (rng.random((n, l)) < 0.6)
    alpha = draw(st.floats(0.05, 1.95))
    name = draw(st.text(st.characters(blacklist_categories=("Cs",)), min_size=1, max_size=8))
    return IntervalPlant(alpha, IntervalMatrix(A0 - rA, A0 + rA), IntervalMatrix(B0 - rB, B0 + rB),
                         rng.normal(size=(m, n)), name=name)


@st.composite
def controllers(draw, l: int, m: int):
    nc = draw(st.integers(0, 2))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    D = rng.normal(size=(l, m))
    if not nc:
        return Controller.static(D)
    return Controller(rng.normal(size=(nc, nc)), rng.normal(size=(nc, m)),
                      rng.normal(size=(l, nc)), D)


@FAST
@given(plants(), st.data())
def test_files_round_trip_exactly(tmp_path_factory, plant, data):
    d = tmp_path_factory.mktemp("rt")
    (d / "p.toml").write_text(dump_plant_toml(plant), encoding="utf-8")
    again = folmi.load_plant(d / "p.toml")  # doubles written as their shortest decimals:
    assert again.as_doubles() == plant and hash(again.as_doubles()) == hash(plant)  # same
    again2 = folmi.load_plant(d / "p.toml")
    (d / "q.toml").write_text(dump_plant_toml(again2), encoding="utf-8")
    assert folmi.load_plant(d / "q.toml") == again2  # exact decimals: read back exactly
    k = data.draw(controllers(plant.l, plant.m))
    (d / "k.toml").write_text(dump_controller_toml(k), encoding="utf-8")
    assert folmi.load_controller(d / "k.toml", plant).as_doubles() == k


@FAST
@given(plants(), st.data())
def test_closed_loop_is_positive_feedback_of_python_control(plant, data):
    """eq. (20) is control.feedback(G, K, sign=+1) with u = K y (state order x, x_C)."""
    k = data.draw(controllers(plant.l, plant.m))
    A, B = plant.nominal()
    G = control.ss(A, B, plant.C, np.zeros((plant.m, plant.l)))
    K = control.ss(k.A_C, k.B_C, k.C_C, k.D_C) if k.order else control.ss([], [], [], k.D_C)
    loop = control.feedback(G, K, sign=+1)
    np.testing.assert_allclose(loop.A, closed_loop(A, B, plant.C, k), atol=1e-12)


def test_equal_objects_compare_equal_and_hash():
    a = IntervalMatrix([[0.0, 1.0]], [[1.0, 2.0]])
    b = IntervalMatrix(np.array([[0.0, 1.0]]), np.array([[1.0, 2.0]]))
    assert a == b and hash(a) == hash(b) and a != IntervalMatrix([[0.0, 1.0]], [[1.0, 2.5]])
    p = IntervalPlant(0.5, IntervalMatrix.certain([[1.0]]), IntervalMatrix.certain([[1.0]]), [[1]])
    q = IntervalPlant(0.5, IntervalMatrix.certain([[1.0]]), IntervalMatrix.certain([[1.0]]), [[1]])
    assert p == q and len({p, q}) == 1 and p != IntervalPlant(0.6, p.A, p.B, p.C)
    assert Controller.static([[2.0]]) != Controller.static([[2.0 + 1e-15]])


# ------------------------------------------------------------ the LMI kernel
@pytest.mark.parametrize("alpha", [0.3, 0.8, 1.0, 1.4, 1.9])
def test_published_layout_is_congruent_to_eq_16(alpha):
    """Sym(Θᵀ ⊗ W) = J Sym(Θ ⊗ W) J with J = diag(I, −I) (Lemma 3's sign does not matter)."""
    rng = np.random.default_rng(3)
    W = rng.normal(size=(4, 4))
    a, b = sector(W, alpha), sector(W, alpha, published=True)
    if alpha < 1:
        assert np.array_equal(a, b)
        return
    J = np.diag([1.0] * 4 + [-1.0] * 4)
    np.testing.assert_allclose(b, J @ a @ J, atol=1e-14)
    T = theta_matrix(alpha)
    np.testing.assert_allclose(T @ T.T, np.eye(2), atol=1e-15)  # Θ is a rotation
    np.testing.assert_allclose(a, np.kron(T, W) + np.kron(T, W).T, atol=1e-14)


@pytest.mark.parametrize("alpha", [0.4, 0.9])
def test_q_is_r_x_plus_conj(alpha):
    rng = np.random.default_rng(5)
    S, K = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    X = (S + S.T) + 1j * (K - K.T)
    r = np.exp(1j * (1 - alpha) * np.pi / 2)
    np.testing.assert_allclose(q_matrix(X, alpha), r * X + np.conj(r) * np.conj(X), atol=1e-13)


def test_cvxpy_and_numpy_sectors_agree():
    """The one sector function gives the same matrix for CVXPY expressions and numpy."""
    rng = np.random.default_rng(8)
    A = rng.normal(size=(3, 3))
    for alpha in (0.6, 1.3):
        V = LyapunovBlock(3, alpha)
        S = rng.normal(size=(3, 3))
        V.XR.value = S + S.T
        X = V.XR.value.copy()
        if V.XI is not None:
            K = rng.normal(size=(3, 3))
            V.XI.value = K - K.T
            X = X + 1j * V.XI.value
        np.testing.assert_allclose(sector(A @ V.Q, alpha).value, lmi_matrices(A[None], X,
                                                                             alpha)[0],
                                   atol=1e-12)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31), st.floats(0.1, 1.9))
def test_single_matrix_lmi_decides_matignon_stability(seed, alpha):
    """Lemmas 2 and 3 are necessary and sufficient for one matrix: the LMI holds iff stable."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, 3))
    mu = matignon_margin(A, alpha)
    assume(abs(mu) > 0.05)
    cert = lyapunov_test(A, alpha)
    assert cert.holds == (mu > 0)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**31))
def test_vertex_certificate_does_not_depend_on_vertex_order(seed):
    rng = np.random.default_rng(seed)
    base = -2 * np.eye(3) + 0.3 * rng.normal(size=(3, 3))
    As = base + 0.3 * rng.normal(size=(12, 3, 3))
    alpha = float(rng.uniform(0.3, 1.7))
    perm = rng.permutation(len(As))
    c1, c2 = vertex_certificate(As, alpha), vertex_certificate(As[perm], alpha)
    assert c1.holds == c2.holds
    if c1.holds:  # each X also certifies the other ordering (the set is the same)
        assert float(np.max(lmi_matrices(As, c2.P, alpha).max(axis=(1, 2)))) < np.inf
        from folmi.lmi import recheck

        assert recheck(As, c2.P, alpha).holds and recheck(As[perm], c1.P, alpha).holds
