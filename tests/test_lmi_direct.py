"""The common-Lyapunov LMI passed to Clarabel directly gives the CVXPY formulation's point."""

from __future__ import annotations

import numpy as np
import pytest

from folmi.certificates import _common_lyapunov
from folmi.lmi.check import recheck


def _stack(seed: int, N: int, K: int, shift: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    A0 = rng.normal(size=(N, N)) - shift * np.eye(N)
    return A0 + 0.2 * rng.normal(size=(K, N, N))


@pytest.mark.parametrize("alpha", [0.6, 1.0, 1.4])
@pytest.mark.parametrize("seed", [0, 1])
def test_direct_path_equals_the_cvxpy_formulation(alpha, seed):
    for shift in (3.0, 0.3):  # a comfortably certifiable stack, and a tight or infeasible one
        As = _stack(seed, 3, 6, shift)
        Xd, sd = _common_lyapunov(As, alpha, "CLARABEL", direct=True)
        Xc, sc = _common_lyapunov(As, alpha, "CLARABEL", direct=False)
        rd, rc = recheck(As, Xd, alpha), recheck(As, Xc, alpha)
        assert rd.holds == rc.holds, (shift, sd, sc)
        if rc.holds:  # the same optimum t = −max eig (to the solvers' accuracy)
            assert abs(rd.max_eig - rc.max_eig) <= 1e-5 * max(1.0, abs(rc.max_eig))
            assert np.isclose(np.trace(Xd).real, 3.0, rtol=1e-6)
