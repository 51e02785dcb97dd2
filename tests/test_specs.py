"""Design for what engineers specify: decay rate, angular margin, gain bound, objectives;
every method honours every specification, and misses are reported, never hidden."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import paper_plant

import folmi
from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.lmi import decay_rates
from folmi.synthesis import METHODS

ONE_SHOT = ("paper", "exact", "scaled", "vertex")
ALL = (*ONE_SHOT, "iterative", "auto")


def scalar(alpha: float = 0.5) -> IntervalPlant:
    """a in [1, 2], b in [0.5, 1], y = x: the loop a + b k, worst at a = 2, b = 0.5 (k < 0)."""
    return IntervalPlant(alpha, IntervalMatrix([[1.0]], [[2.0]]),
                         IntervalMatrix([[0.5]], [[1.0]]), [[1.0]])


def test_decay_rates_formula():
    """σ_max = |y| cot(απ/2) − x: λ + σ_max lies on the boundary ray."""
    lam = np.array([-1 + 2j, -3 + 0j, -0.5 - 4j])
    for alpha in (0.5, 1.0, 1.4):
        s = decay_rates(lam, alpha)
        on_ray = np.abs(np.angle(lam + s)) - alpha * np.pi / 2
        assert np.allclose(on_ray[np.abs(lam.imag) > 0], 0, atol=1e-12)
    assert decay_rates(np.array([-3 + 0j]), 1.2)[0] == 3.0


@pytest.mark.parametrize("sigma,verdict", [(0.5, "certified"), (0.99, "certified"),
                                           (1.01, "violated")])
def test_verify_decay_on_the_analytic_scalar(sigma, verdict):
    """k = −6: the slowest member is 2 − 3 = −1, so every σ < 1 is met and σ > 1 is not."""
    v = folmi.verify(scalar(), Controller.static([[-6.0]]), samples=200, decay=sigma)
    assert v.verdict == verdict and v.decay_rate == pytest.approx(1.0)


@pytest.mark.parametrize("method", ALL)
def test_every_method_honours_decay(method):
    p, sigma = scalar(1.5), 0.5
    r = folmi.design(p, 0, method=method, decay=sigma, samples=300)
    assert r.spec["decay"]["met"] and r.verdict == "certified"
    k = float(r.controller.D_C[0, 0])
    assert 2 + 0.5 * k + sigma < 0  # the exact worst member of the shifted region
    assert r.spec["decay"]["achieved"] >= sigma - 1e-9


@pytest.mark.parametrize("method", ALL)
def test_every_method_honours_the_stability_margin(method):
    """A harmonic plant with C = I (recovery exact): the margin is certified and met."""
    A = IntervalMatrix([[0.0, 1.0], [-1.0, 0.0]], [[0.0, 1.0], [1.0, 0.0]])
    p = IntervalPlant(0.9, A, IntervalMatrix([[0.0], [0.8]], [[0.0], [1.2]]), np.eye(2))
    r = folmi.design(p, 0, method=method, stability_margin=0.2, samples=300)
    assert r.spec["stability_margin"]["met"]
    assert folmi.verify(p, r.controller, stability_margin=0.2, samples=300).verdict == \
        "certified"


@pytest.mark.parametrize("method", [*ONE_SHOT, "iterative"])
def test_every_method_reports_a_missed_gain_bound(method):
    """|k| <= 3 cannot stabilise (k < −4 is needed): never a met specification."""
    r = folmi.design(scalar(), 0, method=method, gain_bound=3.0, samples=200)
    assert r.controller is None or not (r.verdict == "certified" and r.spec_met)


def test_missed_specification_is_reported_for_a_fixed_method():
    """The vertex method at δ = 0.6 on Example 1 (static gain): whatever it returns, the spec
    entry says whether δ is certified, checked independently of the method."""
    p = paper_plant(1)
    r = folmi.design(p, 0, method="vertex", stability_margin=0.6, samples=300)
    met = r.spec["stability_margin"]["met"]
    again = folmi.verify(p, r.controller, stability_margin=0.6, samples=300).verdict
    assert met == (again == "certified")
    if not met:
        assert any("stability_margin" in w for w in r.warnings)


def test_objective_decay_reaches_the_analytic_optimum():
    """With |k| <= 10 the best decay is 0.5·10 − 2 = 3 (k = −10)."""
    r = folmi.design(scalar(), 0, method="vertex", objective="decay", gain_bound=10.0,
                     samples=200, objective_budget=60)
    assert r.verdict == "certified" and r.spec_met
    assert 2.85 <= r.details["objective_result"]["value"] <= 3.0 + 1e-9


def test_objective_gain_reaches_the_analytic_optimum():
    r = folmi.design(scalar(), 0, method="vertex", objective="gain", samples=200,
                     objective_budget=60)
    assert r.verdict == "certified" and 4.0 < r.controller.gain_norm() <= 4.1


def test_objective_margin_certifies_a_wider_box():
    """b in 0.75 ± 0.25ρ must stay positive: no controller works beyond ρ = 3."""
    r = folmi.design(scalar(), 0, method="vertex", objective="margin", samples=200,
                     objective_budget=60)
    rho = r.details["certified_scale"]
    assert 1 < rho < 3
    wide = folmi.uncertainty.scale_box(scalar(), rho)
    assert folmi.verify(wide, r.controller, samples=200).verdict == "certified"


def test_minimal_controller_is_offered():
    """Example 1's paper designs at n_c >= 1 are static gains in disguise."""
    r = folmi.design(paper_plant(1), 1, method="paper", samples=300)
    assert r.reduced_controller is not None and r.reduced_controller.order == 0
    assert folmi.verify(paper_plant(1), r.reduced_controller, samples=300).verdict == \
        r.verdict
    c = Controller([[-1.0, 0.0], [0.0, -2.0]], [[1.0], [0.0]], [[1.0, 1.0]], [[0.5]])
    assert c.minimal().order == 1  # the second mode is unreachable


def test_options_are_validated():
    for bad in ({"decay": -1}, {"decay": float("nan")}, {"objective": "fast"}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            folmi.design(scalar(), 0, method="paper", **bad)
    assert set(METHODS) >= set(ALL)


def test_objectives_warn_about_unbounded_gains():
    """D10: a margin or decay objective without a gain bound says when it traded a large
    gain for the objective (and names the option), and stays quiet otherwise."""
    from folmi.synthesis.objectives import _warn_large_gain
    from folmi.synthesis.result import DesignResult

    def result(k: float) -> DesignResult:
        return DesignResult(method="vertex", order=0, status="feasible",
                            controller=folmi.Controller.static([[k]]), solver="CLARABEL")

    for objective in ("margin", "decay"):
        opts = folmi.DesignOptions(objective=objective)
        big = result(-8.5e4)
        _warn_large_gain(big, result(-3.0), opts)
        assert any("8.5e+04" in w and "gain_bound" in w for w in big.warnings), big.warnings
        for out, first, o in ((result(-25.0), result(-3.0), opts),  # below 100
                              (result(-900.0), result(-300.0), opts),  # 3x the first's
                              (result(-8.5e4), result(-3.0), opts.with_(gain_bound=1e5))):
            _warn_large_gain(out, first, o)
            assert out.warnings == []
