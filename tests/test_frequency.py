"""Frequency responses, Nyquist counts and margins of fractional loops (folmi.frequency).

Known answers used: at α = 1 the response is python-control's for ss(A, B, C, D), and the
margins are control.stability_margins of L = −G K; D^α x = −a x + u has G = 1/((jω)^α + a);
the closed loop of eq. (20) has the transfer (I − G K)⁻¹ G; scaling the controller by the
gain margin puts a closed-loop eigenvalue at (jω_pc)^α, on the Matignon boundary; the
Nyquist count Z = P + N equals the number of closed-loop eigenvalues in |arg λ| < απ/2.
"""

from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest

from folmi.frequency import (
    frequency_response,
    frequency_response_array,
    members,
    nyquist_count,
    stability_margins,
)
from folmi.io import load_controller, load_plant
from folmi.models import Controller, IntervalMatrix, IntervalPlant, closed_loop, closed_loop_batch
from folmi.stability import matignon_margin

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
OMEGA = np.logspace(-2, 3, 301)


def certain(A, B, C, alpha: float) -> IntervalPlant:
    return IntervalPlant(alpha, IntervalMatrix.certain(A), IntervalMatrix.certain(B), C)


def ss_of(ctrl: Controller) -> control.StateSpace:
    if ctrl.order == 0:
        return control.ss([], [], [], ctrl.D_C)
    return control.ss(ctrl.A_C, ctrl.B_C, ctrl.C_C, ctrl.D_C)


def rel_err(H, ref) -> float:
    return float(np.max(np.abs(H - ref)) / np.max(np.abs(ref)))


@pytest.fixture(scope="module")
def ex1():
    plant = load_plant(EXAMPLES / "paper-example-1.toml")
    return plant, load_controller(EXAMPLES / "paper-table-1-nc1.toml", plant)


@pytest.fixture(scope="module")
def ex2():
    plant = load_plant(EXAMPLES / "paper-example-2.toml")
    return plant, load_controller(EXAMPLES / "paper-table-2-nc0.toml", plant)


# ----------------------------------------------------------------- exact responses


def test_alpha_one_equals_python_control_mimo():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(4, 4)) - 2 * np.eye(4)
    B, C = rng.normal(size=(4, 2)), rng.normal(size=(3, 4))
    ctrl = Controller(rng.normal(size=(2, 2)) - 3 * np.eye(2), rng.normal(size=(2, 3)),
                      rng.normal(size=(2, 2)), rng.normal(size=(2, 3)))
    plant = certain(A, B, C, 1.0)
    G = control.ss(A, B, C, 0)
    K = ss_of(ctrl)
    cases = {"plant": G, "controller": K, "open": -G * K,
             "closed": control.feedback(G, K, sign=+1)}  # u = +K y + w
    for loop, sys in cases.items():
        frd = frequency_response(plant, ctrl, OMEGA, loop=loop)
        assert isinstance(frd, control.FrequencyResponseData)
        ref = sys(1j * OMEGA, squeeze=False)
        assert rel_err(frd.complex, ref) < 1e-10, loop
        assert np.array_equal(frd.frequency, OMEGA)


def test_alpha_one_defective_plant_uses_solves():
    A = np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]])  # one Jordan block
    B, C = np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 0.0, 0.0]])
    _, H, _ = frequency_response_array(certain(A, B, C, 1.0), None, OMEGA, loop="plant")
    ref = 1.0 / (1j * OMEGA + 1.0) ** 3  # C (sI − J)⁻¹ B for the 3 x 3 Jordan block
    assert rel_err(H[0, 0, 0], ref) < 1e-12


@pytest.mark.parametrize("alpha", [0.3, 0.75, 1.0, 1.5, 1.9])
def test_scalar_fractional_plant(alpha):
    a = 2.5
    plant = certain([[-a]], [[1.0]], [[1.0]], alpha)
    _, H, _ = frequency_response_array(plant, None, OMEGA, loop="plant")
    exact = 1.0 / ((1j * OMEGA) ** alpha + a)  # principal branch
    assert rel_err(H[0, 0, 0], exact) < 1e-13


def test_fractional_controller_of_its_own_order():
    ctrl = Controller([[-2.0]], [[3.0]], [[0.5]], [[-1.0]])
    plant = certain([[-1.0]], [[1.0]], [[1.0]], 0.75)
    _, H, _ = frequency_response_array(plant, ctrl, OMEGA, loop="controller", alpha_c=1.3)
    exact = 0.5 * 3.0 / ((1j * OMEGA) ** 1.3 + 2.0) - 1.0
    assert rel_err(H[0, 0, 0], exact) < 1e-13


def test_closed_loop_is_eq_20(ex1):
    """(I − G K)⁻¹ G equals C_cl ((jω)^α I − A_cl)⁻¹ B_cl at every vertex checked."""
    plant, ctrl = ex1
    As, Bs, _ = members(plant, "vertices")
    As, Bs = As[::97], Bs[::97]
    _, H, _ = frequency_response_array(plant, ctrl, OMEGA, (As, Bs), loop="closed")
    Acl = closed_loop_batch(As, Bs, plant.C, ctrl)
    nc = ctrl.order
    s = (1j * OMEGA) ** plant.alpha
    for k in range(len(As)):
        Bcl = np.vstack([Bs[k], np.zeros((nc, plant.l))])
        Ccl = np.hstack([plant.C, np.zeros((plant.m, nc))])
        X = np.linalg.solve(s[:, None, None] * np.eye(len(Acl[k])) - Acl[k], Bcl)
        ref = np.moveaxis(Ccl @ X, 0, -1)
        assert rel_err(H[k], ref) < 1e-10


def test_family_returns_a_list_for_bode_plot(ex1):
    plant, ctrl = ex1
    frds = frequency_response(plant, ctrl, OMEGA, member="samples:5")
    assert isinstance(frds, control.FrequencyResponseList) and len(frds) == 5
    As, Bs = plant.sample(5, seed=0)
    for k, frd in enumerate(frds):
        one = frequency_response(plant, ctrl, OMEGA, member=(As[k], Bs[k]))
        assert np.array_equal(frd.complex, one.complex)
    import matplotlib

    matplotlib.use("Agg")
    cplt = control.bode_plot(frds, plot_phase=True)  # python-control draws the family
    assert len(cplt.lines[0, 0]) == 5


def test_member_names(ex1):
    plant, ctrl = ex1
    A, B, names = members(plant, "vertex:7")
    assert np.array_equal(A[0], plant.vertex(7)[0]) and names == ["vertex:7"]
    A, B, _ = members(plant, "sample:3")
    As, Bs = plant.sample(1, seed=3)
    assert np.array_equal(A, As) and np.array_equal(B, Bs)
    for bad in ("vertex:x", "vertex:99999", "sample:-1", "samples:0", "corner", "worst"):
        with pytest.raises(ValueError):
            members(plant, bad)


# ------------------------------------------------------------------------- margins


def loop_system(ctrl: Controller, A, B, C) -> control.StateSpace:
    return -control.ss(A, B, C, 0) * ss_of(ctrl)  # L = −G K


@pytest.mark.parametrize("ctrl", [
    Controller.static([[-2.0]]),
    Controller([[-0.5]], [[1.0]], [[3.0]], [[-1.5]]),  # unstable loop, lower gain margin
    Controller.static([[-6.0]]),
    Controller([[-4.0]], [[2.0]], [[-3.0]], [[-0.5]]),
])
def test_integer_order_margins_match_control(ctrl):
    A = np.array([[-0.2, 5.0, 0.0], [-5.0, -0.2, 1.0], [0.0, 0.0, -3.0]])
    B, C = np.array([[0.0], [1.0], [1.0]]), np.array([[1.0, 0.0, 1.0]])
    m = stability_margins(certain(A, B, C, 1.0), ctrl).nominal
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(loop_system(ctrl, A, B, C))
    assert m.gain_margin == pytest.approx(gm, rel=1e-9)
    assert m.phase_margin == pytest.approx(pm, rel=1e-9)
    assert m.gain_crossover == pytest.approx(wgc, rel=1e-9)
    if math.isfinite(gm):
        assert m.phase_crossover == pytest.approx(wpc, abs=1e-9)
    if math.isfinite(sm):  # python-control reports interior minima only
        assert m.stability_margin == pytest.approx(sm, rel=1e-9)
        assert m.stability_margin_frequency == pytest.approx(wms, rel=1e-6)
    stable = np.max(np.linalg.eigvals(closed_loop(A, B, C, ctrl)).real) < 0
    assert m.stable == stable


def test_integer_order_margins_loop_at_input():
    A = np.array([[-1.0, 2.0], [-2.0, -1.0]])
    B, C = np.array([[0.0], [1.0]]), np.array([[1.0, 0.0], [0.0, 1.0]])  # l = 1, m = 2
    ctrl = Controller.static([[-3.0, -0.5]])
    fm = stability_margins(certain(A, B, C, 1.0), ctrl)
    assert fm.loop_at == "input"
    Li = -ss_of(ctrl) * control.ss(A, B, C, 0)  # L = −K G, 1 x 1
    gm, pm, _, _, wgc, _ = control.stability_margins(Li)
    assert fm.nominal.phase_margin == pytest.approx(pm, rel=1e-9)
    assert fm.nominal.gain_crossover == pytest.approx(wgc, rel=1e-9)
    assert fm.nominal.gain_margin == gm == math.inf


@pytest.mark.parametrize("alpha", [0.5, 0.75, 1.3])
def test_fractional_phase_margin_closed_form(alpha):
    """L = k/(s^α + a): |L| = 1 where ω^α solves ω^2α + 2a cos(απ/2) ω^α + a² = k²."""
    a, k = 1.0, 4.0
    plant = certain([[-a]], [[1.0]], [[1.0]], alpha)
    m = stability_margins(plant, Controller.static([[-k]])).nominal  # u = −k y
    c, s = math.cos(alpha * math.pi / 2), math.sin(alpha * math.pi / 2)
    r = -a * c + math.sqrt(a * a * c * c - a * a + k * k)  # ω_gc^α
    assert m.gain_crossover == pytest.approx(r ** (1 / alpha), rel=1e-12)
    assert m.phase_margin == pytest.approx(180 - math.degrees(math.atan2(r * s, a + r * c)),
                                           rel=1e-12)
    assert m.gain_margin == math.inf  # the phase stays above −απ/2 > −180°


@pytest.mark.parametrize("which", ["ex1", "ex2b"])
def test_gain_margin_puts_an_eigenvalue_on_the_boundary(which, ex1):
    if which == "ex1":
        plant, ctrl = ex1
    else:
        plant = load_plant(EXAMPLES / "paper-example-2.toml")
        ctrl = load_controller(EXAMPLES / "paper-table-2-nc1.toml", plant)
    m = stability_margins(plant, ctrl).nominal
    assert m.stable and math.isfinite(m.gain_margin)
    A0, B0 = plant.nominal()

    def scaled(g: float) -> np.ndarray:
        c = Controller(ctrl.A_C, g * ctrl.B_C, ctrl.C_C, g * ctrl.D_C)  # K -> g K
        return closed_loop(A0, B0, plant.C, c)

    lam = np.linalg.eigvals(scaled(m.gain_margin))
    target = (1j * m.phase_crossover) ** plant.alpha  # 0 when the crossover is at ω = 0
    assert np.min(np.abs(lam - target)) < 1e-8 * max(abs(target), 1.0)
    if m.phase_crossover > 0:  # on the rays arg λ = ±απ/2
        assert abs(matignon_margin(scaled(m.gain_margin), plant.alpha)) < 1e-9
    # crossing the gain margin crosses the boundary
    inside = m.gain_margin * (1.01 if m.gain_margin < 1 else 0.99)
    outside = m.gain_margin * (0.99 if m.gain_margin < 1 else 1.01)
    assert matignon_margin(scaled(inside), plant.alpha) > 0
    assert matignon_margin(scaled(outside), plant.alpha) < 0


def test_nyquist_count_matches_matignon_example_1(ex1):
    plant, ctrl = ex1
    counts = nyquist_count(plant, ctrl, "vertices")
    assert len(counts) == plant.vertex_count
    # the open-loop plant is unstable (4.28 ± 7.83j, |arg| < 0.75π/2); every vertex loop is
    # stable, so L encircles −1 twice counter-clockwise at every vertex
    assert {(c.open_loop_unstable, c.encirclements, c.closed_loop_unstable)
            for c in counts} == {(2, -2, 0)}


def test_nyquist_count_matches_matignon_example_2(ex2):
    """Table 2's static gain leaves some vertices of Example 2 unstable: Z counts them."""
    plant, ctrl = ex2
    As, Bs, _ = members(plant, "vertices")
    counts = nyquist_count(plant, ctrl, (As, Bs))
    lam = np.linalg.eigvals(closed_loop_batch(As, Bs, plant.C, ctrl))
    Z = np.sum(np.abs(np.angle(lam)) < plant.alpha * np.pi / 2, axis=1)
    assert np.array_equal([c.closed_loop_unstable for c in counts], Z)
    assert 0 < np.count_nonzero(Z) < len(Z)  # both kinds of members are present


def test_family_margins(ex1):
    plant, ctrl = ex1
    fm = stability_margins(plant, ctrl, "vertices")
    assert len(fm.members) == plant.vertex_count + 1 and fm.members[0] is fm.nominal
    assert fm.unstable == 0
    gms = np.array([mm.gain_margin for mm in fm.members])
    assert fm.worst_gain_margin.gain_margin == gms[np.argmin(np.abs(np.log(gms)))]
    pms = np.array([mm.phase_margin for mm in fm.members])
    assert fm.worst_phase_margin.phase_margin == pms[np.argmin(np.abs(pms))]
    sms = np.array([mm.stability_margin for mm in fm.members])
    assert fm.worst_stability_margin.stability_margin == sms.min() <= fm.nominal.stability_margin
    single = stability_margins(plant, ctrl, fm.worst_gain_margin.member).members[1]
    assert single.gain_margin == pytest.approx(fm.worst_gain_margin.gain_margin, rel=1e-12)


def test_margins_need_a_single_loop():
    plant = certain(-np.eye(2), np.eye(2), np.eye(2), 0.8)
    with pytest.raises(ValueError, match="single loop"):
        stability_margins(plant, Controller.static(-np.eye(2)))


def test_plot_bode_draws_the_computed_responses(ex1):
    import matplotlib

    matplotlib.use("Agg")
    from folmi.plotting import plot_bode

    plant, ctrl = ex1
    res = plot_bode(plant, ctrl, "samples:20", omega=OMEGA)
    _, H, _ = frequency_response_array(plant, ctrl, OMEGA, "samples:20")
    assert np.allclose(res.magnitude_db, 20 * np.log10(np.abs(H[:, 0, 0])), atol=1e-12)
    assert np.all(np.abs(res.phase_deg - np.degrees(np.unwrap(np.angle(res.nominal)))) <= 180)
    ref = stability_margins(plant, ctrl, "samples:20", omega=OMEGA)
    assert res.margins.nominal == ref.nominal
    assert res.margins.worst_phase_margin == ref.worst_phase_margin
    marks = [ln for ln in res.axes[0].get_lines() if len(ln.get_xdata()) == 2]
    assert any(np.allclose(ln.get_xdata(), [ref.nominal.phase_crossover] * 2)
               for ln in marks)  # the gain margin is marked at ω_pc
