"""The structured-singular-value margin on boxes too large to enumerate.

For random stable plants (n states, k uncertain entries of A, static output feedback is
not needed: the open loop) it runs ``folmi.robust_margin(..., method="mu")`` and prints
the certified lower bound, the upper bound (a member proved unstable), the gap, the
number of frequency intervals of the last proof and the time. The baseline is what the
vertex methods would need: 2^k vertices (zero exclusion refuses above 2^20).

    python benchmarks/mu_scale.py                 # n = 10, k = 20 and 50
    python benchmarks/mu_scale.py --cases 10:50 30:200 --budget 300
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import folmi
from folmi.io import plant_from_dict


def random_plant(n: int, k: int, seed: int = 0):
    """A stable random A (eigenvalues in the left half plane, α = 0.8), k entries uncertain
    with radii 5 % of the entry's magnitude plus 0.01."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) / np.sqrt(n) - 1.5 * np.eye(n)
    idx = rng.choice(n * n, size=k, replace=False)
    lo, hi = A.copy(), A.copy()
    r = 0.05 * np.abs(A.ravel()[idx]) + 0.01
    lo.ravel()[idx] -= r
    hi.ravel()[idx] += r
    return plant_from_dict({"alpha": 0.8, "C": np.eye(1, n).tolist(),
                            "B": np.zeros((n, 1)).tolist(),
                            "A": {"lower": lo.tolist(), "upper": hi.tolist()}},
                           f"random n={n} k={k}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=["10:20", "10:50"], help="n:k pairs")
    ap.add_argument("--budget", type=float, default=60.0)
    ap.add_argument("--tolerance", type=float, default=0.05)
    args = ap.parse_args()
    from machine import results  # noqa: PLC0415 - benchmarks/machine.py (commit, CPU, load)

    with results("benchmarks/mu_scale-results.md", "benchmarks/mu_scale.py"):
        run(args)


def run(args) -> None:
    print(f"{'n':>4} {'k':>4} {'vertices':>10} {'lower':>9} {'upper':>9} {'gap %':>7} "
          f"{'intervals':>9} {'seconds':>8} {'cpu s':>7}  reason")
    for case in args.cases:
        n, k = (int(x) for x in case.split(":"))
        p = random_plant(n, k)
        t, c = time.perf_counter(), time.process_time()
        m = folmi.robust_margin(p, None, method="mu", tolerance=args.tolerance,
                                budget=args.budget)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        gap = 100 * m.gap if np.isfinite(m.gap) else float("nan")
        iv = len(m.mu.intervals) if m.mu is not None else 0
        print(f"{n:>4} {k:>4} {'2^' + str(k):>10} {m.lower:>9.4g} {m.upper:>9.4g} {gap:>7.2f} "
              f"{iv:>9} {wall:>8.1f} {cpu:>7.1f}  {m.reason}")


if __name__ == "__main__":
    main()
