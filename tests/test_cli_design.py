"""CLI options of `folmi design` beyond the paper: goals, forwarding of verification settings."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import EXAMPLES as EX

import folmi
from folmi.cli import main

P1 = str(EX / "paper-example-1.toml")


@pytest.mark.parametrize("args", [
    ["--method", "paper", "--stability-margin", "nan"],
    ["--method", "exact", "--gain-bound", "-5"],
    ["--stability-margin", "-0.1"],
    ["--gain-bound", "0"],
    ["--gain-bound", "nan"],
])
def test_bad_goal_options_exit_2(args, capsys, tmp_path):
    out = tmp_path / "r.json"
    code = main(["design", P1, "--order", "0", *args, "--json", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and not out.exists()


def test_stability_margin_goal_is_met_on_the_whole_family(tmp_path, capsys):
    out, ctrl = tmp_path / "r.json", tmp_path / "k.toml"
    code = main(["design", P1, "--order", "0", "--stability-margin", "0.2", "--quiet",
                 "--samples", "2000", "--json", str(out), "--controller-out", str(ctrl)])
    assert code == 0
    d = json.loads(out.read_text())
    assert d["verification"]["verdict"] == "certified"
    assert [a["method"] for a in d["design"]["attempts"]][0] == "paper"
    plant = folmi.load_plant(P1)
    k = folmi.load_controller(ctrl, plant)
    As, Bs = plant.vertices()
    Acl = folmi.closed_loop_batch(As, Bs, plant.C, k)
    eig = np.linalg.eigvals(Acl)
    assert np.abs(np.angle(eig)).min() - plant.alpha * np.pi / 2 >= 0.2 - 1e-9


def test_verification_settings_reach_the_method(tmp_path):
    out = tmp_path / "r.json"
    code = main(["design", P1, "--order", "0", "--samples", "321", "--seed", "4", "--quiet",
                 "--json", str(out)])
    assert code == 0
    v = json.loads(out.read_text())["verification"]
    assert v["samples_checked"] == 321 and v["seed"] == 4
