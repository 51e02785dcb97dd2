"""The driver of method "iterative": starts, local search, continuation, result."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from ...defaults import CERTIFY_T, KAPPA, SEARCH_BOUND
from ...lmi import check_solver, min_eig, positivity_matrix
from ...models import Controller, IntervalPlant
from ...stability import matignon_margins
from ..common import finish_controller, resolve, shifted_plant, validate_order
from ..options import ITERATIVE_STEPS, DesignOptions
from ..registry import get_method, register
from ..result import DesignResult
from .continuation import homotopy, local_search
from .seeds import default_pole, plant_scale, search_members, seed_search, surrogate
from .steps import Budget, Problem

__all__ = ["design_iterative"]


def _as_list(initial) -> list[Controller]:
    if initial is None:
        return []
    if isinstance(initial, Controller):
        return [initial]
    if not isinstance(initial, Sequence) or not all(
            c is None or isinstance(c, Controller) for c in initial):
        raise TypeError("initial must be a Controller or a sequence of Controllers")
    return [c for c in initial if c is not None]


def _worst_margin(c: Controller, members, alpha: float) -> float:
    """Smallest Matignon margin (rad) of the loop with ``c`` over the search members."""
    return float(matignon_margins(members.closed_loop(c.matrix()), alpha).min())


def _no_worse(ctrl: Controller, given: list[Controller], order: int, dp, members,
              warnings_: list[str], start_name: str) -> tuple[Controller, str]:
    """``ctrl``, or the best of the user's ``initial`` controllers (padded to ``order``) if
    its worst margin over the search members is at least as large (D11)."""
    padded = [c.padded(order, default_pole(dp)) for c in given]
    worst = [_worst_margin(c, members, dp.alpha) for c in padded]
    i = int(np.argmax(worst))
    mine = _worst_margin(ctrl, members, dp.alpha)
    if not worst[i] >= mine:
        return ctrl, start_name
    warnings_.append(f"the iterations found no controller better than the initial one (worst "
                     f"sampled margin {mine:.4g} rad against {worst[i]:.4g}): it is returned")
    return padded[i], "initial"


@register("iterative")
def design_iterative(plant: IntervalPlant, order: int, opts: DesignOptions | None = None,
                     **kwargs) -> DesignResult:
    """Alternate P-steps and K-steps from the best start (errata remedy 4).

    Options (:class:`DesignOptions`): ``initial`` controller(s) to start from (lower orders
    are padded with decoupled stable modes); ``search``: also run the Nelder–Mead seed
    search; ``one_shot``: methods whose controllers are candidate starts; ``gain_bound``
    bounds ‖K‖₂ of K = [[D_C, C_C], [B_C, A_C]] in every step (default search bound 1e4);
    ``step``: "alternate" (K-step then P-step), "joint" (convex inner approximation in
    (K, X), vertex mode) or "auto" (alternate, and joint when alternating gains little);
    ``screen``: how many of the best starts (by the Matignon surrogate) get a P-step;
    ``homotopy``: if the direct search fails, certify a shrunk box and grow the interval
    radii ρΔ to ρ = 1, re-certifying at each level (continuation); ``max_steps`` (LMI
    steps, default 300; the result depends on the inputs only), ``time_limit`` (seconds,
    none by default: a deadline makes the result depend on the machine's speed),
    ``max_iter``, ``stall``, ``restarts``, ``reg``, ``seed``.
    The loop stops at t >= 1e-4 with X ≽ I (any t > 0 certifies).
    """
    opts = resolve(opts, kwargs)
    t0 = time.perf_counter()
    order = validate_order(order)
    solver = check_solver(opts.solver)
    gain_bound, seed = opts.gain_bound, opts.seed or 0
    vertex_limit, restarts, step, reg, stall = (opts.method_vertex_limit, opts.restarts, opts.step,
                                                opts.reg, opts.stall)
    budget = Budget(opts.max_steps or ITERATIVE_STEPS,
                    t0 + opts.time_limit if opts.time_limit else float("inf"))
    dp = shifted_plant(plant, opts.stability_margin)
    bound = float(gain_bound) if gain_bound is not None else SEARCH_BOUND
    say = opts.say
    starts = _as_list(opts.initial)
    given = list(starts)
    for c in starts:
        c.check_fits(plant)
        if c.order > order:
            raise ValueError(f"initial controller has order {c.order} > requested {order}")
    warnings_: list[str] = []
    if opts.one_shot:
        sub = DesignOptions(solver=solver, stability_margin=opts.stability_margin,
                            vertex_limit=opts.vertex_limit)
        for name in opts.one_shot:
            try:
                r = get_method(name)(plant, order, sub)
            except ValueError as exc:
                warnings_.append(f"one-shot {name} skipped: {exc}")
                continue
            if r.controller is not None:
                starts.append(r.controller)
    prob = Problem(dp, order, vertex_limit, solver, budget)
    search_mem = search_members(dp, order, vertex_limit, seed)
    scale = plant_scale(dp)
    cands: list[tuple[float, str, Controller]] = []
    for i, c in enumerate(starts):
        c = c.padded(order, default_pole(dp))
        K = c.matrix()
        nK = np.linalg.norm(K, 2)
        if nK > bound:
            c = Controller.from_matrix(K * bound / nK, dp.l, dp.m)
        cands.append((surrogate(search_mem.closed_loop(c.matrix()), dp.alpha, scale),
                      f"start {i}", c))
    if opts.search:
        say(f"iterative: seed search (Nelder-Mead, order {order})")
        c, val = seed_search(dp, order, bound, [c for _, _, c in cands], restarts, seed,
                             vertex_limit, members=search_mem if order < 2 else None)
        cands.append((surrogate(search_mem.closed_loop(c.matrix()), dp.alpha, scale),
                      "seed search", c))
    if not cands:
        cands.append((np.inf, "zero", Controller.static(np.zeros((dp.l, dp.m))).padded(order)))
    cands.sort(key=lambda x: x[0])
    # P-step on the most promising starts and on every given/one-shot start (an LMI
    # design may be certifiable even if its Matignon surrogate ranks it low)
    chosen = cands[:opts.screen] + [x for x in cands[opts.screen:] if x[1] != "seed search"]
    screened = []
    for value, name, c in chosen[: opts.screen + 4]:
        Kc = c.matrix()
        Xc, _, tc, status = prob.p_step(Kc)
        say(f"iterative: {name}: surrogate {value:.3f}, P-step t = {tc:.3e}")
        screened.append((tc, value, name, Kc, Xc))
        if tc > CERTIFY_T:
            break
    t, start_value, start_name, K, X = max(screened, key=lambda x: x[0])
    say(f"iterative: start from {start_name}, mode {prob.mode}, "
        f"{time.perf_counter() - t0:.1f} s")
    best, history, it, st = local_search(prob, K, X, t, bound, reg, step, opts.max_iter, stall,
                                          say, warnings_)
    status = st or status
    route = "direct"
    if best[0] <= CERTIFY_T and opts.homotopy and not dp.is_certain and not budget.exhausted:
        say("iterative: no certificate yet; continuation in the interval radii")
        hom = homotopy(dp, order, solver, vertex_limit, bound, reg, step, stall, budget,
                        say, seed, restarts, [c for _, _, c in cands], warnings_)
        if hom is not None and hom[0][0] > best[0]:
            best, route = hom[0], "radius continuation"
            history += hom[1]
            it += hom[2]
    tbest, Kbest, Xbest = best
    if tbest <= 0:
        warnings_.append(f"no common Lyapunov matrix found (best t = {tbest:.3e}); the "
                         "returned controller is the best iterate, not certified by the LMI")
    ctrl = Controller.from_matrix(Kbest, dp.l, dp.m)
    if tbest <= CERTIFY_T and given:  # not certified: never worse than what the user gave
        ctrl, start_name = _no_worse(ctrl, given, order, dp, search_mem, warnings_, start_name)
        Kbest = ctrl.matrix()
        if start_name == "initial":
            Xbest, tbest = None, -np.inf
    result = DesignResult(
        method="iterative", order=order, status="infeasible", controller=ctrl, solver=solver,
        solver_status=status, margin=CERTIFY_T, normalisation=f"I <= X <= {KAPPA:g} I",
        objective="max t: L <= -tI at every vertex", warnings=warnings_,
    )
    if Xbest is not None:
        result.lmi_residual = -float(tbest)
        result.min_eig_P = min_eig(positivity_matrix(Xbest))
        result.values = {"X": Xbest, "K": Kbest}
        ok = result.lmi_residual < 0 and result.min_eig_P > 0
        result.status = "feasible" if ok else "infeasible"
    result.recovery_residual = 0.0  # the controller is the LMI's own variable
    finish_controller(result, opts)
    result.alpha_design = dp.alpha
    result.details.update(
        iterations=it, history=history, start=start_name, start_surrogate=float(start_value),
        route=route, mode=prob.mode, search_bound=bound, final_t=float(tbest),
        steps=budget.used, max_steps=budget.steps,
    )
    result.seconds = time.perf_counter() - t0
    return result
