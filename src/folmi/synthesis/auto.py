"""Method "auto": the methods from cheapest to most expensive, first certified controller wins.

Every attempt is verified with :func:`folmi.stability.verify` on the plant as given (and,
with ``stability_margin`` δ > 0, also on the plant with α' = α + 2δ/π, which certifies
|arg λ| > απ/2 + δ on the whole box).  One row per attempt goes to ``result.attempts``.
If no attempt meets the goals, the attempt with the best verdict and worst-case margin
among those within ``gain_bound`` is returned with its honest verdict and a warning, or
no controller at all (exit 4).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from ..models import IntervalPlant
from ..stability import DEFAULT_SAMPLES, DEFAULT_VERTEX_LIMIT, Verification, check_solver, verify
from .paper import validate_order
from .result import DesignResult
from .vertex import Progress, gain_norm, shifted_plant

__all__ = ["design_auto", "DEFAULT_SEQUENCE"]

DEFAULT_SEQUENCE = ("paper", "exact", "scaled", "vertex", "iterative")
_RANK = {"certified": 2, "inconclusive": 1, "violated": 0}


def _call(name: str, plant: IntervalPlant, order: int, solver: str, stability_margin: float,
          gain_bound: float | None, margin: float | None, vertex_limit: int,
          progress: Progress, initial: list, iterative_options: dict) -> DesignResult:
    from . import METHODS  # late import: the registry imports this module

    func = METHODS[name]
    kw: dict = {"solver": solver}
    if margin is not None and name != "iterative":
        kw["margin"] = margin
    if name in ("paper", "exact"):  # the margin goal through the shifted plant
        return func(shifted_plant(plant, stability_margin), order, **kw)
    kw.update(stability_margin=stability_margin, gain_bound=gain_bound, progress=progress)
    if name in ("vertex", "iterative"):
        kw["vertex_limit"] = vertex_limit
    if name == "iterative":
        kw.update(initial=initial, one_shot=(), **iterative_options)
    return func(plant, order, **kw)


def design_auto(
    plant: IntervalPlant,
    order: int,
    solver: str = "CLARABEL",
    methods: Sequence[str] = DEFAULT_SEQUENCE,
    stability_margin: float = 0.0,
    gain_bound: float | None = None,
    margin: float | None = None,
    samples: int = DEFAULT_SAMPLES,
    seed: int | None = 0,
    vertex_limit: int = DEFAULT_VERTEX_LIMIT,
    time_limit: float = 30.0,
    progress: Progress = None,
    **iterative_options,
) -> DesignResult:
    """Try ``methods`` in order; return the first controller certified with the goals.

    Goals: ``stability_margin`` δ (radians), ``gain_bound`` on ‖[[D_C, C_C], [B_C, A_C]]‖₂.
    ``margin`` is the LMI margin of the one-shot methods; ``samples``, ``seed`` and
    ``vertex_limit`` go to every verification; other options go to "iterative".
    """
    t0 = time.perf_counter()
    order = validate_order(order)
    solver = check_solver(solver)
    say = progress or (lambda _msg: None)
    shifted = shifted_plant(plant, stability_margin)  # validates δ
    from . import METHODS

    unknown = [m for m in methods if m not in METHODS or m == "auto"]
    if unknown:
        raise ValueError(f"auto: unknown methods {unknown}; available: {', '.join(METHODS)}")
    iterative_options.setdefault("time_limit", time_limit)
    attempts: list[dict] = []
    tried: list[tuple[DesignResult, Verification | None, Verification | None]] = []
    for name in methods:
        ta = time.perf_counter()
        row: dict = {"method": name}
        if name == "vertex" and plant.vertex_count > vertex_limit:
            row.update(status="skipped", verdict=None, margin=None, seconds=0.0,
                       note=f"2^{plant.uncertain_entries} vertices > vertex_limit")
            attempts.append(row)
            continue
        say(f"auto: trying {name} (n_c = {order})")
        initial = [r.controller for r, _, _ in tried if r.controller is not None]
        try:
            res = _call(name, plant, order, solver, stability_margin, gain_bound, margin,
                        vertex_limit, progress, initial, iterative_options)
        except ValueError as exc:
            row.update(status="skipped", verdict=None, margin=None,
                       seconds=time.perf_counter() - ta, note=str(exc))
            attempts.append(row)
            continue
        v = vm = None
        if res.controller is not None:
            v = verify(plant, res.controller, samples=samples, seed=seed,
                       vertex_limit=vertex_limit, solver=solver)
            if stability_margin and v.verdict == "certified":
                vm = verify(shifted, res.controller, samples=samples, seed=seed,
                            vertex_limit=vertex_limit, solver=solver)
        res.verification = v
        g = gain_norm(res.controller) if res.controller is not None else None
        ok_gain = gain_bound is None or (g is not None and g <= gain_bound * (1 + 1e-6))
        ok = v is not None and v.verdict == "certified" and ok_gain and (
            not stability_margin or (vm is not None and vm.verdict == "certified"))
        row.update(status=res.status, verdict=v.verdict if v else None,
                   margin=v.worst_margin if v else None,
                   seconds=time.perf_counter() - ta, gain_norm=g)
        if stability_margin:
            row["margin_verdict"] = vm.verdict if vm else None
        if v is not None and v.verdict == "certified" and not ok:
            row["note"] = "gain bound exceeded" if not ok_gain else "margin not certified"
        attempts.append(row)
        mg = "n/a" if row["margin"] is None else f"{row['margin']:.3f}"
        say(f"auto: {name}: {res.status}, verdict {row['verdict']}, worst margin {mg} rad, "
            f"{row['seconds']:.2f} s")
        tried.append((res, v, vm))
        if ok:
            return _finish(res, name, attempts, stability_margin, shifted, vm, t0)
    with_ctrl = [(r, v, vm) for r, v, vm in tried if r.controller is not None and v and (
        gain_bound is None or gain_norm(r.controller) <= gain_bound * (1 + 1e-6))]
    if with_ctrl:
        r, v, vm = max(with_ctrl, key=lambda x: (_RANK[x[1].verdict], x[1].worst_margin))
        out = _finish(r, r.method, attempts, stability_margin, shifted, vm, t0)
        out.warnings.append("no attempt gave a controller certified with the requested goals; "
                            f"returning the best attempt ({r.method}, {v.verdict})")
        return out
    last = tried[-1][0] if tried else None
    out = DesignResult(method="auto", order=order, status=last.status if last else "infeasible",
                       controller=None, solver=solver,
                       solver_status=last.solver_status if last else "")
    out.warnings.append("no method produced a controller" + (
        "" if gain_bound is None else f" within gain_bound {gain_bound:g}"))
    out.attempts = attempts
    out.seconds = time.perf_counter() - t0
    return out


def _finish(res: DesignResult, name: str, attempts: list[dict], stability_margin: float,
            shifted: IntervalPlant, vm: Verification | None, t0: float) -> DesignResult:
    res.extra["selected_method"] = name
    res.method = "auto"
    res.attempts = attempts
    res.extra["alpha_design"] = shifted.alpha
    res.extra["stability_margin"] = float(stability_margin)
    if stability_margin:
        res.extra["margin_verdict"] = vm.verdict if vm else None
    res.seconds = time.perf_counter() - t0
    return res
