"""Integer-order and discrete-time realisations of fractional controllers.

The controller D^α x_c = A_C x_c + B_C y, u = C_C x_c + D_C y has the transfer matrix
K(s) = C_C (s^α I − A_C)⁻¹ B_C + D_C.  Each controller state is the output of a fractional
integrator, x_c = s^{−α} v with v = A_C x_c + B_C y.  A realisation replaces s^{−α} by an
integer-order system F(s) (per state) and closes the same loop (an LFT):

    K_r(s) = C_C (F(s)⁻¹ I − A_C)⁻¹ B_C + D_C.

For α = q + ν (q = 0 or 1, 0 <= ν < 1) F(s) = s^{−q} R(s) with R(s) ≈ s^{−ν} one of

``oustaloup``
    Oustaloup's recursive distribution of 2N+1 real zeros and poles in the band (ω_b, ω_h):
    s^γ ≈ ω_h^γ ∏_{k=−N}^{N} (s + ω'_k)/(s + ω_k), ω'_k = ω_b r^{k+N+(1−γ)/2},
    ω_k = ω_b r^{k+N+(1+γ)/2}, r = (ω_h/ω_b)^{1/(2N+1)} (Oustaloup et al. 2000).
    In the middle of the band the phase ripples about γ·90° with amplitude
    sech(π²/ln r) |sin πγ| rad (first harmonic, by Poisson summation of the recursive
    distribution, see :func:`oustaloup_ripple`); near the band edges the error grows, and
    outside the band R is flat (gain error 20|γ| dB per decade, phase error → |γ|·90°).
``oustaloup-refined``
    Xue, Zhao & Chen's modified Oustaloup filter (2006): the same product times
    (d s² + b ω_h s)/(d(1−ν) s² + b ω_h s + d ν) with gain (d ω_h/b)^ν, b = 10, d = 9,
    which is much more accurate near the band edges; R = 1 / (approximation of s^ν), so
    R has a pole at s = 0 and the realised controller keeps K's exact DC gain.
``matsuda``
    Matsuda & Fujii's continued-fraction interpolation (1993) of s^{−ν} at 4N+3
    log-spaced points of the band: again 2N+1 real, interlaced zeros and poles.

Every method gives 2N+1 poles per controller state (2N+3 for the refined filter), plus q
integrators.  :func:`realize` reports the error of K_r(jω) against the exact K(jω) over
the band (max |gain error| in dB, max |phase error| in degrees).

``grunwald-letnikov``
    A discrete-time implementation with sampling time h and a memory of L samples
    (Podlubny's short-memory principle): at each sample
    h^{−α} Σ_{j=0}^{L} w_j x_{k−j} = A_C x_k + B_C y_k,  w_j = (−1)^j C(α, j),
    so x_k = M (h^α B_C y_k − Σ_{j=1}^{L} w_j x_{k−j}), M = (I − h^α A_C)⁻¹.  With the past
    L states as the state vector this *is* a finite-dimensional discrete system: the
    :class:`control.StateSpace` (n_c L states, ``dt = h``) reproduces the recursion exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np
from numpy.typing import ArrayLike

from .defaults import BAND_MAX, BAND_MIN, MAX_MEMORY_STEPS
from .models import Controller

__all__ = [
    "METHODS",
    "ApproximationError",
    "PowerApproximation",
    "Realization",
    "c_header",
    "controller_from_statespace",
    "controller_to_statespace",
    "default_band",
    "exact_response",
    "grunwald_letnikov",
    "grunwald_letnikov_weights",
    "integrator_approximation",
    "load_realization",
    "matsuda",
    "oustaloup",
    "oustaloup_refined",
    "oustaloup_ripple",
    "realization_from_dict",
    "realize",
]

METHODS = ("oustaloup", "oustaloup-refined", "matsuda", "grunwald-letnikov")
DEFAULT_BAND = (1e-3, 1e3)
DEFAULT_ORDER = 4
DEFAULT_MEMORY_STEPS = 1000
REFINED_B, REFINED_D = 10.0, 9.0  # the b, d of the modified Oustaloup filter
MAX_GL_STATES = 6000  # n_c L above which no StateSpace is built (coefficients only)
ERROR_POINTS_PER_DECADE = 50


# ------------------------------------------------------------- approximations of s^γ


@dataclass(frozen=True)
class PowerApproximation:
    """A rational approximation R(s) = gain ∏ (s − z_i)/(s − p_i) of s^γ in a band.

    ``zeros``, ``poles``: (d,) arrays (rad per time unit), ``gain``: real, ``gamma``: the
    power, ``band``: (ω_b, ω_h), ``method``: how it was built, ``integrators``: extra
    factor s^{−integrators} (exact), used by :func:`integrator_approximation`.
    """

    zeros: np.ndarray
    poles: np.ndarray
    gain: float
    gamma: float
    band: tuple[float, float]
    method: str
    integrators: int = 0

    def __call__(self, s: ArrayLike) -> np.ndarray:
        """R(s) at complex points s (any shape)."""
        s = np.asarray(s, dtype=complex)
        out = np.full(s.shape, self.gain, dtype=complex)
        k = min(self.zeros.size, self.poles.size)
        with np.errstate(all="ignore"):
            for z, p in zip(self.zeros[:k], self.poles[:k], strict=True):
                out = out * ((s - z) / (s - p))  # in pairs: no overflow for many factors
            for z in self.zeros[k:]:
                out = out * (s - z)
            for p in self.poles[k:]:
                out = out / (s - p)
        return out / s**self.integrators if self.integrators else out

    def to_ss(self) -> control.StateSpace:
        """A real state-space realisation: a cascade of first-order sections
        (s − z)/(s − p) = 1 + (p − z)/(s − p) (real zeros and poles), then the integrators."""
        z, p = np.asarray(self.zeros), np.asarray(self.poles)
        if z.size != p.size:
            raise ValueError("to_ss needs as many zeros as poles")
        if np.any(np.abs(z.imag) > 1e-9 * np.maximum(1, np.abs(z))) or \
                np.any(np.abs(p.imag) > 1e-9 * np.maximum(1, np.abs(p))):
            sys = control.ss(control.zpk(z, p, self.gain))
            A, B, C, D = (np.real(np.asarray(M)) for M in (sys.A, sys.B, sys.C, sys.D))
        else:
            z, p = z.real, p.real
            d = z.size
            c = p - z  # section outputs y_i = y_{i−1} + (p_i − z_i) x_i, with y_0 = gain u
            A = np.diag(p) + np.tril(np.broadcast_to(c, (d, d)), -1)
            B = np.full((d, 1), self.gain)
            C = c[None, :].copy()
            D = np.array([[self.gain]])
        for _ in range(self.integrators):  # series with 1/s: x' = y_prev
            n = A.shape[0]
            A = np.block([[A, np.zeros((n, 1))], [C, np.zeros((1, 1))]])
            B = np.vstack([B, D])
            C = np.hstack([np.zeros((1, n)), np.ones((1, 1))])
            D = np.zeros((1, 1))
        return control.ss(A, B, C, D)

    @property
    def states(self) -> int:
        return self.poles.size + self.integrators

    def reciprocal(self) -> PowerApproximation:
        """1/R(s), an approximation of s^{−γ} (zeros and poles swapped)."""
        if self.integrators:
            raise ValueError("reciprocal of an approximation with integrators")
        return PowerApproximation(self.poles, self.zeros, 1.0 / self.gain, -self.gamma,
                                  self.band, self.method)


def _check_band(band, gamma: float, lo: float = -1.0, hi: float = 1.0) -> tuple[float, float]:
    try:
        wb, wh = (float(b) for b in band)
    except (TypeError, ValueError):
        raise ValueError(f"band must be two frequencies (ω_b, ω_h), got {band!r}") from None
    if not (math.isfinite(wb) and math.isfinite(wh) and 0 < wb < wh):
        raise ValueError(f"band must satisfy 0 < ω_b < ω_h < inf, got ({wb:g}, {wh:g})")
    if not lo < gamma < hi:
        raise ValueError(f"the power must lie in ({lo:g}, {hi:g}), got {gamma:g}")
    return wb, wh


def _check_order(order) -> int:
    if isinstance(order, bool) or not float(order).is_integer() or int(order) < 0:
        raise ValueError(f"order must be an integer >= 0, got {order!r}")
    return int(order)


def oustaloup(gamma: float, band: tuple[float, float], order: int) -> PowerApproximation:
    """Oustaloup's recursive approximation of s^γ, −1 < γ < 1, on band (ω_b, ω_h) with
    2N+1 zeros and poles (N = ``order``); see the module docstring for the formula."""
    wb, wh = _check_band(band, gamma)
    N = _check_order(order)
    k = np.arange(-N, N + 1)
    r = wh / wb
    wz = wb * r ** ((k + N + (1 - gamma) / 2) / (2 * N + 1))  # Oustaloup (2000), zeros
    wp = wb * r ** ((k + N + (1 + gamma) / 2) / (2 * N + 1))  # poles
    return PowerApproximation(-wz, -wp, wh**gamma, gamma, (wb, wh), "oustaloup")


def oustaloup_refined(
    gamma: float, band: tuple[float, float], order: int, b: float = REFINED_B,
    d: float = REFINED_D,
) -> PowerApproximation:
    """Xue-Zhao-Chen modified Oustaloup approximation of s^γ, 0 < γ < 1 (2N+3 poles)."""
    wb, wh = _check_band(band, gamma, 0.0, 1.0)
    base = oustaloup(gamma, (wb, wh), order)
    # (d s² + b ω_h s) / (d (1−γ) s² + b ω_h s + d γ), gain (d ω_h / b)^γ (Xue et al. 2006)
    extra_z = _real_if_close(np.roots([d, b * wh, 0.0]))
    extra_p = _real_if_close(np.roots([d * (1 - gamma), b * wh, d * gamma]))
    gain = (d * wh / b) ** gamma * d / (d * (1 - gamma))
    return PowerApproximation(np.concatenate([base.zeros, extra_z]),
                              np.concatenate([base.poles, extra_p]), float(gain), gamma,
                              (wb, wh), "oustaloup-refined")


def matsuda(gamma: float, band: tuple[float, float], order: int) -> PowerApproximation:
    """Matsuda's continued-fraction interpolation of s^γ, −1 < γ < 1, at 4N+3 log-spaced
    real points of the band: a rational function with 2N+1 zeros and poles."""
    wb, wh = _check_band(band, gamma)
    N = _check_order(order)
    M = 2 * (2 * N + 1)
    wc = math.sqrt(wb * wh)  # work in σ = s/ω_c, symmetric in log about 1
    x = np.logspace(math.log10(wb / wc), math.log10(wh / wc), M + 1)
    table = x**gamma
    a = np.empty(M + 1)
    for k in range(M + 1):  # inverse differences v_{k+1}(x) = (x − x_k)/(v_k(x) − a_k)
        a[k] = table[k]
        if k < M:
            table[k + 1:] = (x[k + 1:] - x[k]) / (table[k + 1:] - a[k])
    P, Q = np.array([a[M]]), np.array([1.0])  # a_0 + (σ − x_0)/(a_1 + (σ − x_1)/(...))
    for k in range(M - 1, -1, -1):
        P, Q = np.polyadd(a[k] * P, np.polymul([1.0, -x[k]], Q)), P
    z, p = _real_if_close(np.roots(P) * wc), _real_if_close(np.roots(Q) * wc)
    gain = wc**gamma * P[0] / Q[0]
    return PowerApproximation(z, p, float(gain), gamma, (wb, wh), "matsuda")


def _real_if_close(r: np.ndarray) -> np.ndarray:
    r = np.asarray(r)
    if np.iscomplexobj(r) and np.all(np.abs(r.imag) <= 1e-12 * np.maximum(1, np.abs(r))):
        return np.sort(r.real)[::-1]
    return r


def oustaloup_ripple(gamma: float, band: tuple[float, float], order: int) -> float:
    """Amplitude (rad) of the phase ripple of :func:`oustaloup` in the middle of the band:
    sech(π²/λ) |sin πγ| with λ = ln(ω_h/ω_b)/(2N+1) (first harmonic of the infinite
    recursive distribution; the next harmonic is sech(2π²/λ) |sin 2πγ| / 2)."""
    wb, wh = _check_band(band, gamma)
    lam = math.log(wh / wb) / (2 * _check_order(order) + 1)
    return abs(math.sin(math.pi * gamma)) / math.cosh(math.pi**2 / lam)


def integrator_approximation(
    alpha: float, method: str = "oustaloup", band: tuple[float, float] = DEFAULT_BAND,
    order: int = DEFAULT_ORDER,
) -> PowerApproximation:
    """F(s) ≈ s^{−α}, 0 < α < 2: q = floor(α) exact integrators times R(s) ≈ s^{−(α−q)}."""
    a = float(alpha)
    if not math.isfinite(a) or not 0 < a < 2:
        raise ValueError(f"alpha must satisfy 0 < alpha < 2, got {alpha}")
    q = int(math.floor(a))
    nu = a - q
    if nu < 1e-12:  # integer order: exact integrators
        wb, wh = _check_band(band, 0.0)
        return PowerApproximation(np.zeros(0), np.zeros(0), 1.0, -a, (wb, wh), "exact", q)
    if method == "oustaloup":
        R = oustaloup(-nu, band, order)
    elif method == "oustaloup-refined":
        R = oustaloup_refined(nu, band, order).reciprocal()
    elif method == "matsuda":
        R = matsuda(-nu, band, order)
    else:
        raise ValueError(f"method must be oustaloup, oustaloup-refined or matsuda, got "
                         f"{method!r}")
    return PowerApproximation(R.zeros, R.poles, R.gain, -a, R.band, R.method, q)


# ------------------------------------------------- frequency response of a state space

EIG_COND_MAX = 1e6  # eigenvector condition up to which the response uses residues
SOLVE_SECONDS = 5e-9  # seconds per n^3 of one complex solve (a loaded 2-core machine)
MAX_RESPONSE_SECONDS = 60.0  # an evaluation estimated longer than this is refused
CHUNK_BYTES = 64 * 2**20  # memory of one chunk of (points, n, n) matrices


class StateSpaceResponse:
    """s -> C (s I − A)⁻¹ B + D, shape (P, p, q), in bounded time.

    By the residues of the eigendecomposition of A (O(n³) once, here; then O(n p q) per
    point) when its eigenvectors are well conditioned; otherwise by linear solves in
    chunks, after an estimate of their cost: ValueError if they would take more than
    MAX_RESPONSE_SECONDS (python-control's evaluation is one solve per point, unbounded).
    """

    def __init__(self, A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike):
        A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
        self.A, self.B, self.C, self.D = A, B, C, D
        self.n = n = A.shape[0] if A.size else 0
        self.residues = None
        if n == 0:
            return
        with np.errstate(all="ignore"):
            lam, V = np.linalg.eig(A)
            cond = np.linalg.cond(V) if np.all(np.isfinite(V)) else np.inf
        if np.isfinite(cond) and cond <= EIG_COND_MAX:
            self.residues = lam, C @ V, np.linalg.solve(V, B.astype(complex))

    def __call__(self, s: ArrayLike) -> np.ndarray:
        A, B, C, D, n = self.A, self.B, self.C, self.D, self.n
        s = np.asarray(s, dtype=complex).reshape(-1)
        P, p, q = s.size, C.shape[0], B.shape[1]
        if n == 0:
            return np.broadcast_to(D, (P, *D.shape)).astype(complex)
        out = np.empty((P, p, q), dtype=complex)
        if self.residues is not None:
            lam, CV, ViB = self.residues
            step = max(1, CHUNK_BYTES // (16 * n * max(p, q, 1)))
            with np.errstate(all="ignore"):
                for i in range(0, P, step):
                    d = 1.0 / (s[i:i + step, None] - lam[None, :])  # (k, n)
                    out[i:i + step] = np.einsum("pn,kn,nq->kpq", CV, d, ViB)
            return out + D
        seconds = P * SOLVE_SECONDS * float(n) ** 3
        if seconds > MAX_RESPONSE_SECONDS:
            raise ValueError(f"the realisation's frequency response needs {P:,} solves of "
                             f"size {n} (ill-conditioned eigenvectors): about "
                             f"{seconds:,.0f} s (estimate; limit {MAX_RESPONSE_SECONDS:g} s):"
                             " lower the order N, narrow the band or use another method")
        step = max(1, CHUNK_BYTES // (16 * n * n))
        eye = np.eye(n)
        for i in range(0, P, step):
            M = s[i:i + step, None, None] * eye - A
            with np.errstate(all="ignore"):
                X = np.linalg.solve(M, np.broadcast_to(B, (M.shape[0], *B.shape)))
            out[i:i + step] = C @ X
        return out + D


def statespace_response(A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike,
                        s: ArrayLike) -> np.ndarray:
    """C (s I − A)⁻¹ B + D at the complex points s, shape (P, p, q), in bounded time
    (:class:`StateSpaceResponse`)."""
    return StateSpaceResponse(A, B, C, D)(s)


def _system_response(sys: control.StateSpace) -> StateSpaceResponse:
    return StateSpaceResponse(sys.A, sys.B, sys.C, sys.D)


# ----------------------------------------------------------------------- realisations


@dataclass(frozen=True)
class ApproximationError:
    """Worst error of a realisation against the exact K(jω) on ``band`` (``points``
    log-spaced frequencies): max |20 log10 |K_r/K|| in dB and max |arg(K_r/K)| in degrees,
    over the channels with K ≠ 0, and max ‖K_r − K‖₂ / ‖K‖₂."""

    band: tuple[float, float]
    gain_db: float
    phase_deg: float
    relative: float
    points: int

    def to_dict(self) -> dict:
        return {"band": list(self.band), "max_gain_error_db": self.gain_db,
                "max_phase_error_deg": self.phase_deg, "max_relative_error": self.relative,
                "points": self.points}


@dataclass(frozen=True)
class Realization:
    """An implementable controller: ``system`` approximates K(s) = C_C(s^α I − A_C)⁻¹B_C + D_C.

    Attributes
    ----------
    system : control.StateSpace
        Continuous-time (Oustaloup, Matsuda) or discrete-time with ``dt`` (Grünwald–
        Letnikov); inputs y (m), outputs u (l).  None for a GL realisation too large to
        store densely (then use ``coefficients``).
    method, alpha, controller
        How it was built, and from what.
    band, order
        Approximation band (ω_b, ω_h) in rad per time unit and N (continuous methods).
    dt, memory_steps
        Sampling time and memory length L in samples (GL); ``memory`` = L dt.
    state_map : (C_z, D_z)
        x_c ≈ C_z ξ + D_z y: the fractional controller state from the realisation's state ξ.
    error, inner_error, operator_error : ApproximationError
        K_r against K over the band, over the band shrunk by a decade at each end, and the
        approximation of s^{−α} itself (F against (jω)^{−α}) over the band.
    coefficients : dict
        GL weights w_1..w_L, M, H = h^α B_C (discrete), or the integrator model F.
    """

    system: control.StateSpace | None
    method: str
    alpha: float
    controller: Controller
    band: tuple[float, float] | None
    order: int | None
    dt: float | None
    memory_steps: int | None
    state_map: tuple[np.ndarray, np.ndarray]
    error: ApproximationError | None
    inner_error: ApproximationError | None
    operator_error: ApproximationError | None
    coefficients: dict = field(default_factory=dict, repr=False)

    @property
    def memory(self) -> float | None:
        """Memory length in time units (GL)."""
        return None if self.dt is None else self.dt * self.memory_steps

    @property
    def states(self) -> int:
        if self.system is None:
            return self.controller.order * (self.memory_steps or 0)
        return self.system.nstates

    @property
    def discrete(self) -> bool:
        return self.dt is not None

    def response(self, omega: ArrayLike) -> np.ndarray:
        """K_r(jω) (or K_d(e^{jω dt})), shape (W, l, m)."""
        w = np.asarray(omega, dtype=float).reshape(-1)
        if self.discrete:
            return _gl_response(self.controller, self.alpha, self.dt,
                                self.coefficients["weights"], w)
        return _system_response(self.system)(1j * w)

    def frequency_error(self, omega: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Gain error (dB) and phase error (degrees) of K_r against K, each (W, l, m)."""
        w = np.asarray(omega, dtype=float).reshape(-1)
        ratio = self.response(w) / exact_response(self.controller, self.alpha, w)
        return 20 * np.log10(np.abs(ratio)), np.degrees(np.angle(ratio))

    def to_dict(self) -> dict:
        """JSON-ready content (see :func:`realization_from_dict`)."""
        from . import __version__

        sys = self.system
        out: dict[str, Any] = {
            "folmi_version": __version__,
            "kind": "folmi-realization",
            "method": self.method,
            "alpha": self.alpha,
            "controller": self.controller.to_dict(),
            "band": None if self.band is None else list(self.band),
            "order": self.order,
            "dt": self.dt,
            "memory_steps": self.memory_steps,
            "memory": self.memory,
            "states": self.states,
            # GL: rebuilt exactly from the coefficients on reading (n_c L states is large)
            "system": None if sys is None or self.discrete else {
                "A": np.asarray(sys.A), "B": np.asarray(sys.B), "C": np.asarray(sys.C),
                "D": np.asarray(sys.D), "dt": sys.dt},
            "state_map": None if self.discrete else {"C": self.state_map[0],
                                                      "D": self.state_map[1]},
            "error": None if self.error is None else self.error.to_dict(),
            "inner_error": None if self.inner_error is None else self.inner_error.to_dict(),
            "operator_error": None if self.operator_error is None else
            self.operator_error.to_dict(),
            "coefficients": self.coefficients,
        }
        return out


def exact_response(controller: Controller, alpha: float, omega: ArrayLike) -> np.ndarray:
    """K(jω) = C_C ((jω)^α I − A_C)⁻¹ B_C + D_C, shape (W, l, m)."""
    w = np.asarray(omega, dtype=float).reshape(-1)
    s = w**alpha * np.exp(1j * alpha * np.pi / 2)
    nc = controller.order
    if nc == 0:
        return np.broadcast_to(controller.D_C, (w.size, *controller.D_C.shape)).astype(complex)
    M = s[:, None, None] * np.eye(nc) - controller.A_C
    X = np.linalg.solve(M, np.broadcast_to(controller.B_C, (w.size, *controller.B_C.shape)))
    return controller.C_C @ X + controller.D_C


def _error(ratio_fun, band, nchan_ref=None) -> ApproximationError:
    wb, wh = band
    decades = math.log10(wh / wb)
    P = max(int(decades * ERROR_POINTS_PER_DECADE) + 1, 11)
    w = np.logspace(math.log10(wb), math.log10(wh), P)
    Kr, K = ratio_fun(w)
    scale = np.max(np.abs(K), axis=(1, 2), keepdims=True)
    keep = np.abs(K) > 1e-12 * scale
    with np.errstate(all="ignore"):
        ratio = np.where(keep, Kr / np.where(keep, K, 1), 1.0)
    gain = float(np.max(np.abs(20 * np.log10(np.abs(ratio)))))
    phase = float(np.max(np.abs(np.degrees(np.angle(ratio)))))
    rel = float(np.max(np.linalg.norm(Kr - K, 2, axis=(1, 2)) /
                       np.maximum(np.linalg.norm(K, 2, axis=(1, 2)), 1e-300)))
    return ApproximationError((float(wb), float(wh)), gain, phase, rel, P)


def _inner(band) -> tuple[float, float] | None:
    wb, wh = band
    return (wb * 10, wh / 10) if wh / wb > 100 else None


def realize(
    controller: Controller,
    method: str = "oustaloup",
    alpha: float | None = None,
    band: tuple[float, float] | None = None,
    order: int = DEFAULT_ORDER,
    *,
    dt: float | None = None,
    memory: float | None = None,
    memory_steps: int | None = None,
) -> Realization:
    """Realise the fractional controller of order ``alpha`` (required, 0 < α < 2).

    Parameters
    ----------
    method : str
        ``"oustaloup"``, ``"oustaloup-refined"``, ``"matsuda"`` (continuous, integer-order
        :class:`control.StateSpace`) or ``"grunwald-letnikov"`` (discrete).
    band : (ω_b, ω_h)
        Approximation band in rad per time unit (default (1e-3, 1e3)); continuous methods.
    order : int
        N: 2N+1 zeros and poles per controller state (continuous methods).
    dt : float
        Sampling time (GL, required).
    memory, memory_steps
        GL memory as a time (rounded to samples) or as L samples (default 1000 samples).

    Returns
    -------
    Realization
        ``.system`` the StateSpace, ``.error`` the worst gain (dB) / phase (degrees) error
        of K_r(jω) against K(jω) over the band, and more (see :class:`Realization`).
    """
    if alpha is None:
        raise ValueError("give the controller's order alpha (the plant's alpha)")
    a = float(alpha)
    if not math.isfinite(a) or not 0 < a < 2:
        raise ValueError(f"alpha must satisfy 0 < alpha < 2, got {alpha}")
    if method == "grunwald-letnikov":
        return grunwald_letnikov(controller, a, dt, memory=memory, memory_steps=memory_steps)
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if dt is not None or memory is not None or memory_steps is not None:
        raise ValueError(f"dt and memory apply to grunwald-letnikov, not to {method}")
    band = DEFAULT_BAND if band is None else band
    F = integrator_approximation(a, method, band, order)
    band = F.band
    Fss = F.to_ss()
    af, bf, cf, df = (np.asarray(M, dtype=float) for M in (Fss.A, Fss.B, Fss.C, Fss.D))
    df = float(df[0, 0])
    nc, l, m = controller.order, controller.outputs, controller.inputs
    if nc == 0:
        sys = control.ss([], [], [], controller.D_C, inputs=m, outputs=l)
        Cz, Dz = np.zeros((0, 0)), np.zeros((0, m))
    else:
        I = np.eye(nc)
        Mi = I - df * controller.A_C
        if np.linalg.cond(Mi) > 1e12:
            raise ValueError("I − F(∞) A_C is singular: change the band")
        M = np.linalg.inv(Mi)  # z = M (C_f ξ + d_f B_C y): the LFT x_c = F (A_C x_c + B_C y)
        Af, Bf, Cf = np.kron(I, af), np.kron(I, bf), np.kron(I, cf)
        A = Af + Bf @ controller.A_C @ M @ Cf
        B = Bf @ M @ controller.B_C
        C = controller.C_C @ M @ Cf
        D = controller.D_C + df * controller.C_C @ M @ controller.B_C
        sys = control.ss(A, B, C, D)
        Cz, Dz = M @ Cf, df * M @ controller.B_C
    sys = _label(sys, m, l)
    coeff = {"integrator": {"zeros": F.zeros, "poles": F.poles, "gain": F.gain,
                            "integrators": F.integrators, "A": af, "B": bf, "C": cf,
                            "D": df}}

    response = _system_response(sys)

    def kk(w):
        return response(1j * w), exact_response(controller, a, w)

    def ff(w):
        s = 1j * w
        return F(s)[:, None, None], (w**-a * np.exp(-1j * a * np.pi / 2))[:, None, None]

    inner = _inner(band)
    return Realization(
        sys, method, a, controller, (float(band[0]), float(band[1])), int(order), None, None,
        (Cz, Dz), _error(kk, band), None if inner is None else _error(kk, inner),
        _error(ff, band), coeff)


def _label(sys: control.StateSpace, m: int, l: int, dt: float = 0) -> control.StateSpace:
    return control.ss(sys.A, sys.B, sys.C, sys.D, dt, inputs=[f"y{i + 1}" for i in range(m)],
                      outputs=[f"u{i + 1}" for i in range(l)], name="folmi controller")


def grunwald_letnikov_weights(alpha: float, L: int) -> np.ndarray:
    """w_j = (−1)^j C(α, j), j = 0..L (w_0 = 1, w_j = w_{j−1} (1 − (α + 1)/j))."""
    w = np.empty(L + 1)
    w[0] = 1.0
    for j in range(1, L + 1):
        w[j] = w[j - 1] * (1.0 - (alpha + 1.0) / j)
    return w


def _gl_response(controller, alpha, dt, weights, omega) -> np.ndarray:
    """K_d(e^{jωh}) = C_C (h^{−α} W(z) I − A_C)⁻¹ B_C + D_C, W(z) = Σ_j w_j z^{−j}."""
    z1 = np.exp(-1j * np.outer(omega * dt, np.arange(len(weights))))  # z^{−j}
    Wz = z1 @ np.asarray(weights) * dt**-alpha
    nc = controller.order
    if nc == 0:
        return np.broadcast_to(controller.D_C, (omega.size, *controller.D_C.shape)) \
            .astype(complex)
    M = Wz[:, None, None] * np.eye(nc) - controller.A_C
    X = np.linalg.solve(M, np.broadcast_to(controller.B_C, (omega.size, *controller.B_C.shape)))
    return controller.C_C @ X + controller.D_C


def grunwald_letnikov(
    controller: Controller,
    alpha: float,
    dt: float | None,
    *,
    memory: float | None = None,
    memory_steps: int | None = None,
) -> Realization:
    """Short-memory Grünwald–Letnikov implementation with sampling time ``dt``.

    Memory: ``memory_steps`` = L samples, or ``memory`` (time, rounded to samples), default
    1000 samples.  ``error`` is reported on (10/(L dt), 0.1/dt) (where the truncation and
    the O(ω dt) discretisation error are both small) when that band is not empty.
    """
    if dt is None:
        raise ValueError("grunwald-letnikov needs the sampling time dt")
    h = float(dt)
    if not math.isfinite(h) or h <= 0:
        raise ValueError(f"dt must be a finite number > 0, got {dt}")
    if memory is not None and memory_steps is not None:
        raise ValueError("give memory (time) or memory_steps (samples), not both")
    if memory is not None:
        mem = float(memory)
        if not math.isfinite(mem) or mem < h:
            raise ValueError(f"memory must be a time >= dt, got {memory}")
        L = int(round(mem / h))
    else:
        L = DEFAULT_MEMORY_STEPS if memory_steps is None else memory_steps
        if isinstance(L, bool) or not float(L).is_integer() or int(L) < 1:
            raise ValueError(f"memory_steps must be an integer >= 1, got {memory_steps!r}")
        L = int(L)
    if L > MAX_MEMORY_STEPS:
        raise ValueError(f"a memory of {L:,} samples is above the limit of "
                         f"{MAX_MEMORY_STEPS:,} (shorten memory or lengthen dt)")
    nc, l, m = controller.order, controller.outputs, controller.inputs
    w = grunwald_letnikov_weights(alpha, L)
    ha = h**alpha
    coeff: dict[str, Any] = {"weights": w, "dt": h, "memory_steps": L}
    if nc == 0:
        sys = control.ss([], [], [], controller.D_C, h, inputs=m, outputs=l)
        Cz, Dz = np.zeros((0, 0)), np.zeros((0, m))
    else:
        Mg = np.linalg.inv(np.eye(nc) - ha * controller.A_C)  # x_k = M (H y_k − Σ w_j x_{k−j})
        H = ha * controller.B_C
        coeff.update(M=Mg, H=H)
        Wrow = np.kron(w[1:][None, :], np.eye(nc))  # (nc, nc L)
        xk_X = -Mg @ Wrow  # x_k = xk_X X_k + xk_y y_k, X_k = [x_{k−1}; ...; x_{k−L}]
        xk_y = Mg @ H
        Cz, Dz = xk_X, xk_y
        if nc * L <= MAX_GL_STATES:
            N = nc * L
            Ad = np.zeros((N, N))
            Ad[nc:, :-nc] = np.eye(N - nc)  # shift the history
            Ad[:nc] += xk_X
            Bd = np.zeros((N, m))
            Bd[:nc] = xk_y
            Cd = controller.C_C @ xk_X
            Dd = controller.D_C + controller.C_C @ xk_y
            sys = control.ss(Ad, Bd, Cd, Dd, h)
        else:
            sys = None
    if sys is not None:
        sys = _label(sys, m, l, h)

    def kk(om):
        return _gl_response(controller, alpha, h, w, om), exact_response(controller, alpha, om)

    def ff(om):  # h^{−α} W(e^{jωh}) against (jω)^α, as the approximation of s^{−α}
        z1 = np.exp(-1j * np.outer(om * h, np.arange(L + 1)))
        return (1 / (z1 @ w / ha))[:, None, None], \
            (om**-alpha * np.exp(-1j * alpha * np.pi / 2))[:, None, None]

    lo, hi = 10.0 / (L * h), 0.1 / h
    ok = hi > lo
    return Realization(
        sys, "grunwald-letnikov", float(alpha), controller, None, None, h, L, (Cz, Dz),
        _error(kk, (lo, hi)) if ok else None, None, _error(ff, (lo, hi)) if ok else None,
        coeff)


def controller_to_statespace(controller: Controller) -> control.StateSpace:
    """control.StateSpace(A_C, B_C, C_C, D_C), inputs y, outputs u: K(s) itself when α = 1
    (for another α it is the controller with s^α read as s, not an approximation)."""
    c = controller
    if c.order == 0:
        return _label(control.ss([], [], [], c.D_C), c.inputs, c.outputs)
    return _label(control.ss(c.A_C, c.B_C, c.C_C, c.D_C), c.inputs, c.outputs)


def controller_from_statespace(sys: control.StateSpace) -> Controller:
    """The Controller with the matrices (A, B, C, D) of a continuous StateSpace."""
    if not isinstance(sys, control.StateSpace) or control.isdtime(sys, strict=True):
        raise ValueError("expected a continuous-time control.StateSpace")
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    if A.shape[0] == 0:
        return Controller.static(D)
    return Controller(A, B, C, D)


# ------------------------------------------------------------------------ file output


def realization_from_dict(data: dict, src: str = "<realization>") -> Realization:
    """Rebuild a :class:`Realization` from :meth:`Realization.to_dict` content (as JSON).

    A Grünwald–Letnikov realisation is rebuilt from (controller, α, dt, L) and its weights
    are checked against the file; a continuous one keeps the file's matrices, and its error
    reports are re-computed from them.  Raises :class:`folmi.io.InputError` naming ``src``
    and the key for malformed content.
    """
    from .io import InputError, _matrix, controller_from_dict

    if not isinstance(data, dict) or data.get("kind") != "folmi-realization":
        raise InputError(src, "kind", "not a folmi realization file (kind must be "
                         "'folmi-realization'; write one with folmi realize)")
    for key in ("method", "alpha", "controller"):
        if key not in data:
            raise InputError(src, key, "missing key")
    method = data["method"]
    if method not in METHODS:
        raise InputError(src, "method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    alpha = data["alpha"]
    if isinstance(alpha, bool) or not isinstance(alpha, int | float) or not 0 < alpha < 2:
        raise InputError(src, "alpha", f"must be a number in (0, 2), got {alpha!r}")
    if not isinstance(data["controller"], dict):
        raise InputError(src, "controller", "expected a controller table")
    ctrl = controller_from_dict(data["controller"], src)
    if method == "grunwald-letnikov":
        dt, L = data.get("dt"), data.get("memory_steps")
        if isinstance(dt, bool) or not isinstance(dt, int | float) or not dt > 0:
            raise InputError(src, "dt", f"must be a number > 0, got {dt!r}")
        if isinstance(L, bool) or not isinstance(L, int) or L < 1:
            raise InputError(src, "memory_steps", f"must be an integer >= 1, got {L!r}")
        real = grunwald_letnikov(ctrl, float(alpha), float(dt), memory_steps=L)
        stored = (data.get("coefficients") or {}).get("weights")
        if stored is not None:
            try:
                ok = np.allclose(np.array(stored, dtype=float), real.coefficients["weights"],
                                 rtol=1e-12, atol=0)
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise InputError(src, "coefficients.weights", "do not match alpha and "
                                 "memory_steps")
        return real
    sysd = data.get("system")
    if not isinstance(sysd, dict):
        raise InputError(src, "system", "missing state-space matrices (A, B, C, D)")
    l, m = ctrl.outputs, ctrl.inputs
    mats = {}
    for key in ("A", "B", "C", "D"):
        if key not in sysd:
            raise InputError(src, f"system.{key}", "missing key")
        mats[key] = _matrix(sysd[key], src, f"system.{key}", allow_empty=True)
    A = mats["A"]
    if A.size and (A.ndim != 2 or A.shape[0] != A.shape[1]):
        raise InputError(src, "system.A", f"must be a square matrix, got shape {A.shape}")
    n = A.shape[0] if A.ndim == 2 else 0
    for key, shape in {"A": (n, n), "B": (n, m), "C": (l, n), "D": (l, m)}.items():
        arr = mats[key]
        if arr.size == 0 and 0 in shape:
            mats[key] = np.zeros(shape)
        elif arr.shape != shape:
            raise InputError(src, f"system.{key}", f"must be {shape[0]}x{shape[1]}, got "
                             f"{'x'.join(map(str, arr.shape))}")
    sys = _label(control.ss(mats["A"], mats["B"], mats["C"], mats["D"]), m, l)
    smap = data.get("state_map") or {}
    if not isinstance(smap, dict):
        raise InputError(src, "state_map", "must be a table with keys C and D")
    try:
        Cz = (_matrix(smap["C"], src, "state_map.C", allow_empty=True) if "C" in smap
              else np.zeros((ctrl.order, n))).reshape(ctrl.order, n)
        Dz = (_matrix(smap["D"], src, "state_map.D", allow_empty=True) if "D" in smap
              else np.zeros((ctrl.order, m))).reshape(ctrl.order, m)
    except ValueError:
        raise InputError(src, "state_map", f"must map {n} states to {ctrl.order}") from None
    band = data.get("band")
    try:
        band = _check_band(band, 0.0)
    except ValueError as exc:
        raise InputError(src, "band", str(exc)) from None
    if not (BAND_MIN <= band[0] and band[1] <= BAND_MAX):
        raise InputError(src, "band", f"frequencies must lie in [{BAND_MIN:g}, "
                         f"{BAND_MAX:g}] rad per time unit, got ({band[0]:g}, {band[1]:g})")
    a = float(alpha)

    response = _system_response(sys)

    def kk(w):
        return response(1j * w), exact_response(ctrl, a, w)

    inner = _inner(band)
    try:
        errors = _error(kk, band), None if inner is None else _error(kk, inner)
    except ValueError as exc:  # too costly to evaluate (statespace_response)
        raise InputError(src, "system", str(exc)) from None
    return Realization(sys, method, a, ctrl, band, data.get("order"), None, None, (Cz, Dz),
                       *errors, None, data.get("coefficients") or {})


def default_band(plant, controller: Controller) -> tuple[float, float]:
    """Two decades beyond the nominal closed-loop mode frequencies |λ|^(1/α), in decades."""
    from .models import closed_loop

    A0, B0 = plant.nominal()
    lam = np.abs(np.linalg.eigvals(closed_loop(A0, B0, plant.C, controller)))
    sc = lam[lam > 1e-12] ** (1 / plant.alpha)
    lo, hi = (float(sc.min()), float(sc.max())) if sc.size else (1.0, 1.0)
    return 10.0 ** (math.floor(math.log10(lo)) - 2), 10.0 ** (math.ceil(math.log10(hi)) + 2)


def load_realization(path) -> Realization:
    """Read a realisation JSON written by ``folmi realize`` (InputError when malformed)."""
    from .io import read_mapping

    return realization_from_dict(read_mapping(path), str(path))  # size, type, depth limits


def _c_array(name: str, M: np.ndarray) -> str:
    M = np.atleast_2d(np.asarray(M, dtype=float))
    rows = ",\n    ".join("{" + ", ".join(f"{x:.17g}" for x in row) + "}" for row in M)
    return f"static const double {name}[{M.shape[0]}][{M.shape[1]}] = {{\n    {rows}\n}};\n"


def _c_vector(name: str, v: np.ndarray) -> str:
    v = np.asarray(v, dtype=float).reshape(-1)
    body = ",\n    ".join(", ".join(f"{x:.17g}" for x in v[i:i + 4]) for i in range(0, v.size, 4))
    return f"static const double {name}[{v.size}] = {{\n    {body}\n}};\n"


def c_header(real: Realization, prefix: str = "folmi_ctrl", dt: float | None = None) -> str:
    """A self-contained C99 header with the coefficients and a step function.

    GL: ``PREFIX_step(state, y, u)`` runs x_k = M (H y_k − Σ_{j=1}^{L} w_j x_{k−j}),
    u_k = C_C x_k + D_C y_k with a ring buffer of the last L states.  Continuous
    realisations: the matrices A, B, C, D; with ``dt`` also their Tustin discretisation and
    a step function ξ_{k+1} = A_d ξ_k + B_d y_k, u_k = C_d ξ_k + D_d y_k.
    """
    if not prefix.isidentifier():
        raise ValueError(f"prefix must be a C identifier, got {prefix!r}")
    P, G = prefix, prefix.upper()
    ctrl = real.controller
    nc, l, m = ctrl.order, ctrl.outputs, ctrl.inputs
    lines = [
        f"/* {P}.h: written by folmi realize ({real.method}); do not edit.",
        " * Fractional controller D^alpha x_c = A_C x_c + B_C y, u = C_C x_c + D_C y,",
        f" * alpha = {real.alpha:.17g}, n_c = {nc}, inputs y: {m}, outputs u: {l}.",
    ]
    body: list[str] = []
    if real.discrete:
        L = real.memory_steps
        lines += [
            f" * Grunwald-Letnikov, sampling time dt = {real.dt:.17g}, memory L = {L} samples"
            f" ({real.memory:.6g} time units). At each sample k (y_k measured):",
            " *   x_k = M (H y_k - sum_{j=1}^{L} w_j x_{k-j}),  u_k = C_C x_k + D_C y_k,",
            " * M = (I - dt^alpha A_C)^-1, H = dt^alpha B_C, w_j = (-1)^j binom(alpha, j). */",
        ]
        body += [f"#define {G}_NC {nc}", f"#define {G}_NY {m}", f"#define {G}_NU {l}",
                 f"#define {G}_MEMORY {L}", f"static const double {P}_dt = {real.dt:.17g};", ""]
        body.append(_c_array(f"{P}_DC", ctrl.D_C))
        if nc:
            c = real.coefficients
            body += [_c_vector(f"{P}_w", c["weights"][1:]), _c_array(f"{P}_M", c["M"]),
                     _c_array(f"{P}_H", c["H"]), _c_array(f"{P}_CC", ctrl.C_C)]
            body += [
                f"typedef struct {{ double x[{G}_MEMORY][{G}_NC]; int head; }} {P}_state;",
                "",
                "/* all past states zero (the controller at rest) */",
                f"static inline void {P}_init({P}_state *s) {{",
                f"    for (int j = 0; j < {G}_MEMORY; ++j)",
                f"        for (int i = 0; i < {G}_NC; ++i) s->x[j][i] = 0.0;",
                "    s->head = 0;",
                "}",
                "",
                f"static inline void {P}_step({P}_state *s, const double y[{G}_NY], "
                f"double u[{G}_NU]) {{",
                f"    double r[{G}_NC], x[{G}_NC];",
                f"    for (int i = 0; i < {G}_NC; ++i) {{",
                "        r[i] = 0.0;",
                f"        for (int q = 0; q < {G}_NY; ++q) r[i] += {P}_H[i][q] * y[q];",
                "    }",
                f"    for (int j = 1; j <= {G}_MEMORY; ++j) {{  /* x_{{k-j}} is at head - j */",
                f"        int p = (s->head - j + {G}_MEMORY) % {G}_MEMORY;",
                f"        for (int i = 0; i < {G}_NC; ++i) r[i] -= {P}_w[j - 1] * s->x[p][i];",
                "    }",
                f"    for (int i = 0; i < {G}_NC; ++i) {{",
                "        x[i] = 0.0;",
                f"        for (int q = 0; q < {G}_NC; ++q) x[i] += {P}_M[i][q] * r[q];",
                "    }",
                f"    for (int i = 0; i < {G}_NC; ++i) s->x[s->head][i] = x[i];",
                f"    s->head = (s->head + 1) % {G}_MEMORY;",
                f"    for (int o = 0; o < {G}_NU; ++o) {{",
                "        u[o] = 0.0;",
                f"        for (int i = 0; i < {G}_NC; ++i) u[o] += {P}_CC[o][i] * x[i];",
                f"        for (int q = 0; q < {G}_NY; ++q) u[o] += {P}_DC[o][q] * y[q];",
                "    }",
                "}",
            ]
        else:
            body += _static_step(P, G)
    else:
        sys = real.system
        A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
        n = A.shape[0]
        lines += [
            f" * Integer-order realisation ({real.method}, band {real.band[0]:g} to "
            f"{real.band[1]:g} rad/time unit, N = {real.order}): {n} states,",
            " *   xi' = A xi + B y,  u = C xi + D y."
            + (f" Tustin discretisation with dt = {dt:.17g}:" if dt else ""),
            " *   xi_{k+1} = Ad xi_k + Bd y_k,  u_k = Cd xi_k + Dd y_k." if dt else "",
            f" * Error against the exact K(jw) in the band: {real.error.gain_db:.3g} dB, "
            f"{real.error.phase_deg:.3g} degrees. */",
        ]
        lines = [ln for ln in lines if ln]
        body += [f"#define {G}_NX {n}", f"#define {G}_NY {m}", f"#define {G}_NU {l}", ""]
        if n:
            body += [_c_array(f"{P}_A", A), _c_array(f"{P}_B", B), _c_array(f"{P}_C", C)]
        body.append(_c_array(f"{P}_D", D))
        if dt and n:
            dsys = control.c2d(sys, dt, "tustin")
            body += [f"static const double {P}_dt = {dt:.17g};",
                     _c_array(f"{P}_Ad", dsys.A), _c_array(f"{P}_Bd", dsys.B),
                     _c_array(f"{P}_Cd", dsys.C), _c_array(f"{P}_Dd", dsys.D)]
            body += [
                f"typedef struct {{ double xi[{G}_NX]; }} {P}_state;",
                "",
                f"static inline void {P}_init({P}_state *s) {{",
                f"    for (int i = 0; i < {G}_NX; ++i) s->xi[i] = 0.0;",
                "}",
                "",
                f"static inline void {P}_step({P}_state *s, const double y[{G}_NY], "
                f"double u[{G}_NU]) {{",
                f"    double nx[{G}_NX];",
                f"    for (int o = 0; o < {G}_NU; ++o) {{",
                "        u[o] = 0.0;",
                f"        for (int i = 0; i < {G}_NX; ++i) u[o] += {P}_Cd[o][i] * s->xi[i];",
                f"        for (int q = 0; q < {G}_NY; ++q) u[o] += {P}_Dd[o][q] * y[q];",
                "    }",
                f"    for (int i = 0; i < {G}_NX; ++i) {{",
                "        nx[i] = 0.0;",
                f"        for (int j = 0; j < {G}_NX; ++j) nx[i] += {P}_Ad[i][j] * s->xi[j];",
                f"        for (int q = 0; q < {G}_NY; ++q) nx[i] += {P}_Bd[i][q] * y[q];",
                "    }",
                f"    for (int i = 0; i < {G}_NX; ++i) s->xi[i] = nx[i];",
                "}",
            ]
    text = "\n".join(lines) + f"\n#ifndef {G}_H\n#define {G}_H\n\n" + "\n".join(body)
    return text + f"\n\n#endif /* {G}_H */\n"


def _static_step(P: str, G: str) -> list[str]:
    return [
        f"typedef struct {{ int unused; }} {P}_state;",
        f"static inline void {P}_init({P}_state *s) {{ s->unused = 0; }}",
        f"static inline void {P}_step({P}_state *s, const double y[{G}_NY], "
        f"double u[{G}_NU]) {{",
        "    (void)s;",
        f"    for (int o = 0; o < {G}_NU; ++o) {{",
        "        u[o] = 0.0;",
        f"        for (int q = 0; q < {G}_NY; ++q) u[o] += {P}_DC[o][q] * y[q];",
        "    }",
        "}",
    ]
