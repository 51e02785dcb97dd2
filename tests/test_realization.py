"""Integer-order and discrete realisations of fractional controllers (folmi.realization).

Known answers used: Oustaloup's recursive distribution has, in the middle of its band, a
phase ripple of amplitude sech(π²/λ)|sin πγ| (Poisson summation; λ = ln(ω_h/ω_b)/(2N+1)),
and a rational approximation is flat outside its band; Matsuda's approximation
interpolates s^γ at its points; the refined filter has a zero at s = 0, so the realised
controller keeps K(0); the LFT realisation is C_C (F⁻¹ I − A_C)⁻¹ B_C + D_C exactly; at
α = 1 the realisation is K itself; a finite-memory Grünwald–Letnikov recursion is the
discrete system K_d(z) = C_C (h^−α W(z) I − A_C)⁻¹ B_C + D_C and converges with order 1.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import control
import numpy as np
import pytest

import folmi.cli as cli
from folmi.frequency import nyquist_count
from folmi.io import InputError, load_controller, load_plant
from folmi.models import Controller
from folmi.realization import (
    c_header,
    grunwald_letnikov,
    integrator_approximation,
    load_realization,
    matsuda,
    oustaloup,
    oustaloup_refined,
    oustaloup_ripple,
    realization_from_dict,
    realize,
)
from folmi.simulation import mittag_leffler_matrix, simulate_closed_loop

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
P1 = str(EXAMPLES / "paper-example-1.toml")
K1_1 = str(EXAMPLES / "paper-table-1-nc1.toml")
MIMO = Controller([[-2.0, 1.0], [0.0, -0.5]], [[1.0, 0.5], [-1.0, 2.0]], [[0.7, -1.2]],
                  [[0.3, -0.1]])  # n_c = 2, m = 2 inputs, l = 1 output


def phase_error_deg(R, gamma, w):
    return np.degrees(np.angle(R(1j * w) / (1j * w) ** gamma))


# ---------------------------------------------------------------- approximations of s^γ


@pytest.mark.parametrize("gamma", [0.3, 0.5, 0.75, -0.5])
def test_oustaloup_phase_ripple_closed_form(gamma):
    band, N = (1e-4, 1e4), 3
    w = np.logspace(-1, 1, 2001)  # the middle two decades: well over one ripple period
    err = np.radians(phase_error_deg(oustaloup(gamma, band, N), gamma, w))
    ripple = oustaloup_ripple(gamma, band, N)
    assert ripple == pytest.approx(abs(math.sin(math.pi * gamma)) / math.cosh(
        math.pi**2 * 7 / math.log(1e8)))
    assert (err.max() - err.min()) / 2 == pytest.approx(ripple, rel=0.03)
    assert np.max(np.abs(err)) < 1.05 * ripple  # within the textbook error


@pytest.mark.parametrize("gamma", [0.5, -0.75])
def test_oustaloup_is_flat_outside_the_band(gamma):
    band = (1e-2, 1e2)
    R = oustaloup(gamma, band, 4)
    lo, hi = np.array([1e-5, 1e-6]), np.array([1e5, 1e6])
    for w in (lo, hi):
        ph = phase_error_deg(R, gamma, w)
        assert np.all(np.abs(ph) > 0.99 * abs(gamma) * 90)  # the phase of R tends to 0
        gain = 20 * np.log10(np.abs(R(1j * w)))
        assert abs(gain[1] - gain[0]) < 0.01  # flat: the error grows 20|γ| dB per decade
    assert abs(R(1e-9j)) == pytest.approx(band[0] ** gamma, rel=1e-6)  # R(0) = ω_b^γ
    assert abs(R(1e9j)) == pytest.approx(band[1] ** gamma, rel=1e-6)  # R(∞) = ω_h^γ


def test_matsuda_interpolates_its_points():
    gamma, band, N = -0.6, (1e-2, 1e3), 3
    R = matsuda(gamma, band, N)
    x = np.logspace(-2, 3, 4 * N + 3)  # the interpolation points
    assert np.allclose(R(x), x**gamma, rtol=1e-9, atol=0)
    assert R.poles.size == R.zeros.size == 2 * N + 1
    assert np.all(np.isreal(R.poles)) and np.all(R.poles.real < 0)


@pytest.mark.parametrize("make", [
    lambda: oustaloup(0.4, (1e-3, 1e3), 3),
    lambda: oustaloup_refined(0.4, (1e-3, 1e3), 3),
    lambda: matsuda(-0.4, (1e-3, 1e3), 3),
    lambda: integrator_approximation(1.3, "matsuda", (1e-2, 1e2), 2),
    lambda: integrator_approximation(0.7, "oustaloup-refined", (1e-2, 1e2), 2),
])
def test_state_space_equals_zeros_and_poles(make):
    R = make()
    w = np.logspace(-4, 4, 81)
    sys = R.to_ss()
    assert sys.nstates == R.states
    H = sys(1j * w, squeeze=False)[0, 0]
    assert np.max(np.abs(H / R(1j * w) - 1)) < 1e-9


def test_refined_oustaloup_mid_band_gain_is_the_published_one():
    """Xue et al.'s gain (d ω_h / b)^γ leaves a mid-band gain of (d/b)^γ |s|^γ (b = 10,
    d = 9): −0.69 dB for γ = 0.75; the phase ripple is Oustaloup's."""
    gamma, band, N = 0.75, (1e-4, 1e4), 4
    R = oustaloup_refined(gamma, band, N)
    w = np.logspace(-1, 1, 201)
    ratio = np.abs(R(1j * w)) / w**gamma
    assert np.allclose(ratio, 0.9**gamma, rtol=2 * oustaloup_ripple(gamma, band, N))


def test_refined_oustaloup_has_a_zero_at_the_origin():
    R = oustaloup_refined(0.6, (1e-2, 1e3), 3)
    assert np.min(np.abs(R.zeros)) == 0.0
    ctrl = Controller([[-2.0]], [[3.0]], [[0.5]], [[-1.0]])
    real = realize(ctrl, "oustaloup-refined", 0.6, (1e-2, 1e3), 3)
    K0 = ctrl.D_C - ctrl.C_C @ np.linalg.solve(ctrl.A_C, ctrl.B_C)  # K(0)
    assert np.allclose(control.dcgain(real.system), K0, rtol=1e-10, atol=0)


# ------------------------------------------------------------------------ realisations


@pytest.mark.parametrize("method", ["oustaloup", "oustaloup-refined", "matsuda"])
@pytest.mark.parametrize("alpha", [0.75, 1.4])
def test_realisation_is_the_lft(method, alpha):
    real = realize(MIMO, method, alpha, (1e-2, 1e3), 2)
    F = integrator_approximation(alpha, method, (1e-2, 1e3), 2)
    w = np.logspace(-3, 4, 57)
    Fw = F(1j * w)
    ref = MIMO.C_C @ np.linalg.solve((1 / Fw)[:, None, None] * np.eye(2) - MIMO.A_C,
                                     np.broadcast_to(MIMO.B_C, (w.size, 2, 2))) + MIMO.D_C
    assert np.max(np.abs(real.response(w) - ref)) < 1e-9 * np.max(np.abs(ref))
    assert real.states == 2 * F.states
    # the state map recovers x_c = F v, v = A_C x_c + B_C y, as a transfer from y
    Cz, Dz = real.state_map
    sysz = control.ss(real.system.A, real.system.B, Cz, Dz)
    Xc = np.moveaxis(sysz(1j * w, squeeze=False), -1, 0)
    ref_x = np.linalg.solve((1 / Fw)[:, None, None] * np.eye(2) - MIMO.A_C,
                            np.broadcast_to(MIMO.B_C, (w.size, 2, 2)))
    assert np.max(np.abs(Xc - ref_x)) < 1e-9 * np.max(np.abs(ref_x))


def test_integer_order_realisation_is_exact():
    real = realize(MIMO, "oustaloup", 1.0)
    assert real.states == 2 and real.error.gain_db < 1e-12 and real.error.phase_deg < 1e-12
    assert np.allclose(real.system.A, MIMO.A_C) and np.allclose(real.system.D, MIMO.D_C)


def test_reported_error_is_the_error_on_the_band():
    real = realize(MIMO, "matsuda", 0.75, (1e-1, 1e2), 1)
    w = np.logspace(-1, 2, 151)  # the report's grid: 50 points per decade
    gain, phase = real.frequency_error(w)
    assert real.error.gain_db == pytest.approx(np.max(np.abs(gain)), rel=1e-12)
    assert real.error.phase_deg == pytest.approx(np.max(np.abs(phase)), rel=1e-12)
    better = realize(MIMO, "matsuda", 0.75, (1e-1, 1e2), 4)
    assert better.error.phase_deg < real.error.phase_deg / 10


def test_static_controller_needs_no_states():
    real = realize(Controller.static([[2.0, -1.0]]), "oustaloup", 0.7)
    assert real.states == 0 and real.error.gain_db == 0.0
    assert np.array_equal(real.system.D, [[2.0, -1.0]])


def test_bad_arguments():
    ctrl = Controller([[-2.0]], [[3.0]], [[0.5]], [[-1.0]])
    for kwargs in ({"band": (10.0, 1.0)}, {"band": (0.0, 1.0)}, {"order": -1},
                   {"method": "pade"}, {"alpha": 2.5}, {"alpha": None}):
        args = {"method": "oustaloup", "alpha": 0.7, **kwargs}
        with pytest.raises(ValueError):
            realize(ctrl, **args)
    with pytest.raises(ValueError, match="dt"):
        realize(ctrl, "grunwald-letnikov", 0.7)
    with pytest.raises(ValueError, match="grunwald-letnikov"):
        realize(ctrl, "oustaloup", 0.7, dt=0.1)


# -------------------------------------------------------------------- Grünwald-Letnikov


def gl_recursion(ctrl: Controller, alpha: float, h: float, L: int, y: np.ndarray) -> np.ndarray:
    """u_k from x_k = M (h^α B_C y_k − Σ_{j=1}^{L} w_j x_{k−j}), written out plainly."""
    w = [1.0]
    for j in range(1, L + 1):
        w.append(w[-1] * (1 - (alpha + 1) / j))
    M = np.linalg.inv(np.eye(ctrl.order) - h**alpha * ctrl.A_C)
    xs, us = [], []
    for k in range(len(y)):
        r = h**alpha * ctrl.B_C @ y[k]
        for j in range(1, min(L, k) + 1):
            r = r - w[j] * xs[k - j]
        xs.append(M @ r)
        us.append(ctrl.C_C @ xs[-1] + ctrl.D_C @ y[k])
    return np.array(us)


def test_gl_state_space_is_the_recursion():
    real = grunwald_letnikov(MIMO, 0.8, 0.05, memory_steps=30)
    assert real.states == 60 and real.memory == pytest.approx(1.5)
    rng = np.random.default_rng(2)
    y = rng.normal(size=(120, 2))
    t = 0.05 * np.arange(120)
    out = control.forced_response(real.system, t, y.T).outputs.reshape(1, -1).T
    assert np.max(np.abs(out - gl_recursion(MIMO, 0.8, 0.05, 30, y))) < 1e-12
    # frequency response of the StateSpace = C_C (h^−α W(e^{jωh}) I − A_C)⁻¹ B_C + D_C
    w = np.linspace(0.1, 60.0, 40)
    H = np.moveaxis(real.system(np.exp(1j * w * 0.05), squeeze=False), -1, 0)
    assert np.max(np.abs(H - real.response(w))) < 1e-10 * np.max(np.abs(H))


def test_gl_converges_with_order_one():
    """Step response of the controller state: x_c(t) = t^α E_{α,α+1}(A_C t^α) B_C."""
    ctrl = Controller([[-1.5]], [[2.0]], [[1.0]], [[0.0]])
    alpha, T = 0.7, 2.0
    errs = []
    for N in (200, 400, 800):
        h = T / N
        u = gl_recursion(ctrl, alpha, h, N, np.ones((N + 1, 1)))[:, 0]  # full memory
        exact = T**alpha * mittag_leffler_matrix(ctrl.A_C, alpha, alpha + 1, scale=T**alpha)
        errs.append(abs(u[-1] - (exact @ ctrl.B_C)[0, 0]))
    assert 1.8 < errs[0] / errs[1] < 2.2 and 1.8 < errs[1] / errs[2] < 2.2


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")
def test_gl_c_header_runs_the_recursion(tmp_path):
    real = grunwald_letnikov(MIMO, 0.8, 0.05, memory_steps=30)
    (tmp_path / "ctrl.h").write_text(c_header(real, "kc"))
    y = np.random.default_rng(3).normal(size=(80, 2))
    (tmp_path / "y.txt").write_text("\n".join(f"{a:.17g} {b:.17g}" for a, b in y))
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "ctrl.h"\nint main(void) {\n'
        "  kc_state s; kc_init(&s); double y[2], u[1];\n"
        "  while (scanf(\"%lf %lf\", &y[0], &y[1]) == 2) {\n"
        "    kc_step(&s, y, u); printf(\"%.17g\\n\", u[0]); }\n  return 0; }\n")
    exe = tmp_path / "main"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-O1", "-o", str(exe),
                    str(tmp_path / "main.c")], check=True, capture_output=True)
    out = subprocess.run([str(exe)], input=(tmp_path / "y.txt").read_text(), check=True,
                         capture_output=True, text=True).stdout
    u = np.array([float(v) for v in out.split()])
    assert np.max(np.abs(u - gl_recursion(MIMO, 0.8, 0.05, 30, y)[:, 0])) < 1e-12


# ----------------------------------------------------------- files and the paper's loop


def test_json_round_trip(tmp_path):
    for real in (realize(MIMO, "matsuda", 0.75, (1e-2, 1e3), 2),
                 grunwald_letnikov(MIMO, 0.75, 0.01, memory_steps=40)):
        from folmi.io import write_json_atomic

        write_json_atomic(tmp_path / "r.json", real.to_dict())
        back = load_realization(tmp_path / "r.json")
        for key in ("A", "B", "C", "D"):
            assert np.array_equal(getattr(back.system, key), getattr(real.system, key))
        assert back.system.dt == real.system.dt and back.method == real.method
    with pytest.raises(InputError, match="kind"):
        realization_from_dict({"kind": "other"}, "x.json")
    bad = json.loads(json.dumps(realize(MIMO, "oustaloup", 0.75).to_dict(), default=list))
    bad["system"]["A"] = [[1.0, 2.0]]
    with pytest.raises(InputError, match="system.A: must be a square matrix"):
        realization_from_dict(bad, "x.json")


def test_example_1_realised_loop_follows_the_ideal_loop():
    """Table 1's n_c = 1 controller, Oustaloup N = 4 on (1e-2, 1e4): the mixed-order loop
    (plant α = 0.75, 9 integer-order controller states) stays within 5e-5 of the ideal
    fractional loop on [0, 10] (same scheme and grid), and the Nyquist count says the
    realised loop is stable at every vertex."""
    plant = load_plant(P1)
    ctrl = load_controller(K1_1, plant)
    real = ctrl.realize("oustaloup", alpha=plant.alpha, band=(1e-2, 1e4), order=4)
    grid = dict(t_final=10.0, steps=2000, x0=np.ones(3), method="trapezoid")
    res = simulate_closed_loop(plant, real, **grid)
    ideal = simulate_closed_loop(plant, ctrl, **grid)
    assert res.info["mixed_orders"] and res.nstates == 3 + 9
    dev = np.max(np.abs(res.states[:3] - ideal.states[:3]))
    assert dev < 5e-5
    crude = simulate_closed_loop(plant, ctrl.realize("oustaloup", alpha=0.75,
                                                     band=(1e-1, 1e1), order=1), **grid)
    assert np.max(np.abs(crude.states[:3] - ideal.states[:3])) > 10 * dev
    counts = nyquist_count(plant, real.system, "vertices")
    assert all(c.stable for c in counts) and len(counts) == plant.vertex_count


def test_cli_realize(tmp_path, capsys):
    out, hdr = tmp_path / "k.json", tmp_path / "k.h"
    code = cli.main(["realize", P1, K1_1, "--method", "matsuda", "--order", "3", "-o", str(out),
                     "--header", str(hdr), "--check", "nominal"])
    assert code == 0
    real = load_realization(out)
    ref = realize(load_controller(K1_1), "matsuda", 0.75, (1e-2, 1e4), 3)  # default band
    assert real.band == (1e-2, 1e4) and np.array_equal(real.system.A, ref.system.A)
    assert "#define FOLMI_CTRL_NX 7" in hdr.read_text()
    assert "stable at the nominal member" in capsys.readouterr().out
    code = cli.main(["realize", P1, K1_1, "--method", "grunwald-letnikov", "--dt", "0.01",
                     "--memory", "0.5", "-o", str(out)])
    assert code == 0 and load_realization(out).memory_steps == 50


@pytest.mark.parametrize("argv, message", [
    (["--method", "grunwald-letnikov"], "--dt: grunwald-letnikov needs"),
    (["--band", "1,0.5"], "--band: needs LO < HI"),
    (["--memory", "2"], "--memory: applies to grunwald-letnikov only"),
    (["--check", "corners"], "--check: expected"),
    (["--prefix", "1x"], "--prefix: must be a C identifier"),
])
def test_cli_realize_bad_input(tmp_path, capsys, argv, message):
    out = tmp_path / "k.json"
    assert cli.main(["realize", P1, K1_1, "-o", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_cli_simulate_realised_loop(tmp_path, capsys):
    real = tmp_path / "k.json"
    assert cli.main(["realize", P1, K1_1, "-o", str(real), "--check", "none"]) == 0
    csv = tmp_path / "r.csv"
    code = cli.main(["simulate", P1, K1_1, "--t-final", "5", "--steps", "1000", "--csv",
                     str(csv), "--controller-realization", str(real)])
    assert code == 0
    text = capsys.readouterr().out
    assert "max |x - x_ideal|" in text
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "x1", "x2", "x3"] and header[4] == "xr1" and len(header) == 15
    other = str(EXAMPLES / "paper-table-1-nc0.toml")
    assert cli.main(["simulate", P1, other, "--t-final", "5", "--csv", str(tmp_path / "o.csv"),
                     "--controller-realization", str(real)]) == 2
    assert "is not the controller of" in capsys.readouterr().err
    assert not (tmp_path / "o.csv").exists()


def test_plot_realized_response_deviation():
    import matplotlib

    matplotlib.use("Agg")
    from folmi.plotting import plot_realized_response

    plant = load_plant(P1)
    ctrl = load_controller(K1_1, plant)
    real = ctrl.realize("matsuda", alpha=0.75, band=(1e-2, 1e4), order=2)
    res = plot_realized_response(plant, ctrl, [real], ["matsuda"], t_final=2.0, steps=400)
    mine = simulate_closed_loop(plant, real, t_final=2.0, steps=400, x0=np.ones(3))
    ideal = simulate_closed_loop(plant, ctrl, t_final=2.0, steps=400, x0=np.ones(3),
                                 method="trapezoid")
    dev = np.max(np.abs(np.asarray(mine.states)[:3] - np.asarray(ideal.states)[:3]), axis=0)
    assert np.array_equal(res.deviations[0], dev)
