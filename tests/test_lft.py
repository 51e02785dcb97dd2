"""folmi.lft: the closed loop as A0 + U diag(δ) Vᵀ, and det(λI − A_cl(δ)) =
det(λI − A0) det(I − diag(δ) M(λ))."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SMALL_CONTROLLER, SMALL_PLANT

import folmi
from folmi.lft import lft


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    d = tmp_path_factory.mktemp("lft")
    (d / "p.toml").write_text(SMALL_PLANT)
    (d / "k.toml").write_text(SMALL_CONTROLLER)
    plant = folmi.load_plant(d / "p.toml")
    return plant, folmi.load_controller(d / "k.toml", plant)


def test_members_are_the_closed_loops_of_the_plant_members(loop):
    plant, ctrl = loop
    f = lft(plant, ctrl)
    assert f.k == plant.uncertain_entries and f.A0.shape == (plant.n + ctrl.order,) * 2
    rng = np.random.default_rng(1)
    delta = rng.uniform(-1, 1, size=(50, f.k))
    delta[:4] = np.sign(delta[:4])  # vertices too
    As, Bs = plant.members_from_signs(delta)
    want = folmi.closed_loop_batch(As, Bs, plant.C, ctrl)
    np.testing.assert_allclose(f.closed_loop(delta), want, rtol=0, atol=1e-13)
    np.testing.assert_allclose(f.closed_loop(np.zeros(f.k)), f.A0, atol=0)


def test_determinant_identity(loop):
    plant, ctrl = loop
    f = lft(plant, ctrl)
    rng = np.random.default_rng(2)
    N = f.A0.shape[0]
    for _ in range(20):
        delta = rng.uniform(-1, 1, f.k)
        lam = complex(*rng.normal(size=2)) * 3
        lhs = np.linalg.det(lam * np.eye(N) - f.closed_loop(delta))
        rhs = np.linalg.det(lam * np.eye(N) - f.A0) * np.linalg.det(
            np.eye(f.k) - np.diag(delta) @ f.M(lam))
        assert abs(lhs - rhs) <= 1e-10 * max(1.0, abs(lhs))


def test_eigenvalues_of_a_member_make_i_minus_delta_m_singular(loop):
    plant, ctrl = loop
    f = lft(plant, ctrl)
    delta = np.linspace(-1, 1, f.k)
    for lam in np.linalg.eigvals(f.closed_loop(delta)):
        Mi = np.eye(f.k) - np.diag(delta) @ f.M(lam)
        assert np.linalg.svd(Mi, compute_uv=False)[-1] < 1e-9


def test_scaling_the_box_scales_u(loop):
    plant, ctrl = loop
    f, g = lft(plant, ctrl), lft(plant.scaled(2.5), ctrl)
    np.testing.assert_allclose(g.U, 2.5 * f.U, rtol=1e-15)
    np.testing.assert_allclose(g.V, f.V, rtol=0, atol=0)
    np.testing.assert_allclose(g.A0, f.A0, rtol=0, atol=1e-15)


def test_m_of_an_array_and_the_boundary(loop):
    plant, ctrl = loop
    f = lft(plant, ctrl)
    lam = f.boundary(np.array([0.5, 2.0]), -1)
    assert np.allclose(np.angle(lam), -plant.alpha * np.pi / 2)
    stacked = f.M(lam)
    assert stacked.shape == (2, f.k, f.k)
    np.testing.assert_allclose(stacked[1], f.M(lam[1]), rtol=1e-14)


def test_certain_plant_and_bad_arguments():
    plant = folmi.IntervalPlant(0.5, folmi.IntervalMatrix([[-1.0]], [[-1.0]]),
                                folmi.IntervalMatrix([[1.0]], [[1.0]]), [[1.0]])
    f = lft(plant, folmi.Controller.static([[-1.0]]))
    assert f.k == 0 and f.U.shape == (1, 0)
    np.testing.assert_allclose(f.closed_loop(np.zeros(0)), [[-2.0]])
    with pytest.raises(TypeError, match="controller"):
        lft(plant, None)
    with pytest.raises(ValueError, match="delta"):
        f.closed_loop(np.zeros(2))
