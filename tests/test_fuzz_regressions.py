"""Regressions found by the fuzz of the command line (tools/fuzz.py, issue 28): each test
is one finding, reduced to its smallest reproduction (the case numbers are those of
tools/fuzz-results.md)."""

from __future__ import annotations

import math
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


def _realization(files) -> dict:
    """The content of ``folmi realize -o`` for the small loop (Oustaloup, N = 4)."""
    import json

    import folmi
    from folmi.io import json_text
    from folmi.realization import realize

    plant = folmi.load_plant(files[0])
    return json.loads(json_text(realize(folmi.load_controller(files[1], plant), "oustaloup",
                                        plant.alpha, (1e-2, 1e3), 4).to_dict()))


def test_a_realization_band_beyond_double_range_is_refused(tmp_path, files, capsys):
    """A realisation file with band [1e-300, 1e300] ended in exit 70 (OverflowError: the
    band's width overflowed): the band is read within [1e-12, 1e12], as --band."""
    import json

    p, k = files
    data = _realization(files)
    data["band"] = [1e-300, 1e300]
    bad = tmp_path / "wide.json"
    bad.write_text(json.dumps(data))
    refused(["simulate", p, k, "--t-final", "1", "--controller-realization", bad], capsys,
            "wide.json: band: frequencies must lie in [1e-12, 1e+12]")


def test_realize_with_the_largest_order_is_finite(files):
    """realize --order 64 failed with 'SVD did not converge': Oustaloup's product of 129
    zero and pole factors overflowed (inf / inf = nan); the factors are now taken in pairs."""
    import numpy as np

    from folmi.realization import integrator_approximation

    w = np.logspace(-2, 3, 200)
    F64 = integrator_approximation(0.8, "oustaloup", (1e-2, 1e3), 64)(1j * w)
    F32 = integrator_approximation(0.8, "oustaloup", (1e-2, 1e3), 32)(1j * w)
    assert np.all(np.isfinite(F64))
    inside = (w > 0.3) & (w < 30)  # a decade and a half inside the band's edges
    assert np.max(np.abs(F64 / (1j * w) ** -0.8 - 1)[inside]) < 0.05
    assert np.max(np.abs(F64 / F32 - 1)) < 0.02
    import folmi
    from folmi.realization import realize

    plant = folmi.load_plant(files[0])
    real = realize(folmi.load_controller(files[1], plant), "oustaloup", 0.8, (1e-2, 1e3), 64)
    assert real.states == 129 and real.error.gain_db < 0.1
    assert math.isfinite(real.operator_error.gain_db)


def test_statespace_response_is_exact_and_bounded(monkeypatch):
    """Reading a realisation with 300 states took about 6 minutes: python-control evaluated
    C (sI - A)^-1 B with one solve per frequency.  The response is now by residues when
    the eigenvectors are well conditioned, by solves otherwise, whose cost is estimated
    first (ValueError beyond MAX_RESPONSE_SECONDS)."""
    import control
    import numpy as np

    import folmi.realization as R

    w = np.logspace(-3, 3, 120)
    for method in ("oustaloup", "matsuda"):  # matsuda: eigenvectors of condition 1e29
        F = R.integrator_approximation(0.8, method, (1e-2, 1e2), 16).to_ss()
        ours = R.statespace_response(F.A, F.B, F.C, F.D, 1j * w)
        theirs = np.moveaxis(F(1j * w, squeeze=False), -1, 0)
        assert np.max(np.abs(ours - theirs) / np.abs(theirs)) < 1e-9
    rng = np.random.default_rng(0)
    n = 120
    A = -2 * np.eye(n) + 0.01 * rng.standard_normal((n, n))
    sys = control.ss(A, np.ones((n, 1)), np.ones((1, n)), 0)
    ours = R.statespace_response(sys.A, sys.B, sys.C, sys.D, 1j * w[:3])  # residues: fast
    assert np.allclose(ours, np.moveaxis(sys(1j * w[:3], squeeze=False), -1, 0), rtol=1e-9)
    n = 150
    jordan = np.eye(n, k=1) - np.eye(n)  # defective: no well-conditioned eigenvectors
    with pytest.raises(ValueError, match="24,001 solves of size 150"):
        R.statespace_response(jordan, np.ones((n, 1)), np.ones((1, n)), 0,
                              1j * np.logspace(-12, 12, 24_001))


def test_simulating_a_realization_too_large_is_refused_up_front(tmp_path, files, capsys):
    """simulate with a 300-state realisation ran the mixed-order solver for minutes and
    gigabytes (about 100 n^2 bytes per step): its cost is estimated before it starts
    (here 32 states and 100,000 steps: 10 GB)."""
    import json

    import numpy as np

    p, k = files
    data = _realization(files)
    n = 30
    A = -2 * np.eye(n) + 0.01 * np.random.default_rng(0).standard_normal((n, n))
    data["system"] = {"A": A.tolist(), "B": np.ones((n, 1)).tolist(),
                      "C": np.zeros((1, n)).tolist(), "D": [[-0.5]], "dt": 0}
    data["state_map"] = {"C": np.zeros((1, n)).tolist(), "D": [[0.0]]}
    big = tmp_path / "big.json"
    big.write_text(json.dumps(data))
    refused(["simulate", p, k, "--t-final", "1", "--steps", "100000",
             "--controller-realization", big, "--csv", tmp_path / "s.csv"], capsys,
            "big.json", "32 states", "100,000 steps",
            "of memory", "--steps")
    assert not (tmp_path / "s.csv").exists()


def test_plot_sweep_with_order_on_an_axis_and_no_panels(tmp_path, capsys):
    """plot sweep --x order on results where only order and scale vary ended in exit 70
    (pandas: 'No group keys passed!'): one line now, naming the option (fuzz case 832)."""
    pytest.importorskip("dask.distributed")
    import csv

    from folmi.sweep import COLUMNS

    out = tmp_path / "s.csv"
    with out.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for order in (0, 1):
            for scale in (0.5, 1.0):
                row = dict.fromkeys(COLUMNS, "")
                row.update(plant="p.toml", plant_name="p", task="verify", order=order,
                           scale=scale, alpha=0.8, seed=0, verdict="certified")
                w.writerow([row[c] for c in COLUMNS])
    for axis in ("--x", "--y"):
        refused(["plot", "sweep", out, "-o", tmp_path / "m.png", axis, "order"], capsys,
                f"{axis}: order", "one more input that varies")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.csv"]


def test_plot_response_never_overwrites_a_controller(tmp_path, files, capsys):
    """plot response -o link.png, link.png a symbolic link to the controller file, replaced
    the controller with the figure (exit 0; fuzz case 98 of the --exec run): the outputs
    were checked against the plant and a 'controller', but response takes 'controllers'."""
    p, k = files
    link = tmp_path / "link.png"
    link.symlink_to(k.name)
    before = k.read_bytes()
    refused(["plot", "response", p, k, "-o", link, "--steps", "20"], capsys, "--output",
            "link.png", "is an input file")
    assert k.read_bytes() == before and link.is_symlink()


def test_python_member_names_take_ascii_digits_only():
    """resolve_member(plant, None, "vertex:٣") returned vertex 3 (int() takes Arabic-Indic
    digits); the command line refused it, the Python API did not."""
    from conftest import paper_plant

    from folmi.simulation import resolve_member

    plant = paper_plant(1)
    import numpy as np

    for bad in ("vertex:٣", "sample:٣", "vertex:3٣"):
        with pytest.raises(ValueError, match="ASCII"):
            resolve_member(plant, None, bad)
    A, B, label = resolve_member(plant, None, "vertex:3")
    assert label == "vertex 3" and np.array_equal(A, plant.vertex(3)[0])
