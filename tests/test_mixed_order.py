"""Mixed-order (non-commensurate) simulation: one order per state block.

Known answers used: a block-diagonal system is solved exactly block by block with the
Mittag-Leffler function of each block's own order; a coupled system whose orders are
multiples of a common β (here 0.75 and 1.5 = 2 x 0.75) is the order-β system with the
chain x_2, v = D^β x_2 (zero x'(0)), whose solution is exact; the FFT Newton inversion
solves the same Toeplitz system as forward substitution; a plant with α = 1 sampled with
a zero-order hold is control.c2d(…, 'zoh') exactly, so the sampled-data scheme converges
with the trapezoid rule's order 2.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from folmi.cli.simulate import METHODS as CLI_METHODS
from folmi.models import Controller, IntervalMatrix, IntervalPlant
from folmi.simulation import METHODS, simulate, simulate_closed_loop

A_BLOCKS = np.array([[-1.0, 2.0, 0.0, 0.0], [-2.0, -1.0, 0.0, 0.0],
                     [0.0, 0.0, -2.0, 1.0], [0.0, 0.0, -1.0, -1.0]])
ORDERS = [0.8, 0.8, 1.3, 1.3]
X0 = [1.0, -1.0, 1.0, 0.5]


def test_block_diagonal_against_exact_at_1e5_steps():
    trap = simulate(A_BLOCKS, alpha=ORDERS, t_final=1.0, steps=100_000, x0=X0,
                    method="trapezoid")
    assert trap.info["mixed_orders"] and np.array_equal(trap.alpha, ORDERS)
    pick = np.concatenate([np.arange(300), np.arange(300, 100_001, 97), [100_000]])
    exact = simulate(A_BLOCKS, alpha=ORDERS, t=trap.time[pick], x0=X0)  # the first steps
    assert exact.method == "exact" and exact.info["ml_routes"] == ["eig", "eig"]
    assert np.max(np.abs(trap.states[:, pick] - exact.states)) < 1e-8


def test_exact_blocks_use_their_own_order():
    exact = simulate(A_BLOCKS, alpha=ORDERS, t_final=2.0, steps=50, x0=X0, dx0=[0, 0, 0.3, 0])
    first = simulate(A_BLOCKS[:2, :2], alpha=0.8, t_final=2.0, steps=50, x0=X0[:2])
    second = simulate(A_BLOCKS[2:, 2:], alpha=1.3, t_final=2.0, steps=50, x0=X0[2:],
                      dx0=[0.3, 0])
    assert np.array_equal(exact.states[:2], first.states)
    assert np.array_equal(exact.states[2:], second.states)


def coupled():
    A = np.array([[-1.0, 1.5, 0.5], [-1.5, -0.5, 0.3], [0.4, -0.2, -1.0]])
    return A, [0.75, 0.75, 1.5]


def test_coupled_commensurate_orders_against_exact():
    """Orders 0.75 and 1.5: the state of order 1.5 is the chain D^0.75 x3 = v,
    D^0.75 v = (A x)_3, an order-0.75 system of dimension 4 with an exact solution."""
    A, orders = coupled()
    Aexp = np.zeros((4, 4))
    Aexp[:2, :3] = A[:2]  # D^0.75 x_{1,2} = (A x)_{1,2}
    Aexp[2, 3] = 1.0  # D^0.75 x3 = v
    Aexp[3, :3] = A[2]  # D^0.75 v = (A x)_3
    x0 = [1.0, 0.5, -1.0]
    ref = simulate(Aexp, alpha=0.75, t_final=5.0, steps=10_000, x0=[*x0, 0.0], method="exact")
    assert ref.ml_route == "eig"
    errs = []
    for N in (2_500, 10_000):
        res = simulate(A, alpha=orders, t_final=5.0, steps=N, x0=x0)
        assert res.method == "trapezoid"  # not block-diagonal: no closed form
        errs.append(np.max(np.abs(res.states - ref.states[:3, :: 10_000 // N])))
    assert errs[1] < 5e-5 and errs[0] / errs[1] > 4  # order above 1 on the whole grid


def test_fft_newton_equals_forward_substitution():
    A, orders = coupled()
    B = np.array([[1.0], [0.0], [0.5]])
    kwargs = dict(alpha=orders, t_final=4.0, steps=300, x0=[1.0, 0.0, 1.0],
                  dx0=[0.0, 0.0, 0.4], u=lambda t: np.sin(3 * t))
    fast = simulate(A, B, **kwargs, method="trapezoid")
    slow = simulate(A, B, **kwargs, method="trapezoid-direct")
    assert np.max(np.abs(fast.states - slow.states)) < 1e-12


def test_single_order_vector_is_the_commensurate_path():
    A, _ = coupled()
    one = simulate(A, alpha=0.9, t_final=3.0, steps=200, x0=[1, 0, 0], method="trapezoid")
    vec = simulate(A, alpha=[0.9] * 3, t_final=3.0, steps=200, x0=[1, 0, 0],
                   method="trapezoid")
    assert np.array_equal(one.states, vec.states) and vec.info["mixed_orders"] is False


def plant_1() -> IntervalPlant:
    A = IntervalMatrix([[-1.0, 2.0], [-2.0, -1.0]], [[-0.8, 2.0], [-2.0, -1.0]])
    B = IntervalMatrix.certain([[0.0], [1.0]])
    return IntervalPlant(0.7, A, B, [[1.0, 0.0]], name="mixed")


def test_closed_loop_with_a_controller_of_another_order():
    plant = plant_1()
    ctrl = Controller([[-3.0]], [[1.0]], [[-2.0]], [[-0.5]])
    res = simulate_closed_loop(plant, ctrl, t_final=3.0, steps=400, x0=[1.0, 0.0],
                               controller_alpha=1.2, method="trapezoid")
    A0, B0 = plant.nominal()
    Acl = np.block([[A0 + B0 @ ctrl.D_C @ plant.C, B0 @ ctrl.C_C], [ctrl.B_C @ plant.C,
                                                                       ctrl.A_C]])
    ref = simulate(Acl, alpha=[0.7, 0.7, 1.2], t_final=3.0, steps=400, x0=[1.0, 0.0, 0.0],
                   method="trapezoid")
    assert np.array_equal(res.states, ref.states)
    assert np.allclose(res.inputs, (ctrl.D_C @ plant.C @ res.states[:2] +
                                    ctrl.C_C @ res.states[2:]).ravel(), atol=1e-14)


def test_sampled_data_loop_converges_to_zoh_discretisation():
    """α = 1: the held input is integrated exactly (rectangle weights), A x by the
    trapezoid rule, so the error against c2d(zoh) in closed loop is O(h²)."""
    A = np.array([[-1.0, 2.0], [-2.0, -1.0]])
    B, C = np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])
    plant = IntervalPlant(1.0, IntervalMatrix.certain(A), IntervalMatrix.certain(B), C)
    errs = []
    T = 4.0
    for N in (200, 400):
        h = T / N
        Kd = control.ss([[0.9]], [[0.1]], [[-1.0]], [[-0.5]], h)  # discrete controller
        res = simulate_closed_loop(plant, Kd, t_final=T, x0=[1.0, 0.0])
        assert res.info["controller"] == "discrete" and res.time.size == N + 1
        Pd = control.c2d(control.ss(A, B, C, 0), h, "zoh")  # exact for a held input
        x, xi = np.array([1.0, 0.0]), np.zeros(1)
        traj = [x]
        for _ in range(N):
            y = C @ x
            u = Kd.C @ xi + Kd.D @ y
            x, xi = Pd.A @ x + Pd.B @ u, Kd.A @ xi + Kd.B @ y
            traj.append(x)
        errs.append(np.max(np.abs(res.states[:2] - np.array(traj).T)))
    assert errs[1] < 1e-4 and 3.6 < errs[0] / errs[1] < 4.4


def test_methods_and_bad_input():
    assert CLI_METHODS == METHODS
    A, orders = coupled()
    with pytest.raises(ValueError, match="block-diagonal"):
        simulate(A, alpha=orders, t_final=1.0, method="exact")
    with pytest.raises(ValueError, match="one order per state"):
        simulate(A, alpha=[0.5, 0.7], t_final=1.0)
    with pytest.raises(ValueError, match="0 < alpha < 2"):
        simulate(A, alpha=[0.5, 0.7, 2.0], t_final=1.0)
    with pytest.raises(ValueError, match="state 1"):
        simulate(A, alpha=orders, t_final=1.0, dx0=[1.0, 0.0, 0.0])
    plant = plant_1()
    Kd = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1)
    with pytest.raises(ValueError, match="sampling time"):
        simulate_closed_loop(plant, Kd, t_final=1.0, steps=7)
