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

from . import defaults, validate
from .certificates import Certificate, norm_bound_certificate, vertex_certificate
from .defaults import (
    BRANCH_BUDGET,
    CHUNK,
    MAX_SAMPLES,
    MAX_VERTEX_LIMIT,
    SAMPLES,
    SEED,
    SOLVER,
    VERTEX_LIMIT,
)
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
    return margins_of_eigenvalues(np.linalg.eigvals(As), alpha)


def margins_of_eigenvalues(eig: np.ndarray, alpha: float) -> np.ndarray:
    """μ = min |arg λ| − απ/2 over the last axis of an array of eigenvalues (K, N): (K,)."""
    return np.abs(np.angle(eig)).min(axis=-1) - alpha * np.pi / 2


def matignon_margin(A, alpha: float) -> float:
    """Matignon's margin μ(A, α) = min |arg λ(A)| − απ/2; the system is stable iff μ > 0."""
    A = validate.matrix(A, "A")
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be square, got shape {A.shape}")
    return float(matignon_margins(A[None], validate.alpha(alpha))[0])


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
    worst_kind: str = ""  # "vertex I", "sample I", "nominal" or "local search from ..."
    seconds: float = 0.0
    reason: str | None = None  # inconclusive: "marginal" | "no certificate" | "budget"
    marginal: dict | None = None  # a member that cannot be separated from the boundary
    stability_margin: float = 0.0  # δ of the verified region (radians)
    decay: float = 0.0  # σ of the verified region
    slowest_mode: float | None = None  # smallest |λ| over the checked members
    decay_rate: float | None = None  # the largest σ every checked member allows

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
            "reason": self.reason,
            "marginal_member": self.marginal,
            "stability_margin": self.stability_margin,
            "decay": self.decay,
            "slowest_mode": self.slowest_mode,
            "decay_rate": self.decay_rate,
            "seconds": round(self.seconds, 4),
        }


def _members_closed_loop(As, Bs, C, controller, chunk=CHUNK):
    parts = [closed_loop_batch(As[s], Bs[s], C, controller) for s in iter_chunks(len(As), chunk)]
    return np.concatenate(parts)


def as_controller(controller) -> Controller | None:
    """A Controller as it is (or None); a continuous python-control StateSpace or
    TransferFunction as the Controller with its matrices, its s read as s^α (the plant's
    order), as :meth:`Controller.from_statespace`; TypeError for anything else."""
    if controller is None or isinstance(controller, Controller):
        return controller
    import control

    if isinstance(controller, control.TransferFunction):
        controller = control.ss(controller)
    if isinstance(controller, control.StateSpace):
        return Controller.from_statespace(controller)
    raise TypeError(f"controller must be a Controller, a python-control StateSpace or "
                    f"TransferFunction, or None, got {type(controller).__name__} (load a "
                    "file with folmi.load_controller)")


def open_loop(plant: IntervalPlant) -> Controller:
    """The zero static gain: its closed loop is the open-loop plant."""
    return Controller.static(np.zeros((plant.l, plant.m)))


STREAM = 2**16  # above this many vertices, verify streams them in chunks (bounded memory)
CONFIRM = 20  # members re-checked exactly when their float margin says unstable
LOCAL_STARTS = 3  # worst members that start a local search of the margin
NEAR = 1e-6  # a float margin below this is re-checked exactly too (rounding can hide a sign)


def _solvers(solver: str) -> list[str]:
    from .defaults import FALLBACK_SOLVERS
    from .lmi import installed_solvers

    inst = installed_solvers()
    return [solver] + [s for s in FALLBACK_SOLVERS if s != solver and s in inst]


def _certify(plant, controller, Acl_vertices, solver: str,
             budget: float = 0.0, decay: float = 0.0, source=None,
             order=None, progress: bool = False) -> Certificate:
    """The first certificate (per solver, then the fallbacks) that survives the rigorous
    re-check; else, with a ``budget`` (seconds) and enumerable vertices, a partition of the
    box with one certificate per sub-box (branch and bound); else the last attempt."""
    cert = _certify_common(plant, controller, Acl_vertices, solver, decay, source, order,
                           progress)
    from .defaults import ZERO_EXCLUSION_VERTEX_LIMIT

    method = "zero-exclusion" if plant.vertex_count <= ZERO_EXCLUSION_VERTEX_LIMIT \
        else "vertex-lmi"
    if not cert.holds and budget > 0 and not plant.is_certain and Acl_vertices is None \
            and source is None:  # vertices not enumerated: the structured singular value
        from .mu import mu_certificate

        t0 = time.perf_counter()
        muc = mu_certificate(plant, controller, decay, deadline=t0 + budget)
        if muc.holds:
            return Certificate("mu-scaling", True, None, None, None, None, "", muc.solves, 0,
                               time.perf_counter() - t0 + cert.seconds,
                               f"D-G scalings of mu on {len(muc.intervals)} frequency "
                               "intervals of the boundary, nominal loop proved stable",
                               rigorous=True, solvers_tried=cert.solvers_tried, mu=muc)
        cert.note += f"; mu scalings: {muc.note}"
        return cert
    if cert.holds or budget <= 0 or plant.is_certain or (Acl_vertices is None and (
            source is None or method == "vertex-lmi")):  # one X per leaf: vertices in memory
        return cert
    from .margin import certify_partition

    t0 = time.perf_counter()
    part, nodes, bad = certify_partition(plant, controller, solver, t0 + budget, decay=decay,
                                         progress=progress, method=method)
    kind = "zero-exclusion" if method == "zero-exclusion" else "partition-lmi"
    if part.complete:
        what = ("no member has an eigenvalue on the boundary (value sets), one member "
                "proved stable" if method == "zero-exclusion"
                else "one rigorous vertex certificate each")
        return Certificate(kind, True, cert.max_eig, None, None, solver, "",
                           nodes, part.leaves, time.perf_counter() - t0 + cert.seconds,
                           f"{part.leaves} sub-boxes, {what}",
                           rigorous=True, solvers_tried=cert.solvers_tried, partition=part)
    cert.note += (f"; branch and bound ({method}): {part.leaves} sub-boxes certified, "
                  f"{100 * part.covered:.1f}% of the box, in {nodes} nodes"
                  + ("" if bad is not None else f" (budget {budget:g} s)"))
    cert.partition = part
    return cert


def _certify_common(plant, controller, Acl_vertices, solver: str,
                    decay: float = 0.0, source=None, order=None,
                    progress: bool = False) -> Certificate:
    """One common certificate, from the first solver whose point survives the rigorous check."""
    from .certificates import (
        rigorous_norm_bound_check,
        rigorous_source_check,
        rigorous_vertex_check,
    )

    last, tried = None, []
    for name in _solvers(solver):
        tried.append(name)
        if source is not None:  # vertices streamed in chunks
            cert = vertex_certificate(source, plant.alpha, name, order=order, progress=progress)
            rig = rigorous_source_check(source, cert.P, plant.alpha) if cert.holds else None
        elif Acl_vertices is not None:
            cert = vertex_certificate(Acl_vertices, plant.alpha, name, progress=progress)
            rig = rigorous_vertex_check(plant, controller, cert.P, plant.alpha,
                                        decay) if cert.holds else None
        else:
            A_cl0, M, R = closed_loop_factors(plant, controller)
            A_cl0 = A_cl0 + decay * np.eye(len(A_cl0))
            cert = norm_bound_certificate(A_cl0, M, R, plant.alpha, name)
            rig = rigorous_norm_bound_check(plant, controller, cert.P, cert.multiplier,
                                            plant.alpha, decay) if cert.holds else None
        if rig is not None:
            cert.rigorous, cert.bound = rig.holds, rig.bound
            if not rig.holds:
                cert.holds = False
                cert.note = f"the certificate does not survive rounding: {rig.note}"
        cert.solvers_tried = list(tried)
        if cert.holds:
            return cert
        last = cert
        if rig is None and cert.status == "optimal":
            break  # solved to optimality without a strictly feasible point: none exists,
            # and another solver would only spend time (SCS took 6 s on Example 1 at 1.1)
    return last


def _confirm(plant, controller, members, decay: float = 0.0) -> tuple[object, object]:
    """Exact classification of candidate members (margin, kind, A, B), worst first.

    Returns (first member proved unstable or on the boundary, first undecided member),
    each as (candidate, MemberStability) or None.
    """
    from .exact import classify_plant_member

    bad = undecided = None
    for cand in members[:CONFIRM]:
        st, Aq, Bq = classify_plant_member(plant, cand[2], cand[3], controller, decay)
        if st.unstable:
            return ((*cand, Aq, Bq), st), undecided
        if st.status == "marginal" and undecided is None:
            undecided = (cand, st)
    return bad, undecided


def verify(
    plant: IntervalPlant,
    controller: Controller | None = None,
    samples: int = SAMPLES,
    seed: int | None = SEED,
    vertex_limit: int = VERTEX_LIMIT,
    solver: str = SOLVER,
    certificate: bool = True,
    budget: float = BRANCH_BUDGET,
    stability_margin: float = 0.0,
    decay: float = 0.0,
    progress: bool = False,
) -> Verification:
    """Robust stability of the interval closed loop (eq. 19-20), or of the open-loop plant.

    Necessary test: Matignon margins at every vertex (when 2^k <= vertex_limit) and at
    ``samples`` seeded uniform interior members.  A member is a counterexample only once
    its instability is proved exactly (rational closed loop, certified root enclosures):
    verdict ``violated``.  Sufficient test: a common Lyapunov matrix at every vertex
    (``vertex-lmi``) or, for larger boxes, the norm-bound LMI, re-checked rigorously
    (every rounding error bounded); when one common matrix fails, branch and bound splits
    the box into sub-boxes with one certificate each, within ``budget`` seconds:
    ``zero-exclusion`` (value sets of the characteristic polynomial on the boundary of the
    region, :mod:`folmi.valueset`; boxes of up to 2^20 vertices) or ``partition-lmi`` (one
    X per sub-box); ``certified`` only then.  Otherwise ``inconclusive``
    with a ``reason``: "marginal" (a member that cannot be separated from the stability
    boundary), "budget" (branch and bound ran out of time) or "no certificate".

    Specifications: ``stability_margin`` δ (radians) verifies |arg λ| > απ/2 + δ (the sector
    of α' = α + 2δ/π); ``decay`` σ >= 0 verifies that the eigenvalues of A_cl + σI satisfy
    Matignon's condition (the region shifted left by σ).  Margins are then those of the
    specified region.  ``slowest_mode`` (smallest |λ|) and ``decay_rate`` (the largest σ
    each checked member allows, minimised over them) are reported either way.
    """
    from .exactnum import decimal_strings
    from .lmi import check_solver

    if not isinstance(plant, IntervalPlant):
        raise TypeError(f"plant must be an IntervalPlant, got {type(plant).__name__} "
                        "(load a file with folmi.load_plant)")
    controller = as_controller(controller)
    t0 = time.perf_counter()
    controller = open_loop(plant) if controller is None else controller
    controller.check_fits(plant)
    samples = validate.integer(samples, "samples", 0, MAX_SAMPLES)
    vertex_limit = validate.integer(vertex_limit, "vertex_limit", 1, MAX_VERTEX_LIMIT)
    if seed is not None:
        seed = validate.integer(seed, "seed", 0)
    solver = check_solver(solver)
    validate.loop_magnitude(plant, controller)
    from .lmi import decay_rates

    delta = validate.real(stability_margin, "stability_margin", 0)
    decay = validate.real(decay, "decay", 0, defaults.MAX_DECAY)
    budget = validate.real(budget, "budget", 0)
    plant = plant.with_stability_margin(delta)  # exact (α, δ) kept for exact checks
    alpha, C = plant.alpha, plant.C
    shift = decay * np.eye(plant.n + controller.order)
    A0, B0 = plant.nominal()
    slow, rate = [], []

    def margins(Acl: np.ndarray) -> np.ndarray:
        """Margins of the region (eigenvalues of A_cl + σI), and the slowest mode and decay
        rate of the unshifted loops, from one eigenvalue computation."""
        if not Acl.shape[-1]:
            return matignon_margins(Acl, alpha)
        eig = np.linalg.eigvals(Acl)
        slow.append(float(np.abs(eig).min()))
        rate.append(float(decay_rates(eig, alpha).min()))
        return margins_of_eigenvalues(eig + decay, alpha)

    nominal = float(margins(closed_loop(A0, B0, C, controller)[None])[0])

    k = plant.uncertain_entries
    enumerate_vertices = 2**k <= vertex_limit
    candidates = []  # (margin, kind, A, B): members worth an exact check, worst first
    Acl_vertices = Av = Bv = None
    worst_v = None
    source, worst_order = None, None
    if enumerate_vertices and 2**k > STREAM:  # bounded memory: vertices in chunks
        from .certificates import VertexSource

        source = VertexSource(plant, controller, decay)
        best_v: list = []
        from .progress import bar

        chunks = bar(-(-source.count // source.chunk), "vertices (chunks of 16,384)", progress)
        for idx in source.chunks():
            chunks.update()
            Av_c, Bv_c = source.members(idx)
            mv = margins(closed_loop_batch(Av_c, Bv_c, C, controller))
            for i in np.argsort(mv)[:CONFIRM]:
                best_v.append((float(mv[i]), f"vertex {int(idx[i])}", Av_c[i], Bv_c[i]))
            best_v = sorted(best_v, key=lambda c: c[0])[:CONFIRM]
        chunks.close()
        worst_v = best_v[0][0]
        candidates.extend(best_v)
        worst_order = np.array([int(c[1].split()[1]) for c in best_v])
    elif enumerate_vertices:
        Av, Bv = plant.vertices()
        Acl_vertices = _members_closed_loop(Av, Bv, C, controller)
        mv = margins(Acl_vertices)
        Acl_vertices = Acl_vertices + shift
        worst_v = float(mv.min())
        for i in np.argsort(mv)[:CONFIRM]:
            candidates.append((float(mv[i]), f"vertex {int(i)}", Av[i], Bv[i]))
    worst_s = None
    if samples and not plant.is_certain:
        ms_all, best = [], []
        rng = np.random.default_rng(seed)
        for start in range(0, samples, CHUNK):  # bounded memory for any sample count
            cnt = min(CHUNK, samples - start)
            As, Bs = plant.sample(cnt, rng)
            ms = margins(closed_loop_batch(As, Bs, C, controller))
            ms_all.append(float(ms.min()))
            for i in np.argsort(ms)[:CONFIRM]:
                best.append((float(ms[i]), f"sample {start + int(i)}", As[i], Bs[i]))
        worst_s = min(ms_all)
        candidates.extend(sorted(best, key=lambda c: c[0])[:CONFIRM])
    candidates.append((nominal, "nominal", A0, B0))
    candidates.sort(key=lambda c: c[0])
    if not plant.is_certain:  # the worst member need not be a vertex or a sample: descend
        from .margin import local_search

        starts = candidates[:LOCAL_STARTS]
        found = local_search(plant, controller, [(c[2], c[3]) for c in starts], decay,
                             flips=not enumerate_vertices)
        candidates.extend((m, f"local search from {c[1]}", A, B)
                          for (m, A, B), c in zip(found, starts, strict=True) if m < c[0])
        candidates.sort(key=lambda c: c[0])
    worst_margin, worst_kind, wA, wB = candidates[0]

    counterexample, reason = None, None
    suspects = [c for c in candidates if c[0] < NEAR]
    bad, undecided = _confirm(plant, controller, suspects, decay) if suspects else (None, None)
    cert = None
    if bad is None and certificate:
        cert = _certify(plant, controller, Acl_vertices, solver, budget, decay,
                        source, worst_order, progress)
        if not cert.holds:  # rounding may hide an unstable member: check the worst exactly
            rest = [c for c in candidates if c[0] >= NEAR]
            bad, und2 = _confirm(plant, controller, rest, decay) if rest else (None, None)
            undecided = undecided or und2
    if bad is not None:
        (m, kind, wA, wB, qA, qB), st = bad
        worst_margin, worst_kind = m, kind
        Acl = closed_loop(wA, wB, C, controller)
        counterexample = {
            "member": kind,
            "A": wA.tolist(),
            "B": wB.tolist(),
            "decimal": {"A": decimal_strings(qA), "B": decimal_strings(qB)},  # as proved
            "eigenvalues": [[float(e.real), float(e.imag)] for e in np.linalg.eigvals(Acl)],
            "margin": float(m),
            "exact": st.status,  # "unstable" | "boundary" (proved with exact arithmetic)
            "critical_eigenvalue": list(st.eigenvalue) if st.eigenvalue else None,
        }
        if st.eigenvalue is not None:  # the proved eigenvalue's own margin (<= 0)
            re, im = st.eigenvalue
            exact_margin = float(abs(np.angle(complex(re, im))) - alpha * np.pi / 2)
            counterexample["margin"] = min(float(m), exact_margin)
            worst_margin = min(worst_margin, exact_margin)
            if kind == "nominal":
                nominal = min(nominal, exact_margin)
        cert = Certificate("none", False, note="skipped: a member of the family is unstable")
    elif not certificate:
        cert = Certificate("none", False, note="not requested")

    if counterexample is not None:
        verdict = Verdict.VIOLATED
    elif cert.holds:
        verdict = Verdict.CERTIFIED
    else:
        verdict = Verdict.INCONCLUSIVE
        part = getattr(cert, "partition", None)
        reason = "marginal" if undecided is not None else (
            "not requested" if not certificate else
            "budget" if part is not None and not part.complete and budget > 0
            else "no certificate")
    marginal = None
    if undecided is not None and verdict != Verdict.VIOLATED:
        (m, kind, mA, mB), st = undecided
        marginal = {"member": kind, "A": mA.tolist(), "B": mB.tolist(), "margin": float(m),
                    "eigenvalue": list(st.eigenvalue) if st.eigenvalue else None}
    return Verification(
        verdict=verdict,
        alpha=alpha,
        nominal_margin=nominal,
        worst_vertex_margin=worst_v,
        vertices_checked=2**k if enumerate_vertices else 0,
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
        reason=reason,
        marginal=marginal,
        stability_margin=delta,
        decay=decay,
        slowest_mode=min(slow) if slow else None,
        decay_rate=min(rate) if rate else None,
    )
