"""Certificates as files: write what a certificate claims, re-check it without a solver.

A certificate file (JSON) holds the kind (``vertex-lmi`` or ``norm-bound-lmi``), α, the
Lyapunov matrix X (real and imaginary parts), the multiplier Λ (norm-bound), what it
covers (all 2^k vertices of the box, or the whole box by the norm bound), the plant and
controller it was made for, and the bounds of the rigorous check.  :func:`check` re-proves
it for a given plant and controller with the rigorous check of
:mod:`folmi.certificates` (ball arithmetic and Rump's Cholesky test): numpy only, no CVXPY.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .certificates import (
    Certificate,
    RigorousCheck,
    rigorous_norm_bound_check,
    rigorous_vertex_check,
)
from .errors import InputError
from .models import Controller, IntervalPlant

__all__ = ["FORMAT", "certificate_dict", "parse", "check", "CHECK_VERTEX_LIMIT"]

FORMAT = "folmi-certificate/1"
KINDS = ("vertex-lmi", "norm-bound-lmi")
CHECK_VERTEX_LIMIT = 2**20  # vertices a vertex-lmi file is checked on, at most


def certificate_dict(plant: IntervalPlant, controller: Controller, cert: Certificate) -> dict:
    """The JSON object of a certificate file for a certificate that holds."""
    if cert.kind not in KINDS or cert.P is None:
        raise ValueError(f"no certificate to write (kind {cert.kind!r})")
    from . import __version__

    X = np.asarray(cert.P)
    covers = ({"vertices": "all", "count": plant.vertex_count} if cert.kind == "vertex-lmi"
              else {"box": "whole box, norm bound with a diagonal multiplier"})
    return {
        "format": FORMAT,
        "folmi_version": __version__,
        "kind": cert.kind,
        "alpha": plant.alpha,
        "X": {"real": np.real(X).tolist(),
              "imag": np.imag(X).tolist() if np.iscomplexobj(X) else None},
        "multiplier": None if cert.multiplier is None else np.asarray(cert.multiplier).tolist(),
        "covers": covers,
        "plant": plant.to_dict(),
        "controller": controller.to_dict(),
        "bounds": {"rigorous": cert.rigorous, "shift": cert.bound, "max_eig": cert.max_eig,
                   "min_eig_X": cert.min_eig_P},
        "solver": cert.solver,
    }


def _matrix(value: Any, src: str, key: str, n: int | None = None) -> np.ndarray:
    from . import validate

    try:
        M = validate.matrix(value, key)
    except (TypeError, ValueError) as exc:
        raise InputError(src, key, str(exc).removeprefix(key + " ")) from None
    if n is not None and M.shape != (n, n):
        raise InputError(src, key, f"must be {n} x {n}, got {M.shape[0]} x {M.shape[1]}")
    return M


def parse(data: Any, src: str = "<certificate>") -> dict:
    """Validate the structure of a certificate file: kind, X (and Λ), as numpy."""
    if not isinstance(data, dict):
        raise InputError(src, "", "expected a JSON object")
    if data.get("format") != FORMAT:
        raise InputError(src, "format", f"expected {FORMAT!r}, got {data.get('format')!r}")
    kind = data.get("kind")
    if kind not in KINDS:
        raise InputError(src, "kind", f"expected one of {', '.join(KINDS)}, got {kind!r}")
    Xd = data.get("X")
    if not isinstance(Xd, dict) or "real" not in Xd:
        raise InputError(src, "X", "expected an object with 'real' (and 'imag')")
    XR = _matrix(Xd["real"], src, "X.real")
    if XR.shape[0] != XR.shape[1]:
        raise InputError(src, "X.real", f"must be square, got {XR.shape}")
    X = XR
    if Xd.get("imag") is not None:
        X = XR + 1j * _matrix(Xd["imag"], src, "X.imag", XR.shape[0])
    lam = None
    if kind == "norm-bound-lmi":
        raw = data.get("multiplier")
        if not isinstance(raw, list) or not raw:
            raise InputError(src, "multiplier", "expected a non-empty list of numbers")
        lam = _matrix([raw], src, "multiplier")[0]
    return {"kind": kind, "X": X, "multiplier": lam, "alpha": data.get("alpha")}


def check(plant: IntervalPlant, controller: Controller, cert: dict,
          vertex_limit: int = CHECK_VERTEX_LIMIT) -> RigorousCheck:
    """Re-prove a parsed certificate for this plant and controller (no solver).

    The claim checked is robust stability of this plant's box with this controller at
    this plant's α; a certificate made for another box, controller or α does not hold.
    """
    controller.check_fits(plant)
    X, N = cert["X"], plant.n + controller.order
    if X.shape != (N, N):
        return RigorousCheck(False, np.inf, 0, 0, f"X is {X.shape[0]} x {X.shape[1]}, the "
                             f"closed loop is {N} x {N}")
    if not (np.iscomplexobj(X) or plant.alpha >= 1):
        X = X.astype(complex)  # Lemma 2 with a real X: imaginary part 0
    if cert["kind"] == "norm-bound-lmi":
        return rigorous_norm_bound_check(plant, controller, X, cert["multiplier"], plant.alpha)
    if plant.vertex_count > vertex_limit:
        raise InputError("certificate", "kind", f"vertex-lmi on 2^{plant.uncertain_entries} "
                         f"vertices is more than the limit {vertex_limit}")
    failed, bound, checked = 0, 0.0, 0
    k = plant.uncertain_entries
    from .models import sign_patterns

    step = 2**min(k, 14)
    for start in range(0, 2**k, step):  # vertices in chunks: bounded memory
        idx = np.arange(start, min(start + step, 2**k))
        signs = 2.0 * ((idx[:, None] >> np.arange(k)[None, :]) & 1) - 1.0 if k else \
            sign_patterns(0)
        Av, Bv = plant.members_from_signs(signs)
        r = rigorous_vertex_check(Av, Bv, plant.C, controller, X, plant.alpha)
        failed, bound, checked = failed + r.failed, max(bound, r.bound), checked + r.checked
        if not r.holds and r.note.startswith("X"):
            return r
    return RigorousCheck(failed == 0, bound, failed, checked,
                         "" if failed == 0 else f"{failed} of {checked} vertices not proved")
