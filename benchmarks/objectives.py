"""Design objectives against the default design, measured in the same run.

For each plant and order: the certified robust margin (folmi.robust_margin, lower bound)
of the default design (`objective="first"`) and of `objective="margin"`, and the largest
decay rate σ reached by `objective="decay"` against the default design's certified σ
(bisection with verify(decay=σ)). By default nothing here stops at a time limit (the
searches end by their tolerances and counts), so the values are the same on a loaded
machine. Also: does every method's spec verdict agree with an
independent check of the returned controller.  ``--suite N`` adds the first N plant/order
pairs of ``benchmarks/design_suite.py`` (its seeded random plants, n_c in {0, 1}) whose
default design is certified, and prints the median ratio over all certified pairs.
Usage: python benchmarks/objectives.py [--budget SECONDS] [--suite N]
[--objective-budget SECONDS] [--out FILE]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

from machine import results

import folmi
from folmi.margin import robust_margin

ROOT = Path(__file__).resolve().parent.parent
CASES = [("examples/paper-example-2.toml", 1), ("examples/paper-example-1.toml", 0),
         ("examples/oscillator-1.5.toml", 1)]
METHODS = ("paper", "exact", "scaled", "vertex", "iterative", "auto")


def certified_decay(plant, ctrl, hi: float = 8.0) -> float:
    """The largest σ (bisection, 2 %) for which verify(decay=σ) certifies the loop."""
    def ok(s):
        return folmi.verify(plant, ctrl, samples=500, decay=s, budget=60).verdict == "certified"

    if not ok(0.0):
        return 0.0
    lo = 0.0
    for _ in range(12):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        if hi - lo < 0.02 * max(hi, 1e-3):
            break
    return lo


def suite_pairs(count: int):
    """The first ``count`` (plant, n_c) of design_suite's plants with a certified default."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from design_suite import plants

    made = 0
    for p in plants(4 * count + 8)[2:]:  # the paper's examples are in CASES already
        for nc in (0, 1):
            if made >= count:
                return
            if p.vertex_count > 4096:
                continue
            r0 = folmi.design(p, nc, samples=1000)
            if r0.controller is not None and r0.verdict == "certified":
                made += 1
                yield p, nc, r0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=float, default=120.0,
                    help="seconds per robust margin, a safety net (default 120: the 1 %% "
                         "tolerance ends the search first)")
    ap.add_argument("--suite", type=int, default=0, help="design-suite pairs to add")
    ap.add_argument("--objective-budget", type=float, default=1e6,
                    help="seconds per objective search (default 1e6: none in effect, the "
                         "search ends by its count of designs, so the values do not depend "
                         "on the machine's load)")
    ap.add_argument("--out", help="also write the results (Markdown) to this file")
    args = ap.parse_args()
    with results(args.out, "benchmarks/objectives.py"):
        print(f"- 'lower ρ' is the certified lower bound of folmi.robust_margin ({args.budget:g} "
              "s each), for the controller of the default design and for that of "
              "`objective=\"margin\"`.")
        print("- σ is the largest certified decay rate of the default design (bisection with "
              "verify(decay=σ)), and the value reached by `objective=\"decay\"` with gain "
              "bound 50.")
        if args.objective_budget >= 1e5:
            print("- The objective searches had no time limit in effect: each ends by its "
                  "own count of designs (at most 20 doublings and 8 bisection steps), so "
                  "the values do not depend on the machine's load; the seconds do.")
        else:
            print(f"- Each objective search had {args.objective_budget:g} s (a time budget: "
                  "on a slower or busier machine a search can stop earlier, with a lower "
                  "value).")
        if args.suite:
            print(f"- The `random-*` rows are the first {args.suite} plant/order pairs of "
                  "`benchmarks/design_suite.py` whose default design is certified.")
        print()
        run(args)


def run(args) -> None:
    print("| plant | n_c | default: lower ρ | objective margin: lower ρ | ratio | default σ | "
          "objective decay σ | seconds |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    ratios = []
    pairs = [(folmi.load_plant(ROOT / pf), nc, None) for pf, nc in CASES]
    for p, nc, r0 in [*pairs, *suite_pairs(args.suite)]:
        t0 = time.perf_counter()
        r0 = r0 or folmi.design(p, nc, samples=1000)
        rm = folmi.design(p, nc, samples=1000, objective="margin",
                          objective_budget=args.objective_budget)
        rd = folmi.design(p, nc, samples=1000, objective="decay",
                          objective_budget=args.objective_budget, gain_bound=50.0)
        m0 = robust_margin(p, r0.controller, budget=args.budget).lower if r0.controller else 0
        mm = robust_margin(p, rm.controller, budget=args.budget).lower if rm.controller else 0
        s0 = certified_decay(p, r0.controller) if r0.controller else 0.0
        sd = rd.details.get("objective_result", {}).get("value", 0.0) if rd.controller else 0.0
        ratio = mm / m0 if m0 else float("inf")
        if r0.verdict == "certified" and m0 > 0:
            ratios.append(ratio)
        print(f"| {p.name} | {nc} | {m0:.4f} | {mm:.4f} | {ratio:.2f} | {s0:.4f} | {sd:.4f} | "
              f"{time.perf_counter() - t0:.0f} |", flush=True)
    if ratios:
        print(f"\nmedian objective-margin / default lower ρ over {len(ratios)} certified "
              f"pairs: {statistics.median(ratios):.2f} (objective budget "
              f"{args.objective_budget:g} s)")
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
