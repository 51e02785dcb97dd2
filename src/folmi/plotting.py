"""Figures: eigenvalues of the interval family against the Matignon boundary, and closed-loop
time responses (the paper's Figures 1-4).

Every function draws on the matplotlib ``Axes`` it is given, or on a new figure, and returns
the artists it drew; none calls ``show()``.  New figures are made through pyplot, as
python-control's plots are: ``plt.savefig``, ``plt.gcf()`` and Jupyter see them.  Inside
:func:`detached_figures` (the command line and the report use it) they are plain
``Figure`` objects that pyplot never holds, for batch work in any backend.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

from .defaults import FIGURE_FORMATS as _FORMATS
from .defaults import SEARCH_VERTEX_LIMIT as DEFAULT_VERTEX_LIMIT
from .models import Controller, IntervalPlant, closed_loop_batch, iter_chunks

__all__ = [
    "BodePlot",
    "RealizationPlot",
    "plot_bode",
    "plot_realized_response",
    "OPEN_LOOP_COLOR",
    "CLOSED_LOOP_COLOR",
    "RESPONSE_COLORS",
    "EigenvaluePlot",
    "ResponsePlot",
    "family_members",
    "plot_eigenvalues",
    "plot_response",
    "new_axes",
    "new_figure",
    "detached_figures",
    "FIGURE_FORMATS",
    "save_figure",
]

# Okabe-Ito colours: distinguishable with the common colour-vision deficiencies
OPEN_LOOP_COLOR = "#D55E00"  # vermillion
CLOSED_LOOP_COLOR = "#0072B2"  # blue
SECTOR_COLOR = "#9e9e9e"
RESPONSE_COLORS = ["#000000", "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9"]
STATE_STYLES = ["-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3))]


FIGURE_FORMATS = _FORMATS
MAX_PIXELS = 10**8  # a PNG of at most 100 million pixels (400 MB while it is drawn)
MAX_SIDE = 2**16 - 1  # pixels on one side (matplotlib's Agg refuses more)


def check_pixels(fig: Figure, dpi: float, fmt: str = "png") -> None:
    """ValueError if ``fig`` at ``dpi`` would be a raster image too large to draw (more than
    MAX_PIXELS pixels or MAX_SIDE on a side); vector formats are not rasterised."""
    if fmt != "png":
        return
    w, h = (float(v) * float(dpi) for v in fig.get_size_inches())
    if w * h > MAX_PIXELS or max(w, h) > MAX_SIDE:
        raise ValueError(f"the figure would be {w:,.0f} x {h:,.0f} pixels at {dpi:g} dpi, "
                         f"more than a PNG is drawn with (at most {MAX_PIXELS / 1e6:.0f} "
                         f"million pixels, {MAX_SIDE:,} on a side): lower the dpi")


def save_figure(fig: Figure, path: str | os.PathLike, dpi: float = 150) -> None:
    """Save ``fig`` to ``path`` (PNG, SVG or PDF by the suffix), atomically, with the one
    writer of :mod:`folmi.io` (a device or FIFO is written in place, never replaced).
    ValueError for an unknown suffix or a PNG too large (:func:`check_pixels`)."""
    import io as _io

    from .io import write_bytes_atomic

    p = Path(path)
    fmt = FIGURE_FORMATS.get(p.suffix.lower())
    if fmt is None:
        raise ValueError(f"unknown figure type {p.suffix!r} (use .png, .svg or .pdf)")
    check_pixels(fig, dpi, fmt)
    buf = _io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    write_bytes_atomic(p, buf.getvalue())


_DETACHED = contextvars.ContextVar("folmi_detached_figures", default=False)


@contextlib.contextmanager
def detached_figures():
    """Within this block, new figures are pyplot-free ``Figure`` objects (nothing to close,
    nothing shown; for scripts that save many figures)."""
    token = _DETACHED.set(True)
    try:
        yield
    finally:
        _DETACHED.reset(token)


def new_figure(figsize: tuple[float, float] = (6.4, 6.0)) -> Figure:
    """A new figure (inches), constrained layout: a pyplot figure (the current one, shown
    by Jupyter; never ``show()``-n here), or a detached one inside :func:`detached_figures`."""
    if _DETACHED.get():
        return Figure(figsize=figsize, layout="constrained")
    import matplotlib.pyplot as plt

    return plt.figure(figsize=figsize, layout="constrained")


def new_axes(figsize: tuple[float, float] = (6.4, 6.0)) -> Axes:
    """One Axes on a :func:`new_figure`."""
    return new_figure(figsize).add_subplot()


@dataclass
class EigenvaluePlot:
    """What :func:`plot_eigenvalues` drew, and the eigenvalues it drew."""

    ax: Axes
    open_loop: PathCollection | None
    closed_loop: PathCollection | None
    unstable: PathCollection | None  # rings around closed-loop eigenvalues in the sector
    boundary: list[Line2D]  # the rays arg λ = +απ/2 and arg λ = −απ/2
    sector: Polygon  # the unstable sector |arg λ| < απ/2 (clipped to a large disc)
    legend: Legend | None
    open_loop_eigenvalues: np.ndarray  # complex, flat
    closed_loop_eigenvalues: np.ndarray  # complex, flat (empty without a controller)
    vertices: int  # vertices of the box included in the family (0 if too many)
    samples: int  # random interior members included

    @property
    def members(self) -> int:
        return self.vertices + self.samples + 1  # + the nominal member


def family_members(
    plant: IntervalPlant,
    samples: int = 200,
    seed: int | None = 0,
    vertex_limit: int = DEFAULT_VERTEX_LIMIT,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Nominal member, all vertices (if 2^k <= vertex_limit) and seeded random members.

    Returns (As, Bs, number of vertices included).
    """
    A0, B0 = plant.nominal()
    parts_A, parts_B = [A0[None]], [B0[None]]
    nv = 0
    if not plant.is_certain and plant.vertex_count <= vertex_limit:
        Av, Bv = plant.vertices()
        parts_A.append(Av)
        parts_B.append(Bv)
        nv = len(Av)
    if samples and not plant.is_certain:
        As, Bs = plant.sample(samples, seed)
        parts_A.append(As)
        parts_B.append(Bs)
    return np.concatenate(parts_A), np.concatenate(parts_B), nv


def _check_family_memory(plant: IntervalPlant, controller: Controller | None, samples: int,
                         vertex_limit: int) -> None:
    """ValueError (before anything is drawn) if the members and their closed loops would
    need more than folmi.defaults.MEMORY_BUDGET bytes."""
    from .defaults import MEMORY_BUDGET

    n, l = plant.n, plant.l
    N = n + (controller.order if controller is not None else 0)
    members = 1 + samples + (plant.vertex_count if plant.vertex_count <= vertex_limit else 0)
    need = 8.0 * members * (n * n + n * l + (2 * N * N if controller is not None else 0))
    if need > MEMORY_BUDGET:
        raise ValueError(f"the figure's {members:,} members need about {need / 2**30:.1f} GB "
                         f"(limit {MEMORY_BUDGET / 2**30:.0f} GB): lower samples "
                         "(--samples) or vertex_limit")


def _eigenvalues(Ms: np.ndarray, chunk: int = 16384) -> np.ndarray:
    if Ms.shape[-1] == 0:
        return np.zeros(0, dtype=complex)
    return np.concatenate([np.linalg.eigvals(Ms[s]).ravel() for s in iter_chunks(len(Ms), chunk)])


def _sector_polygon(phi: float, radius: float, points: int = 181) -> np.ndarray:
    """Vertices of {|arg λ| < phi, |λ| < radius}: origin, then an arc from −phi to +phi."""
    t = np.linspace(-phi, phi, points)
    arc = radius * np.column_stack([np.cos(t), np.sin(t)])
    return np.vstack([[0.0, 0.0], arc])


def _limits(
    values: np.ndarray, pad: float = 0.08, ratio: tuple[float, float] = (1.0, 1.35)
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis limits holding every value and the origin, padded, symmetric about the real
    axis, widened so that width / height lies in ``ratio`` (equal aspect stays readable)."""
    re = np.concatenate([values.real, [0.0]])
    im = np.concatenate([np.abs(values.imag), [0.0]])
    x0, x1 = float(re.min()), float(re.max())
    y1 = float(im.max())
    span = max(x1 - x0, 2 * y1, 1e-6)
    x0, x1, y1 = x0 - pad * span, x1 + pad * span, y1 + pad * span
    width, height = x1 - x0, 2 * y1
    if width < ratio[0] * height:
        grow = (ratio[0] * height - width) / 2
        x0, x1 = x0 - grow, x1 + grow
    elif width > ratio[1] * height:
        y1 = width / ratio[1] / 2
    return (x0, x1), (-y1, y1)


DENSE_POINTS = 5000  # above this many points in a cloud the markers shrink


def cloud_style(points: int, size: float, alpha: float) -> tuple[float, float]:
    """(marker size, opacity) of a scatter cloud of ``points`` points: ``size`` and
    ``alpha`` up to 500 points; then the opacity falls like 1/sqrt(points) (down to 0.12),
    and above DENSE_POINTS the marker area is divided by 2.5."""
    a = alpha if points <= 500 else max(alpha * (500 / points) ** 0.5, 0.12)
    return (size / 2.5 if points > DENSE_POINTS else size), a


def plot_eigenvalues(
    plant: IntervalPlant,
    controller: Controller | None = None,
    ax: Axes | None = None,
    samples: int = 200,
    seed: int | None = 0,
    vertex_limit: int = DEFAULT_VERTEX_LIMIT,
    open_loop: bool = True,
    title: str | None = None,
    legend: bool = True,
    open_loop_color: str = OPEN_LOOP_COLOR,
    closed_loop_color: str = CLOSED_LOOP_COLOR,
    controller_label: str | None = None,
    mark_unstable: bool = True,
    legend_outside: bool | None = None,
) -> EigenvaluePlot:
    """Eigenvalues of the interval family and the stability boundary |arg λ| = απ/2.

    The family is the nominal member, every vertex of the box (when 2^k <= vertex_limit)
    and ``samples`` seeded uniform interior members.  Open-loop eigenvalues (of A) are drawn
    in one colour, closed-loop eigenvalues (of A_cl, eq. 20, for the same members) in
    another; the rays arg λ = ±απ/2 are drawn and the unstable sector |arg λ| < απ/2 is
    shaded (for α > 1 it reaches into the left half-plane).  With ``mark_unstable``,
    closed-loop eigenvalues inside the unstable sector are ringed (the counterexamples;
    no other point is ringed).  Dense clouds stay readable: the markers' opacity falls with
    the number of points (:func:`cloud_style`) and above ``DENSE_POINTS`` points the markers
    are smaller.  ``legend_outside``: the legend below the axes (True), inside at
    ``loc="best"`` (False), or (None, default) below only when the axes are the figure's
    only axes and at least 3.5 inches high.
    """
    if samples < 0:
        raise ValueError("samples must be >= 0")
    if controller is not None:
        controller.check_fits(plant)
    if controller is None and not open_loop:
        raise ValueError("nothing to plot: no controller and open_loop=False")
    _check_family_memory(plant, controller, samples, vertex_limit)
    ax = new_axes() if ax is None else ax
    alpha = plant.alpha
    phi = alpha * np.pi / 2
    As, Bs, nv = family_members(plant, samples, seed, vertex_limit)
    ns = len(As) - 1 - nv
    family = f"nominal + {nv} vertices + {ns} random members"

    ol_eig = _eigenvalues(As) if open_loop else np.zeros(0, dtype=complex)
    cl_eig = np.zeros(0, dtype=complex)
    if controller is not None:
        cl_eig = _eigenvalues(closed_loop_batch(As, Bs, plant.C, controller))
    every = np.concatenate([ol_eig, cl_eig])
    (x0, x1), (y0, y1) = _limits(every)
    radius = 20 * max(abs(x0), abs(x1), abs(y0), abs(y1), 1.0)

    sector = Polygon(_sector_polygon(phi, radius), closed=True, facecolor=SECTOR_COLOR,
                     edgecolor="none", alpha=0.22, zorder=0,
                     label=r"unstable sector $|\arg\lambda| < \alpha\pi/2$")
    ax.add_patch(sector)
    ax.axhline(0.0, color="0.6", lw=0.6, zorder=0.5)
    ax.axvline(0.0, color="0.6", lw=0.6, zorder=0.5)
    rays = []
    for sign in (1, -1):
        end = radius * np.exp(1j * sign * phi)
        (ray,) = ax.plot([0.0, end.real], [0.0, end.imag], color="black", lw=1.3, ls="--",
                         zorder=1,
                         label=rf"boundary $\arg\lambda = \pm\alpha\pi/2$ ($\alpha$ = {alpha:g})"
                         if sign == 1 else None)
        rays.append(ray)

    ol_art = cl_art = bad_art = None
    if open_loop:
        size, alpha_ol = cloud_style(ol_eig.size, 14.0, 0.7)
        ol_art = ax.scatter(ol_eig.real, ol_eig.imag, s=size, marker="x",
                            linewidths=0.8 if size > 8 else 0.5,
                            color=open_loop_color, alpha=alpha_ol, zorder=2, rasterized=True,
                            label=f"open loop: eig(A), {family}")
    if controller is not None:
        name = controller_label or f"$n_c$ = {controller.order}"
        ol_note = "" if open_loop else f", {family}"
        size, alpha_cl = cloud_style(cl_eig.size, 10.0, 0.6)
        cl_art = ax.scatter(cl_eig.real, cl_eig.imag, s=size, marker="o", linewidths=0,
                            color=closed_loop_color, alpha=alpha_cl, zorder=3, rasterized=True,
                            label=rf"closed loop: eig($A_{{cl}}$), {name}{ol_note}")
        bad = cl_eig[np.abs(np.angle(cl_eig)) < phi]
        if mark_unstable and bad.size:
            rsize = 26.0 if bad.size <= 50 else 16.0  # many rings: smaller, thinner, lighter
            ralpha = 1.0 if bad.size <= 50 else min(cloud_style(bad.size, 1.0, 0.6)[1] * 1.5, 0.6)
            bad_art = ax.scatter(bad.real, bad.imag, s=rsize, marker="o", facecolors="none",
                                 edgecolors="black", linewidths=0.45 if bad.size <= 50 else 0.3,
                                 alpha=ralpha, zorder=4,
                                 label=f"closed loop in the unstable sector: {bad.size} "
                                       "eigenvalues")

    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(r"Re $\lambda$")
    ax.set_ylabel(r"Im $\lambda$")
    ax.grid(True, lw=0.4, alpha=0.5)
    if title is not None:
        ax.set_title(title)
    leg = None
    if legend:
        outside = _legend_has_room(ax) if legend_outside is None else legend_outside
        if outside:  # below the axes, so that it never hides an eigenvalue
            leg = ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize="small",
                            frameon=False)
        else:
            leg = ax.legend(loc="best", fontsize="x-small", framealpha=0.85)
        for handle in leg.legend_handles:  # legend markers opaque, whatever the cloud's alpha
            if isinstance(handle, PathCollection):
                handle.set_alpha(1.0)
    return EigenvaluePlot(ax, ol_art, cl_art, bad_art, rays, sector, leg, ol_eig, cl_eig, nv,
                          ns)


@dataclass
class ResponsePlot:
    """What :func:`plot_response` drew.

    ``ax``: the first panel (the outputs; the only one when an ``ax`` was given); ``axes``:
    every panel, top to bottom (the states panel if requested, one per output y_i, then
    the inputs u); ``lines``: per controller, every line drawn for it, in panel order;
    ``output_lines`` / ``input_lines`` / ``state_lines``: the same per kind (one line per
    signal); ``members``: the member each response used (the label of
    :func:`folmi.simulation.resolve_member`, e.g. ``nominal``, ``vertex 3``,
    ``worst: vertex 17 (margin -0.01)``), also in the legend.
    """

    ax: Axes
    lines: list[list[Line2D]]
    responses: list  # SimulationResult, one per controller
    members: list[str] = field(default_factory=list)  # which member each response used
    legend: Legend | None = None
    axes: list[Axes] = field(default_factory=list)
    output_lines: list[list[Line2D]] = field(default_factory=list)
    input_lines: list[list[Line2D]] = field(default_factory=list)
    state_lines: list[list[Line2D]] = field(default_factory=list)


def _legend_has_room(ax: Axes) -> bool:
    """A legend fits below the axes: they are the figure's only axes and at least 3.5
    inches high (otherwise it goes inside, ``loc="best"``)."""
    fig = ax.figure
    height = ax.get_position().height * fig.get_size_inches()[1]
    return len(fig.axes) == 1 and height >= 3.5


def plot_response(
    plant: IntervalPlant,
    controllers: Controller | Sequence[Controller],
    ax: Axes | None = None,
    member: str | tuple = "nominal",
    labels: Sequence[str] | None = None,
    t_final: float = 10.0,
    steps: int = 2000,
    x0: Sequence[float] | None = None,
    dx0: Sequence[float] | None = None,
    states: str | None = None,
    samples: int = 2000,
    seed: int | None = 0,
    method: str = "auto",
    title: str | None = None,
    legend: bool = True,
    colors: Sequence[str] | None = None,
) -> ResponsePlot:
    """Closed-loop outputs y(t) and control inputs u(t) for one or several controllers.

    Without ``ax``: a new figure with one panel per output y_i and one panel for the inputs
    u (all u_j, one line style each), sharing the time axis; ``states`` = ``"plant"``
    (x1..xn) or ``"all"`` (plus the controller states) adds a states panel on top.  With
    ``ax``: only the outputs are drawn, into that axes (one line style per output).

    ``member``: the syntax of :func:`folmi.simulation.resolve_member` (``"nominal"``,
    ``"worst"``, ``"vertex:I"``, ``"sample:SEED"`` or a tuple (A, B)); ``"worst"`` is,
    for each controller, the member with the smallest Matignon margin found by
    :func:`folmi.verify` (vertices and ``samples`` random members, ``seed``), so it may
    differ between controllers: the legend names each controller's member.  Each
    controller has its own colour.  x0 defaults to ones for the plant states (a plant-sized
    x0 starts the controller at 0); dx0 = x'(0) for 1 < α < 2.  ``method``: as in
    :func:`folmi.simulation.simulate` (``auto``: the exact Mittag-Leffler solution).
    The legend (one entry per controller) goes below the figure's only axes when they are
    large enough, otherwise inside (``loc="best"``).
    """
    from .simulation import resolve_member, simulate_closed_loop

    if isinstance(controllers, Controller):
        controllers = [controllers]
    controllers = list(controllers)
    if not controllers:
        raise ValueError("plot_response needs at least one controller")
    if states not in (None, "plant", "all"):
        raise ValueError(f"states must be None, 'plant' or 'all', got {states!r}")
    if labels is not None and len(labels) != len(controllers):
        raise ValueError(f"{len(labels)} labels for {len(controllers)} controllers")
    for c in controllers:
        c.check_fits(plant)
    m, l = plant.m, plant.l
    if ax is None:
        rows = m + 1 + (states is not None)
        fig = new_figure((7.0, 2.0 + 1.6 * rows))
        axes = list(np.atleast_1d(fig.subplots(rows, 1, sharex=True)))
    else:
        axes = [ax]
    state_ax = axes[0] if states is not None and ax is None else None
    out_axes = [ax] * m if ax is not None else axes[-m - 1:-1]
    u_ax = None if ax is not None else axes[-1]
    colors = list(colors or RESPONSE_COLORS)
    x0 = np.ones(plant.n) if x0 is None else np.asarray(x0, dtype=float)

    all_lines, out_lines, in_lines, st_lines, responses, members = [], [], [], [], [], []
    handles = []
    for i, ctrl in enumerate(controllers):
        A, B, which = resolve_member(plant, ctrl, member, samples, seed)
        members.append(which)
        resp = simulate_closed_loop(plant, ctrl, (A, B), t_final=t_final, steps=steps, x0=x0,
                                    dx0=dx0, method=method)
        responses.append(resp)
        name = labels[i] if labels is not None else f"$n_c$ = {ctrl.order}"
        color = colors[i % len(colors)]
        lw = max(2.4 - 0.6 * i, 1.1)  # earlier controllers wider: coinciding curves stay visible
        style = {"color": color, "lw": lw}
        sl, ol, il = [], [], []
        if state_ax is not None:
            X = np.atleast_2d(resp.states)
            count = plant.n if states == "plant" else X.shape[0]
            for j in range(count):
                (ln,) = state_ax.plot(resp.time, X[j], ls=STATE_STYLES[j % len(STATE_STYLES)],
                                      **style)
                sl.append(ln)
        Y = np.asarray(resp.outputs).reshape(m, -1)
        for j in range(m):
            ls = STATE_STYLES[j % len(STATE_STYLES)] if ax is not None else "-"
            (ln,) = out_axes[j].plot(resp.time, Y[j], ls=ls, **style)
            ol.append(ln)
        if u_ax is not None:
            U = np.asarray(resp.inputs).reshape(l, -1)
            for j in range(l):
                (ln,) = u_ax.plot(resp.time, U[j], ls=STATE_STYLES[j % len(STATE_STYLES)],
                                  **style)
                il.append(ln)
        ol[0].set_label(f"{name}: {which}")
        handles.append(ol[0])
        st_lines.append(sl)
        out_lines.append(ol)
        in_lines.append(il)
        all_lines.append(sl + ol + il)

    def styles(names: list[str]) -> str:
        keys = ["solid", "dashed", "dotted", "dash-dot", "dash-dot-dot", "sparse dots"]
        return ", ".join(f"{s} {keys[k % len(keys)]}" for k, s in enumerate(names))

    for a in axes:
        a.axhline(0.0, color="0.6", lw=0.6, zorder=0.5)
        a.set_xlim(0.0, t_final)
        a.grid(True, lw=0.4, alpha=0.5)
    if state_ax is not None:
        count = len(st_lines[0])
        names = [f"$x_{{{j + 1}}}$" if j < plant.n else f"$x_{{c{j - plant.n + 1}}}$"
                 for j in range(count)]
        state_ax.set_ylabel("states" if count > 4 else "states\n" + styles(names),
                            fontsize="small")
    if ax is not None:
        ax.set_ylabel("output $y_1(t)$" if m == 1 else "outputs: " + styles(
            [f"$y_{{{j + 1}}}$" for j in range(m)]))
    else:
        for j in range(m):
            out_axes[j].set_ylabel(f"output $y_{{{j + 1}}}(t)$")
        u_ax.set_ylabel("input $u_1(t)$" if l == 1 else "inputs\n" + styles(
            [f"$u_{{{j + 1}}}$" for j in range(l)]), fontsize="medium" if l == 1 else "small")
    axes[-1].set_xlabel("time $t$")
    if title is not None:
        axes[0].set_title(title)
    leg = None
    if legend:
        ncol = 1 if len(controllers) <= 2 or member == "worst" else 2
        if ax is not None and not _legend_has_room(ax):
            leg = ax.legend(handles=handles, fontsize="small", loc="best")
        else:  # below the bottom panel: hides no curve
            leg = axes[-1].legend(handles=handles, fontsize="small", ncol=ncol,
                                  loc="upper center", bbox_to_anchor=(0.5, -0.25 if ax is None
                                                                      else -0.14),
                                  frameon=False)
    return ResponsePlot(axes[0] if state_ax is None else axes[1], all_lines, responses,
                        members, leg, axes, out_lines, in_lines, st_lines)


# ------------------------------------------------------------------------------- Bode


BODE_NOMINAL_COLOR = "#000000"
BODE_FAMILY_COLOR = "#0072B2"
BODE_MARGIN_COLOR = "#D55E00"


@dataclass
class BodePlot:
    """What :func:`plot_bode` drew, and the data it drew.

    ``axes``: (magnitude, phase); ``omega`` (W,) rad per time unit; ``nominal`` (W,) complex
    response of the drawn channel; ``magnitude_db`` / ``phase_deg``: (K, W) of the family
    members (empty without a family); ``envelope``: the shaded min-max areas; ``margins``:
    :class:`folmi.frequency.FamilyMargins` of the open loop (None for other loops or MIMO).
    """

    axes: tuple[Axes, Axes]
    omega: np.ndarray
    nominal: np.ndarray
    nominal_lines: list[Line2D]
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    envelope: list
    margins: object | None
    members: int
    loop: str
    legend: Legend | None = None


def _unwrapped_deg(H: np.ndarray, ref: np.ndarray | None = None) -> np.ndarray:
    """Phase in degrees.  Without ``ref``: unwrapped along the last axis and shifted by a
    multiple of 360° to start in (−270°, 90°].  With ``ref`` (the nominal phase): at each
    frequency the value within 180° of ``ref`` (phase is defined modulo 360°, and members
    whose gain dips near 0 may wind either way)."""
    if ref is None:
        ph = np.degrees(np.unwrap(np.angle(H), axis=-1))
        return ph - 360.0 * np.round((ph[..., :1] + 90.0) / 360.0)
    ph = np.degrees(np.angle(H))
    return ph - 360.0 * np.round((ph - ref) / 360.0)


def plot_bode(
    plant: IntervalPlant,
    controller=None,
    members: str | None = "vertices",
    *,
    loop: str | None = None,
    omega: Sequence[float] | None = None,
    axes: tuple[Axes, Axes] | None = None,
    channel: tuple[int, int] = (0, 0),
    seed: int = 0,
    vertex_limit: int = DEFAULT_VERTEX_LIMIT,
    margins: bool = True,
    title: str | None = None,
    legend: bool = True,
) -> BodePlot:
    """Bode plot of a loop of the nominal member with the envelope of a family.

    ``loop`` is ``"open"`` (L = −G K, default with a controller), ``"plant"`` (default
    without), or any loop of :func:`folmi.frequency_response`; ``members`` is a family
    (``"vertices"``, ``"samples:N"``) whose min-max envelope of gain and phase is shaded, or
    None.  For the SISO open loop the nominal gain and phase margins are marked at their
    crossover frequencies and the worst margins over the family (stable members) are listed.
    ``channel`` = (output, input) of a MIMO response.  Returns a :class:`BodePlot`.
    """
    from .frequency import default_omega, frequency_response_array, stability_margins

    loop = loop or ("open" if controller is not None else "plant")
    w = default_omega(plant, controller) if omega is None else np.asarray(omega, dtype=float)
    w, H0, _ = frequency_response_array(plant, controller, w, "nominal", loop)
    i, j = channel
    if not (0 <= i < H0.shape[1] and 0 <= j < H0.shape[2]):
        raise ValueError(f"channel {channel} outside the {H0.shape[1]} x {H0.shape[2]} response")
    h0 = H0[0, i, j]
    family = members not in (None, "nominal", "none") and loop != "controller"
    Hf = np.zeros((0, w.size), dtype=complex)
    if family:
        _, HH, _ = frequency_response_array(plant, controller, w, members, loop, seed=seed,
                                            vertex_limit=vertex_limit)
        Hf = HH[:, i, j]
    if axes is None:
        fig = new_figure((7.0, 7.0))
        ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    else:
        ax_m, ax_p = axes
    with np.errstate(divide="ignore"):
        mag0 = 20 * np.log10(np.abs(h0))
        magf = 20 * np.log10(np.abs(Hf))
    ph0 = _unwrapped_deg(h0)
    phf = _unwrapped_deg(Hf, np.broadcast_to(ph0, Hf.shape)) if family else Hf.real
    env = []
    what = {"open": "L = -G K", "plant": "G", "controller": "K", "closed": "(I - G K)^-1 G",
            "sensitivity": "S = (I + L)^-1", "complementary": "T = L (I + L)^-1"}[loop]
    if family and len(Hf):
        label = f"family envelope: {len(Hf)} members ({members})"
        for ax, vals in ((ax_m, magf), (ax_p, phf)):
            env.append(ax.fill_between(w, vals.min(axis=0), vals.max(axis=0),
                                       color=BODE_FAMILY_COLOR, alpha=0.25, lw=0,
                                       label=label if ax is ax_m else None))
            ax.plot(w, vals.min(axis=0), color=BODE_FAMILY_COLOR, lw=0.6)
            ax.plot(w, vals.max(axis=0), color=BODE_FAMILY_COLOR, lw=0.6)
    (lm,) = ax_m.plot(w, mag0, color=BODE_NOMINAL_COLOR, lw=1.6, label=f"nominal {what}")
    (lp,) = ax_p.plot(w, ph0, color=BODE_NOMINAL_COLOR, lw=1.6)
    for ax in (ax_m, ax_p):
        ax.set_xscale("log")
        ax.grid(True, which="both", lw=0.4, alpha=0.5)
    ax_m.set_ylabel("gain (dB)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel(r"$\omega$ (rad per time unit)")
    ax_m.set_xlim(w[w > 0][0] if np.any(w > 0) else 1e-3, w[-1])
    fm = None
    if loop == "open" and margins and (plant.m == 1 or plant.l == 1):
        ax_m.axhline(0.0, color="0.3", lw=0.8, ls="--")
        lo, hi = ax_p.get_ylim()
        for k in range(int(np.floor((lo + 180) / 360)), int(np.ceil((hi + 180) / 360)) + 1):
            y = -180.0 + 360.0 * k
            if lo - 30 <= y <= hi + 30:
                ax_p.axhline(y, color="0.3", lw=0.8, ls="--")
        ax_p.set_ylim(lo, hi)
        fm = stability_margins(plant, controller, members if family else None, omega=w,
                               seed=seed, vertex_limit=vertex_limit)
        _annotate_margins(ax_m, ax_p, w, h0, ph0, fm)
    if title is not None:
        ax_m.set_title(title)
    leg = None
    if legend:
        leg = ax_p.legend(*_bode_handles(ax_m, ax_p), loc="upper center", fontsize="small",
                          bbox_to_anchor=(0.5, -0.2), frameon=False, ncol=1)
    return BodePlot((ax_m, ax_p), w, h0, [lm, lp], magf, phf, env, fm, len(Hf), loop, leg)


def _bode_handles(ax_m: Axes, ax_p: Axes):
    handles, labels = [], []
    for ax in (ax_m, ax_p):
        h, lab = ax.get_legend_handles_labels()
        handles += h
        labels += lab
    return handles, labels


def _annotate_margins(ax_m: Axes, ax_p: Axes, w, h0, ph0, fm) -> None:
    """Mark the nominal margins at their crossovers and list the worst ones of the family."""
    nom = fm.nominal
    c = BODE_MARGIN_COLOR
    if np.isfinite(nom.gain_margin):
        wpc = nom.phase_crossover
        at = f"$\\omega$ = {wpc:.3g}" if wpc > 0 else \
            "$\\omega$ = 0 (drawn at the left edge)"
        wpc = wpc if wpc > 0 else w[w > 0][0]
        g = -20 * np.log10(nom.gain_margin)  # |L(jω_pc)| in dB
        ax_m.plot([wpc, wpc], [g, 0.0], color=c, lw=2.0,
                  label=f"nominal gain margin {nom.gain_margin_db:.2f} dB "
                        f"({nom.gain_margin:.3g}x) at {at}")
        ax_m.plot([wpc], [g], "o", color=c, ms=4)
    if np.isfinite(nom.phase_margin):
        wgc = nom.gain_crossover
        p = float(np.interp(np.log(wgc), np.log(w[w > 0]), ph0[w > 0]))
        ref = p - nom.phase_margin  # the −180° + 360k line the margin is measured from
        ax_p.plot([wgc, wgc], [ref, p], color=c, lw=2.0, ls="-",
                  label=f"nominal phase margin {nom.phase_margin:.1f}° at "
                        f"$\\omega$ = {wgc:.3g}")
        ax_p.plot([wgc], [p], "o", color=c, ms=4)
    if len(fm.members) > 1:
        wg, wp, ws = fm.worst_gain_margin, fm.worst_phase_margin, fm.worst_stability_margin
        lines = [f"worst over the family ({len(fm.members) - fm.unstable} of "
                 f"{len(fm.members)} closed loops stable, incl. the nominal):"]
        if wg is not None:
            lines += [f"  gain margin {wg.gain_margin_db:.2f} dB ({wg.member})",
                      f"  phase margin {wp.phase_margin:.1f}° ({wp.member})",
                      f"  min |1 + L| = {ws.stability_margin:.3f} ({ws.member})"]
        ax_p.plot([], [], " ", label="\n".join(lines))


@dataclass
class RealizationPlot:
    """What :func:`plot_realized_response` drew: the ideal loop, each realised loop and its
    deviation ``deviations[i]`` (N_i + 1,) = max over the plant states of |x_r − x_ideal|,
    with the ideal loop computed by the same scheme on the same grid."""

    axes: tuple[Axes, Axes]
    ideal: object
    responses: list
    deviations: list[np.ndarray]
    legend: Legend | None = None


def plot_realized_response(
    plant: IntervalPlant,
    controller: Controller,
    realizations: Sequence,
    labels: Sequence[str] | None = None,
    *,
    member: tuple[np.ndarray, np.ndarray] | str = "nominal",
    t_final: float = 10.0,
    steps: int = 4000,
    x0: Sequence[float] | None = None,
    axes: tuple[Axes, Axes] | None = None,
    title: str | None = None,
) -> RealizationPlot:
    """Plant states of the ideal fractional loop and of loops with realised controllers.

    Top: the states x_i(t) of the ideal loop (exact Mittag-Leffler solution) and of each
    realised loop (mixed orders, or sampled-data for a discrete realisation, whose grid is
    its dt).  Bottom: max_i |x_i − x_i,ideal| against t (log scale), the ideal loop
    simulated with the same scheme on the same grid, so that the curve shows the
    realisation's effect and not the time-stepping error.
    """
    from .simulation import simulate_closed_loop

    labels = list(labels) if labels is not None else [r.method for r in realizations]
    if len(labels) != len(realizations):
        raise ValueError(f"{len(labels)} labels for {len(realizations)} realisations")
    x0 = np.ones(plant.n) if x0 is None else np.asarray(x0, dtype=float)
    if axes is None:
        fig = new_figure((7.5, 7.0))
        ax_x, ax_d = fig.subplots(2, 1, sharex=True, height_ratios=[3, 2])
    else:
        ax_x, ax_d = axes
    ideal = simulate_closed_loop(plant, controller, member, t_final=t_final, steps=steps,
                                 x0=x0)
    X = np.atleast_2d(np.asarray(ideal.states))
    for i in range(plant.n):
        ax_x.plot(ideal.time, X[i], color="black", lw=2.2,
                  ls=STATE_STYLES[i % len(STATE_STYLES)],
                  label="ideal fractional loop (one line style per state)" if i == 0 else None)
    responses, devs = [], []
    for k, (real, name) in enumerate(zip(realizations, labels, strict=True)):
        color = RESPONSE_COLORS[(k + 1) % len(RESPONSE_COLORS)]
        grid = {"t_final": t_final, "x0": x0}
        if getattr(real, "discrete", False):
            grid["steps"] = None
        else:
            grid["steps"] = steps
        res = simulate_closed_loop(plant, real, member, method="trapezoid", **grid)
        ref = simulate_closed_loop(plant, controller, member, method="trapezoid",
                                   t_final=t_final, steps=res.time.size - 1, x0=x0)
        R = np.atleast_2d(np.asarray(res.states))
        dev = np.max(np.abs(R[:plant.n] - np.atleast_2d(np.asarray(ref.states))[:plant.n]),
                     axis=0)
        responses.append(res)
        devs.append(dev)
        for i in range(plant.n):
            ax_x.plot(res.time, R[i], color=color, lw=1.1, ls=(0, (4, 2)),
                      label=f"{name} ({_states(res.nstates - plant.n)})" if i == 0 else None)
        ax_d.semilogy(res.time[1:], np.maximum(dev[1:], 1e-17), color=color, lw=1.1,
                      label=f"{name}: max {dev.max():.2g}")
    ax_x.axhline(0.0, color="0.6", lw=0.6)
    ax_x.set_ylabel("plant states $x_i(t)$")
    ax_d.set_ylabel(r"max$_i$ $|x_i - x_{i,\mathrm{ideal}}|$")
    ax_d.set_xlabel("time $t$")
    ax_d.set_xlim(0.0, t_final)
    for ax in (ax_x, ax_d):
        ax.grid(True, lw=0.4, alpha=0.5)
    if title is not None:
        ax_x.set_title(title)
    ax_x.legend(fontsize="small", loc="upper right")
    leg = ax_d.legend(fontsize="small", loc="upper right")
    return RealizationPlot((ax_x, ax_d), ideal, responses, devs, leg)


def _states(k: int) -> str:
    return f"{k} state" + ("" if k == 1 else "s")
