"""The paper's synthesis (Theorems 1, 2, Corollary 1): known answers and block layout."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from conftest import EXAMPLES as EX
from conftest import paper_plant as example

import folmi
from folmi.cli import main
from folmi.models import Controller, IntervalMatrix, IntervalPlant
from folmi.synthesis.paper import PaperLMI, design_paper


def scalar_plant(alpha: float) -> IntervalPlant:
    # D^α x = a x + b u, y = x, a in [1, 2], b in [0.5, 1]: robust iff k < -4
    return IntervalPlant(alpha, IntervalMatrix([[1.0]], [[2.0]]),
                         IntervalMatrix([[0.5]], [[1.0]]), [[1.0]])


def random_plant(rng, n=3, l=2, m=2, alpha=0.6) -> IntervalPlant:
    A0 = rng.normal(size=(n, n))
    B0 = rng.normal(size=(n, l))
    rA = rng.uniform(0, 0.3, size=(n, n)) * (rng.uniform(size=(n, n)) < 0.7)
    rB = rng.uniform(0, 0.3, size=(n, l)) * (rng.uniform(size=(n, l)) < 0.7)
    return IntervalPlant(alpha, IntervalMatrix(A0 - rA, A0 + rA),
                         IntervalMatrix(B0 - rB, B0 + rB), rng.normal(size=(m, n)))


# --- the paper's two examples ---------------------------------------------------------

@pytest.mark.parametrize("order", [0, 1, 2, 3])
def test_example_1_theorem_1(order):
    r = folmi.design(example(1), order, method="paper", samples=2000)
    assert r.status == "feasible" and r.lmi_residual < 0
    assert r.controller.order == order
    # C = [1 0 1] lacks full column rank: the recovery is not exact ...
    assert r.recovery_residual > 1.0
    assert any("full column rank" in w for w in r.warnings)
    # ... and yet the recovered controller is certified on the whole box (measured)
    assert r.verdict == "certified"
    assert r.verification.certificate.max_eig < 0


@pytest.mark.parametrize("order", [0, 1, 2, 3])
def test_example_2_theorem_2(order):
    r = folmi.design(example(2), order, method="paper", samples=2000)
    assert r.status == "feasible" and r.lmi_residual < 0
    # the LMI holds, but the recovered controller does not stabilise the family (measured):
    # a member of the box keeps an eigenvalue with |arg| <= απ/2
    assert r.verdict == "violated"
    ce = r.verification.counterexample
    plant = example(2)
    assert plant.contains(np.array(ce["A"]), np.array(ce["B"]))
    Acl = folmi.closed_loop(np.array(ce["A"]), np.array(ce["B"]), plant.C, r.controller)
    assert folmi.matignon_margin(Acl, plant.alpha) < 0


# --- analytic scalar plant --------------------------------------------------------------

@pytest.mark.parametrize("alpha", [0.5, 1.0, 1.5])
def test_scalar_plant_gain_below_minus_4(alpha):
    plant = scalar_plant(alpha)
    r = folmi.design(plant, 0, method="paper", samples=1000)
    assert r.status == "feasible"
    assert r.controller.D_C[0, 0] < -4
    assert r.recovery_residual < 1e-9  # C = I: exact recovery
    assert r.verdict == "certified"


@pytest.mark.parametrize("alpha", [0.5, 1.5])
def test_scalar_plant_threshold_is_minus_4(alpha):
    plant = scalar_plant(alpha)
    rng = np.random.default_rng(1)
    for k in rng.uniform(-8, 0, size=12):
        if abs(k + 4) < 0.05:
            continue
        v = folmi.verify(plant, Controller.static([[k]]), samples=500)
        assert v.verdict == ("certified" if k < -4 else "violated"), k


# --- recovery ----------------------------------------------------------------------------

@pytest.mark.parametrize("ex,order", [(1, 0), (1, 2), (2, 1), (2, 0)])
def test_full_column_rank_C_gives_exact_recovery(ex, order):
    p = example(ex)
    plant = IntervalPlant(p.alpha, p.A, p.B, np.eye(3))
    r = folmi.design(plant, order, method="paper", samples=1000)
    assert r.status == "feasible"
    assert r.recovery_residual < 1e-8 * max(1.0, np.abs(r.values["T4"]).max())
    assert not any("full column rank" in w for w in r.warnings)
    assert r.verdict == "certified"  # exact recovery: the LMI's certificate is the loop's


def test_C_zero_lmi_feasible_but_not_certified():
    p1 = example(1)
    plant = IntervalPlant(p1.alpha, p1.A, p1.B, np.zeros((1, 3)))
    r = folmi.design(plant, 1, method="paper", samples=1000)
    assert r.status == "feasible"  # the LMI never sees C
    assert r.verdict != "certified"
    assert r.verdict == "violated"  # D_C = B_C = 0: the unstable open loop
    assert np.allclose(r.controller.D_C, 0) and np.allclose(r.controller.B_C, 0)
    assert any("rank-deficient" in w for w in r.warnings)


# --- block layout of (22) and (32), entry by entry ---------------------------------------

def _independent_factors(X: IntervalMatrix):
    """M (rows x q) and R (q x cols) straight from eq. (6)-(9), with a loop."""
    rad = (X.upper - X.lower) / 2
    cols, rows = [], []
    for i in range(rad.shape[0]):
        for j in range(rad.shape[1]):
            if rad[i, j] > 0:
                e_i = np.zeros(rad.shape[0])
                e_i[i] = np.sqrt(rad[i, j])
                e_j = np.zeros(rad.shape[1])
                e_j[j] = np.sqrt(rad[i, j])
                cols.append(e_i)
                rows.append(e_j)
    return np.array(cols).T, np.array(rows)


def _set_random_values(lmi: PaperLMI, rng) -> dict:
    vals = {}

    def sym(n):
        S = rng.normal(size=(n, n))
        return S + S.T

    def skew(n):
        S = rng.normal(size=(n, n))
        return S - S.T

    for blk, key in ((lmi.S, "S"), (lmi.Cb, "C")):
        if blk is None:
            continue
        blk.XR.value = sym(blk.n)
        vals["X" + key] = blk.XR.value
        if blk.XI is not None:
            blk.XI.value = skew(blk.n)
            vals["Y" + key] = blk.XI.value
    for name in ("T1", "T2", "T3", "T4"):
        var = getattr(lmi, name, None)
        if var is not None:
            var.value = rng.normal(size=var.shape)
            vals[name] = var.value
    lmi.eta.value = rng.uniform(0.5, 2)
    vals["eta"] = lmi.eta.value
    return vals


@pytest.mark.parametrize("alpha", [0.4, 0.75, 1.0, 1.2, 1.8])
@pytest.mark.parametrize("order", [0, 2])
def test_lmi_layout_matches_independent_construction(alpha, order):
    rng = np.random.default_rng(int(alpha * 100) + order)
    plant = random_plant(rng, n=3, l=2, m=2, alpha=alpha)
    lmi = PaperLMI(plant, order)
    v = _set_random_values(lmi, rng)
    n, nc = 3, order
    A0, B0 = plant.A.midpoint, plant.B.midpoint
    MA, RA = _independent_factors(plant.A)
    MB, RB = _independent_factors(plant.B)
    q = MA.shape[1] + MB.shape[1]
    if alpha < 1:
        th = (1 - alpha) * np.pi / 2
        r = np.exp(1j * th)
        PS = v["XS"] + 1j * v["YS"]
        QS = np.real(r * PS + np.conj(r) * np.conj(PS))
    else:
        th = np.pi - alpha * np.pi / 2
        QS = v["XS"]
    W0 = np.zeros((n + nc, n + nc))
    W0[:n, :n] = A0 @ QS + B0 @ v["T4"]
    R = np.zeros((q, n + nc))
    R[: MA.shape[1], :n] = RA @ QS
    R[MA.shape[1]:, :n] = RB @ v["T4"]
    if nc:
        W0[:n, n:] = B0 @ v["T3"]
        W0[n:, :n] = v["T2"]
        W0[n:, n:] = v["T1"]
        R[MA.shape[1]:, n:] = RB @ v["T3"]
    M = np.zeros((n + nc, q))
    M[:n] = np.hstack([MA, MB])
    eta = v["eta"]
    Z = np.zeros
    if alpha < 1:  # eq. (22)
        expected = np.block([[W0 + W0.T + eta * M @ M.T, R.T], [R, -eta * np.eye(q)]])
    else:  # eq. (32)-(33), typos fixed
        s, c = np.sin(th), np.cos(th)
        D = s * (W0 + W0.T) + eta * M @ M.T
        K = c * (W0 - W0.T)
        N = n + nc
        expected = np.block([
            [D, K, R.T, Z((N, q))],
            [-K, D, Z((N, q)), R.T],
            [R, Z((q, N)), -eta * np.eye(q), Z((q, q))],
            [Z((q, N)), R, Z((q, q)), -eta * np.eye(q)],
        ])
    np.testing.assert_allclose(lmi.lmi.value, expected, atol=1e-12)


def test_theorem_2_at_alpha_1_is_the_lyapunov_inequality():
    rng = np.random.default_rng(7)
    plant = random_plant(rng, n=3, l=1, m=1, alpha=1.0)
    lmi = PaperLMI(plant, 1)
    _set_random_values(lmi, rng)
    L = lmi.lmi.value
    N, q = 4, lmi.q
    # θ = π/2: sin = 1, cos = 0, so (32) is two copies of [[Sym(W0) + ηMMᵀ, Rᵀ], [R, −ηI]]
    W0, R = lmi.W0.value, lmi.R.value
    single = np.block([[W0 + W0.T + lmi.eta.value * lmi.M @ lmi.M.T, R.T],
                       [R, -lmi.eta.value * np.eye(q)]])
    idx = np.r_[0:N, 2 * N:2 * N + q]
    np.testing.assert_allclose(L[np.ix_(idx, idx)], single, atol=1e-12)
    np.testing.assert_allclose(L[:N, N:2 * N], 0, atol=1e-12)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(L)),
                               np.sort(np.repeat(np.linalg.eigvalsh(single), 2)), atol=1e-9)


@pytest.mark.parametrize("reachable", [True, False])
def test_theorem_1_just_below_1_agrees_with_theorem_2_at_1(reachable):
    A = IntervalMatrix([[0.8, 0.0], [0.0, -1.2]], [[1.2, 0.0], [0.0, -0.8]])
    B = IntervalMatrix.certain([[1.0], [1.0]] if reachable else [[0.0], [1.0]])
    feas = []
    for alpha in (0.999, 1.0):
        r = design_paper(IntervalPlant(alpha, A, B, np.eye(2)), 0)
        feas.append(r.status)
    assert feas[0] == feas[1] == ("feasible" if reachable else "infeasible")


def test_corollary_1_certain_plant():
    A = np.array([[0.5, 1.0], [0.0, -1.0]])
    plant = IntervalPlant(0.8, IntervalMatrix.certain(A), IntervalMatrix.certain([[1.0], [0.5]]),
                          np.eye(2))
    lmi = PaperLMI(plant, 0)
    assert lmi.q == 0 and lmi.eta is None and lmi.lmi.shape == (2, 2)
    r = folmi.design(plant, 0, method="paper")
    assert r.status == "feasible" and r.verdict == "certified"
    plant2 = IntervalPlant(1.4, plant.A, plant.B, np.eye(2))
    assert PaperLMI(plant2, 1).lmi.shape == (6, 6)
    assert folmi.design(plant2, 1, method="paper").verdict == "certified"


# --- bad input --------------------------------------------------------------------------

@pytest.mark.parametrize("order", [-1, 1.5, "2", True])
def test_bad_order_raises(order):
    with pytest.raises(ValueError, match="order"):
        folmi.design(example(1), order)


@pytest.mark.parametrize("args", [["--order", "-1"], ["--order", "x"], ["--order", "1.5"],
                                  ["--order", "1", "--solver", "NOPE"],
                                  ["--order", "1", "--method", "nope"]])
def test_cli_design_bad_options_exit_2(args, capsys, tmp_path):
    out = tmp_path / "r.json"
    code = main(["design", str(EX / "paper-example-1.toml"), *args, "--json", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and not out.exists()
    if "NOPE" in args:
        assert "installed" in err[0] and "CLARABEL" in err[0]


def test_solver_failure_is_solver_error_exit_4(monkeypatch, capsys, tmp_path):
    def boom(self, *a, **k):
        raise cp.error.SolverError("simulated failure")

    monkeypatch.setattr(cp.Problem, "solve", boom)
    r = folmi.design(example(1), 1, method="paper")
    assert r.status == "solver_error" and r.controller is None
    out = tmp_path / "r.json"
    code = main(["design", str(EX / "paper-example-1.toml"), "--order", "1", "--method", "paper",
                 "--json", str(out)])
    assert code == 4
    import json

    assert json.loads(out.read_text())["design"]["status"] == "solver_error"


def test_cli_design_json_and_controller_file(tmp_path, capsys):
    out, ctrl = tmp_path / "d.json", tmp_path / "c.toml"
    code = main(["design", str(EX / "paper-example-1.toml"), "--order", "1", "--method", "paper",
                 "--json", str(out),
                 "--controller-out", str(ctrl), "--samples", "1000"])
    assert code == 0
    import json

    d = json.loads(out.read_text())
    assert set(d) >= {"folmi_version", "plant", "design", "controller", "verification"}
    assert set(d["design"]) >= {"method", "order", "solver", "status", "lmi_residual",
                                "recovery_residual", "seconds"}
    assert d["design"]["lmi_residual"] < 0 and d["verification"]["verdict"] == "certified"
    assert main(["verify", str(EX / "paper-example-1.toml"), str(ctrl), "--samples", "500"]) == 0
    assert main(["verify", str(EX / "paper-example-1.toml"), str(out), "--samples", "500"]) == 0
    text = capsys.readouterr().out
    assert "A_C" in text and "D_C" in text and "CERTIFIED" in text


def test_cli_design_orders_table(tmp_path, capsys):
    out = tmp_path / "d.json"
    code = main(["design", str(EX / "paper-example-2.toml"), "--orders", "0-1", "--method",
                 "paper", "--json",
                 str(out), "--samples", "500", "--controller-out", str(tmp_path / "k.toml")])
    import json

    d = json.loads(out.read_text())
    assert [x["design"]["order"] for x in d["designs"]] == [0, 1]
    assert code == 1  # both violated (measured)
    assert (tmp_path / "k-nc0.toml").exists() and (tmp_path / "k-nc1.toml").exists()


@pytest.mark.parametrize("alpha", [0.6, 1.3])
def test_compressed_R_has_the_same_gram_matrix(alpha):
    rng = np.random.default_rng(11)
    lmi = PaperLMI(random_plant(rng, n=3, l=2, m=1, alpha=alpha), 2)
    _set_random_values(lmi, rng)
    R, Rc = lmi.R.value, lmi.R_compressed.value
    assert Rc.shape[0] <= 3 + 2 < R.shape[0]
    np.testing.assert_allclose(R.T @ R, Rc.T @ Rc, atol=1e-10)


@pytest.mark.parametrize("ex", [1, 2])
@pytest.mark.parametrize("order", [0, 2])
def test_compressed_and_published_forms_agree(ex, order):
    plant = example(ex)
    full = design_paper(plant, order, compressed=False)
    small = design_paper(plant, order, compressed=True)
    assert full.status == small.status == "feasible"
    # the reported residual is always that of the published matrix (22) / (32)
    assert small.lmi_residual < 0 and small.details["solved_size"] < small.details["lmi_size"]
