"""Design objectives beyond the first certified controller: the largest decay rate σ, the
largest certified box scaling ρ, the smallest gain norm, each by bisection over designs."""

from __future__ import annotations

import time
from collections.abc import Callable

from ..defaults import LARGE_GAIN, LARGE_GAIN_FACTOR
from ..models import IntervalPlant
from ..stability import Verdict
from ..uncertainty import scale_box
from .options import DesignOptions
from .result import DesignResult

__all__ = ["optimise"]

Run = Callable[[IntervalPlant, DesignOptions], DesignResult]


def _ok(r: DesignResult) -> bool:
    return r.controller is not None and r.verdict == Verdict.CERTIFIED and r.spec_met


DOUBLINGS = 20  # the search for a bad value doubles at most this often (then bisects 8 times)


def _grow(lo: float, hi: float, good: Callable[[float], bool], deadline: float
          ) -> tuple[float, float]:
    """(lo, hi) with hi untested or bad: hi doubles while it is good, at most DOUBLINGS
    times, so that the search ends by its own rule (a count of designs, not the clock)
    unless ``objective_budget`` runs out first."""
    for _ in range(DOUBLINGS):
        if time.perf_counter() >= deadline or not good(hi):
            break
        lo, hi = hi, 2 * hi
    return lo, hi


def _bisect(lo: float, hi: float, good: Callable[[float], bool], deadline: float,
            rel: float = 0.02, steps: int = 8) -> float:
    """The last good value of a bisection on [lo, hi] (lo good, hi bad or untested)."""
    for _ in range(steps):
        if time.perf_counter() > deadline or hi - lo <= rel * max(abs(hi), 1e-12):
            break
        mid = (lo + hi) / 2
        if good(mid):
            lo = mid
        else:
            hi = mid
    return lo


def optimise(plant: IntervalPlant, order: int, func, opts: DesignOptions,
             run: Callable[[IntervalPlant, DesignOptions], DesignResult]) -> DesignResult:
    """Run the objective ``opts.objective``; every candidate is verified like any design."""
    deadline = time.perf_counter() + opts.objective_budget
    base = opts.with_(objective="first")
    first = run(plant, base)
    best = {"r": first, "value": None}
    if not _ok(first):
        first.warn(f"objective {opts.objective}: no certified controller to improve on")
        return first

    def keep(r: DesignResult, value: float) -> bool:
        if _ok(r):
            best.update(r=r, value=value)
            return True
        return False

    if opts.objective == "decay":
        rate = first.verification.decay_rate or 0.0
        lo = opts.decay
        hi = max(2 * max(rate, lo), lo + 0.1)
        lo, hi = _grow(lo, hi, lambda s: keep(run(plant, base.with_(decay=s)), s), deadline)
        _bisect(lo, hi, lambda s: keep(run(plant, base.with_(decay=s)), s), deadline)
        out = best["r"]
        out.details["objective_result"] = {"name": "decay",
                                           "value": best["value"] or opts.decay}
    elif opts.objective == "margin":
        lo, hi = 1.0, 2.0
        lo, hi = _grow(lo, hi, lambda r: keep(_on_box(run, plant, r, base), r), deadline)
        _bisect(lo, hi, lambda r: keep(_on_box(run, plant, r, base), r), deadline)
        out = best["r"]
        rho = best["value"] or 1.0
        out.details["certified_scale"] = rho
        out.details["objective_result"] = {"name": "margin", "value": rho}
        if best["value"] is not None:  # the design of the wider box, verified on the plant
            out.verification = run_verify(plant, out, base)
    else:  # gain
        g0 = first.controller.gain_norm()
        _bisect(0.0, g0, lambda g: keep(run(plant, base.with_(gain_bound=max(g, 1e-9))), g)
                if g > 0 else False, deadline)
        out = best["r"]
        out.details["objective_result"] = {"name": "gain",
                                           "value": out.controller.gain_norm()}
    _warn_large_gain(out, first, opts)
    best_value = out.details["objective_result"]["value"]
    out.warn(f"objective {opts.objective}: best value {best_value:.4g} "
             f"within {opts.objective_budget:g} s")
    return out


def _warn_large_gain(out: DesignResult, first: DesignResult, opts: DesignOptions) -> None:
    """D10: a margin or decay objective without a gain bound may trade any gain for it."""
    if opts.gain_bound is not None or opts.objective == "gain" or out.controller is None:
        return
    g, g0 = out.controller.gain_norm(), first.controller.gain_norm()
    if g > max(LARGE_GAIN_FACTOR * g0, LARGE_GAIN):
        out.warn(f"objective {opts.objective}: the controller's gain norm is {g:.4g}, "
                 f"{g / max(g0, 1e-300):.3g} times the first certified controller's "
                 f"({g0:.4g}); such gains amplify noise and saturate actuators: bound the "
                 "search with gain_bound (--gain-bound), e.g. "
                 f"{max(LARGE_GAIN_FACTOR * g0, 1):.3g}")


def _on_box(run: Run, plant: IntervalPlant, rho: float, opts: DesignOptions) -> DesignResult:
    """A design for the box scaled by ρ (its verification is on that box)."""
    return run(scale_box(plant, rho), opts)


def run_verify(plant: IntervalPlant, r: DesignResult, opts: DesignOptions):
    from ..stability import verify

    return verify(plant, r.controller, samples=opts.samples, seed=opts.seed,
                  vertex_limit=opts.vertex_limit, solver=opts.solver)
