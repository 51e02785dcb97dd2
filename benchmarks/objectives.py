"""Design objectives against the default design, measured in the same run.

For each plant and order: the certified robust margin (folmi.robust_margin, lower bound)
of the default design (`objective="first"`) and of `objective="margin"`, and the largest
decay rate σ reached by `objective="decay"` against the default design's certified σ
(bisection with verify(decay=σ)). Also: does every method's spec verdict agree with an
independent check of the returned controller? Usage: python benchmarks/objectives.py
[--budget SECONDS]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import folmi
from folmi.margin import robust_margin

ROOT = Path(__file__).resolve().parent.parent
CASES = [("examples/paper-example-2.toml", 1), ("examples/paper-example-1.toml", 0),
         ("examples/oscillator-1.5.toml", 1)]
METHODS = ("paper", "exact", "scaled", "vertex", "iterative", "auto")


def certified_decay(plant, ctrl, hi: float = 8.0) -> float:
    """The largest σ (bisection, 2 %) for which verify(decay=σ) certifies the loop."""
    def ok(s):
        return folmi.verify(plant, ctrl, samples=500, decay=s, budget=5).verdict == "certified"

    if not ok(0.0):
        return 0.0
    lo = 0.0
    for _ in range(12):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        if hi - lo < 0.02 * max(hi, 1e-3):
            break
    return lo


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=float, default=20.0, help="seconds per robust margin")
    args = ap.parse_args()
    print("| plant | n_c | default: lower ρ | objective margin: lower ρ | ratio | default σ | "
          "objective decay σ | seconds |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for pf, nc in CASES:
        p = folmi.load_plant(ROOT / pf)
        t0 = time.perf_counter()
        r0 = folmi.design(p, nc, samples=1000)
        rm = folmi.design(p, nc, samples=1000, objective="margin", objective_budget=120)
        rd = folmi.design(p, nc, samples=1000, objective="decay", objective_budget=120,
                          gain_bound=50.0)
        m0 = robust_margin(p, r0.controller, budget=args.budget).lower if r0.controller else 0
        mm = robust_margin(p, rm.controller, budget=args.budget).lower if rm.controller else 0
        s0 = certified_decay(p, r0.controller) if r0.controller else 0.0
        sd = rd.details.get("objective", {}).get("value", 0.0) if rd.controller else 0.0
        ratio = mm / m0 if m0 else float("inf")
        print(f"| {p.name} | {nc} | {m0:.4f} | {mm:.4f} | {ratio:.2f} | {s0:.4f} | {sd:.4f} | "
              f"{time.perf_counter() - t0:.0f} |", flush=True)
    print()
    agree = total = 0
    for pf, nc in CASES[:2]:
        p = folmi.load_plant(ROOT / pf)
        for method in METHODS:
            r = folmi.design(p, nc, method=method, samples=500, stability_margin=0.1)
            if r.controller is None:
                continue
            v = folmi.verify(p, r.controller, samples=500, stability_margin=0.1)
            total += 1
            agree += r.spec["stability_margin"]["met"] == (v.verdict == "certified")
    print(f"spec verdicts agreeing with an independent check: {agree} of {total}")


if __name__ == "__main__":
    main()
