"""Method "auto": the methods from cheapest to most expensive, first certified controller wins.

Every attempt is verified with :func:`folmi.verify` on the plant as given (and, with
``stability_margin`` δ > 0, also on the plant with α' = α + 2δ/π, which certifies
|arg λ| > απ/2 + δ on the whole box).  One :class:`Attempt` per method goes to
``result.attempts``.  If no attempt meets the goals, the attempt with the best verdict and
worst-case margin among those within ``gain_bound`` is returned with its honest verdict
and a warning, or no controller at all (exit 4).
"""

from __future__ import annotations

import time

from ..defaults import DESIGN_BRANCH_BUDGET
from ..lmi import check_solver
from ..models import IntervalPlant
from ..stability import Verdict, Verification
from .common import gain_ok, resolve, shifted_plant, validate_order
from .options import AUTO_STEPS, DesignOptions
from .registry import METHODS, get_method, register
from .result import Attempt, DesignResult
from .shared import design_once, verify_once

__all__ = ["design_auto", "DEFAULT_SEQUENCE"]

DEFAULT_SEQUENCE = ("paper", "exact", "scaled", "vertex", "iterative")
_RANK = {Verdict.CERTIFIED: 2, Verdict.INCONCLUSIVE: 1, Verdict.VIOLATED: 0}


@register("auto")
def design_auto(plant: IntervalPlant, order: int, opts: DesignOptions | None = None,
                **kwargs) -> DesignResult:
    """Try ``methods`` in order; return the first controller certified with the goals.

    Goals: ``stability_margin`` δ (radians), ``gain_bound`` on ‖[[D_C, C_C], [B_C, A_C]]‖₂.
    ``samples``, ``seed`` and ``vertex_limit`` go to every verification; ``max_steps``
    (default :data:`~folmi.synthesis.options.AUTO_STEPS` LMI steps) bounds the iterative
    attempt, and ``time_limit`` too if given (seconds: then the result depends on timing).
    """
    opts = resolve(opts, kwargs)
    t0 = time.perf_counter()
    order = validate_order(order)
    check_solver(opts.solver)
    methods = tuple(opts.methods or DEFAULT_SEQUENCE)
    shifted = shifted_plant(plant, opts.stability_margin)  # validates δ
    unknown = [m for m in methods if m not in METHODS or m == "auto"]
    if unknown:
        raise ValueError(f"auto: unknown methods {unknown}; available: {', '.join(METHODS)}")
    vkw = {"samples": opts.samples, "seed": opts.seed, "vertex_limit": opts.vertex_limit,
           "solver": opts.solver, "budget": DESIGN_BRANCH_BUDGET}
    attempts: list[Attempt] = []
    tried: list[tuple[DesignResult, Verification | None, Verification | None]] = []
    for k, name in enumerate(methods, 1):
        ta = time.perf_counter()
        if name == "vertex" and plant.vertex_count > opts.method_vertex_limit:
            attempts.append(Attempt(name, "skipped", note=f"2^{plant.uncertain_entries} "
                                    "vertices > vertex_limit"))
            continue
        opts.say(f"auto: [{k}/{len(methods)}] trying {name} (n_c = {order}, "
                 f"{time.perf_counter() - t0:.1f} s so far)")
        initial = [r.controller for r, _, _ in tried if r.controller is not None]
        sub = opts.with_(initial=initial, one_shot=(), max_steps=opts.max_steps or AUTO_STEPS) \
            if name == "iterative" else opts
        try:
            res = design_once(name, get_method(name), plant, order, sub)
        except ValueError as exc:
            attempts.append(Attempt(name, "skipped", seconds=time.perf_counter() - ta,
                                    note=str(exc)))
            continue
        v = vm = None
        if res.controller is not None:
            v = verify_once(plant, res.controller, **vkw)
            if opts.stability_margin and v.verdict == Verdict.CERTIFIED:
                vm = verify_once(shifted, res.controller, **vkw)
        res.verification = v
        g = res.gain_norm
        ok = v is not None and v.verdict == Verdict.CERTIFIED and gain_ok(g, opts.gain_bound) \
            and (not opts.stability_margin or (vm is not None and vm.verdict == "certified"))
        a = Attempt(name, res.status, v.verdict if v else None, v.worst_margin if v else None,
                    time.perf_counter() - ta, g,
                    (vm.verdict if vm else None) if opts.stability_margin else None)
        if v is not None and v.verdict == Verdict.CERTIFIED and not ok:
            a.note = "gain bound exceeded" if not gain_ok(g, opts.gain_bound) \
                else "margin not certified"
        attempts.append(a)
        mg = "n/a" if a.margin is None else f"{a.margin:.3f}"
        opts.say(f"auto: {name}: {res.status}, verdict {a.verdict or '-'}, worst margin {mg} "
                 f"rad, {a.seconds:.2f} s")
        tried.append((res, v, vm))
        if ok:
            return _finish(res, name, attempts, vm, t0)
    with_ctrl = [(r, v, vm) for r, v, vm in tried
                 if r.controller is not None and v and gain_ok(r.gain_norm, opts.gain_bound)]
    if with_ctrl:
        r, v, vm = max(with_ctrl, key=lambda x: (_RANK[x[1].verdict], x[1].worst_margin))
        out = _finish(r, r.method, attempts, vm, t0)
        out.warn("no attempt gave a controller certified with the requested goals; "
                 f"returning the best attempt ({r.method}, {v.verdict})")
        return out
    last = tried[-1][0] if tried else None
    out = DesignResult(method="auto", order=order, status=last.status if last else "infeasible",
                       controller=None, solver=opts.solver,
                       solver_status=last.solver_status if last else "",
                       alpha_design=shifted.alpha, stability_margin=opts.stability_margin,
                       gain_bound=opts.gain_bound)
    out.warn("no method produced a controller" + (
        "" if opts.gain_bound is None else f" within gain_bound {opts.gain_bound:g}"))
    out.attempts = attempts
    out.seconds = time.perf_counter() - t0
    return out


def _finish(res: DesignResult, name: str, attempts: list[Attempt], vm: Verification | None,
            t0: float) -> DesignResult:
    res.selected_method = name
    res.method = "auto"
    res.attempts = attempts
    if res.stability_margin:
        res.margin_verdict = vm.verdict if vm else None
    res.seconds = time.perf_counter() - t0
    return res
