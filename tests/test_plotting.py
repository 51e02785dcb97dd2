"""Figures: headless rendering, boundary angles read back from the artists, eigenvalue counts,
time responses equal to the simulation, and the ``folmi plot`` command."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import PathCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from folmi import Controller, IntervalMatrix, IntervalPlant, closed_loop_batch, verify  # noqa: E402
from folmi.cli import main  # noqa: E402
from folmi.plotting import (  # noqa: E402
    plot_eigenvalues,
    plot_response,
    save_figure,
)
from folmi.simulation import simulate_closed_loop  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def small_plant(alpha: float) -> IntervalPlant:
    """3 states, 1 input, 1 output, 3 uncertain entries (8 vertices); unstable open loop."""
    A_lo = np.array([[0.2, 1.0, 0.0], [-2.0, -0.5, 1.0], [0.0, 0.0, -3.0]])
    A_hi = A_lo.copy()
    A_hi[0, 0], A_hi[1, 0] = 0.6, -1.5
    B_lo = np.array([[0.0], [1.0], [1.0]])
    B_hi = B_lo.copy()
    B_hi[1, 0] = 1.4
    return IntervalPlant(alpha, IntervalMatrix(A_lo, A_hi), IntervalMatrix(B_lo, B_hi),
                         np.array([[1.0, 0.0, 0.0]]), name=f"small alpha={alpha}")


def ctrl1() -> Controller:
    return Controller([[-2.0]], [[0.5]], [[-0.3]], [[-2.0]])


def ray_angles(res) -> list[float]:
    out = []
    for ray in res.boundary:
        x, y = ray.get_xdata(), ray.get_ydata()
        assert (x[0], y[0]) == (0.0, 0.0)  # rays start at the origin
        out.append(float(np.arctan2(y[-1] - y[0], x[-1] - x[0])))
    return sorted(out)


@pytest.mark.parametrize("alpha", [0.5, 0.75, 1.0, 1.2, 1.7])
def test_boundary_rays_and_unstable_sector(alpha):
    plant = small_plant(alpha)
    res = plot_eigenvalues(plant, ctrl1(), samples=5)
    phi = alpha * np.pi / 2
    assert ray_angles(res) == pytest.approx([-phi, phi], abs=1e-12)
    # the shaded polygon is the sector |arg λ| < απ/2 (beyond the visible window)
    path = res.sector.get_path()
    xmax = max(abs(v) for v in (*res.ax.get_xlim(), *res.ax.get_ylim()))
    for r in (0.5, xmax):
        for ang, inside in ((0.0, True), (phi - 0.05, True), (-(phi - 0.05), True),
                            (phi + 0.05, False), (-(phi + 0.05), False), (np.pi, False)):
            z = r * np.exp(1j * ang)
            assert path.contains_point((z.real, z.imag)) is inside, (alpha, r, ang)
    if alpha > 1:  # the unstable sector reaches into the left half-plane
        z = np.exp(1j * (np.pi / 2 + (phi - np.pi / 2) / 2))
        assert z.real < 0 and path.contains_point((z.real, z.imag))
    else:
        assert not path.contains_point((-0.5, 0.01))


def test_counts_and_values_of_plotted_eigenvalues():
    plant = small_plant(0.8)
    ctrl = ctrl1()
    res = plot_eigenvalues(plant, ctrl, samples=7, seed=3)
    members = 1 + plant.vertex_count + 7
    assert (res.vertices, res.samples, res.members) == (8, 7, members)
    assert len(res.open_loop.get_offsets()) == res.open_loop_eigenvalues.size == members * 3
    assert len(res.closed_loop.get_offsets()) == res.closed_loop_eigenvalues.size == members * 4
    # the plotted points are the eigenvalues of the family, computed independently here
    A0, B0 = plant.nominal()
    Av, Bv = plant.vertices()
    As, Bs = plant.sample(7, 3)
    A_all, B_all = np.concatenate([A0[None], Av, As]), np.concatenate([B0[None], Bv, Bs])
    want = np.sort_complex(np.linalg.eigvals(closed_loop_batch(A_all, B_all, plant.C, ctrl))
                           .ravel())
    pts = res.closed_loop.get_offsets()
    got = np.sort_complex(pts[:, 0] + 1j * pts[:, 1])
    assert np.allclose(got, want)
    pts = res.open_loop.get_offsets()
    got = np.sort_complex(pts[:, 0] + 1j * pts[:, 1])
    assert np.allclose(got, np.sort_complex(np.linalg.eigvals(A_all).ravel()))
    # closed-loop eigenvalues in the unstable sector are ringed, and only those
    bad = want[np.abs(np.angle(want)) < 0.8 * np.pi / 2]
    ringed = 0 if res.unstable is None else len(res.unstable.get_offsets())
    assert ringed == bad.size


def test_unstable_closed_loop_eigenvalues_are_ringed():
    plant = small_plant(1.2)
    weak = Controller.static([[0.0]])  # the open loop itself: unstable
    res = plot_eigenvalues(plant, weak, samples=0)
    pts = res.unstable.get_offsets()
    angles = np.abs(np.arctan2(pts[:, 1], pts[:, 0]))
    assert pts.shape[0] > 0 and np.all(angles < 1.2 * np.pi / 2)
    cl = res.closed_loop_eigenvalues
    assert pts.shape[0] == np.count_nonzero(np.abs(np.angle(cl)) < 1.2 * np.pi / 2)
    assert plot_eigenvalues(plant, weak, samples=0, mark_unstable=False).unstable is None


def test_layout_open_loop_only_and_vertex_limit():
    plant = small_plant(1.3)
    res = plot_eigenvalues(plant, samples=4, vertex_limit=4)  # 8 vertices > 4: left out
    assert res.closed_loop is None and res.closed_loop_eigenvalues.size == 0
    assert res.vertices == 0 and res.members == 5
    assert len(res.open_loop.get_offsets()) == 15
    ax = res.ax
    assert ax.get_aspect() == 1.0
    assert "Re" in ax.get_xlabel() and "Im" in ax.get_ylabel()
    labels = [t.get_text() for t in res.legend.get_texts()]
    assert len(labels) == 3 and any("open loop" in t for t in labels)
    # every eigenvalue lies inside the axes window
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    eig = res.open_loop_eigenvalues
    assert np.all((eig.real > x0) & (eig.real < x1) & (eig.imag > y0) & (eig.imag < y1))
    with pytest.raises(ValueError):
        plot_eigenvalues(plant, open_loop=False)


def test_uses_given_axes_and_never_shows(monkeypatch, tmp_path):
    import matplotlib.pyplot as plt

    from folmi.plotting import detached_figures

    def no_show(*a, **k):
        raise AssertionError("show() called")

    monkeypatch.setattr(plt, "show", no_show)
    plt.close("all")
    fig = Figure()
    ax = fig.add_subplot()
    plant = small_plant(0.9)
    res = plot_eigenvalues(plant, ctrl1(), ax=ax, samples=3)
    assert res.ax is ax and plt.get_fignums() == []  # the given axes: pyplot untouched
    with detached_figures():  # batch use: nothing registered with pyplot
        detached = plot_response(plant, ctrl1(), steps=50, t_final=2.0)
    assert plt.get_fignums() == [] and detached.ax.figure is not None
    resp = plot_response(plant, ctrl1(), steps=50, t_final=2.0)
    # a new figure is pyplot's current one (as python-control's plots): plt.savefig and
    # Jupyter see it
    assert plt.get_fignums() == [resp.ax.figure.number] and plt.gcf() is resp.ax.figure
    plt.savefig(tmp_path / "current.png", dpi=20)
    assert (tmp_path / "current.png").read_bytes().startswith(b"\x89PNG")
    (tmp_path / "current.png").unlink()
    for suffix, magic in ((".png", b"\x89PNG"), (".svg", b"<?xml"), (".pdf", b"%PDF")):
        path = tmp_path / f"fig{suffix}"
        save_figure(resp.ax.figure, path, dpi=40)
        assert path.read_bytes().startswith(magic)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.pdf", "fig.png", "fig.svg"]
    with pytest.raises(ValueError, match="unknown figure type"):
        save_figure(fig, tmp_path / "fig.bmp")
    assert not (tmp_path / "fig.bmp").exists()


def test_response_lines_are_the_simulation():
    plant = small_plant(1.2)
    c0 = Controller.static([[-2.5]])
    c1 = ctrl1()
    res = plot_response(plant, [c0, c1], t_final=3.0, steps=120, x0=[1.0, 0.0, -1.0],
                        labels=["static", "dynamic"])
    assert len(res.axes) == 2 and res.ax is res.axes[0]  # one panel per output, one for u
    assert res.axes[0].get_ylabel() == "output $y_{1}(t)$"
    assert res.axes[1].get_ylabel() == "input $u_1(t)$"
    assert [len(o) for o in res.output_lines] == [1, 1]
    assert [len(u) for u in res.input_lines] == [1, 1]
    assert res.state_lines == [[], []]
    for ctrl, out, inp in zip([c0, c1], res.output_lines, res.input_lines, strict=True):
        sim = simulate_closed_loop(plant, ctrl, "nominal", t_final=3.0, steps=120,
                                   x0=[1.0, 0.0, -1.0])
        assert out[0].axes is res.axes[0] and inp[0].axes is res.axes[1]
        assert np.allclose(out[0].get_xdata(), sim.time)
        assert np.array_equal(out[0].get_ydata(), sim.outputs.reshape(-1))
        assert np.array_equal(inp[0].get_ydata(), sim.inputs.reshape(-1))
    # u = D_C y for the static gain: the input panel really shows u
    assert np.allclose(res.input_lines[0][0].get_ydata(),
                       -2.5 * res.output_lines[0][0].get_ydata())
    assert res.output_lines[0][0].get_color() != res.output_lines[1][0].get_color()
    texts = [t.get_text() for t in res.legend.get_texts()]
    assert texts == ["static: nominal", "dynamic: nominal"]  # one entry per controller
    res_all = plot_response(plant, c1, states="all", t_final=1.0, steps=20)
    assert len(res_all.axes) == 3 and len(res_all.state_lines[0]) == 4
    assert res_all.ax is res_all.axes[1]  # the outputs panel
    sim = simulate_closed_loop(plant, c1, t_final=1.0, steps=20)  # default x0: ones, zeros
    for j, ln in enumerate(res_all.state_lines[0]):
        assert np.array_equal(ln.get_ydata(), sim.states[j])
    assert sim.states[:, 0].tolist() == [1.0, 1.0, 1.0, 0.0]


def test_response_members_in_the_legend():
    plant = small_plant(0.7)
    c0, c1 = ctrl1(), Controller.static([[2.0]])  # worst members: vertex 3, vertex 0
    res = plot_response(plant, [c0, c1], member="worst", samples=30, seed=1, t_final=2.0,
                        steps=60)
    texts = [t.get_text() for t in res.legend.get_texts()]
    kinds = []
    for ctrl, out, text, member in zip([c0, c1], res.output_lines, texts, res.members,
                                       strict=True):
        v = verify(plant, ctrl, samples=30, seed=1, certificate=False)
        sim = simulate_closed_loop(plant, ctrl, v.worst_member, t_final=2.0, steps=60)
        assert np.array_equal(out[0].get_ydata(), sim.outputs.reshape(-1))
        assert member == f"worst: {v.worst_kind}, margin {v.worst_margin:.4g} rad"
        assert text == f"$n_c$ = {ctrl.order}: {member}"
        kinds.append(v.worst_kind)
    assert kinds[0] != kinds[1]  # the two controllers' worst members differ, and say so
    for spec, want in (("vertex:3", "vertex 3"), ("sample:5", "sample (seed 5)")):
        r = plot_response(plant, c1, member=spec, t_final=1.0, steps=20)
        assert r.members == [want] and r.legend.get_texts()[0].get_text().endswith(want)
        A, B = plant.vertex(3) if spec == "vertex:3" else (m[0] for m in plant.sample(1, 5))
        sim = simulate_closed_loop(plant, c1, (A, B), t_final=1.0, steps=20)
        assert np.array_equal(r.output_lines[0][0].get_ydata(), sim.outputs.reshape(-1))
    with pytest.raises(ValueError, match="member must be nominal"):
        plot_response(plant, [c0], member="best")
    with pytest.raises(ValueError):
        plot_response(plant, [c0], labels=["a", "b"])
    with pytest.raises(ValueError):
        plot_response(plant, [])


def test_response_into_a_given_axes_outputs_only():
    plant = small_plant(0.9)
    fig = Figure(figsize=(6, 4))
    ax, other = fig.subplots(1, 2)
    res = plot_response(plant, [ctrl1(), Controller.static([[-2.5]])], ax=ax, t_final=1.0,
                        steps=20)
    assert res.ax is ax and res.axes == [ax]
    assert res.input_lines == [[], []] and len(other.lines) == 0
    assert len(ax.lines) == 2 + 1  # one output per controller and the zero line
    assert res.legend.axes is ax and res.legend._loc == 0  # small axes: inside, "best"


def test_dense_clouds_and_legend_placement():
    from folmi.plotting import DENSE_POINTS, cloud_style

    sizes = [cloud_style(k, 10.0, 0.6) for k in (100, 500, 2000, DENSE_POINTS + 1, 10**6)]
    assert sizes[0] == sizes[1] == (10.0, 0.6)
    assert sizes[1][1] > sizes[2][1] > sizes[3][1] > sizes[4][1] == 0.12  # alpha falls
    assert sizes[2][0] == 10.0 and sizes[3][0] == 4.0  # smaller markers above DENSE_POINTS
    plant = small_plant(1.2)
    res = plot_eigenvalues(plant, ctrl1(), samples=2000)  # 2009 members: 8036 points
    n_cl = res.closed_loop_eigenvalues.size
    assert n_cl > DENSE_POINTS
    size, alpha = cloud_style(n_cl, 10.0, 0.6)
    assert res.closed_loop.get_alpha() == pytest.approx(alpha) and alpha < 0.3
    assert res.closed_loop.get_sizes()[0] == pytest.approx(size)
    assert res.legend._loc != 0 and res.legend.get_bbox_to_anchor() is not None  # below
    fig = Figure(figsize=(8, 3))
    a1, a2 = fig.subplots(1, 2)
    small = plot_eigenvalues(plant, ctrl1(), ax=a1, samples=3)
    assert small.legend._loc == 0  # loc="best": no room below a small axes in a grid
    dots = [h for h in small.legend.legend_handles if isinstance(h, PathCollection)]
    assert len(dots) >= 2 and all(h.get_alpha() == 1.0 for h in dots)  # legend opaque


# ------------------------------------------------------------------------------------- CLI


def ex(name: str) -> str:
    return str(EXAMPLES / name)


def test_cli_plot_eigenvalues_and_response(tmp_path, capsys):
    out = tmp_path / "eig.png"
    code = main(["plot", "eigenvalues", ex("paper-example-2.toml"), ex("paper-table-2-nc3.toml"),
                 "-o", str(out), "--samples", "10", "--dpi", "40", "--title", "Fig. 3"])
    assert code == 0 and out.read_bytes().startswith(b"\x89PNG")
    assert "4107 members" in capsys.readouterr().out  # nominal + 4096 vertices + 10
    out = tmp_path / "ol.svg"
    assert main(["plot", "eigenvalues", ex("paper-example-1.toml"), "-o", str(out),
                 "--samples", "0"]) == 0
    assert out.read_text().lstrip().startswith("<?xml")
    out = tmp_path / "resp.pdf"
    code = main(["plot", "response", ex("paper-example-1.toml"), ex("paper-table-1-nc0.toml"),
                 ex("paper-table-1-nc1.toml"), "-o", str(out), "--t-final", "2",
                 "--steps", "50", "--x0", "1,0,-1", "--member", "worst", "--samples", "20"])
    assert code == 0 and out.read_bytes().startswith(b"%PDF")
    out = tmp_path / "v.png"
    capsys.readouterr()
    code = main(["plot", "response", ex("paper-example-1.toml"), ex("paper-table-1-nc1.toml"),
                 "-o", str(out), "--t-final", "1", "--steps", "20", "--x0", "-1 0 2",
                 "--member", "vertex:3", "--states", "plant", "--dpi", "40"])
    assert code == 0 and out.read_bytes().startswith(b"\x89PNG")
    assert "paper-table-1-nc1.toml: vertex 3" in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temp left


@pytest.mark.parametrize("args, problem", [
    (["eigenvalues", "P", "-o", "{tmp}/x.bmp"], "unknown figure type"),
    (["eigenvalues", "P", "-o", "{tmp}/missing/x.png"], "does not exist"),
    (["eigenvalues", "{tmp}/nope.toml", "-o", "{tmp}/x.png"], "cannot read"),
    (["eigenvalues", "P", "-o", "{tmp}/x.png", "--dpi", "0"], "--dpi"),
    (["eigenvalues", "P", "-o", "{tmp}/x.png", "--no-open-loop"], "needs a controller"),
    (["response", "P", "C", "-o", "{tmp}/x.png", "--x0", "1,2"], "--x0"),
    (["response", "P", "C", "-o", "{tmp}/x.png", "--t-final", "-1"], "--t-final"),
    (["response", "P", "C", "-o", "{tmp}/x.png", "--dx0", "1,0,0"], "--dx0"),
    (["response", "P", "C", "-o", "{tmp}/x.png", "--labels", "a,b"], "--labels"),
    (["response", "P", "C", "-o", "{tmp}/x.png", "--member", "corner"], "--member: member must"),
    (["response", "P", "C", "-o", "{tmp}/x.png", "--member", "vertex:9999"], "--member"),
    (["response", "P", "C", "-o", "{tmp}/x.png", "--x0", "1 0 x"], "--x0: expected numbers"),
    (["response", "P", "P2", "-o", "{tmp}/x.png"], "D_C"),
])
def test_cli_plot_bad_input(tmp_path, capsys, args, problem):
    (tmp_path / "wide.toml").write_text("order = 0\nD_C = [[1.0, 2.0]]\n")
    subst = {"P": ex("paper-example-1.toml"), "C": ex("paper-table-1-nc1.toml"),
             "P2": str(tmp_path / "wide.toml")}
    argv = ["plot"] + [subst.get(a, a.format(tmp=tmp_path)) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert problem in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.glob("x.*")) and not list(tmp_path.glob(".x.*"))
