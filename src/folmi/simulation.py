"""Time responses of linear fractional-order systems: exact where possible, fast elsewhere.

The system is D^α x = A x + B u(t), y = C x with the Caputo derivative, 0 < α < 2,
x(0) = x0 and, when 1 < α < 2, x'(0) = dx0.  Its Volterra form is

    x(t) = x0 + t dx0 + 1/Γ(α) ∫_0^t (t - s)^(α-1) (A x(s) + B u(s)) ds.

Methods (``method=``):

``exact``
    u = 0 or a constant (step) input applied at t = 0:
    x(t) = E_α(A t^α) x0 + t E_{α,2}(A t^α) dx0 + t^α E_{α,α+1}(A t^α) B u0, with the matrix
    Mittag-Leffler function built from the scalar one of :mod:`pymittagleffler` (Garrappa's
    optimal parabolic contour).  Route ``eig``: A = V Λ V⁻¹ when cond(V) <= ``EIG_COND_MAX``;
    route ``schur-parlett`` otherwise: complex Schur form, eigenvalues grouped in clusters
    (Davies & Higham), each cluster block by a Taylor series whose coefficients are Cauchy
    integrals on a circle (FFT of ``ML_SAMPLES`` values), the coupling by block Parlett
    recurrences (Sylvester equations).  Cost O(N n) scalar evaluations (eig) or
    O(N n ML_SAMPLES) plus O(N n^3) (schur-parlett) for N time points; accuracy about 1e-13.
``trapezoid``
    Product-integration trapezoidal rule (Garrappa, Math. Comput. Simul. 110 (2015) 96;
    his FDE_PI2_IM), implicit, on a uniform grid.  Order 2 for smooth solutions; as the
    solution behaves like t^α near 0, the error at a fixed t > 0 is O(h^min(2, 1+α)) and the
    sup-norm error over the first steps converges more slowly (measured: 1.5 for α = 0.75).
    For a linear system the whole scheme is one lower-triangular block-Toeplitz system; in
    the complex Schur basis of A it is triangular, and each mode's scalar Toeplitz system is
    solved by an FFT power-series inversion (Newton iteration): O(n N log N + n^2 N), no loop
    over the steps, no eigenvectors (robust for defective A), stable on stiff problems.
``trapezoid-direct``
    The same scheme step by step with full-memory history sums: O(n^2 N^2).  For validation.
``auto``
    ``exact`` when the input is zero or constant, otherwise ``trapezoid``.

Mixed orders (``alpha`` = one order per state, non-commensurate): ``exact`` for A
block-diagonal between states of different orders (each block by its own Mittag-Leffler
function); ``trapezoid`` applies each state's own product-trapezoid weights, which gives one
block lower-triangular Toeplitz system (I − Σ_t w_t(ζ) P_t) X(ζ) = R(ζ), solved by Newton's
iteration for the inverse of the matrix power series with FFT products (O(n^3 N + n^2 N log
N), no loop over the steps); ``trapezoid-direct`` by forward substitution.
:func:`simulate_closed_loop` also takes integer-order controllers (states of order 1) and
discrete ones (sampled-data loop: y sampled, u held; the held input is integrated with the
exact weights ((i+1)^α − i^α)/Γ(α+1)).

The result is a :class:`SimulationResult`, a :class:`control.TimeResponseData` whose extra
attributes ``method``, ``ml_route`` (``"eig"``, ``"schur-parlett"`` or ``None``), ``alpha``
and ``info`` (a dict with the same facts and a few more) say how it was computed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import control
import numpy as np
import scipy.fft as sfft
import scipy.linalg as sla
import scipy.special as sps
from numpy.typing import ArrayLike
from pymittagleffler import mittag_leffler

from . import defaults, validate
from .models import Controller, IntervalPlant, closed_loop

__all__ = [
    "EIG_COND_MAX",
    "METHODS",
    "ML_ROUTES",
    "SimulationResult",
    "choose_ml_route",
    "mittag_leffler_matrix",
    "resolve_member",
    "simulate",
    "simulate_closed_loop",
    "trapezoid_weights",
]

METHODS = ("auto", "exact", "trapezoid", "trapezoid-direct")
ML_ROUTES = ("auto", "eig", "schur-parlett")
EIG_COND_MAX = 1e4  # eigenvector condition number above which the Schur-Parlett route is used
CLUSTER_DELTA = 0.1  # eigenvalues closer than this (chained) form one Schur-Parlett cluster
ML_SAMPLES = 32  # points on the Cauchy circle for the Taylor coefficients of a cluster block

InputLike = None | float | Sequence[float] | np.ndarray | Callable[[float], Any]


class SimulationResult(control.TimeResponseData):
    """A :class:`control.TimeResponseData` with how it was computed.

    Attributes (besides python-control's ``time``, ``states`` (n, N+1), ``outputs``,
    ``inputs``): ``method`` (``"exact"``, ``"trapezoid"`` or ``"trapezoid-direct"``),
    ``ml_route`` (``"eig"``, ``"schur-parlett"``, ``"mixed"``, or ``None`` for time
    stepping), ``alpha`` (a number, or the (n,) orders of a mixed-order system) and ``info``
    (dict: method, ml_route, alpha, steps, h, eigenvector condition number, mixed_orders, ...).
    """

    method: str
    ml_route: str | None
    alpha: float
    info: dict


# ---------------------------------------------------------------------------- validation


def _matrix(value, name: str, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    return validate.matrix(value, name, rows, cols, allow_empty=True)


def _vector(value, name: str, n: int) -> np.ndarray:
    return validate.vector(value, name, n)


def _alpha(alpha) -> float:
    return validate.alpha(alpha)


def _grid(t_final, steps, t) -> tuple[np.ndarray, bool]:
    """The time grid (N+1,) and whether it is uniform and starts at 0."""
    if t is not None:
        if t_final is not None or steps is not None:
            raise ValueError("give either t or (t_final, steps), not both")
        tt = np.array(t, dtype=float).reshape(-1)
        if tt.size < 2:
            raise ValueError("t must have at least 2 time points")
        if not np.all(np.isfinite(tt)):
            raise ValueError("t has a non-finite entry (NaN or Inf)")
        if tt[0] < 0 or np.any(np.diff(tt) <= 0):
            raise ValueError("t must be strictly increasing and >= 0")
        h = tt[-1] / (tt.size - 1)
        uniform = bool(tt[0] == 0 and np.allclose(np.diff(tt), h, rtol=1e-9, atol=0))
        return tt, uniform
    if t_final is None:
        raise ValueError("give t_final (with steps) or the time grid t")
    try:
        tf = float(t_final)
    except (TypeError, ValueError):
        raise ValueError(f"t_final must be a number, got {t_final!r}") from None
    if not math.isfinite(tf) or tf <= 0:
        raise ValueError(f"t_final must be a finite number > 0, got {t_final}")
    steps = 1000 if steps is None else steps
    if isinstance(steps, bool) or not float(steps).is_integer():
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    if int(steps) < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps}")
    return np.linspace(0.0, tf, int(steps) + 1), True


def _input(u: InputLike, t: np.ndarray, l: int) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(samples (N+1, l) or None, constant value (l,) or None) for the input ``u``."""
    if u is None:
        return None, None
    if l == 0:
        raise ValueError("an input u was given but the system has no input (B is None)")
    if callable(u):
        try:
            vals = np.array([np.broadcast_to(np.asarray(u(tk), float), (l,)) for tk in t])
        except ValueError as exc:
            raise ValueError(f"u(t) must return a number or {l} numbers: {exc}") from None
    else:
        arr = np.array(u, dtype=float)
        if arr.ndim == 0 or (arr.ndim == 1 and arr.size == l):
            vals = np.broadcast_to(arr.reshape(-1), (t.size, l)).copy()
        elif arr.ndim == 1 and l == 1 and arr.size == t.size:
            vals = arr.reshape(-1, 1)
        elif arr.ndim == 2 and arr.shape == (t.size, l):
            vals = arr
        else:
            raise ValueError(
                f"u must be a constant (a number or {l} numbers), samples of shape "
                f"({t.size}, {l}) on the time grid, or a callable; got shape {arr.shape}"
            )
    if not np.all(np.isfinite(vals)):
        raise ValueError("u has a non-finite value (NaN or Inf)")
    const = vals[0].copy() if np.all(vals == vals[0]) else None
    return vals, const


# --------------------------------------------------------------- matrix Mittag-Leffler


SERIES_RADIUS = 0.5  # |z| below which E_{α,β}(z) is summed from its power series
_SERIES_TERMS = 64  # 0.5^64 / min Γ < 1e-19


def _ml(z: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """Scalar E_{α,β}(z) = Σ_k z^k / Γ(αk + β) elementwise (complex array of any shape).

    pymittagleffler for |z| >= SERIES_RADIUS; the power series below it, because
    pymittagleffler 0.1 loses accuracy there in some cases (measured: E_{1,2}(0) = nan,
    E_{1,2}(1e-12) wrong by 1e-4, E_{0.75,1.75}(1e-12) by 2e-13).
    """
    shape = np.shape(z)
    z = np.asarray(z, dtype=complex).reshape(-1)
    out = np.empty_like(z)
    near = np.abs(z) < SERIES_RADIUS
    if np.any(~near):
        out[~near] = mittag_leffler(z[~near], alpha, beta)
    if np.any(near):
        rg = sps.rgamma(alpha * np.arange(_SERIES_TERMS) + beta)  # 1/Γ(αk + β)
        zn, acc = z[near], np.zeros(int(near.sum()), dtype=complex)
        for k in range(_SERIES_TERMS - 1, -1, -1):  # Horner
            acc = acc * zn + rg[k]
        out[near] = acc
    return out.reshape(shape)


def _eig(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    lam, V = np.linalg.eig(A)
    cond = float(np.linalg.cond(V)) if A.shape[0] else 1.0
    return lam, V, cond if math.isfinite(cond) else math.inf


def choose_ml_route(A: ArrayLike) -> str:
    """``"eig"`` if A's eigenvector matrix has condition number <= EIG_COND_MAX, else
    ``"schur-parlett"`` (the route ``mittag_leffler_matrix(route="auto")`` takes)."""
    A = _matrix(A, "A")
    return "eig" if _eig(A)[2] <= EIG_COND_MAX else "schur-parlett"


def _clusters(lam: np.ndarray, delta: float) -> np.ndarray:
    """Cluster label per eigenvalue: connected components of |λi - λj| <= delta."""
    n = lam.size
    labels = -np.ones(n, dtype=int)
    current = 0
    for i in range(n):
        if labels[i] >= 0:
            continue
        labels[i] = current
        stack = [i]
        while stack:
            k = stack.pop()
            near = np.flatnonzero((np.abs(lam - lam[k]) <= delta) & (labels < 0))
            labels[near] = current
            stack.extend(near.tolist())
        current += 1
    return labels


def _ordered_schur(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[slice]]:
    """Complex Schur form A = Q T Qᴴ with each eigenvalue cluster contiguous on diag(T)."""
    T, Q = sla.schur(A.astype(complex), output="complex")
    labels = _clusters(np.diag(T).copy(), CLUSTER_DELTA)
    order = sorted(range(len(labels)), key=lambda i: (labels[i], i))
    target = labels[order]
    current = list(labels)
    for p in range(len(current)):  # move the first eigenvalue of the wanted cluster to p
        q = next(k for k in range(p, len(current)) if current[k] == target[p])
        if q != p:
            T, Q, info = sla.lapack.ztrexc(T, Q, q + 1, p + 1)
            if info != 0:
                raise np.linalg.LinAlgError(f"Schur reordering failed (ztrexc info {info})")
            current.insert(p, current.pop(q))
    blocks, start = [], 0
    for p in range(1, len(current) + 1):
        if p == len(current) or current[p] != current[start]:
            blocks.append(slice(start, p))
            start = p
    return np.triu(T), Q, blocks


def _ml_block(Tb: np.ndarray, alpha: float, beta: float, s: np.ndarray) -> np.ndarray:
    """E_{α,β}(s_k Tb) for an upper-triangular cluster block Tb (p, p): shape (K, p, p).

    Taylor series about the cluster mean σ: E(s Tb) = Σ_j c_j (s (Tb - σ I))^j, with
    c_j = (1/2πi) ∮ E(w) (w - sσ)^(-j-1) dw on the circle |w - sσ| = R, by the trapezoid
    rule on ML_SAMPLES points (an FFT); R = max(1, 4 s ρ) with ρ the cluster radius.
    """
    p = Tb.shape[0]
    if p == 1:
        return _ml(s * Tb[0, 0], alpha, beta)[:, None, None]
    lam = np.diag(Tb)
    sigma = lam.mean()
    rho = float(np.max(np.abs(lam - sigma)))
    R = np.maximum(1.0, 4.0 * s * rho)  # (K,)
    M = ML_SAMPLES
    circle = np.exp(2j * np.pi * np.arange(M) / M)
    w = (s * sigma)[:, None] + R[:, None] * circle[None, :]  # (K, M)
    coef = sfft.fft(_ml(w, alpha, beta), axis=1) / M  # c_j R^j, (K, M)
    X = (s / R)[:, None, None] * (Tb - sigma * np.eye(p))[None]  # (K, p, p)
    out = np.broadcast_to(coef[:, -1, None, None] * np.eye(p), X.shape).copy()
    for j in range(M - 2, -1, -1):  # Horner: Σ_j (c_j R^j) X^j
        out = out @ X
        out += coef[:, j, None, None] * np.eye(p)
    return out


def _ml_schur_parlett(A: np.ndarray, alpha: float, beta: float, s: np.ndarray) -> np.ndarray:
    """E_{α,β}(s_k A) for each scale s_k by block Schur-Parlett: shape (K, n, n) complex."""
    n = A.shape[0]
    T, Q, blocks = _ordered_schur(A)
    K = s.size
    F = np.zeros((K, n, n), dtype=complex)
    for b in blocks:
        F[:, b, b] = _ml_block(T[b, b], alpha, beta, s)
    nb = len(blocks)
    for d in range(1, nb):  # block superdiagonals: T_ii F_ij - F_ij T_jj = RHS (Parlett)
        for i in range(nb - d):
            j = i + d
            bi, bj = blocks[i], blocks[j]
            rhs = F[:, bi, bi] @ T[bi, bj] - T[bi, bj] @ F[:, bj, bj]
            for k in range(i + 1, j):
                bk = blocks[k]
                rhs += F[:, bi, bk] @ T[bk, bj] - T[bi, bk] @ F[:, bk, bj]
            Ti, Tj = T[bi, bi], T[bj, bj]
            pi, pj = Ti.shape[0], Tj.shape[0]
            L = np.kron(Ti, np.eye(pj)) - np.kron(np.eye(pi), Tj.T)  # row-major vec
            sol = np.linalg.solve(L, rhs.reshape(K, pi * pj).T).T
            F[:, bi, bj] = sol.reshape(K, pi, pj)
    return Q[None] @ F @ Q.conj().T[None]


def mittag_leffler_matrix(
    A: ArrayLike,
    alpha: float,
    beta: float = 1.0,
    *,
    scale: float | ArrayLike = 1.0,
    route: str = "auto",
) -> np.ndarray:
    """The matrix Mittag-Leffler function E_{α,β}(s A).

    A: (n, n) real; scale s: a number or an array (K,) of numbers; route: ``"auto"``,
    ``"eig"`` or ``"schur-parlett"`` (see the module docstring).  Returns (n, n), or
    (K, n, n) for an array of scales; real when A is real.
    """
    A = _matrix(A, "A")
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be square, got shape {A.shape}")
    alpha = _alpha(alpha)
    route = _route(A, route)[0]
    s = np.asarray(scale, dtype=float)
    ss = s.reshape(-1)
    if route == "eig":
        lam, V, _ = _eig(A)
        E = _ml(ss[:, None] * lam[None, :], alpha, beta)  # (K, n)
        F = (V[None] * E[:, None, :]) @ np.linalg.inv(V)[None]  # V diag(E) V⁻¹
    else:
        F = _ml_schur_parlett(A, alpha, beta, ss)
    F = F.real
    return F[0] if s.ndim == 0 else F


def _route(A: np.ndarray, route: str) -> tuple[str, float]:
    if route not in ML_ROUTES:
        raise ValueError(f"ml_route must be one of {', '.join(ML_ROUTES)}, got {route!r}")
    cond = _eig(A)[2]
    if route == "auto":
        route = "eig" if cond <= EIG_COND_MAX else "schur-parlett"
    return route, cond


def _exact(A, alpha, t, terms, route) -> np.ndarray:
    """Σ t^p E_{α,β}(A t^α) v over terms (β, p, v): states (N+1, n)."""
    s = t**alpha
    x = np.zeros((t.size, A.shape[0]))
    if route == "eig":
        lam, V, _ = _eig(A)
        for beta, p, v in terms:
            c = np.linalg.solve(V, v.astype(complex))
            E = _ml(s[:, None] * lam[None, :], alpha, beta)  # (N+1, n)
            x += (t**p)[:, None] * ((E * c[None, :]) @ V.T).real  # V E(Λ s) V⁻¹ v
    else:
        for beta, p, v in terms:
            F = _ml_schur_parlett(A, alpha, beta, s)
            x += (t**p)[:, None] * (F @ v.astype(complex)).real
    x[t == 0] = terms[0][2]  # E_α(0) = I exactly; the other terms vanish at t = 0
    return x


# ---------------------------------------------------------- product-integration trapezoid


def _binom(p: float, jmax: int) -> np.ndarray:
    """Generalised binomial coefficients C(p, j), j = 0..jmax."""
    c = np.ones(jmax + 1)
    for j in range(1, jmax + 1):
        c[j] = c[j - 1] * (p - j + 1) / j
    return c


def trapezoid_weights(alpha: float, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Weights of the product trapezoidal rule, times Γ(α+2), are returned divided by it.

    Returns (a, a_start): a (N+1,) with a_0 = 1/Γ(α+2) and
    a_k = ((k+1)^(α+1) - 2 k^(α+1) + (k-1)^(α+1)) / Γ(α+2), and a_start (N+1,) with
    a_start[n] = ((n-1)^(α+1) - n^α (n - α - 1)) / Γ(α+2) (the weight of f_0 at step n,
    a_start[0] unused = 0).  Large k use the binomial series, so no cancellation occurs.
    """
    p = alpha + 1.0
    k = np.arange(N + 1, dtype=float)
    a = np.empty(N + 1)
    a[0] = 1.0
    small = k < 16
    ks = k[small][1:]
    a[1 : ks.size + 1] = (ks + 1) ** p - 2 * ks**p + (ks - 1) ** p
    kl = k[~small]
    if kl.size:  # k^p [(1+x)^p + (1-x)^p - 2] = 2 k^p Σ_j C(p, 2j) x^(2j), x = 1/k
        x2 = (1.0 / kl) ** 2
        cb = _binom(p, 40)
        acc = np.zeros_like(kl)
        for j in range(20, 0, -1):
            acc = (acc + cb[2 * j]) * x2
        a[~small] = 2 * kl**p * acc
    a_start = np.zeros(N + 1)
    ns = k[1:][k[1:] < 16]
    a_start[1 : ns.size + 1] = (ns - 1) ** p - ns**alpha * (ns - alpha - 1)
    nl = k[16:]
    if nl.size:  # n^p [(1-x)^p - 1 + p x] = n^p Σ_{j>=2} C(p, j) (-x)^j, x = 1/n
        x = -1.0 / nl
        cb = _binom(p, 40)
        acc = np.zeros_like(nl)
        for j in range(40, 1, -1):
            acc = (acc + cb[j]) * x
        a_start[16:] = nl**p * acc * x
    g = math.gamma(alpha + 2)
    return a / g, a_start / g


def _fft_len(n: int) -> int:
    """A fast FFT length >= n (a product of small primes)."""
    return sfft.next_fast_len(max(n, 1), real=False)


def _series_inverse(mu: np.ndarray, a: np.ndarray, N: int) -> np.ndarray:
    """g_i (N,) with (1 - μ_i a(ζ)) g_i(ζ) = 1 mod ζ^N for each μ_i, by Newton iteration
    g <- g - g (c g - 1) doubling the length (FFT products): returns (len(μ), N)."""
    c0 = 1.0 - mu * a[0]
    g = (1.0 / c0)[:, None].astype(complex)
    m = 1
    while m < N:
        m2 = min(2 * m, N)
        L = _fft_len(m2 + m)
        Ahat = sfft.fft(a[:m2], L)
        C = 1.0 - mu[:, None] * Ahat[None, :]  # FFT of c mod ζ^m2 (the 1 is δ_0)
        G = sfft.fft(g, L, axis=1)
        e = sfft.ifft(C * G, axis=1)[:, m:m2]  # c g = 1 + ζ^m e + ...
        D = np.zeros((mu.size, L), dtype=complex)
        D[:, m:m2] = e
        corr = sfft.ifft(G * sfft.fft(D, axis=1), axis=1)[:, m:m2]
        g = np.concatenate([g, -corr], axis=1)
        m = m2
    return g[:, :N]


def _trapezoid_fft(A, B, alpha, h, N, x0, dx0, uvals) -> np.ndarray:
    """Product trapezoidal rule on t_n = n h, n = 0..N, via Schur + FFT: states (N+1, n).

    x_n = x0 + t_n dx0 + h^α [ã_n f_0 + Σ_{j=1}^n a_{n-j} f_j], f_j = A x_j + B u_j.
    In the Schur basis A = Q T Qᴴ, with s_k = Qᴴ x_{k+1}: (I - h^α T a(ζ)) s(ζ) = ρ(ζ).
    """
    n = A.shape[0]
    a, a_start = trapezoid_weights(alpha, N)
    T, Q = sla.schur(A.astype(complex), output="complex")
    T = np.triu(T)
    QH = Q.conj().T
    ha = h**alpha
    mu = ha * np.diag(T)
    c0 = 1.0 - mu * a[0]
    if np.any(np.abs(c0) < 1e-12):
        raise ValueError("step too large: 1 - h^α λ/Γ(α+2) = 0 for an eigenvalue λ; use more steps")
    g = _series_inverse(mu, a, N)
    L = _fft_len(2 * N)
    Ghat = sfft.fft(g, L, axis=1)
    # FFT of g_i * a mod ζ^N: from (1 - μ_i a) g_i = 1 it is (g_i - 1)/μ_i, used when |λ_i|
    # is not small (the division costs about eps/|λ_i|); otherwise by an FFT product
    GAhat = np.empty_like(Ghat)
    big = np.abs(np.diag(T)) >= 1e-2
    GAhat[big] = (Ghat[big] - 1.0) / mu[big, None]
    if not np.all(big):
        ga = sfft.ifft(Ghat[~big] * sfft.fft(a[:N], L)[None, :], axis=1)[:, :N]
        GAhat[~big] = sfft.fft(ga, L, axis=1)
    tn = h * np.arange(1, N + 1)
    f0 = A @ x0
    Bu = None
    if uvals is not None:
        f0 = f0 + B @ uvals[0]
        Bu = (QH @ (B @ uvals[1:].T)).astype(complex)  # (n, N): Qᴴ B u_j, j = 1..N
    # ρ_k = Qᴴ (x0 + t dx0 + h^α ã f_0) at t_{k+1}: combine the FFTs of three scalar series
    z0, z1, zf = QH @ x0, QH @ dx0, ha * (QH @ f0)
    ones_hat = sfft.fft(np.ones(N), L)
    t_hat = sfft.fft(tn, L)
    start_hat = sfft.fft(a_start[1:], L)
    Bu_hat = sfft.fft(Bu, L, axis=1) if Bu is not None else None
    S_hat = np.zeros((n, L), dtype=complex)  # FFTs of the truncated solutions s_k
    s = np.zeros((n, N), dtype=complex)
    for i in range(n - 1, -1, -1):  # back substitution over the triangular T
        rho_hat = z0[i] * ones_hat + z1[i] * t_hat + zf[i] * start_hat
        v_hat = T[i, i + 1 :] @ S_hat[i + 1 :] if i < n - 1 else np.zeros(L, complex)
        if Bu_hat is not None:
            v_hat = v_hat + Bu_hat[i]
        s[i] = sfft.ifft(Ghat[i] * rho_hat + ha * GAhat[i] * v_hat)[:N]  # g (ρ + h^α a v)
        if i > 0:
            S_hat[i] = sfft.fft(s[i], L)
    x = np.empty((N + 1, n))
    x[0] = x0
    x[1:] = (Q @ s).real.T
    return x


def _trapezoid_direct(A, B, alpha, h, N, x0, dx0, uvals) -> np.ndarray:
    """The same scheme step by step with full-memory sums (O(n^2 N^2)): states (N+1, n)."""
    n = A.shape[0]
    a, a_start = trapezoid_weights(alpha, N)
    ha = h**alpha
    lu = sla.lu_factor(np.eye(n) - ha * a[0] * A)
    Bu = np.zeros((N + 1, n)) if uvals is None else uvals @ B.T
    x = np.empty((N + 1, n))
    f = np.empty((N + 1, n))
    x[0] = x0
    f[0] = A @ x0 + Bu[0]
    for k in range(1, N + 1):
        hist = a_start[k] * f[0] + a[k - 1 : 0 : -1] @ f[1:k]  # ã_k f_0 + Σ_{j<k} a_{k-j} f_j
        rhs = x0 + k * h * dx0 + ha * (hist + a[0] * Bu[k])
        x[k] = sla.lu_solve(lu, rhs)
        f[k] = A @ x[k] + Bu[k]
    return x


# ------------------------------------------------- mixed orders: matrix Toeplitz systems
#
# With one order per state (non-commensurate), the product trapezoid rule reads, for the
# stacked unknowns X(ζ) = Σ_k x_{k+1} ζ^k,  X = R + Σ_t w_t(ζ) P_t X  (each term t a scalar
# weight series w_t and a constant matrix P_t): a block lower-triangular Toeplitz system
# with n x n blocks.  Its matrix symbol M(ζ) = I − Σ_t w_t(ζ) P_t is inverted as a power
# series by Newton's iteration G <- G + G (I − M G), doubling the length with FFT products
# (O(n^3 N + n^2 N log N) time, O(n^2 N) memory), then X = G R.


def _rfft_len(n: int) -> int:
    return sfft.next_fast_len(max(n, 1), real=True)


def _mseries_inverse(terms: list[tuple[np.ndarray, np.ndarray]], n: int, N: int) -> np.ndarray:
    """G (N, n, n) with M(ζ) G(ζ) = I mod ζ^N, M = I − Σ_t w_t(ζ) P_t (Newton iteration)."""
    M0 = np.eye(n) - sum(w[0] * P for w, P in terms)
    if np.linalg.cond(M0) > 1e12:
        raise ValueError("step too large: the implicit step matrix I − Σ w_0 P is singular; "
                         "use more steps")
    G = np.linalg.inv(M0)[None]  # mod ζ^1
    m = 1
    while m < N:
        m2 = min(2 * m, N)
        L = _rfft_len(m2 + m)
        Gh = sfft.rfft(G, L, axis=0)  # (F, n, n)
        MG = Gh.copy()  # FFT of M G = G − Σ_t w_t P_t G
        for w, P in terms:
            MG -= sfft.rfft(w[:m2], L)[:, None, None] * (P @ Gh)
        E = sfft.irfft(MG, L, axis=0)[m:m2]  # M G = I + ζ^m E + O(ζ^m2)
        corr = sfft.irfft(Gh @ sfft.rfft(E, L, axis=0), L, axis=0)[: m2 - m]
        G = np.concatenate([G, -corr])  # G <- G − ζ^m G E
        m = m2
    return G


def _mseries_solve(terms, R: np.ndarray) -> np.ndarray:
    """X (N, n) with (I − Σ_t w_t(ζ) P_t) X(ζ) = R(ζ) mod ζ^N, by FFT (Newton inverse)."""
    N, n = R.shape
    G = _mseries_inverse(terms, n, N)
    L = _rfft_len(2 * N)
    X = sfft.irfft(sfft.rfft(G, L, axis=0) @ sfft.rfft(R, L, axis=0)[:, :, None], L,
                   axis=0)[:N, :, 0]
    return X


def _mseries_direct(terms, R: np.ndarray) -> np.ndarray:
    """The same Toeplitz system by forward substitution, O(T n^2 N^2): for validation."""
    N, n = R.shape
    M0 = np.eye(n) - sum(w[0] * P for w, P in terms)
    lu = sla.lu_factor(M0)
    X = np.zeros((N, n))
    PX = [np.zeros((N, n)) for _ in terms]  # P_t x_{j+1}
    for k in range(N):
        rhs = R[k].copy()
        for (w, _), px in zip(terms, PX, strict=True):
            if k:
                rhs += w[k:0:-1] @ px[:k]  # Σ_{j<k} w_{k−j} P x_{j+1}
        X[k] = sla.lu_solve(lu, rhs)
        for (_, P), px in zip(terms, PX, strict=True):
            px[k] = P @ X[k]
    return X


def _conv(w: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Σ_{j<=k} w_{k−j} v_j for k < N: w (N,), v (N, q) -> (N, q), by FFT."""
    N = v.shape[0]
    L = _rfft_len(2 * N)
    return sfft.irfft(sfft.rfft(w, L)[:, None] * sfft.rfft(v, L, axis=0), L, axis=0)[:N]


def _groups(alphas: np.ndarray) -> list[tuple[float, np.ndarray]]:
    """(order, state indices) for each distinct order, in order of first appearance."""
    out = []
    for a in dict.fromkeys(alphas.tolist()):
        out.append((float(a), np.flatnonzero(alphas == a)))
    return out


def _mixed_trapezoid(A, B, alphas, h, N, x0, dx0, uvals, direct: bool) -> np.ndarray:
    """Product trapezoid rule with one order per state (block Toeplitz): states (N+1, n).

    x_k = x0 + t_k dx0 + D_h [ã_k f_0 + Σ_{j=1}^k a_{k−j} f_j] with f = A x + B u and the
    diagonal D_h, ã, a of each state's own order (Garrappa's PI2 rule per block).
    """
    n = A.shape[0]
    tn = h * np.arange(1, N + 1)
    f0 = A @ x0 + (B @ uvals[0] if uvals is not None else 0.0)
    R = x0[None, :] + tn[:, None] * dx0[None, :]
    terms = []
    for alpha, idx in _groups(alphas):
        a, a_start = trapezoid_weights(alpha, N)
        ha = h**alpha
        E = np.zeros((n, n))
        E[idx, idx] = 1.0
        terms.append((ha * a[:N], E @ A))
        R[:, idx] += ha * a_start[1:, None] * f0[idx][None, :]
        if uvals is not None:
            R[:, idx] += ha * _conv(a[:N], uvals[1:] @ B[idx].T)
    X = (_mseries_direct if direct else _mseries_solve)(terms, R)
    return np.vstack([x0[None], X])


def _is_block_diagonal(A: np.ndarray, alphas: np.ndarray) -> bool:
    """True if A couples no two states of different orders."""
    return bool(np.all(A[alphas[:, None] != alphas[None, :]] == 0))


# ------------------------------------------------------------------------------ front ends


def _alphas(alpha, n: int) -> np.ndarray:
    """Per-state orders (n,) from a number or n numbers, each in (0, 2)."""
    arr = np.array(alpha, dtype=float) if not isinstance(alpha, str) else None
    if arr is None or arr.ndim > 1 or (arr.ndim == 1 and arr.size != n):
        raise ValueError(f"alpha must be a number or {n} numbers (one order per state), "
                         f"got {alpha!r}")
    out = np.broadcast_to(arr, (n,)).astype(float)
    bad = ~np.isfinite(out) | (out <= 0) | (out >= 2)
    if np.any(bad):
        raise ValueError(f"alpha must satisfy 0 < alpha < 2, got {out[bad][0]:g}")
    return out


def simulate(
    A: ArrayLike,
    B: ArrayLike | None = None,
    C: ArrayLike | None = None,
    *,
    alpha: float | ArrayLike,
    t_final: float | None = None,
    steps: int | None = None,
    t: ArrayLike | None = None,
    x0: ArrayLike | None = None,
    dx0: ArrayLike | None = None,
    u: InputLike = None,
    method: str = "auto",
    ml_route: str = "auto",
    state_labels: Sequence[str] | None = None,
    output_labels: Sequence[str] | None = None,
    input_labels: Sequence[str] | None = None,
    sysname: str | None = None,
) -> SimulationResult:
    """Time response of D^α x = A x + B u, y = C x (Caputo, 0 < α < 2).

    A (n, n), B (n, l) or None (no input), C (m, n) or None (y = x).  ``alpha`` is one
    order, or n orders, one per state (mixed, non-commensurate orders: D^{α_i} x_i =
    (A x + B u)_i).  Time grid: uniform ``t = linspace(0, t_final, steps + 1)`` (steps
    defaults to 1000), or an explicit increasing ``t`` (N+1,) (uniform from 0 for the
    time-stepping methods).  x0 (n,) defaults to 0; dx0 = x'(0) (n,) only for the states of
    order > 1 (default 0).  u: None (zero), a constant (number or (l,): a step at t = 0),
    samples (N+1, l) on the grid, or a callable u(t) -> (l,).  method: ``auto`` | ``exact``
    | ``trapezoid`` | ``trapezoid-direct``; ml_route: ``auto`` | ``eig`` | ``schur-parlett``
    (exact method only).  Units: t in the system's time unit.

    Mixed orders: ``exact`` needs A block-diagonal between states of different orders
    (each block its own Mittag-Leffler solution); ``trapezoid`` solves the block Toeplitz
    system by an FFT Newton inversion of the matrix power series (O(n^3 N + n^2 N log N)
    time, O(n^2 N) memory); ``auto`` takes ``exact`` when it applies.

    Returns a :class:`SimulationResult` (a :class:`control.TimeResponseData`): states
    (n, N+1) labelled x1..xn, outputs (m, N+1) y1..ym, inputs (l, N+1) u1..ul.
    Raises ValueError for sizes that do not fit, α outside (0, 2), non-finite values,
    t_final <= 0, steps < 1, an unknown method, or ``exact`` with a time-varying input.
    """
    A = _matrix(A, "A")
    n = A.shape[0]
    if n == 0 or A.shape != (n, n):
        raise ValueError(f"A must be a non-empty square matrix, got shape {A.shape}")
    B = np.zeros((n, 0)) if B is None else _matrix(B, "B", rows=n)
    l = B.shape[1]
    C = np.eye(n) if C is None else _matrix(C, "C", cols=n)
    if np.ndim(alpha) == 0:
        alphas = np.full(n, _alpha(alpha))
    else:
        alphas = _alphas(alpha, n)
    mixed = bool(np.any(alphas != alphas[0]))
    alpha = float(alphas[0])
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if ml_route not in ML_ROUTES:
        raise ValueError(f"ml_route must be one of {', '.join(ML_ROUTES)}, got {ml_route!r}")
    tt, uniform = _grid(t_final, steps, t)
    x0 = np.zeros(n) if x0 is None else _vector(x0, "x0", n)
    if dx0 is None:
        dx0 = np.zeros(n)
    else:
        dx0 = _vector(dx0, "dx0", n)
        low = (alphas <= 1) & (dx0 != 0)
        if np.any(low):
            i = int(np.flatnonzero(low)[0])
            raise ValueError(
                f"dx0 = x'(0) is only an initial condition for 1 < alpha < 2 "
                f"(alpha = {alphas[i]:g}" + (f" for state {i + 1}" if mixed else "")
                + "); leave it out"
            )
    uvals, uconst = _input(u, tt, l)
    exact_ok = uvals is None or uconst is not None
    if method == "auto":
        exact_ok = exact_ok and (not mixed or _is_block_diagonal(A, alphas))
        method = "exact" if exact_ok else "trapezoid"
    info: dict = {"method": method, "ml_route": None, "alpha": alphas.tolist() if mixed
                  else alpha, "points": int(tt.size), "mixed_orders": mixed}
    if method == "exact":
        if uvals is not None and uconst is None:
            raise ValueError(
                "method 'exact' needs u = 0 or a constant (step) input; "
                "use 'trapezoid' for a time-varying input"
            )
        if mixed and not _is_block_diagonal(A, alphas):
            raise ValueError(
                "method 'exact' with mixed orders needs A block-diagonal between states of "
                "different orders (no closed form otherwise); use 'trapezoid'"
            )
        x = np.zeros((tt.size, n))
        routes, conds = [], []
        for a_g, idx in _groups(alphas):
            Ag = A[np.ix_(idx, idx)]
            route, cond = _route(Ag, ml_route)
            routes.append(route)
            conds.append(cond)
            terms = [(1.0, 0.0, x0[idx])]  # E_α(A t^α) x0
            if a_g > 1 and np.any(dx0[idx] != 0):
                terms.append((2.0, 1.0, dx0[idx]))  # t E_{α,2}(A t^α) x'(0)
            if uconst is not None and np.any(uconst != 0):
                terms.append((a_g + 1.0, a_g, B[idx] @ uconst))  # t^α E_{α,α+1}(A t^α) B u0
            x[:, idx] = _exact(Ag, a_g, tt, terms, route)
        route = routes[0] if len(set(routes)) == 1 else "mixed"
        info.update(ml_route=route, eigenvector_cond=max(conds))
        if mixed:
            info["ml_routes"] = routes
    else:
        if not uniform:
            raise ValueError(f"method {method!r} needs a uniform time grid starting at 0")
        N = tt.size - 1
        h = tt[-1] / N
        info.update(steps=N, h=h)
        if mixed:
            x = _mixed_trapezoid(A, B, alphas, h, N, x0, dx0, uvals,
                                 direct=method == "trapezoid-direct")
        else:
            solver = _trapezoid_fft if method == "trapezoid" else _trapezoid_direct
            x = solver(A, B, alpha, h, N, x0, dx0, uvals)
    uout = np.zeros((tt.size, l)) if uvals is None else uvals
    return _result(
        tt,
        x,
        x @ C.T,
        uout if l else None,
        alphas if mixed else alpha,
        info,
        state_labels or [f"x{i + 1}" for i in range(n)],
        output_labels or [f"y{i + 1}" for i in range(C.shape[0])],
        input_labels or [f"u{i + 1}" for i in range(l)],
        sysname,
    )


def _result(t, x, y, u, alpha, info, xl, yl, ul, sysname) -> SimulationResult:
    """Wrap arrays (time-major) into a SimulationResult (python-control: time last)."""
    issiso = u is not None and u.shape[1] == 1 and y.shape[1] == 1
    res = SimulationResult(
        t,
        y.T,
        states=x.T,
        inputs=None if u is None else u.T,
        issiso=issiso,
        output_labels=list(yl),
        state_labels=list(xl),
        input_labels=list(ul) if u is not None else None,
        sysname=sysname,
        success=bool(np.all(np.isfinite(x))),
        message=f"folmi: method={info['method']}, ml_route={info['ml_route']}",
    )
    res.method, res.ml_route, res.alpha, res.info = info["method"], info["ml_route"], alpha, info
    return res


def _controller_parts(controller, plant: IntervalPlant, controller_alpha):
    """(A_k, B_k, C_k, D_k, order of its states or None if discrete, dt, state label stem)."""
    if hasattr(controller, "state_map") and hasattr(controller, "system"):  # a Realization
        if controller.method == "grunwald-letnikov":  # simulated by its recursion (n_c states)
            c = controller.controller
            c.check_fits(plant)
            return (c.A_C, c.B_C, c.C_C, c.D_C, None, float(controller.dt),
                    ("gl", controller.alpha, np.asarray(controller.coefficients["weights"])))
        controller = controller.system
    if isinstance(controller, Controller):
        controller.check_fits(plant)
        ac = plant.alpha if controller_alpha is None else _alpha(controller_alpha)
        return (controller.A_C, controller.B_C, controller.C_C, controller.D_C, ac, 0.0, "xc")
    if isinstance(controller, control.StateSpace):
        if controller_alpha is not None:
            raise ValueError("controller_alpha applies to a fractional Controller only")
        D = np.asarray(controller.D, dtype=float)
        if D.shape != (plant.l, plant.m):
            raise ValueError(f"the controller system has {D.shape[0]} outputs and {D.shape[1]} "
                             f"inputs; the plant needs {plant.l} and {plant.m}")
        parts = tuple(np.asarray(M, dtype=float) for M in (controller.A, controller.B,
                                                            controller.C))
        discrete = control.isdtime(controller, strict=True)
        return (*parts, D, None if discrete else 1.0, float(controller.dt or 0.0) if discrete
                else 0.0, "xr")
    raise ValueError("controller must be a folmi Controller, a python-control StateSpace or a "
                     "folmi Realization")


def simulate_closed_loop(
    plant: IntervalPlant,
    controller: Controller | control.StateSpace | Any,
    member: str | tuple[ArrayLike, ArrayLike] = "nominal",
    *,
    t_final: float | None = None,
    steps: int | None = None,
    t: ArrayLike | None = None,
    x0: ArrayLike | None = None,
    dx0: ArrayLike | None = None,
    w: InputLike = None,
    method: str = "auto",
    ml_route: str = "auto",
    controller_alpha: float | None = None,
    samples: int = defaults.SAMPLES,
    seed: int | None = defaults.SEED,
) -> SimulationResult:
    """Closed loop of a plant member with the controller (eq. 18-20), u = +K y.

    controller: a :class:`Controller` (fractional, of order ``controller_alpha``, default the
    plant's α; another order gives a mixed-order loop), a continuous
    :class:`control.StateSpace` (integer order: its states have order 1, a mixed-order loop
    with the plant's α), a discrete one (a sampled-data loop: the controller samples y at
    the grid points and holds u in between, so the grid step must equal its ``dt``), or a
    :class:`folmi.realization.Realization` (its ``system``).
    member: the same syntax as ``folmi simulate --member`` (parsed by
    :func:`resolve_member`): ``"nominal"`` (A0, B0), ``"vertex:I"``, ``"sample:SEED"``,
    ``"worst"`` (the worst member :func:`folmi.verify` finds with ``samples`` random members
    and ``seed``; the defaults are the CLI's), or a tuple (A (n, n), B (n, l)); the result's
    ``info["member"]`` names it.  x0: default (as in the CLI) ones for the plant states and
    zeros for the controller states; plant-sized (n,) (controller state starts at 0) or
    full (n + n_c,); dx0 likewise (states of order > 1, default 0).
    w: optional disturbance added to the plant input, u = C_C x_c + D_C y + w (same forms
    as ``u`` in :func:`simulate`; continuous controllers only).  States are labelled
    x1..xn, then xc1.. (fractional controller) or xr1.. (realisation states); outputs y1..ym
    are the plant outputs y = C x; inputs u1..ul are the control signal u(t) above.
    Other arguments as in :func:`simulate`.
    """
    Ak, Bk, Ck, Dk, ak, dt, stem = _controller_parts(controller, plant, controller_alpha)
    gl = None
    if isinstance(stem, tuple):  # Grünwald-Letnikov recursion: its states are x_c
        gl, stem = stem, "xc"
    n, nc, l = plant.n, Ak.shape[0], plant.l
    Am, Bm, member_label = resolve_member(plant, controller, member, samples, seed)
    x0 = _full_state(np.ones(n) if x0 is None else x0, "x0", n, nc)
    dx0 = None if dx0 is None else _full_state(dx0, "dx0", n, nc)
    labels = [f"x{i + 1}" for i in range(n)] + [f"{stem}{i + 1}" for i in range(nc)]
    K = np.hstack([Dk @ plant.C, Ck])  # u = D_k C x + C_k x_k
    if ak is None:  # discrete controller: sampled-data loop
        if w is not None:
            raise ValueError("a disturbance w is not supported with a discrete controller")
        x, tt, info = _sampled_loop(plant, Am, Bm, (Ak, Bk, Ck, Dk), gl, dt, t_final, steps,
                                    t, x0, dx0, method)
        uctl = x @ K.T
        y = x[:, :n] @ plant.C.T
        info.update(member=member_label, controller="discrete", controller_dt=dt)
        return _result(tt, x, y, uctl, plant.alpha, info, labels,
                       [f"y{i + 1}" for i in range(plant.m)], [f"u{i + 1}" for i in range(l)],
                       plant.name or "closed loop")
    if isinstance(controller, Controller):
        Acl = closed_loop(Am, Bm, plant.C, controller)  # eq. (20)
    else:  # the same interconnection with an integer-order controller
        Acl = np.block([[Am + Bm @ Dk @ plant.C, Bm @ Ck], [Bk @ plant.C, Ak]])
    Bcl = np.vstack([Bm, np.zeros((nc, l))])
    Ccl = np.hstack([plant.C, np.zeros((plant.m, nc))])
    alphas = plant.alpha if ak == plant.alpha else [plant.alpha] * n + [ak] * nc
    res = simulate(
        Acl,
        Bcl if w is not None else None,
        Ccl,
        alpha=alphas,
        t_final=t_final,
        steps=steps,
        t=t,
        x0=x0,
        dx0=dx0,
        u=w,
        method=method,
        ml_route=ml_route,
        state_labels=labels,
        sysname=plant.name or "closed loop",
    )
    x = res.states.T  # (N+1, n + nc)
    uctl = x @ K.T
    if w is not None:
        uctl = uctl + res.inputs.reshape(l, -1).T
    info = dict(res.info, member=member_label,
                controller="fractional" if isinstance(controller, Controller)
                else "integer-order")
    return _result(
        res.time,
        x,
        res.outputs.reshape(plant.m, -1).T,
        uctl,
        res.alpha,
        info,
        labels,
        [f"y{i + 1}" for i in range(plant.m)],
        [f"u{i + 1}" for i in range(l)],
        res.sysname,
    )


MEMBER_SYNTAX = "nominal, vertex:I, worst or sample:SEED (or, from Python, a tuple (A, B))"


def resolve_member(
    plant: IntervalPlant,
    controller: Any = None,
    member: str | tuple[ArrayLike, ArrayLike] = "nominal",
    samples: int = defaults.SAMPLES,
    seed: int | None = defaults.SEED,
) -> tuple[np.ndarray, np.ndarray, str]:
    """(A, B, label) of the plant member named by ``member``: the one parser of the member
    syntax, used by :func:`simulate_closed_loop`, ``folmi simulate --member`` and
    :func:`folmi.plot_response`.

    ``"nominal"`` (A0, B0), label ``nominal``; ``"vertex:I"`` (vertex I of the box),
    ``vertex I``; ``"sample:SEED"`` (one uniform random member, ``plant.sample(1, SEED)``),
    ``sample (seed SEED)``; ``"worst"``: the member with the smallest Matignon margin that
    ``folmi.verify(plant, controller, samples=samples, seed=seed)`` finds (a
    :class:`Controller`, or an object with a ``.controller``, e.g. a realisation),
    ``worst: KIND, margin M rad``; a tuple (A (n, n), B (n, l)), ``given``.  ValueError
    otherwise.
    """
    n, l = plant.n, plant.l
    if not isinstance(member, str):
        try:
            A, B = member
        except (TypeError, ValueError):
            raise ValueError(f"member must be {MEMBER_SYNTAX}") from None
        return (_matrix(A, "member A", rows=n, cols=n), _matrix(B, "member B", rows=n, cols=l),
                "given")
    kind, _, arg = member.partition(":")
    if not arg.isascii():  # int() would take Arabic-Indic digits such as '٣'
        raise ValueError(f"member index must be written in ASCII digits: {member!r}")
    if kind == "nominal" and not arg:
        A, B = plant.nominal()
        return A, B, "nominal"
    if kind == "vertex" and arg:
        try:
            index = int(arg)
        except ValueError:
            raise ValueError(f"vertex index must be an integer: {member!r}") from None
        try:
            A, B = plant.vertex(index)
        except IndexError as exc:
            raise ValueError(str(exc)) from None
        return A, B, f"vertex {index}"
    if kind == "sample" and arg:
        try:
            s = int(arg)
        except ValueError:
            raise ValueError(f"sample seed must be an integer: {member!r}") from None
        if s < 0:
            raise ValueError(f"sample seed must be >= 0, got {s}")
        As, Bs = plant.sample(1, seed=s)
        return As[0], Bs[0], f"sample (seed {s})"
    if kind == "worst" and not arg:
        from .stability import verify

        ctrl = controller if isinstance(controller, Controller) else getattr(
            controller, "controller", None)
        if not isinstance(ctrl, Controller):
            raise ValueError("member 'worst' needs a folmi Controller (or a realisation of "
                             "one) to verify")
        v = verify(plant, ctrl, samples=samples, seed=seed, certificate=False)
        if v.worst_member is None:
            A, B = plant.nominal()
            return A, B, "nominal (verification found no worse member)"
        A, B = v.worst_member
        return (np.asarray(A, dtype=float), np.asarray(B, dtype=float),
                f"worst: {v.worst_kind}, margin {v.worst_margin:.4g} rad")
    raise ValueError(f"member must be {MEMBER_SYNTAX}, got {member!r}")


def _sampled_loop(plant, A, B, ctrl, gl, dt, t_final, steps, t, x0, dx0, method):
    """Fractional plant with a discrete controller (sample y_k, hold u_k): states (N+1, n+n_k).

    Plant: x_k = x0 + t_k dx0 + h^α [ã_k A x_0 + Σ_{j=1}^k a_{k−j} A x_j]
    + h^α Σ_{j<k} b_{k−1−j} B u_j, with the product trapezoid weights a, ã for A x and the
    exact weights b_i = ((i+1)^α − i^α)/Γ(α+1) of the held input; controller:
    ξ_{k+1} = A_d ξ_k + B_d y_k, u_k = C_d ξ_k + D_d y_k, or (``gl`` = ("gl", α_c, w)) the
    Grünwald-Letnikov recursion x_k = h^α_c (A_C x_k + B_C y_k) − Σ_{j=1}^{L} w_j x_{k−j},
    u_k = C_C x_k + D_C y_k.  One block Toeplitz system.
    """
    Ad, Bd, Cd, Dd = ctrl
    n, nk, C = plant.n, Ad.shape[0], plant.C
    if method == "exact":
        raise ValueError("method 'exact' does not apply to a sampled-data loop; use trapezoid")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if t is None and t_final is not None and steps is None:
        steps = max(int(round(float(t_final) / dt)), 1)
    tt, uniform = _grid(t_final, steps, t)
    N = tt.size - 1
    h = tt[-1] / N
    if not uniform or abs(h - dt) > 1e-9 * dt:
        raise ValueError(f"the time step ({h:g}) must equal the controller's sampling time "
                         f"dt = {dt:g} (give t_final = k dt and steps = k, or steps=None)")
    if dx0 is not None and (np.any(dx0[n:] != 0) or (plant.alpha <= 1 and np.any(dx0 != 0))):
        raise ValueError("dx0 applies to plant states of order > 1 only")
    dx0 = np.zeros(n) if dx0 is None else dx0[:n]
    alpha = plant.alpha
    ha = h**alpha
    a, a_start = trapezoid_weights(alpha, N)
    kk = np.arange(N + 1, dtype=float)
    b = ((kk + 1) ** alpha - kk**alpha) / math.gamma(alpha + 1)  # held-input weights
    Ntot = n + nk
    Ku = np.hstack([Dd @ C, Cd])  # u_j = Ku X_j
    Ahat = np.zeros((Ntot, Ntot))
    Ahat[:n, :n] = A
    BK = np.zeros((Ntot, Ntot))
    BK[:n] = B @ Ku
    Pc = np.zeros((Ntot, Ntot))
    Pc[n:, :n] = Bd @ C
    Pc[n:, n:] = Ad
    wB = np.concatenate([[0.0], b[: N - 1]]) * ha
    terms = [(ha * a[:N], Ahat), (wB, BK)]
    X0 = x0
    R = np.zeros((N, Ntot))
    tn = h * np.arange(1, N + 1)
    R[:, :n] = x0[:n] + tn[:, None] * dx0[None, :] + ha * a_start[1:, None] * (A @ x0[:n])
    R[:, :n] += ha * b[:N, None] * (B @ (Ku @ X0))[None, :]  # the held u_0 on [0, h)
    if gl is None:  # ξ_{k+1} = [B_d C, A_d] X_k: a one-step shift
        shift = np.zeros(N)
        if N > 1:
            shift[1] = 1.0
        terms.append((shift, Pc))
        R[0, n:] = Pc[n:] @ X0
    else:  # x_c,k = h^α (A_C x_c,k + B_C C x_k) − Σ_{j=1}^{L} w_j x_c,k−j  (GL recursion)
        _, a_c, wts = gl
        if np.any(X0[n:] != 0):
            raise ValueError("a Grünwald-Letnikov controller starts at rest (zero history): "
                             "give a plant-sized x0")
        X0 = X0.copy()  # its first sample, as the implementation computes it from y_0
        X0[n:] = np.linalg.solve(np.eye(nk) - dt**a_c * Ad, dt**a_c * Bd @ (C @ X0[:n]))
        R[:, :n] += ha * b[:N, None] * (B @ (Ku @ (X0 - x0)))[None, :]
        impl = np.zeros(N)
        impl[0] = dt**a_c
        hist = np.zeros(N)
        Lm = min(wts.size - 1, N - 1)
        hist[1:Lm + 1] = -wts[1:Lm + 1]
        sel = np.zeros((Ntot, Ntot))
        sel[n:, n:] = np.eye(nk)
        terms += [(impl, Pc), (hist, sel)]
        Lr = min(wts.size - 1, N)
        R[:Lr, n:] = -wts[1:Lr + 1, None] * X0[n:][None, :]  # the term of x_c,0
    solver = _mseries_direct if method == "trapezoid-direct" else _mseries_solve
    X = solver(terms, R)
    x = np.vstack([X0[None], X])
    info = {"method": "trapezoid-direct" if method == "trapezoid-direct" else "trapezoid",
            "ml_route": None, "alpha": alpha, "points": int(tt.size), "steps": N, "h": h,
            "mixed_orders": True}
    return x, tt, info


def _full_state(v, name: str, n: int, nc: int) -> np.ndarray:
    try:
        arr = np.array(v, dtype=float).reshape(-1) if v is not None else np.zeros(n)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a vector of numbers") from None
    if arr.size == n:
        arr = np.concatenate([arr, np.zeros(nc)])
    if arr.size != n + nc:
        raise ValueError(
            f"{name} must have {n} (plant) or {n + nc} (plant + controller) entries, got {arr.size}"
        )
    return _vector(arr, name, n + nc)
