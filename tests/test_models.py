"""Interval matrices, interval plants, controllers and the closed loop of eq. (19)-(20)."""

import numpy as np
import pytest

from folmi import Controller, IntervalMatrix, IntervalPlant, closed_loop, closed_loop_batch
from folmi.models import sign_patterns

LO = np.array([[2.0, -8.0, 1.0], [9.0, 6.0, 1.0], [1.0, 2.0, -1.0]])
HI = np.array([[2.5, -7.0, 1.5], [9.5, 6.5, 1.5], [1.5, 2.5, -0.5]])


def example1_plant() -> IntervalPlant:
    B = IntervalMatrix([[1.0], [-1.0], [0.0]], [[1.5], [-0.6], [0.0]])
    return IntervalPlant(0.75, IntervalMatrix(LO, HI), B, [[1.0, 0.0, 1.0]])


# ---------------------------------------------------------------- IntervalMatrix


def test_midpoint_and_radius():
    X = IntervalMatrix(LO, HI)
    np.testing.assert_allclose(X.midpoint, [[2.25, -7.5, 1.25], [9.25, 6.25, 1.25],
                                            [1.25, 2.25, -0.75]])
    np.testing.assert_allclose(X.radius, [[0.25, 0.5, 0.25]] + [[0.25, 0.25, 0.25]] * 2)
    np.testing.assert_allclose(X.midpoint - X.radius, LO)
    np.testing.assert_allclose(X.midpoint + X.radius, HI)


def test_contains():
    X = IntervalMatrix(LO, HI)
    assert X.contains(LO) and X.contains(HI) and X.contains(X.midpoint)
    Y = X.midpoint.copy()
    Y[1, 2] = HI[1, 2] + 1e-6
    assert not X.contains(Y)
    Y[1, 2] = LO[1, 2] - 1e-6
    assert not X.contains(Y)
    assert not X.contains(np.zeros((3, 2)))  # wrong shape


def test_rejects_lower_above_upper_and_bad_shapes():
    with pytest.raises(ValueError, match="lower > upper"):
        IntervalMatrix([[1.0, 2.0]], [[1.0, 1.5]])
    with pytest.raises(ValueError, match="shape"):
        IntervalMatrix([[1.0, 2.0]], [[1.0], [2.0]])
    with pytest.raises(ValueError, match="non-finite"):
        IntervalMatrix([[np.nan]], [[1.0]])
    with pytest.raises(ValueError, match="2-D"):
        IntervalMatrix([1.0, 2.0], [1.0, 2.0])


@pytest.mark.parametrize("k", [0, 1, 3, 5])
def test_vertices_count_membership_distinct(k):
    rng = np.random.default_rng(k)
    lo = rng.normal(size=(2, 3))
    rad = np.zeros(6)
    rad[:k] = rng.uniform(0.1, 1.0, size=k)
    rad = rng.permutation(rad).reshape(2, 3)
    X = IntervalMatrix(lo, lo + 2 * rad)
    V = X.vertices()
    assert V.shape == (2**k, 2, 3)
    assert all(X.contains(v) for v in V)
    assert len({v.tobytes() for v in V}) == 2**k
    # a vertex has every uncertain entry at one of its bounds, certain entries untouched
    at_bound = np.isclose(V, X.lower) | np.isclose(V, X.upper)
    assert at_bound.all()
    np.testing.assert_array_equal(V[:, rad == 0], np.broadcast_to(lo[rad == 0], (2**k, 6 - k)))


def test_sign_patterns():
    S = sign_patterns(3)
    assert S.shape == (8, 3)
    assert set(np.unique(S)) == {-1.0, 1.0}
    assert len({tuple(r) for r in S}) == 8
    assert sign_patterns(0).shape == (1, 0)


def test_sampling_seeded_reproducible_and_inside():
    X = IntervalMatrix(LO, HI)
    a, b = X.sample(500, seed=7), X.sample(500, seed=7)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, X.sample(500, seed=8))
    assert a.shape == (500, 3, 3)
    assert all(X.contains(s) for s in a)
    # uniform: the sample mean is near the midpoint, spread covers most of the box
    np.testing.assert_allclose(a.mean(axis=0), X.midpoint, atol=0.1)
    assert np.all(a.max(axis=0) - a.min(axis=0) > 1.8 * X.radius)


def test_certain_interval():
    X = IntervalMatrix.certain([[1.0, 2.0]])
    assert X.is_certain and X.uncertain_indices.shape == (0, 2)
    np.testing.assert_array_equal(X.vertices(), [[[1.0, 2.0]]])
    np.testing.assert_array_equal(X.sample(3), np.tile([[1.0, 2.0]], (3, 1, 1)))


# ---------------------------------------------------------------- IntervalPlant


def test_plant_sizes_and_vertices():
    p = example1_plant()
    assert (p.n, p.l, p.m) == (3, 1, 1)
    assert p.uncertain_entries == 11 and p.vertex_count == 2048
    Av, Bv = p.vertices()
    assert Av.shape == (2048, 3, 3) and Bv.shape == (2048, 3, 1)
    assert all(p.contains(a, b) for a, b in zip(Av, Bv, strict=True))
    joint = {a.tobytes() + b.tobytes() for a, b in zip(Av, Bv, strict=True)}
    assert len(joint) == 2048
    for i in (0, 1, 777, 2047):
        a, b = p.vertex(i)
        np.testing.assert_array_equal(a, Av[i])
        np.testing.assert_array_equal(b, Bv[i])
    with pytest.raises(IndexError):
        p.vertex(2048)
    A0, B0 = p.nominal()
    np.testing.assert_allclose(A0, (LO + HI) / 2)
    np.testing.assert_allclose(B0, [[1.25], [-0.8], [0.0]])


def test_plant_sampling_reproducible():
    p = example1_plant()
    A1, B1 = p.sample(100, seed=3)
    A2, B2 = p.sample(100, seed=3)
    np.testing.assert_array_equal(A1, A2)
    np.testing.assert_array_equal(B1, B2)
    assert all(p.contains(a, b) for a, b in zip(A1, B1, strict=True))
    assert np.all(B1[:, 2, 0] == 0.0)  # certain entry stays put


@pytest.mark.parametrize("alpha", [0.0, 2.0, -0.5, 2.5, float("nan"), float("inf")])
def test_plant_rejects_alpha(alpha):
    with pytest.raises(ValueError, match="alpha"):
        IntervalPlant(alpha, IntervalMatrix(LO, HI), IntervalMatrix.certain(np.ones((3, 1))),
                      np.ones((1, 3)))


def test_plant_rejects_shapes():
    A = IntervalMatrix(LO, HI)
    with pytest.raises(ValueError, match="square"):
        IntervalPlant(1.0, IntervalMatrix.certain(np.ones((3, 2))),
                      IntervalMatrix.certain(np.ones((3, 1))), np.ones((1, 2)))
    with pytest.raises(ValueError, match="rows"):
        IntervalPlant(1.0, A, IntervalMatrix.certain(np.ones((2, 1))), np.ones((1, 3)))
    with pytest.raises(ValueError, match="columns"):
        IntervalPlant(1.0, A, IntervalMatrix.certain(np.ones((3, 1))), np.ones((1, 2)))


# ---------------------------------------------------------------- Controller


def test_static_controller():
    c = Controller.static([[-24.86]])
    assert c.order == 0 and c.inputs == 1 and c.outputs == 1
    assert c.A_C.shape == (0, 0) and c.B_C.shape == (0, 1) and c.C_C.shape == (1, 0)
    assert Controller(None, None, None, [[1.0, 2.0]]).order == 0
    c2 = Controller.static(np.ones((2, 3)))
    assert (c2.outputs, c2.inputs) == (2, 3)
    assert c2.B_C.shape == (0, 3) and c2.C_C.shape == (2, 0)


def test_dynamic_controller_and_shape_errors():
    c = Controller([[-5.55]], [[-0.43]], [[-1.25]], [[-26.55]])
    assert c.order == 1
    d = c.to_dict()
    assert d["order"] == 1 and d["A_C"] == [[-5.55]] and d["D_C"] == [[-26.55]]
    with pytest.raises(ValueError, match="A_C must be square"):
        Controller(np.ones((2, 1)), np.ones((2, 1)), np.ones((1, 2)), [[1.0]])
    with pytest.raises(ValueError, match="B_C"):
        Controller(np.eye(2), np.ones((1, 1)), np.ones((1, 2)), [[1.0]])
    with pytest.raises(ValueError, match="C_C"):
        Controller(np.eye(2), np.ones((2, 1)), np.ones((2, 2)), [[1.0]])
    with pytest.raises(ValueError, match="non-finite"):
        Controller(np.eye(1), [[np.inf]], [[1.0]], [[1.0]])


def test_check_fits():
    p = example1_plant()
    Controller.static([[1.0]]).check_fits(p)
    with pytest.raises(ValueError, match="D_C"):
        Controller.static([[1.0, 2.0]]).check_fits(p)
    with pytest.raises(ValueError, match="D_C"):
        Controller.static([[1.0], [2.0]]).check_fits(p)


# ---------------------------------------------------------------- closed loop


def explicit_closed_loop(A, B, C, c: Controller) -> np.ndarray:
    """eq. (20), written block by block."""
    if c.order == 0:
        return A + B @ c.D_C @ C
    return np.block([[A + B @ c.D_C @ C, B @ c.C_C], [c.B_C @ C, c.A_C]])


def random_controller(rng, nc, l, m) -> Controller:
    if nc == 0:
        return Controller.static(rng.normal(size=(l, m)))
    return Controller(rng.normal(size=(nc, nc)), rng.normal(size=(nc, m)),
                      rng.normal(size=(l, nc)), rng.normal(size=(l, m)))


@pytest.mark.parametrize("n,l,m,nc", [(3, 1, 1, 0), (3, 1, 1, 1), (3, 2, 2, 3), (1, 1, 2, 2),
                                      (4, 3, 1, 2)])
def test_closed_loop_matches_eq20(n, l, m, nc):
    rng = np.random.default_rng(100 * n + 10 * l + m + nc)
    A, B, C = rng.normal(size=(n, n)), rng.normal(size=(n, l)), rng.normal(size=(m, n))
    c = random_controller(rng, nc, l, m)
    Acl = closed_loop(A, B, C, c)
    assert Acl.shape == (n + nc, n + nc)
    np.testing.assert_allclose(Acl, explicit_closed_loop(A, B, C, c), rtol=1e-13, atol=1e-13)


def test_closed_loop_paper_table1_nc1_nominal():
    p = example1_plant()
    c = Controller([[-5.55]], [[-0.43]], [[-1.25]], [[-26.55]])
    A0, B0 = p.nominal()
    Acl = closed_loop(A0, B0, p.C, c)
    # first column of A0 + B0 D_C C gets B0 * D_C * C[0, 0]
    np.testing.assert_allclose(Acl[0, 0], 2.25 + 1.25 * -26.55)
    np.testing.assert_allclose(Acl[:3, 3], (B0 * -1.25).ravel())
    np.testing.assert_allclose(Acl[3, :3], [-0.43, 0.0, -0.43])
    assert Acl[3, 3] == -5.55


@pytest.mark.parametrize("nc", [0, 2])
def test_closed_loop_batch_equals_loop(nc):
    rng = np.random.default_rng(nc)
    n, l, m = 3, 2, 2
    As, Bs = rng.normal(size=(50, n, n)), rng.normal(size=(50, n, l))
    C = rng.normal(size=(m, n))
    c = random_controller(rng, nc, l, m)
    batch = closed_loop_batch(As, Bs, C, c)
    loop = np.stack([closed_loop(a, b, C, c) for a, b in zip(As, Bs, strict=True)])
    np.testing.assert_allclose(batch, loop, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(batch[17], explicit_closed_loop(As[17], Bs[17], C, c),
                               rtol=1e-13, atol=1e-13)
