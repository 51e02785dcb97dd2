"""Frequency responses, Nyquist counts and stability margins of fractional-order loops.

Plant G(s) = C (s^α I − A)⁻¹ B (m x l), controller K(s) = C_C (s^αc I − A_C)⁻¹ B_C + D_C
(l x m, αc = α unless given), both evaluated exactly on s = jω with the principal branch
(jω)^α = ω^α e^{jαπ/2}.

**Sign convention.**  folmi's closed loop is *positive* feedback, u = +K y (eq. 18-20).  The
loop transfer function used for Nyquist plots and margins is therefore

    L(s) = −G(s) K(s)   (m x m, the loop broken at the plant output),

so that the closed loop is det(I + L) = 0, the usual negative-feedback form: −1 is the
critical point, the gain margin is 1/|L(jω_pc)| where L(jω_pc) is real and negative, and
the phase margin is 180° + arg L(jω_gc) where |L(jω_gc)| = 1 (as in :func:`control.margin`).
Multiplying the controller by the gain margin puts a closed-loop eigenvalue exactly on the
Matignon boundary arg λ = ±απ/2 (at λ = (jω_pc)^α).

**Nyquist.**  det(I + L(s)) = det(s^α I − A_cl) / (det(s^α I − A) det(s^αc I − A_C)) for
the closed loop of eq. (20), and on the principal sheet s^α = λ has a root in Re s > 0 iff
|arg λ| < απ/2.  Hence the number of unstable closed-loop modes is Z = P + N, with P the
unstable open-loop modes (eigenvalues of A and A_C in their unstable sectors, or poles of
an integer-order controller in Re s > 0) and N the clockwise encirclements of the origin by
det(I + L(jω)), ω from −∞ to ∞ (:func:`nyquist_count`).  This holds for any controller
order, so it also decides the stability of a loop with an integer-order realisation.

Members of the interval family are named ``"nominal"``, ``"vertex:I"``, ``"sample:SEED"``
(one member drawn with that seed), ``"worst"`` (the member of :func:`folmi.verify` with the
smallest Matignon margin), or as a family ``"vertices"`` and ``"samples:N"``; a tuple (A, B)
of arrays (n, n), (n, l) or stacks (K, n, n), (K, n, l) is taken as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np
from numpy.typing import ArrayLike

from .defaults import SEARCH_VERTEX_LIMIT
from .models import Controller, IntervalPlant, closed_loop_batch, iter_chunks

__all__ = [
    "LOOPS",
    "FamilyMargins",
    "LoopMargins",
    "NyquistCount",
    "default_omega",
    "frequency_response",
    "frequency_response_array",
    "members",
    "nyquist_count",
    "stability_margins",
]

LOOPS = ("open", "closed", "plant", "controller", "sensitivity", "complementary")
EIG_COND_MAX = 1e6  # eigenvector condition above which G(jω) is evaluated by linear solves
VERTEX_LIMIT = SEARCH_VERTEX_LIMIT  # members="vertices": at most this many vertices

POINTS_PER_DECADE = 60  # default frequency grid density
PHASE_STEP = 0.3  # rad: the Nyquist grid is refined until arg and log|.| change less than this
REFINE_ROUNDS = 40
CHUNK = 128  # members sharing one refined Nyquist grid
BISECT_STEPS = 44  # bisection steps in log ω for crossovers (2^-44 of a grid step)
GRID_GROWTH, MIN_GRID_LIMIT = 16, 20_000  # the refined grid: at most max(16 x, 20,000) points
NARROWEST = 1e-12  # relative width of a grid step that is not halved any more

ControllerLike = Controller | control.LTI | None


# ----------------------------------------------------------------------------- members


def members(
    plant: IntervalPlant,
    spec: str | tuple[ArrayLike, ArrayLike] = "nominal",
    controller: Controller | None = None,
    *,
    seed: int = 0,
    vertex_limit: int = VERTEX_LIMIT,
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Members of the interval family named by ``spec``: (As (K, n, n), Bs (K, n, l), names).

    ``spec``: ``"nominal"``, ``"vertex:I"``, ``"sample:SEED"``, ``"worst"`` (needs a
    :class:`Controller`; the worst member that :func:`folmi.verify` finds over the vertices
    and 10,000 samples with ``seed``), ``"vertices"`` (all 2^k, at most ``vertex_limit``),
    ``"samples:N"`` (N uniform members drawn with ``seed``), or a tuple (A, B) of arrays
    (one member) or of stacks (K members).  Raises ValueError for anything else.
    """
    n, l = plant.n, plant.l
    if not isinstance(spec, str):
        try:
            A, B = spec
        except (TypeError, ValueError):
            raise ValueError("a member must be a name or a tuple (A, B)") from None
        A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
        if A.ndim == 2:
            A, B = A[None], B[None]
        if A.ndim != 3 or A.shape[1:] != (n, n) or B.shape != (A.shape[0], n, l):
            raise ValueError(f"member (A, B) must have shapes ({n}, {n}), ({n}, {l}) "
                             f"or stacks (K, {n}, {n}), (K, {n}, {l})")
        names = ["given"] if len(A) == 1 else [f"given {i}" for i in range(len(A))]
        return A, B, names
    kind, _, arg = spec.partition(":")
    if kind == "nominal" and not arg:
        A, B = plant.nominal()
        return A[None], B[None], ["nominal"]
    if kind == "vertex" and arg:
        index = _int(arg, spec, "vertex index")
        try:
            A, B = plant.vertex(index)
        except IndexError as exc:
            raise ValueError(str(exc)) from None
        return A[None], B[None], [f"vertex:{index}"]
    if kind == "sample" and arg:
        s = _int(arg, spec, "sample seed")
        if s < 0:
            raise ValueError(f"sample seed must be >= 0, got {s}")
        As, Bs = plant.sample(1, seed=s)
        return As, Bs, [f"sample:{s}"]
    if kind == "worst" and not arg:
        if not isinstance(controller, Controller):
            raise ValueError("member 'worst' needs a (fractional) Controller")
        from .stability import verify

        v = verify(plant, controller, seed=seed, certificate=False)
        if v.worst_member is None:
            A, B = plant.nominal()
            return A[None], B[None], ["nominal"]
        A, B = (np.asarray(x, dtype=float) for x in v.worst_member)
        return A[None], B[None], [f"worst ({v.worst_kind})"]
    if kind == "vertices" and not arg:
        if plant.vertex_count > vertex_limit:
            raise ValueError(f"the box has 2^{plant.uncertain_entries} = {plant.vertex_count} "
                             f"vertices, more than vertex_limit = {vertex_limit}; use "
                             "samples:N")
        As, Bs = plant.vertices()
        return As, Bs, [f"vertex:{i}" for i in range(len(As))]
    if kind == "samples" and arg:
        count = _int(arg, spec, "number of samples")
        if count < 1:
            raise ValueError(f"number of samples must be >= 1, got {count}")
        As, Bs = plant.sample(count, seed=seed)
        return As, Bs, [f"sample {i} (seed {seed})" for i in range(count)]
    raise ValueError("member must be nominal, vertex:I, sample:SEED, worst, vertices or "
                     f"samples:N, got {spec!r}")


def _int(text: str, spec: str, what: str) -> int:
    try:
        if not text.isascii():  # int() also takes '٣'
            raise ValueError
        return int(text)
    except ValueError:
        raise ValueError(f"{what} must be an integer: {spec!r}") from None


# ------------------------------------------------------------------ exact evaluation


def _s_alpha(omega: np.ndarray, alpha: float) -> np.ndarray:
    """(jω)^α = |ω|^α e^{±jαπ/2} on the principal branch (ω may be negative)."""
    omega = np.asarray(omega, dtype=float)
    return np.abs(omega) ** alpha * np.exp(1j * np.sign(omega) * alpha * np.pi / 2)


class _Resolvent:
    """C (s I − A)⁻¹ B for stacks A (K, n, n), B (K, n, q), C (p, n) or (K, p, n).

    By the eigendecomposition A = V Λ V⁻¹ when cond(V) <= EIG_COND_MAX (then the cost is
    O(n p q) per point), by linear solves otherwise.
    """

    def __init__(self, As: np.ndarray, Bs: np.ndarray, C: np.ndarray):
        self.As, self.Bs = As, Bs
        K, n, _ = As.shape
        self.Cs = np.broadcast_to(C, (K, *C.shape[-2:]))
        self.n = n
        if n == 0:
            return
        lam, V = np.linalg.eig(As)
        with np.errstate(all="ignore"):
            cond = np.linalg.cond(V)
        self.eig_ok = np.isfinite(cond) & (cond <= EIG_COND_MAX)
        ok = self.eig_ok
        self.lam = lam
        p, q = self.Cs.shape[1], Bs.shape[2]
        self.R = np.zeros((K, n, p * q), dtype=complex)  # residues (C v_i)(w_iᵀ B) per mode
        if np.any(ok):
            CV = self.Cs[ok] @ V[ok]  # (k, p, n)
            ViB = np.linalg.solve(V[ok], Bs[ok].astype(complex))  # (k, n, q)
            self.R[ok] = (np.swapaxes(CV, 1, 2)[:, :, :, None] * ViB[:, :, None, :]).reshape(
                -1, n, p * q)

    def __call__(self, s: np.ndarray) -> np.ndarray:
        """s: (P,) shared or (K, P) per member; returns (K, P, p, q) complex."""
        K = self.As.shape[0]
        s = np.atleast_2d(np.asarray(s, dtype=complex))
        P = s.shape[-1]
        p, q = self.Cs.shape[1], self.Bs.shape[2]
        if self.n == 0:
            return np.zeros((K, P, p, q), dtype=complex)
        out = np.empty((K, P, p, q), dtype=complex)
        ok = self.eig_ok
        if np.any(ok):
            sk = s if s.shape[0] == 1 else s[ok]
            with np.errstate(all="ignore"):
                d = 1.0 / (sk[:, :, None] - self.lam[ok][:, None, :])  # (k, P, n)
            out[ok] = (d @ self.R[ok]).reshape(-1, P, p, q)  # Σ_i R_i / (s − λ_i)
        s = np.broadcast_to(s, (K, P))
        for k in np.flatnonzero(~ok):  # ill-conditioned eigenvectors: solve (K small)
            M = s[k][:, None, None] * np.eye(self.n) - self.As[k][None]
            X = np.linalg.solve(M, np.broadcast_to(self.Bs[k], (P, self.n, q)))
            out[k] = self.Cs[k][None] @ X
        return out


class _ControllerResponse:
    """K(jω) (…, l, m) of a fractional Controller (order αc) or a python-control LTI."""

    def __init__(self, controller: Controller | control.LTI, alpha_c: float, l: int, m: int):
        self.controller = controller
        self.alpha_c = alpha_c
        if isinstance(controller, Controller):
            if controller.D_C.shape != (l, m):
                raise ValueError(f"controller is {controller.D_C.shape[0]} x "
                                 f"{controller.D_C.shape[1]} but the plant needs {l} x {m}")
            self.res = _Resolvent(controller.A_C[None], controller.B_C[None], controller.C_C)
            self.dt = 0
        elif isinstance(controller, control.LTI):
            if (controller.noutputs, controller.ninputs) != (l, m):
                raise ValueError(f"controller system has {controller.noutputs} outputs and "
                                 f"{controller.ninputs} inputs; the plant needs {l} and {m}")
            self.dt = controller.dt if control.isdtime(controller, strict=True) else 0
            self.ss = None
            if isinstance(controller, control.StateSpace) and not self.dt:
                from .realization import StateSpaceResponse  # bounded, by residues

                c = controller
                self.ss = StateSpaceResponse(c.A, c.B, c.C, c.D)
        else:
            raise ValueError("controller must be a folmi Controller or a python-control LTI")

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        omega = np.asarray(omega, dtype=float)
        shape = omega.shape
        w = omega.reshape(-1)
        if isinstance(self.controller, Controller):
            Kw = self.res(_s_alpha(w, self.alpha_c))[0] + self.controller.D_C  # (P, l, m)
        elif self.ss is not None:
            Kw = self.ss(1j * w)
        else:
            x = np.exp(1j * w * self.dt) if self.dt else 1j * w
            Kw = np.moveaxis(self.controller(x, squeeze=False, warn_infinite=False), -1, 0)
        return Kw.reshape(*shape, *Kw.shape[1:])

    def unstable_poles(self) -> int:
        """Open-loop unstable modes of the controller (sector |arg λ| < αc π/2 or Re s > 0)."""
        if isinstance(self.controller, Controller):
            lam = np.linalg.eigvals(self.controller.A_C)
            return int(np.sum(np.abs(np.angle(lam)) < self.alpha_c * np.pi / 2))
        if self.dt:
            raise ValueError("Nyquist counts need a continuous-time controller")
        return int(np.sum(np.real(control.poles(self.controller)) > 0))


def _check_omega(omega: ArrayLike) -> np.ndarray:
    w = np.array(omega, dtype=float).reshape(-1)
    if w.size == 0 or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError("omega must be finite frequencies >= 0 (rad per time unit)")
    if np.any(np.diff(w) <= 0):
        raise ValueError("omega must be strictly increasing")
    return w


def default_omega(
    plant: IntervalPlant,
    controller: ControllerLike = None,
    *,
    alpha_c: float | None = None,
    points_per_decade: int = POINTS_PER_DECADE,
) -> np.ndarray:
    """A log-spaced grid (rad per time unit) two decades beyond the mode frequencies.

    Mode frequencies are |λ|^(1/α) for the eigenvalues λ of A0, A_C and the nominal closed
    loop (|p| for the poles of an LTI controller).
    """
    A0, B0 = plant.nominal()
    scales = [np.abs(np.linalg.eigvals(A0)) ** (1 / plant.alpha)]
    if isinstance(controller, Controller) and controller.order:
        ac = plant.alpha if alpha_c is None else alpha_c
        scales.append(np.abs(np.linalg.eigvals(controller.A_C)) ** (1 / ac))
        if ac == plant.alpha:
            Acl = closed_loop_batch(A0[None], B0[None], plant.C, controller)[0]
            scales.append(np.abs(np.linalg.eigvals(Acl)) ** (1 / plant.alpha))
    elif isinstance(controller, control.LTI) and not control.isdtime(controller, strict=True):
        scales.append(np.abs(control.poles(controller)))
    sc = np.concatenate(scales)
    sc = sc[np.isfinite(sc) & (sc > 1e-12)]
    lo, hi = (float(sc.min()), float(sc.max())) if sc.size else (1.0, 1.0)
    d0, d1 = math.floor(math.log10(lo)) - 2, math.ceil(math.log10(hi)) + 2
    return np.logspace(d0, d1, (d1 - d0) * points_per_decade + 1)


def frequency_response_array(
    plant: IntervalPlant,
    controller: ControllerLike = None,
    omega: ArrayLike | None = None,
    member: str | tuple[ArrayLike, ArrayLike] = "nominal",
    loop: str = "open",
    *,
    alpha_c: float | None = None,
    seed: int = 0,
    vertex_limit: int = VERTEX_LIMIT,
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The response as arrays: (omega (W,), H (K, p, q, W) complex, member names (K,)).

    Arguments as :func:`frequency_response`; H[k, :, :, i] is the loop ``loop`` of member k
    at s = j omega[i] (python-control's (outputs, inputs, frequencies) per member).
    """
    if loop not in LOOPS:
        raise ValueError(f"loop must be one of {', '.join(LOOPS)}, got {loop!r}")
    ac = plant.alpha if alpha_c is None else _order(alpha_c)
    if loop != "plant" and controller is None:
        raise ValueError(f"loop {loop!r} needs a controller")
    w = default_omega(plant, controller, alpha_c=ac) if omega is None else _check_omega(omega)
    ctrl = None if controller is None else _ControllerResponse(controller, ac, plant.l, plant.m)
    if loop == "controller":
        Kw = ctrl(w)  # (W, l, m)
        return w, np.moveaxis(Kw, 0, -1)[None], ["controller"]
    As, Bs, names = members(plant, member, controller if isinstance(controller, Controller)
                            else None, seed=seed, vertex_limit=vertex_limit)
    H = _loops(plant, As, Bs, ctrl, w[None, :], loop)
    return w, np.moveaxis(H, 1, -1), names


def _order(alpha_c) -> float:
    a = float(alpha_c)
    if not math.isfinite(a) or not 0 < a < 2:
        raise ValueError(f"alpha_c must satisfy 0 < alpha_c < 2, got {alpha_c}")
    return a


def _loops(plant, As, Bs, ctrl, omega, loop: str, res: _Resolvent | None = None) -> np.ndarray:
    """Loop ``loop`` at omega (1, P) or (K, P): returns (K, P, p, q) complex."""
    res = _Resolvent(As, Bs, plant.C) if res is None else res
    G = res(_s_alpha(omega, plant.alpha))  # (K, P, m, l)
    if loop == "plant":
        return G
    Kw = ctrl(omega)  # (1|K, P, l, m)
    L = -G @ Kw  # L = −G K (positive feedback u = +K y)
    if loop == "open":
        return L
    m = plant.m
    S = np.linalg.inv(np.eye(m) + L)  # (I + L)⁻¹ = (I − G K)⁻¹
    if loop == "sensitivity":
        return S
    if loop == "complementary":
        return np.eye(m) - S
    return S @ G  # closed: w -> y with u = K y + w, (I − G K)⁻¹ G


_LABELS = {  # (outputs, inputs) label stems of each loop
    "plant": ("y", "u"), "controller": ("u", "y"), "open": ("y", "y"), "closed": ("y", "w"),
    "sensitivity": ("y", "d"), "complementary": ("y", "r"),
}


def frequency_response(
    plant: IntervalPlant,
    controller: ControllerLike = None,
    omega: ArrayLike | None = None,
    member: str | tuple[ArrayLike, ArrayLike] = "nominal",
    loop: str = "open",
    *,
    alpha_c: float | None = None,
    seed: int = 0,
    vertex_limit: int = VERTEX_LIMIT,
) -> control.FrequencyResponseData | control.FrequencyResponseList:
    """Exact frequency response of a plant member, the controller or a loop.

    Parameters
    ----------
    plant : IntervalPlant
        D^α x = A x + B u, y = C x.
    controller : Controller or control.LTI, optional
        Fractional controller of order ``alpha_c`` (default α), or an integer-order
        python-control system (continuous, or discrete: evaluated at z = e^{jω dt}).
    omega : array (W,), optional
        Increasing frequencies >= 0 in rad per time unit (default :func:`default_omega`).
    member : str or (A, B)
        One member or a family, see :func:`members`.
    loop : str
        ``"plant"`` G = C((jω)^α I − A)⁻¹B (m x l); ``"controller"`` K (l x m);
        ``"open"`` L = −G K (m x m, negative-feedback form of folmi's u = +K y);
        ``"closed"`` (I − G K)⁻¹ G (m x l, from a disturbance w added to u to y);
        ``"sensitivity"`` S = (I + L)⁻¹; ``"complementary"`` T = L (I + L)⁻¹.

    Returns
    -------
    control.FrequencyResponseData for one member (``.plot()`` draws a Bode plot), or a
    control.FrequencyResponseList of them for a family (``control.bode_plot`` takes it).
    """
    w, H, names = frequency_response_array(plant, controller, omega, member, loop,
                                           alpha_c=alpha_c, seed=seed,
                                           vertex_limit=vertex_limit)
    out_stem, in_stem = _LABELS[loop]
    p, q = H.shape[1:3]
    frds = [control.FrequencyResponseData(
        H[k], w, name=f"{loop} loop, {name}" if loop != "controller" else "controller",
        outputs=[f"{out_stem}{i + 1}" for i in range(p)],
        inputs=[f"{in_stem}{i + 1}" for i in range(q)]) for k, name in enumerate(names)]
    return frds[0] if len(frds) == 1 else control.FrequencyResponseList(frds)


# ---------------------------------------------------------------------------- Nyquist


@dataclass(frozen=True)
class NyquistCount:
    """Nyquist count of one member: Z = P + N closed-loop modes in the unstable region.

    ``encirclements`` N: clockwise encirclements of 0 by det(I + L(jω)), ω from −∞ to ∞;
    ``open_loop_unstable`` P; ``closed_loop_unstable`` Z; ``points``: frequencies used
    after the adaptive refinement (ω >= 0).
    """

    member: str
    encirclements: int
    open_loop_unstable: int
    closed_loop_unstable: int
    points: int

    @property
    def stable(self) -> bool:
        return self.closed_loop_unstable == 0


class _Loop:
    """L(jω) = −G K for a stack of members, evaluated at per-member frequencies."""

    def __init__(self, plant, As, Bs, ctrl):
        self.plant, self.ctrl = plant, ctrl
        self.res = _Resolvent(As, Bs, plant.C)
        self.K = len(As)

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        """omega (K, P) -> L (K, P, m, m)."""
        return _loops(self.plant, None, None, self.ctrl, omega, "open", self.res)


def _refined_grid(loop: _Loop, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A common grid [0, ω_1, ...] refined until det(I + L) changes slowly for every member.

    Returns (omega (P,), f = det(I + L) (K, P)).  Each interval where some member's arg f
    or log|f| changes by more than PHASE_STEP gets its (geometric) midpoint, up to
    REFINE_ROUNDS rounds.  The top end is extended until ‖L‖₂ < 0.5 for every member.
    ValueError if the grid would grow beyond max(GRID_GROWTH times its start,
    MIN_GRID_LIMIT) points: det(I + L) is then rounding noise (entries too large).
    """
    m = loop.plant.m
    w = np.concatenate([[0.0], omega[omega > 0]])
    for _ in range(60):  # extend upwards: ‖L(jω)‖ < 0.5 (then det(I + L) cannot wind)
        Lt = loop(np.array([[w[-1]]]))[:, 0]
        if np.all(np.linalg.norm(Lt, 2, axis=(-2, -1)) < 0.5):
            break
        top = w[-1] * 10 ** np.arange(0.05, 1.0001, 0.05)
        w = np.concatenate([w, top])
    with np.errstate(all="ignore"):
        f = np.linalg.det(np.eye(m) + loop(w[None]))
    limit = max(GRID_GROWTH * w.size, MIN_GRID_LIMIT)
    for _ in range(REFINE_ROUNDS):
        with np.errstate(all="ignore"):
            ratio = f[:, 1:] / f[:, :-1]
            bad = (np.abs(np.angle(ratio)) > PHASE_STEP) | \
                (np.abs(np.log(np.abs(ratio))) > PHASE_STEP) | ~np.isfinite(ratio)
        bad &= w[1:] > w[:-1] * (1 + NARROWEST)  # no midpoint between neighbouring doubles
        idx = np.flatnonzero(np.any(bad, axis=0))
        if idx.size == 0:
            break
        if w.size + idx.size > limit:  # rounding noise: halving the steps does not help
            raise ValueError(
                f"det(I + L(jω)) does not settle on a grid of {limit:,} frequencies (near "
                f"ω = {w[idx[0]]:.3g}): it varies faster than double precision resolves, "
                "the loop's entries are too large or too far apart in scale for a "
                "frequency-domain analysis")
        lo, hi = w[idx], w[idx + 1]
        mid = np.where(lo > 0, np.sqrt(lo * hi), hi / 10)
        with np.errstate(all="ignore"):
            fm = np.linalg.det(np.eye(m) + loop(mid[None]))
        w = np.insert(w, idx + 1, mid)
        f = np.insert(f, idx + 1, fm, axis=1)
    return w, f


def nyquist_count(
    plant: IntervalPlant,
    controller: Controller | control.LTI,
    member: str | tuple[ArrayLike, ArrayLike] = "nominal",
    *,
    omega: ArrayLike | None = None,
    alpha_c: float | None = None,
    seed: int = 0,
    vertex_limit: int = VERTEX_LIMIT,
) -> list[NyquistCount]:
    """Closed-loop stability by the Nyquist criterion for the fractional loop L = −G K.

    One :class:`NyquistCount` per member.  Exact up to the grid: det(I + L(jω)) is sampled
    on a grid refined until its argument changes by less than PHASE_STEP between points,
    and the tail beyond the last point (where ‖L‖₂ < 0.5) is added from the eigenvalues
    of I + L there.  A member with an open-loop mode on the boundary (e.g. λ = 0) has a
    pole on the contour; its count is then not defined and a ValueError is raised.
    """
    ac = plant.alpha if alpha_c is None else _order(alpha_c)
    ctrl = _ControllerResponse(controller, ac, plant.l, plant.m)
    As, Bs, names = members(plant, member, controller if isinstance(controller, Controller)
                            else None, seed=seed, vertex_limit=vertex_limit)
    w0 = default_omega(plant, controller, alpha_c=ac) if omega is None else _check_omega(omega)
    out: list[NyquistCount] = []
    for sl in iter_chunks(len(As), CHUNK):  # each chunk refines its own grid
        out += _count(plant, As[sl], Bs[sl], names[sl], ctrl, w0)[0]
    return out


def _count(plant, As, Bs, names, ctrl, w0) -> tuple[list[NyquistCount], np.ndarray, _Loop]:
    """Nyquist counts of the members, the refined grid and the loop evaluator."""
    loop = _Loop(plant, As, Bs, ctrl)
    w, f = _refined_grid(loop, w0)
    if np.any(np.isnan(f)):
        raise ValueError("det(I + L(jω)) is not a number on the grid: it overflows double "
                         "precision (the loop's entries are too large)")
    if not np.all(np.isfinite(f)) or np.any(f == 0):
        raise ValueError("det(I + L(jω)) is zero or infinite on the grid: a mode lies on the "
                         "stability boundary (e.g. an eigenvalue at 0)")
    dphi = np.sum(np.angle(f[:, 1:] / f[:, :-1]), axis=1)  # Δ arg f on [0, ω_max]
    Ltop = loop(np.array([[w[-1]]]))[:, 0]
    mu = np.linalg.eigvals(np.eye(plant.m) + Ltop)  # in the disc |μ − 1| < 1/2: no wrap
    dphi += -np.sum(np.angle(mu), axis=1)  # tail [ω_max, ∞): arg f(j∞) = 0
    # argument principle: f(0) is real, so Δ arg f over the upward axis (−∞, ∞) is
    # 2 Δ arg over [0, ∞); on the clockwise contour around Re s > 0, N = Z − P = −Δ/π
    N = -np.rint(dphi / np.pi).astype(int)
    lam = np.linalg.eigvals(As)
    P = np.sum(np.abs(np.angle(lam)) < plant.alpha * np.pi / 2, axis=1) + ctrl.unstable_poles()
    counts = [NyquistCount(names[k], int(N[k]), int(P[k]), int(P[k] + N[k]), int(w.size))
              for k in range(len(names))]
    return counts, w, loop


# ---------------------------------------------------------------------------- margins


@dataclass(frozen=True)
class LoopMargins:
    """Classical margins of the SISO loop L = −G K of one member (python-control's
    conventions, see :func:`control.stability_margins`).

    ``gain_margin``: 1/|L(jω_pc)| at the phase crossover closest to 1 in log scale (inf if
    the phase never crosses −180°); a value < 1 is a lower gain margin.  ``phase_margin``
    (degrees): 180° + arg L(jω_gc) (mod 360, in [−180, 180)) with the smallest magnitude
    (inf if |L| never crosses 1).  ``stability_margin``: min_ω |1 + L(jω)| (the inverse of
    the peak sensitivity).  Frequencies in rad per time unit (nan where undefined).
    ``stable``: the closed loop of this member is stable (Nyquist count, equal to Matignon's
    test for a controller of order α).
    """

    member: str
    gain_margin: float
    phase_margin: float
    stability_margin: float
    phase_crossover: float
    gain_crossover: float
    stability_margin_frequency: float
    stable: bool
    unstable_modes: int

    @property
    def gain_margin_db(self) -> float:
        return 20 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    def to_dict(self) -> dict:
        return {"member": self.member, "gain_margin": self.gain_margin,
                "gain_margin_db": self.gain_margin_db, "phase_margin_deg": self.phase_margin,
                "stability_margin": self.stability_margin,
                "phase_crossover": self.phase_crossover, "gain_crossover": self.gain_crossover,
                "stability_margin_frequency": self.stability_margin_frequency,
                "stable": self.stable, "unstable_modes": self.unstable_modes}


@dataclass(frozen=True)
class FamilyMargins:
    """Margins of the nominal member and their worst values over the checked members.

    ``members``: one :class:`LoopMargins` per checked member (the nominal one first).
    The worst values are taken over the members whose closed loop is stable (margins of an
    unstable loop say nothing about robustness); ``unstable`` counts the others.
    ``worst_gain_margin`` is the gain margin closest to 1 in log scale.
    """

    nominal: LoopMargins
    members: list[LoopMargins] = field(repr=False)
    loop_at: str  # "output" (L = −G K, m = 1) or "input" (L = −K G, l = 1)

    def _stable(self) -> list[LoopMargins]:
        return [mm for mm in self.members if mm.stable]

    @property
    def unstable(self) -> int:
        return sum(not mm.stable for mm in self.members)

    @property
    def worst_gain_margin(self) -> LoopMargins | None:
        s = self._stable()
        return min(s, key=lambda mm: abs(math.log(mm.gain_margin)) if mm.gain_margin > 0
                   else math.inf) if s else None

    @property
    def worst_phase_margin(self) -> LoopMargins | None:
        s = self._stable()
        return min(s, key=lambda mm: abs(mm.phase_margin)) if s else None

    @property
    def worst_stability_margin(self) -> LoopMargins | None:
        s = self._stable()
        return min(s, key=lambda mm: mm.stability_margin) if s else None

    def to_dict(self) -> dict:
        worst = {k: (None if v is None else v.to_dict()) for k, v in (
            ("gain_margin", self.worst_gain_margin), ("phase_margin", self.worst_phase_margin),
            ("stability_margin", self.worst_stability_margin))}
        return {"loop": "L = -G K (folmi's positive feedback u = +K y)",
                "loop_at": self.loop_at, "nominal": self.nominal.to_dict(),
                "members_checked": len(self.members), "unstable_members": self.unstable,
                "worst": worst}


def _bisect(fun, lo: np.ndarray, hi: np.ndarray, flo: np.ndarray) -> np.ndarray:
    """Vectorised bisection in log ω of sign changes of fun(ω) (vectors) on [lo, hi]."""
    lo, hi, flo = lo.copy(), hi.copy(), flo.copy()
    for _ in range(BISECT_STEPS):
        mid = np.where(lo > 0, np.sqrt(lo * hi), hi / 2)
        fm = fun(mid)
        left = np.sign(fm) == np.sign(flo)
        lo = np.where(left, mid, lo)
        flo = np.where(left, fm, flo)
        hi = np.where(left, hi, mid)
    return np.where(lo > 0, np.sqrt(lo * hi), hi / 2)


def _golden(fun, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Vectorised golden-section minimisation of fun(ω) on [lo, hi] (in log ω if lo > 0)."""
    g = (math.sqrt(5) - 1) / 2
    logs = lo > 0
    a = np.where(logs, np.log(np.where(logs, lo, 1)), lo)
    b = np.where(logs, np.log(hi), hi)

    def val(x):
        return fun(np.where(logs, np.exp(x), x))

    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = val(c), val(d)
    for _ in range(64):  # 0.618^64 of the bracket
        left = fc < fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        d_new = np.where(left, c, a + g * (b - a))
        c_new = np.where(left, b - g * (b - a), d)
        fd_new = np.where(left, fc, np.nan)
        fc_new = np.where(left, np.nan, fd)
        c, d = c_new, d_new
        need_c, need_d = np.isnan(fc_new), np.isnan(fd_new)
        fc = np.where(need_c, val(c), fc_new)
        fd = np.where(need_d, val(d), fd_new)
    x = (a + b) / 2
    return np.where(logs, np.exp(x), x)


def stability_margins(
    plant: IntervalPlant,
    controller: Controller | control.LTI,
    members: str | tuple[ArrayLike, ArrayLike] | None = None,
    *,
    omega: ArrayLike | None = None,
    alpha_c: float | None = None,
    seed: int = 0,
    vertex_limit: int = VERTEX_LIMIT,
) -> FamilyMargins:
    """Gain, phase and stability margins of L = −G K: nominal and worst over ``members``.

    ``members``: None (nominal only) or a family or member as in :func:`members` (e.g.
    ``"vertices"``, ``"samples:500"``, ``"worst"``); the nominal member is always included.
    The loop must be SISO: broken at the plant output when m = 1 (L = −G K), at the plant
    input when l = 1 otherwise (L = −K G; the margins of a MIMO loop are not defined here).
    Crossovers are bracketed on the grid of :func:`nyquist_count` (refined until arg and
    log|.| change by less than PHASE_STEP between points) and refined by bisection.
    """
    if plant.m != 1 and plant.l != 1:
        raise ValueError(f"margins need a single loop (m = 1 or l = 1), the plant has "
                         f"m = {plant.m} outputs and l = {plant.l} inputs")
    ac = plant.alpha if alpha_c is None else _order(alpha_c)
    ctrl = _ControllerResponse(controller, ac, plant.l, plant.m)
    cspec = controller if isinstance(controller, Controller) else None
    A0, B0, n0 = _members_fn(plant, "nominal", cspec, seed, vertex_limit)
    As, Bs, names = A0, B0, n0
    if members is not None and members != "nominal":
        A1, B1, n1 = _members_fn(plant, members, cspec, seed, vertex_limit)
        As, Bs, names = np.concatenate([A0, A1]), np.concatenate([B0, B1]), n0 + n1
    w0 = default_omega(plant, controller, alpha_c=ac) if omega is None else _check_omega(omega)
    at_output = plant.m == 1
    result: list[LoopMargins] = []
    for sl in iter_chunks(len(As), CHUNK):  # each chunk refines its own grid
        result += _margins(plant, As[sl], Bs[sl], names[sl], ctrl, w0, at_output)
    return FamilyMargins(result[0], result, "output" if at_output else "input")


def _margins(plant, As, Bs, names, ctrl, w0, at_output: bool) -> list[LoopMargins]:
    """Margins of the members As, Bs (one chunk), see :func:`stability_margins`."""
    counts, w, loop = _count(plant, As, Bs, names, ctrl, w0)
    K = len(As)
    Lw = _siso(loop, w[None], at_output)

    def crossings(vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(member, left grid index) of every sign change of vals (K, P) on the grid."""
        s = np.sign(vals)
        return np.nonzero(s[:, :-1] * s[:, 1:] < 0)

    def refine(km, i, fun_of):  # bisection of fun_of(L) on the brackets, all at once
        if km.size == 0:
            return np.zeros(0)
        sub = _Loop(plant, As[km], Bs[km], ctrl)
        return _bisect(lambda x: fun_of(_siso(sub, x[:, None], at_output)[:, 0]),
                       w[i], w[i + 1], fun_of(Lw[km, i]))

    with np.errstate(all="ignore"):
        kg, ig = crossings(np.log(np.abs(Lw)))  # gain crossovers: |L| = 1
        wg = refine(kg, ig, lambda L: np.log(np.abs(L)))
        kp, ip = crossings(Lw.imag)  # phase crossovers: Im L = 0 with Re L < 0
        wp = refine(kp, ip, lambda L: L.imag)
    Lg = _siso(_Loop(plant, As[kg], Bs[kg], ctrl), wg[:, None], at_output)[:, 0]
    Lp = _siso(_Loop(plant, As[kp], Bs[kp], ctrl), wp[:, None], at_output)[:, 0]
    keep = Lp.real < 0
    kp, wp, Lp = kp[keep], wp[keep], Lp[keep]
    zero = Lw[:, 0]  # ω = 0 is a phase crossover when L(0) < 0 (as in control.margin)
    z_neg = np.flatnonzero((zero.real < 0) & np.isfinite(zero))
    kp = np.concatenate([kp, z_neg])
    wp = np.concatenate([wp, np.zeros(z_neg.size)])
    Lp = np.concatenate([Lp, zero[z_neg]])
    # stability margin: min |1 + L| on the grid, refined by golden section around it
    d = np.abs(1 + Lw)
    imin = np.argmin(d, axis=1)
    lo_i, hi_i = np.maximum(imin - 1, 0), np.minimum(imin + 1, w.size - 1)
    ws = _golden(lambda x: np.abs(1 + _siso(loop, x[:, None], at_output)[:, 0]),
                 w[lo_i], w[hi_i])
    ds = np.abs(1 + _siso(loop, ws[:, None], at_output)[:, 0])
    grid_best = d[np.arange(K), imin]
    better = ds < grid_best
    ws, ds = np.where(better, ws, w[imin]), np.where(better, ds, grid_best)
    tail = ds >= 1  # L(j∞) = 0 (G is strictly proper): the infimum is at most |1 + 0| = 1
    ws, ds = np.where(tail, np.inf, ws), np.where(tail, 1.0, ds)

    result = []
    for k in range(K):
        gk = np.flatnonzero(kg == k)
        pk = np.flatnonzero(kp == k)
        with np.errstate(divide="ignore"):
            GM = 1 / np.abs(Lp[pk])
        if GM.size and not np.all(np.isinf(GM)):
            j = int(np.argmin(np.abs(np.log(GM))))
            gm, wpc = float(GM[j]), float(wp[pk][j])
        else:
            gm, wpc = math.inf, math.nan
        PM = np.remainder(np.angle(Lg[gk], deg=True), 360.0) - 180.0
        if PM.size:
            j = int(np.argmin(np.abs(PM)))
            pm, wgc = float(PM[j]), float(wg[gk][j])
        else:
            pm, wgc = math.inf, math.nan
        c = counts[k]
        result.append(LoopMargins(names[k], gm, pm, float(ds[k]), wpc, wgc, float(ws[k]),
                                  c.stable, c.closed_loop_unstable))
    return result


def _members_fn(plant, spec, controller, seed, vertex_limit):
    return members(plant, spec, controller, seed=seed, vertex_limit=vertex_limit)


def _siso(loop: _Loop, omega_km: np.ndarray, at_output: bool) -> np.ndarray:
    """The SISO loop (K, P): L = −G K (m = 1) or L = −K G (l = 1) at omega (K, P)."""
    if loop.K == 0:
        return np.zeros((0, omega_km.shape[-1]), dtype=complex)
    if at_output:
        return loop(omega_km)[..., 0, 0]
    G = loop.res(_s_alpha(omega_km, loop.plant.alpha))  # (K, P, m, 1)
    return -(loop.ctrl(omega_km) @ G)[..., 0, 0]  # (K, P, 1, m) @ (K, P, m, 1)
