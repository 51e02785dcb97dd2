"""Time simulation: exact Mittag-Leffler solutions, the FFT product-trapezoid scheme, errors.

Known answers used: α = 1 is the matrix exponential; E_{1/2}(z) = exp(z²) erfc(-z)
= wofz(-iz); E_α(J) for a Jordan block has the derivative E' above the diagonal;
t^α E_{α,α+1}(A t^α) = A⁻¹ (E_α(A t^α) - I); D^α x = u with A = 0 gives
x0 + t dx0 + u t^α / Γ(α+1).  The closed loops are those of the paper, eq. (41)-(42).
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.special as sps
from pymittagleffler import mittag_leffler

from folmi.models import Controller, IntervalMatrix, IntervalPlant, closed_loop
from folmi.simulation import (
    SimulationResult,
    choose_ml_route,
    mittag_leffler_matrix,
    simulate,
    simulate_closed_loop,
    trapezoid_weights,
)

X0 = np.array([1.0, -1.0, 0.5])


def example_1() -> IntervalPlant:
    """Eq. (41), α = 0.75."""
    A = IntervalMatrix(
        [[2, -8, 1], [9, 6, 1], [1, 2, -1]], [[2.5, -7, 1.5], [9.5, 6.5, 1.5], [1.5, 2.5, -0.5]]
    )
    B = IntervalMatrix([[1], [-1], [0]], [[1.5], [-0.6], [0]])
    return IntervalPlant(0.75, A, B, [[1.0, 0.0, 1.0]], name="Example 1")


def example_2() -> IntervalPlant:
    """Eq. (42), α = 1.2."""
    A = IntervalMatrix(
        [[-1.1, -1.5, 3], [0.8, -2.6, 0.7], [-1.4, -4, -1.2]],
        [[-0.9, -1, 4], [1.2, -2, 1.3], [-1, -3, -0.8]],
    )
    B = IntervalMatrix([[1], [1.9], [0.9]], [[1.1], [2], [1]])
    return IntervalPlant(1.2, A, B, [[1.0, 0.0, -1.0]], name="Example 2")


def nominal_loop(plant: IntervalPlant, gain: float) -> np.ndarray:
    A0, B0 = plant.nominal()
    return closed_loop(A0, B0, plant.C, Controller.static([[gain]]))


@pytest.fixture(scope="module")
def loop1() -> np.ndarray:
    """Example 1 nominal with Table 1's static gain D_C = -24.86 (eigenvalue near -22)."""
    return nominal_loop(example_1(), -24.86)


@pytest.fixture(scope="module")
def loop2() -> np.ndarray:
    """Example 2 nominal with Table 2's static gain D_C = -3.74 (Matignon margin 0.022)."""
    A = nominal_loop(example_2(), -3.74)
    lam = np.linalg.eigvals(A)
    assert np.min(np.abs(np.angle(lam))) > 1.2 * np.pi / 2  # Matignon-stable
    return A


def states(res) -> np.ndarray:
    """States as a plain (N+1, n) array."""
    return np.asarray(res.states).reshape(res.nstates, -1).T


def exact(A, alpha, t, **kw) -> np.ndarray:
    return states(simulate(A, alpha=alpha, t=t, method="exact", **kw))


# ------------------------------------------------------------------ exact solutions


@pytest.mark.parametrize("route", ["eig", "schur-parlett"])
@pytest.mark.parametrize("which", [1, 2])
def test_exact_alpha_one_is_expm(route, which, loop1, loop2):
    A = loop1 if which == 1 else loop2
    t = np.linspace(0, 3, 7)
    x = exact(A, 1.0, t, x0=X0, ml_route=route)
    ref = np.array([sla.expm(A * tk) @ X0 for tk in t])
    assert np.max(np.abs(x - ref)) < 1e-12 * max(1.0, np.max(np.abs(ref)))


@pytest.mark.parametrize("route", ["eig", "schur-parlett"])
def test_exact_alpha_half_is_erfc(route):
    # E_{1/2}(z) = exp(z^2) erfc(-z) = wofz(-i z), independent of pymittagleffler
    A = np.array([[-1.0, 2.0], [-1.5, -0.5]])  # complex eigenvalues
    lam, V = np.linalg.eig(A)
    t = np.linspace(0, 4, 41)
    x0 = np.array([1.0, 2.0])
    E = sps.wofz(-1j * lam[None, :] * np.sqrt(t)[:, None])
    ref = ((E * np.linalg.solve(V, x0)[None, :]) @ V.T).real
    x = exact(A, 0.5, t, x0=x0, ml_route=route)
    assert np.max(np.abs(x - ref)) < 1e-12


def test_defective_matrix_uses_schur_parlett_and_is_right():
    # Jordan block J = λI + N: E(sJ) = [[E(sλ), s E'(sλ)], [0, E(sλ)]],
    # E'_{α,1}(w) = E_{α,0}(w) / (α w)
    alpha, lam = 0.75, -2.0
    J = np.array([[lam, 1.0], [0.0, lam]])
    S = np.array([[1.0, 2.0], [0.5, -1.0]])
    A = S @ J @ np.linalg.inv(S)
    assert choose_ml_route(A) == "schur-parlett"
    t = np.linspace(0.1, 5, 50)
    s = t**alpha
    w = (s * lam).astype(complex)
    E = np.asarray(mittag_leffler(w, alpha, 1.0)).real
    dE = np.asarray(mittag_leffler(w, alpha, 0.0)).real / (alpha * w.real)
    FJ = np.zeros((t.size, 2, 2))
    FJ[:, 0, 0] = FJ[:, 1, 1] = E
    FJ[:, 0, 1] = s * dE
    ref = S[None] @ FJ @ np.linalg.inv(S)[None]
    F = mittag_leffler_matrix(A, alpha, scale=s)
    assert np.max(np.abs(F - ref)) < 1e-12
    res = simulate(A, alpha=alpha, t=t, x0=[1.0, 0.0], method="exact")
    assert res.ml_route == "schur-parlett"
    assert np.max(np.abs(states(res) - ref[:, :, 0])) < 1e-12


def test_defective_alpha_one_is_expm():
    J = np.diag([-1.0, -1.0, -1.0, -3.0]) + np.diag([1.0, 1.0, 0.0], 1)  # 3x3 Jordan block
    S = np.random.default_rng(1).normal(size=(4, 4))
    A = S @ J @ np.linalg.inv(S)
    t = np.linspace(0, 6, 9)
    F = mittag_leffler_matrix(A, 1.0, scale=t)
    ref = np.array([sla.expm(A * tk) for tk in t])
    assert np.max(np.abs(F - ref)) < 1e-12 * np.max(np.abs(ref))


def test_routes_agree_on_close_eigenvalues():
    A = np.array([[-1.0, 0.5, 0.0], [0.0, -1.03, 0.2], [0.0, 0.0, -4.0]])  # one cluster
    s = np.linspace(0, 8, 30)
    for beta in (1.0, 2.0, 1.75):
        Fe = mittag_leffler_matrix(A, 0.75, beta, scale=s, route="eig")
        Fs = mittag_leffler_matrix(A, 0.75, beta, scale=s, route="schur-parlett")
        assert np.max(np.abs(Fe - Fs)) < 1e-12


def test_exact_near_zero_argument():
    # E_{1,2}(z) = (e^z - 1)/z; pymittagleffler alone returns nan at 0 here
    F = mittag_leffler_matrix([[1e-13]], 1.0, 2.0, scale=np.array([0.0, 1.0]))
    assert np.allclose(F[:, 0, 0], [1.0, 1.0 + 0.5e-13], rtol=1e-15, atol=0)


def test_step_response_closed_form(loop1):
    # t^α E_{α,α+1}(A t^α) B u = A⁻¹ (E_α(A t^α) - I) B u
    b = np.array([[1.0], [0.0], [2.0]])
    t = np.linspace(0, 10, 51)
    x = states(simulate(loop1, b, alpha=0.75, t=t, u=0.7, method="exact"))
    F = mittag_leffler_matrix(loop1, 0.75, scale=t**0.75)
    ref = np.linalg.solve(loop1, ((F - np.eye(3)) @ (0.7 * b[:, 0])).T).T
    assert np.max(np.abs(x - ref)) < 1e-12


def test_step_response_alpha_one_is_van_loan(loop2):
    # x' = A x + B u0: [x; u] = expm([[A, B], [0, 0]] t) [x0; u0]
    b = np.array([[1.0], [-1.0], [0.5]])
    M = np.zeros((4, 4))
    M[:3, :3], M[:3, 3:] = loop2, b
    t = np.linspace(0, 5, 11)
    ref = np.array([sla.expm(M * tk) @ np.r_[X0, 2.0] for tk in t])[:, :3]
    x = states(simulate(loop2, b, alpha=1.0, t=t, x0=X0, u=2.0, method="exact"))
    assert np.max(np.abs(x - ref)) < 1e-12
    x = states(
        simulate(loop2, b, alpha=1.0, t_final=5, steps=500, x0=X0, u=2.0, method="trapezoid")
    )
    assert np.max(np.abs(x[::50] - ref)) < 1e-3  # classical trapezoid, h = 0.01


@pytest.mark.parametrize("alpha", [0.4, 1.0, 1.5])
@pytest.mark.parametrize("method", ["exact", "trapezoid"])
def test_pure_integrator_is_exact(alpha, method):
    # D^α x = u, A = 0: x = x0 + t dx0 + u t^α / Γ(α+1); the trapezoid rule is exact here
    dx0 = [0.3] if alpha > 1 else None
    res = simulate(
        [[0.0]], [[1.0]], alpha=alpha, t_final=2, steps=40, x0=[1.0], dx0=dx0, u=0.5, method=method
    )
    t = res.time
    ref = 1.0 + (0.3 * t if alpha > 1 else 0) + 0.5 * t**alpha / math.gamma(alpha + 1)
    assert np.max(np.abs(states(res)[:, 0] - ref)) < 1e-13


# ------------------------------------------------------------------- trapezoid scheme


def test_trapezoid_example_1(loop1):
    t = np.linspace(0, 10, 1001)
    ref = exact(loop1, 0.75, t, x0=X0)
    res = simulate(loop1, alpha=0.75, t_final=10, steps=1000, x0=X0, method="trapezoid")
    assert res.method == "trapezoid" and res.ml_route is None
    err = np.abs(states(res) - ref)
    assert np.max(err[t >= 1]) < 1e-4  # measured 3.3e-5
    assert np.max(err) < 0.2  # near t = 0 the solution behaves like t^α


@pytest.mark.parametrize("dx0", [None, [1.0, -2.0, 0.5]])
def test_trapezoid_example_2(loop2, dx0):
    t = np.linspace(0, 10, 1001)
    ref = exact(loop2, 1.2, t, x0=X0, dx0=dx0)
    x = states(simulate(loop2, alpha=1.2, t_final=10, steps=1000, x0=X0, dx0=dx0))
    x_tr = states(
        simulate(loop2, alpha=1.2, t_final=10, steps=1000, x0=X0, dx0=dx0, method="trapezoid")
    )
    assert np.max(np.abs(x - ref)) == 0  # auto = exact for u = 0
    assert np.max(np.abs(x_tr - ref)) < 1e-4 * np.max(np.abs(ref))  # measured 4e-5, 3e-5
    if dx0 is not None:  # x'(0) matters: the response differs from the dx0 = 0 one
        assert np.max(np.abs(ref - exact(loop2, 1.2, t, x0=X0))) > 0.1


@pytest.mark.parametrize("which, alpha, dx0", [(1, 0.75, None), (2, 1.2, [1.0, -2.0, 0.5])])
def test_trapezoid_convergence_order(which, alpha, dx0, loop1, loop2):
    # at a fixed t away from 0 the error is O(h^p), p = min(2, 1 + α) (solution ~ t^α)
    A = loop1 if which == 1 else loop2
    T = 5.0
    ref = exact(A, alpha, [0.0, T], x0=X0, dx0=dx0)[-1]
    errs = []
    for N in (100, 200, 400, 800):
        x = states(simulate(A, alpha=alpha, t_final=T, steps=N, x0=X0, dx0=dx0, method="trapezoid"))
        errs.append(np.max(np.abs(x[-1] - ref)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - min(2.0, 1.0 + alpha)) < 0.3), orders


def test_trapezoid_stiff_coarse_grid_stays_bounded(loop1):
    # eigenvalue -22.5, h = 0.1: explicit schemes blow up here, the implicit one does not
    t = np.linspace(0, 10, 101)
    x = states(simulate(loop1, alpha=0.75, t_final=10, steps=100, x0=X0, method="trapezoid"))
    ref = exact(loop1, 0.75, t, x0=X0)
    assert np.all(np.isfinite(x))
    assert np.max(np.abs(x - ref)[t >= 1]) < 0.05


def test_fft_equals_direct_with_time_varying_input(loop2):
    b = np.array([[1.0], [0.0], [-1.0]])
    kw = dict(alpha=1.2, t_final=8, steps=300, x0=X0, dx0=[0.0, 1.0, 0.0], u=np.sin)
    fast = states(simulate(loop2, b, method="trapezoid", **kw))
    slow = states(simulate(loop2, b, method="trapezoid-direct", **kw))
    assert simulate(loop2, b, **kw).method == "trapezoid"  # auto with a varying input
    assert np.max(np.abs(fast - slow)) < 1e-12


def test_trapezoid_defective_matrix():
    A = np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]])  # Jordan block
    t = np.linspace(0, 6, 1201)
    ref = exact(A, 0.75, t, x0=X0)
    x = states(simulate(A, alpha=0.75, t_final=6, steps=1200, x0=X0, method="trapezoid"))
    assert np.max(np.abs(x - ref)[t >= 1]) < 1e-5


def test_forced_trapezoid_converges_to_step_response(loop1):
    b = np.array([[1.0], [0.0], [2.0]])
    t = np.linspace(0, 10, 2001)
    ref = exact(loop1, 0.75, t, B=b, x0=X0, u=0.7)
    samples = np.full((t.size, 1), 0.7)  # a sampled constant input is a step too
    x = states(
        simulate(loop1, b, alpha=0.75, t_final=10, steps=2000, x0=X0, u=samples, method="trapezoid")
    )
    assert np.max(np.abs(x - ref)[t >= 1]) < 3e-5


def test_trapezoid_weights():
    # Σ_{k=0}^{n-1} a_k + ã_n = n^α / Γ(α+1) (the rule integrates constants exactly) and the
    # series branch (k >= 16) agrees with the direct formula in extended precision
    for alpha in (0.3, 0.75, 1.2, 1.9):
        a, a0 = trapezoid_weights(alpha, 40)
        n = np.arange(1, 41)
        lhs = np.cumsum(a[:40]) + a0[1:]
        assert np.allclose(lhs, n**alpha / math.gamma(alpha + 1), rtol=1e-13, atol=0)
        k = np.arange(16, 41, dtype=np.longdouble)
        p = alpha + 1
        direct = ((k + 1) ** p - 2 * k**p + (k - 1) ** p) / math.gamma(alpha + 2)
        assert np.allclose(a[16:41], direct.astype(float), rtol=1e-9, atol=0)


# --------------------------------------------------------- results and closed loops


def test_closed_loop_result_labels_and_signals():
    plant = example_1()
    ctrl = Controller([[-5.55]], [[-0.43]], [[-1.25]], [[-26.55]])  # Table 1, n_c = 1
    res = simulate_closed_loop(plant, ctrl, t_final=5, steps=200, x0=X0)
    assert isinstance(res, SimulationResult) and isinstance(res, control.TimeResponseData)
    assert res.state_labels == ["x1", "x2", "x3", "xc1"]
    assert res.output_labels == ["y1"] and res.input_labels == ["u1"]
    x = states(res)
    assert np.array_equal(x[0], [1.0, -1.0, 0.5, 0.0])  # controller state starts at 0
    y = np.asarray(res.outputs).reshape(-1)
    u = np.asarray(res.inputs).reshape(-1)
    assert np.allclose(y, x[:, :3] @ plant.C[0])
    assert np.allclose(u, -26.55 * y - 1.25 * x[:, 3])  # u = D_C y + C_C x_c
    assert res.method == "exact" and res.ml_route == "eig" and res.info["alpha"] == 0.75
    A0, B0 = plant.nominal()
    ref = exact(closed_loop(A0, B0, plant.C, ctrl), 0.75, res.time, x0=x[0])
    assert np.max(np.abs(x - ref)) == 0


def test_closed_loop_member_and_disturbance():
    plant = example_2()
    ctrl = Controller.static([[-3.74]])
    A, B = plant.vertex(5)
    kw = dict(t_final=4, steps=2000, x0=X0, dx0=[0.0, 0.0, 1.0])  # vertex 5 is unstable
    res = simulate_closed_loop(plant, ctrl, (A, B), **kw)
    Acl = closed_loop(A, B, plant.C, ctrl)
    assert np.max(np.abs(states(res) - exact(Acl, 1.2, res.time, x0=X0, dx0=[0, 0, 1.0]))) == 0
    forced = simulate_closed_loop(plant, ctrl, (A, B), w=1.0, method="trapezoid", **kw)
    ref = exact(Acl, 1.2, res.time, B=B, x0=X0, dx0=[0, 0, 1.0], u=1.0)
    assert np.max(np.abs(states(forced) - ref)[res.time >= 1]) < 1e-4
    u = np.asarray(forced.inputs).reshape(-1)
    assert np.allclose(u, -3.74 * np.asarray(forced.outputs).reshape(-1) + 1.0)


def test_result_plots():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = simulate_closed_loop(example_1(), Controller.static([[-24.86]]), t_final=2, steps=50)
    res.plot()
    plt.close("all")


# ------------------------------------------------------------------------ bad input

GOOD = dict(alpha=0.75, t_final=1.0, steps=10)


@pytest.mark.parametrize(
    "args, kw, match",
    [
        (([[1.0, 2.0]],), {}, "square"),
        (([[1.0, np.nan], [0, 1]],), {}, "non-finite"),
        (([[1.0]], [[1.0], [2.0]]), {}, "B must have 1 rows"),
        (([[1.0]], None, [[1.0, 2.0]]), {}, "C must have 1 columns"),
        (([[1.0]],), {"alpha": 0.0}, "0 < alpha < 2"),
        (([[1.0]],), {"alpha": 2.0}, "0 < alpha < 2"),
        (([[1.0]],), {"alpha": float("nan")}, "0 < alpha < 2"),
        (([[1.0]],), {"t_final": 0.0}, "t_final must be a finite number > 0"),
        (([[1.0]],), {"t_final": float("inf")}, "t_final must be a finite number > 0"),
        (([[1.0]],), {"steps": 0}, "steps must be an integer >= 1"),
        (([[1.0]],), {"steps": 2.5}, "steps must be an integer >= 1"),
        (([[1.0]],), {"x0": [1.0, 2.0]}, "x0 must have 1 entries"),
        (([[1.0]],), {"x0": [np.inf]}, "x0 has a non-finite"),
        (([[1.0]],), {"dx0": [1.0]}, "only an initial condition for 1 < alpha < 2"),
        (([[1.0]],), {"method": "euler"}, "method must be one of"),
        (([[1.0]],), {"ml_route": "talbot"}, "ml_route must be one of"),
        (([[1.0]],), {"u": 1.0}, "no input"),
        (([[1.0]], [[1.0]]), {"u": np.ones((3, 1))}, "u must be a constant"),
        (([[1.0]], [[1.0]]), {"u": np.sin, "method": "exact"}, "needs u = 0 or a constant"),
        (([[1.0]], [[1.0]]), {"u": [np.nan]}, "u has a non-finite"),
    ],
)
def test_bad_input(args, kw, match):
    with pytest.raises(ValueError, match=match):
        simulate(*args, **{**GOOD, **kw})


def test_bad_grid():
    with pytest.raises(ValueError, match="uniform time grid"):
        simulate([[-1.0]], alpha=0.5, t=[0.0, 0.1, 0.3], method="trapezoid")
    with pytest.raises(ValueError, match="not both"):
        simulate([[-1.0]], alpha=0.5, t=[0.0, 1.0], t_final=1.0)
    with pytest.raises(ValueError, match="strictly increasing"):
        simulate([[-1.0]], alpha=0.5, t=[0.0, 1.0, 1.0])
    assert simulate([[-1.0]], alpha=0.5, t=[0.0, 0.1, 0.3]).method == "exact"


def test_bad_closed_loop_input():
    plant = example_1()
    with pytest.raises(ValueError, match="D_C is 1 x 2"):
        simulate_closed_loop(plant, Controller.static([[1.0, 2.0]]), t_final=1)
    ctrl = Controller.static([[-24.86]])
    with pytest.raises(ValueError, match="x0 must have 3 .* or 3"):
        simulate_closed_loop(plant, ctrl, t_final=1, x0=[1.0, 2.0])
    with pytest.raises(ValueError, match="member"):
        simulate_closed_loop(plant, ctrl, "corner", t_final=1)
    with pytest.raises(ValueError, match="member A must have 3 rows"):
        simulate_closed_loop(plant, ctrl, (np.eye(2), np.ones((2, 1))), t_final=1)
