"""Build + solve time of the paper's LMI on random fully uncertain plants (issue 3).

n = 3, 5, 10, 20 states, every entry of A and B uncertain (q = n² + n l channels),
n_c = 0 and n_c = n/2, for Theorem 1 (α = 0.75) and Theorem 2 (α = 1.2).  Prints the split
between building the CVXPY expressions, CVXPY's compilation, and the solver, and the total
against the issue's targets (n = 10: 2 s, n = 20: 20 s) as a ratio (< 1 meets the target).

    python benchmarks/design_scaling.py [--sizes 3,5,10,20] [--solver CLARABEL] [--out FILE]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from machine import results

from folmi.models import IntervalMatrix, IntervalPlant
from folmi.synthesis.paper import PaperLMI, design_paper


def random_plant(n: int, l: int, alpha: float, seed: int) -> IntervalPlant:
    rng = np.random.default_rng(seed)
    A0 = rng.normal(size=(n, n)) / np.sqrt(n) - 0.7 * np.eye(n)  # a few unstable modes
    B0 = rng.normal(size=(n, l))
    scale = min(1.0, 2 / n)  # radii shrink with n so that the norm bound stays feasible
    rA = scale * rng.uniform(0.001, 0.01, size=(n, n))
    rB = scale * rng.uniform(0.001, 0.01, size=(n, l))
    return IntervalPlant(alpha, IntervalMatrix(A0 - rA, A0 + rA), IntervalMatrix(B0 - rB, B0 + rB),
                         rng.normal(size=(1, n)))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="3,5,10,20")
    ap.add_argument("--solver", default="CLARABEL")
    ap.add_argument("--out", help="also write the results (Markdown) to this file")
    args = ap.parse_args()
    with results(args.out, "benchmarks/design_scaling.py"):
        print('"/target" is total / (2 s for n = 10, 20 s for n = 20).\n\n```')
        run(args)
        print("```")


def run(args) -> None:
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"{'alpha':>5} {'n':>3} {'n_c':>4} {'q':>5} {'LMI size':>8} {'build s':>8} "
          f"{'compile s':>9} {'solve s':>8} {'total s':>8} {'/target':>7}  status     lmi_residual")
    for alpha in (0.75, 1.2):
        for n in sizes:
            for nc in sorted({0, n // 2}):
                plant = random_plant(n, 1, alpha, seed=n)
                t0 = time.perf_counter()
                lmi = PaperLMI(plant, nc)
                t_build = time.perf_counter() - t0
                r = design_paper(plant, nc, solver=args.solver)
                total = r.seconds
                res = "n/a" if r.lmi_residual is None else f"{r.lmi_residual:.3e}"
                target = {10: 2.0, 20: 20.0}.get(n)
                ratio = f"{total / target:>7.2f}" if target else f"{'-':>7}"
                print(f"{alpha:>5} {n:>3} {nc:>4} {lmi.q:>5} {r.details['lmi_size']:>8} "
                      f"{t_build:>8.3f} {r.seconds_compile:>9.3f} {r.seconds_solve:>8.3f} "
                      f"{total:>8.3f} {ratio}  {r.status:<10} {res} ({r.solver_status[:40]})",
                      flush=True)


if __name__ == "__main__":
    main()
