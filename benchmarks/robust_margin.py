"""Robust stability margins: folmi's certified lower / upper bounds against two baselines
measured in the same run.

- common P: the largest box scaling ρ certified by one common Lyapunov matrix (bisection
  with folmi's rigorous vertex certificate), which is where `folmi verify` stopped before
  branch and bound;
- interval eigenvalue enclosure: the eigenvalue-enclosure test of Chen, Ahn and Podlubny
  (Signal Processing 86, 2006) as reconstructed here. Every eigenvalue of a member A_cl of
  the interval closed loop lies in the Bendixson rectangle: its real part between λ_min and
  λ_max of Sym(A_cl), its imaginary part within ±λ_max of the Hermitian matrix (A_cl − A_clᵀ)/2i.
  For the interval family, the centre's eigenvalues are widened by the spectral radius of the
  radius matrix (Weyl). The box is certified when the whole rectangle avoids the unstable sector
  |arg λ| <= απ/2. Bisection in ρ.

A third column family, "one X per leaf", is folmi's previous lower bound (branch and bound
with one common Lyapunov matrix per sub-box, ``method="vertex-lmi"``) in the same run, so
the gain of the zero-exclusion leaves is measured, not asserted.

Plants: the paper's two examples with Table 1 / Table 2 controllers; seeded random plants
built around a stable nominal loop (``random-*``); and seeded random 3-state plants with
every entry of A uncertain whose static gain was designed and certified by ``folmi.design``
(``designed-*``; the seeds where no certified gain was found are skipped and counted); and
the plants of ``benchmarks/design_suite.py`` (unstable nominal, n = 2..4, l, m in {1, 2},
seeds 0, 1, ...) with the static gain ``folmi.design`` certifies (``suite-*``).
Usage: python benchmarks/robust_margin.py [--budget SECONDS] [--plants N] [--designed N]
[--suite N] [--out FILE].
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from machine import results

import folmi
from folmi import Controller, IntervalMatrix, IntervalPlant
from folmi.margin import robust_margin
from folmi.uncertainty import loop_uncertainty, scale_box

ROOT = Path(__file__).resolve().parent.parent


def rectangle_certifies(plant: IntervalPlant, ctrl: Controller, rho: float) -> bool:
    """The interval-eigenvalue (Bendixson rectangle) test on the box scaled by ρ."""
    A0, B0 = plant.nominal()
    Acl0 = folmi.closed_loop(A0, B0, plant.C, ctrl)
    u = loop_uncertainty(plant, ctrl.order)
    R = u.R(ctrl.matrix())
    # |A_cl − A_cl0| <= ρ |M| |R| entrywise (each δ in [−1, 1])
    D = rho * np.abs(u.M) @ np.abs(R)
    S0, K0 = (Acl0 + Acl0.T) / 2, (Acl0 - Acl0.T) / 2
    dS = (D + D.T) / 2
    r = float(np.max(np.abs(np.linalg.eigvals(dS))))  # spectral radius bounds ‖ΔS‖₂, ‖ΔK‖₂
    ev = np.linalg.eigvalsh(S0)
    re_lo, re_hi = ev[0] - r, ev[-1] + r
    im = float(np.max(np.abs(np.linalg.eigvalsh(1j * K0)))) + r  # (A − Aᵀ)/2i is Hermitian
    phi = plant.alpha * np.pi / 2
    # the rectangle [re_lo, re_hi] x [−im, im] must avoid |arg λ| <= φ
    corners = [complex(x, y) for x in (re_lo, re_hi) for y in (-im, im)]
    if re_hi >= 0 and phi < np.pi / 2:
        return False
    if phi >= np.pi / 2:  # the stable cone around the negative real axis
        return all(abs(np.angle(z)) > phi for z in corners) and re_hi < 0
    return re_hi < 0


def common_p_certifies(plant: IntervalPlant, ctrl: Controller, rho: float) -> bool:
    """One common Lyapunov matrix certifies the box scaled by ρ: ``folmi.verify`` with no
    branch and bound (``budget=0``) and no random members, so its verdict is certified
    exactly when the rigorous vertex certificate holds."""
    v = folmi.verify(scale_box(plant, rho), ctrl, samples=0, budget=0)
    return v.verdict == "certified"


def bisect(test, hi: float = 8.0, steps: int = 30) -> float:
    lo = 0.0
    if not test(1e-9):
        return 0.0
    while test(hi) and hi < 1e3:
        lo, hi = hi, hi * 2
    for _ in range(steps):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if test(mid) else (lo, mid)
        if lo > 0 and hi / lo - 1 < 1e-3:
            break
    return lo


def random_case(seed: int) -> tuple[str, IntervalPlant, Controller]:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 4))
    alpha = float(rng.uniform(0.4, 1.6))
    B0 = rng.normal(size=(n, 1))
    C = rng.normal(size=(1, n))
    k = float(rng.normal()) * 0.5
    # a stable nominal closed loop M (eigenvalues well inside the sector), A0 = M − B0 k C
    phi = alpha * np.pi / 2
    ang = phi + float(rng.uniform(0.2, 0.6)) * (np.pi - phi)
    pairs = []
    while len(pairs) < n:
        mag = float(rng.uniform(0.5, 2.0))
        if n - len(pairs) >= 2 and rng.random() < 0.6:
            pairs += [mag * np.exp(1j * ang), mag * np.exp(-1j * ang)]
        else:
            pairs.append(-mag)
    T = rng.normal(size=(n, n))
    lam = np.array(pairs[:n])
    Mr = np.zeros((n, n))
    i = 0
    while i < n:
        if abs(lam[i].imag) > 1e-12:
            a, b = lam[i].real, lam[i].imag
            Mr[i:i + 2, i:i + 2] = [[a, b], [-b, a]]
            i += 2
        else:
            Mr[i, i] = lam[i].real
            i += 1
    M = T @ Mr @ np.linalg.inv(T)
    A0 = M - B0 * k @ C
    rA = np.abs(A0) * rng.uniform(0.02, 0.15) * (rng.random((n, n)) < 0.7)
    rB = np.abs(B0) * rng.uniform(0.02, 0.15)
    p = IntervalPlant(alpha, IntervalMatrix(A0 - rA, A0 + rA), IntervalMatrix(B0 - rB, B0 + rB),
                      C, name=f"random-{seed}")
    return p.name, p, Controller.static([[k]])


def designed_case(seed: int) -> IntervalPlant:
    rng = np.random.default_rng(seed)
    n = 3
    alpha = float(rng.uniform(0.4, 1.0)) if rng.random() < 0.7 else float(rng.uniform(1.0, 1.6))
    A0 = rng.normal(size=(n, n)) * 2
    B0 = rng.normal(size=(n, 1))
    C = rng.normal(size=(1, n))
    rA = np.abs(A0) * rng.uniform(0.03, 0.12) + 0.05 * (rng.random((n, n)) < 0.5)
    rB = np.abs(B0) * rng.uniform(0.03, 0.12)
    return IntervalPlant(alpha, IntervalMatrix(A0 - rA, A0 + rA),
                         IntervalMatrix(B0 - rB, B0 + rB), C, name=f"designed-{seed}")


def designed(count: int, skipped: list):
    seed = 200
    made = 0
    while made < count and seed < 200 + 40 * count:
        p = designed_case(seed)
        seed += 1
        r = folmi.design(p, 0)
        if r.controller is None or r.verification is None or \
                r.verification.verdict != "certified":
            skipped.append(p.name)
            continue
        made += 1
        yield p.name, p, r.controller


def suite(count: int, skipped: list):
    """design_suite's plants (seeds 0, 1, ...) with a certified static gain."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from design_suite import random_plant

    made = 0
    for seed in range(40 * max(count, 1)):
        if made >= count:
            break
        p = random_plant(seed)
        if p.vertex_count > 4096:
            continue
        r = folmi.design(p, 0)
        if r.controller is None or r.verdict != "certified":
            skipped.append(f"suite-{seed}")
            continue
        made += 1
        yield f"suite-{seed}", p, r.controller


def cases(count: int):
    for t in (1, 2):
        p = folmi.load_plant(ROOT / f"examples/paper-example-{t}.toml")
        for nc in (0, 1):
            yield (f"Ex. {t}, Table {t} n_c={nc}", p,
                   folmi.load_controller(ROOT / f"examples/paper-table-{t}-nc{nc}.toml", p))
    seed = 100
    made = 0
    while made < count:
        name, p, k = random_case(seed)
        seed += 1
        if p.uncertain_entries == 0 or folmi.verify(p, k, samples=0, certificate=False,
                                                    budget=0).verdict == "violated":
            continue
        made += 1
        yield name, p, k


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=float, default=60.0)
    ap.add_argument("--plants", type=int, default=20)
    ap.add_argument("--designed", type=int, default=8)
    ap.add_argument("--suite", type=int, default=20)
    ap.add_argument("--out", help="also write the results (Markdown) to this file")
    args = ap.parse_args()
    with results(args.out, "benchmarks/robust_margin.py"):
        print(f"{args.plants} random plants, {args.designed} designed, {args.suite} from the "
              f"design suite; {args.budget:g} s per search. ρ is the box scaling about the "
              "midpoint.\n")
        print("- 'lower' / 'upper' are folmi.robust_margin's certified bounds (zero-exclusion "
              "leaves, the default), with their gap and time.")
        print("- 'common P' is the largest ρ that one common Lyapunov matrix certifies "
              "(bisection to 0.1 % with `folmi.verify(..., samples=0, budget=0)`: the rigorous "
              "vertex certificate alone).")
        print("- 'enclosure' is the interval-eigenvalue (Bendixson rectangle) test, a "
              "reconstruction of Chen, Ahn and Podlubny (2006). 0 means it certifies no box "
              "at all.")
        print("- 'one X per leaf' is the previous lower bound, branch and bound with one "
              "Lyapunov matrix per sub-box (`method=\"vertex-lmi\"`), run in the same process "
              "with the same budget. Its gap is taken against the better upper bound.\n")
        run(args)


def run(args) -> None:
    rows = []
    skipped: list = []
    print("| case | α | k | lower | upper | gap | s | common P ρ | enclosure ρ | "
          "one X per leaf: lower (gap) | lower / common P |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    import itertools

    for name, p, k in itertools.chain(cases(args.plants), designed(args.designed, skipped),
                                      suite(args.suite, skipped)):
        t0 = time.perf_counter()
        m = robust_margin(p, k, budget=args.budget)
        secs = time.perf_counter() - t0
        lmi = robust_margin(p, k, budget=args.budget, method="vertex-lmi")
        cp = bisect(lambda r, p=p, k=k: common_p_certifies(p, k, r))
        rect = bisect(lambda r, p=p, k=k: rectangle_certifies(p, k, r))
        gap = m.upper / m.lower - 1 if m.lower > 0 else np.inf
        lgap = min(m.upper, lmi.upper) / lmi.lower - 1 if lmi.lower > 0 else np.inf
        ratio = m.lower / cp if cp > 0 else np.inf
        rows.append((name, p.alpha, gap, secs, ratio, m.lower <= m.upper, lgap,
                     m.upper / cp if cp > 0 else np.inf))
        print(f"| {name} | {p.alpha:.2f} | {p.uncertain_entries} | {m.lower:.4f} | "
              f"{m.upper:.4f} | {100 * gap:.2f} % | {secs:.1f} | {cp:.4f} | {rect:.4f} | "
              f"{lmi.lower:.4f} ({100 * lgap:.2f} %) | {ratio:.3f} |", flush=True)
    gaps = [r[2] for r in rows]
    within = sum(1 for r in rows if r[2] < 0.01 and r[3] <= args.budget + 5)
    lwithin = sum(1 for r in rows if r[6] < 0.01)
    print()
    print(f"gap < 1 % within the budget: {within} of {len(rows)}; median gap "
          f"{100 * statistics.median(gaps):.2f} %; largest {100 * max(gaps):.2f} %")
    print(f"with one X per leaf instead (same budget): {lwithin} of {len(rows)}; median gap "
          f"{100 * statistics.median([r[6] for r in rows]):.2f} %")
    for label, keep in (("all", lambda r: True), ("designed", lambda r: "designed" in r[0]),
                        ("suite", lambda r: r[0].startswith("suite"))):
        low = [r[4] for r in rows if r[1] < 1 and np.isfinite(r[4]) and keep(r)]
        top = [r[7] for r in rows if r[1] < 1 and np.isfinite(r[7]) and keep(r)]
        if low:
            print(f"median lower / common-P ρ on the α < 1 plants ({label}): "
                  f"{statistics.median(low):.3f} ({len(low)} plants, "
                  f"{sum(x >= 1.2 for x in low)} at >= 1.2); median upper / common-P ρ, "
                  f"the most any lower bound can reach: {statistics.median(top):.3f}")
    print(f"lower <= upper on every plant: {all(r[5] for r in rows)}")
    print(f"designed and suite families: {len(skipped)} seeds skipped (no certified static "
          "gain)")
    print(f"budget {args.budget:g} s per plant", file=sys.stderr)


if __name__ == "__main__":
    main()
