"""The structured singular value on the stability boundary: proofs whose cost grows with k².

For a fixed controller the closed loop is A_cl(δ) = A0 + U diag(δ) Vᵀ, δ in [−1, 1]^k
(:mod:`folmi.lft`), and det(λI − A_cl(δ)) = det(λI − A0) det(I − diag(δ) M(λ)) with
M(λ) = Vᵀ(λI − A0)⁻¹U.  The box is robustly stable iff A0 is stable and no member has an
eigenvalue on the boundary rays λ = ω e^{±iαπ/2}, i.e. I − diag(δ) M(λ) is nonsingular there
for every δ (the eigenvalues move continuously over the connected box; by conjugate
symmetry the ray with the + sign suffices).  This is μ(M(λ)) < 1 for real diagonal δ.

A sufficient condition (Fan, Tits and Doyle 1991): real diagonal scalings D = diag(d) with
d >= 0 and G = diag(g) with

    H = D − Mᴴ D M − j(G M − Mᴴ G) ≻ 0.

(If (I − ΔM)v = 0 with v ≠ 0, let w = Mv, so v = Δw; vᴴ G w = Σ δ_i g_i |w_i|² is real, so
vᴴ H v = Σ d_i (δ_i² − 1)|w_i|² <= 0, which contradicts H ≻ 0.)

A proof covers [0, R] by intervals, each with its own (d, g):

- on an interval, every λ of the ray (for every order within ``ALPHA_REL``·α of α) lies in a
  disc |λ − λc| <= r; with Y ≈ (λc I − A0)⁻¹ and E_c = I − (λc I − A0)Y in ball arithmetic,
  e = ‖E_c‖ + r‖Y‖ <= 1/2 gives M(λ) = VᵀYU + Δ with
  ‖Δ‖₂ <= ‖VᵀY‖ (‖E_c U‖ + r‖YU‖) / (1 − e)  (since (λI − A0)⁻¹ = Y(I − E)⁻¹);
- H is proved ≻ 0 at the centre M_c by Rump's test on its real form, shifted by
  2‖D‖‖M_c‖ε + ‖D‖ε² + 2‖G‖ε ≥ ‖H(M_c + Δ) − H(M_c)‖₂ for ‖Δ‖ <= ε;
- beyond R = ‖A0‖ + 2‖U‖‖V‖, ‖M(λ)‖ <= 1/2, so I − ΔM is nonsingular for ‖Δ‖ <= 1;
- A0 is proved stable by Bauer and Fike: with A0 X ≈ X Λ (numerical eigenvectors),
  every eigenvalue of A0 lies within ‖X⁻¹‖ ‖A0 X − X Λ‖ of some λ_i.

A0, U and V are balls that contain the exact data of a box that contains the box as
written (:func:`folmi.certificates.exact_box_factors`), so a proof holds for the exact box.
The scalings are found numerically (a small SDP per frequency, Clarabel); only the proof
above decides.  Memory and time grow with k² and N³ per interval; no vertex is enumerated.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .lmi.rigorous import ALPHA_REL, ETA, INFL, Ball, U, bmatmul, spd_proof

__all__ = ["MuCertificate", "Scaling", "mu_certificate", "check_scalings", "mu_upper",
           "nominal_stable", "mu_margin", "MuBound", "mu_bounds"]

MAX_INTERVALS = 2048  # frequency intervals of one proof, at most
INITIAL_INTERVALS = 48  # geometric grid the covering starts from
MAX_SPLITS = 40  # halvings of one interval before the proof gives up there


def _one_thread(fn):
    """Run with one BLAS thread: the products here are small (k, N <= a few hundred), and a
    multithreaded BLAS on a busy machine made them 7-16x slower (measured here)."""
    @functools.wraps(fn)
    def run(*args, **kwargs):
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1, user_api="blas"):
            return fn(*args, **kwargs)
    return run


# ---------------------------------------------------------------- complex balls
@dataclass(frozen=True)
class _CB:
    """A complex ball array: the exact value's real part in ``re``, imaginary part in ``im``."""

    re: Ball
    im: Ball

    @property
    def T(self) -> _CB:
        return _CB(self.re.T, self.im.T)

    def H(self) -> _CB:  # conjugate transpose
        return _CB(self.re.T, -self.im.T)

    def __add__(self, o: _CB) -> _CB:
        return _CB(self.re + o.re, self.im + o.im)

    def __sub__(self, o: _CB) -> _CB:
        return _CB(self.re - o.re, self.im - o.im)

    @property
    def mid(self) -> np.ndarray:
        return self.re.mid + 1j * self.im.mid

    @property
    def finite(self) -> bool:
        return self.re.finite and self.im.finite


def _zero(shape) -> Ball:
    return Ball(np.zeros(shape), np.zeros(shape))


def _exact(x) -> _CB:
    """A complex (or real) double array as an exact complex ball."""
    x = np.asarray(x)
    re = np.ascontiguousarray(np.real(x), dtype=float)
    im = np.ascontiguousarray(np.imag(x), dtype=float) if np.iscomplexobj(x) \
        else np.zeros(re.shape)
    return _CB(Ball(re, np.zeros(re.shape)), Ball(im, np.zeros(im.shape)))


def _real(b: Ball) -> _CB:
    return _CB(b, _zero(b.mid.shape))


def _cmul(a: _CB, b: _CB) -> _CB:
    """Ball product of complex matrices through four real ball products."""
    return _CB(bmatmul(a.re, b.re) - bmatmul(a.im, b.im),
               bmatmul(a.re, b.im) + bmatmul(a.im, b.re))


def _up(x: float) -> float:
    """x rounded up by a relative margin that covers the rounding of the few operations
    that formed it (every bound below is a short sum or product of upper bounds)."""
    return float(np.nextafter(x * INFL, np.inf)) if np.isfinite(x) else np.inf


def _frob(b: _CB) -> float:
    """An upper bound of the Frobenius (hence spectral) norm of every member of b."""
    s = np.sum((np.abs(b.re.mid) + b.re.rad) ** 2) + np.sum((np.abs(b.im.mid) + b.im.rad) ** 2)
    n = b.re.mid.size
    return _up(math.sqrt(_up(float(s) * (1 + 2 * (n + 2) * U))))


def _embed(h: _CB) -> Ball:
    """The real form [[Re, −Im], [Im, Re]] of a Hermitian ball matrix (same eigenvalues)."""
    from .lmi.rigorous import block

    return block([[h.re, -h.im], [h.im, h.re]])


def _norm2(b: _CB) -> float:
    """An upper bound of ‖X‖₂ over the ball: the numerical σ_max, proved by Rump's test on
    t²I − XᴴX (or t²I − XXᴴ, the smaller), or the Frobenius norm when that is smaller or
    the proof fails."""
    fro = _frob(b)
    if not np.isfinite(fro) or not b.finite:
        return np.inf
    try:
        s = float(np.linalg.norm(b.mid, 2))
    except np.linalg.LinAlgError:  # pragma: no cover - SVD failure: the Frobenius bound
        return fro
    t = _up(s * (1 + 1e-7) + 1e-300)
    if t >= fro:
        return fro
    G = _cmul(b, b.H()) if b.re.mid.shape[0] < b.re.mid.shape[1] else _cmul(b.H(), b)
    n = G.re.mid.shape[0]
    shift = _real(Ball(np.eye(n) * (t * t), np.zeros((n, n))))
    if spd_proof(_embed(shift - G)).ok[0]:
        return t
    return fro


# ---------------------------------------------------------------- the ray and the data
def _ray(alpha: float) -> tuple[float, float, float]:
    """(ĉ, ŝ, err): |cos φ − ĉ|, |sin φ − ŝ| <= err for φ = α'π/2 and every order α'
    within ALPHA_REL·α of α (φ̂ = fl(fl(απ̂)/2) is within 3u·φ̂ + 2e-16 of απ/2)."""
    phi = alpha * np.pi / 2
    err = ALPHA_REL * alpha * np.pi / 2 + 4 * U * max(1.0, phi) + 4e-16
    return float(np.cos(phi)), float(np.sin(phi)), _up(err + 2 * U)


@dataclass(frozen=True)
class _Data:
    """Balls of the exact A0 (+ σI), U and Vᵀ, and the tail bound R."""

    A0: Ball
    Uc: _CB  # (N, k) exact doubles
    Vt: _CB  # (k, N)
    alpha: float
    omega_max: float


def _data(plant, controller, decay: float = 0.0) -> _Data | None:
    """The factors of a box containing the box as written; None if they are not finite."""
    from .certificates import exact_box_factors
    from .lmi.rigorous import scalar_ball

    A0, M, R = exact_box_factors(plant, controller)
    if decay:
        A0 = A0 + scalar_ball(decay).scale_eye(A0.mid.shape)
    Uc, Vt = _exact(M), _real(R)
    if not (A0.finite and Vt.finite and np.all(np.isfinite(M))):
        return None
    nA, nU, nV = _frob(_real(A0)), _frob(Uc), _frob(Vt)
    R_ = _up(nA + _up(2 * _up(nU * nV))) + 1e-300  # ‖M(λ)‖ <= 1/2 for |λ| >= R
    if not np.isfinite(R_):
        return None
    return _Data(A0, Uc, Vt, float(plant.alpha), R_)


@dataclass(frozen=True)
class _Enclosure:
    """M(λ) = M_c − z M1 + Δ with |z| <= r and ‖Δ‖₂ <= eps, for every λ of an interval
    (M_c, M1 exact doubles)."""

    Mc: np.ndarray  # (k, k) complex
    eps: float
    norm: float  # upper bound of ‖M_c‖₂
    M1: np.ndarray | None = None  # (k, k) complex; None: the first order is in eps
    r: float = 0.0
    norm1: float = 0.0  # upper bound of ‖M1‖₂


@dataclass(frozen=True)
class _Pieces:
    """The balls of an interval's resolvent bound (:func:`_enclose`), before scaling."""

    VY: _CB  # VᵀY (k, N)
    YU: _CB  # YU (N, k)
    M: _CB  # VᵀYU (k, k)
    M1: _CB  # VᵀY²U (k, k)
    VYEU: _CB  # VᵀY E_c U (k, k)
    EU: _CB  # E_c U (N, k)
    e: float  # ‖E‖ over the interval (<= 1/2)
    r: float  # |λ − λc| <= r


def _enclose(data: _Data, lo: float, hi: float) -> _Pieces | None:
    """The resolvent bound of M on the interval [lo, hi] of the ray, or None (too wide, or
    a pole of the resolvent nearby)."""
    c, s, err = _ray(data.alpha)
    wc = (lo + hi) / 2
    lam = complex(wc * c, wc * s)  # exact complex double λc
    h = max(hi - wc, wc - lo)
    r = _up(h + _up(wc * 2 * (err + 2 * U)) + 1e-300)  # |λ − λc| <= r on the interval
    N = data.A0.mid.shape[0]
    eye = np.eye(N)
    Z = _CB(Ball(eye * lam.real, np.zeros((N, N))) - data.A0,
            Ball(eye * lam.imag, np.zeros((N, N))))  # λc I − A0
    try:
        with np.errstate(all="ignore"):
            Ym = np.linalg.inv(Z.mid)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(Ym)):
        return None
    Y = _exact(Ym)
    E = _real(Ball(eye, np.zeros((N, N)))) - _cmul(Z, Y)
    e = _up(_frob(E) + _up(r * _norm2(Y)))
    if not e <= 0.5:  # fail closed (NaN too)
        return None
    YU, VY = _cmul(Y, data.Uc), _cmul(data.Vt, Y)
    EU = _cmul(E, data.Uc)
    pieces = _Pieces(VY, YU, _cmul(data.Vt, YU), _cmul(VY, YU), _cmul(VY, EU), EU, e, r)
    return pieces if all(x.finite for x in (VY, YU, pieces.M, pieces.M1, pieces.VYEU, EU)) \
        else None


def _pow2(d: np.ndarray) -> np.ndarray:
    """Powers of two s_i near sqrt(d_i) (1 where d_i is 0): scaling by them is exact."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ex = np.where(d > 0, np.round(0.5 * np.log2(np.where(d > 0, d, 1.0))), 0.0)
    return 2.0 ** np.clip(ex, -400, 400)


def _rows(b: _CB, s: np.ndarray) -> _CB:
    return _CB(Ball(b.re.mid * s[:, None], b.re.rad * s[:, None]),
               Ball(b.im.mid * s[:, None], b.im.rad * s[:, None]))


def _cols(b: _CB, s: np.ndarray) -> _CB:
    return _CB(Ball(b.re.mid * s[None], b.re.rad * s[None]),
               Ball(b.im.mid * s[None], b.im.rad * s[None]))


def _scaled(p: _Pieces, s: np.ndarray) -> _Enclosure | None:
    """The enclosure of S M S⁻¹ (S = diag(s), powers of two: exact) on the interval:
    S M(λ) S⁻¹ = S VᵀYU S⁻¹ + Δ with, since (λI − A0)⁻¹ = Y F⁻¹ (F = (λI − A0)Y = I − E,
    E = E_c − (λ − λc)Y),  M(λ) − VᵀYU = VᵀY E_c U − (λ − λc) VᵀY²U + VᵀY F⁻¹ E² U:
    ‖Δ‖ <= ‖S VᵀY E_c U S⁻¹‖ + r‖S M1 S⁻¹‖ + ‖S VᵀY‖ e (‖E_c U S⁻¹‖ + r‖Y U S⁻¹‖) / (1 − e)
    plus the radius of the centre."""
    inv = 1.0 / s
    VY, YU, EU = _rows(p.VY, s), _cols(p.YU, inv), _cols(p.EU, inv)
    Mb = _cols(_rows(p.M, s), inv)
    M1 = _cols(_rows(p.M1, s), inv)
    VYEU = _cols(_rows(p.VYEU, s), inv)
    second = _up(_norm2(VY) * _up(p.e * _up(_frob(EU) + _up(p.r * _norm2(YU)))) / (1 - p.e))

    def rad(b: _CB) -> float:
        z = np.zeros(b.re.mid.shape)
        return _frob(_CB(Ball(z, b.re.rad), Ball(z, b.im.rad)))

    eps = _up(_up(_frob(VYEU) + second) + _up(rad(Mb) + _up(p.r * rad(M1))))
    Mc, M1c = Mb.mid, M1.mid
    if not (np.isfinite(eps) and np.all(np.isfinite(Mc)) and np.all(np.isfinite(M1c))):
        return None
    return _Enclosure(Mc, eps, _norm2(_exact(Mc)), M1c, p.r, _norm2(_exact(M1c)))


def _prove(p: _Pieces, d, g, lam=None) -> bool:
    """The scalings (d, g) (λ: the S-procedure multiplier) proved on the interval of p, in
    the coordinates S M S⁻¹ with S = diag(_pow2(d)) (the same det(I − ΔM))."""
    d, g = np.asarray(d, dtype=float), np.asarray(g, dtype=float)
    if d.shape != g.shape or d.shape != (p.M.re.mid.shape[0],) or not (
            np.all(np.isfinite(d)) and np.all(np.isfinite(g)) and np.all(d >= 0)):
        return False
    s = _pow2(d)
    enc = _scaled(p, s)
    return enc is not None and _prove_h(enc, d / (s * s), g / (s * s), lam)


def _centre(p: _Pieces) -> np.ndarray:
    """M at the interval's centre (doubles), for the numerical scalings."""
    return p.M.mid


def _h_ball(Mc: np.ndarray, d: np.ndarray, g: np.ndarray) -> _CB:
    """H = D − Mᴴ D M − j(G M − Mᴴ G) for the exact M_c, d, g, in ball arithmetic."""
    k = len(d)
    M = _exact(Mc)
    Db, Gb = _real(Ball(np.diag(d), np.zeros((k, k)))), _real(Ball(np.diag(g), np.zeros((k, k))))
    MDM = _cmul(M.H(), _cmul(Db, M))
    W = _cmul(Gb, M) - _cmul(M.H(), Gb)  # −jW = Im W − j Re W
    return _CB(Db.re - MDM.re + W.im, -MDM.im - W.re)


def _prove_h(enc: _Enclosure, d: np.ndarray, g: np.ndarray, lam: float | None = None) -> bool:
    """H(M) ≻ 0 for every M = M_c − z M1 + Δ of the enclosure (module docstring).

    With Q = M_cᴴD + jG and K = Q M1,  H(M_c − zM1) = H(M_c) + z̄K + zKᴴ − |z|² M1ᴴDM1 and
    z̄K + zKᴴ ≽ −KKᴴ/τ − |z|²τI (τ > 0); the rest Δ changes H by at most
    2(‖Q‖ + r‖D‖‖M1‖)ε + ‖D‖ε² (the same bound with QΔ + ΔᴴQᴴ ≼ QQᴴ/λ + λε²I when the
    first order is not separated).  It suffices that H(M_c) − KKᴴ/τ − (shift)I ≻ 0."""
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(g)) and np.all(d >= 0)):
        return False
    k = len(d)
    dm = float(np.max(d, initial=0.0))
    eps = enc.eps
    M = _exact(enc.Mc)
    Db = _real(Ball(np.diag(d), np.zeros((k, k))))
    Gb = Ball(np.diag(g), np.zeros((k, k)))
    MD = _cmul(M.H(), Db)
    Q = _CB(MD.re, MD.im + Gb)  # M_cᴴD + jG
    nQ = _norm2(Q)
    H = _h_ball(enc.Mc, d, g)
    if enc.M1 is not None and enc.r > 0:
        K = _cmul(Q, _exact(enc.M1))
        KK = _cmul(K, K.H())
        tau = _best_tau(H.mid, KK.mid, enc.r)
        tb = Ball(np.float64(1 / tau), np.float64(_up(abs(1 / tau) * 2 * U)))
        H = H - _CB(KK.re.scale(tb), KK.im.scale(tb))
        r2 = _up(enc.r * enc.r)
        nQz = _up(nQ + _up(enc.r * _up(dm * enc.norm1)))
        shift = _up(_up(r2 * tau) + _up(r2 * _up(dm * _up(enc.norm1 * enc.norm1))))
        shift = _up(shift + _up(_up(2 * _up(nQz * eps)) + _up(dm * eps * eps)))
    else:
        lin = 0.0
        if nQ > 0 and eps > 0:
            lam = nQ / eps if lam is None or not (np.isfinite(lam) and lam > 0) else float(lam)
            tb = Ball(np.float64(1 / lam), np.float64(_up(abs(1 / lam) * 2 * U)))
            QQ = _cmul(Q, Q.H())
            H = H - _CB(QQ.re.scale(tb), QQ.im.scale(tb))
            lin = _up(lam * eps * eps)
        shift = _up(lin + _up(dm * eps * eps))
    if not np.isfinite(shift):
        return False
    Hs = H - _real(Ball(np.eye(k) * shift, np.zeros((k, k))))
    return bool(spd_proof(_embed(Hs)).ok[0])


def _best_tau(H: np.ndarray, KK: np.ndarray, r: float) -> float:
    """τ > 0 that (numerically) maximises λ_min(H − KKᴴ/τ − r²τI) over a few candidates."""
    nK = math.sqrt(max(float(np.linalg.norm(KK, 2)), 1e-300))
    best, val = nK / r, -np.inf
    for f in (1.0, 0.5, 0.25, 0.1, 0.03, 2.0):
        tau = f * nK / r
        with np.errstate(all="ignore"):
            v = float(np.linalg.eigvalsh((H + H.conj().T) / 2 - KK / tau).min()) - r * r * tau
        if v > val:
            best, val = tau, v
    return best if np.isfinite(best) and best > 0 else 1.0


# ---------------------------------------------------------------- nominal stability
def nominal_stable(A0: Ball, alpha: float) -> str:
    """Why every matrix in the ball A0 is not proved stable ("" if it is): Bauer–Fike discs
    about the numerical eigenvalues, each proved to lie in |arg λ| > απ/2."""
    A = A0.mid
    N = A.shape[0]
    if N == 0:
        return ""
    try:
        lam, X = np.linalg.eig(A)
        Yx = np.linalg.inv(X)
    except np.linalg.LinAlgError:
        return "no eigenvector basis"
    if not (np.all(np.isfinite(lam)) and np.all(np.isfinite(Yx))):
        return "no eigenvector basis"
    Xb = _exact(X)
    F = _real(Ball(np.eye(N), np.zeros((N, N)))) - _cmul(_exact(Yx), Xb)
    f = _frob(F)
    if not f <= 0.5:
        return "the eigenvector basis is too ill-conditioned"
    inv_norm = _up(_norm2(_exact(Yx)) / (1 - f))
    res = _cmul(_real(A0), Xb) - _cmul(Xb, _exact(np.diag(lam)))
    rad = _up(inv_norm * _frob(res))
    if not np.isfinite(rad):
        return "the eigenvalue enclosure overflows"
    c, s, err = _ray(alpha)
    x, y = lam.real, np.abs(lam.imag)
    slack = (np.abs(x) + y) * (err + 4 * U) * INFL + ETA
    h = y * c - x * s - slack  # <= the distance to the ray arg λ = φ (Im λ >= 0)
    t = x * c + y * s + slack  # >= the component along that ray
    mod = np.hypot(x, y) * (1 - 4 * U)
    dist = np.where(t < 0, np.maximum(h, mod), h)
    if not np.all(h > 0) or not np.all(dist > rad):
        i = int(np.argmin(dist - rad))
        return (f"the eigenvalue {lam[i]:.4g} of A0 is not proved inside the stable region "
                f"(enclosure radius {rad:.3g})")
    return ""


# ---------------------------------------------------------------- numerical scalings
def _phi(M: np.ndarray, x: np.ndarray):
    """Φ = M̃ᴴM̃ + j(G̃M̃ − M̃ᴴG̃), M̃ = D^½ M D^-½, for x = (log d, g̃) with G = G̃D:
    D^-½ H D^-½ = I − Φ, so H ≻ 0 iff λ_max(Φ) < 1.  Returns (eigenvalues, eigenvectors,
    M̃, g̃)."""
    k = M.shape[0]
    ld, gt = np.clip(x[:k], -300, 300), x[k:]
    Mt = M * np.exp((ld[:, None] - ld[None, :]) / 2)
    Gm = gt[:, None] * Mt
    P = Mt.conj().T @ Mt + 1j * (Gm - Gm.conj().T)
    w, V = np.linalg.eigh((P + P.conj().T) / 2)
    return w, V, Mt, gt


def _objective(x: np.ndarray, M: np.ndarray, tau: float, reg: float):
    """A smooth maximum τ log Σ exp(λ_i / τ) of the eigenvalues of Φ(x), and its gradient
    (∂λ/∂x from the eigenvectors: Hellmann–Feynman)."""
    k = M.shape[0]
    try:
        with np.errstate(all="ignore"):
            w, V, Mt, gt = _phi(M, x)
    except (np.linalg.LinAlgError, ValueError):  # overflow: a bad step of the line search
        return 1e300, np.zeros_like(x)
    # eigenvalues below 0 are floored: H ≻ 0 needs λ < 1, and pushing them further only
    # grows G, which the interval proofs pay for
    active = w > 0
    w = np.maximum(w, 0.0)
    top = w.max()
    e = np.exp((w - top) / tau)
    p = e / e.sum() * active
    f = top + tau * np.log(e.sum())
    W = Mt @ V  # columns w = M̃v
    Uu = Mt.conj().T @ (gt[:, None] * V)  # M̃ᴴ G̃ v
    Z = Mt.conj().T @ W  # M̃ᴴ w
    # ∂λ/∂x_l = Re(|w_l|² − v̄_l (M̃ᴴw)_l) − Im(g̃_l v̄_l w_l − v_l conj((M̃ᴴG̃v)_l))
    dld = np.real(np.abs(W) ** 2 - V.conj() * Z) - np.imag(gt[:, None] * V.conj() * W
                                                          - V * Uu.conj())
    dg = -2 * np.imag(V.conj() * W)  # ∂λ/∂g̃_l
    grad = np.concatenate([dld @ p, dg @ p])
    f += reg * float(x[k:] @ x[k:])
    grad[k:] += 2 * reg * x[k:]
    return float(f), grad


def _scalings(M: np.ndarray, x0: np.ndarray | None = None, iters: int = 200):
    """Minimise λ_max(Φ) over the scalings (smoothed, L-BFGS-B, from ``x0`` or D = I,
    G = 0).  Returns (d, g, λ_max(Φ), x): μ(M) <= sqrt(λ_max) for real diagonal δ."""

    try:
        return _scalings_unguarded(M, x0, iters)
    except (np.linalg.LinAlgError, ValueError, OverflowError):  # numerics: nothing found
        k = M.shape[0]
        return np.ones(k), np.zeros(k), np.inf, np.zeros(2 * k)


def _scalings_unguarded(M: np.ndarray, x0, iters: int):
    from scipy.optimize import minimize

    k = M.shape[0]
    x = np.zeros(2 * k) if x0 is None else np.array(x0, dtype=float)
    if not np.all(np.isfinite(x)):
        x = np.zeros(2 * k)
    with np.errstate(all="ignore"):
        x[:k] -= x[:k].mean()  # D up to a constant: centre log d
        top = float(_phi(M, np.zeros(2 * k))[0].max())  # ‖M‖²: the bound with D = I, G = 0
        # bounded scalings: λ_max may decrease without bound along G (real μ = 0 there),
        # and huge scalings help no proof
        gb = 1e3 / max(math.sqrt(max(top, 0.0)), 1e-6)
        bounds = [(-30.0, 30.0)] * k + [(-gb, gb)] * k
        x = np.clip(x, [b[0] for b in bounds], [b[1] for b in bounds])
        for tau in (0.05, 0.01, 0.002) if x0 is None else (0.002,):
            t = tau * max(top, 1e-12)
            res = minimize(_objective, x, args=(M, t, 1e-6 * max(top, 1e-12)), jac=True,
                           method="L-BFGS-B", bounds=bounds,
                           options={"maxiter": iters, "gtol": 1e-9 * max(top, 1)})
            if np.all(np.isfinite(res.x)):
                x = res.x
        val = float(_phi(M, x)[0].max())
    x[:k] -= x[:k].mean()  # D up to a constant: centre log d
    d = np.exp(x[:k])
    return d, x[k:] * d, val, x


@_one_thread
def mu_upper(M) -> tuple[float, np.ndarray, np.ndarray]:
    """A numerical upper bound β of μ(M) for real diagonal uncertainty (D–G scalings:
    β² = min λ_max(M̃ᴴM̃ + j(G̃M̃ − M̃ᴴG̃))), with the scalings (d, g) for M / β; M (k, k)
    complex.  Not a proof: :func:`mu_certificate` proves scalings on frequency intervals."""
    M = np.asarray(M, dtype=complex)
    k = M.shape[0]
    if k == 0 or not np.any(M):
        return 0.0, np.ones(k), np.zeros(k)
    d, g, val, _x = _scalings(M)
    beta = math.sqrt(max(val, 0.0))
    return beta, d, g / beta if beta > 0 else g


@dataclass(frozen=True)
class MuBound:
    """Numerical μ bounds of M(λ(ω)) at frequencies ω: upper (D–G scalings) and lower (a
    real δ found by local search, exact for that δ), and the boundary point λ."""

    omega: np.ndarray
    upper: np.ndarray
    lower: np.ndarray


@_one_thread
def mu_bounds(plant, controller, omega, decay: float = 0.0) -> MuBound:
    """Numerical upper and lower bounds of μ(M(ω e^{iαπ/2})) for the box as written, at
    each frequency ω (rad/s in λ = s^α units); 1 / max upper estimates the robust margin."""
    from .lft import lft

    L = lft(plant, controller)
    A0 = L.A0 + decay * np.eye(L.A0.shape[0]) if decay else L.A0
    om = np.atleast_1d(np.asarray(omega, dtype=float))
    lam = om * np.exp(1j * L.alpha * np.pi / 2)
    ups, lows = [], []
    x = None
    for z in lam:
        M = L.V.T @ np.linalg.solve(z * np.eye(A0.shape[0]) - A0, L.U.astype(complex))
        if not np.any(M):
            ups.append(0.0)
        else:
            _d, _g, val, x = _scalings(M, x)  # warm-started along the grid
            ups.append(math.sqrt(max(val, 0.0)))
        lows.append(_mu_lower(M))
    return MuBound(om, np.array(ups), np.array(lows))


def _mu_lower(M: np.ndarray) -> float:
    """A lower bound of real μ(M): 1 / the smallest ‖δ‖∞ found with det(I − diag(δ)M) = 0
    along real directions (sign patterns of the top singular vectors, then bisection on
    the real eigenvalues of diag(δ)M).  0 if none is found."""
    k = M.shape[0]
    if k == 0:
        return 0.0
    best = 0.0
    u, _s, vh = np.linalg.svd(M)
    dirs = [np.sign(np.real(vh[0].conj() * u[:, 0].conj())), np.ones(k), -np.ones(k)]
    for sgn in dirs:
        sgn = np.where(sgn == 0, 1.0, sgn)
        ev = np.linalg.eigvals(np.diag(sgn) @ M)
        real = ev[np.abs(ev.imag) <= 1e-9 * np.maximum(1.0, np.abs(ev))].real
        if real.size:
            best = max(best, float(np.max(np.abs(real))))
    return best


# ---------------------------------------------------------------- the certificate
@dataclass(frozen=True)
class Scaling:
    """Scalings (d, g) proved on the frequency interval [lo, hi] of the boundary ray."""

    lo: float
    hi: float
    d: np.ndarray
    g: np.ndarray
    lam: float | None = None  # the S-procedure multiplier λ of the proof (None: ‖Q‖/ε)

    def to_dict(self) -> dict:
        return {"omega": [self.lo, self.hi], "d": self.d.tolist(), "g": self.g.tolist(),
                "lambda": self.lam}


@dataclass
class MuCertificate:
    """Outcome of :func:`mu_certificate`: ``holds`` proves the box robustly stable."""

    holds: bool
    intervals: list[Scaling]
    omega_max: float  # R: the intervals cover [0, R]
    note: str = ""
    omega: float | None = None  # where the proof failed
    solves: int = 0  # numerical scaling problems solved
    seconds: float = 0.0
    mu_estimate: float | None = None  # numerical μ upper bound where the proof failed
    stats: dict = field(default_factory=dict)


@_one_thread
def mu_certificate(plant, controller, decay: float = 0.0, hints=None,
                   max_intervals: int = MAX_INTERVALS, deadline: float | None = None,
                   precheck: bool = True) -> MuCertificate:
    """Prove robust stability of the box (as written) with D–G scalings (module docstring).

    ``hints``: a list of :class:`Scaling` tried first where their intervals overlap (a
    previous proof, e.g. at another scale).  ``deadline`` (perf_counter seconds) ends the
    search as not proved.  ``precheck``: first look for μ >= 1 on a frequency grid (a
    quick "not proved" for boxes that are not robustly stable).  No vertex is enumerated.
    """
    t0 = time.perf_counter()
    data = _data(plant, controller, decay)
    if data is None:
        return MuCertificate(False, [], np.inf, "closed-loop data overflow")
    why = nominal_stable(data.A0, data.alpha)
    if why:
        return MuCertificate(False, [], data.omega_max, "nominal loop: " + why)
    k = data.Uc.re.mid.shape[1]
    if k == 0:
        return MuCertificate(True, [], data.omega_max, "no uncertain entry")
    R = data.omega_max
    if precheck:
        peak = _grid_peak(data)
        if peak is not None and not peak[1] < 1:
            return MuCertificate(False, [], R, "the D-G bound of mu is not below 1 at omega = "
                                 f"{peak[0]:.6g} (estimate {peak[1]:.4g})", omega=peak[0],
                                 seconds=time.perf_counter() - t0, mu_estimate=peak[1])
    proved: list[Scaling] = []
    hints = list(hints or [])
    scal: tuple | None = None  # (d, g, λ) of the last proof or solve
    xs = None  # the last scalings in the optimiser's variables (warm start)
    a, width = 0.0, R / 64
    solves = tried = 0

    def stop(note: str, **kw) -> MuCertificate:
        return MuCertificate(False, proved, R, note, solves=solves,
                             seconds=time.perf_counter() - t0, **kw)

    while a < R:
        if deadline is not None and time.perf_counter() > deadline:
            return stop("time budget", omega=a)
        if len(proved) >= max_intervals or solves > max_intervals:
            return stop(f"more than {max_intervals} intervals or solves", omega=a)
        if not width > 1e-7 * max(a, R * 1e-6):  # μ close to 1 here, or the data too large
            enc = _enclose(data, a, a + width)
            est = mu_upper(_centre(enc))[0] if enc is not None else None
            return stop(f"the interval at omega = {a:.6g} is not proved however narrow",
                        omega=a, mu_estimate=est)
        b = min(R, a + width)
        enc = _enclose(data, a, b)
        if enc is None:  # too wide for the resolvent bound (or a pole nearby)
            width /= 2
            continue
        cands = ([scal] if scal is not None else []) + \
            [(h.d, h.g, h.lam) for h in hints if h.lo <= b and h.hi >= a][:4]
        good = _first_proved(data, a, b, cands, 0)  # the last scalings, on the full width
        if good is None:  # fresh scalings at the centre, then the old ones on less width
            d, g, val, xs = _scalings(_centre(enc), xs)
            solves += 1
            if not val < 1:  # the D-G bound of μ at the centre is not below 1
                w = (a + b) / 2
                est = math.sqrt(max(val, 0.0))
                return stop(f"the D-G bound of mu is not below 1 at omega = {w:.6g} "
                            f"(estimate {est:.4g})", omega=w, mu_estimate=est)
            scal = (d, g, None)
            if val > 0.97 and width < 1e-4 * max(a, R * 1e-6):  # near μ = 1: look ahead
                ahead = _look_ahead(data, a, width, xs)
                if ahead is not None:
                    return stop(f"the D-G bound of mu is not below 1 at omega = "
                                f"{ahead[0]:.6g} (estimate {ahead[1]:.4g})", omega=ahead[0],
                                mu_estimate=ahead[1])
            good = _first_proved(data, a, b, [scal] + cands, 6)
            if good is None:
                width /= 64
                continue
        (c, b), tries = good
        tried += tries
        while b < R:  # grow the interval while the same scalings hold
            b2 = min(R, a + 2 * (b - a))
            e2 = _enclose(data, a, b2)
            tried += 1
            if e2 is None or not _prove(e2, *c):
                break
            b = b2
        proved.append(Scaling(a, b, c[0], c[1], c[2]))
        scal, width, a = c, 2 * (b - a), b
    proved.sort(key=lambda s: s.lo)
    return MuCertificate(True, proved, R, solves=solves, seconds=time.perf_counter() - t0,
                         stats={"tried": tried})


def _look_ahead(data: _Data, a: float, width: float, x) -> tuple[float, float] | None:
    """(ω, μ estimate) of the first frequency a + width·4^j (j = 1..12) where the numerical
    D–G bound is not below 1, or None."""
    for j in range(1, 13):
        w = a + width * 4.0**j
        if w > data.omega_max:
            break
        p = _enclose(data, w, w)
        if p is None:
            continue
        _d, _g, val, x = _scalings(_centre(p), x)
        if not val < 1:
            return w, math.sqrt(max(val, 0.0))
    return None


def _first_proved(data: _Data, a: float, b: float, cands: list, halvings: int):
    """((scalings, b'), proofs tried) for the first candidate proved on [a, b'] with b'
    = b, or a + (b − a)/2^j for j <= ``halvings``; None if none is."""
    tries = 0
    for j in range(halvings + 1):
        bj = a + (b - a) / 2**j
        enc = _enclose(data, a, bj)
        if enc is None:
            continue
        for c in cands:
            tries += 1
            if _prove(enc, *c):
                return (c, bj), tries
    return None


@_one_thread
def check_scalings(plant, controller, intervals, decay: float = 0.0) -> tuple[bool, str]:
    """Re-prove a list of :class:`Scaling` for the box as written (no solver): A0 stable,
    the intervals cover [0, R] with R computed here, and every interval's scalings hold."""
    data = _data(plant, controller, decay)
    if data is None:
        return False, "closed-loop data overflow"
    why = nominal_stable(data.A0, data.alpha)
    if why:
        return False, "nominal loop: " + why
    k = data.Uc.re.mid.shape[1]
    if k == 0:
        return True, ""
    ivs = sorted(intervals, key=lambda s: s.lo)
    reach = 0.0
    for s in ivs:
        if not (np.isfinite(s.lo) and np.isfinite(s.hi) and 0 <= s.lo <= s.hi):
            return False, f"interval [{s.lo}, {s.hi}] is not a frequency interval"
        if s.lo > reach:
            return False, f"the intervals leave ({reach:.6g}, {s.lo:.6g}) uncovered"
        if np.shape(s.d) != (k,) or np.shape(s.g) != (k,):
            return False, f"interval [{s.lo:.6g}, {s.hi:.6g}]: scalings are not of length {k}"
        enc = _enclose(data, s.lo, s.hi)
        if enc is None or not _prove(enc, s.d, s.g, s.lam):
            return False, f"interval [{s.lo:.6g}, {s.hi:.6g}] not proved"
        reach = max(reach, s.hi)
    if reach < data.omega_max:
        return False, f"the intervals end at {reach:.6g}, below R = {data.omega_max:.6g}"
    return True, ""


# ---------------------------------------------------------------- the margin
@_one_thread
def mu_margin(plant, controller, tolerance: float = 0.01, budget: float = 60.0, seed: int = 0,
              decay: float = 0.0, progress=None):
    """Certified bounds on the robust margin by μ: ``lower`` proved by D–G scalings on the
    box scaled by it, ``upper`` a member proved unstable (:func:`folmi.robust_margin` with
    ``method="mu"`` validates the arguments and calls this)."""
    from .margin import RobustMargin, _Family, _member_if_unstable, _upper
    from .stability import Verdict
    from .uncertainty import scale_box

    t0 = time.perf_counter()
    deadline = t0 + budget
    say = progress or (lambda _m: None)
    fam = _Family(plant, controller, decay)
    history: list = []
    crit = _upper(fam, 1e3, np.random.default_rng(seed), t0 + 0.2 * budget, tolerance, say) \
        if fam.k else None
    upper = crit.scale if crit is not None else np.inf
    history.append({"stage": "upper", "upper": upper, "seconds": time.perf_counter() - t0})
    # the D-G bound at the peak frequency limits what the proof can reach: a quick proof
    # well below it first, then close to it
    lower, proof, hints = 0.0, None, []
    est = _estimate(plant, controller, decay, t0 + 0.6 * budget) if fam.k else np.inf
    cap = min(est, upper)
    target = cap * (1 - 4 * tolerance) if np.isfinite(cap) else 1.0
    proof_end = t0 + 0.85 * budget
    for _ in range(24):
        if not (fam.k and target > lower and time.perf_counter() < proof_end):
            break
        say(f"margin: mu scalings at scale {target:.6g} (lower {lower:.6g}, "
            f"upper {upper:.6g})")
        cert = mu_certificate(scale_box(plant, target), controller, decay, hints,
                              deadline=proof_end, precheck=False)
        history.append({"stage": "mu", "target": target, "holds": cert.holds,
                        "intervals": len(cert.intervals), "seconds": time.perf_counter() - t0})
        hints = cert.intervals + hints[:256]
        if cert.holds:
            lower, proof = target, cert
            if upper / lower - 1 < tolerance:
                break
            target = min(cap * (1 - tolerance / 4), upper / (1 + tolerance / 2))
        elif cert.mu_estimate is not None and cert.mu_estimate * (1 - 1e-3) > 1:
            cap = min(cap, target / cert.mu_estimate)  # the grid missed the peak
            target = max(cap * (1 - 2 * tolerance), (lower + target) / 2)
        else:
            target = (lower + target) / 2
        if lower > 0 and target <= lower * (1 + tolerance / 16):
            break
    if fam.k and lower > 0 and upper / lower - 1 >= tolerance:
        for rho, sgn in _boundary_vertices(plant, controller, decay, deadline):
            if rho >= upper:
                break
            for f in (1 + 1e-9, 1 + 1e-6, 1 + 1e-3):  # just past the boundary crossing
                cm = _member_if_unstable(fam, rho * f, sgn) if rho * f < upper else None
                if cm is not None and cm.scale < upper:
                    crit, upper = cm, cm.scale
                    say(f"margin: unstable member at scale {upper:.6g} (a real mu lower "
                        "bound on the boundary)")
                    break
    if crit is not None and lower > 0 and upper / lower - 1 >= tolerance:
        crit = _refine_upper(fam, crit, lower, deadline, tolerance)
        upper = crit.scale
    verdict = Verdict.CERTIFIED if lower >= 1 else Verdict.VIOLATED if upper <= 1 \
        else Verdict.INCONCLUSIVE
    reason = "tolerance" if lower > 0 and upper / lower - 1 < tolerance else \
        "no upper bound" if not np.isfinite(upper) else \
        "budget" if time.perf_counter() >= proof_end else "mu bound"
    return RobustMargin(lower, upper, tolerance, crit, 0.0, 0, time.perf_counter() - t0,
                        verdict, None, history, reason, mu=proof)


def _boundary_vertices(plant, controller, decay: float, deadline: float, points: int = 24):
    """Sign patterns s with a real eigenvalue t of diag(s) M(λ) at a boundary point λ, as
    large as found (greedy coordinate flips from the singular vectors' signs): the vertex
    δ = s of the box scaled by 1/t has det(I − diag(δ/t·t)M) = 0, an eigenvalue at λ.
    Returns [(1/t, s)] sorted by scale (a heuristic; each member is then proved)."""
    from .lft import lft

    L = lft(plant, controller)
    A0 = L.A0 + decay * np.eye(L.A0.shape[0]) if decay else L.A0
    eig = np.abs(np.linalg.eigvals(A0)) if A0.size else np.ones(1)
    lo = max(float(np.min(eig, initial=1.0)) / 100, 1e-12)
    om = np.concatenate([[0.0], np.geomspace(lo, max(float(np.max(eig, initial=1.0)) * 100,
                                                      lo * 10), points)])
    out = []
    for w in om:
        if time.perf_counter() > deadline:
            break
        M = L.M(L.boundary(w))
        u, _sv, vh = np.linalg.svd(M)
        sgn = np.sign(np.real(u[:, 0] * vh[0]))  # δ_i w_i ≈ v_i with w = M v
        sgn[sgn == 0] = 1.0
        best = _top_real(sgn, M)
        for _sweep in range(3):  # greedy flips
            improved = False
            for i in range(L.k):
                sgn[i] = -sgn[i]
                val = _top_real(sgn, M)
                if val > best:
                    best, improved = val, True
                else:
                    sgn[i] = -sgn[i]
            if not improved:
                break
        if best > 0:
            out.append((1.0 / best, sgn.copy()))
    return sorted(out, key=lambda c: c[0])[:6]


def _top_real(sgn: np.ndarray, M: np.ndarray) -> float:
    """The largest real eigenvalue of diag(sgn) M (0 if none)."""
    ev = np.linalg.eigvals(sgn[:, None] * M)
    real = ev[np.abs(ev.imag) <= 1e-9 * np.maximum(1.0, np.abs(ev))].real
    return float(real.max()) if real.size and real.max() > 0 else 0.0


def _refine_upper(fam, crit, lower: float, deadline: float, tol: float):
    """A destabilising member at a smaller scale: projected gradient descent of the member's
    margin from the current one, at scales bisected between the certified ``lower`` and
    ``crit.scale``; each new member is proved unstable exactly (margin._member_if_unstable)."""
    from .margin import _descend, _member_if_unstable

    lo, best = lower, crit
    for _ in range(30):
        if time.perf_counter() > deadline or best.scale / lo - 1 < tol / 2:
            break
        trial = (lo + best.scale) / 2
        m, d = _descend(fam, trial, best.delta)
        cm = _member_if_unstable(fam, trial, d) if m < 0 else None
        if cm is not None and cm.scale < best.scale:
            best = cm
        else:
            lo = trial  # not found there (a heuristic stop, not a proof)
    return best


def _grid_peak(data: _Data, points: int = 24, deadline: float | None = None
               ) -> tuple[float, float] | None:
    """(ω, μ) at the largest numerical D–G bound of μ over a geometric grid about the
    moduli of A0's eigenvalues, refined near the peak (None: no finite data)."""
    eig = np.abs(np.linalg.eigvals(data.A0.mid))
    lo = max(float(np.min(eig, initial=1.0)) / 100, 1e-12)
    hi = min(max(float(np.max(eig, initial=1.0)) * 100, lo * 10), data.omega_max)
    om = np.concatenate([[0.0], np.geomspace(lo, max(hi, lo * 10), points)])
    best, x = None, None
    vals = []
    for w in om:
        if deadline is not None and time.perf_counter() > deadline:
            break
        p = _enclose(data, w, w)
        if p is None:
            vals.append(np.inf)
            continue
        _d, _g, val, x = _scalings(_centre(p), x)
        vals.append(math.sqrt(max(val, 0.0)))
    vals = np.array(vals)
    if not len(vals):
        return None
    j = int(np.argmax(vals))
    best = (float(om[j]), float(vals[j]))
    for w in np.linspace(om[max(j - 1, 0)], om[min(j + 1, len(vals) - 1)], 9):
        if deadline is not None and time.perf_counter() > deadline:
            break
        p = _enclose(data, w, w)
        if p is None:
            continue
        _d, _g, val, x = _scalings(_centre(p), x)
        if math.sqrt(max(val, 0.0)) > best[1]:
            best = (float(w), math.sqrt(max(val, 0.0)))
    return best


def _estimate(plant, controller, decay: float, deadline: float | None = None) -> float:
    """1 / the peak of the numerical D–G bound of μ over frequency (inf if it is 0)."""
    data = _data(plant, controller, decay)
    if data is None:
        return 0.0
    peak = _grid_peak(data, deadline=deadline)
    return 0.0 if peak is None else 1.0 / peak[1] if peak[1] > 0 else np.inf
