"""Starting points of the iterative method: a Matignon surrogate and a Nelder–Mead search."""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from ...defaults import SEARCH_BOUND, VERTEX_LIMIT
from ...models import Controller, IntervalPlant, augmented

__all__ = ["surrogates", "surrogate", "Members", "search_members", "plant_scale", "seed_search",
           "default_pole"]



def surrogates(Acl: np.ndarray, alpha: float, scale: float = 1.0) -> np.ndarray:
    """Continuous stand-in for −(Matignon margin) of each matrix of a stack (K,).

    −sin(μ) ρ/(scale + ρ) per eigenvalue (μ its margin clipped to ±π/2, ρ = |λ|): the angle
    margin for large eigenvalues, the signed distance to the unstable cone near the origin
    (a real eigenvalue at −10⁻⁹ has μ = π − απ/2 but is nearly unstable).  < 0 iff stable.
    """
    if Acl.shape[-1] == 0:
        return np.full(Acl.shape[0], -1.0)
    eig = np.linalg.eigvals(Acl)
    rho = np.abs(eig)
    mu = np.clip(np.abs(np.angle(eig)) - alpha * np.pi / 2, -np.pi / 2, np.pi / 2)
    return (-np.sin(mu) * rho / (scale + rho)).max(axis=-1)


def surrogate(Acl: np.ndarray, alpha: float, scale: float = 1.0) -> float:
    """max of :func:`surrogates`: < 0 iff every matrix of the stack is stable."""
    return float(surrogates(Acl, alpha, scale).max())


class Members:
    """Closed-loop data of a set of plant members: Â, B̂ (stacks), Ĉ."""

    def __init__(self, As: np.ndarray, Bs: np.ndarray, C: np.ndarray, nc: int):
        self.As, self.Bs, self.C, self.nc = As, Bs, C, nc
        self.Ah, self.Bh, self.Ch = augmented(As, Bs, C, nc)

    def __len__(self) -> int:
        return len(self.As)

    def closed_loop(self, K: np.ndarray, idx=None) -> np.ndarray:
        if idx is None:
            return self.Ah + self.Bh @ (K @ self.Ch)
        return self.Ah[idx] + self.Bh[idx] @ (K @ self.Ch)


def search_members(plant: IntervalPlant, nc: int, vertex_limit: int, seed: int) -> Members:
    """All vertices if 2^k <= vertex_limit, else random vertices and interior samples."""
    if plant.vertex_count <= vertex_limit:
        As, Bs = plant.vertices()
    else:
        rng = np.random.default_rng(seed)
        signs = rng.choice([-1.0, 1.0], size=(2048, plant.uncertain_entries))
        Av, Bv = plant.members_from_signs(signs)
        Asm, Bsm = plant.sample(512, rng)
        As, Bs = np.concatenate([Av, Asm]), np.concatenate([Bv, Bsm])
    return Members(As, Bs, plant.C, nc)


def plant_scale(plant: IntervalPlant) -> float:
    """A magnitude for eigenvalues of the loop: 0.2 max(1, ‖A0‖₂)."""
    return 0.2 * max(1.0, float(np.linalg.norm(plant.nominal()[0], 2)))


_SEARCHES: OrderedDict[bytes, tuple[np.ndarray, float]] = OrderedDict()
_SEARCHES_KEPT = 32  # searches remembered per process (a few KB each)
_SEARCHES_LOCK = threading.Lock()


def _search_key(plant: IntervalPlant, order: int, bound: float, starts, restarts: int,
                seed: int, vertex_limit: int, maxfev: int | None) -> bytes:
    """Everything a seed search's result depends on, as bytes (the plant by its data)."""
    h = hashlib.sha256()
    for M in (plant.A.lower, plant.A.upper, plant.B.lower, plant.B.upper, plant.C):
        a = np.ascontiguousarray(M, dtype=float)
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    h.update(repr((float(plant.alpha), int(order), float(bound), int(restarts), int(seed),
                   int(vertex_limit), maxfev)).encode())
    for c in starts:
        a = np.ascontiguousarray(c.matrix(), dtype=float)
        h.update(repr((c.order, a.shape)).encode())
        h.update(a.tobytes())
    return h.digest()


def seed_search(
    plant: IntervalPlant,
    order: int,
    bound: float = SEARCH_BOUND,
    starts: Sequence[Controller] = (),
    restarts: int = 3,
    seed: int = 0,
    vertex_limit: int = VERTEX_LIMIT,
    members: Members | None = None,
    maxfev: int | None = None,
) -> tuple[Controller, float]:
    """Nelder–Mead on :func:`surrogate` over a growing subset of the vertices, from K = 0,
    the given controllers and ``restarts`` random points; returns (best, its surrogate on
    all members).  Lower orders are searched first and padded with decoupled stable modes;
    order >= 2 only polishes the padded order-1 result.

    A search is a function of its arguments (``members`` are those of
    :func:`search_members` with the same plant, order, vertex limit and seed): the last
    searches are remembered, so the designs of several orders of one plant (whose
    lower-order searches are the same) share them.
    """
    key = _search_key(plant, order, bound, starts, restarts, seed, vertex_limit, maxfev)
    with _SEARCHES_LOCK:  # designs may run on several threads (a threaded Dask worker)
        hit = _SEARCHES.get(key)
        if hit is not None:
            _SEARCHES.move_to_end(key)
    if hit is not None:
        return Controller.from_matrix(hit[0].copy(), plant.l, plant.m), hit[1]
    ctrl, f = _seed_search(plant, order, bound, starts, restarts, seed, vertex_limit, members,
                           maxfev)
    with _SEARCHES_LOCK:
        _SEARCHES[key] = (ctrl.matrix().copy(), f)
        while len(_SEARCHES) > _SEARCHES_KEPT:
            _SEARCHES.popitem(last=False)
    return ctrl, f


def _seed_search(plant, order, bound, starts, restarts, seed, vertex_limit, members, maxfev):
    from scipy.optimize import minimize

    l, m, alpha = plant.l, plant.m, plant.alpha
    scale = plant_scale(plant)
    if order >= 1:  # the best lower-order controller, padded, is a start too
        low, _ = seed_search(plant, min(order - 1, 1), bound,
                             [s for s in starts if s.order < order], restarts, seed,
                             vertex_limit, maxfev=maxfev)
        starts = [*starts, low]
        if order >= 2:
            restarts, maxfev = 0, maxfev or 200
    mem = members or search_members(plant, order, vertex_limit, seed)
    rng = np.random.default_rng(seed)
    shape = (l + order, m + order)
    p = shape[0] * shape[1]
    A0, B0 = plant.nominal()
    spread = max(1.0, np.linalg.norm(A0, 2)) / max(np.linalg.norm(B0, 2)
                                                   * np.linalg.norm(plant.C, 2), 1e-6)
    x0s = [np.zeros(p)]
    for c in starts:
        if c.order <= order and c.D_C.shape == (l, m):
            x0s.append(c.padded(order, default_pole(plant)).matrix().ravel())
    x0s += [rng.normal(scale=spread, size=p) for _ in range(restarts)]
    subset = list(rng.permutation(len(mem))[: min(24, len(mem))])
    full = np.arange(len(mem))
    good = -0.3 * np.sin(min(np.pi / 2, np.pi - alpha * np.pi / 2))  # early stop

    def value(z: np.ndarray, idx) -> float:
        K = z.reshape(shape)
        nK = np.linalg.norm(K, 2)
        pen = max(0.0, nK / bound - 1.0) * 10.0 + 0.01 * nK / spread  # moderate gains
        return surrogate(mem.closed_loop(K, idx), alpha, scale) + pen

    fev = maxfev or int(np.clip(60 * p, 200, 800))
    best_z, best_f = x0s[0], value(x0s[0], full)
    for x0 in x0s:
        z = x0
        for _ in range(3):  # grow the subset with the worst members at z
            res = minimize(value, z, args=(subset,), method="Nelder-Mead",
                           options={"maxfev": fev, "xatol": 1e-6, "fatol": 1e-7,
                                    "adaptive": p > 4})
            z = res.x
            per = surrogates(mem.closed_loop(z.reshape(shape)), alpha, scale)
            new = [int(i) for i in np.argsort(per)[::-1][:8] if int(i) not in subset]
            if not new:
                break
            subset.extend(new)
        f = value(z, full)
        if f < best_f:
            best_z, best_f = z, f
        if best_f < good:
            break
    return Controller.from_matrix(best_z.reshape(shape), l, m), float(best_f)


def default_pole(plant: IntervalPlant) -> float:
    A0, _ = plant.nominal()
    return -max(1.0, float(np.abs(np.linalg.eigvals(A0)).max()) if plant.n else 1.0)
