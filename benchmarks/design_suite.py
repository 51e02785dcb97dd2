"""Certified-synthesis suite (issues 4 and 15), run on ``folmi.sweep``: how many plants get a
*certified* controller, and the wall time of the same sweep on 1 and 2 Dask workers.

A seeded set of random interval plants (n = 2..4, l and m in {1, 2}, α spread over
(0, 2), unstable nominal plants, 2-12 uncertain entries, radii from 1 % to 30 %) plus
the paper's two examples.  For each method and n_c in {0, 1}: one sweep task that runs
``folmi.design`` (which verifies), then an independent re-verification of every certified
controller with fresh samples and seed (a refuted certificate would be a bug).  The same
sweep runs once per ``--workers`` count, each on its own LocalCluster (worker processes
warmed up before the clock starts); the table is the last run's, and the verdicts of the
runs are compared.  Prints Markdown.

    python benchmarks/design_suite.py [--plants 4] [--methods paper,...,auto] [--orders 0,1]
                                      [--workers 1,2] [--nominal-check] [--full]
                                      [--out FILE] [--csv FILE]

``--full``: the whole suite (40 random plants, --nominal-check), about 15 min per worker
count on 2 cores.  ``--nominal-check``: for every plant and order that ``auto`` leaves
uncertified, run ``auto`` on the nominal plant (radii 0: scale 0 in the sweep) too: if even
that fails, no controller of that order was found for the plant without uncertainty.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from machine import results

import folmi
from folmi.models import IntervalMatrix, IntervalPlant
from folmi.stability import matignon_margin

METHODS = ("paper", "exact", "scaled", "vertex", "iterative", "auto")
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
RECHECK = {"samples": 20_000, "seed": 987_654}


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


def local_client(workers: int):
    """A LocalCluster of ``workers`` processes, warmed up (see :func:`_warm_up`)."""
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=None,
                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    client = Client(cluster)
    client.wait_for_workers(workers)
    client.run(_warm_up)
    return client, cluster


def _warm_up() -> None:
    """Import folmi and make one small design in a worker (CVXPY and the solver load lazily)."""
    import folmi.sweep

    one = IntervalMatrix(np.array([[0.9]]), np.array([[1.1]]))
    folmi.design(IntervalPlant(0.8, one, one, np.eye(1), "warm-up"), 0, method="paper",
                 samples=10)


def verdict_cell(row) -> str:
    """The suite's verdict of one sweep row (as before the sweep: 'skipped' for a ValueError,
    e.g. too many vertices for "vertex"; 'REFUTED (...)' if the re-check disagrees)."""
    v = row["verdict"]
    if v == "error":
        return "skipped" if row["error"].startswith("ValueError") else "error"
    if v == "certified" and row["recheck_verdict"] != "certified":
        return f"REFUTED ({row['recheck_verdict']})"
    return v


def run(count: int, methods: list[str], orders: list[int], worker_counts: list[int], out,
        nominal_check: bool = False, csv_out: str | None = None) -> None:
    ps = plants(count)
    print(f"{len(ps)} plants, methods {', '.join(methods)}, orders {orders}.", file=out,
          flush=True)
    runs = []  # (workers, start s, DataFrame)
    for i, w in enumerate(worker_counts):
        t0 = time.perf_counter()
        client, cluster = local_client(w)
        start = time.perf_counter() - t0
        try:
            print(f"design_suite: sweep on {w} worker{'s' * (w != 1)}", file=sys.stderr)
            last = i == len(worker_counts) - 1
            df = folmi.sweep(ps, orders=orders, scale=[1.0], methods=methods, client=client,
                             recheck=RECHECK, progress=True, out=csv_out if last else None)
            runs.append((w, start, df))
            if last:
                table(df, ps, methods, orders, out)
                if nominal_check:
                    check_nominal(df, ps, orders, client, out)
        finally:
            client.close()
            cluster.close()
    timings(runs, out)


def table(df, ps: list[IntervalPlant], methods: list[str], orders: list[int], out) -> None:
    print("\n| plant | n | l | m | alpha | k | n_c | " + " | ".join(methods) + " |", file=out)
    print("|---" * (7 + len(methods)) + "|", file=out)
    rows = {(r["plant_name"], r["order"], r["method"]): r for r in df.to_dict("records")}
    for p in ps:
        for nc in orders:
            cells = []
            for meth in methods:
                r = rows[(p.name, nc, meth)]
                sel = f" ({r['selected_method']})" if r["selected_method"] else ""
                dt = r["seconds"] if math.isnan(r["design_seconds"]) else r["design_seconds"]
                cells.append(f"{verdict_cell(r)}{sel} {dt:.1f}s")
            print(f"| {p.name} | {p.n} | {p.l} | {p.m} | {p.alpha:.2f} | "
                  f"{p.uncertain_entries} | {nc} | " + " | ".join(cells) + " |", file=out)
    print(f"\n## Summary ({len(ps)} plants)\n", file=out)
    head = "| method | " + " | ".join(f"certified n_c={nc}" for nc in orders)
    print(head + " | refuted | median s | worst s |", file=out)
    print("|---" * (4 + len(orders)) + "|", file=out)
    refuted = []
    for meth in methods:
        g = df[df["method"] == meth]
        cells = [g[g["order"] == nc].apply(verdict_cell, axis=1) for nc in orders]
        counts = [int((c == "certified").sum()) for c in cells]
        bad = [f"{r['plant_name']} n_c={r['order']} {meth}: {verdict_cell(r)}"
               for r in g.to_dict("records") if verdict_cell(r).startswith("REFUTED")]
        refuted += bad
        times = g["design_seconds"].fillna(g["seconds"])
        print(f"| {meth} | " + " | ".join(str(c) for c in counts)
              + f" | {len(bad)} | {statistics.median(times):.2f} | {max(times):.2f} |",
              file=out)
    print(f"\nrefuted certificates: {refuted or 'none'}", file=out, flush=True)


def check_nominal(df, ps: list[IntervalPlant], orders: list[int], client, out) -> None:
    """auto on the nominal plant (scale 0) of every plant/order pair that auto left
    uncertified."""
    auto = df[df["method"] == "auto"]
    left = [(r["plant_name"], r["order"]) for r in auto.to_dict("records")
            if verdict_cell(r) != "certified"]
    if not left:
        return
    by_name = {p.name: p for p in ps}
    found: list[tuple[str, int]] = []
    for nc in orders:
        names = [name for name, o in left if o == nc]
        if not names:
            continue
        nom = folmi.sweep([by_name[n] for n in names], orders=[nc], scale=[0.0],
                          methods=["auto"], samples=0, client=client)
        found += [(r["plant_name"], nc) for r in nom.to_dict("records")
                  if r["verdict"] == "certified"]
    found.sort(key=left.index)
    names = [f"{name} n_c={nc}" for name, nc in found]
    print(f"\nnominal check: of the {len(left)} plant/order pairs that auto left "
          f"uncertified, {len(found)} have a certified controller for the nominal plant "
          f"(radii 0): {', '.join(names) or 'none'}; for the other "
          f"{len(left) - len(found)} no controller of that order was found even "
          "without uncertainty.", file=out, flush=True)


def timings(runs, out) -> None:
    print("\n## Wall time of the sweep (LocalCluster, one thread per worker process)\n",
          file=out)
    print("| workers | tasks | wall s | sum of task s | cluster start s |", file=out)
    print("|---|---|---|---|---|", file=out)
    for w, start, df in runs:
        f = df.attrs["sweep"]
        print(f"| {w} | {f['ran']} | {f['seconds']:.1f} | {df['seconds'].sum():.1f} | "
              f"{start:.1f} |", file=out)
    if len(runs) >= 2:
        (w1, _, d1), (w2, _, d2) = runs[0], runs[-1]
        ratio = d1.attrs["sweep"]["seconds"] / d2.attrs["sweep"]["seconds"]
        pairs = list(zip(d1.to_dict("records"), d2.to_dict("records"), strict=True))
        same = sum(verdict_cell(a) == verdict_cell(b) for a, b in pairs)
        keys = ("verdict", "worst_margin", "nominal_margin", "controller")
        equal = sum(all(str(a[k]) == str(b[k]) for k in keys) for a, b in pairs)
        print(f"\nwall time {w1} worker{'s' * (w1 != 1)} / {w2} workers: {ratio:.2f}; "
              f"verdicts identical in {same} of {len(d1)} cells, verdict, margins and "
              f"controller identical in {equal} (the iterative method's budget counts LMI "
              "steps, not seconds)", file=out)
    out.flush()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plants", type=int, default=4, help="random plants (default 4)")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--orders", default="0,1")
    ap.add_argument("--workers", default="1,2", help="worker counts to time (default 1,2)")
    ap.add_argument("--full", action="store_true",
                    help="the whole suite: 40 random plants and --nominal-check")
    ap.add_argument("--out", help="also write the Markdown to this file")
    ap.add_argument("--csv", help="write the rows of the last sweep to this file (.csv)")
    ap.add_argument("--nominal-check", action="store_true",
                    help="re-run auto on the nominal plant of every uncertified pair")
    args = ap.parse_args()
    if args.full:
        args.plants, args.nominal_check = 40, True
    methods = [m for m in args.methods.split(",") if m]
    orders = [int(o) for o in args.orders.split(",")]
    workers = [int(w) for w in args.workers.split(",")]
    with results(args.out, "benchmarks/design_suite.py"):
        run(args.plants, methods, orders, workers, sys.stdout, args.nominal_check,
            csv_out=args.csv)


if __name__ == "__main__":
    main()
