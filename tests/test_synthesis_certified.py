"""Certified synthesis (issue 4): methods vertex, scaled, iterative, auto; design goals.

Every controller reported ``certified`` is re-verified here with a fresh seed; plants no
controller can stabilise must never be certified by any method.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import EXAMPLES
from conftest import paper_plant as example

import folmi
from folmi.lmi import q_matrix, sector
from folmi.models import Controller, IntervalMatrix, IntervalPlant, augmented, closed_loop_batch
from folmi.stability import matignon_margins
from folmi.synthesis import METHODS
from folmi.synthesis.auto import design_auto
from folmi.synthesis.common import design_alpha
from folmi.synthesis.iterative import design_iterative, surrogates
from folmi.synthesis.vertex import design_vertex

ONE_SHOT = ("paper", "exact", "scaled", "vertex")
ALL = (*ONE_SHOT, "iterative", "auto")


def scalar(alpha: float) -> IntervalPlant:
    """D^α x = a x + b u, y = x, a in [1, 2], b in [0.5, 1]: u = k y is robust iff k < −4."""
    return IntervalPlant(alpha, IntervalMatrix([[1.0]], [[2.0]]),
                         IntervalMatrix([[0.5]], [[1.0]]), [[1.0]])


def unobservable(reachable: bool) -> IntervalPlant:
    """x2 is unstable (a22 in [0.5, 1]) and invisible from C; reachable from B or not."""
    A = IntervalMatrix([[-1.2, 0.0], [0.5, 0.5]], [[-0.8, 0.0], [1.5, 1.0]])
    B = IntervalMatrix.certain([[1.0], [1.0 if reachable else 0.0]])
    return IntervalPlant(0.8, A, B, [[1.0, 0.0]], name="unstabilisable")


def harmonic(alpha: float) -> IntervalPlant:
    """D^α x = [[0, 1], [a, 0]] x + [[0], [b]] u, C = I, a in [−1, 1], b in [0.8, 1.2]."""
    A = IntervalMatrix([[0.0, 1.0], [-1.0, 0.0]], [[0.0, 1.0], [1.0, 0.0]])
    B = IntervalMatrix([[0.0], [0.8]], [[0.0], [1.2]])
    return IntervalPlant(alpha, A, B, np.eye(2), name="harmonic")


def recheck(plant: IntervalPlant, result) -> folmi.Verification:
    """Independent re-verification with a fresh seed; must agree with ``certified``."""
    assert result.verdict == "certified", (result.method, result.verdict, result.warnings)
    again = folmi.verify(plant, result.controller, samples=3000, seed=20240601)
    assert again.verdict == "certified"
    assert again.worst_margin > 0
    return again


# ------------------------------------------------------------ helpers and conventions
@pytest.mark.parametrize("method", sorted(METHODS))
def test_unknown_option_is_a_type_error_for_every_method(method):
    """A misspelled option fails at once, naming it, whatever the method."""
    with pytest.raises(TypeError, match="stabilty_margin"):
        folmi.design(scalar(0.5), 0, method=method, stabilty_margin=0.1)
    with pytest.raises(TypeError, match="nonsense_option"):
        folmi.design(scalar(0.5), 0, method=method, nonsense_option=3)


def test_controller_matrix_roundtrip_and_closed_loop():
    rng = np.random.default_rng(2)
    c = Controller(rng.normal(size=(2, 2)), rng.normal(size=(2, 1)), rng.normal(size=(1, 2)),
                   rng.normal(size=(1, 1)))
    K = c.matrix()
    assert K.shape == (3, 3)
    c2 = Controller.from_matrix(K, 1, 1)
    for name in ("A_C", "B_C", "C_C", "D_C"):
        assert np.array_equal(getattr(c, name), getattr(c2, name))
    assert c2 == c and hash(c2) == hash(c)
    assert c.gain_norm() == pytest.approx(np.linalg.norm(K, 2))
    p = folmi.IntervalPlant(0.5, folmi.IntervalMatrix(np.zeros((2, 2)), np.ones((2, 2))),
                            folmi.IntervalMatrix.certain(np.ones((2, 1))), np.ones((1, 2)))
    Ah, Bh, Ch = augmented(rng.normal(size=(5, 2, 2)), rng.normal(size=(5, 2, 1)), p.C, 2)
    As, Bs = Ah[:, :2, :2], Bh[:, :2, :1]
    assert np.allclose(Ah + Bh @ K @ Ch, closed_loop_batch(As, Bs, p.C, c))  # eq. (20)


def test_pad_controller_keeps_margins():
    p = example(2)
    c = folmi.load_controller(EXAMPLES / "paper-table-2-nc1.toml", p)
    Av, Bv = p.vertices()
    m1 = matignon_margins(closed_loop_batch(Av, Bv, p.C, c), p.alpha)
    c3 = c.padded(3, pole=-2.0)
    assert c3.order == 3
    m3 = matignon_margins(closed_loop_batch(Av, Bv, p.C, c3), p.alpha)
    assert np.allclose(np.minimum(m1, np.pi - p.alpha * np.pi / 2), m3)
    with pytest.raises(ValueError):
        c3.padded(1)


def test_design_alpha_margin_conversion():
    assert design_alpha(1.2, 0.0) == 1.2
    assert design_alpha(0.9, 0.3) == pytest.approx(0.9 + 0.6 / np.pi)  # crosses 1
    with pytest.raises(ValueError):
        design_alpha(1.5, -0.1)
    with pytest.raises(ValueError):
        design_alpha(1.5, (2 - 1.5) * np.pi / 2)  # α' = 2: no sector left


def test_surrogate_sees_eigenvalues_near_zero():
    """A real eigenvalue at −1e−9 has the best Matignon angle but is nearly unstable."""
    near = np.diag([-1e-9, -5.0])[None]
    far = np.diag([-1.0, -5.0])[None]
    unstable = np.diag([1e-3, -5.0])[None]
    s = surrogates(np.concatenate([near, far, unstable]), 1.2)
    assert s[1] < s[0] < 0 < s[2]


# ------------------------------------------------------------ the scalar analytic plant
@pytest.mark.parametrize("alpha", [0.5, 1.5])
@pytest.mark.parametrize("method", ALL)
def test_scalar_static_gain_is_below_minus_four(alpha, method):
    p = scalar(alpha)
    r = folmi.design(p, 0, method=method, samples=500)
    if method == "exact":  # C = 1: exact recovery is the paper's; must agree
        assert r.recovery_residual == pytest.approx(0, abs=1e-9)
    recheck(p, r)
    k = float(r.controller.D_C[0, 0])
    assert k < -4  # the analytic answer: a + b k < 0 on the box iff k < −4


@pytest.mark.parametrize("alpha", [0.5, 1.5])
def test_scalar_gain_bound(alpha):
    p = scalar(alpha)
    for method in ("scaled", "vertex", "iterative"):  # |k| <= 3 cannot work: honest failure
        r = folmi.design(p, 0, method=method, gain_bound=3.0, samples=500)
        assert r.verdict != "certified"
    r = design_auto(p, 0, gain_bound=3.0, samples=500)
    assert all(a.verdict != "certified" or a.note == "gain bound exceeded"
               for a in r.attempts)
    assert r.verdict != "certified"  # nothing within the bound, so no certificate claimed
    assert r.controller is None or r.controller.gain_norm() <= 3.0 * (1 + 1e-6)
    for method in ("scaled", "vertex", "iterative", "auto"):  # |k| <= 6 leaves (−6, −4)
        r = folmi.design(p, 0, method=method, gain_bound=6.0, samples=500)
        recheck(p, r)
        k = float(r.controller.D_C[0, 0])
        assert -6 - 1e-6 <= k < -4


@pytest.mark.parametrize("alpha", [0.5, 1.5])
def test_scalar_first_order(alpha):
    p = scalar(alpha)
    r = folmi.design(p, 1, method="auto", samples=500)
    recheck(p, r)
    assert r.controller.order == 1


def test_scalar_iterative_norm_bound_mode():
    """More vertices than vertex_limit: the iteration uses the norm bound (as verify)."""
    p = scalar(1.5)
    r = design_iterative(p, 0, vertex_limit=1, one_shot=())
    assert r.details["mode"] == "norm-bound"
    assert r.status == "feasible" and r.lmi_residual < 0
    v = folmi.verify(p, r.controller, vertex_limit=1, seed=5)
    assert v.verdict == "certified" and v.certificate.kind == "norm-bound-lmi"
    assert r.controller.D_C[0, 0] < -4


# ------------------------------------------------------------ C = I and margins
@pytest.mark.parametrize("alpha", [0.7, 1.3])
def test_full_state_output(alpha):
    p = harmonic(alpha)
    for method in ("paper", "scaled", "vertex"):
        r = folmi.design(p, 0, method=method, samples=500)
        assert r.recovery_residual == pytest.approx(0, abs=1e-8)  # C = I: recovery exact
        recheck(p, r)
    r = folmi.design(p, 0, method="vertex", exact=True, samples=500)
    recheck(p, r)


@pytest.mark.parametrize("method", ["auto", "iterative", "vertex", "scaled", "paper", "exact"])
def test_stability_margin_crossing_one(method):
    """α = 0.9, δ = 0.3 rad: the design sector is α' = 1.09 (Lemma 3, not Lemma 2)."""
    p, delta = harmonic(0.9), 0.3
    r = folmi.design(p, 0, method=method, stability_margin=delta, samples=500)
    assert r.alpha_design == pytest.approx(0.9 + 2 * delta / np.pi)
    again = recheck(p, r)
    assert again.worst_margin >= delta - 1e-9
    shifted = IntervalPlant(0.9 + 2 * delta / np.pi, p.A, p.B, p.C)
    assert folmi.verify(shifted, r.controller, samples=500, seed=3).verdict == "certified"
    if method == "auto":
        assert r.margin_verdict == "certified"


# ------------------------------------------------------------ no controller exists
@pytest.mark.parametrize("reachable", [False, True])
@pytest.mark.parametrize("order", [0, 1])
def test_unstabilisable_plant_never_certified(reachable, order):
    p = unobservable(reachable)
    r = design_auto(p, order, samples=500, time_limit=10)
    assert [a.method for a in r.attempts] == list(ALL[:-1])  # every method was tried
    assert all(a.verdict != "certified" for a in r.attempts), r.attempts
    assert r.verdict in (None, "violated", "inconclusive")
    assert r.warnings
    if r.controller is not None:
        Av, Bv = p.vertices()
        worst = matignon_margins(closed_loop_batch(Av, Bv, p.C, r.controller), p.alpha).min()
        assert worst < 0  # the invisible mode a22 > 0 stays in every closed loop


def test_vertex_refuses_too_many_vertices():
    with pytest.raises(ValueError, match="vertex_limit"):
        design_vertex(example(1), 0, vertex_limit=16)
    r = design_auto(scalar(0.5), 0, vertex_limit=2, samples=200,
                    methods=("vertex", "iterative"))  # 4 vertices > 2: vertex is skipped
    assert (r.attempts[0].method, r.attempts[0].status) == ("vertex", "skipped")
    assert r.selected_method == "iterative" and r.verdict == "certified"


# ------------------------------------------------------------ the paper's examples
@pytest.fixture(scope="module")
def auto_results():
    out = {}
    for ex, orders in ((1, (0, 1, 2, 3)), (2, (1, 2))):  # n_c = 3 on Ex. 1 (Ex. 2: 12 s)
        p = example(ex)
        for nc in orders:
            out[ex, nc] = (p, folmi.design(p, nc, method="auto", samples=300))
    return out


@pytest.mark.parametrize("ex,nc", [(1, 0), (1, 1), (1, 2), (1, 3), (2, 1), (2, 2)])
def test_examples_certified_by_auto(auto_results, ex, nc):
    p, r = auto_results[ex, nc]
    again = recheck(p, r)
    assert r.controller.order == nc
    assert r.attempts and r.attempts[-1].verdict == "certified"
    assert r.attempts[-1].method == r.selected_method
    assert again.worst_vertex_margin > 0 and again.vertices_checked == p.vertex_count
    if ex == 2:  # the paper's own controllers are violated; ours are not
        assert r.selected_method == "iterative"
        assert again.worst_vertex_margin > 0.3


def test_iterative_from_given_controller_stops_when_certified(auto_results):
    p, r = auto_results[2, 1]
    r2 = design_iterative(p, 1, initial=r.controller, search=False, one_shot=())
    assert r2.details["iterations"] == 0 and r2.details["start"] == "start 0"  # P-step only
    assert r2.status == "feasible" and r2.lmi_residual < 0
    r3 = design_iterative(p, 2, initial=r.controller, search=False, one_shot=())  # padded
    assert r3.controller.order == 2 and r3.status == "feasible"
    recheck(p, folmi.design(p, 2, method="iterative", initial=r.controller, search=False,
                            one_shot=()))


def test_direct_clarabel_matches_cvxpy():
    """The direct Clarabel path of the iteration solves the same SDP as CVXPY."""
    from folmi.lmi.affine import Extras, solve_clarabel, solve_cvxpy

    rng = np.random.default_rng(4)
    p = 3
    fam = []
    for _ in range(4):  # c + Σ z_j G_j + t I ≼ 0
        c = rng.normal(size=(4, 4))
        G = rng.normal(size=(4, 4, p))
        fam.append(((c + c.T) / 2, (G + G.transpose(1, 0, 2)) / 2, np.eye(4)))
    G = np.zeros((3, 3, p))  # 2 I + diag-free coupling: keeps z bounded
    for j in range(p):
        G[j, (j + 1) % 3, j] = G[(j + 1) % 3, j, j] = 1.0
    box = [(2 * np.eye(3), G), (2 * np.eye(3), -G)]
    ex = Extras(nonneg=np.array([1, 2]), t_cap=5.0, reg=0.1, reg_index=np.array([1, 2]),
                 reg_center=np.array([0.5, 0.5]))
    z1, t1, s1 = solve_clarabel(p, fam, box, ex)
    z2, t2, s2 = solve_cvxpy(p, fam, box, ex, "CLARABEL")
    assert s1 in ("Solved", "AlmostSolved") and s2.startswith("optimal")
    assert np.isfinite(t1) and t1 == pytest.approx(t2, abs=1e-5)
    assert np.allclose(z1, z2, atol=1e-4)
    assert np.all(z1[1:] >= -1e-8) and t1 <= 5.0 + 1e-8


@pytest.mark.parametrize("ex,multiplier", [(1, "diagonal"), (2, "diagonal"), (2, "block")])
def test_scaled_lmi_implies_the_vertex_lmi(ex, multiplier):
    """Λ-scaled norm bound ⇒ Lemma 2/3 at every vertex for the same (Q, T) (the multiplier
    bound Sym(M F R) ≼ M Λ Mᵀ + Rᵀ Λ⁻¹ R holds for every |δ| <= 1)."""
    p = example(ex)
    r = folmi.design(p, 1, method="scaled", multiplier=multiplier, samples=200)
    assert r.status == "feasible" and r.lmi_residual < 0
    v = r.values
    Q = [q_matrix(v["P_S"], p.alpha), q_matrix(v["P_C"], p.alpha)]
    Qd = np.block([[Q[0], np.zeros((3, 1))], [np.zeros((1, 3)), Q[1]]])
    T = np.block([[v["T4"], v["T3"]], [v["T2"], v["T1"]]])
    Av, Bv = p.vertices()
    Ah, Bh, _ = augmented(Av, Bv, p.C, 1)
    L = sector(Ah @ Qd + Bh @ T, p.alpha)
    assert np.linalg.eigvalsh((L + np.swapaxes(L, 1, 2)) / 2)[:, -1].max() < 0
