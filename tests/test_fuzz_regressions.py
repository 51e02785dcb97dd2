"""Regressions found by the fuzz of the command line (tools/fuzz.py, issue 28): each test
is one finding, reduced to its smallest reproduction (the case numbers are those of
tools/fuzz-results.md)."""

from __future__ import annotations

import warnings

import pytest
from conftest import SMALL_CONTROLLER, SMALL_PLANT

from folmi.cli import main


def refused(argv, capsys, *fragments) -> str:
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse's own one-line usage error
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err and "Warning" not in err, err
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


@pytest.fixture
def files(tmp_path):
    plant, ctrl = tmp_path / "p.toml", tmp_path / "k.toml"
    plant.write_text(SMALL_PLANT)
    ctrl.write_text(SMALL_CONTROLLER)
    return plant, ctrl


def test_realize_refuses_a_loop_too_large_before_checking_it(tmp_path, files, capsys):
    """realize on a plant with an entry 1e150 (--check nominal) printed three numpy
    RuntimeWarnings, then 'ctrl.toml: SVD did not converge' (fuzz case 150)."""
    _, k = files
    big = tmp_path / "big.toml"
    big.write_text(SMALL_PLANT.replace("upper = [[0.0], [1.2]]", "upper = [[0.0], [1e150]]"))
    line = refused(["realize", big, k, "-o", tmp_path / "r.json", "--header",
                    tmp_path / "r.h", "--check", "nominal"], capsys,
                   "big.toml, ", "k.toml: ", "too large to analyse in double precision",
                   "plant entries up to 1e+150")
    assert "SVD" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.toml", "k.toml", "p.toml"]


def test_numpy_warnings_never_reach_the_terminal(files, capsys, monkeypatch):
    """A refusal is one line: numpy's RuntimeWarnings (they name folmi's source lines) are
    not printed by any command, and the caller's warning filters are restored after."""
    import numpy as np

    import folmi.cli.analyze
    from folmi.io import InputError

    def run(args):
        np.array([1e308]) * 10  # overflow: a RuntimeWarning
        raise InputError(args.plant, "", "a problem")

    monkeypatch.setattr(folmi.cli.analyze, "run", run)
    with warnings.catch_warnings(record=True) as caught:  # what would be printed
        warnings.simplefilter("always")
        refused(["analyze", files[0]], capsys, "p.toml: a problem")
        assert caught == []
        np.array([1e308]) * 10
    assert [w.category for w in caught] == [RuntimeWarning]


@pytest.mark.parametrize("argv, option", [
    (["simulate", "{p}", "{k}", "--t-final", "1", "--member", "vertex:٣"], "--member"),
    (["plot", "response", "{p}", "{k}", "-o", "{d}/r.png", "--member", "sample:٣"],
     "--member"),
    (["plot", "bode", "{p}", "{k}", "-o", "{d}/b.png", "--members", "samples:٣"],
     "--members"),
    (["realize", "{p}", "{k}", "-o", "{d}/r.json", "--check", "samples:٣"], "--check"),
])
def test_member_names_take_ascii_digits_only(tmp_path, files, capsys, argv, option):
    """simulate --member vertex:٣ simulated vertex 3 (int() takes Arabic-Indic digits;
    fuzz case 24); so did --members samples:٣ and --check samples:٣."""
    p, k = files
    argv = [a.format(p=p, k=k, d=tmp_path) for a in argv]
    refused(argv, capsys, option, "ASCII")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["k.toml", "p.toml"]


def test_family_names_in_python_take_ascii_digits_only(files):
    import folmi
    from folmi.frequency import members

    plant = folmi.load_plant(files[0])
    assert members(plant, "vertex:3")[2] == ["vertex:3"]
    for spec in ("vertex:٣", "samples:٣", "sample:١"):
        with pytest.raises(ValueError, match="must be an integer"):
            members(plant, spec)
