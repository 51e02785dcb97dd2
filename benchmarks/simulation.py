"""Speed and accuracy of folmi's time simulation on the paper's closed loops (issue 5).

Problems (x0 = [1, -1, 0.5], u = 0, t in [0, 10]):
  loop 1: Example 1 (eq. 41) nominal, Table 1 static gain D_C = -24.86, alpha = 0.75 (stiff:
          eigenvalue -22.5);
  loop 2: Example 2 (eq. 42) nominal, Table 2 static gain D_C = -3.74, alpha = 1.2 (weakly
          damped: Matignon margin 0.022 rad), x'(0) = 0.

For N = 1e3, 1e4, 1e5 steps: folmi's FFT product-trapezoid scheme (best of 3 wall times),
its maximum error for t >= 1 and for t < 1 against the exact Mittag-Leffler solution, and
two plain O(N^2) full-memory numpy schemes measured in the same run: the same trapezoid
rule step by step (``method="trapezoid-direct"``: same numbers, so the ratio is pure speed)
and Diethelm's explicit Adams-Bashforth-Moulton predictor-corrector (fde12's scheme).  The
whole run takes a few minutes (the O(N^2) schemes at N = 1e5); --abm-max / --direct-max
limit them.  Also: the exact method's time for 1e3 points and
its agreement between the two Mittag-Leffler routes.

Mixed orders (issue 14): folmi's block-Toeplitz FFT Newton scheme (one order per state)
against the same scheme by forward substitution (O(n^2 N^2), full memory, numpy), in the
same run, on (a) a block-diagonal system with orders 0.8 and 1.3 (error against the exact
Mittag-Leffler solution of each block) and (b) Example 1 with Table 1's n_c = 1 controller
realised by Oustaloup's approximation (N = 4, band 1e-2..1e4): plant order 0.75, nine
controller states of order 1.  The time ratios t(10 N)/t(N) show the scaling.

Run:  python benchmarks/simulation.py [--out benchmarks/simulation-results.md]
      python benchmarks/simulation.py --mixed-only   (the mixed-order part alone, ~1 min)
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np
from machine import results

from folmi.models import Controller, IntervalMatrix, IntervalPlant, closed_loop
from folmi.simulation import simulate, simulate_closed_loop, trapezoid_weights

T_FINAL = 10.0
X0 = np.array([1.0, -1.0, 0.5])
NS = (1_000, 10_000, 100_000)


def problems() -> list[tuple[str, np.ndarray, float]]:
    A1 = IntervalMatrix(
        [[2, -8, 1], [9, 6, 1], [1, 2, -1]], [[2.5, -7, 1.5], [9.5, 6.5, 1.5], [1.5, 2.5, -0.5]]
    )
    B1 = IntervalMatrix([[1], [-1], [0]], [[1.5], [-0.6], [0]])
    p1 = IntervalPlant(0.75, A1, B1, [[1.0, 0.0, 1.0]])
    A2 = IntervalMatrix(
        [[-1.1, -1.5, 3], [0.8, -2.6, 0.7], [-1.4, -4, -1.2]],
        [[-0.9, -1, 4], [1.2, -2, 1.3], [-1, -3, -0.8]],
    )
    B2 = IntervalMatrix([[1], [1.9], [0.9]], [[1.1], [2], [1]])
    p2 = IntervalPlant(1.2, A2, B2, [[1.0, 0.0, -1.0]])
    out = []
    for name, plant, gain in (("loop 1 (a=0.75)", p1, -24.86), ("loop 2 (a=1.2)", p2, -3.74)):
        A0, B0 = plant.nominal()
        out.append((name, closed_loop(A0, B0, plant.C, Controller.static([[gain]])), plant.alpha))
    return out


def states(res) -> np.ndarray:
    return np.asarray(res.states).reshape(res.nstates, -1).T


def best_time(repeat: int, fn, *args, **kwargs) -> tuple[float, object]:
    """Best wall time (s) of ``repeat`` calls of fn(*args, **kwargs), and its result."""
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        best = min(best, time.perf_counter() - t0)
    return best, out


def abm_full_memory(A: np.ndarray, alpha: float, N: int) -> np.ndarray:
    """Diethelm's PECE (Adams-Bashforth-Moulton, as fde12) with full-memory numpy sums."""
    n = A.shape[0]
    h = T_FINAL / N
    a, a_start = trapezoid_weights(alpha, N)
    k = np.arange(N + 1, dtype=float)
    b = ((k + 1) ** alpha - k**alpha) / math.gamma(alpha + 1)  # predictor (rectangle) weights
    ha = h**alpha
    x = np.empty((N + 1, n))
    f = np.empty((N + 1, n))
    x[0] = X0
    f[0] = A @ X0
    with np.errstate(over="ignore", invalid="ignore"):
        for m in range(1, N + 1):
            xp = X0 + ha * (b[m - 1 :: -1] @ f[:m])  # x^P_m = x0 + h^α Σ b_{m-1-j} f_j
            hist = a_start[m] * f[0] + a[m - 1 : 0 : -1] @ f[1:m]
            x[m] = X0 + ha * (hist + a[0] * (A @ xp))  # corrector: trapezoid with f(x^P)
            f[m] = A @ x[m]
    return x


MIXED_BLOCKS = np.array([[-1.0, 2.0, 0.0, 0.0], [-2.0, -1.0, 0.0, 0.0],
                         [0.0, 0.0, -2.0, 1.0], [0.0, 0.0, -1.0, -1.0]])
MIXED_ORDERS = [0.8, 0.8, 1.3, 1.3]
MIXED_X0 = [1.0, -1.0, 1.0, 0.5]


def mixed_orders(direct_max: int) -> list[str]:
    """Rows of the mixed-order table: folmi (FFT Newton) and forward substitution O(N^2)."""
    p1 = problems_plant_1()
    ctrl = Controller([[-5.55]], [[-0.43]], [[-1.25]], [[-26.55]])  # Table 1, n_c = 1
    real = ctrl.realize("oustaloup", alpha=0.75, band=(1e-2, 1e4), order=4)
    rows = [
        "",
        "Mixed orders (block Toeplitz system, FFT Newton inversion of the matrix power "
        "series), against forward substitution of the same scheme (O(n^2 N^2)):",
        "",
        "| problem | states | N | folmi (s) | t(N)/t(N/10) | direct O(N^2) (s) "
        "| t(N)/t(N/10) | speed-up | max diff | error |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in ("blocks (0.8 / 1.3), t in [0, 1]", "Ex. 1 + Oustaloup n_c = 1, t in [0, 10]"):
        prev_f = prev_d = None
        for N in NS:
            if name.startswith("blocks"):
                def run(method, N=N):
                    return simulate(MIXED_BLOCKS, alpha=MIXED_ORDERS, t_final=1.0, steps=N,
                                    x0=MIXED_X0, method=method)
                states = 4
            else:
                def run(method, N=N):
                    return simulate_closed_loop(p1, real, t_final=T_FINAL, steps=N,
                                                x0=np.ones(3), method=method)
                states = 12
            tf, res = best_time(1 if N >= 100_000 else 3, run, "trapezoid")
            x = states_of(res)
            if name.startswith("blocks"):
                pick = np.concatenate([np.arange(min(300, N)), np.arange(300, N + 1, 97)])
                exact = simulate(MIXED_BLOCKS, alpha=MIXED_ORDERS, t=res.time[pick],
                                 x0=MIXED_X0, method="exact")
                err = f"{np.max(np.abs(x[pick] - states_of(exact))):.1e} (vs exact)"
            else:
                ideal = simulate_closed_loop(p1, ctrl, t_final=T_FINAL, steps=N, x0=np.ones(3),
                                             method="trapezoid")
                err = f"{np.max(np.abs(x[:, :3] - states_of(ideal)[:, :3])):.1e} (vs ideal loop)"
            rf = "" if prev_f is None else f"{tf / prev_f:.1f}"
            prev_f = tf
            td_s = rd = ratio = diff = "n/a"
            if N <= direct_max:
                td, dres = best_time(1, run, "trapezoid-direct")
                td_s, ratio = f"{td:.3g}", f"{td / tf:.0f}x"
                diff = f"{np.max(np.abs(states_of(dres) - x)):.1e}"
                rd = "" if prev_d is None else f"{td / prev_d:.1f}"
                prev_d = td
            row = (f"| {name} | {states} | {N:.0e} | {tf:.3g} | {rf} | {td_s} | {rd} | {ratio} "
                   f"| {diff} | {err} |")
            print(row, file=sys.stderr, flush=True)
            rows.append(row)
    return rows


def problems_plant_1() -> IntervalPlant:
    A1 = IntervalMatrix(
        [[2, -8, 1], [9, 6, 1], [1, 2, -1]], [[2.5, -7, 1.5], [9.5, 6.5, 1.5], [1.5, 2.5, -0.5]]
    )
    B1 = IntervalMatrix([[1], [-1], [0]], [[1.5], [-0.6], [0]])
    return IntervalPlant(0.75, A1, B1, [[1.0, 0.0, 1.0]])


def states_of(res) -> np.ndarray:
    return np.asarray(res.states).reshape(res.nstates, -1).T


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="also write the markdown tables to this file")
    parser.add_argument("--abm-max", type=int, default=100_000, help="largest N for ABM")
    parser.add_argument("--direct-max", type=int, default=100_000, help="largest N, direct")
    parser.add_argument("--mixed-direct-max", type=int, default=10_000,
                        help="largest N of the O(N^2) mixed-order scheme (default 1e4)")
    parser.add_argument("--mixed-only", action="store_true",
                        help="run the mixed-order part only")
    args = parser.parse_args()
    with results(args.out, "benchmarks/simulation.py",
                 "Simulation benchmark (benchmarks/simulation.py)"):
        if args.mixed_only:
            print("\n".join(mixed_orders(args.mixed_direct_max)))
            return
        run(args)


def run(args) -> None:

    lines = [
        f"t in [0, {T_FINAL:g}], x0 = [1, -1, 0.5], u = 0. Errors are max over the grid and "
        "the states, against the exact Mittag-Leffler solution on the same grid. Wall times "
        "are best of 3 (1 for the O(N^2) schemes).",
        "",
        "| problem | N | folmi trapezoid (s) | error t >= 1 | error t < 1 | order t >= 1 "
        "| direct O(N^2) trapezoid (s) | speed-up | max diff direct | ABM O(N^2) (s) "
        "| speed-up | ABM error t >= 1 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    exact_lines = [
        "",
        "| problem | exact, 1e3 points (s) | route | eig vs schur-parlett | exact, 1e5 points (s) "
        "| trapezoid N = 100: error t >= 1 | ABM N = 100: max abs state |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, A, alpha in problems():
        t_big = np.linspace(0, T_FINAL, NS[-1] + 1)
        te_big, ref_res = best_time(1, simulate, A, alpha=alpha, t=t_big, x0=X0, method="exact")
        ref = states(ref_res)
        prev = None
        for N in NS:
            stride = NS[-1] // N
            r = ref[::stride]
            t = t_big[::stride]
            grid = dict(alpha=alpha, t_final=T_FINAL, steps=N, x0=X0)
            tf, res = best_time(3, simulate, A, method="trapezoid", **grid)
            x = states(res)
            err = np.max(np.abs(x - r), axis=1)
            e1, e0 = float(np.max(err[t >= 1])), float(np.max(err[t < 1]))
            order = "" if prev is None else f"{math.log10(prev / e1):.2f}"
            prev = e1
            direct = abm = abm_err = diff = ratio = abm_ratio = "n/a"
            if N <= args.direct_max:
                td, dres = best_time(1, simulate, A, method="trapezoid-direct", **grid)
                direct, ratio = f"{td:.3g}", f"{td / tf:.0f}x"
                diff = f"{np.max(np.abs(states(dres) - x)):.1e}"
            if N <= args.abm_max:
                ta, xa = best_time(1, abm_full_memory, A, alpha, N)
                ea = np.max(np.abs(xa - r), axis=1)
                abm, abm_err = f"{ta:.3g}", f"{np.max(ea[t >= 1]):.1e}"
                abm_ratio = f"{ta / tf:.0f}x"
            row = (
                f"| {name} | {N:.0e} | {tf:.3g} | {e1:.1e} | {e0:.1e} | {order} | {direct} "
                f"| {ratio} | {diff} | {abm} | {abm_ratio} | {abm_err} |"
            )
            print(row, file=sys.stderr, flush=True)  # progress; the tables come at the end
            lines.append(row)
        t1k = np.linspace(0, T_FINAL, 1001)
        te, eres = best_time(5, simulate, A, alpha=alpha, t=t1k, x0=X0, method="exact")
        sp = simulate(A, alpha=alpha, t=t1k, x0=X0, method="exact", ml_route="schur-parlett")
        route_diff = np.max(np.abs(states(eres) - states(sp)))
        t100 = np.linspace(0, T_FINAL, 101)
        coarse = states(
            simulate(A, alpha=alpha, t_final=T_FINAL, steps=100, x0=X0, method="trapezoid")
        )
        err100 = np.max(np.abs(coarse - ref[:: NS[-1] // 100])[t100 >= 1])
        abm100 = np.max(np.abs(abm_full_memory(A, alpha, 100)))
        row = (
            f"| {name} | {te:.3g} | {eres.ml_route} | {route_diff:.1e} | {te_big:.3g} "
            f"| {err100:.1e} | {abm100:.1e} |"
        )
        print(row, file=sys.stderr, flush=True)
        exact_lines.append(row)
    mixed_lines = mixed_orders(args.mixed_direct_max)
    print("\n".join(lines + exact_lines + mixed_lines))


if __name__ == "__main__":
    main()
