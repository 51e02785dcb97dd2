"""JSON Schemas (draft 2020-12) of folmi's machine-readable outputs.

One schema per output, shipped as package data in ``folmi/schemas/<name>.json``:

============  ===================================================================
name          document
============  ===================================================================
analyze       ``folmi analyze PLANT --json OUT``
verify        ``folmi verify PLANT CONTROLLER --json OUT``
design        ``folmi design PLANT --order N --json OUT`` (top-level ``design``,
              ``controller``, ``verification``) or ``--orders ... --json OUT``
              (a ``designs`` list of such objects): either shape validates
simulate      ``folmi simulate PLANT CONTROLLER --csv CSV --json OUT``
margin        ``folmi margin PLANT CONTROLLER --json OUT``
reproduce     ``OUTDIR/results.json`` of ``folmi reproduce OUTDIR``
certificate   the certificate file of ``folmi verify ... --certificate-out FILE``
sweep         the run summary of ``folmi sweep PLANT... --out FILE --json OUT``
realize       the realisation file of ``folmi realize PLANT CONTROLLER -o FILE``
============  ===================================================================

The schemas are strict about the keys that the documentation promises (their presence
and their types) and permissive about others (``additionalProperties`` is never false),
so that a new key in a later version does not break a consumer.  Numbers that are not
finite are written as ``null`` by folmi (:func:`folmi.io.to_jsonable`).

The JSON files are generated from this module (:func:`build_schema`); a test checks that
the shipped files are what it builds.  Regenerate them with ``python -m folmi.schema``.
"""

from __future__ import annotations

import copy
import json
import math
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

__all__ = ["COMMANDS", "json_schema", "build_schema"]

#: The documents that have a schema (the names accepted by :func:`json_schema`).
COMMANDS = ("analyze", "verify", "design", "simulate", "margin", "reproduce", "certificate",
            "sweep", "realize")

DIALECT = "https://json-schema.org/draft/2020-12/schema"

_NO_JSON = ("check-certificate writes no JSON (its answer is its exit code); the certificate "
            "file it reads has the schema 'certificate'")
_NOT_JSON = {"check-certificate": _NO_JSON, "check_certificate": _NO_JSON,
             "plot": "plot writes figures, not JSON"}


def json_schema(command: str) -> dict:
    """The JSON Schema (draft 2020-12) of a command's JSON output, as a new dict.

    Parameters
    ----------
    command : str
        One of :data:`COMMANDS`: ``"analyze"``, ``"verify"``, ``"design"``,
        ``"simulate"``, ``"margin"``, ``"reproduce"`` (its ``results.json``),
        ``"certificate"`` (the file of ``verify --certificate-out``), ``"sweep"`` (the
        summary of ``sweep --json``) or ``"realize"`` (the file of ``realize -o``).

    Returns
    -------
    dict
        The schema, read from the package data ``folmi/schemas/<command>.json``; a fresh
        copy on each call, free to modify.

    Raises
    ------
    TypeError
        ``command`` is not a string.
    ValueError
        ``command`` is not one of :data:`COMMANDS` (the message names them).

    Examples
    --------
    >>> import folmi
    >>> schema = folmi.json_schema("verify")
    >>> schema["$schema"]
    'https://json-schema.org/draft/2020-12/schema'
    >>> schema["required"]
    ['folmi_version', 'plant', 'controller', 'verification']
    >>> sorted(schema["$defs"]["verification"]["properties"]["verdict"]["enum"])
    ['certified', 'inconclusive', 'violated']

    Validating a result with the ``jsonschema`` package (``pip install jsonschema``):

    >>> import jsonschema  # doctest: +SKIP
    >>> jsonschema.Draft202012Validator(schema).validate(result)  # doctest: +SKIP
    """
    if not isinstance(command, str):
        raise TypeError(f"command must be a string, got {type(command).__name__}")
    if command not in COMMANDS:
        why = _NOT_JSON.get(command, f"no JSON schema for {command!r}")
        raise ValueError(f"{why}; valid names: {', '.join(COMMANDS)}")
    return copy.deepcopy(_load(command))


@cache
def _load(command: str) -> dict:
    text = resources.files(__package__).joinpath("schemas", f"{command}.json").read_text(
        encoding="utf-8")
    return json.loads(text)


# ------------------------------------------------------------------ building the schemas

def _obj(required: dict[str, Any], optional: dict[str, Any] | None = None,
         description: str = "") -> dict:
    """An object with these required and optional properties; other keys allowed."""
    out: dict[str, Any] = {"type": "object"}
    if description:
        out["description"] = description
    out["required"] = list(required)
    out["properties"] = {**required, **(optional or {})}
    out["additionalProperties"] = True
    return out


def _ref(name: str) -> dict:
    return {"$ref": f"#/$defs/{name}"}


def _nullable(schema: dict, why: str = "") -> dict:
    out: dict[str, Any] = {"anyOf": [schema, {"type": "null"}]}
    if why:
        out["description"] = why
    return out


def _str(description: str = "", **extra: Any) -> dict:
    return {"type": "string", **({"description": description} if description else {}),
            **extra}


def _num(description: str = "", **extra: Any) -> dict:
    return {"type": "number", **({"description": description} if description else {}),
            **extra}


def _int(description: str = "", minimum: int = 0, **extra: Any) -> dict:
    return {"type": "integer", "minimum": minimum,
            **({"description": description} if description else {}), **extra}


_MARGIN = {"type": "number", "minimum": -math.pi, "maximum": math.pi,
           "description": "Matignon margin min |arg λ| − απ/2 in radians (> 0: stable)"}
_NULL_MARGIN = {"type": ["number", "null"], "minimum": -math.pi, "maximum": math.pi}
_SECONDS = {"type": "number", "minimum": 0, "description": "wall-clock seconds"}
VERDICTS = ("certified", "violated", "inconclusive")
CERTIFICATE_KINDS = ("vertex-lmi", "norm-bound-lmi", "partition-lmi", "zero-exclusion",
                     "mu-scaling", "none")
DESIGN_STATUS = ("feasible", "infeasible", "solver_error")
SWEEP_TASKS = ("design", "verify", "margin")  # as folmi.sweep.TASKS (not imported: light)
SWEEP_CLUSTERS = ("local", "scheduler", "client", "")
REALIZATION_METHODS = ("oustaloup", "oustaloup-refined", "matsuda", "grunwald-letnikov")


def _defs() -> dict[str, dict]:
    """The definitions shared by the schemas (each schema carries the ones it uses)."""
    matrix = {"type": "array", "description": "a real matrix as a list of rows ([] or [[]] "
              "when it has no rows or no columns)",
              "items": {"type": "array", "items": {"type": "number"}}}
    complex_ = {"type": "array", "description": "a complex number [re, im]",
                "prefixItems": [{"type": "number"}, {"type": "number"}],
                "minItems": 2, "maxItems": 2}
    d: dict[str, dict] = {"matrix": matrix, "complex": complex_}
    d["plant_summary"] = _obj({
        "name": _str("the plant's name"),
        "alpha": _num("fractional order α", exclusiveMinimum=0, exclusiveMaximum=2),
        "n": _int("states", 1), "l": _int("inputs", 1), "m": _int("outputs", 1),
        "uncertain_entries": _int("k: entries of A and B with a positive radius"),
    }, description="the plant: name, α and sizes (IntervalPlant.summary())")
    d["interval_matrix"] = _obj({"lower": _ref("matrix"), "upper": _ref("matrix")})
    d["plant_file"] = _obj({
        "name": _str(), "alpha": _num(exclusiveMinimum=0, exclusiveMaximum=2),
        "A": _ref("interval_matrix"), "B": _ref("interval_matrix"), "C": _ref("matrix"),
    }, description="the plant-file structure (IntervalPlant.to_dict())")
    d["controller"] = _obj({
        "order": _int("n_c"), "A_C": _ref("matrix"), "B_C": _ref("matrix"),
        "C_C": _ref("matrix"), "D_C": _ref("matrix"),
    }, description="the controller-file structure (Controller.to_dict())")
    d["certificate"] = _obj({
        "kind": {"enum": list(CERTIFICATE_KINDS)},
        "holds": {"type": "boolean"},
        "max_eig": _nullable(_num(), "largest eigenvalue of the inequality (< 0 holds); "
                                     "null when no certificate was computed"),
        "rigorous": {"type": "boolean",
                     "description": "proved with every rounding error bounded"},
        "bound": _nullable(_num(minimum=0), "largest shift of the rigorous definiteness "
                                            "proofs"),
    }, {
        "min_eig_P": _nullable(_num()), "solver": _nullable(_str()),
        "status": _nullable(_str()), "iterations": _int(), "active_vertices": _int(),
        "seconds": _SECONDS, "note": _str(), "solvers_tried": {"type": "array",
                                                               "items": {"type": "string"}},
        "leaves": _int("partition-lmi, zero-exclusion: certified sub-boxes"),
        "covered": _num("partition-lmi: volume fraction of the box covered", minimum=0,
                        maximum=1),
    }, description="the sufficient certificate tried by verify")
    d["counterexample"] = _obj({
        "A": _ref("matrix"), "B": _ref("matrix"),
        "eigenvalues": {"type": "array", "items": _ref("complex"),
                        "description": "closed-loop eigenvalues of the member"},
        "margin": _MARGIN,
    }, {
        "member": _str("which member: nominal, vertex I or sample I"),
        "exact": {"enum": ["unstable", "boundary"],
                  "description": "what exact arithmetic proved"},
        "critical_eigenvalue": _nullable(_ref("complex")),
        "decimal": _ref("exact_member"),
    }, description="a member of the box proved unstable (inside the box exactly)")
    d["verification"] = _obj({
        "verdict": {"enum": list(VERDICTS)},
        "nominal_margin": _MARGIN,
        "worst_vertex_margin": {**_NULL_MARGIN, "description": "null when the vertices were "
                                "not enumerated (see vertex_limit)"},
        "vertices_checked": _int(),
        "worst_sample_margin": {**_NULL_MARGIN, "description": "null when no random "
                                "member was checked"},
        "samples_checked": _int(),
        "seed": {"type": ["integer", "null"], "minimum": 0},
        "certificate": _ref("certificate"),
        "counterexample": _nullable(_ref("counterexample")),
        "reason": _nullable(_str(), "why the verdict is inconclusive: \"marginal\", \"no "
                                    "certificate\", \"budget\" or \"not requested\""),
    }, {
        "vertex_count": _int("2^k"),
        "worst_member": _str(), "worst_margin": _NULL_MARGIN,
        "marginal_member": _nullable({"type": "object"}),
        "seconds": _SECONDS,
    }, description="the outcome of folmi.verify (Verification.to_dict())")
    # what the exit code rests on: a verdict comes with its evidence
    d["verification_checked"] = {"allOf": [_ref("verification"), {
        "if": {"properties": {"verdict": {"const": "certified"}}},
        "then": {"properties": {"certificate": {
            "properties": {"holds": {"const": True},
                           "kind": {"enum": list(CERTIFICATE_KINDS[:5])}}}}},
    }, {
        "if": {"properties": {"verdict": {"const": "violated"}}},
        "then": {"properties": {"counterexample": _ref("counterexample")}},
    }, {
        "if": {"properties": {"verdict": {"const": "inconclusive"}}},
        "then": {"properties": {"reason": _str(), "counterexample": {"type": "null"}}},
    }], "description": "a verification whose verdict comes with its evidence: certified "
                       "with a certificate that holds, violated with a counterexample, "
                       "inconclusive with a reason"}
    d["design"] = _obj({
        "method": _str("the synthesis method"), "order": _int("n_c"),
        "solver": _str("the CVXPY solver"),
        "status": {"enum": list(DESIGN_STATUS),
                   "description": "decided by the numpy re-check, not by the solver"},
        "lmi_residual": _nullable(_num(), "largest eigenvalue of the LMI at the solver's "
                                          "point (numpy; < 0: the LMI holds)"),
        "recovery_residual": _nullable(_num(minimum=0), "0 when the recovered controller "
                                                        "is the one the LMI certified"),
        "seconds": _SECONDS,
    }, {
        "solver_status": _str(), "min_eig_P": _nullable(_num()), "margin": _num(),
        "normalisation": _str(), "objective": _str("the LMI's objective"),
        "objective_result": _obj({"name": {"enum": ["decay", "margin", "gain"]},
                                  "value": _num()},
                                 description="--objective decay|margin|gain: the best value "
                                             "reached (σ, certified ρ, or ‖K‖₂)"),
        "seconds_compile": _SECONDS,
        "seconds_solve": _SECONDS, "warnings": {"type": "array", "items": {"type": "string"}},
        "attempts": {"type": "array", "items": {"type": "object"}},
        "alpha_design": _num(), "stability_margin": _num(minimum=0),
        "gain_norm": _num(minimum=0), "gain_bound": _num(), "selected_method": _str(),
    }, description="the synthesis facts (DesignResult.design_dict())")
    d["design_result"] = _obj({
        "design": _ref("design"),
        "controller": _nullable(_ref("controller"), "null: no controller (exit 4)"),
        "verification": _nullable(_ref("verification_checked"),
                                  "null when no controller was produced"),
    }, description="one design: DesignResult.to_dict()")
    d["exact_member"] = _obj({"A": _ref("decimal_matrix"), "B": _ref("decimal_matrix")},
                             description="the member proved unstable, exactly: decimal "
                                         "strings (or p/q) inside the box as written")
    d["decimal_matrix"] = {"type": "array", "items": {"type": "array", "items": {
        "type": "string", "pattern": r"^-?[0-9]+(\.[0-9]+)?(/[0-9]+)?$"}},
        "description": "a matrix of exact rationals as strings"}
    d["critical_member"] = _obj({
        "scale": _num("ρ of the member", minimum=0), "A": _ref("matrix"), "B": _ref("matrix"),
        "delta": {"type": "array", "items": _num(minimum=-1, maximum=1),
                  "description": "normalised position δ in [−1, 1]^k"},
        "eigenvalue": _ref("complex"),
    }, {"exact": _str("\"unstable\" or \"boundary\": proved in exact arithmetic"),
        "decimal": _ref("exact_member")},
        description="the destabilising member at the upper bound")
    d["margin"] = _obj({
        "lower": _num("largest certified box scale ρ", minimum=0),
        "upper": _nullable(_num(minimum=0), "smallest scale ρ with a member proved "
                                            "unstable; null: none found up to ρ = 1000"),
        "tolerance": _num(exclusiveMinimum=0, exclusiveMaximum=1),
        "critical_member": _nullable(_ref("critical_member")),
        "nodes": _int("sub-boxes examined by branch and bound"),
        "seconds": _SECONDS,
    }, {
        "verdict": {"enum": list(VERDICTS),
                    "description": "for the given box: certified when lower >= 1, violated "
                                   "when upper <= 1"},
        "common_p": _num(minimum=0), "gap": _nullable(_num()), "partition_leaves": _int(),
        "lower_certificate": {"enum": ["vertex-lmi", "zero-exclusion", "partition-lmi",
                                       "mu-scaling", "none"],
                              "description": "what proves lower"},
        "reason": {"enum": ["tolerance", "budget", "no upper bound", "certain", "mu bound", ""],
                   "description": "what ended the search: the bracket met the tolerance, "
                                  "the time budget ran out, no unstable member up to "
                                  "ρ = 1000, a certain plant, or (method mu) the lower "
                                  "bound reached the D-G bound of mu and no member was "
                                  "found closer"},
    }, description="the robust stability margin (RobustMargin.to_dict())")
    d["lyapunov"] = _obj({"real": _ref("matrix"),
                          "imag": _nullable(_ref("matrix"), "null for a real X")},
                         description="the Lyapunov matrix X = real + i imag")
    d["tree"] = {"description": "a partition leaf ({X} for partition-lmi, {zero_exclusion: "
                                "frequency intervals} for zero-exclusion) or a split "
                                "{entry, at, low, high}",
                 "oneOf": [_obj({"X": _ref("lyapunov")}),
                           _obj({"zero_exclusion": _int("frequency intervals (informative)")}),
                           _obj({"entry": _int(), "at": _num(), "low": _ref("tree"),
                                 "high": _ref("tree")})]}
    d["band"] = {"type": "array", "description": "a frequency band [ω_b, ω_h] in rad per "
                                                 "time unit, 0 < ω_b < ω_h",
                 "prefixItems": [_num(exclusiveMinimum=0), _num(exclusiveMinimum=0)],
                 "minItems": 2, "maxItems": 2}
    d["approximation_error"] = _obj({
        "band": _ref("band"),
        "max_gain_error_db": _nullable(_num(minimum=0), "max |20 log10 |K_r/K|| in dB; "
                                                        "null: not finite"),
        "max_phase_error_deg": _nullable(_num(minimum=0, maximum=180),
                                         "max |arg(K_r/K)| in degrees; null: not finite"),
        "max_relative_error": _nullable(_num(minimum=0), "max ‖K_r − K‖₂ / ‖K‖₂; null: not "
                                                         "finite"),
        "points": _int("log-spaced frequencies of the band", 1),
    }, description="worst error of a realisation over a band (ApproximationError.to_dict())")
    return d


_ENVELOPE = {"folmi_version": _str("the folmi version that wrote the file"),
             "plant": _ref("plant_summary")}


def _top(name: str, title: str, body: dict, defs: dict[str, dict]) -> dict:
    """A schema document with the $defs its body needs (found by following $ref)."""
    used: set[str] = set()

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            ref = node.get("$ref", "")
            if ref.startswith("#/$defs/") and ref[8:] not in used:
                used.add(ref[8:])
                walk(defs[ref[8:]])
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(body)
    return {"$schema": DIALECT, "$id": f"urn:folmi:schema:{name}", "title": title, **body,
            "$defs": {k: defs[k] for k in sorted(used)}}


def build_schema(command: str) -> dict:
    """Build the schema of ``command`` from its definitions (what the shipped file holds).

    Parameters
    ----------
    command : str
        One of :data:`COMMANDS`.

    Returns
    -------
    dict
        The schema; :func:`json_schema` returns the same content, read from the package.

    Raises
    ------
    ValueError
        ``command`` is not one of :data:`COMMANDS`.

    Examples
    --------
    >>> from folmi.schema import build_schema, json_schema
    >>> build_schema("margin") == json_schema("margin")
    True
    """
    defs = _defs()
    if command == "analyze":
        body = _obj({**_ENVELOPE, "verification": _ref("verification_checked")},
                    description="folmi analyze --json: open-loop robust stability")
        return _top(command, "folmi analyze --json", body, defs)
    if command == "verify":
        body = _obj({**_ENVELOPE, "controller": _ref("controller"),
                     "verification": _ref("verification_checked")},
                    description="folmi verify --json: robust stability of the closed loop")
        return _top(command, "folmi verify --json", body, defs)
    if command == "design":
        single = _obj({**_ENVELOPE, "design": _ref("design")},
                      {"controller": _nullable(_ref("controller"), "absent when no controller "
                                                                   "was produced (exit 4)"),
                       "verification": _nullable(_ref("verification_checked"),
                                                 "absent when no controller was produced")},
                      description="design --order N: one design at the top level")
        single["not"] = {"required": ["designs"], "description": "not both shapes"}
        several = _obj({**_ENVELOPE, "designs": {"type": "array", "minItems": 1,
                                                 "items": _ref("design_result")}},
                       description="design --orders: one entry per order, in the order given")
        several["not"] = {"required": ["design"], "description": "not both shapes"}
        body = {"description": "folmi design --json: --order gives top-level design, "
                               "controller and verification; --orders a designs list",
                "oneOf": [single, several]}
        return _top(command, "folmi design --json", body, defs)
    if command == "simulate":
        vec = {"type": "array", "items": {"type": ["number", "null"]}}
        sim = _obj({
            "member": _str("nominal, vertex I, sample (seed S) or worst: ..."),
            "A": _ref("matrix"), "B": _ref("matrix"),
            "closed_loop_eigenvalues": {"type": "array", "items": _ref("complex")},
            "margin": _MARGIN, "method": _str("the integration method used"),
            "t_final": _num(exclusiveMinimum=0), "steps": _int(minimum=1),
            "x0": vec, "dx0": _nullable(vec),
            "columns": {"type": "array", "items": {"type": "string"}},
            "csv": _nullable(_str("the CSV file written"), "null without --csv"),
            "final_state": {**vec, "description": "x(T); null entries: not finite"},
            "max_abs_state": vec,
        }, {"ml_route": _nullable(_str())}, description="the simulated member and run")
        body = _obj({**_ENVELOPE, "controller": _ref("controller"), "simulation": sim},
                    {"realization": {"type": "object",
                                     "description": "--controller-realization: the "
                                                    "realisation and its deviations"}},
                    description="folmi simulate --json: summary of the time response")
        return _top(command, "folmi simulate --json", body, defs)
    if command == "margin":
        body = _obj({**_ENVELOPE, "controller": _ref("controller"), "margin": _ref("margin"),
                     "verification": _ref("verification")},
                    description="folmi margin --json (verification.verdict is the margin's "
                                "verdict for the given box)")
        return _top(command, "folmi margin --json", body, defs)
    if command == "reproduce":
        return _top(command, "folmi reproduce: results.json", _reproduce_body(), defs)
    if command == "certificate":
        return _top(command, "folmi certificate file", _certificate_body(), defs)
    if command == "sweep":
        return _top(command, "folmi sweep --json", _sweep_body(), defs)
    if command == "realize":
        return _top(command, "folmi realize -o", _realize_body(), defs)
    raise ValueError(f"no JSON schema for {command!r}; valid names: {', '.join(COMMANDS)}")


def _reproduce_body() -> dict:
    verdict = {"enum": [*VERDICTS, "error", "no controller"]}
    design_error = _obj({"method": _str(), "order": _int(), "status": {"const": "error"},
                         "error": _str()}, description="a method that raised")
    entry = _obj({
        "key": _str("e.g. ex1/table/nc2"), "order": _int(), "verdict": verdict,
        "file": _str("its JSON under json/"),
        "design": {"anyOf": [{"type": "null"}, _ref("design"), design_error]},
        "controller": _nullable(_ref("controller")),
        "verification": _nullable(_ref("verification_checked")),
    }, {"error": _str()})
    plant = {"allOf": [_ref("plant_summary"), _obj({"file": _str("the plant file")})]}
    example = _obj({
        "number": _int(minimum=1), "theorem": _int(minimum=1), "plant": plant,
        "open_loop": _obj({"verification": _ref("verification_checked"), "file": _str()}),
        "table": {"type": "array", "items": entry,
                  "description": "the published controllers"},
        "paper": {"type": "array", "items": entry,
                  "description": "folmi's designs with the paper's method"},
        "figures": {"type": "array", "items": _obj({"file": _str(), "caption": _str()},
                                                    {"alt": _str()})},
        "errata": {"type": "array", "items": {"type": "string"}},
    }, {"best": {"type": "array", "items": entry,
                 "description": "folmi's best designs (absent with --best-method none)"}})
    return _obj({
        "folmi_version": _str(), "paper": _str("the paper reproduced"),
        "settings": _obj({"samples": _int(), "seed": _int(), "solver": _str(),
                          "vertex_limit": _int(minimum=1)}),
        "verdicts": {"type": "object", "additionalProperties": verdict,
                     "description": "key (e.g. ex1/table/nc2) -> verdict"},
        "examples": {"type": "array", "items": example, "minItems": 1},
    }, {"python": _str(), "seconds": _SECONDS},
        description="results.json of folmi reproduce OUTDIR (the per-run files under json/ "
                    "follow the analyze, verify and design schemas)")


def _certificate_body() -> dict:
    body = _obj({
        "format": {"const": "folmi-certificate/1"},
        "folmi_version": _str(),
        "kind": {"enum": list(CERTIFICATE_KINDS[:5])},
        "alpha": _num("the α it was made for", exclusiveMinimum=0, exclusiveMaximum=2),
        "covers": {"type": "object", "description": "{vertices: all, count: 2^k}, the whole "
                                                     "box, or the partition"},
        "plant": _ref("plant_file"), "controller": _ref("controller"),
        "bounds": _obj({"rigorous": {"type": "boolean"}},
                       {"shift": _nullable(_num(minimum=0)), "max_eig": _nullable(_num()),
                        "min_eig_X": _nullable(_num())}),
    }, {"solver": _nullable(_str()), "X": _ref("lyapunov"),
        "multiplier": _nullable({"type": "array", "items": _num()}),
        "tree": _ref("tree"),
        "intervals": {"type": "array", "minItems": 1, "items": _obj({
            "omega": {"type": "array", "items": _num(minimum=0), "minItems": 2, "maxItems": 2,
                      "description": "[lo, hi] on the boundary ray λ = ω e^{iαπ/2}"},
            "d": {"type": "array", "items": _num(minimum=0), "description": "D = diag(d)"},
            "g": {"type": "array", "items": _num(), "description": "G = diag(g)"},
        }, {"lambda": _nullable(_num(exclusiveMinimum=0), "the S-procedure multiplier")}),
            "description": "mu-scaling: D-G scalings per frequency interval, covering [0, R]"}},
        description="a certificate file (verify --certificate-out); folmi check-certificate "
                    "re-proves it")
    body["allOf"] = [
        {"if": {"properties": {"kind": {"enum": ["partition-lmi", "zero-exclusion"]}}},
         "then": {"required": ["tree"]},
         "else": {"if": {"properties": {"kind": {"const": "mu-scaling"}}},
                  "then": {"required": ["intervals"]}, "else": {"required": ["X"]}}},
        {"if": {"properties": {"kind": {"const": "norm-bound-lmi"}}},
         "then": {"required": ["multiplier"],
                  "properties": {"multiplier": {"type": "array", "minItems": 1}}}},
    ]
    return body


def _sweep_body() -> dict:
    count = _int()
    body = _obj({
        "folmi_version": _str(),
        "task": {"enum": list(SWEEP_TASKS)},
        "out": _str("the results file (--out), .csv or .parquet"),
        "plants": {"type": "array", "items": _str(), "minItems": 1,
                   "description": "the plant files as given, in the order given"},
        "orders": {"type": "array", "items": _int(), "minItems": 1,
                   "description": "the controller orders of the grid, sorted (verify, "
                                  "margin: the controller's order)"},
        "scale": {"type": "array", "items": _num(minimum=0), "minItems": 1,
                  "description": "the uncertainty scalings ρ of the grid, sorted"},
        "alpha": {"type": "array", "items": _num(exclusiveMinimum=0, exclusiveMaximum=2),
                  "minItems": 1, "description": "the α values of the grid, sorted"},
        "methods": {"type": "array", "items": _str(minLength=1),
                    "description": "the synthesis methods (design); [] for verify and margin"},
        "samples": _int("random members checked per task"),
        "seed": _int("seed of the random members"),
        "vertex_limit": _int(minimum=1),
        "verdicts": {"type": "object", "additionalProperties": count,
                     "description": "verdict (certified, violated, inconclusive, none, "
                                    "error) -> number of rows"},
        "tasks": _int("grid points", 1),
        "ran": _int("tasks run now"),
        "kept": _int("rows kept from --out by --resume"),
        "errors": _int("rows with verdict error (exit 5 when > 0)"),
        "workers": _int("Dask workers; 0 when nothing ran"),
        "scheduler": _str("the scheduler's address; \"\" when nothing ran"),
        "cluster": {"enum": list(SWEEP_CLUSTERS),
                    "description": "local (a LocalCluster of folmi's), scheduler (--scheduler), "
                                   "client (the API's client=); \"\" when nothing ran"},
        "seconds": _SECONDS,
    }, description="folmi sweep --json: a summary of the run (the rows are in --out)")
    body["allOf"] = [{
        "if": {"properties": {"task": {"const": "design"}}},
        "then": {"properties": {"methods": {"minItems": 1}}},
        "else": {"properties": {"methods": {"maxItems": 0}}},
    }]
    return body


def _realize_body() -> dict:
    gl = REALIZATION_METHODS[-1]
    pos = _num(exclusiveMinimum=0)
    system = _obj({"A": _ref("matrix"), "B": _ref("matrix"), "C": _ref("matrix"),
                   "D": _ref("matrix"), "dt": _num("0: continuous time", minimum=0)},
                  description="the integer-order state space ξ' = A ξ + B y, u = C ξ + D y")
    state_map = _obj({"C": _ref("matrix"), "D": _ref("matrix")},
                     description="x_c ≈ C ξ + D y: the fractional controller state")
    root = {"type": "array", "items": {"anyOf": [{"type": "number"}, _ref("complex")]}}
    integrator = _obj({"zeros": root, "poles": root, "gain": _num(),
                       "integrators": _int("exact integrators s^-q", 0, maximum=1)},
                      {"A": _ref("matrix"), "B": _ref("matrix"), "C": _ref("matrix"),
                       "D": _num("a number, not a matrix (single input and output)")},
                      description="F(s) ≈ s^-α, the model of each fractional integrator")
    weights = {"type": "array", "items": _num(), "minItems": 2,
               "description": "w_0 .. w_L, w_j = (−1)^j C(α, j)"}
    nyquist = _obj({
        "members": _str("vertices, samples:N or nominal (samples:2000 instead of vertices "
                        "above 4096 vertices)", pattern="^(vertices|nominal|samples:[0-9]+)$"),
        "checked": _int("members checked, the nominal one included", 1),
        "unstable": _int("members whose realised loop is unstable"),
        "first_unstable": _nullable(_str(), "the first unstable member"),
    }, description="the realised loop checked by the Nyquist criterion (mixed orders)")
    body = _obj({
        "folmi_version": _str(),
        "kind": {"const": "folmi-realization"},
        "method": {"enum": list(REALIZATION_METHODS)},
        "alpha": _num("the controller's order α (the plant's)", exclusiveMinimum=0,
                      exclusiveMaximum=2),
        "controller": _ref("controller"),
        "band": _nullable(_ref("band"), "approximation band; null for grunwald-letnikov"),
        "order": _nullable(_int("N: 2N+1 poles per controller state"),
                           "null for grunwald-letnikov"),
        "dt": _nullable(pos, "sampling time; null for the continuous methods"),
        "memory_steps": _nullable(_int("L", 1), "null for the continuous methods"),
        "memory": _nullable(pos, "L dt; null for the continuous methods"),
        "states": _int("states of the realisation"),
        "system": _nullable(system, "null for grunwald-letnikov (rebuilt from the "
                                    "coefficients)"),
        "state_map": _nullable(state_map, "null for grunwald-letnikov"),
        "error": _nullable(_ref("approximation_error"), "K_r against K over the band"),
        "inner_error": _nullable(_ref("approximation_error"), "over the band shrunk by a "
                                 "decade at each end; null when it is under two decades wide, "
                                 "and for grunwald-letnikov"),
        "operator_error": _nullable(_ref("approximation_error"), "F against (jω)^-α over the "
                                                                 "band"),
        "coefficients": {"type": "object", "description": "{integrator} (continuous) or "
                                                          "{weights, dt, memory_steps, M, H} "
                                                          "(grunwald-letnikov)"},
        "plant": _obj({"name": _str(), "alpha": _num(exclusiveMinimum=0, exclusiveMaximum=2),
                       "n": _int(minimum=1), "l": _int(minimum=1), "m": _int(minimum=1)},
                      description="the plant: name, α and sizes (no uncertain_entries)"),
        "nyquist_check": _nullable(nyquist, "null with --check none and for "
                                            "grunwald-letnikov"),
    }, description="folmi realize -o FILE: a realisation of the fractional controller "
                   "(Realization.to_dict() with plant and nyquist_check); "
                   "folmi.load_realization reads it")
    body["allOf"] = [{
        "if": {"properties": {"method": {"const": gl}}},
        "then": {"properties": {
            "band": {"type": "null"}, "order": {"type": "null"}, "dt": pos,
            "memory_steps": _int(minimum=1), "memory": pos, "system": {"type": "null"},
            "state_map": {"type": "null"}, "inner_error": {"type": "null"},
            "nyquist_check": {"type": "null"},
            "coefficients": _obj({"weights": weights, "dt": pos, "memory_steps": _int(minimum=1)},
                                 {"M": _ref("matrix"), "H": _ref("matrix")},
                                 description="M = (I − dt^α A_C)^-1 and H = dt^α B_C when "
                                             "n_c > 0")}},
        "else": {"properties": {
            "band": _ref("band"), "order": _int(), "dt": {"type": "null"},
            "memory_steps": {"type": "null"}, "memory": {"type": "null"}, "system": system,
            "state_map": state_map, "error": _ref("approximation_error"),
            "operator_error": _ref("approximation_error"),
            "coefficients": _obj({"integrator": integrator})}},
    }]
    return body


def _write_all(folder: Path) -> list[Path]:
    """Write every schema to ``folder/<name>.json``; returns the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name in COMMANDS:
        path = folder / f"{name}.json"
        path.write_text(json.dumps(build_schema(name), indent=2, ensure_ascii=False) + "\n",
                        encoding="utf-8")
        out.append(path)
    return out


if __name__ == "__main__":  # python -m folmi.schema: regenerate the shipped files
    for p in _write_all(Path(__file__).resolve().parent / "schemas"):
        print(p)
