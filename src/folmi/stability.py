"""Robust stability analysis of fractional-order closed loops: Matignon margins and
:func:`verify` (necessary tests on members, sufficient certificates from
:mod:`folmi.certificates`).

Matignon: D^α x = A x is asymptotically stable iff every eigenvalue λ of A has
|arg λ| > απ/2.  The margin μ(A) = min |arg λ| − απ/2 (radians) is > 0 iff stable.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from .certificates import Certificate, norm_bound_certificate, vertex_certificate
from .defaults import CHUNK, SAMPLES, SEED, SOLVER, VERTEX_LIMIT
from .models import Controller, IntervalPlant, closed_loop, closed_loop_batch, iter_chunks
from .uncertainty import closed_loop_factors

__all__ = [
    "Verdict",
    "matignon_margin",
    "matignon_margins",
    "Verification",
    "verify",
    "open_loop",
]


class Verdict(StrEnum):
    """The verdict of a verification; the values are the strings of the JSON."""

    CERTIFIED = "certified"
    VIOLATED = "violated"
    INCONCLUSIVE = "inconclusive"


def matignon_margins(As: np.ndarray, alpha: float) -> np.ndarray:
    """μ = min |arg λ| − απ/2 (radians) for each matrix of a stack (K, N, N): shape (K,)."""
    As = np.asarray(As, dtype=float)
    if As.shape[-1] == 0:
        return np.full(As.shape[0], np.pi - alpha * np.pi / 2)
    eig = np.linalg.eigvals(As)
    return np.abs(np.angle(eig)).min(axis=-1) - alpha * np.pi / 2


def matignon_margin(A, alpha: float) -> float:
    """Matignon's margin μ(A, α) = min |arg λ(A)| − απ/2; the system is stable iff μ > 0."""
    return float(matignon_margins(np.asarray(A, dtype=float)[None], alpha)[0])


@dataclass
class Verification:
    """The outcome of :func:`verify`: verdict, margins (radians), certificate, counterexample."""

    verdict: Verdict
    alpha: float
    nominal_margin: float
    worst_vertex_margin: float | None
    vertices_checked: int
    vertex_count: int
    worst_sample_margin: float | None
    samples_checked: int
    seed: int | None
    certificate: Certificate
    counterexample: dict | None
    worst_member: tuple[np.ndarray, np.ndarray] | None = None
    worst_margin: float | None = None
    worst_kind: str = ""  # "vertex I" or "sample I"
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return {
            "verdict": str(self.verdict),
            "nominal_margin": self.nominal_margin,
            "worst_vertex_margin": self.worst_vertex_margin,
            "vertices_checked": self.vertices_checked,
            "vertex_count": self.vertex_count,
            "worst_sample_margin": self.worst_sample_margin,
            "samples_checked": self.samples_checked,
            "seed": self.seed,
            "worst_member": self.worst_kind,
            "worst_margin": self.worst_margin,
            "certificate": self.certificate.to_dict(),
            "counterexample": self.counterexample,
            "seconds": round(self.seconds, 4),
        }


def _members_closed_loop(As, Bs, C, controller, chunk=CHUNK):
    parts = [closed_loop_batch(As[s], Bs[s], C, controller) for s in iter_chunks(len(As), chunk)]
    return np.concatenate(parts)


def open_loop(plant: IntervalPlant) -> Controller:
    """The zero static gain: its closed loop is the open-loop plant."""
    return Controller.static(np.zeros((plant.l, plant.m)))


def verify(
    plant: IntervalPlant,
    controller: Controller | None = None,
    samples: int = SAMPLES,
    seed: int | None = SEED,
    vertex_limit: int = VERTEX_LIMIT,
    solver: str = SOLVER,
    certificate: bool = True,
) -> Verification:
    """Robust stability of the interval closed loop (eq. 19-20), or of the open-loop plant.

    Necessary test: Matignon margins at every vertex (when 2^k <= vertex_limit) and at
    ``samples`` seeded uniform interior members; an unstable member is a counterexample
    (verdict ``violated``).  Sufficient test: a common Lyapunov matrix at every vertex
    (``vertex-lmi``) or, for larger boxes, the norm-bound LMI; ``certified`` only if it is
    re-checked with numpy.  Otherwise ``inconclusive``.
    """
    t0 = time.perf_counter()
    controller = open_loop(plant) if controller is None else controller
    controller.check_fits(plant)
    if samples < 0:
        raise ValueError("samples must be >= 0")
    alpha, C = plant.alpha, plant.C
    A0, B0 = plant.nominal()
    nominal = matignon_margin(closed_loop(A0, B0, C, controller), alpha)

    k = plant.uncertain_entries
    enumerate_vertices = 2**k <= vertex_limit
    candidates = []  # (margin, kind, A, B)
    Acl_vertices = None
    worst_v = None
    if enumerate_vertices:
        Av, Bv = plant.vertices()
        Acl_vertices = _members_closed_loop(Av, Bv, C, controller)
        mv = matignon_margins(Acl_vertices, alpha)
        i = int(np.argmin(mv))
        worst_v = float(mv[i])
        candidates.append((worst_v, f"vertex {i}", Av[i], Bv[i]))
    worst_s = None
    if samples and not plant.is_certain:
        As, Bs = plant.sample(samples, seed)
        ms = matignon_margins(_members_closed_loop(As, Bs, C, controller), alpha)
        i = int(np.argmin(ms))
        worst_s = float(ms[i])
        candidates.append((worst_s, f"sample {i}", As[i], Bs[i]))
    candidates.append((nominal, "nominal", A0, B0))
    worst_margin, worst_kind, wA, wB = min(candidates, key=lambda c: c[0])

    counterexample = None
    if worst_margin < 0:
        Acl = closed_loop(wA, wB, C, controller)
        eig = np.linalg.eigvals(Acl)
        counterexample = {
            "member": worst_kind,
            "A": wA.tolist(),
            "B": wB.tolist(),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in eig],
            "margin": float(worst_margin),
        }
        cert = Certificate("none", False, note="skipped: a member of the family is unstable")
    elif not certificate:
        cert = Certificate("none", False, note="not requested")
    elif enumerate_vertices:
        cert = vertex_certificate(Acl_vertices, alpha, solver)
    else:
        A_cl0, M, R = closed_loop_factors(plant, controller)
        cert = norm_bound_certificate(A_cl0, M, R, alpha, solver)

    if counterexample is not None:
        verdict = Verdict.VIOLATED
    elif cert.holds:
        verdict = Verdict.CERTIFIED
    else:
        verdict = Verdict.INCONCLUSIVE
    return Verification(
        verdict=verdict,
        alpha=alpha,
        nominal_margin=nominal,
        worst_vertex_margin=worst_v,
        vertices_checked=len(Acl_vertices) if Acl_vertices is not None else 0,
        vertex_count=2**k,
        worst_sample_margin=worst_s,
        samples_checked=samples if not plant.is_certain else 0,
        seed=seed,
        certificate=cert,
        counterexample=counterexample,
        worst_member=(wA, wB),
        worst_margin=float(worst_margin),
        worst_kind=worst_kind,
        seconds=time.perf_counter() - t0,
    )
