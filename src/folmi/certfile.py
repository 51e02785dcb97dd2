"""Certificates as files: write what a certificate claims, re-check it without a solver.

A certificate file (JSON) holds the kind, α, the region, the plant and controller it was
made for, and what proves the claim: a Lyapunov matrix X (``vertex-lmi`` on all 2^k
vertices; ``norm-bound-lmi`` with its multiplier Λ on the whole box) or a partition of the
box whose leaves each hold an X (``partition-lmi``) or pass the value-set test
(``zero-exclusion``, :mod:`folmi.valueset`), or D–G scalings of the structured singular
value on frequency intervals of the stability boundary (``mu-scaling``, :mod:`folmi.mu`).
:func:`check` re-proves it for a given plant and controller with ball arithmetic and Rump's
Cholesky test: numpy and python-flint only, no CVXPY and no solver.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .certificates import (
    Certificate,
    RigorousCheck,
    rigorous_norm_bound_check,
)
from .errors import InputError
from .models import Controller, IntervalPlant

__all__ = ["FORMAT", "certificate_dict", "parse", "check", "CHECK_VERTEX_LIMIT"]

FORMAT = "folmi-certificate/1"
KINDS = ("vertex-lmi", "norm-bound-lmi", "partition-lmi", "zero-exclusion", "mu-scaling")
TREE_KINDS = ("partition-lmi", "zero-exclusion")
CHECK_VERTEX_LIMIT = 2**20  # vertices a vertex-lmi file is checked on, at most
MAX_CERT_LEAVES = 10_000  # sub-boxes of a partition tree a check re-proves, at most


def _x_dict(X) -> dict:
    X = np.asarray(X)
    return {"real": np.real(X).tolist(),
            "imag": np.imag(X).tolist() if np.iscomplexobj(X) else None}


def _tree_dict(node: dict) -> dict:
    if "X" in node:
        return {"X": _x_dict(node["X"])}
    if "zero_exclusion" in node:
        return {"zero_exclusion": int(node["zero_exclusion"])}
    return {"entry": node["entry"], "at": node["at"], "low": _tree_dict(node["low"]),
            "high": _tree_dict(node["high"])}


def certificate_dict(plant: IntervalPlant, controller: Controller, cert: Certificate,
                     stability_margin: float = 0.0, decay: float = 0.0) -> dict:
    """The JSON object of a certificate file for a certificate that holds (of the region
    |arg λ(A_cl + σI)| > απ/2 + δ for a margin δ and a decay rate σ)."""
    from . import __version__

    region = {"stability_margin": float(stability_margin), "decay": float(decay)}
    if cert.kind == "mu-scaling" and cert.mu is not None:
        return {"format": FORMAT, "folmi_version": __version__, "kind": cert.kind,
                "alpha": plant.alpha, "intervals": [s.to_dict() for s in cert.mu.intervals],
                "covers": {"frequencies": [0.0, cert.mu.omega_max],
                           "intervals": len(cert.mu.intervals)},
                "plant": plant.to_dict(), "controller": controller.to_dict(),
                "bounds": {"rigorous": cert.rigorous}, "solver": None, "region": region}
    if cert.kind in TREE_KINDS and cert.partition is not None:
        return {"format": FORMAT, "folmi_version": __version__, "kind": cert.kind,
                "alpha": plant.alpha, "tree": _tree_dict(cert.partition.tree),
                "covers": {"partition": "whole box", "leaves": cert.partition.leaves},
                "plant": plant.to_dict(), "controller": controller.to_dict(),
                "bounds": {"rigorous": cert.rigorous}, "solver": cert.solver,
                "region": region}
    if cert.kind not in KINDS or cert.P is None:
        raise ValueError(f"no certificate to write (kind {cert.kind!r})")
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
        "region": region,
    }


def _matrix(value: Any, src: str, key: str, n: int | None = None) -> np.ndarray:
    from . import validate

    try:
        M = validate.matrix(value, key)
    except (TypeError, ValueError) as exc:
        raise InputError(src, key, str(exc).removeprefix(key + " ")) from None  # pragma: no mutate
    if n is not None and M.shape != (n, n):
        # pragma: no mutate block (an error message)
        raise InputError(src, key, f"must be {n} x {n}, got {M.shape[0]} x {M.shape[1]}")
    return M


def _region(data: dict, src: str) -> tuple[float, float]:
    from . import validate

    reg = data.get("region") or {}
    if not isinstance(reg, dict):
        # pragma: no mutate block (an error message)
        raise InputError(src, "region", "expected an object {stability_margin, decay}")
    out = []
    for key in ("stability_margin", "decay"):
        try:
            out.append(validate.real(reg.get(key, 0.0), key, 0))
        except (TypeError, ValueError) as exc:
            # pragma: no mutate block (an error message)
            raise InputError(src, f"region.{key}", str(exc).removeprefix(key + " ")) from None
    return out[0], out[1]


def _alpha_field(data: dict, src: str):
    from . import validate

    a = data.get("alpha")
    if a is None:
        return None
    try:
        return validate.alpha(a)
    except (TypeError, ValueError) as exc:
        # pragma: no mutate block (an error message)
        raise InputError(src, "alpha", str(exc).removeprefix("alpha ")) from None


def parse(data: Any, src: str = "<certificate>", bind: bool = True) -> dict:
    """Validate a certificate file: kind, X (and Λ) as numpy, region, and (``bind``) the
    plant and controller it names, which :func:`check` then requires to be the loop it is
    asked about.  ``bind=False`` reads the proof data only (a claim about whatever loop
    :func:`check` is given; for tests of the proof steps)."""
    if not isinstance(data, dict):
        raise InputError(src, "", "expected a JSON object")  # pragma: no mutate
    if data.get("format") != FORMAT:
        # pragma: no mutate block (an error message)
        raise InputError(src, "format", f"expected {FORMAT!r}, got {data.get('format')!r}")
    kind = data.get("kind")
    if kind not in KINDS:
        # pragma: no mutate block (an error message)
        raise InputError(src, "kind", f"expected one of {', '.join(KINDS)}, got {kind!r}")
    if kind in TREE_KINDS:
        leaf = "X" if kind == "partition-lmi" else "zero_exclusion"
        tree = _parse_tree(data.get("tree"), src, "tree", 0, leaf)
        leaves = _leaf_count(tree)
        if leaves > MAX_CERT_LEAVES:
            # pragma: no mutate block (an error message)
            raise InputError(src, "tree", f"{leaves:,} leaves, more than the "
                             f"{MAX_CERT_LEAVES:,} a check takes (each is a proof)")
        out = {"kind": kind, "tree": tree, "alpha": _alpha_field(data, src),
               "region": _region(data, src)}
        return {**out, **(_loop_fields(data, src) if bind else {})}
    if kind == "mu-scaling":
        out = {"kind": kind, "intervals": _parse_intervals(data.get("intervals"), src),
               "alpha": _alpha_field(data, src), "region": _region(data, src)}
        return {**out, **(_loop_fields(data, src) if bind else {})}
    X = _parse_x(data.get("X"), src, "X")
    lam = None
    if kind == "norm-bound-lmi":
        raw = data.get("multiplier")
        if not isinstance(raw, list) or not raw:
            # pragma: no mutate block (an error message)
            raise InputError(src, "multiplier", "expected a non-empty list of numbers")
        lam = _matrix([raw], src, "multiplier")[0]
    out = {"kind": kind, "X": X, "multiplier": lam, "alpha": _alpha_field(data, src),
           "region": _region(data, src)}
    return {**out, **(_loop_fields(data, src) if bind else {})}


def _parse_intervals(raw: Any, src: str) -> list:
    """The frequency intervals of a mu-scaling file: [{omega: [lo, hi], d, g, lambda}]."""
    from .mu import Scaling

    if not isinstance(raw, list) or not raw:
        # pragma: no mutate block (an error message)
        raise InputError(src, "intervals", "expected a non-empty list of "
                         "{omega: [lo, hi], d: [...], g: [...]}")
    if len(raw) > MAX_CERT_LEAVES:
        # pragma: no mutate block (an error message)
        raise InputError(src, "intervals", f"{len(raw):,} intervals, more than the "
                         f"{MAX_CERT_LEAVES:,} a check takes")
    out = []
    for i, item in enumerate(raw):
        key = f"intervals[{i}]"
        if not isinstance(item, dict) or set(item) - {"omega", "d", "g", "lambda"}:
            # pragma: no mutate block (an error message)
            raise InputError(src, key, "expected {omega: [lo, hi], d: [...], g: [...], "
                             "lambda: number or null}")
        om = _matrix([item.get("omega")], src, f"{key}.omega")[0]
        d = _matrix([item.get("d")], src, f"{key}.d")[0]
        g = _matrix([item.get("g")], src, f"{key}.g")[0]
        if om.shape != (2,) or not 0 <= om[0] <= om[1]:
            # pragma: no mutate block (an error message)
            raise InputError(src, f"{key}.omega", "expected [lo, hi] with 0 <= lo <= hi")
        if d.shape != g.shape or np.any(d < 0):
            # pragma: no mutate block (an error message)
            raise InputError(src, key, "d and g must have the same length, d >= 0")
        lam = item.get("lambda")
        if lam is not None:
            lam = _matrix([[lam]], src, f"{key}.lambda")[0, 0]
            if not lam > 0:
                # pragma: no mutate block (an error message)
                raise InputError(src, f"{key}.lambda", "must be > 0 or null")
        out.append(Scaling(float(om[0]), float(om[1]), d, g,
                           None if lam is None else float(lam)))
    return out


def _loop_fields(data: dict, src: str) -> dict:
    """The plant and controller a certificate file names (both required: a certificate
    says what it proves), parsed as plant and controller files are."""
    from .io import controller_from_dict, plant_from_dict

    for key in ("plant", "controller"):
        if not isinstance(data.get(key), dict):
            # pragma: no mutate block (an error message)
            raise InputError(src, key, "missing: a certificate names the plant and the "
                             "controller it proves (write it with verify --certificate-out)")
    plant = plant_from_dict(data["plant"], f"{src}: plant")
    return {"plant": plant, "controller": controller_from_dict(data["controller"],
                                                               f"{src}: controller", plant)}


def _other_loop(cert: dict, plant: IntervalPlant, controller: Controller) -> str | None:
    """What differs between the loop a parsed certificate names and the one to check (the
    nearest doubles of the numbers as written; names are not compared), or None."""
    a, b = cert["plant"].as_doubles(), plant.as_doubles()
    if a.alpha != b.alpha:
        return f"it was made for alpha = {a.alpha:g}, not {b.alpha:g}"
    for name in ("A", "B"):
        x, y = getattr(a, name), getattr(b, name)
        if x.shape != y.shape or not (np.array_equal(x.lower, y.lower)
                                      and np.array_equal(x.upper, y.upper)):
            return f"it was made for another plant ({name} differs)"
    if a.C.shape != b.C.shape or not np.array_equal(a.C, b.C):
        return "it was made for another plant (C differs)"
    k, g = cert["controller"].as_doubles().matrix(), controller.as_doubles().matrix()
    if k.shape != g.shape or not np.array_equal(k, g):
        return "it was made for another controller"
    return None


def _parse_x(Xd: Any, src: str, key: str) -> np.ndarray:
    """X from its file object; it must be exactly Hermitian (real part symmetric, imaginary
    part antisymmetric): a non-Hermitian X proves nothing, so the file is malformed."""
    if not isinstance(Xd, dict) or "real" not in Xd:
        # pragma: no mutate block (an error message)
        raise InputError(src, key, "expected an object with 'real' (and 'imag')")
    XR = _matrix(Xd["real"], src, key + ".real")
    if XR.shape[0] != XR.shape[1]:
        raise InputError(src, key + ".real", f"must be square, got {XR.shape}")  # pragma: no mutate
    if np.any(XR != XR.T):
        # pragma: no mutate block (an error message)
        raise InputError(src, key + ".real", "must be exactly symmetric (X is Hermitian)")
    if Xd.get("imag") is not None:
        XI = _matrix(Xd["imag"], src, key + ".imag", XR.shape[0])
        if np.any(XI != -XI.T):
            # pragma: no mutate block (an error message)
            raise InputError(src, key + ".imag", "must be exactly antisymmetric (X is "
                             "Hermitian)")
        return XR + 1j * XI
    return XR


def _leaf_count(tree: dict) -> int:
    """The number of leaves of a parsed partition tree (iterative)."""
    count, stack = 0, [tree]
    while stack:
        node = stack.pop()
        if "entry" in node:
            stack.extend((node["low"], node["high"]))
        else:
            count += 1
    return count


def _parse_tree(node: Any, src: str, key: str, depth: int, leaf: str = "X") -> dict:
    if depth > 200:
        raise InputError(src, key, "partition tree is deeper than 200 levels")  # pragma: no mutate
    if not isinstance(node, dict):
        raise InputError(src, key, f"expected a leaf {{{leaf}}} or a split "  # pragma: no mutate
                         "{entry, at, low, high}")  # pragma: no mutate
    if leaf == "X" and "X" in node:
        return {"X": _parse_x(node["X"], src, key + ".X")}
    if leaf == "zero_exclusion" and "zero_exclusion" in node:
        n = node["zero_exclusion"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            # pragma: no mutate block (an error message)
            raise InputError(src, key + ".zero_exclusion", "expected an integer >= 0 "
                             "(frequency intervals; informative)")
        return {"zero_exclusion": n}
    if "entry" not in node:
        # pragma: no mutate block (the error message, and ``other`` only words it)
        other = next((k for k in ("X", "zero_exclusion") if k in node and k != leaf), None)
        raise InputError(src, key, f"expected a leaf {{{leaf}}} or a split {{entry, at, low, "
                         "high}" + (f" (a {{{other}}} leaf belongs to another kind)"
                                    if other else ""))
    entry, at = node.get("entry"), node.get("at")
    if isinstance(entry, bool) or not isinstance(entry, int) or entry < 0:
        raise InputError(src, key + ".entry", "expected an integer >= 0")  # pragma: no mutate
    if isinstance(at, bool) or not isinstance(at, int | float) or not np.isfinite(at):
        raise InputError(src, key + ".at", "expected a finite number")  # pragma: no mutate
    return {"entry": entry, "at": float(at),
            "low": _parse_tree(node.get("low"), src, key + ".low", depth + 1, leaf),
            "high": _parse_tree(node.get("high"), src, key + ".high", depth + 1, leaf)}


def _check_tree(root: IntervalPlant, controller: Controller, node: dict, decay: float,
                sub: IntervalPlant) -> tuple[int, int, float]:
    """(leaves, failed leaves, largest shift) of a partition tree on the exact sub-box."""
    if "X" in node or "zero_exclusion" in node:
        if "zero_exclusion" in node:
            return 1, 0 if _check_zero(sub, controller, decay) else 1, 0.0
        r = _check_vertices(sub, controller, node["X"], CHECK_VERTEX_LIMIT, decay)
        return 1, 0 if r.holds else 1, r.bound
    entries = [("A", i, j) for i, j in root.A.uncertain_indices] + \
        [("B", i, j) for i, j in root.B.uncertain_indices]
    if node["entry"] >= len(entries):
        return 1, 1, np.inf
    which, i, j = entries[node["entry"]]
    try:
        low, high = sub.split(which, int(i), int(j), node["at"])
    except ValueError:
        return 1, 1, np.inf  # a cut outside the box does not cover it
    a = _check_tree(root, controller, node["low"], decay, low)
    b = _check_tree(root, controller, node["high"], decay, high)
    return a[0] + b[0], a[1] + b[1], max(a[2], b[2])


def check(plant: IntervalPlant, controller: Controller, cert: dict,
          vertex_limit: int = CHECK_VERTEX_LIMIT) -> RigorousCheck:
    """Re-prove a parsed certificate for this plant and controller (no solver).

    The claim checked is robust stability of this plant's box (exactly as written) with
    this controller at this plant's α.  A parsed file names the plant and controller it was
    made for (:func:`parse` requires them); for another box, controller or α it does not
    hold, whatever its proof data.  InputError for a certificate that cannot apply: a region outside
    0 <= δ < (2 − α)π/2, a complex X for α >= 1, a loop too large for double precision.
    """
    from . import validate

    controller.check_fits(plant)
    validate.loop_magnitude(plant, controller)
    if "plant" in cert:  # a parsed file names its loop: it proves that loop, no other
        other = _other_loop(cert, plant, controller)
        if other is not None:
            return RigorousCheck(False, np.inf, 0, 0, other)
    delta, decay = cert.get("region", (0.0, 0.0))
    try:
        plant = plant.with_stability_margin(delta)
    except ValueError as exc:
        raise InputError("certificate", "region.stability_margin",  # pragma: no mutate
                         str(exc).removeprefix("stability_margin ")) from None  # pragma: no mutate
    for X in _matrices(cert):
        if plant.alpha >= 1 and np.iscomplexobj(X) and np.any(np.imag(X) != 0):
            # pragma: no mutate block (an error message)
            raise InputError("certificate", "X.imag", "must be absent or zero for alpha >= 1 "
                             "(Lemma 3 needs a real symmetric X)")
    if cert["kind"] in TREE_KINDS:
        if cert["kind"] == "zero-exclusion":
            from .exact import classify_plant_member

            st, _, _ = classify_plant_member(plant, plant.A.lower, plant.B.lower, controller,
                                             decay)
            if st.status != "stable":  # zero exclusion needs one member proved stable
                return RigorousCheck(False, np.inf, 1, 1, "the member at the lower bounds is "
                                     f"not proved stable ({st.status})")  # pragma: no mutate
        leaves, failed, bound = _check_tree(plant, controller, cert["tree"], decay, plant)
        return RigorousCheck(failed == 0, bound, failed, leaves,
                             "" if failed == 0 else f"{failed} of {leaves} sub-boxes not proved")
    if cert["kind"] == "mu-scaling":
        from .mu import check_scalings

        ok, why = check_scalings(plant, controller, cert["intervals"], decay)
        n = len(cert["intervals"])
        return RigorousCheck(ok, 0.0, 0 if ok else 1, n, why)
    if cert["kind"] == "norm-bound-lmi":
        X = _fit_x(plant, controller, cert["X"])
        if X is None:
            return _wrong_size(plant, controller, cert["X"])
        return rigorous_norm_bound_check(plant, controller, X, cert["multiplier"], plant.alpha,
                                         decay)
    return _check_vertices(plant, controller, cert["X"], vertex_limit, decay)


def _matrices(cert: dict):
    """Every X of a parsed certificate (the leaves of a tree too)."""
    if "X" in cert and cert["X"] is not None:
        yield cert["X"]
    stack = [cert["tree"]] if cert.get("tree") is not None else []
    while stack:
        node = stack.pop()
        if "X" in node:
            yield node["X"]
        elif "entry" in node:
            stack.extend((node["low"], node["high"]))


def _check_zero(sub: IntervalPlant, controller: Controller, decay: float) -> bool:
    """Zero exclusion on one sub-box (no member has an eigenvalue on the boundary)."""
    from .defaults import ZERO_EXCLUSION_VERTEX_LIMIT
    from .valueset import zero_exclusion

    if sub.vertex_count > ZERO_EXCLUSION_VERTEX_LIMIT:
        # pragma: no mutate block (an error message)
        raise InputError("certificate", "tree", f"zero exclusion on 2^{sub.uncertain_entries} "
                         f"vertices is more than the limit {ZERO_EXCLUSION_VERTEX_LIMIT}")
    return zero_exclusion(sub, controller, decay).holds


def _fit_x(plant, controller, X):
    N = plant.n + controller.order
    if X.shape != (N, N):
        return None
    if not (np.iscomplexobj(X) or plant.alpha >= 1):
        X = X.astype(complex)  # Lemma 2 with a real X: imaginary part 0
    return X


def _wrong_size(plant, controller, X) -> RigorousCheck:
    N = plant.n + controller.order
    return RigorousCheck(False, np.inf, 0, 0, f"X is {X.shape[0]} x {X.shape[1]}, the closed "
                         f"loop is {N} x {N}")  # pragma: no mutate


def _check_vertices(plant: IntervalPlant, controller: Controller, X: np.ndarray,
                    vertex_limit: int, decay: float = 0.0) -> RigorousCheck:
    """The rigorous vertex check of one X on all vertices of the box, in chunks."""
    from .certificates import VertexSource, rigorous_source_check

    Xf = _fit_x(plant, controller, X)
    if Xf is None:
        return _wrong_size(plant, controller, X)
    if plant.vertex_count > vertex_limit:
        # pragma: no mutate block (an error message)
        raise InputError("certificate", "kind", f"vertex-lmi on 2^{plant.uncertain_entries} "
                         f"vertices is more than the limit {vertex_limit}")
    r = rigorous_source_check(VertexSource(plant, controller, decay), Xf, plant.alpha)
    if r.holds:
        return r
    return RigorousCheck(False, r.bound, r.failed, r.checked, r.note if r.note.startswith("X")
                         else f"{r.failed} of {r.checked} vertices not proved")  # pragma: no mutate
