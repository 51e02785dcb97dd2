"""Robust stability margin: how much uncertainty the loop tolerates, with certified bounds.

The box is scaled about its midpoint by ρ >= 0 (ρ = 1 is the given box; certain entries
stay certain).  :func:`robust_margin` returns

- ``lower``: the largest ρ found for which the scaled box is covered by rigorous
  certificates: one common Lyapunov matrix (``common-P``), or a partition of the box into
  sub-boxes with one certificate each (branch and bound);
- ``upper``: the smallest ρ found at which a member of the scaled box is unstable, with that
  member (proved unstable in exact arithmetic).  Found by rays through the vertices, then
  projected-gradient descent of the Matignon margin over δ in [−1, 1]^k (the eigenvalue's
  derivative dλ/dδ_i = wᴴ E_i v / wᴴ v), with bisection in ρ.

lower <= true margin <= upper always (both are proofs); the search stops when
upper / lower − 1 < ``tolerance`` or the ``budget`` (seconds) runs out.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from . import defaults, validate
from .defaults import SEARCH_VERTEX_LIMIT, SOLVER
from .models import (
    Controller,
    IntervalPlant,
    augmented,
    closed_loop_batch,
    face_spread,
)
from .stability import Verdict, as_controller, matignon_margins, open_loop
from .uncertainty import scale_box

__all__ = ["RobustMargin", "CriticalMember", "robust_margin", "Partition", "certify_partition",
           "member_margin", "local_search"]

RHO_MAX = 1e3  # ρ searched up to this; beyond, the upper bound is reported as infinite


@dataclass
class CriticalMember:
    """A destabilising member: scale ρ, matrices, normalised position δ, critical eigenvalue."""

    scale: float
    A: np.ndarray
    B: np.ndarray
    delta: np.ndarray
    eigenvalue: tuple[float, float]
    exact: str = ""  # "unstable" | "boundary": proved in exact arithmetic
    exact_A: np.ndarray | None = None  # the member proved unstable, exactly (Fractions)
    exact_B: np.ndarray | None = None

    def to_dict(self) -> dict:
        from .exactnum import decimal_strings

        d = {"scale": self.scale, "A": self.A.tolist(), "B": self.B.tolist(),
             "delta": self.delta.tolist(), "eigenvalue": list(self.eigenvalue),
             "exact": self.exact}
        if self.exact_A is not None:
            d["decimal"] = {"A": decimal_strings(self.exact_A),
                            "B": decimal_strings(self.exact_B)}
        return d


@dataclass
class Partition:
    """A binary partition of a box with one certificate per leaf.

    ``tree`` is a leaf (``{"X": X}`` for ``vertex-lmi``, ``{"zero_exclusion": intervals}``
    for ``zero-exclusion``) or a split ``{"entry": j, "at": value, "low": ...,
    "high": ...}``: uncertain entry j (in the order of ``uncertain_indices``, A then B) is cut
    at ``value`` into [lower, value] and [value, upper], so the leaves cover the box exactly.
    """

    tree: dict
    leaves: int
    covered: float  # volume fraction of the box covered by certified leaves
    complete: bool
    method: str = "vertex-lmi"  # the leaves' certificate: vertex-lmi | zero-exclusion


@dataclass
class RobustMargin:
    """The result of :func:`robust_margin` (scales ρ of the box about its midpoint)."""

    lower: float
    upper: float
    tolerance: float
    critical_member: CriticalMember | None
    common_p: float  # the largest ρ certified by one common Lyapunov matrix
    nodes: int  # sub-boxes examined by branch and bound
    seconds: float
    verdict: Verdict
    partition: Partition | None = None
    history: list = field(default_factory=list)
    reason: str = ""  # what ended the search: tolerance | budget | no upper bound | certain
    mu: object = None  # method "mu": the folmi.mu.MuCertificate that proves ``lower``

    @property
    def gap(self) -> float:
        return self.upper / self.lower - 1 if self.lower > 0 else np.inf

    def to_dict(self) -> dict:
        return {"lower": self.lower, "upper": None if np.isinf(self.upper) else self.upper,
                "tolerance": self.tolerance,
                "critical_member": self.critical_member.to_dict() if self.critical_member
                else None,
                "common_p": self.common_p, "nodes": self.nodes,
                "seconds": round(self.seconds, 4), "verdict": str(self.verdict),
                "gap": None if not np.isfinite(self.gap) else self.gap,
                "partition_leaves": self.partition.leaves if self.partition else 0,
                "lower_certificate": self.lower_certificate, "reason": self.reason}

    @property
    def lower_certificate(self) -> str:
        """What proves ``lower``: vertex-lmi (one common X), zero-exclusion or partition-lmi
        (a partition with one X per leaf), none (lower = 0)."""
        if self.mu is not None and self.lower > 0:
            return "mu-scaling"
        if self.partition is not None:
            return "zero-exclusion" if self.partition.method == "zero-exclusion" \
                else "partition-lmi"
        return "vertex-lmi" if self.lower > 0 else "none"


# ---------------------------------------------------------------- members of a scaled box
class _Family:
    """A0 + ρ Σ δ_i r_i E_i for the uncertain entries, with exact clipping into the box."""

    def __init__(self, plant: IntervalPlant, controller: Controller, decay: float = 0.0):
        self.plant, self.controller, self.alpha = plant, controller, plant.alpha
        self.decay = decay
        self.A0, self.B0 = plant.nominal()
        self.iA, self.iB = plant.A.uncertain_indices, plant.B.uncertain_indices
        self.rA = plant.A.radius[self.iA[:, 0], self.iA[:, 1]] if len(self.iA) else np.zeros(0)
        self.rB = plant.B.radius[self.iB[:, 0], self.iB[:, 1]] if len(self.iB) else np.zeros(0)
        self.k = len(self.rA) + len(self.rB)
        self.K = controller.matrix()
        _, _, self.Ch = augmented(self.A0[None], self.B0[None], plant.C, controller.order)
        self._box = None

    def box(self, rho: float) -> IntervalPlant:
        """The box scaled by ρ about the exact midpoint (exact; the last one is kept)."""
        if self._box is None or self._box[0] != rho:
            self._box = (rho, scale_box(self.plant, rho))
        return self._box[1]

    def members(self, rho: float, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Members (doubles inside box(ρ)) for δ of shape (M, k)."""
        return self.box(rho).members_from_signs(np.clip(delta, -1, 1))

    def closed_loops(self, rho: float, delta: np.ndarray) -> np.ndarray:
        """A_cl + σI of the members (σ the decay rate of the specified region)."""
        As, Bs = self.members(rho, delta)
        Acl = closed_loop_batch(As, Bs, self.plant.C, self.controller)
        return Acl + self.decay * np.eye(Acl.shape[-1]) if self.decay else Acl

    def margins(self, rho: float, delta: np.ndarray) -> np.ndarray:
        return matignon_margins(self.closed_loops(rho, delta), self.alpha)

    def gradient(self, rho: float, delta: np.ndarray) -> tuple[float, np.ndarray]:
        """Margin of the member at δ (k,) and its gradient in δ (k,), for the eigenvalue with
        the smallest margin: dμ = sign(Im λ) Im(dλ / λ), dλ/dδ_i = wᴴ E_i v / wᴴ v."""
        Acl = self.closed_loops(rho, delta[None])[0]
        lam, V = np.linalg.eig(Acl)
        mu = np.abs(np.angle(lam)) - self.alpha * np.pi / 2
        j = int(np.argmin(mu))
        lj, v = lam[j], V[:, j]
        try:
            w = np.linalg.solve(V.conj().T, np.eye(len(lam))[:, j])  # left eigenvector
        except np.linalg.LinAlgError:
            return float(mu[j]), np.zeros(self.k)
        den = w.conj() @ v
        g = np.zeros(self.k, dtype=complex)
        if abs(den) < 1e-14 or lj == 0:
            return float(mu[j]), np.zeros(self.k)
        kA = len(self.rA)
        KC = self.K @ self.Ch  # (l + n_c, N): dA_cl / dB_ij = e_i (row j of K Ĉ)
        for t, (i, jj) in enumerate(self.iA):  # dA_cl / dA_ij = e_i e_jᵀ
            g[t] = rho * self.rA[t] * (w[i].conj() * v[jj])
        for t, (i, jj) in enumerate(self.iB):
            g[kA + t] = rho * self.rB[t] * (w[i].conj() * (KC[jj] @ v))
        dl = g / den / lj
        s = np.sign(lj.imag) if lj.imag != 0 else 0.0
        return float(mu[j]), s * np.imag(dl) if s else np.zeros(self.k)


def member_margin(plant: IntervalPlant, controller: Controller, rho: float,
                  delta: np.ndarray) -> float:
    """The Matignon margin (radians) of the member at normalised position δ of box(ρ)."""
    return float(_Family(plant, controller).margins(rho, np.atleast_2d(delta))[0])


def _descend(fam: _Family, rho: float, delta: np.ndarray, iters: int = 60) -> tuple[float,
                                                                                     np.ndarray]:
    """Projected gradient descent of the margin over δ in [−1, 1]^k at fixed ρ."""
    mu, g = fam.gradient(rho, delta)
    step = 0.5
    for _ in range(iters):
        if not np.any(g):
            break
        cand = np.clip(delta - step * g / max(np.abs(g).max(), 1e-300), -1, 1)
        mu_c, g_c = fam.gradient(rho, cand)
        if mu_c < mu:
            delta, mu, g = cand, mu_c, g_c
            step = min(1.0, step * 1.5)
        else:
            step /= 2
            if step < 1e-4:
                break
    return mu, delta


def _flip(fam: _Family, rho: float, delta: np.ndarray) -> np.ndarray:
    """Greedy coordinate flips: move one δ_i to −1 or +1 at a time, the move that lowers the
    margin most (2k members per step, batched), until none does."""
    mu = fam.margins(rho, delta[None])[0]
    k = fam.k
    for _ in range(k):
        cand = np.repeat(delta[None], 2 * k, axis=0)
        cand[np.arange(k), np.arange(k)] = -1.0
        cand[k + np.arange(k), np.arange(k)] = 1.0
        m = fam.margins(rho, cand)
        i = int(np.argmin(m))
        if not m[i] < mu:
            break
        delta, mu = cand[i], m[i]
    return delta


def local_search(plant: IntervalPlant, controller: Controller, starts, decay: float = 0.0,
                 flips: bool = False, iters: int = 60) -> list:
    """Members with a smaller Matignon margin, found from each start (A, B): greedy
    coordinate flips to the faces of the box (``flips``: for boxes whose vertices are not
    enumerated), then projected gradient descent over δ in [−1, 1]^k.  The worst member of a
    box need not be a vertex.  Returns [(margin, A, B)], members inside the box exactly."""
    fam = _Family(plant, controller, decay)
    if fam.k == 0:
        return []
    out = []
    for A, B in starts:
        d = _relative_delta(plant, 1.0, (A, B))
        if flips:
            d = _flip(fam, 1.0, d)
        mu, d = _descend(fam, 1.0, d, iters)
        As, Bs = fam.members(1.0, d[None])
        out.append((float(fam.margins(1.0, d[None])[0]), As[0], Bs[0]))
    return out


def _directions(fam: _Family, rng: np.random.Generator, count: int = 4096) -> np.ndarray:
    k = fam.k
    if 2**k <= count:
        bits = (np.arange(2**k)[:, None] >> np.arange(k)[None, :]) & 1
        return 2.0 * bits - 1.0
    signs = rng.choice([-1.0, 1.0], size=(count // 2, k))
    inner = rng.uniform(-1, 1, size=(count - count // 2, k))
    return np.concatenate([signs, inner])


def _confirm(fam: _Family, rho: float, delta: np.ndarray):
    """Exact stability of the member at δ of box(ρ): (stability, A, B, exact A, exact B)."""
    from .exact import classify_plant_member

    A, B = fam.members(rho, delta[None])
    st, Aq, Bq = classify_plant_member(fam.box(rho), A[0], B[0], fam.controller, fam.decay)
    return st, A[0], B[0], Aq, Bq


def _upper(fam: _Family, rho_hi: float, rng, deadline: float, tol: float,
           say: Callable[[str], None]) -> CriticalMember | None:
    """Smallest ρ found with an unstable member (proved exactly), or None up to RHO_MAX."""
    D = _directions(fam, rng)
    grid = np.geomspace(1e-3, RHO_MAX, 61)
    first = np.full(len(D), np.inf)
    for g in grid:  # the first grid scale at which each direction is unstable
        open_ = np.isinf(first)
        if not open_.any():
            break
        m = fam.margins(g, D[open_])
        idx = np.flatnonzero(open_)[m < 0]
        first[idx] = g
        if np.isfinite(first).any() and g > 4 * first[np.isfinite(first)].min():
            break
    if not np.isfinite(first).any():
        return None
    best: CriticalMember | None = None
    for d in [int(i) for i in np.argsort(first)[:6] if np.isfinite(first[i])]:
        hi = first[d]  # bisection along the most promising rays
        lo = hi / grid[1] * grid[0]
        for _ in range(40):
            mid = (lo + hi) / 2
            if fam.margins(mid, D[d][None])[0] < 0:
                hi = mid
            else:
                lo = mid
            if hi / lo - 1 < tol / 8:
                break
        cm = _member_if_unstable(fam, hi, D[d])
        if cm is not None and (best is None or cm.scale < best.scale):
            best = cm
    if best is None:
        return None
    say(f"margin: unstable member found at scale {best.scale:.6g} (rays through the vertices)")
    # projected gradient at smaller scales, bisection on ρ with re-optimised δ
    lo_s, hi_s, delta = 0.0, best.scale, best.delta
    for _ in range(30):
        if time.perf_counter() > deadline or (lo_s > 0 and hi_s / lo_s - 1 < tol / 8):
            break
        trial = hi_s * (1 - max(tol / 4, 0.5 * (1 - lo_s / hi_s)))
        mu, d = _descend(fam, trial, delta)
        cm = _member_if_unstable(fam, trial, d) if mu < 0 else None
        if cm is not None:
            best, hi_s, delta = cm, cm.scale, d
        else:
            lo_s = trial
    return best


def _member_if_unstable(fam: _Family, rho: float, delta: np.ndarray) -> CriticalMember | None:
    st, A, B, Aq, Bq = _confirm(fam, rho, delta)
    if not st.unstable:
        return None
    scale = scale_of(fam.plant, Aq, Bq)
    return CriticalMember(scale, A, B, _relative_delta(fam.plant, scale, (A, B)),
                          st.eigenvalue or (np.nan, np.nan), st.status, Aq, Bq)


def scale_of(plant: IntervalPlant, A, B) -> float:
    """The smallest double ρ with the member (A, B) in box(ρ), exactly: ρ >= max over the
    uncertain entries of |m − mid| / rad with the box's exact midpoint and radius (A, B
    rational object arrays, or doubles as they are)."""
    from .exactnum import fractions, up

    r = Fraction(0)
    for M, X in ((fractions(A), plant.A), (fractions(B), plant.B)):
        lo, hi = X.qlower, X.qupper
        for i, j in X.uncertain_indices:
            mid, rad = (lo[i, j] + hi[i, j]) / 2, (hi[i, j] - lo[i, j]) / 2
            r = max(r, abs(M[i, j] - mid) / rad)
    return up(r)


# ---------------------------------------------------------------- lower bounds
def _certify_box(plant: IntervalPlant, controller: Controller, solver: str,
                 X_hint: np.ndarray | None = None, decay: float = 0.0):
    """One rigorous common-X vertex certificate for the whole box: (holds, X, unstable?).

    A hint X (the parent box's best X) is tried first: a child box often needs no solve.
    """
    from .certificates import (
        direct_vertex_certificate,
        rigorous_vertex_check,
        vertex_certificate,
    )

    Av, Bv = plant.vertices()
    Acl = closed_loop_batch(Av, Bv, plant.C, controller)
    if decay:
        Acl = Acl + decay * np.eye(Acl.shape[-1])
    mv = matignon_margins(Acl, plant.alpha)
    if mv.min() < 0:
        return False, None, (Av[int(np.argmin(mv))], Bv[int(np.argmin(mv))])
    if X_hint is not None and rigorous_vertex_check(plant, controller, X_hint,
                                                    plant.alpha, decay).holds:
        return True, X_hint, None
    if solver == "CLARABEL":
        X, t = direct_vertex_certificate(Acl, plant.alpha)
        if X is None or not t > 0:
            return False, X, None
    else:
        cert = vertex_certificate(Acl, plant.alpha, solver)
        X = cert.P if cert.holds else None
        if X is None:
            return False, cert.P, None
    if rigorous_vertex_check(plant, controller, X, plant.alpha, decay).holds:
        return True, X, None
    return False, X, None


LEAF_METHODS = ("zero-exclusion", "vertex-lmi")


def _leaf_zero(sub: IntervalPlant, controller: Controller, solver: str, hint, decay: float):
    """Zero exclusion on one sub-box: (holds, frequency intervals, unstable vertex, scores)."""
    from .certificates import VertexSource
    from .valueset import zero_exclusion

    src = VertexSource(sub, controller, decay)  # vertices in chunks: bounded memory
    for idx in src.chunks():
        mv = matignon_margins(src.get(idx), sub.alpha)
        if mv.min() < 0:
            Av, Bv = src.members(idx[int(np.argmin(mv))][None])
            return False, None, (Av[0], Bv[0]), None
    z = zero_exclusion(sub, controller, decay)
    return z.holds, z.intervals, None, z.scores


def _leaf_lmi(sub: IntervalPlant, controller: Controller, solver: str, hint, decay: float):
    """One common X on one sub-box: (holds, X, unstable vertex, None)."""
    ok, X, bad = _certify_box(sub, controller, solver, hint, decay)
    return ok, X, bad, None


def certify_partition(plant: IntervalPlant, controller: Controller, solver: str = SOLVER,
                      deadline: float = np.inf, max_nodes: int = 10_000, decay: float = 0.0,
                      progress: bool = False, method: str = "zero-exclusion"):
    """Branch and bound: cover the box by sub-boxes that each have a rigorous certificate.

    ``method``: ``zero-exclusion`` (each leaf: no member of it has an eigenvalue on the
    boundary of the region, :mod:`folmi.valueset`; with one member proved stable in exact
    arithmetic this proves the whole box) or ``vertex-lmi`` (each leaf: one common X).
    Returns (Partition, nodes, unstable member (A, B) or None).  A sub-box whose vertex is
    unstable stops the search.  The sub-box that fails is split at the midpoint of the
    uncertain entry that matters most (the largest change of the vertex values, of p(s, v)
    at the failing frequency or of the LMI's eigenvalue).
    """
    if method not in LEAF_METHODS:
        raise ValueError(f"method must be one of {', '.join(LEAF_METHODS)}, got {method!r}")
    iA, iB = plant.A.uncertain_indices, plant.B.uncertain_indices
    entries = [("A", int(i), int(j)) for i, j in iA] + [("B", int(i), int(j)) for i, j in iB]
    root: dict = {}
    if method == "zero-exclusion":
        from .exact import classify_plant_member

        A0, B0 = plant.A.lower, plant.B.lower  # a member (vertex 0) proved stable exactly
        st, _, _ = classify_plant_member(plant, A0, B0, controller, decay)
        if st.status != "stable":
            return (Partition(root, 0, 0.0, False, method), 1,
                    (A0.copy(), B0.copy()) if st.unstable else None)
    stack = [(root, plant.A.lower.copy(), plant.A.upper.copy(), plant.B.lower.copy(),
              plant.B.upper.copy(), 1.0, None)]
    from .progress import bar

    leaf = _leaf_zero if method == "zero-exclusion" else _leaf_lmi
    with bar(None, f"branch and bound ({method} sub-boxes)", progress) as shown:
        return _branch(plant, controller, solver, deadline, max_nodes, decay, entries, root,
                       stack, shown, leaf, method)


def _branch(plant, controller, solver, deadline, max_nodes, decay, entries, root, stack,
            shown, leaf, method):
    key = "zero_exclusion" if method == "zero-exclusion" else "X"
    nodes, leaves, covered = 0, 0, 0.0
    while stack:
        if time.perf_counter() > deadline or nodes >= max_nodes:
            return Partition(root, leaves, covered, False, method), nodes, None
        node, loA, hiA, loB, hiB, vol, hint = stack.pop()
        nodes += 1
        shown.update()
        shown.set_postfix_str(f"{leaves} certified, {100 * covered:.1f}% of the box")
        sub = plant.sub_box(loA, hiA, loB, hiB)  # faces at the bounds: the exact bounds
        ok, payload, bad, score = leaf(sub, controller, solver, hint, decay)
        if bad is not None:
            from .exact import classify_plant_member

            if classify_plant_member(plant, bad[0], bad[1], controller, decay)[0].unstable:
                return Partition(root, leaves, covered, False, method), nodes, bad
        if ok:
            node[key] = payload
            leaves += 1
            covered += vol
            continue
        if score is None:
            score = _split_scores(plant, controller, sub, entries, payload, loA, hiA, loB, hiB)
        t = int(np.argmax(score))
        which, i, j = entries[t]
        lo, hi = (loA, hiA) if which == "A" else (loB, hiB)
        cut = (lo[i, j] + hi[i, j]) / 2
        if not lo[i, j] < cut < hi[i, j]:  # cannot split further
            return Partition(root, leaves, covered, False, method), nodes, None
        node.update(entry=t, at=float(cut), low={}, high={})
        lo1, hi1 = lo.copy(), hi.copy()
        hi1[i, j] = cut
        lo2, hi2 = lo.copy(), hi.copy()
        lo2[i, j] = cut
        hint = payload if method == "vertex-lmi" else None
        if which == "A":
            stack.append((node["high"], lo2, hi2, loB, hiB, vol / 2, hint))
            stack.append((node["low"], lo1, hi1, loB, hiB, vol / 2, hint))
        else:
            stack.append((node["high"], loA, hiA, lo2, hi2, vol / 2, hint))
            stack.append((node["low"], loA, hiA, lo1, hi1, vol / 2, hint))
    return Partition(root, leaves, covered, True, method), nodes, None


def _split_scores(plant, controller, sub, entries, X, loA, hiA, loB, hiB) -> np.ndarray:
    """Which uncertain entry to split: its relative width times the largest change of the
    LMI's eigenvalue (at the sub-box's best X) between two vertices that differ in that
    entry only.  Without an X, the spread of the vertex margins between its two faces."""
    from .lmi import lmi_matrices, max_eigs

    Av, Bv = sub.vertices()
    Acl = closed_loop_batch(Av, Bv, plant.C, controller)
    k = len(entries)
    bits = (np.arange(2**k)[:, None] >> np.arange(k)[None, :]) & 1
    width = np.empty(k)
    for t, (which, i, j) in enumerate(entries):
        rad = (hiA[i, j] - loA[i, j]) if which == "A" else (hiB[i, j] - loB[i, j])
        full = (plant.A.upper[i, j] - plant.A.lower[i, j]) if which == "A" else \
            (plant.B.upper[i, j] - plant.B.lower[i, j])
        width[t] = rad / full
    if X is not None and np.all(np.isfinite(X)):
        sens = face_spread(max_eigs(lmi_matrices(Acl, X, plant.alpha)), k)
        return width * (sens + 1e-12)
    mv = matignon_margins(Acl, plant.alpha)
    sens = np.array([abs(mv[bits[:, t] == 1].min() - mv[bits[:, t] == 0].min())
                     for t in range(k)])
    return width * (sens + 1e-12)


def _common_p(plant, controller, hi: float, tol: float, solver: str, deadline: float,
              decay: float = 0.0) -> float:
    """The largest ρ in [0, hi] (bisection) certified by one rigorous common X."""
    if plant.is_certain:
        return 0.0
    lo = 0.0

    def certified(rho: float) -> bool:  # one rigorous common X on box(ρ), region's decay
        return _certify_box(scale_box(plant, rho), controller, solver, None, decay)[0]

    ok0 = certified(0.0)
    if not ok0:
        return 0.0
    top = hi if np.isfinite(hi) else 1.0
    while np.isinf(hi) and certified(top) and top < RHO_MAX and time.perf_counter() < deadline:
        lo, top = top, top * 2
    hi = min(hi, top)
    for _ in range(40):
        if time.perf_counter() > deadline or (lo > 0 and hi / lo - 1 < tol / 2):
            break
        mid = (lo + hi) / 2 if lo > 0 else hi / 2
        if certified(mid):
            lo = mid
        else:
            hi = mid
    return lo


def robust_margin(
    plant: IntervalPlant,
    controller: Controller | None = None,
    tolerance: float = 0.01,
    budget: float = 60.0,
    seed: int = 0,
    solver: str = SOLVER,
    vertex_limit: int = SEARCH_VERTEX_LIMIT,
    progress: Callable[[str], None] | None = None,
    stability_margin: float = 0.0,
    decay: float = 0.0,
    method: str = "zero-exclusion",
) -> RobustMargin:
    """Certified lower and upper bounds on the box scaling ρ the loop tolerates.

    Parameters
    ----------
    plant, controller : the interval plant and the controller (None: the open loop).
    tolerance : stop when upper / lower − 1 < tolerance (default 1 %).
    budget : seconds for the whole search.
    seed : seed of the random directions (boxes with more than 4,096 vertices).
    stability_margin, decay : the region (|arg λ(A_cl + σI)| > απ/2 + δ) whose robust
        stability is measured (default: Matignon's region).
    method : the certificate of the branch-and-bound leaves for the lower bound:
        ``zero-exclusion`` (value sets, default) or ``vertex-lmi`` (one X per sub-box);
        ``mu``: D–G scalings of the structured singular value on the stability boundary
        (:mod:`folmi.mu`), no vertex enumerated, for boxes with many uncertain entries.

    Returns
    -------
    RobustMargin with ``lower``, ``upper``, ``critical_member`` and the verdict for the
    given box: certified if lower >= 1, violated if upper <= 1, else inconclusive.

    Examples
    --------
    >>> m = folmi.robust_margin(plant, controller)   # doctest: +SKIP
    >>> m.lower, m.upper, m.critical_member.eigenvalue   # doctest: +SKIP
    """
    from .lmi import check_solver

    t0 = time.perf_counter()
    if not isinstance(plant, IntervalPlant):
        raise TypeError(f"plant must be an IntervalPlant, got {type(plant).__name__}")
    controller = as_controller(controller)
    controller = open_loop(plant) if controller is None else controller
    controller.check_fits(plant)
    tolerance = validate.real(tolerance, "tolerance", 0, 1, low_open=True)
    budget = validate.real(budget, "budget", 0, low_open=True)
    solver = check_solver(solver)
    if method not in (*LEAF_METHODS, "mu"):
        raise ValueError(f"method must be one of {', '.join(LEAF_METHODS)}, mu; got {method!r}")
    if method != "mu" and plant.vertex_count > vertex_limit:
        raise ValueError(f"robust_margin: the box has 2^{plant.uncertain_entries} vertices, "
                         f"more than vertex_limit = {vertex_limit}")
    say = progress or (lambda _m: None)
    deadline = t0 + budget
    decay = validate.real(decay, "decay", 0, defaults.MAX_DECAY)
    validate.loop_magnitude(plant, controller)
    plant = plant.with_stability_margin(
        validate.real(stability_margin, "stability_margin", 0))  # exact (α, δ) kept
    if method == "mu":  # no vertex enumerated: memory grows with k² and N²
        from .mu import mu_margin

        return mu_margin(plant, controller, tolerance, budget, seed, decay, progress)
    fam = _Family(plant, controller, decay)
    rng = np.random.default_rng(seed)
    history = []
    crit = _upper(fam, RHO_MAX, rng, t0 + 0.4 * budget, tolerance, say) if fam.k else None
    upper = crit.scale if crit is not None else np.inf
    if crit is None and fam.k == 0:  # a certain plant: stable or not, no scaling matters
        from .exact import classify_plant_member

        A0, B0 = plant.nominal()
        st, Aq, Bq = classify_plant_member(plant, A0, B0, controller, decay)
        if st.unstable:
            crit = CriticalMember(0.0, A0, B0, np.zeros(0), st.eigenvalue or (np.nan, np.nan),
                                  st.status, Aq, Bq)
            upper = 0.0
    history.append({"stage": "upper", "upper": upper, "seconds": time.perf_counter() - t0})
    cp_lim = 0.0
    if upper > 0:
        say("margin: common Lyapunov matrix (bisection in the scale)")
        cp_lim = _common_p(plant, controller, upper, tolerance, solver, deadline, decay)
    lower = cp_lim
    history.append({"stage": "common-P", "lower": lower, "seconds": time.perf_counter() - t0})
    nodes, partition = 0, None
    soft = upper  # scales that branch and bound could not settle within their time slice
    while upper > 0 and fam.k and time.perf_counter() < deadline and (
            lower == 0 or upper / lower - 1 >= tolerance):
        top = min(upper / (1 + 0.5 * tolerance), soft)
        if not np.isfinite(top):
            top = max(2 * lower, 1.0)
        if lower > 0 and top / lower - 1 < tolerance / 2:
            break
        target = top if lower == 0 else (lower + top) / 2
        remaining = deadline - time.perf_counter()
        say(f"margin: branch and bound at scale {target:.6g} (lower {lower:.6g}, "
            f"upper {upper:.6g})")
        part, n_nodes, bad = certify_partition(scale_box(plant, target), controller, solver,
                                               time.perf_counter() + remaining / 2,
                                               decay=decay, method=method)
        nodes += n_nodes
        if part.complete:
            lower, partition = target, part
        elif bad is not None:  # an unstable member inside box(target): a new upper bound
            cm = _member_if_unstable(fam, target, _relative_delta(plant, target, bad))
            if cm is not None and cm.scale < upper:
                crit, upper = cm, cm.scale
            soft = min(soft, target)
        else:
            soft = target  # undecided within the slice: look lower
        history.append({"stage": "branch and bound", "target": target, "lower": lower,
                        "upper": upper, "nodes": nodes, "seconds": time.perf_counter() - t0})
    if lower >= 1:
        verdict = Verdict.CERTIFIED
    elif upper <= 1:
        verdict = Verdict.VIOLATED
    else:
        verdict = Verdict.INCONCLUSIVE
    if not fam.k:
        reason = "certain"  # no scaling changes a certain plant
    elif lower > 0 and upper / lower - 1 < tolerance:
        reason = "tolerance"
    elif not np.isfinite(upper) and time.perf_counter() < deadline:
        reason = "no upper bound"  # no unstable member up to RHO_MAX
    else:
        reason = "budget"  # the time ran out before the bracket met the tolerance
    return RobustMargin(lower, upper, tolerance, crit, cp_lim, nodes, time.perf_counter() - t0,
                        verdict, partition, history, reason)


def _relative_delta(plant: IntervalPlant, rho: float, member) -> np.ndarray:
    """δ in [−1, 1]^k of a member (A, B) of the box scaled by ρ."""
    A, B = member
    out = []
    for M, X in ((A, plant.A), (B, plant.B)):
        for i, j in X.uncertain_indices:
            r = rho * X.radius[i, j]
            out.append(0.0 if r == 0 else (M[i, j] - X.midpoint[i, j]) / r)
    return np.clip(np.array(out), -1, 1)
