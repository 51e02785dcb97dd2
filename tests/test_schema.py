"""JSON Schemas of the CLI's outputs: real outputs validate, broken documents do not."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from conftest import EXAMPLES

import folmi
from folmi.cli import main
from folmi.interop import plant_from_arrays
from folmi.io import dump_plant_toml
from folmi.schema import COMMANDS, build_schema

ROOT = Path(__file__).resolve().parent.parent
EX1, EX2 = str(EXAMPLES / "paper-example-1.toml"), str(EXAMPLES / "paper-example-2.toml")
FAST = ["--samples", "100", "--quiet"]


def table(k: int, nc: int) -> str:
    return str(EXAMPLES / f"paper-table-{k}-nc{nc}.toml")


def validator(command: str) -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(folmi.json_schema(command),
                                           format_checker=jsonschema.FormatChecker())


def errors(command: str, doc: dict) -> list[str]:
    return [e.message for e in validator(command).iter_errors(doc)]


@pytest.fixture(scope="module")
def outputs(tmp_path_factory) -> dict[str, tuple[int, dict]]:
    """Each command run once in-process: name -> (exit code, JSON document)."""
    d = tmp_path_factory.mktemp("outputs")
    small = plant_from_arrays(0.75, *folmi.load_plant(EX1).nominal(),
                              folmi.load_plant(EX1).C, rel=0.02, name="small box")
    (d / "small.toml").write_text(dump_plant_toml(small))
    runs = {
        "analyze": ["analyze", EX1, *FAST],
        "verify-certified": ["verify", EX1, table(1, 1), *FAST,
                             "--certificate-out", str(d / "cert-vertex.json")],
        "verify-violated": ["verify", EX2, table(2, 1), *FAST],
        "verify-inconclusive": ["verify", EX1, table(1, 0), *FAST, "--vertex-limit", "1",
                                "--budget", "0"],  # no mu fallback: norm bound only
        "verify-norm-bound": ["verify", str(d / "small.toml"), table(1, 0), *FAST,
                              "--vertex-limit", "1", "--certificate-out",
                              str(d / "cert-norm-bound.json")],
        "design-order": ["design", EX1, "--order", "0", "--method", "paper", *FAST],
        "design-orders": ["design", EX1, "--orders", "0-1", "--method", "paper", *FAST],
        "margin": ["margin", EX2, table(2, 1), "--budget", "3", *FAST],
        # --gain-bound 3: the order-1 LMI is infeasible, order 0 gives a violated controller
        "design-none": ["design", EX2, "--order", "1", "--method", "paper",
                        "--gain-bound", "3", *FAST],
        "design-mixed-01": ["design", EX2, "--orders", "0,1", "--method", "paper",
                            "--gain-bound", "3", *FAST],
        "design-mixed-10": ["design", EX2, "--orders", "1,0", "--method", "paper",
                            "--gain-bound", "3", *FAST],
    }
    out: dict[str, tuple[int, dict]] = {}
    for name, argv in runs.items():
        path = d / f"{name}.json"
        code = main([*argv, "--json", str(path)])
        out[name] = (code, json.loads(path.read_text()))
    code = main(["simulate", EX1, table(1, 0), "--t-final", "2", "--steps", "100",
                 "--csv", str(d / "s.csv"), "--json", str(d / "simulate.json")])
    out["simulate"] = (code, json.loads((d / "simulate.json").read_text()))
    rep = d / "reproduce"
    code = main(["reproduce", str(rep), "--example", "1", "--samples", "100",
                 "--figure-samples", "10", "--steps", "50", "--dpi", "30",
                 "--best-method", "none", "--quiet"])
    out["reproduce"] = (code, json.loads((rep / "results.json").read_text()))
    for path in sorted((rep / "json").glob("*.json")):
        out[f"reproduce/{path.name}"] = (0, json.loads(path.read_text()))
    for kind in ("vertex", "norm-bound"):
        out[f"certificate-{kind}"] = (0, json.loads((d / f"cert-{kind}.json").read_text()))
    return out


# the schema each output must satisfy, and the exit code its verdict gives
EXPECTED = [
    ("analyze", "analyze", 1),
    ("verify-certified", "verify", 0),
    ("verify-violated", "verify", 1),
    ("verify-inconclusive", "verify", 3),
    ("verify-norm-bound", "verify", 0),
    ("design-order", "design", 0),
    ("design-orders", "design", 0),
    ("design-none", "design", 4),
    ("design-mixed-01", "design", 1),  # the first non-zero code in the order given ...
    ("design-mixed-10", "design", 4),  # ... not the largest, not the last
    ("simulate", "simulate", 0),
    ("margin", "margin", 1),
    ("reproduce", "reproduce", 0),
    ("certificate-vertex", "certificate", 0),
    ("certificate-norm-bound", "certificate", 0),
]


@pytest.mark.parametrize("name, command, code", EXPECTED)
def test_real_outputs_validate(outputs, name, command, code):
    got_code, doc = outputs[name]
    assert got_code == code
    assert errors(command, doc) == []


def test_outputs_are_what_the_names_say(outputs):
    """The runs exercise the branches of the schemas (not just one verdict)."""
    verdict = {k: outputs[k][1]["verification"]["verdict"] for k in outputs
               if k.startswith("verify-")}
    assert verdict == {"verify-certified": "certified", "verify-violated": "violated",
                       "verify-inconclusive": "inconclusive", "verify-norm-bound": "certified"}
    assert outputs["verify-norm-bound"][1]["verification"]["certificate"]["kind"] == \
        "norm-bound-lmi"
    assert outputs["certificate-norm-bound"][1]["kind"] == "norm-bound-lmi"
    assert outputs["certificate-vertex"][1]["kind"] == "vertex-lmi"
    assert "design" in outputs["design-order"][1] and "designs" not in outputs["design-order"][1]
    assert [d["design"]["order"] for d in outputs["design-orders"][1]["designs"]] == [0, 1]
    none = outputs["design-none"][1]
    assert none["design"]["status"] == "infeasible"
    assert none["controller"] is None and none["verification"] is None  # null: same keys
    mixed = outputs["design-mixed-01"][1]["designs"]
    assert [(d["design"]["order"], d["design"]["status"]) for d in mixed] == \
        [(0, "feasible"), (1, "infeasible")]
    assert mixed[0]["verification"]["verdict"] == "violated"
    assert mixed[1]["controller"] is None and mixed[1]["verification"] is None  # null here
    m = outputs["margin"][1]["margin"]
    assert m["upper"] <= 1 and m["critical_member"] is not None  # exit 1: upper <= 1


def test_reproduce_per_run_files_follow_the_command_schemas(outputs):
    files = {k: doc for k, (_, doc) in outputs.items() if k.startswith("reproduce/")}
    assert len(files) == 9  # open loop, 4 published controllers, 4 paper designs
    for name, doc in files.items():
        command = "design" if "design" in doc else "verify" if "controller" in doc else \
            "analyze"
        assert errors(command, doc) == [], name


# ------------------------------------------------------------------ broken documents fail


def _broken(doc: dict, path: str, value) -> dict:
    """A copy with the value at a '/'-separated path replaced (a missing value: deleted)."""
    out = copy.deepcopy(doc)
    *parents, last = path.split("/")
    node = out
    for key in parents:
        node = node[int(key)] if isinstance(node, list) else node[key]
    if isinstance(node, list):
        last = int(last)
    if value is KeyError:
        del node[last]
    else:
        node[last] = value
    return out


@pytest.mark.parametrize("name, command, path, value", [
    ("verify-certified", "verify", "verification/verdict", "maybe"),
    ("verify-certified", "verify", "verification/vertices_checked", "2048"),
    ("verify-certified", "verify", "verification/certificate/kind", "lmi"),
    ("verify-certified", "verify", "verification/certificate/rigorous", KeyError),
    ("verify-certified", "verify", "verification/certificate/holds", False),  # certified?
    ("verify-certified", "verify", "plant/alpha", KeyError),
    ("verify-certified", "verify", "plant/n", 3.5),
    ("verify-certified", "verify", "folmi_version", KeyError),
    ("verify-certified", "verify", "controller", KeyError),
    ("verify-certified", "verify", "verification/nominal_margin", None),
    ("verify-violated", "verify", "verification/counterexample", None),  # violated, no proof
    ("verify-violated", "verify", "verification/counterexample/eigenvalues", [[1.0]]),
    ("verify-inconclusive", "verify", "verification/reason", None),
    ("analyze", "analyze", "verification/seed", -1),
    ("design-order", "design", "design/status", "optimal"),
    ("design-order", "design", "design/lmi_residual", KeyError),
    ("design-order", "design", "designs", []),  # both shapes at once
    ("design-orders", "design", "designs", []),
    ("design-orders", "design", "designs/1/design/recovery_residual", "0"),
    ("simulate", "simulate", "simulation/t_final", 0),
    ("simulate", "simulate", "simulation/closed_loop_eigenvalues", [[1.0, 2.0, 3.0]]),
    ("margin", "margin", "margin/critical_member/delta", KeyError),
    ("margin", "margin", "margin/nodes", -1),
    ("reproduce", "reproduce", "examples/0/plant/uncertain_entries", KeyError),
    ("reproduce", "reproduce", "verdicts/ex1/table/nc0", "fine"),
    ("certificate-vertex", "certificate", "format", "folmi-certificate/2"),
    ("certificate-vertex", "certificate", "X", KeyError),
    ("certificate-norm-bound", "certificate", "multiplier", None),
    ("certificate-norm-bound", "certificate", "kind", "none"),
])
def test_broken_documents_are_rejected(outputs, name, command, path, value):
    doc = outputs[name][1]
    if path.startswith("verdicts/"):  # the keys of verdicts contain '/'
        doc = copy.deepcopy(doc)
        doc["verdicts"][path.removeprefix("verdicts/")] = value
    else:
        doc = _broken(doc, path, value)
    assert errors(command, doc) != []


def test_extra_keys_are_allowed(outputs):
    doc = copy.deepcopy(outputs["verify-certified"][1])
    doc["new_top_level_key"] = 1
    doc["verification"]["certificate"]["new_field"] = [1, 2]
    doc["plant"]["file"] = "somewhere.toml"
    assert errors("verify", doc) == []


# ------------------------------------------------------------------ sweep and realize


@pytest.fixture(scope="module")
def sweep_outputs(tmp_path_factory) -> dict[str, tuple[int, dict]]:
    """folmi sweep --json, small grids: name -> (exit code, summary)."""
    distributed = pytest.importorskip("distributed")
    pytest.importorskip("pandas")
    d = tmp_path_factory.mktemp("sweep")
    nc1 = table(1, 1)
    out: dict[str, tuple[int, dict]] = {}

    def run(name: str, argv: list[str]) -> None:
        path = d / f"{name}.json"
        code = main(["sweep", *argv, "--quiet", "--json", str(path)])
        out[name] = (code, json.loads(path.read_text()))

    # the default: a LocalCluster of its own (one worker)
    run("sweep-design", [EX1, "--orders", "0", "--methods", "paper", "--scale", "0.5,1",
                         "--samples", "100", "--workers", "1", "--out", str(d / "design.csv")])
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None,
                                       scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    try:
        at = ["--scheduler", cluster.scheduler_address]
        verify = [EX1, "--task", "verify", "--controller", nc1, "--scale", "1", "--alpha",
                  "0.7,0.75", "--samples", "50", "--out", str(d / "verify.csv")]
        run("sweep-verify", [*verify, *at])
        # method vertex refuses 2^11 vertices above --vertex-limit: an error row (exit 5)
        run("sweep-error", [EX1, "--orders", "0", "--methods", "vertex", "--vertex-limit",
                            "1024", "--samples", "0", "--scale", "1", *at,
                            "--out", str(d / "error.csv")])
    finally:
        cluster.close()
    # every row already there: nothing runs, no cluster is reached
    run("sweep-resume", [*verify, "--resume", "--scheduler", "tcp://127.0.0.1:9"])
    return out


@pytest.fixture(scope="module")
def realize_outputs(tmp_path_factory) -> dict[str, tuple[int, dict]]:
    """folmi realize -o: name -> (exit code, realisation file)."""
    d = tmp_path_factory.mktemp("realize")
    gl = ["--method", "grunwald-letnikov", "--dt", "0.01"]
    runs = {
        "realize-oustaloup": [EX1, table(1, 1), "--check", "samples:20"],
        "realize-static": [EX1, table(1, 0), "--check", "nominal"],
        "realize-matsuda": [EX2, table(2, 2), "--method", "matsuda", "--order", "2",
                            "--check", "nominal"],
        "realize-refined": [EX2, table(2, 1), "--method", "oustaloup-refined", "--band",
                            "1,50", "--check", "none"],
        "realize-gl": [EX1, table(1, 1), *gl, "--memory-steps", "200"],
        "realize-gl-static": [EX1, table(1, 0), *gl, "--memory-steps", "5"],
    }
    out: dict[str, tuple[int, dict]] = {}
    for name, argv in runs.items():
        path = d / f"{name}.json"
        code = main(["realize", *argv, "-o", str(path)])
        out[name] = (code, json.loads(path.read_text()))
    return out


@pytest.mark.parametrize("name, code", [("sweep-design", 0), ("sweep-verify", 0),
                                        ("sweep-error", 5), ("sweep-resume", 0)])
def test_sweep_summaries_validate(sweep_outputs, name, code):
    got_code, doc = sweep_outputs[name]
    assert got_code == code
    assert errors("sweep", doc) == []


def test_sweep_summaries_are_what_the_names_say(sweep_outputs):
    """The runs exercise the branches of the schema (task, cluster, errors, nothing run)."""
    docs = {k: doc for k, (_, doc) in sweep_outputs.items()}
    facts = {k: (d["task"], d["cluster"], d["tasks"], d["ran"], d["kept"], d["errors"])
             for k, d in docs.items()}
    assert facts == {"sweep-design": ("design", "local", 2, 2, 0, 0),
                     "sweep-verify": ("verify", "scheduler", 2, 2, 0, 0),
                     "sweep-error": ("design", "scheduler", 1, 1, 0, 1),
                     "sweep-resume": ("verify", "", 2, 0, 2, 0)}
    assert docs["sweep-design"]["methods"] == ["paper"] and docs["sweep-verify"]["methods"] == []
    assert docs["sweep-verify"]["alpha"] == [0.7, 0.75] and docs["sweep-verify"]["orders"] == [1]
    assert docs["sweep-error"]["verdicts"] == {"error": 1}
    assert (docs["sweep-resume"]["workers"], docs["sweep-resume"]["scheduler"]) == (0, "")


@pytest.mark.parametrize("name", ["realize-oustaloup", "realize-static", "realize-matsuda",
                                  "realize-refined", "realize-gl", "realize-gl-static"])
def test_realize_files_validate(realize_outputs, name):
    code, doc = realize_outputs[name]
    assert code == 0
    assert errors("realize", doc) == []


def test_realize_files_are_what_the_names_say(realize_outputs):
    """The runs exercise the nulls the schema allows: per method, band and --check."""
    docs = {k: doc for k, (_, doc) in realize_outputs.items()}
    nulls = {k: sorted(key for key, v in d.items() if v is None) for k, d in docs.items()}
    continuous = ["dt", "memory", "memory_steps"]
    gl = ["band", "inner_error", "nyquist_check", "order", "state_map", "system"]
    assert nulls == {"realize-oustaloup": continuous, "realize-static": continuous,
                     "realize-matsuda": continuous,
                     "realize-refined": sorted([*continuous, "inner_error", "nyquist_check"]),
                     "realize-gl": gl,
                     "realize-gl-static": sorted([*gl, "error", "operator_error"])}
    assert docs["realize-oustaloup"]["nyquist_check"]["members"] == "samples:20"
    assert docs["realize-matsuda"]["coefficients"]["integrator"]["integrators"] == 1  # α 1.2
    assert "M" in docs["realize-gl"]["coefficients"]
    assert "M" not in docs["realize-gl-static"]["coefficients"]  # n_c = 0
    assert docs["realize-static"]["state_map"] == {"C": [], "D": []}


@pytest.mark.parametrize("name, path, value", [
    ("sweep-design", "folmi_version", KeyError),
    ("sweep-design", "tasks", KeyError),
    ("sweep-design", "seconds", KeyError),
    ("sweep-design", "task", "simulate"),
    ("sweep-design", "verdicts/certified", "2"),
    ("sweep-design", "orders", []),
    ("sweep-design", "orders/0", 0.5),
    ("sweep-design", "scale/0", -0.5),
    ("sweep-design", "alpha/0", 2.0),
    ("sweep-design", "plants", "examples/paper-example-1.toml"),
    ("sweep-design", "methods", []),  # a design sweep has its methods
    ("sweep-verify", "methods", ["paper"]),  # a verify sweep has none
    ("sweep-design", "cluster", "remote"),
    ("sweep-design", "vertex_limit", 0),
    ("sweep-error", "errors", -1),
    ("sweep-resume", "workers", None),
    ("sweep-resume", "scheduler", None),
])
def test_broken_sweep_summaries_are_rejected(sweep_outputs, name, path, value):
    assert errors("sweep", sweep_outputs[name][1]) == []
    assert errors("sweep", _broken(sweep_outputs[name][1], path, value)) != []


@pytest.mark.parametrize("name, path, value", [
    ("realize-oustaloup", "folmi_version", KeyError),
    ("realize-oustaloup", "kind", "folmi-realisation"),
    ("realize-oustaloup", "method", "tustin"),
    ("realize-oustaloup", "alpha", 2),
    ("realize-oustaloup", "states", 9.5),
    ("realize-oustaloup", "controller/A_C", KeyError),
    ("realize-oustaloup", "plant/n", KeyError),
    ("realize-oustaloup", "nyquist_check", KeyError),  # required, even though it may be null
    ("realize-oustaloup", "nyquist_check/checked", 0),
    ("realize-oustaloup", "nyquist_check/members", "all"),
    ("realize-oustaloup", "band", [1.0]),
    ("realize-oustaloup", "band/0", 0.0),
    ("realize-oustaloup", "system", None),  # a continuous realisation has its matrices
    ("realize-oustaloup", "system/A", KeyError),
    ("realize-oustaloup", "state_map/C", "C"),
    ("realize-oustaloup", "dt", 0.01),
    ("realize-oustaloup", "error", None),
    ("realize-oustaloup", "error/points", "301"),
    ("realize-oustaloup", "operator_error/max_phase_error_deg", 270.0),
    ("realize-oustaloup", "coefficients/integrator", KeyError),
    ("realize-gl", "memory_steps", None),
    ("realize-gl", "memory_steps", 0),
    ("realize-gl", "band", [0.01, 100.0]),
    ("realize-gl", "coefficients/weights", KeyError),
    ("realize-gl", "nyquist_check", {"members": "nominal", "checked": 1, "unstable": 0,
                                     "first_unstable": None}),
])
def test_broken_realize_files_are_rejected(realize_outputs, name, path, value):
    assert errors("realize", realize_outputs[name][1]) == []
    assert errors("realize", _broken(realize_outputs[name][1], path, value)) != []


def test_sweep_and_realize_allow_extra_keys(sweep_outputs, realize_outputs):
    doc = copy.deepcopy(sweep_outputs["sweep-design"][1])
    doc["new_key"] = 1
    doc["verdicts"]["maybe"] = 3  # a verdict a later version adds
    assert errors("sweep", doc) == []
    doc = copy.deepcopy(realize_outputs["realize-oustaloup"][1])
    doc["new_key"] = {"x": 1}
    doc["plant"]["uncertain_entries"] = 6
    doc["coefficients"]["integrator"]["note"] = "more"
    assert errors("realize", doc) == []


# ------------------------------------------------------------------ the schemas themselves


@pytest.mark.parametrize("command", COMMANDS)
def test_schemas_are_valid_2020_12_and_match_their_source(command):
    schema = folmi.json_schema(command)
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema == build_schema(command)  # the shipped file is what folmi.schema builds
    shipped = ROOT / "src" / "folmi" / "schemas" / f"{command}.json"
    assert json.loads(shipped.read_text()) == schema


def test_every_schema_requires_the_envelope():
    for command in ("analyze", "verify", "simulate", "margin"):
        assert {"folmi_version", "plant"} <= set(folmi.json_schema(command)["required"])
    for shape in folmi.json_schema("design")["oneOf"]:
        assert {"folmi_version", "plant"} <= set(shape["required"])
    plant = folmi.json_schema("verify")["$defs"]["plant_summary"]["required"]
    assert plant == ["name", "alpha", "n", "l", "m", "uncertain_entries"]


def test_no_schema_forbids_extra_keys():
    def walk(node):
        if isinstance(node, dict):
            assert node.get("additionalProperties", True) is not False
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    for command in COMMANDS:
        walk(folmi.json_schema(command))


def test_json_schema_names_and_copies():
    with pytest.raises(ValueError, match="valid names: analyze, verify, design"):
        folmi.json_schema("frobnicate")
    with pytest.raises(ValueError, match="writes no JSON.*'certificate'"):
        folmi.json_schema("check-certificate")
    with pytest.raises(TypeError):
        folmi.json_schema(None)
    s = folmi.json_schema("margin")
    s["required"].append("changed")
    assert "changed" not in folmi.json_schema("margin")["required"]


def test_schemas_are_package_data():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "schemas/*.json" in project["tool"]["setuptools"]["package-data"]["folmi"]


def test_counterexample_lies_in_the_box(outputs):
    """A fact the schema cannot state: the violated member is inside [lower, upper]."""
    ce = outputs["verify-violated"][1]["verification"]["counterexample"]
    plant = folmi.load_plant(EX2)
    assert plant.A.contains(np.array(ce["A"]), tol=0) and plant.B.contains(np.array(ce["B"]),
                                                                          tol=0)


def test_schema_docstring_examples():
    import doctest

    import folmi.schema

    result = doctest.testmod(folmi.schema)
    assert result.attempted >= 5 and result.failed == 0


def test_zero_exclusion_outputs_validate(tmp_path, capsys):
    """verify JSON and the certificate file of a zero-exclusion certificate (Example 1's box
    scaled by 1.25, where one common Lyapunov matrix fails), and margin JSON."""
    from folmi.uncertainty import scale_box

    p = scale_box(folmi.load_plant(EXAMPLES / "paper-example-1.toml"), 1.25)
    pf = tmp_path / "wide.toml"
    pf.write_text(dump_plant_toml(p))
    k = str(EXAMPLES / "paper-table-1-nc1.toml")
    out, cert = tmp_path / "v.json", tmp_path / "c.json"
    assert main(["verify", str(pf), k, "--samples", "200", "--quiet", "--json", str(out),
                 "--certificate-out", str(cert)]) == 0
    doc = json.loads(out.read_text())
    assert doc["verification"]["certificate"]["kind"] == "zero-exclusion"
    assert errors("verify", doc) == []
    assert errors("certificate", json.loads(cert.read_text())) == []
    bad = json.loads(cert.read_text())
    bad.pop("tree")
    assert errors("certificate", bad)  # the tree is required for this kind
    assert main(["margin", str(pf), k, "--samples", "200", "--quiet", "--json",
                 str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["margin"]["lower_certificate"] == "zero-exclusion" and errors("margin", doc) == []
    capsys.readouterr()
