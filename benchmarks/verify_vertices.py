"""Benchmark: one common Lyapunov matrix at every vertex of an interval closed loop.

Compares, in the same process and on the same vertex stacks,

* baseline: a straightforward CVXPY formulation with one constraint object per vertex,
  all vertices at once: maximise t subject to L_v(X) <= -t I for every vertex v,
  X >= t I (real form for the Hermitian X of Lemma 2), trace X = N, t <= 1;
* folmi: ``folmi.certificates.vertex_certificate`` (same normalisation, cutting planes:
  solve on a few vertices, re-check all of them with numpy, add the violated ones; with
  Clarabel each solve is passed to the solver directly, without CVXPY).

Both certificates are re-checked here with numpy, independently of folmi's own re-check:
the table reports the largest eigenvalue of L_v(X) over all vertices (negative = holds)
and the smallest eigenvalue of X.

Cases: (a) Example 1 of the paper with the order-1 controller of Table 1 (2,048 vertices,
alpha = 0.75, Lemma 2); (b) benchmarks/data/bench-plant-4x4.toml with
benchmarks/data/bench-controller-4x4.toml (8,192 vertices, alpha = 1.3, Lemma 3).
Then ``folmi verify`` as a whole process on 2^20 vertices
(``benchmarks/data/bench-plant-2e20.toml``, by default and with ``--vertex-limit 2^24``;
``bench-plant-2e20-zero.toml``, certified by zero exclusion) and on case (b): wall time, CPU
time and peak resident memory of each process (``/usr/bin/time``).

Run from the repository root:  python benchmarks/verify_vertices.py [--out FILE]
(``--rigor-only``, ``--large-only``: one part)
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import warnings
from pathlib import Path

import cvxpy as cp
import numpy as np
from machine import results

import folmi
from folmi.certificates import rigorous_vertex_check, vertex_certificate

ROOT = Path(__file__).resolve().parent.parent
CASES = [
    ("(a) Example 1, Table 1 n_c=1", "examples/paper-example-1.toml",
     "examples/paper-table-1-nc1.toml"),
    ("(b) 4x4 plant, order-1 controller", "benchmarks/data/bench-plant-4x4.toml",
     "benchmarks/data/bench-controller-4x4.toml"),
]
SOLVER = "CLARABEL"


def vertex_stack(plant_file: str, controller_file: str):
    plant = folmi.load_plant(ROOT / plant_file)
    ctrl = folmi.load_controller(ROOT / controller_file, plant)
    Av, Bv = plant.vertices()
    return plant, folmi.closed_loop_batch(Av, Bv, plant.C, ctrl)


def lemma_matrix(A: np.ndarray, X: np.ndarray, alpha: float) -> np.ndarray:
    """Lemma 2 (alpha < 1, X Hermitian) or Lemma 3 (alpha >= 1, X real) matrix, numpy."""
    if alpha < 1:
        theta = (1 - alpha) * np.pi / 2
        Q = 2 * np.real(np.exp(1j * theta) * X)
        return A @ Q + Q.T @ A.T
    theta = np.pi - alpha * np.pi / 2
    s, c = np.sin(theta), np.cos(theta)
    AX = np.real(A @ X)
    S, D = AX + AX.T, AX - AX.T
    return np.block([[s * S, -c * D], [c * D, s * S]])


def recheck(As: np.ndarray, X: np.ndarray | None, alpha: float) -> tuple[float, float]:
    """(max over vertices of the largest eigenvalue of L_v(X), smallest eigenvalue of X)."""
    if X is None:
        return float("inf"), float("-inf")
    worst = max(float(np.linalg.eigvalsh(lemma_matrix(A, X, alpha))[-1]) for A in As)
    XR, XI = np.real(X), np.imag(X)
    pos = np.block([[XR, -XI], [XI, XR]]) if np.iscomplexobj(X) else XR
    return worst, float(np.linalg.eigvalsh(pos)[0])


def baseline(As: np.ndarray, alpha: float) -> tuple[np.ndarray | None, str, float, float]:
    """The straightforward formulation: one LMI constraint object per vertex."""
    t0 = time.perf_counter()
    N = As.shape[-1]
    t = cp.Variable()
    XR = cp.Variable((N, N), symmetric=True)
    cons = [cp.trace(XR) == N, t <= 1]
    if alpha < 1:
        XI = cp.Variable((N, N))
        theta = (1 - alpha) * np.pi / 2
        Q = 2 * (np.cos(theta) * XR - np.sin(theta) * XI)
        cons += [XI + XI.T == 0, cp.bmat([[XR, -XI], [XI, XR]]) >> t * np.eye(2 * N)]
        for A in As:
            AQ = A @ Q
            cons.append(AQ + AQ.T << -t * np.eye(N))
    else:
        XI = None
        theta = np.pi - alpha * np.pi / 2
        s, c = np.sin(theta), np.cos(theta)
        cons.append(XR >> t * np.eye(N))
        for A in As:
            AX = A @ XR
            S, D = AX + AX.T, AX - AX.T
            cons.append(cp.bmat([[s * S, -c * D], [c * D, s * S]]) << -t * np.eye(2 * N))
    prob = cp.Problem(cp.Maximize(t), cons)
    built = time.perf_counter() - t0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.solve(solver=SOLVER)
    seconds = time.perf_counter() - t0
    X = None
    if XR.value is not None:
        X = XR.value if XI is None else XR.value + 1j * XI.value
    return X, str(prob.status), built, seconds


def rigor_cost(pf: str, cf: str) -> tuple[float, float, float, float, bool]:
    """(verify s, plain numpy re-check s, rigorous check s, exact confirmation s, holds)."""
    from folmi.exact import classify_member

    plant = folmi.load_plant(ROOT / pf)
    ctrl = folmi.load_controller(ROOT / cf, plant)
    t0 = time.perf_counter()
    v = folmi.verify(plant, ctrl)
    t_verify = time.perf_counter() - t0
    Av, Bv = plant.vertices()
    As = folmi.closed_loop_batch(Av, Bv, plant.C, ctrl)
    X = v.certificate.P
    t0 = time.perf_counter()
    recheck(As, X, plant.alpha)
    t_plain = time.perf_counter() - t0
    t0 = time.perf_counter()
    rig = rigorous_vertex_check(plant, ctrl, X, plant.alpha)
    t_rig = time.perf_counter() - t0
    t0 = time.perf_counter()
    classify_member(Av[0], Bv[0], plant.C, ctrl, plant.alpha)  # one exact member, for scale
    t_exact = time.perf_counter() - t0
    return t_verify, t_plain, t_rig, t_exact, rig.holds and v.verdict == "certified"


def timed_process(cmd: list[str]) -> tuple[subprocess.CompletedProcess, float, float, float]:
    """(the finished process, wall s, CPU s, peak RSS MB) of one command, measured by
    ``/usr/bin/time`` around it: the child of a small process, so its peak RSS is its own
    (a child forked from this process, which holds the baseline's gigabytes, would report
    the parent's resident pages as its own until it execs)."""
    import shutil
    import tempfile

    gnu_time = shutil.which("time", path="/usr/bin:/bin")
    with tempfile.NamedTemporaryFile("r", suffix=".time") as rec:
        full = [gnu_time, "-f", "%e %U %S %M", "-o", rec.name, *cmd] if gnu_time else cmd
        t0 = time.perf_counter()
        proc = subprocess.run(full, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if not gnu_time:  # no /usr/bin/time: CPU and memory unknown
            return proc, wall, float("nan"), float("nan")
        e, u, sy, m = rec.read().split()[-4:]
    return proc, float(e), float(u) + float(sy), float(m) / 1024


def _line(proc: subprocess.CompletedProcess, key: str) -> str:
    return next((ln.split(":", 1)[1].strip() for ln in proc.stdout.splitlines()
                 if ln.strip().startswith(key + ":")), "?")


def large_case() -> None:
    """`folmi verify` on 2^20 vertices (whole process): wall and CPU time, peak memory."""
    print()
    print("| `folmi verify` (whole process) | vertices | wall s | CPU s | peak RSS MB | exit | "
          "verdict | certificate |")
    print("|---|---:|---:|---:|---:|---:|---|---|")
    runs = [("benchmarks/data/bench-plant-2e20.toml", "benchmarks/data/bench-controller-2e20.toml",
             []),
            ("benchmarks/data/bench-plant-2e20.toml", "benchmarks/data/bench-controller-2e20.toml",
             ["--vertex-limit", str(2**24)]),
            ("benchmarks/data/bench-plant-2e20-zero.toml", "examples/paper-table-1-nc1.toml", [])]
    for pf, cf, extra in runs:
        proc, wall, cpu, rss = timed_process([sys.executable, "-u", "-c", _RUN, pf, cf, *extra])
        nv = folmi.load_plant(ROOT / pf).vertex_count
        kind = _line(proc, "certificate").split(",")[0].split(" ")[0]
        print(f"| `{pf} {cf}{' ' + ' '.join(extra) if extra else ''}` | {nv:,} | {wall:.1f} | "
              f"{cpu:.1f} | {rss:.0f} | {proc.returncode} | {_line(proc, 'verdict')} | "
              f"{kind} |", flush=True)


# the folmi command line in a child whose own resource use os.wait4 reports
_RUN = "import sys; from folmi.cli import main; sys.exit(main(['verify', *sys.argv[1:]]))"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="also write the results (Markdown) to this file")
    ap.add_argument("--rigor-only", action="store_true")
    ap.add_argument("--large-only", action="store_true")
    args = ap.parse_args()
    with results(args.out, "benchmarks/verify_vertices.py"):
        if args.rigor_only:
            return rigor_table()
        if args.large_only:
            return large_case()
        run()


def run() -> None:
    # warm-up (imports, CVXPY/Clarabel first-call costs) on a tiny problem, not timed
    plant, As = vertex_stack(*CASES[0][1:])
    vertex_certificate(As[:4], plant.alpha, SOLVER)
    baseline(As[:4], plant.alpha)

    rows = []
    for label, pf, cf in CASES:
        plant, As = vertex_stack(pf, cf)
        t0 = time.perf_counter()
        cert = vertex_certificate(As, plant.alpha, SOLVER)
        t_folmi = time.perf_counter() - t0
        f_eig, f_p = recheck(As, cert.P, plant.alpha)
        Xb, status, built, t_base = baseline(As, plant.alpha)
        b_eig, b_p = recheck(As, Xb, plant.alpha)
        rows.append((label, len(As), plant.alpha, t_base, built, status, t_folmi,
                     cert.iterations, cert.active_vertices, b_eig, b_p, f_eig, f_p))
        print(f"done: {label}", file=sys.stderr, flush=True)

    print("| case | vertices | alpha | baseline s (build) | baseline status | folmi s "
          "(solves, active) | ratio | baseline max eig / min eig X | folmi max eig / min eig X |")
    print("|---|---:|---:|---:|---|---:|---:|---:|---:|")
    for (label, K, alpha, tb, built, status, tf, its, act, be, bp, fe, fp) in rows:
        print(f"| {label} | {K} | {alpha:g} | {tb:.2f} ({built:.2f}) | {status} | "
              f"{tf:.3f} ({its}, {act}) | {tb / tf:.0f}x | {be:.3e} / {bp:.3e} | "
              f"{fe:.3e} / {fp:.3e} |")

    rigor_table()
    large_case()
    _, pf, cf = CASES[-1]
    proc, wall, cpu, rss = timed_process([sys.executable, "-u", "-c", _RUN, pf, cf])
    print()
    print(f"`folmi verify {pf} {cf}` (whole process, 10,000 samples): {wall:.2f} s wall, "
          f"{cpu:.2f} s CPU, peak RSS {rss:.0f} MB, exit code {proc.returncode}, verdict "
          f"{_line(proc, 'verdict')}")


def rigor_table() -> None:
    """The cost of the rigorous re-check beside folmi verify, in the same process."""
    print()
    print("| case | vertices | folmi verify s | plain numpy re-check s | rigorous check s | "
          "share of verify | one exact member s | rigorous verdict |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for label, pf, cf in CASES:
        tv, tp, tr, te, ok = rigor_cost(pf, cf)
        nv = folmi.load_plant(ROOT / pf).vertex_count
        print(f"| {label} | {nv} | {tv:.3f} | {tp:.4f} | {tr:.4f} | "
              f"{100 * tr / (tv - tr):.1f}% | {te:.4f} | {'certified' if ok else 'not'} |")


if __name__ == "__main__":
    main()
