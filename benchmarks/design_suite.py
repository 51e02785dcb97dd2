"""Certified-synthesis suite (issue 4): how many plants get a *certified* controller.

A seeded set of random interval plants (n = 2..4, l and m in {1, 2}, α spread over
(0, 2), unstable nominal plants, 2-12 uncertain entries, radii from 1 % to 30 %) plus
the paper's two examples.  For each method and n_c in {0, 1}: ``folmi.design`` (which
verifies), then an independent re-verification of every certified controller with fresh
samples and seed (a refuted certificate would be a bug).  Prints a Markdown table.

    python benchmarks/design_suite.py [--plants 40] [--methods paper,...,auto] [--out FILE]
                                      [--nominal-check]

``--nominal-check``: for every plant and order that ``auto`` leaves uncertified, run
``auto`` on the nominal plant (radii 0) too: if even that fails, no controller of that
order was found for the plant without uncertainty (likely none exists).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import folmi
from folmi.models import IntervalMatrix, IntervalPlant
from folmi.stability import matignon_margin

METHODS = ("paper", "exact", "scaled", "vertex", "iterative", "auto")
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def random_plant(seed: int) -> IntervalPlant:
    """One seeded random interval plant with an unstable nominal member."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 5))
    l, m = int(rng.integers(1, 3)), int(rng.integers(1, 3))
    alpha = float(rng.uniform(0.1, 1.9))
    while True:
        A0 = rng.normal(size=(n, n))
        ev = np.linalg.eigvals(A0)
        A0 += (rng.uniform(0.2, 1.5) - ev.real.max()) * np.eye(n)  # unstable real part
        if matignon_margin(A0, alpha) < 0:
            break
    B0 = rng.normal(size=(n, l))
    C = rng.normal(size=(m, n))
    level = float(np.exp(rng.uniform(np.log(0.01), np.log(0.3))))
    k = int(rng.integers(2, 13))
    entries = [("A", i, j) for i in range(n) for j in range(n)]
    entries += [("B", i, j) for i in range(n) for j in range(l)]
    chosen = rng.choice(len(entries), size=min(k, len(entries)), replace=False)
    rA, rB = np.zeros((n, n)), np.zeros((n, l))
    for c in chosen:
        which, i, j = entries[c]
        X, R = (A0, rA) if which == "A" else (B0, rB)
        R[i, j] = level * (abs(X[i, j]) + 0.1) * rng.uniform(0.5, 1.0)
    return IntervalPlant(alpha, IntervalMatrix(A0 - rA, A0 + rA), IntervalMatrix(B0 - rB, B0 + rB),
                         C, name=f"random-{seed}")


def plants(count: int) -> list[IntervalPlant]:
    out = [folmi.load_plant(EXAMPLES / f"paper-example-{i}.toml") for i in (1, 2)]
    return out + [random_plant(1000 + s) for s in range(count)]


def run(count: int, methods: list[str], orders: list[int], out, nominal_check: bool = False,
        command: str = "") -> None:
    rows: dict[tuple[str, int], list[tuple[str, float]]] = {}
    refuted: list[str] = []
    ps = plants(count)
    print(f"# design suite: {len(ps)} plants, methods {', '.join(methods)}, orders {orders}",
          file=out, flush=True)
    if command:
        print(f"\nProduced by `{command}`.", file=out)
    uncertified: list[tuple[IntervalPlant, int]] = []
    print("\n| plant | n | l | m | alpha | k | n_c | " + " | ".join(methods) + " |", file=out)
    print("|---" * (7 + len(methods)) + "|", file=out, flush=True)
    for p in ps:
        for nc in orders:
            cells = []
            for meth in methods:
                t0 = time.perf_counter()
                try:
                    r = folmi.design(p, nc, method=meth)
                    verdict = r.verdict or "none"
                except ValueError as exc:  # e.g. too many vertices for "vertex"
                    verdict, r = "skipped", None
                    print(f"  {p.name} {meth}: {exc}", file=sys.stderr)
                dt = time.perf_counter() - t0
                if verdict == "certified":  # independent re-check, fresh samples and seed
                    again = folmi.verify(p, r.controller, samples=20_000, seed=987_654)
                    if again.verdict != "certified":
                        refuted.append(f"{p.name} n_c={nc} {meth}: {again.verdict}")
                        verdict = f"REFUTED ({again.verdict})"
                rows.setdefault((meth, nc), []).append((verdict, dt))
                if meth == "auto" and verdict != "certified":
                    uncertified.append((p, nc))
                sel = r.extra.get("selected_method") if r is not None else None
                cells.append(f"{verdict}{' (' + sel + ')' if sel else ''} {dt:.1f}s")
            print(f"| {p.name} | {p.n} | {p.l} | {p.m} | {p.alpha:.2f} | "
                  f"{p.uncertain_entries} | {nc} | " + " | ".join(cells) + " |",
                  file=out, flush=True)
    print(f"\n## Summary ({len(ps)} plants)\n", file=out)
    head = "| method | " + " | ".join(f"certified n_c={nc}" for nc in orders)
    print(head + " | refuted | median s | worst s |", file=out)
    print("|---" * (4 + len(orders)) + "|", file=out)
    for meth in methods:
        counts, times, bad = [], [], 0
        for nc in orders:
            rs = rows.get((meth, nc), [])
            counts.append(sum(v == "certified" for v, _ in rs))
            times += [t for _, t in rs]
            bad += sum(v.startswith("REFUTED") for v, _ in rs)
        print(f"| {meth} | " + " | ".join(str(c) for c in counts)
              + f" | {bad} | {statistics.median(times):.2f} | {max(times):.2f} |", file=out)
    print(f"\nrefuted certificates: {refuted or 'none'}", file=out, flush=True)
    if nominal_check and uncertified:
        found = []
        for p, nc in uncertified:
            A0, B0 = p.nominal()
            nom = IntervalPlant(p.alpha, IntervalMatrix.certain(A0), IntervalMatrix.certain(B0),
                                p.C, p.name)
            r = folmi.design(nom, nc, method="auto", samples=0)
            if r.verdict == "certified":
                found.append(f"{p.name} n_c={nc}")
        print(f"\nnominal check: of the {len(uncertified)} plant/order pairs that auto left "
              f"uncertified, {len(found)} have a certified controller for the nominal plant "
              f"(radii 0): {', '.join(found) or 'none'}; for the other "
              f"{len(uncertified) - len(found)} no controller of that order was found even "
              "without uncertainty.", file=out, flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plants", type=int, default=40, help="random plants (default 40)")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--orders", default="0,1")
    ap.add_argument("--out", help="also write the table to this file")
    ap.add_argument("--nominal-check", action="store_true",
                    help="re-run auto on the nominal plant of every uncertified pair")
    args = ap.parse_args()
    methods = [m for m in args.methods.split(",") if m]
    orders = [int(o) for o in args.orders.split(",")]
    command = "python benchmarks/design_suite.py " + " ".join(sys.argv[1:])
    if args.out:
        with open(args.out, "w") as fh:
            run(args.plants, methods, orders, _Tee(fh), args.nominal_check, command)
    else:
        run(args.plants, methods, orders, sys.stdout, args.nominal_check, command)


class _Tee:
    def __init__(self, fh):
        self.fh = fh

    def write(self, s: str) -> None:
        self.fh.write(s)
        sys.stdout.write(s)

    def flush(self) -> None:
        self.fh.flush()
        sys.stdout.flush()


if __name__ == "__main__":
    main()
