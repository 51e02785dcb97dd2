"""Benchmark: one common Lyapunov matrix at every vertex of an interval closed loop.

Compares, in the same process and on the same vertex stacks,

* baseline: a straightforward CVXPY formulation with one constraint object per vertex,
  all vertices at once: maximise t subject to L_v(X) <= -t I for every vertex v,
  X >= t I (real form for the Hermitian X of Lemma 2), trace X = N, t <= 1;
* folmi: ``folmi.stability.vertex_certificate`` (same normalisation, cutting planes:
  solve on a few vertices, re-check all of them with numpy, add the violated ones).

Both certificates are re-checked here with numpy, independently of folmi's own re-check:
the table reports the largest eigenvalue of L_v(X) over all vertices (negative = holds)
and the smallest eigenvalue of X.

Cases: (a) Example 1 of the paper with the order-1 controller of Table 1 (2,048 vertices,
alpha = 0.75, Lemma 2); (b) benchmarks/data/bench-plant-4x4.toml with
benchmarks/data/bench-controller-4x4.toml (8,192 vertices, alpha = 1.3, Lemma 3).
Finally ``folmi verify`` is timed as a whole process on case (b).

Run from the repository root:  python benchmarks/verify_vertices.py
"""

from __future__ import annotations

import subprocess
import sys
import time
import warnings
from pathlib import Path

import cvxpy as cp
import numpy as np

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


def large_case() -> None:
    """`folmi verify` on 2^20 vertices (whole process): wall time and peak memory."""
    import resource

    pf, cf = "benchmarks/data/bench-plant-2e20.toml", "benchmarks/data/bench-controller-2e20.toml"
    for extra in ([], ["--vertex-limit", str(2**24)]):
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "folmi", "verify", pf, cf, *extra],
                              cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        verdict = next((ln.split(":")[1].strip() for ln in proc.stdout.splitlines()
                        if ln.strip().startswith("verdict:")), "?")
        print(f"`folmi verify {pf} {cf} {' '.join(extra)}`: 2^20 vertices, {wall:.1f} s, "
              f"peak RSS so far {rss:.0f} MB, exit {proc.returncode}, verdict {verdict}")
    # a 2^20-vertex box that one common Lyapunov matrix does not certify: zero exclusion
    pf, cf = "benchmarks/data/bench-plant-2e20-zero.toml", "examples/paper-table-1-nc1.toml"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "folmi", "verify", pf, cf], cwd=ROOT,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    kind = next((ln.split(":")[1].split(",")[0].strip() for ln in proc.stdout.splitlines()
                 if ln.strip().startswith("certificate:")), "?")
    verdict = next((ln.split(":")[1].strip() for ln in proc.stdout.splitlines()
                    if ln.strip().startswith("verdict:")), "?")
    print(f"`folmi verify {pf} {cf}`: 2^20 vertices, {wall:.1f} s, peak RSS so far "
          f"{rss:.0f} MB, exit {proc.returncode}, verdict {verdict}, certificate {kind}")


def main() -> None:
    if "--rigor-only" in sys.argv:
        return rigor_table()
    if "--large-only" in sys.argv:
        return large_case()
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
    cmd = [sys.executable, "-m", "folmi", "verify", pf, cf]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    verdict = next((ln.split(":")[1].strip() for ln in proc.stdout.splitlines()
                    if ln.strip().startswith("verdict:")), "?")
    print()
    print(f"`folmi verify {pf} {cf}` (whole process, 10,000 samples): "
          f"{wall:.2f} s, exit code {proc.returncode}, verdict {verdict}")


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
