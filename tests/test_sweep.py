"""folmi sweep (issue 15): grids on Dask agree with single calls; error rows; --resume;
a scheduler and a worker started with the ``dask`` command; bad options; the map."""

from __future__ import annotations

import csv
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES
from matplotlib.colors import to_hex

import folmi
from folmi.cli import main
from folmi.io import InputError, controller_from_dict
from folmi.sweep import (
    COLUMNS,
    ERROR_EXIT,
    VERDICT_COLORS,
    choose_axes,
    parse_orders,
    parse_values,
    plot_sweep,
    read_results,
    scaled_plant,
)

pd = pytest.importorskip("pandas")
distributed = pytest.importorskip("distributed")

EX1 = str(EXAMPLES / "paper-example-1.toml")
EX2 = str(EXAMPLES / "paper-example-2.toml")
NC0 = str(EXAMPLES / "paper-table-1-nc0.toml")
SAMPLES = 200
SCALES = [0.5, 1.0, 1.5]


@pytest.fixture(scope="module")
def client():
    """A real LocalCluster: 2 worker processes on loopback."""
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None,
                                       scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    c = distributed.Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


@pytest.fixture(scope="module")
def paper_sweep(client, tmp_path_factory):
    """Example 1, orders 0-1, 3 scalings, method paper; the CSV it wrote."""
    out = tmp_path_factory.mktemp("sweep") / "paper.csv"
    df = folmi.sweep([EX1], orders="0-1", scale=SCALES, methods=["paper"], client=client,
                     out=out, samples=SAMPLES, recheck={"samples": 300, "seed": 7})
    return df, out


def _margin(x) -> float | None:
    return None if x is None or np.isnan(x) else float(x)


def _approx(x):
    return None if x is None else pytest.approx(x, rel=1e-6, abs=1e-9)


# --- the grid and its rows agree with single calls ------------------------------------------

def test_sweep_rows_agree_with_direct_design_and_verify(paper_sweep):
    df, _ = paper_sweep
    plant = folmi.load_plant(EX1)
    assert df.attrs["sweep"]["workers"] == 2
    assert df.attrs["sweep"]["ran"] == 6 and df.attrs["sweep"]["errors"] == 0
    assert list(zip(df["order"], df["scale"], strict=True)) == \
        [(o, s) for o in (0, 1) for s in SCALES]
    assert set(df["method"]) == {"paper"} and set(df["task"]) == {"design"}
    assert set(df["alpha"]) == {plant.alpha} and set(df["samples"]) == {SAMPLES}
    for _, row in df.iterrows():
        p = scaled_plant(plant, row["scale"])
        r = folmi.design(p, int(row["order"]), method="paper", samples=SAMPLES, seed=0)
        assert row["lmi_status"] == r.status
        if r.controller is None:  # no controller: a row without verdict or margins
            assert (row["verdict"], row["exit_code"], row["controller"]) == ("none", 4, "")
            assert np.isnan(row["worst_margin"])
            continue
        assert row["verdict"] == str(r.verdict)
        assert _margin(row["worst_margin"]) == _approx(r.verification.worst_margin)
        assert _margin(row["nominal_margin"]) == _approx(r.verification.nominal_margin)
        ctrl = controller_from_dict(json.loads(row["controller"]))
        assert ctrl.order == row["order"]
        np.testing.assert_allclose(ctrl.D_C, r.controller.D_C, rtol=1e-6)
        # the controller in the row is the one whose verification the row holds
        v = folmi.verify(p, ctrl, samples=SAMPLES, seed=0)
        assert row["verdict"] == str(v.verdict)
        assert _margin(row["worst_margin"]) == _approx(v.worst_margin)
        assert row["exit_code"] == {"certified": 0, "violated": 1, "inconclusive": 3}[
            row["verdict"]]
        if row["verdict"] == "certified":
            again = folmi.verify(p, ctrl, samples=300, seed=7)
            assert row["recheck_verdict"] == str(again.verdict)
        else:
            assert row["recheck_verdict"] == ""
    assert (df["verdict"] == "certified").any()
    # the scalings do change the plant: margins differ between the scalings
    assert df.groupby("order")["worst_margin"].nunique().min() > 1 or \
        df.groupby("order")["verdict"].nunique().min() > 1


def test_sweep_file_holds_the_same_rows(paper_sweep):
    df, out = paper_sweep
    with open(out, newline="") as fh:
        header = next(csv.reader(fh))
    assert tuple(header) == COLUMNS
    back = read_results(out)
    pd.testing.assert_frame_equal(back, df.reset_index(drop=True), check_exact=False)


def test_scaled_plant_is_the_box_about_the_midpoint():
    plant = folmi.load_plant(EX1)
    assert np.array_equal(scaled_plant(plant, 1.0).A.lower, plant.A.lower)
    half = scaled_plant(plant, 0.5, alpha=0.9)
    assert half.alpha == 0.9 and half.name == plant.name
    np.testing.assert_allclose(half.A.midpoint, plant.A.midpoint)
    np.testing.assert_allclose(half.B.radius, 0.5 * plant.B.radius)
    np.testing.assert_allclose(half.A.radius, 0.5 * plant.A.radius)
    assert scaled_plant(plant, 0.0).is_certain


def test_verify_task_and_alpha_axis_agree_with_verify(client):
    ctrl = folmi.load_controller(NC0)
    df = folmi.sweep([EX1, EX2], task="verify", controller=NC0, scale=[1.0, 2.0],
                     alpha="0.7:0.8:2", client=client, samples=SAMPLES)
    assert len(df) == 2 * 2 * 2 and set(df["controller_file"]) == {NC0}
    assert set(df["alpha"]) == {0.7, 0.8} and set(df["method"]) == {""}
    for _, row in df.iterrows():
        p = scaled_plant(folmi.load_plant(row["plant"]), row["scale"], row["alpha"])
        v = folmi.verify(p, ctrl, samples=SAMPLES, seed=0)
        assert (row["verdict"], row["order"]) == (str(v.verdict), 0)
        assert _margin(row["worst_margin"]) == _approx(v.worst_margin)
        assert row["certificate"] == v.certificate.kind


def test_a_task_that_raises_is_an_error_row(client, tmp_path):
    out = tmp_path / "err.csv"
    # "vertex" refuses 2^11 vertices above vertex_limit: a ValueError inside the task
    df = folmi.sweep(EX1, orders=[0], scale=[1.0], methods=["vertex"], vertex_limit=1024,
                     samples=0, client=client, out=out)
    (row,) = df.to_dict("records")
    assert row["verdict"] == "error" and row["exit_code"] == ERROR_EXIT
    assert row["error"].startswith("ValueError") and "vertex" in row["error"]
    assert read_results(out)["error"].tolist() == [row["error"]]
    assert df.attrs["sweep"]["errors"] == 1


@pytest.mark.skipif(hasattr(folmi, "robust_margin"), reason="robust_margin exists")
def test_margin_task_without_robust_margin_gives_error_rows(client):
    df = folmi.sweep(EX1, task="margin", controller=NC0, scale=[0.5, 1.0], client=client)
    assert len(df) == 2 and set(df["verdict"]) == {"error"}
    assert all("robust_margin is not available" in e for e in df["error"])


def test_margin_row_holds_robust_margin_bounds(monkeypatch):
    """The margin task's row: lower and upper of folmi.robust_margin, its verdict."""
    from types import SimpleNamespace

    from folmi.sweep import build_grid, run_task

    calls = []

    def fake(plant, controller, seed=None):
        calls.append((plant.A.radius.max(), controller.order, seed))
        return SimpleNamespace(lower=0.25, upper=float("inf"), verdict="inconclusive")

    monkeypatch.setattr(folmi, "robust_margin", fake, raising=False)
    (task,) = build_grid(EX1, scale=[0.5], task="margin", controller=NC0, seed=3)
    row = run_task(task)
    assert (row["margin_lower"], row["margin_upper"]) == (0.25, float("inf"))
    assert (row["verdict"], row["exit_code"], row["error"]) == ("inconclusive", 3, None)
    radius = folmi.load_plant(EX1).A.radius.max()
    assert calls == [(pytest.approx(0.5 * radius), 0, 3)]


# --- resume ---------------------------------------------------------------------------------

def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _write(path: Path, rows: list[dict], tail: str = "") -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        fh.write(tail)


def test_resume_skips_finished_rows(client, tmp_path, capsys):
    out, summary = tmp_path / "r.csv", tmp_path / "summary.json"
    addr = client.scheduler.address
    base = ["sweep", EX1, "--orders", "0", "--methods", "paper", "--samples", str(SAMPLES),
            "--out", str(out), "--scheduler", addr, "--quiet"]
    assert main([*base, "--scale", "0.5,1,1.5"]) == 0
    first = _rows(out)
    assert [r["scale"] for r in first] == ["0.5", "1.0", "1.5"]
    # as if interrupted: row 1.5 missing, row 1.0 an error, a record cut in the middle;
    # row 0.5 is marked so that a rerun of it would show
    first[0]["worker"] = "kept-by-resume"
    first[1].update(verdict="error", error="RuntimeError: boom", exit_code="5")
    _write(out, first[:2], tail=first[2]["plant"] + ',"Exam')
    capsys.readouterr()
    assert main([*base, "--scale", "0.5:1.5:3,2", "--resume", "--json", str(summary)]) == 0
    assert "1 rows already in" in capsys.readouterr().out
    rows = _rows(out)
    assert [r["scale"] for r in rows] == ["0.5", "1.0", "1.5", "2.0"]
    assert rows[0]["worker"] == "kept-by-resume"  # not run again
    assert all(r["verdict"] != "error" and r["worker"] != "kept-by-resume" for r in rows[1:])
    facts = json.loads(summary.read_text())
    assert (facts["tasks"], facts["ran"], facts["kept"], facts["errors"]) == (4, 3, 1, 0)
    # everything present: nothing runs, and no cluster is needed
    assert main([*base[:-3], "--scale", "0.5:1.5:3,2", "--resume", "--quiet", "--json",
                 str(summary), "--scheduler", "tcp://127.0.0.1:9"]) == 0
    assert json.loads(summary.read_text())["ran"] == 0
    assert len(_rows(out)) == 4


# --- a scheduler and a worker started with the dask command ---------------------------------

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def test_sweep_on_dask_scheduler_and_worker_commands(tmp_path):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    log = open(tmp_path / "dask.log", "w")
    procs = []
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port",
             str(port), "--no-dashboard", "--dashboard-address", "127.0.0.1:0"],
            stdout=log, stderr=log))
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "worker", addr, "--host", "127.0.0.1",
             "--nworkers", "1", "--nthreads", "1", "--no-dashboard", "--dashboard-address",
             "127.0.0.1:0", "--local-directory", str(tmp_path / "worker")],
            stdout=log, stderr=log))
        out = tmp_path / "remote.csv"
        done = subprocess.run(
            [sys.executable, "-m", "folmi", "sweep", EX1, EX2, "--task", "verify",
             "--controller", NC0, "--scale", "0.5,1", "--samples", str(SAMPLES), "--out",
             str(out), "--scheduler", addr, "--quiet"],
            capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr + (tmp_path / "dask.log").read_text()
        assert f"scheduler {addr} (1 workers)" in done.stdout
        df = read_results(out)
        assert len(df) == 4
        ctrl = folmi.load_controller(NC0)
        for _, row in df.iterrows():
            p = scaled_plant(folmi.load_plant(row["plant"]), row["scale"])
            v = folmi.verify(p, ctrl, samples=SAMPLES, seed=0)
            assert row["verdict"] == str(v.verdict)
            assert _margin(row["worst_margin"]) == _approx(v.worst_margin)
    finally:
        for proc in reversed(procs):
            _stop(proc)
        log.close()
    assert all(proc.poll() is not None for proc in procs)


# --- bad options: one line, exit 2, nothing written, no cluster -----------------------------

@pytest.mark.parametrize("extra, needle", [
    (["--scale", "0.5:2"], "--scale: expected START:STOP:COUNT"),
    (["--scale", "-1"], "--scale: scalings must be >= 0"),
    (["--alpha", "0.5:2.5:3"], "--alpha: must satisfy 0 < alpha < 2"),
    (["--orders", "1-x"], "--orders: expected integers"),
    (["--methods", "paper,magic"], "--methods: unknown method 'magic'"),
    (["--task", "verify"], "--controller: required for --task verify"),
    (["--task", "margin"], "--controller: required for --task margin"),
    (["--controller", NC0], "--controller: only for --task verify or margin"),
    (["--task", "verify", "--controller", NC0, "--orders", "1"], "--orders: does not apply"),
    (["--samples", "-1"], "--samples: must be >= 0"),
    (["--workers", "0"], "--workers: must be >= 1"),
    (["--scheduler", "tcp://nohost"], "--scheduler: expected tcp://HOST:PORT"),
    (["--out", "no/such/folder/x.csv"],
     "--out: no/such/folder/x.csv: folder 'no/such/folder' does not exist"),
    (["--out", "results.txt"], "--out: unknown file type '.txt'"),
    (["--json", "no/such/folder/s.json"], "--json: folder"),
])
def test_bad_options_exit_2_before_any_cluster(extra, needle, tmp_path, monkeypatch, capsys):
    import folmi.sweep as sw

    def no_cluster(*a, **k):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(sw, "_connect", no_cluster)
    monkeypatch.chdir(tmp_path)
    args = ["sweep", EX1, "--out", "out.csv", *extra]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err
    assert list(tmp_path.iterdir()) == []


def test_unwritable_out(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:  # root may write in ro/; nobody creates files in /sys
        where = ro if not os.access(ro, os.W_OK) else Path("/sys")
        assert main(["sweep", EX1, "--out", str(where / "x.csv")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--out" in err[0] and "/sys" in err[0]
        assert not (where / "x.csv").exists()
    finally:
        ro.chmod(0o700)


def test_bad_plant_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("alpha = 3\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "x.csv")]) == 2
    assert "bad.toml" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_api_raises_input_error():
    with pytest.raises(InputError, match="--methods"):
        folmi.sweep(EX1, methods="nope")
    with pytest.raises(InputError, match="twice"):
        folmi.sweep([EX1, EX1])


def test_parse_values_and_orders():
    assert parse_values("0.5:2:7", "--scale") == [0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0]
    assert parse_values("1.2", "--alpha") == [1.2]
    assert parse_values("0.1:0.3:3,1", "--scale") == [0.1, 0.2, 0.3, 1.0]
    assert parse_orders("0-2") == [0, 1, 2] and parse_orders("0,2") == [0, 2]
    for bad in ("1:2", "a", "1:2:0", "1:2:3:4", "nan"):
        with pytest.raises(InputError):
            parse_values(bad, "--scale")
    with pytest.raises(InputError):
        parse_orders("2-0")


def test_folmi_sweep_is_callable_and_import_is_light():
    import folmi.sweep as module

    assert folmi.sweep is module and callable(folmi.sweep)
    code = ("import sys, folmi, folmi.cli; folmi.cli.build_parser(); "
            "print(sorted(m for m in ('dask', 'distributed', 'pandas') if m in sys.modules)); "
            "f = folmi.sweep; print(callable(f), f is sys.modules['folmi.sweep'])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert done.stdout.split("\n")[:2] == ["[]", "True True"], done.stderr


# --- the robustness map ---------------------------------------------------------------------

def test_plot_sweep_map(paper_sweep, tmp_path, capsys):
    df, out = paper_sweep
    png = tmp_path / "map.png"
    assert main(["plot", "sweep", str(out), "-o", str(png)]) == 0
    assert png.stat().st_size > 1000
    assert "x scale, y plant, 2 panels" in capsys.readouterr().out
    fig = plot_sweep(df)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in axes] == ["n_c = 0", "n_c = 1"]
    for ax, (_, g) in zip(axes, df.groupby("order"), strict=True):
        assert len(ax.patches) == len(g)  # one cell per row
        texts = sorted(t.get_text() for t in ax.texts)
        assert texts == sorted("no K" if np.isnan(m) else f"{m:+.3f}" for m in g["worst_margin"])
        colors = [to_hex(patch.get_facecolor()) for patch in ax.patches]
        assert colors == [VERDICT_COLORS[v] for v in g["verdict"]]


def test_choose_axes():
    rows = [{"scale": s, "alpha": a, "plant_name": "p", "method": "auto", "order": o}
            for s in (0.5, 1) for a in (0.7, 0.9) for o in (0, 1)]
    df = pd.DataFrame(rows)
    assert choose_axes(df) == ("scale", "alpha", ["order"])
    assert choose_axes(df, x="alpha", y="scale") == ("alpha", "scale", ["order"])
    two = pd.DataFrame([{**r, "plant_name": n, "alpha": a} for r in rows[::2]
                        for n, a in (("p", 0.7), ("q", 1.2))])
    assert choose_axes(two) == ("scale", "plant", ["order"])  # each plant's own α
    with pytest.raises(InputError):
        choose_axes(df, x="scale", y="scale")


def test_parquet_round_trip(paper_sweep, tmp_path):
    pytest.importorskip("pyarrow")
    df, _ = paper_sweep
    from folmi.sweep import _Writer

    path = tmp_path / "r.parquet"
    w = _Writer(path, [])
    w.start()
    w.finish(df.to_dict("records"))
    pd.testing.assert_frame_equal(read_results(path), df.reset_index(drop=True))


def test_progress_lines(capsys):
    from folmi.sweep import _Progress

    bar = _Progress(4, 1, True)
    bar.update(2, 0, final=True)
    bar.update(4, 1, final=True)
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("folmi sweep: 2/4 tasks done") and "ETA" in err[0]
    assert "1 rows kept" in err[0]
    assert err[1].startswith("folmi sweep: 4/4 tasks done (1 error)") and "ETA" not in err[1]


# --- timing never changes a number; a local cluster's warnings stay quiet (issue 27, D1-D4) ---

def _timing_plant():
    """α = 1, two states, three uncertain entries: the iterative method certifies it after
    three LMI iterations, and a search cut short by a clock returns another controller."""
    from folmi.models import IntervalMatrix, IntervalPlant

    A0, dA = np.array([[-0.8, -2.0], [0.6, 0.7]]), np.array([[0.0, 0.6], [0.0, 0.0]])
    B0, dB = np.array([[-0.3], [0.4]]), np.array([[0.03], [0.04]])
    return IntervalPlant(1.0, IntervalMatrix(A0 - dA, A0 + dA), IntervalMatrix(B0 - dB, B0 + dB),
                         np.array([[1.7, 1.1]]), "timing")


def test_sweep_numbers_do_not_depend_on_timing(client, monkeypatch):
    """Two runs of one small sweep give the same numbers, the second on a 'machine' so
    loaded that every clock reading is an hour later (tasks in this process, on threads):
    design budgets count LMI steps, not seconds.  With the former 60 s time limit the
    second run stopped the local search at once and returned another controller."""
    import types

    from folmi.synthesis.iterative import continuation, driver, steps

    plant = _timing_plant()
    kw = dict(orders=[0], scale=[1.0], methods=["iterative"], samples=SAMPLES,
              options={"homotopy": False})
    first = folmi.sweep([plant], client=client, **kw)
    t = [0.0]

    def hour_later() -> float:
        t[0] += 3600.0
        return t[0]

    slow = types.SimpleNamespace(perf_counter=hour_later)
    for mod in (driver, continuation, steps):
        monkeypatch.setattr(mod, "time", slow, raising=False)
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=1,
                            dashboard_address=None) as threads:
        second = folmi.sweep([plant], client=threads, **kw)
    assert first.loc[0, "verdict"] == "certified"
    same = ["verdict", "exit_code", "lmi_status", "nominal_margin", "worst_margin",
            "worst_vertex_margin", "worst_sample_margin", "certificate", "controller"]
    assert first[same].to_dict("records") == second[same].to_dict("records")


def test_sweep_keeps_distributed_warnings_off_its_output(caplog, monkeypatch):
    """D1-D4: `folmi sweep` printed "distributed.nanny - WARNING - Worker process still
    alive after 4.0 seconds, killing".  While a sweep runs its own LocalCluster, warnings
    of distributed's loggers are not printed (errors are), and the cluster's worker
    processes are started with silence_logs=ERROR."""
    import logging

    from folmi import sweep as sw

    nanny = logging.getLogger("distributed.nanny")
    with sw._quiet_distributed():
        nanny.warning("still alive after 4.0 seconds")
        nanny.error("a real error")
    nanny.warning("outside the sweep")
    said = [r.getMessage() for r in caplog.records if r.name == "distributed.nanny"]
    assert said == ["a real error", "outside the sweep"]
    seen = {}

    class FakeCluster:
        def __init__(self, **kwargs):
            seen.update(kwargs)

    monkeypatch.setattr(distributed, "LocalCluster", FakeCluster)
    monkeypatch.setattr(distributed, "Client", lambda cluster: ("client", cluster))
    import dask.distributed

    monkeypatch.setattr(dask.distributed, "LocalCluster", FakeCluster)
    monkeypatch.setattr(dask.distributed, "Client", lambda cluster: ("client", cluster))
    c, cluster, owned = sw._connect(None, None, 1, 1.0)
    assert owned and isinstance(cluster, FakeCluster)
    assert seen["silence_logs"] == logging.ERROR and seen["n_workers"] == 1
