"""Local search from a start, and continuation in the interval radii when it stalls."""

from __future__ import annotations

import numpy as np

from ...defaults import CERTIFY_T
from ...uncertainty import scale_box
from .seeds import seed_search
from .steps import Budget, Problem

__all__ = ["local_search", "homotopy"]



def local_search(prob: Problem, K, X, t, bound, reg, step, max_iter, stall, say,
                  warnings_: list[str]):
    """Steps from (K, X) with value t until t > CERTIFY_T, a stall, max_iter or the end of
    the problem's budget (:class:`~.steps.Budget`).

    Returns ((t, K, X) best, history, iterations, last solver status).
    """
    best = (t, K, X) if X is not None else (-np.inf, K, None)
    history: list[dict] = [{"iteration": 0, "t": t}]
    it, flat, status = 0, 0, ""
    while X is not None and t <= CERTIFY_T and it < max_iter:
        if prob.budget.exhausted:
            if prob.budget.reason() not in warnings_:
                warnings_.append(prob.budget.reason())
            break
        it += 1
        tries = []
        if step in ("alternate", "auto") or prob.mode != "vertex":
            Kn, _, status = prob.k_step(X, K, bound, reg)
            if Kn is not None:
                Xn, _, tn, status = prob.p_step(Kn)
                if Xn is not None:
                    tries.append((tn, Kn, Xn, "K then P"))
        small = not tries or tries[0][0] - t < 1e-3 * max(1.0, abs(t))
        if prob.mode == "vertex" and (step == "joint" or (step == "auto" and small)):
            Kn, Xn, tn, status = prob.joint_step(K, X, bound)
            if Xn is not None:
                tries.append((tn, Kn, Xn, "joint"))
        if not tries:
            break
        tn, Kn, Xn, kind = max(tries, key=lambda x: x[0])
        history.append({"iteration": it, "t": tn, "step": kind})
        say(f"iterative: iteration {it} ({kind}), t = {tn:.3e}")
        flat = flat + 1 if tn - t < 1e-4 * max(1.0, abs(t)) else 0
        if tn > best[0]:
            best = (tn, Kn, Xn)
        K, X, t = Kn, Xn, tn
        if flat >= stall:
            break
    return best, history, it, status


def homotopy(dp, order, solver, vertex_limit, bound, reg, step, stall, budget: Budget, say,
              seed, restarts, starts, warnings_):
    """Certify the box shrunk to ρ = 1/2 (or else ρ = 0), then raise ρ to 1 with an
    adaptive increment, each level starting from the last certified controller.

    Returns ((t, K, X) on the full plant, history, iterations) or None.
    """
    total, history = 0, []

    def attempt(level: float, K: np.ndarray):
        nonlocal total
        prob = Problem(scale_box(dp, level), order, vertex_limit, solver, budget)
        X, _, t, _ = prob.p_step(K)
        best, hist, it, _ = local_search(prob, K, X, t, bound, reg, step, 15, stall,
                                          lambda _m: None, [])
        total += it
        history.extend(dict(h, rho=level) for h in hist)
        ok = best[0] > CERTIFY_T
        say(f"iterative: radius x{level:.3f}: {'certified' if ok else 'not certified'} "
            f"(t = {best[0]:.3e})")
        return ok, best

    rho = None
    for start_level in (0.5, 0.0):
        c0, _ = seed_search(scale_box(dp, start_level), order, bound, starts, restarts, seed,
                            vertex_limit)
        ok, best = attempt(start_level, c0.matrix())
        if ok:
            rho, K = start_level, best[1]
            break
        if budget.exhausted:
            return None
    if rho is None:
        return None
    inc = 0.25
    while not budget.exhausted and inc >= 1e-2:
        level = min(1.0, rho + inc)
        ok, best = attempt(level, K)
        if ok:
            rho, K = level, best[1]
            if rho >= 1.0:
                return best, history, total
            inc = min(1.5 * inc, 1.0 - rho)
        else:
            inc /= 2
    warnings_.append(f"radius continuation stopped at {rho:.3f} x the interval radii")
    return None
