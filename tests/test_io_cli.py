"""Plant and controller files, bad input (issue 2 item 7), the CLI's JSON and exit codes."""

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES

import folmi
from folmi import Controller
from folmi.cli import main
from folmi.io import InputError, dump_controller_toml, load_controller, load_plant

EX1 = str(EXAMPLES / "paper-example-1.toml")
EX2 = str(EXAMPLES / "paper-example-2.toml")
FAST = ["--samples", "300"]

PLANT = """\
alpha = 0.75
C = [[1.0, 0.0, 1.0]]

[A]
lower = [[2.0, -8.0, 1.0], [9.0, 6.0, 1.0], [1.0, 2.0, -1.0]]
upper = [[2.5, -7.0, 1.5], [9.5, 6.5, 1.5], [1.5, 2.5, -0.5]]

[B]
lower = [[1.0], [-1.0], [0.0]]
upper = [[1.5], [-0.6], [0.0]]
"""
A_LO = "lower = [[2.0, -8.0, 1.0], [9.0, 6.0, 1.0], [1.0, 2.0, -1.0]]"
A_HI = "upper = [[2.5, -7.0, 1.5], [9.5, 6.5, 1.5], [1.5, 2.5, -0.5]]"
B_LO = "lower = [[1.0], [-1.0], [0.0]]"
B_HI = "upper = [[1.5], [-0.6], [0.0]]"

CTRL = """\
order = 1
A_C = [[-5.55]]
B_C = [[-0.43]]
C_C = [[-1.25]]
D_C = [[-26.55]]
"""


def edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# (id, file text, key the message must name); each is a TOML plant file
BAD_PLANTS = [
    ("missing-alpha", edit(PLANT, "alpha = 0.75\n", ""), "alpha"),
    ("missing-C", edit(PLANT, "C = [[1.0, 0.0, 1.0]]\n", ""), "C"),
    ("missing-A", edit(PLANT, "[A]\n" + A_LO + "\n" + A_HI + "\n", ""), "A"),
    ("missing-B-upper", edit(PLANT, B_HI + "\n", ""), "B.upper"),
    ("missing-A-lower", edit(PLANT, A_LO + "\n", ""), "A.lower"),
    ("A-not-square", edit(edit(PLANT, A_LO, "lower = [[2.0, -8.0], [9.0, 6.0], [1.0, 2.0]]"),
                          A_HI, "upper = [[2.5, -7.0], [9.5, 6.5], [1.5, 2.5]]"), "A"),
    ("B-wrong-rows", edit(edit(PLANT, B_LO, "lower = [[1.0], [-1.0]]"), B_HI,
                          "upper = [[1.5], [-0.6]]"), "B"),
    ("C-wrong-columns", edit(PLANT, "C = [[1.0, 0.0, 1.0]]", "C = [[1.0, 0.0]]"), "C"),
    ("C-no-columns", edit(PLANT, "C = [[1.0, 0.0, 1.0]]", "C = [[]]"), "C"),
    ("B-no-columns", edit(edit(PLANT, B_LO, "lower = [[], [], []]"), B_HI,
                          "upper = [[], [], []]"), "B.lower"),
    ("ragged-rows", edit(PLANT, A_LO, "lower = [[2.0, -8.0, 1.0], [9.0, 6.0], [1.0, 2.0, -1.0]]"),
     "A.lower"),
    ("lower-upper-shapes", edit(PLANT, B_HI, "upper = [[1.5, 1.0], [-0.6, 1.0], [0.0, 1.0]]"),
     "B"),
    ("empty-matrix", edit(PLANT, "C = [[1.0, 0.0, 1.0]]", "C = []"), "C"),
    ("A-lower-above-upper", edit(PLANT, A_LO, A_LO.replace("6.0", "6.75")), "A"),
    ("B-lower-above-upper", edit(PLANT, B_LO, "lower = [[1.0], [-0.5], [0.0]]"), "B"),
    ("nan-in-A", edit(PLANT, A_LO, A_LO.replace("9.0", "nan")), "A.lower"),
    ("inf-in-B", edit(PLANT, B_HI, "upper = [[inf], [-0.6], [0.0]]"), "B.upper"),
    ("minus-inf-in-C", edit(PLANT, "C = [[1.0, 0.0, 1.0]]", "C = [[1.0, -inf, 1.0]]"), "C"),
    ("alpha-nan", edit(PLANT, "alpha = 0.75", "alpha = nan"), "alpha"),
    ("alpha-inf", edit(PLANT, "alpha = 0.75", "alpha = inf"), "alpha"),
    ("alpha-zero", edit(PLANT, "alpha = 0.75", "alpha = 0"), "alpha"),
    ("alpha-two", edit(PLANT, "alpha = 0.75", "alpha = 2.0"), "alpha"),
    ("alpha-negative", edit(PLANT, "alpha = 0.75", "alpha = -0.5"), "alpha"),
    ("alpha-large", edit(PLANT, "alpha = 0.75", "alpha = 2.5"), "alpha"),
    ("alpha-string", edit(PLANT, "alpha = 0.75", 'alpha = "0.75"'), "alpha"),
    ("alpha-bool", edit(PLANT, "alpha = 0.75", "alpha = true"), "alpha"),
    ("string-entry", edit(PLANT, A_LO, A_LO.replace("9.0", '"9.0"')), "A.lower"),
    ("bool-entry", edit(PLANT, A_HI, A_HI.replace("9.5", "true")), "A.upper"),
    ("matrix-is-string", edit(PLANT, "C = [[1.0, 0.0, 1.0]]", 'C = "1 0 1"'), "C"),
    ("row-not-list", edit(PLANT, "C = [[1.0, 0.0, 1.0]]", "C = [1.0, 0.0, 1.0]"), "C"),
    ("name-not-string", "name = 5\n" + PLANT, "name"),
    ("unknown-key", edit(PLANT, "alpha = 0.75", "alpha = 0.75\nAlpha = 0.75"), "Alpha"),
    ("unknown-table", PLANT + "\n[D]\nlower = [[0.0]]\nupper = [[0.0]]\n", "D"),
    ("unknown-subkey", edit(PLANT, A_LO, A_LO.replace("lower", "lowr")), "A.lowr"),
]

BAD_CONTROLLERS = [
    ("missing-D_C", edit(CTRL, "D_C = [[-26.55]]\n", ""), "D_C"),
    ("missing-A_C", edit(CTRL, "A_C = [[-5.55]]\n", ""), "A_C"),
    ("missing-C_C", edit(CTRL, "C_C = [[-1.25]]\n", ""), "C_C"),
    ("A_C-not-square", edit(CTRL, "A_C = [[-5.55]]", "A_C = [[-5.55, 1.0]]"), "A_C"),
    ("order-mismatch", edit(CTRL, "order = 1", "order = 2"), "A_C"),
    ("B_C-wrong-shape", edit(CTRL, "B_C = [[-0.43]]", "B_C = [[-0.43], [1.0]]"), "B_C"),
    ("C_C-wrong-shape", edit(CTRL, "C_C = [[-1.25]]", "C_C = [[-1.25, 2.0]]"), "C_C"),
    ("D_C-nan", edit(CTRL, "D_C = [[-26.55]]", "D_C = [[nan]]"), "D_C"),
    ("B_C-inf", edit(CTRL, "B_C = [[-0.43]]", "B_C = [[inf]]"), "B_C"),
    ("C_C-string", edit(CTRL, "C_C = [[-1.25]]", 'C_C = [["x"]]'), "C_C"),
    ("order-negative", edit(CTRL, "order = 1", "order = -1"), "order"),
    ("order-float", edit(CTRL, "order = 1", "order = 1.5"), "order"),
    ("order-string", edit(CTRL, "order = 1", 'order = "one"'), "order"),
    ("order0-with-A_C", "order = 0\nA_C = [[1.0]]\nD_C = [[-24.86]]\n", "A_C"),
    ("unknown-key", CTRL + "K = [[1.0]]\n", "K"),
    ("static-too-wide", "order = 0\nD_C = [[1.0, 2.0]]\n", "D_C"),
    ("static-too-tall", "order = 0\nD_C = [[1.0], [2.0]]\n", "D_C"),
    ("dynamic-wrong-m", "order = 1\nA_C = [[-1.0]]\nB_C = [[1.0, 1.0]]\nC_C = [[1.0]]\n"
     "D_C = [[1.0, 2.0]]\n", "D_C"),
    ("dynamic-wrong-l", "order = 1\nA_C = [[-1.0]]\nB_C = [[1.0]]\nC_C = [[1.0], [1.0]]\n"
     "D_C = [[1.0], [2.0]]\n", "D_C"),
]


def run_cli(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(err: str, command: str, path, key: str | None) -> str:
    lines = err.strip("\n").splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith(f"folmi {command}: ")
    assert "Traceback" not in err
    if key is None:
        assert f"{path}:" in line
    else:
        assert f"{path}: {key}:" in line, line
    return line


@pytest.mark.parametrize("name,text,key", BAD_PLANTS, ids=[c[0] for c in BAD_PLANTS])
def test_bad_plant_file(tmp_path, capsys, name, text, key):
    plant = tmp_path / "plant.toml"
    plant.write_text(text)
    ctrl = tmp_path / "ctrl.toml"
    ctrl.write_text(CTRL)
    for command, args in (("analyze", [str(plant)]), ("verify", [str(plant), str(ctrl)])):
        out_json = tmp_path / f"{command}.json"
        code, out, err = run_cli([command, *args, "--json", str(out_json), *FAST], capsys)
        assert code == 2
        assert_one_line_error(err, command, plant, key)
        assert out == ""
        assert not out_json.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ctrl.toml", "plant.toml"]


@pytest.mark.parametrize("name,text,key", BAD_CONTROLLERS, ids=[c[0] for c in BAD_CONTROLLERS])
def test_bad_controller_file(tmp_path, capsys, name, text, key):
    ctrl = tmp_path / "ctrl.toml"
    ctrl.write_text(text)
    out_json = tmp_path / "out.json"
    code, out, err = run_cli(["verify", EX1, str(ctrl), "--json", str(out_json), *FAST], capsys)
    assert code == 2
    assert_one_line_error(err, "verify", ctrl, key)
    assert out == "" and not out_json.exists()


def test_controller_error_messages_name_the_problem(tmp_path, capsys):
    ctrl = tmp_path / "wide.toml"
    ctrl.write_text("order = 0\nD_C = [[1.0, 2.0]]\n")
    _, _, err = run_cli(["verify", EX1, str(ctrl)], capsys)
    assert "1 x 2" in err and "1 x 1" in err
    plant = tmp_path / "p.toml"
    plant.write_text(edit(PLANT, A_LO, A_LO.replace("6.0", "6.75")))
    _, _, err = run_cli(["analyze", str(plant)], capsys)
    assert "lower > upper at entry (2, 2)" in err


JSON_PLANT = {"alpha": 0.75, "C": [[1.0, 0.0, 1.0]],
              "A": {"lower": [[2.0, -8.0, 1.0], [9.0, 6.0, 1.0], [1.0, 2.0, -1.0]],
                    "upper": [[2.5, -7.0, 1.5], [9.5, 6.5, 1.5], [1.5, 2.5, -0.5]]},
              "B": {"lower": [[1.0], [-1.0], [0.0]], "upper": [[1.5], [-0.6], [0.0]]}}
JSON_TEXT = json.dumps(JSON_PLANT)
BAD_JSON = [
    ("json-NaN", JSON_TEXT.replace("9.0", "NaN", 1), "A.lower"),
    ("json-Infinity", JSON_TEXT.replace("-0.6", "-Infinity", 1), "B.upper"),
    ("json-huge-int", JSON_TEXT.replace("2.5, -7.0", "2" + "0" * 400 + ", -7.0", 1), "A.upper"),
    ("json-huge-alpha", JSON_TEXT.replace("0.75", "1" + "0" * 400, 1), "alpha"),
    ("json-null-entry", JSON_TEXT.replace("9.0", "null", 1), "A.lower"),
    ("json-malformed", JSON_TEXT[:-5], None),
    ("json-top-level-list", "[1, 2, 3]", None),
]


@pytest.mark.parametrize("name,text,key", BAD_JSON, ids=[c[0] for c in BAD_JSON])
def test_bad_json_plant(tmp_path, capsys, name, text, key):
    plant = tmp_path / "plant.json"
    plant.write_text(text)
    out_json = tmp_path / "out.json"
    code, out, err = run_cli(["analyze", str(plant), "--json", str(out_json)], capsys)
    assert code == 2
    assert_one_line_error(err, "analyze", plant, key)
    assert out == "" and not out_json.exists()


@pytest.mark.parametrize("name,setup", [
    ("missing-file", lambda d: d / "nope.toml"),
    ("directory", lambda d: (d / "dir.toml").mkdir() or d / "dir.toml"),
    ("unknown-suffix", lambda d: (d / "p.yaml").write_text(PLANT) and d / "p.yaml"),
    ("malformed-toml", lambda d: (d / "p.toml").write_text("alpha = \n[A\n") and d / "p.toml"),
    ("not-utf8", lambda d: (d / "p.toml").write_bytes(b"alpha = 0.75\n\xff\xfe") and
     d / "p.toml"),
])
def test_unreadable_or_malformed_files(tmp_path, capsys, name, setup):
    bad = setup(tmp_path)
    out_json = tmp_path / "out.json"
    code, out, err = run_cli(["analyze", str(bad), "--json", str(out_json)], capsys)
    assert code == 2
    assert_one_line_error(err, "analyze", bad, None)
    assert not out_json.exists()
    # the same file given as the controller
    code, out, err = run_cli(["verify", EX1, str(bad), "--json", str(out_json)], capsys)
    assert code == 2
    assert_one_line_error(err, "verify", bad, None)
    assert not out_json.exists()


@pytest.mark.parametrize("option", [["--samples", "-1"], ["--seed", "-3"],
                                    ["--vertex-limit", "0"], ["--solver", "NO_SUCH_SOLVER"]])
def test_bad_options(tmp_path, capsys, option):
    out_json = tmp_path / "out.json"
    code, out, err = run_cli(["analyze", EX1, "--json", str(out_json), *option], capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and option[0] in err
    assert not out_json.exists()


def test_json_into_missing_folder(tmp_path, capsys):
    out_json = tmp_path / "missing" / "out.json"
    code, _, err = run_cli(["analyze", EX1, "--json", str(out_json)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--json" in err
    assert not out_json.parent.exists()


@pytest.mark.parametrize("argv", [["verify", EX1], ["analyze", EX1, "--samples", "many"],
                                  ["frobnicate"]])
def test_usage_errors_exit_2_with_one_line(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "error" in err


def test_subprocess_bad_input_has_no_traceback(tmp_path):
    plant = tmp_path / "plant.toml"
    plant.write_text(edit(PLANT, A_LO, A_LO.replace("9.0", "nan")))
    ctrl = tmp_path / "ctrl.json"
    ctrl.write_text('{"order": 1, "A_C": 5, "B_C": [[1.0]], "C_C": [[1.0]], "D_C": [[1' +
                    "0" * 400 + "]]}")
    out_json = tmp_path / "out.json"
    for args, path, key in ((["analyze", str(plant)], plant, "A.lower"),
                            (["verify", EX1, str(ctrl)], ctrl, "D_C")):
        proc = subprocess.run([sys.executable, "-m", "folmi", *args, "--json", str(out_json)],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2
        assert proc.stdout == ""
        assert "Traceback" not in proc.stderr
        assert_one_line_error(proc.stderr, args[0], path, key)
        assert not out_json.exists()


# ---------------------------------------------------------------- good input


def test_json_plant_equals_toml_plant(tmp_path, capsys):
    p = tmp_path / "ex1.json"
    p.write_text(json.dumps(tomllib.loads(Path(EX1).read_text())))
    a, b = load_plant(p), load_plant(EX1)
    assert a.alpha == b.alpha and a.name == b.name
    for X, Y in ((a.A, b.A), (a.B, b.B)):
        np.testing.assert_array_equal(X.lower, Y.lower)
        np.testing.assert_array_equal(X.upper, Y.upper)
    np.testing.assert_array_equal(a.C, b.C)
    code, out, err = run_cli(["analyze", str(p), *FAST], capsys)
    assert code == 1 and "VIOLATED" in out and err == ""


def test_certain_matrices_and_defaults(tmp_path):
    p = tmp_path / "certain.toml"
    p.write_text("alpha = 1.2\nA = [[-1.0, 0.5], [0.0, -2.0]]\nB = [[0.0], [1.0]]\n"
                 "C = [[1.0, 0.0]]\n")
    plant = load_plant(p)
    assert plant.is_certain and plant.name == "certain"
    np.testing.assert_array_equal(plant.A.lower, plant.A.upper)
    ctrl_file = tmp_path / "c.toml"
    ctrl_file.write_text("D_C = [[-0.5]]\n")  # order defaults to 0
    assert load_controller(ctrl_file, plant).order == 0
    ctrl_file.write_text("A_C = [[-1.0]]\nB_C = [[1.0]]\nC_C = [[1.0]]\nD_C = [[0.0]]\n")
    assert load_controller(ctrl_file, plant).order == 1  # inferred from A_C


def test_inputerror_is_one_line():
    exc = InputError("f.toml", "A.lower", "non-finite entry nan")
    assert str(exc) == "f.toml: A.lower: non-finite entry nan"
    assert "\n" not in str(InputError("f.toml", "", "malformed TOML: x"))


def check_verify_json(doc: dict, controller: bool = True) -> None:
    assert set(doc) >= {"folmi_version", "plant", "verification"}
    assert "design" not in doc
    assert doc["folmi_version"] == folmi.__version__
    pl = doc["plant"]
    assert isinstance(pl["name"], str) and isinstance(pl["alpha"], float)
    for key in ("n", "l", "m", "uncertain_entries"):
        assert type(pl[key]) is int
    if controller:
        c = doc["controller"]
        assert type(c["order"]) is int
        for key in ("A_C", "B_C", "C_C", "D_C"):
            assert isinstance(c[key], list)
    else:
        assert "controller" not in doc
    v = doc["verification"]
    assert v["verdict"] in ("certified", "violated", "inconclusive")
    assert isinstance(v["nominal_margin"], float)
    for key in ("worst_vertex_margin", "worst_sample_margin"):
        assert v[key] is None or isinstance(v[key], float)
    for key in ("vertices_checked", "samples_checked", "seed"):
        assert type(v[key]) is int
    cert = v["certificate"]
    assert cert["kind"] in ("vertex-lmi", "norm-bound-lmi", "none")
    assert type(cert["holds"]) is bool
    assert cert["max_eig"] is None or isinstance(cert["max_eig"], float)
    ce = v["counterexample"]
    if v["verdict"] == "violated":
        assert set(ce) >= {"A", "B", "eigenvalues", "margin"}
        assert isinstance(ce["margin"], float) and ce["margin"] < 0
        assert all(len(e) == 2 and all(isinstance(x, float) for x in e)
                   for e in ce["eigenvalues"])
        assert np.array(ce["A"]).shape == (pl["n"], pl["n"])
        assert np.array(ce["B"]).shape == (pl["n"], pl["l"])
    else:
        assert ce is None


@pytest.mark.parametrize("plant,ctrl,code,verdict,extra", [
    (EX1, "paper-table-1-nc1.toml", 0, "certified", []),
    (EX1, "paper-table-1-nc0.toml", 0, "certified", []),
    (EX2, "paper-table-2-nc0.toml", 1, "violated", []),
    (EX1, "paper-table-1-nc0.toml", 3, "inconclusive", ["--vertex-limit", "1", "--budget", "0"]),
])
def test_verify_json_and_exit_codes(tmp_path, capsys, plant, ctrl, code, verdict, extra):
    out_json = tmp_path / "out.json"
    rc, out, err = run_cli(["verify", plant, str(EXAMPLES / ctrl), "--json", str(out_json),
                            "--seed", "4", *FAST, *extra], capsys)
    assert rc == code
    assert f"verdict: {verdict.upper()}" in out
    doc = json.loads(out_json.read_text())
    check_verify_json(doc)
    v = doc["verification"]
    assert v["verdict"] == verdict and v["seed"] == 4 and v["samples_checked"] == 300
    if verdict == "certified":
        assert v["certificate"]["holds"] is True and v["certificate"]["max_eig"] < 0
        assert v["certificate"]["kind"] == "vertex-lmi" and v["vertices_checked"] == 2048
    if verdict == "inconclusive":
        assert v["vertices_checked"] == 0 and "too many to enumerate" in out
        assert v["certificate"]["kind"] == "norm-bound-lmi"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]  # no temporary left over
    # the result file is itself accepted as a controller file (its "controller" object)
    rc2, _, _ = run_cli(["verify", plant, str(out_json), *FAST, *extra], capsys)
    assert rc2 == code


def test_analyze_json(tmp_path, capsys):
    out_json = tmp_path / "a.json"
    rc, out, _ = run_cli(["analyze", EX2, "--json", str(out_json), *FAST], capsys)
    assert rc == 1 and "VIOLATED" in out and "counterexample" in out
    doc = json.loads(out_json.read_text())
    check_verify_json(doc, controller=False)
    assert doc["plant"] == {"name": "Example 2 of the paper (eq. 42)", "alpha": 1.2, "n": 3,
                            "l": 1, "m": 1, "uncertain_entries": 12}


def test_design_json_controller_object_accepted(tmp_path):
    plant = load_plant(EX1)
    ctrl = load_controller(EXAMPLES / "paper-table-1-nc2.toml", plant)
    f = tmp_path / "design.json"
    f.write_text(json.dumps({"folmi_version": "0.1.0", "controller": ctrl.to_dict()}))
    back = load_controller(f, plant)
    for key in ("A_C", "B_C", "C_C", "D_C"):
        np.testing.assert_array_equal(getattr(back, key), getattr(ctrl, key))
    # order 0: the JSON form (empty A_C, B_C, C_C) reads back too
    static = Controller.static([[-24.86]])
    d = static.to_dict()
    assert d == {"order": 0, "A_C": [], "B_C": [], "C_C": [[]], "D_C": [[-24.86]]}
    f.write_text(json.dumps({"controller": d}))
    back = load_controller(f, plant)
    assert back.order == 0 and back.D_C.tolist() == [[-24.86]] and back.C_C.shape == (1, 0)


@pytest.mark.parametrize("nc,l,m", [(0, 1, 1), (1, 1, 1), (2, 2, 1), (3, 2, 2), (0, 2, 3)])
def test_dump_controller_toml_round_trips_exactly(tmp_path, nc, l, m):
    rng = np.random.default_rng(nc * 10 + l + m)
    awkward = np.array([1 / 3, -2 / 7, 1e-300, -1e17, 0.1, -0.0, 123456.789e-12, np.pi])

    def mat(r, c):
        return rng.choice(awkward, size=(r, c))

    ctrl = (Controller.static(mat(l, m)) if nc == 0 else
            Controller(mat(nc, nc), mat(nc, m), mat(l, nc), mat(l, m)))
    f = tmp_path / "c.toml"
    f.write_text(dump_controller_toml(ctrl, comment="round trip\nsecond line"))
    back = load_controller(f)
    assert back.order == nc
    for key in ("A_C", "B_C", "C_C", "D_C"):
        a, b = getattr(back, key), getattr(ctrl, key)
        assert a.shape == b.shape
        assert a.tobytes() == b.tobytes()  # bit for bit (including the sign of zero)


def test_paper_controller_files_as_printed():
    p1, p2 = load_plant(EX1), load_plant(EX2)
    c = load_controller(EXAMPLES / "paper-table-1-nc1.toml", p1)
    assert (c.A_C.item(), c.B_C.item(), c.C_C.item(), c.D_C.item()) == (-5.55, -0.43, -1.25,
                                                                         -26.55)
    c = load_controller(EXAMPLES / "paper-table-2-nc2.toml", p2)
    np.testing.assert_array_equal(c.C_C, [[-0.23e-3, -0.24e-3]])
    assert c.D_C.item() == -1.429
    assert load_controller(EXAMPLES / "paper-table-1-nc0.toml", p1).D_C.item() == -24.86
