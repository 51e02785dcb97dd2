"""Design work that must not change the answer (issue 27): the vertex method's SDP passed
to Clarabel directly is the CVXPY problem; the iterative method's budget counts LMI steps,
not seconds; seed searches and one-shot attempts shared between designs give the same
result; and a decay design whose only dynamics is a decoupled pole says so (D22)."""

from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest
from conftest import EXAMPLES

import folmi
from folmi.cli import main
from folmi.models import Controller, IntervalMatrix, IntervalPlant
from folmi.synthesis import METHODS, shared_work
from folmi.synthesis.iterative import seeds
from folmi.synthesis.iterative.steps import Budget

SAMPLES = 200


def scalar(alpha: float = 0.5) -> IntervalPlant:
    """D^α x = a x + b u, y = x, a in [-2, -1], b in [0.5, 1]: the static loop a + b k."""
    return IntervalPlant(alpha, IntervalMatrix(np.array([[-2.0]]), np.array([[-1.0]])),
                         IntervalMatrix(np.array([[0.5]]), np.array([[1.0]])), np.eye(1),
                         "scalar")


def small(alpha: float) -> IntervalPlant:
    """Two states, two uncertain entries of A, one of B (8 vertices), C of full rank."""
    A0 = np.array([[0.2, 1.0], [-1.0, -0.5]])
    dA = np.array([[0.1, 0.0], [0.0, 0.2]])
    B0, dB = np.array([[0.0], [1.0]]), np.array([[0.0], [0.1]])
    return IntervalPlant(alpha, IntervalMatrix(A0 - dA, A0 + dA),
                         IntervalMatrix(B0 - dB, B0 + dB), np.eye(2), f"small-{alpha}")


# --- D22 -------------------------------------------------------------------------------------

def test_d22_a_decoupled_pole_only_pads_the_decay_and_the_static_gain_is_offered():
    """D22: design --decay 6 returned an order-1 controller whose only dynamics is a
    decoupled pole near −σ.  The static gain k = D_C is the same loop without that mode;
    on the scalar plant its decay 6 is certified exactly when max(a + b k) = −1 + k/2 < −6,
    i.e. k < −10 (analytic), which is what folmi must find and say."""
    r = folmi.design(scalar(), 1, method="vertex", decay=6.0, samples=SAMPLES)
    c, red = r.controller, r.reduced_controller
    assert r.verdict == "certified" and r.spec["decay"]["met"]
    assert np.allclose(c.B_C, 0, atol=1e-12) and np.allclose(c.C_C, 0, atol=1e-12)
    assert red is not None and red.order == 0 and np.array_equal(red.D_C, c.D_C)
    k = float(red.D_C[0, 0])
    assert k < -10  # so the static loop meets the decay on the whole box
    assert r.details["reduced_spec_met"] is True
    assert r.details["state_pads_decay"] is True
    pole = r.details["decoupled_poles"]
    assert pole == [[pytest.approx(float(c.A_C[0, 0]), abs=0), 0.0]] and pole[0][0] <= -6.0
    assert any("only pads the decay" in w and "prefer it" in w for w in r.warnings)
    again = folmi.verify(scalar(), red, decay=6.0, samples=SAMPLES)
    assert again.verdict == "certified"


def test_d22_cli_prints_and_writes_the_note(tmp_path, capsys):
    p, out = tmp_path / "p.toml", tmp_path / "o.json"
    p.write_text('alpha = 0.5\nC = [[1.0]]\n[A]\nlower = [[-2.0]]\nupper = [[-1.0]]\n'
                 '[B]\nlower = [[0.5]]\nupper = [[1.0]]\n')
    code = main(["design", str(p), "--order", "1", "--decay", "6", "--method", "vertex",
                 "--samples", str(SAMPLES), "--quiet", "--json", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "only pads the decay" in text
    assert "reduced: an equivalent controller of order 0" in text and "prefer it" in text
    doc = json.loads(out.read_text())
    jsonschema.validate(doc, folmi.json_schema("design"))
    d = doc["design"]
    assert d["reduced_order"] == 0 and d["state_pads_decay"] is True
    assert d["reduced_spec_met"] is True and len(d["decoupled_poles"]) == 1


def test_d22_no_note_without_a_decay():
    """Without --decay nothing is padded: the not-minimal note stays, the decay note not."""
    r = folmi.design(scalar(), 1, method="vertex", samples=SAMPLES)
    assert r.reduced_controller is not None
    assert "state_pads_decay" not in r.details and "reduced_spec_met" not in r.details
    assert not any("pads the decay" in w for w in r.warnings)


# --- the vertex method's direct Clarabel path ------------------------------------------------

def _objective(r) -> float:
    """Σ tr(real form of P_S, P_C) + ‖T‖_F at the returned point (the method's objective)."""
    v = r.values
    tr = sum((2.0 if np.iscomplexobj(v[k]) else 1.0) * float(np.trace(np.real(v[k])))
             for k in ("P_S", "P_C") if k in v)
    T = v["T4"] if "T1" not in v else np.block([[v["T4"], v["T3"]], [v["T2"], v["T1"]]])
    return tr + float(np.linalg.norm(T))


@pytest.mark.parametrize("alpha, order, extra", [(0.7, 1, {}), (1.3, 1, {}),
                                                  (0.7, 0, {"exact": True}),
                                                  (1.3, 1, {"gain_bound": 20.0}),
                                                  (0.7, 1, {"stability_margin": 0.1})])
def test_vertex_direct_path_solves_the_cvxpy_problem(alpha, order, extra):
    """The same SDP two ways: the optimal values agree to the solvers' accuracy, the LMI
    holds at both points (numpy re-check) and the direct point is feasible for the CVXPY
    problem it returns."""
    p = small(alpha)
    a = METHODS["vertex"](p, order, direct=False, **extra)
    b = METHODS["vertex"](p, order, **extra)
    assert a.details["formulation"] == "cvxpy" and b.details["formulation"] == "clarabel-direct"
    assert a.status == b.status == "feasible"
    assert a.lmi_residual < 0 and b.lmi_residual < 0
    assert _objective(b) == pytest.approx(_objective(a), rel=1e-5)
    for con in b.problem.constraints:  # the values are in the CVXPY variables
        assert np.max(con.violation()) <= 1e-6 * max(1.0, _objective(b))


def test_vertex_direct_path_reports_infeasibility():
    """C Q_S = N C with C = [1 0 -1] (Example 2): exact recovery is infeasible either way."""
    p = folmi.load_plant(EXAMPLES / "paper-example-2.toml")
    a = METHODS["vertex"](p, 0, exact=True, direct=False)
    b = METHODS["vertex"](p, 0, exact=True)
    assert a.status == b.status == "infeasible" and b.controller is None


# --- budgets in steps, shared work -----------------------------------------------------------

def test_budget_counts_steps_and_ignores_the_clock():
    b = Budget(3)
    assert not b.exhausted
    for _ in range(3):
        b.spend()
    assert b.exhausted and b.out_of_steps and "max_steps = 3" in b.reason()
    assert Budget(10, deadline=0.0).exhausted and not Budget(10, deadline=0.0).out_of_steps


def test_iterative_result_depends_on_steps_not_on_time(monkeypatch):
    """The same design twice, the second time with a clock that jumps an hour per reading:
    without a time_limit the controller is the same, and the step budget is what ended it."""
    p = small(1.3)
    kw = dict(samples=SAMPLES, max_steps=6, search=False, homotopy=False, one_shot=())
    r1 = METHODS["iterative"](p, 1, **kw)
    t = [0.0]

    def clock():
        t[0] += 3600.0
        return t[0]

    import folmi.synthesis.iterative.steps as steps

    monkeypatch.setattr(steps.time, "perf_counter", clock)
    r2 = METHODS["iterative"](p, 1, **kw)
    assert np.array_equal(r1.controller.matrix(), r2.controller.matrix())
    assert r1.details["steps"] == r2.details["steps"] <= 6 + 3  # 3 steps an iteration at most
    assert r1.details["max_steps"] == 6


def test_seed_search_is_remembered_by_its_inputs():
    p = small(0.7)
    seeds._SEARCHES.clear()
    c1, f1 = seeds.seed_search(p, 1, 100.0, [], 1, 0, 64)
    assert len(seeds._SEARCHES) == 2  # the order-1 search and the order-0 one it starts from
    c2, f2 = seeds.seed_search(p, 1, 100.0, [], 1, 0, 64)
    assert f1 == f2 and np.array_equal(c1.matrix(), c2.matrix()) and c1 is not c2
    c3, _ = seeds.seed_search(p, 1, 100.0, [], 1, 1, 64)  # another seed: another search
    assert len(seeds._SEARCHES) == 3 + 1  # its order-0 search too
    seeds._SEARCHES.clear()
    c4, f4 = seeds.seed_search(p, 1, 100.0, [], 1, 0, 64)  # recomputed: the same answer
    assert f4 == f1 and np.array_equal(c4.matrix(), c1.matrix())


def test_shared_work_computes_a_repeated_design_once(monkeypatch):
    """Inside shared_work(), auto's paper attempt is the paper design made before it (one
    LMI solve, one verification), and the results equal those computed separately."""
    p = small(0.7)
    calls = {"paper": 0}
    paper = METHODS["paper"]

    def counted(*a, **k):
        calls["paper"] += 1
        return paper(*a, **k)

    monkeypatch.setitem(METHODS, "paper", counted)
    alone = folmi.design(p, 0, method="auto", samples=SAMPLES)
    calls["paper"] = 0
    with shared_work():
        first = folmi.design(p, 0, method="paper", samples=SAMPLES)
        both = folmi.design(p, 0, method="auto", samples=SAMPLES)
    assert calls["paper"] == 1
    assert np.array_equal(both.controller.matrix(), alone.controller.matrix())
    assert both.verification.worst_margin == alone.verification.worst_margin
    assert first.method == "paper" and both.method == "auto"  # copies, not one object
    assert isinstance(first.controller, Controller)
