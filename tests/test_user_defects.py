"""Regression tests of defects users reported (issue 27's list), one per defect."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
from conftest import EXAMPLES, SMALL_PLANT

import folmi
from folmi.cli import main


@pytest.mark.parametrize("objective", ["decay", "margin", "gain"])
def test_d7_every_objective_output_validates(tmp_path, capsys, objective):
    """D7: design --objective X --json wrote design.objective as an object where the schema
    says string; the result is now design.objective_result = {name, value}."""
    plant, out = tmp_path / "p.toml", tmp_path / "o.json"
    plant.write_text(SMALL_PLANT)
    code = main(["design", str(plant), "--order", "0", "--objective", objective,
                 "--objective-budget", "2", "--samples", "50", "--quiet", "--json", str(out)])
    capsys.readouterr()
    assert code in (0, 5)
    doc = json.loads(out.read_text())
    jsonschema.validate(doc, folmi.json_schema("design"))
    res = doc["design"]["objective_result"]
    assert res["name"] == objective and isinstance(res["value"], float)
    assert isinstance(doc["design"]["objective"], str)


def test_d16_a_key_after_a_toml_table_is_named(tmp_path, capsys):
    """D16: B = ... written after the [A] table belongs to A in TOML; the message said
    "B: missing key"; it now names A.B and says why."""
    f = tmp_path / "p.toml"
    f.write_text('alpha = 0.8\nC = [[1.0, 0.0]]\n[A]\nlower = [[-2.0, 0.0], [0.0, -3.0]]\n'
                 'upper = [[-1.0, 0.0], [0.0, -3.0]]\nB = [[0.0], [1.0]]\n')
    code = main(["analyze", str(f)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert ": A.B: unknown key" in err[0] and "[A] header" in err[0]


def test_d17_bode_without_crossovers_says_so(tmp_path, capsys):
    """D17: plot bode printed "gain margin inf dB (infx) at w = nan" for a loop whose phase
    never reaches −180°; it now says there is no phase (or gain) crossover."""
    p, k = tmp_path / "p.toml", tmp_path / "k.toml"
    p.write_text("alpha = 1.0\nC = [[1.0]]\nA = [[-1.0]]\nB = [[1.0]]\n")
    k.write_text("order = 0\nD_C = [[-0.5]]\n")  # L = 0.5 / (s + 1): |L| < 1, phase > −90°
    code = main(["plot", "bode", str(p), str(k), "-o", str(tmp_path / "b.png")])
    out = capsys.readouterr().out
    assert code == 0 and "no phase crossover" in out and "no gain crossover" in out
    assert "nan" not in out and "inf" not in out


def test_d19_verify_and_margin_accept_python_control_controllers():
    """D19: folmi.verify(plant, control.ss(...)) raised TypeError although the frequency
    tools accept LTI controllers; a StateSpace or TransferFunction is now the controller
    with its matrices (s read as s^α), with the same verdict as the Controller."""
    import control
    from conftest import paper_controller, paper_plant

    p, k = paper_plant(1), paper_controller(1, 1)
    ref = folmi.verify(p, k, samples=50, budget=0)
    v = folmi.verify(p, k.to_statespace(), samples=50, budget=0)
    assert v.verdict == ref.verdict == "certified"
    tf = control.ss2tf(control.ss(-1.0, 1.0, 1.0, -0.1))
    assert folmi.verify(p, tf, samples=50, budget=0).verdict in ("certified", "violated",
                                                                 "inconclusive")
    static = folmi.Controller.static([[-26.0]])
    m = folmi.robust_margin(p, static.to_statespace(), budget=2)
    assert m.critical_member is None or m.upper >= m.lower
    with pytest.raises(TypeError, match="StateSpace"):
        folmi.verify(p, "k.toml")


def test_every_public_name_has_an_api_page():
    """D15: each name exported by ``folmi`` is documented: its defining module has a page
    in docs/api (``.. automodule::``), listed in the index, and the object a docstring."""
    import importlib
    import inspect
    import re

    import folmi

    api = Path(__file__).resolve().parent.parent / "docs" / "api"
    index = (api / "index.rst").read_text()
    pages = {}
    for rst in api.glob("*.rst"):
        for mod in re.findall(r"^\.\. automodule:: (\S+)", rst.read_text(), re.M):
            pages[mod] = rst.stem
    missing = []
    for name in folmi.__all__:
        if name == "__version__":
            continue
        obj = getattr(folmi, name)
        mod = obj.__name__ if inspect.ismodule(obj) else obj.__module__
        page = pages.get(mod) or next(  # or a documented package that re-exports it
            (p for m, p in pages.items() if name in getattr(importlib.import_module(m),
                                                             "__all__", ())), None)
        if page is None or not re.search(rf"^\s+{page}$", index, re.M) or not obj.__doc__:
            missing.append(f"{name} ({mod})")
    assert not missing, missing


def test_iterative_design_never_returns_worse_than_initial():
    """D11: with no LMI certificate found, the iterations' best iterate (by the LMI's t)
    was returned even when its worst margin was below the user's ``initial`` controller's
    (Example 2, n_c = 1, the paper's controller: -0.0442 against -0.0388 rad at the
    vertices before the fix)."""
    plant = folmi.load_plant(EXAMPLES / "paper-example-2.toml")
    k0 = folmi.load_controller(EXAMPLES / "paper-table-2-nc1.toml", plant)
    v0 = folmi.verify(plant, k0, samples=0, budget=0)
    r = folmi.design(plant, 1, method="iterative", initial=k0, samples=0, max_iter=3,
                     time_limit=6, homotopy=False, search=False)
    assert r.verification.worst_vertex_margin >= v0.worst_vertex_margin - 1e-12


def test_non_minimal_controllers_are_reported_for_every_order(tmp_path, capsys):
    """D18: with --orders, the 'not minimal' warning was printed once (the same text for
    every order whose equivalent controller has order 0)."""
    from folmi.cli import main

    p = tmp_path / "p.toml"
    p.write_text(SMALL_PLANT)
    assert main(["design", str(p), "--orders", "1-2", "--quiet", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    designs = out.split("LMI (auto, n_c = ")[1:]
    reduced = [d for d in designs if "\n  reduced: an equivalent controller" in d]
    assert len(reduced) == 2  # both designs are non-minimal (each reduces to order 0) ...
    assert all("is not minimal" in d for d in reduced)  # ... and each says so


def test_shifted_margins_are_labelled_and_decay_rate_is_printed(tmp_path, capsys):
    """D8/D9/D20: verify --decay printed margins of the shifted system with no label and
    no slowest-mode / decay-rate line; the design's spec table did not say that an
    objective's value is not a requested one."""
    from conftest import SMALL_CONTROLLER

    from folmi.cli import main

    p, k = tmp_path / "p.toml", tmp_path / "k.toml"
    p.write_text(SMALL_PLANT)
    k.write_text(SMALL_CONTROLLER)
    assert main(["verify", str(p), str(k), "--decay", "1", "--samples", "20", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "region verified: eigenvalues of A_cl + 1 I" in out
    assert "slowest mode |lambda|" in out and "decay rate" in out
    assert main(["verify", str(p), str(k), "--samples", "20", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "region verified" not in out and "slowest mode |lambda|" in out
    main(["design", str(p), "--order", "0", "--objective", "decay", "--objective-budget", "3",
          "--samples", "20", "--quiet"])
    out = capsys.readouterr().out
    assert "decay*" in out and "the value the decay objective reached" in out
