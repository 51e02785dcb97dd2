"""Matignon margins, the Lemma 2 / Lemma 3 LMIs and robust verification of interval loops."""


import numpy as np
import pytest
from conftest import paper_controller as table
from conftest import paper_plant as example
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.linalg import solve_continuous_lyapunov

import folmi
from folmi import Controller, IntervalMatrix, IntervalPlant, closed_loop_batch, verify
from folmi.certificates import lyapunov_test, norm_bound_certificate, vertex_certificate
from folmi.cli.common import verdict_exit_code
from folmi.lmi import lmi_matrices, positivity_matrix
from folmi.stability import matignon_margin, matignon_margins
from folmi.uncertainty import closed_loop_factors

PI = np.pi


def scaled(plant: IntervalPlant, s: float) -> IntervalPlant:
    """The same plant with every radius multiplied by s (same midpoints)."""
    def box(X):
        return IntervalMatrix(X.midpoint - s * X.radius, X.midpoint + s * X.radius)
    return IntervalPlant(plant.alpha, box(plant.A), box(plant.B), plant.C, plant.name)


def max_eig_at(As: np.ndarray, P: np.ndarray, alpha: float) -> np.ndarray:
    return np.linalg.eigvalsh(lmi_matrices(As, P, alpha))[:, -1]


# ---------------------------------------------------------------- Matignon margin


@pytest.mark.parametrize("alpha", [0.1, 0.75, 1.0, 1.2, 1.9])
def test_margin_of_negative_diagonal(alpha):
    assert matignon_margin(-np.eye(3), alpha) == pytest.approx(PI - alpha * PI / 2)
    assert matignon_margin(np.diag([-1.0, -5.0]), alpha) == pytest.approx(PI - alpha * PI / 2)


@pytest.mark.parametrize("a,b,arg", [(-1.0, 1.0, 3 * PI / 4), (1.0, 1.0, PI / 4),
                                     (0.0, 2.0, PI / 2), (1.0, np.sqrt(3.0), PI / 3),
                                     (-np.sqrt(3.0), 1.0, 5 * PI / 6)])
@pytest.mark.parametrize("alpha", [0.3, 0.75, 1.0, 1.5])
def test_margin_of_rotation(a, b, arg, alpha):
    A = np.array([[a, -b], [b, a]])  # eigenvalues a ± ib
    assert matignon_margin(A, alpha) == pytest.approx(arg - alpha * PI / 2, abs=1e-12)
    # the minimum over eigenvalues: adding a stable real pole does not change it
    A3 = np.block([[A, np.zeros((2, 1))], [np.zeros((1, 2)), -np.ones((1, 1))]])
    assert matignon_margin(A3, alpha) == pytest.approx(arg - alpha * PI / 2, abs=1e-12)


def test_margin_signs_of_known_cases():
    assert matignon_margin(np.array([[1.0]]), 0.5) == pytest.approx(-PI / 4)  # λ = 1
    assert matignon_margin(np.zeros((2, 2)), 1.2) == pytest.approx(-0.6 * PI)  # λ = 0
    # λ = 1 ± i has |arg| = π/4: stable for α < 1/2 only (fractional order helps)
    A = np.array([[1.0, -1.0], [1.0, 1.0]])
    assert matignon_margin(A, 0.4) > 0 > matignon_margin(A, 0.6)


def test_margins_of_stack_match_single():
    rng = np.random.default_rng(0)
    As = rng.normal(size=(40, 3, 3))
    np.testing.assert_allclose(matignon_margins(As, 0.8),
                               [matignon_margin(A, 0.8) for A in As], atol=1e-14)


# ---------------------------------------------------------------- Lemma 2 / Lemma 3

alphas = st.one_of(st.floats(0.05, 0.99), st.just(1.0), st.floats(1.0, 1.95))


@st.composite
def small_matrices(draw):
    n = draw(st.integers(2, 3))
    return draw(arrays(np.float64, (n, n), elements=st.floats(-3, 3, allow_nan=False)))


@settings(max_examples=25, deadline=None)
@given(A=small_matrices(), alpha=alphas)
def test_lyapunov_test_iff_matignon(A, alpha):
    mu = matignon_margin(A, alpha)
    assume(abs(mu) > 0.05)
    # the certificate's tolerance is absolute, so keep the spectrum away from 0 in modulus
    assume(np.abs(np.linalg.eigvals(A)).min() > 0.1)
    cert = lyapunov_test(A, alpha)
    assert cert.holds == (mu > 0)
    if cert.holds:  # the returned point really satisfies Lemma 2 / 3, re-checked here
        assert max_eig_at(A[None], cert.P, alpha)[0] < 0
        assert np.linalg.eigvalsh(positivity_matrix(cert.P))[0] > 0
        assert np.iscomplexobj(cert.P) == (alpha < 1)


def rotation(phi: float, r: float = 1.0) -> np.ndarray:
    """r [[cos φ, −sin φ], [sin φ, cos φ]]: eigenvalues r e^{±iφ}."""
    return r * np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])


@pytest.mark.parametrize("alpha", [0.1, 0.3, 0.5, 0.75, 0.9, 1.0, 1.2, 1.5, 1.8])
@pytest.mark.parametrize("offset", [0.06, -0.06])
def test_lyapunov_test_at_the_sector_boundary(alpha, offset):
    """Eigenvalues just inside / just outside the sector |arg λ| > απ/2."""
    A = rotation(alpha * PI / 2 + offset, r=2.0)
    assert matignon_margin(A, alpha) == pytest.approx(offset)
    assert lyapunov_test(A, alpha).holds == (offset > 0)
    A3 = np.block([[A, np.ones((2, 1))], [np.zeros((1, 2)), -np.ones((1, 1))]])
    assert lyapunov_test(A3, alpha).holds == (offset > 0)


def test_lemma2_complex_hermitian_point():
    A = np.array([[1.0, -1.0], [1.0, 1.0]])  # |arg λ| = π/4: stable for α = 0.3
    cert = lyapunov_test(A, 0.3)
    assert cert.holds
    P = cert.P
    np.testing.assert_allclose(P, P.conj().T, atol=1e-8)
    assert np.linalg.eigvalsh(P)[0] > 0
    theta = (1 - 0.3) * PI / 2
    Q = np.exp(1j * theta) * P + np.exp(-1j * theta) * P.conj()
    np.testing.assert_allclose(Q.imag, 0, atol=1e-12)
    L = A @ Q.real + Q.real.T @ A.T
    assert np.linalg.eigvalsh(L)[-1] < 0
    assert not lyapunov_test(A, 0.6).holds  # unstable for α = 0.6


@pytest.mark.parametrize("A,stable", [
    (np.array([[-1.0, 10.0], [0.0, -2.0]]), True),
    (np.array([[0.0, 1.0], [-2.0, -0.1]]), True),
    (np.array([[-0.5, 3.0], [-3.0, -0.5]]), True),
    (np.array([[0.1, 1.0], [-1.0, 0.1]]), False),
    (np.array([[1.0, 0.0], [0.0, -1.0]]), False),
])
def test_alpha_one_is_standard_lyapunov(A, stable):
    assert (np.linalg.eigvals(A).real.max() < 0) == stable
    cert = lyapunov_test(A, 1.0)
    assert cert.holds == stable
    # at α = 1 the Lemma 3 matrix is blockdiag(S, S), S = A X + X Aᵀ
    X = np.array([[2.0, 0.3], [0.3, 1.0]])
    L = lmi_matrices(A[None], X, 1.0)[0]
    S = A @ X + X @ A.T
    np.testing.assert_allclose(L, np.block([[S, 0 * S], [0 * S, S]]), atol=1e-13)
    if stable:
        P = cert.P
        assert np.linalg.eigvalsh(A @ P + P @ A.T)[-1] < 0 and np.linalg.eigvalsh(P)[0] > 0
        # and the textbook Lyapunov solution exists and is positive definite
        assert np.linalg.eigvalsh(solve_continuous_lyapunov(A, -np.eye(2)))[0] > 0


def test_vertex_certificate_refuses_without_common_lyapunov_matrix():
    # each matrix is stable (double eigenvalue −1), but their mean has eigenvalue +4,
    # so no common X can exist (it would certify the convex hull)
    A1 = np.array([[-1.0, 10.0], [0.0, -1.0]])
    stack = np.stack([A1, A1.T])
    assert np.all(matignon_margins(stack, 1.0) > 0)
    assert matignon_margin(stack.mean(axis=0), 1.0) < 0
    cert = vertex_certificate(stack, 1.0)
    assert not cert.holds and cert.max_eig >= 0
    assert lyapunov_test(A1, 1.0).holds and lyapunov_test(A1.T, 1.0).holds


# ---------------------------------------------------------------- robust verification

PAPER_VERDICTS = [(1, nc, "certified") for nc in range(4)] + [(2, nc, "violated")
                                                               for nc in range(4)]


def check_counterexample(plant, ctrl, v):
    ce = v.counterexample
    A, B = np.array(ce["A"]), np.array(ce["B"])
    assert plant.contains(A, B)
    Acl = folmi.closed_loop(A, B, plant.C, ctrl)
    eig = np.linalg.eigvals(Acl)
    mu = np.abs(np.angle(eig)).min() - plant.alpha * PI / 2
    assert mu < 0 and mu == pytest.approx(ce["margin"], abs=1e-9)
    got = np.array(ce["eigenvalues"])
    np.testing.assert_allclose(np.sort_complex(got[:, 0] + 1j * got[:, 1]),
                               np.sort_complex(eig), atol=1e-9)


@pytest.mark.parametrize("t,nc,verdict", PAPER_VERDICTS)
def test_paper_controllers(t, nc, verdict):
    plant = example(t)
    ctrl = table(t, nc, plant)
    v = verify(plant, ctrl)  # the defaults the CLI uses: 10,000 samples, seed 0
    assert v.verdict == verdict
    assert v.vertices_checked == v.vertex_count == 2 ** plant.uncertain_entries
    assert v.samples_checked == 10_000
    if verdict == "certified":
        assert verdict_exit_code(v.verdict) == 0 and v.counterexample is None
        assert v.worst_vertex_margin > 0.1 and v.worst_sample_margin > 0.1
        assert v.certificate.kind == "vertex-lmi" and v.certificate.max_eig < 0
        # re-check the common matrix at every vertex and at random interior members
        Av, Bv = plant.vertices()
        assert max_eig_at(closed_loop_batch(Av, Bv, plant.C, ctrl), v.certificate.P,
                          plant.alpha).max() < 0
        As, Bs = plant.sample(3000, seed=123)
        assert max_eig_at(closed_loop_batch(As, Bs, plant.C, ctrl), v.certificate.P,
                          plant.alpha).max() < 0
    else:
        assert verdict_exit_code(v.verdict) == 1
        assert v.worst_vertex_margin < 0 and v.worst_sample_margin < 0  # also inside
        assert v.worst_kind.startswith("vertex")
        check_counterexample(plant, ctrl, v)


@pytest.mark.parametrize("k,nominal", [(1, -0.1075), (2, -0.0592)])
def test_open_loop_examples_are_violated(k, nominal):
    plant = example(k)
    v = verify(plant, None, samples=2000)
    assert v.verdict == "violated"
    assert v.nominal_margin == pytest.approx(nominal, abs=1e-4)
    check_counterexample(plant, folmi.stability.open_loop(plant), v)


def test_counterexample_from_samples_when_vertices_not_enumerated():
    plant = example(2)
    ctrl = table(2, 0, plant)
    v = verify(plant, ctrl, samples=2000, vertex_limit=1)
    assert v.vertices_checked == 0 and v.worst_vertex_margin is None
    assert v.verdict == "violated" and v.worst_kind.startswith("sample")
    check_counterexample(plant, ctrl, v)


@pytest.mark.parametrize("alpha,s", [(0.75, 0.5), (1.2, 1.0)])
def test_vertex_certificate_holds_inside_the_box(alpha, s):
    """A common X at the vertices satisfies the inequality at random interior members."""
    if alpha < 1:
        plant, ctrl = scaled(example(1), s), table(1, 1, example(1))
    else:
        A0 = np.array([[-1.0, 2.0, 0.0], [0.5, -2.0, 1.0], [0.0, -1.0, -1.5]])
        rad = np.array([[0.2, 0.3, 0.0], [0.1, 0.2, 0.2], [0.0, 0.2, 0.1]])
        plant = IntervalPlant(alpha, IntervalMatrix(A0 - rad, A0 + rad),
                              IntervalMatrix([[0.9], [0.0], [0.4]], [[1.1], [0.0], [0.6]]),
                              [[1.0, 0.0, 0.0]])
        ctrl = Controller([[-2.0]], [[0.5]], [[-0.3]], [[-0.5]])
    v = verify(plant, ctrl, samples=1000)
    assert v.verdict == "certified" and v.certificate.kind == "vertex-lmi"
    As, Bs = plant.sample(4000, seed=5)
    Acl = closed_loop_batch(As, Bs, plant.C, ctrl)
    assert max_eig_at(Acl, v.certificate.P, alpha).max() < 0
    P = v.certificate.P
    assert np.linalg.eigvalsh(positivity_matrix(P))[0] > 0
    assert np.trace(P.real) == pytest.approx(Acl.shape[-1], rel=1e-6)


def test_norm_bound_path_on_example1_nc0():
    plant = example(1)
    ctrl = table(1, 0, plant)
    v = verify(plant, ctrl, samples=2000, vertex_limit=1, budget=0)  # no mu fallback
    # measured: the norm-bound LMI (diagonal multipliers) is infeasible here, t* ≈ −0.040,
    # while the vertex LMI certifies the same loop; no member is unstable either
    assert v.vertices_checked == 0 and v.worst_vertex_margin is None
    assert v.certificate.kind == "norm-bound-lmi"
    assert not v.certificate.holds and v.certificate.max_eig > 0
    assert v.verdict == "inconclusive" and verdict_exit_code(v.verdict) == 3
    assert v.counterexample is None
    assert verify(plant, ctrl, samples=0).verdict == "certified"


@pytest.mark.parametrize("plant_k,s", [(1, 0.5), (1, 0.9), (2, 0.0)])
def test_norm_bound_certified_implies_vertex_lmi(plant_k, s):
    if plant_k == 1:
        plant, ctrl = scaled(example(1), s), table(1, 0, example(1))
    else:  # α >= 1 (Lemma 3): Example 2's midpoints, stabilised by state feedback
        base = example(2)
        A0 = base.A.midpoint
        rad = 0.03 * (np.abs(A0) > 0)
        plant = IntervalPlant(base.alpha, IntervalMatrix(A0 - rad, A0 + rad), base.B, np.eye(3))
        ctrl = Controller.static([[-1.0, 0.5, 0.5]])
    v = verify(plant, ctrl, samples=500, vertex_limit=1)
    assert v.certificate.kind == "norm-bound-lmi"
    assert v.verdict == "certified" and v.certificate.max_eig < 0
    P = v.certificate.P
    Av, Bv = plant.vertices()
    assert max_eig_at(closed_loop_batch(Av, Bv, plant.C, ctrl), P, plant.alpha).max() < 0
    As, Bs = plant.sample(2000, seed=9)
    assert max_eig_at(closed_loop_batch(As, Bs, plant.C, ctrl), P, plant.alpha).max() < 0
    # the same data through norm_bound_certificate directly
    cert = norm_bound_certificate(*closed_loop_factors(plant, ctrl), plant.alpha)
    assert cert.holds and cert.max_eig == pytest.approx(v.certificate.max_eig, abs=1e-6)


@pytest.mark.parametrize("alpha", [0.75, 1.0, 1.5])
def test_certain_plant(alpha):
    A = np.array([[0.0, 1.0], [-2.0, -1.0]])  # λ = −0.5 ± 1.32i, |arg λ| = 1.932
    B = np.array([[0.0], [1.0]])
    plant = IntervalPlant(alpha, IntervalMatrix.certain(A), IntervalMatrix(B, B), [[1.0, 0.0]])
    assert plant.is_certain and plant.vertex_count == 1
    stable = matignon_margin(A, alpha) > 0
    v = verify(plant)
    assert v.vertices_checked == 1 and v.samples_checked == 0
    assert v.nominal_margin == pytest.approx(matignon_margin(A, alpha))
    assert v.verdict == ("certified" if stable else "violated")
    # with positive feedback u = 3 y the loop has a positive real pole: violated for every α
    w = verify(plant, Controller.static([[3.0]]))
    assert w.verdict == "violated"
    check_counterexample(plant, Controller.static([[3.0]]), w)
    np.testing.assert_array_equal(w.counterexample["A"], A)


@pytest.mark.parametrize("scale", [1e-8, 1.0, 1e4])
@pytest.mark.parametrize("alpha", [0.6, 1.4])
def test_certificate_tolerance_is_scale_invariant(scale, alpha):
    # stability does not depend on the scale of A; neither may the certificate's verdict
    A = scale * np.array([[-2.0, 1.0], [-1.0, -2.0]])
    assert matignon_margin(A, alpha) > 0
    assert lyapunov_test(A, alpha).holds
    assert not lyapunov_test(-A, alpha).holds


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS"])
@pytest.mark.parametrize("alpha", [0.7, 1.3])
def test_certificate_never_holds_when_a_vertex_is_unstable(solver, alpha):
    # no common Lyapunov matrix exists if one matrix is unstable, whatever a solver reports
    stable = np.array([[-2.0, 1.0], [-1.0, -2.0]])
    unstable = np.array([[1.0, 1.0], [-1.0, 1.0]])  # arg λ = π/4
    assert matignon_margin(unstable, alpha) < 0
    cert = vertex_certificate(np.stack([stable, unstable]), alpha, solver=solver)
    assert not cert.holds
    assert cert.max_eig is None or not cert.max_eig < 0
    cert = vertex_certificate(np.stack([stable, 2 * stable]), alpha, solver=solver)
    assert cert.holds and cert.max_eig < 0
