"""Figures: eigenvalues of the interval family against the Matignon boundary, and closed-loop
time responses (the paper's Figures 1-4).

Every function draws on the matplotlib ``Axes`` it is given (or on a new one), returns the
artists it drew, and never calls ``show()``; only matplotlib's object API is used, so the
functions work headless (Agg) and do not touch pyplot's global state.
"""

from __future__ import annotations

import os
import tempfile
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

from .models import Controller, IntervalPlant, closed_loop_batch, iter_chunks
from .stability import DEFAULT_VERTEX_LIMIT

__all__ = [
    "OPEN_LOOP_COLOR",
    "CLOSED_LOOP_COLOR",
    "RESPONSE_COLORS",
    "EigenvaluePlot",
    "ResponsePlot",
    "family_members",
    "plot_eigenvalues",
    "plot_response",
    "new_axes",
    "FIGURE_FORMATS",
    "save_figure",
]

# Okabe-Ito colours: distinguishable with the common colour-vision deficiencies
OPEN_LOOP_COLOR = "#D55E00"  # vermillion
CLOSED_LOOP_COLOR = "#0072B2"  # blue
SECTOR_COLOR = "#9e9e9e"
RESPONSE_COLORS = ["#000000", "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9"]
STATE_STYLES = ["-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3))]


FIGURE_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}


def save_figure(fig: Figure, path: str | os.PathLike, dpi: float = 150) -> None:
    """Save ``fig`` to ``path`` (PNG, SVG or PDF by the suffix), atomically: render to a
    temporary file in the same folder, then rename it over ``path``."""
    p = Path(path)
    fmt = FIGURE_FORMATS.get(p.suffix.lower())
    if fmt is None:
        raise ValueError(f"unknown figure type {p.suffix!r} (use .png, .svg or .pdf)")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=p.suffix, dir=p.parent)
    os.close(fd)
    try:
        umask = os.umask(0o022)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; a figure is an ordinary file
        fig.savefig(tmp, format=fmt, dpi=dpi)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def new_axes(figsize: tuple[float, float] = (6.4, 6.0)) -> Axes:
    """One Axes on a new pyplot-free Figure (safe in any backend, including none)."""
    fig = Figure(figsize=figsize, layout="constrained")
    return fig.add_subplot()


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
) -> EigenvaluePlot:
    """Eigenvalues of the interval family and the stability boundary |arg λ| = απ/2.

    The family is the nominal member, every vertex of the box (when 2^k <= vertex_limit)
    and ``samples`` seeded uniform interior members.  Open-loop eigenvalues (of A) are drawn
    in one colour, closed-loop eigenvalues (of A_cl, eq. 20, for the same members) in
    another; the rays arg λ = ±απ/2 are drawn and the unstable sector |arg λ| < απ/2 is
    shaded (for α > 1 it reaches into the left half-plane).  With ``mark_unstable``,
    closed-loop eigenvalues inside the unstable sector are ringed (the counterexamples).
    """
    if samples < 0:
        raise ValueError("samples must be >= 0")
    if controller is not None:
        controller.check_fits(plant)
    if controller is None and not open_loop:
        raise ValueError("nothing to plot: no controller and open_loop=False")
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
        ol_art = ax.scatter(ol_eig.real, ol_eig.imag, s=14, marker="x", linewidths=0.8,
                            color=open_loop_color, alpha=0.7, zorder=2, rasterized=True,
                            label=f"open loop: eig(A), {family}")
    if controller is not None:
        name = controller_label or f"$n_c$ = {controller.order}"
        ol_note = "" if open_loop else f", {family}"
        cl_art = ax.scatter(cl_eig.real, cl_eig.imag, s=10, marker="o", linewidths=0,
                            color=closed_loop_color, alpha=0.6, zorder=3, rasterized=True,
                            label=rf"closed loop: eig($A_{{cl}}$), {name}{ol_note}")
        bad = cl_eig[np.abs(np.angle(cl_eig)) < phi]
        if mark_unstable and bad.size:
            bad_art = ax.scatter(bad.real, bad.imag, s=26, marker="o", facecolors="none",
                                 edgecolors="black", linewidths=0.45, zorder=4,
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
    if legend:  # below the axes, so that it never hides an eigenvalue
        leg = ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize="small",
                        frameon=False)
    return EigenvaluePlot(ax, ol_art, cl_art, bad_art, rays, sector, leg, ol_eig, cl_eig, nv,
                          ns)


@dataclass
class ResponsePlot:
    """What :func:`plot_response` drew: one list of state lines per controller."""

    ax: Axes
    lines: list[list[Line2D]]
    responses: list  # control.TimeResponseData, one per controller
    members: list[str] = field(default_factory=list)  # which member each response used
    legend: Legend | None = None


def plot_response(
    plant: IntervalPlant,
    controllers: Controller | Sequence[Controller],
    ax: Axes | None = None,
    member: str = "nominal",
    labels: Sequence[str] | None = None,
    t_final: float = 10.0,
    steps: int = 2000,
    x0: Sequence[float] | None = None,
    dx0: Sequence[float] | None = None,
    states: str = "plant",
    samples: int = 2000,
    seed: int | None = 0,
    method: str = "auto",
    title: str | None = None,
    legend: bool = True,
    colors: Sequence[str] | None = None,
) -> ResponsePlot:
    """Closed-loop state trajectories for one or several controllers on the same axes.

    ``member`` is ``"nominal"`` (A0, B0) or ``"worst"``: for each controller, the member of
    the interval family with the smallest Matignon margin found by :func:`folmi.verify`
    (vertices and ``samples`` random members).  Each controller has its own colour, each
    state its own line style.  ``states`` is ``"plant"`` (x1..xn) or ``"all"`` (plus the
    controller states).  x0 defaults to ones for the plant states (a plant-sized x0 starts
    the controller at 0); dx0 = x'(0) for 1 < α < 2.  ``method`` is the simulation method
    of :func:`folmi.simulation.simulate` (``auto``: the exact Mittag-Leffler solution).
    """
    from .simulation import simulate_closed_loop
    from .stability import verify

    if isinstance(controllers, Controller):
        controllers = [controllers]
    controllers = list(controllers)
    if not controllers:
        raise ValueError("plot_response needs at least one controller")
    if member not in ("nominal", "worst"):
        raise ValueError(f"member must be 'nominal' or 'worst', got {member!r}")
    if states not in ("plant", "all"):
        raise ValueError(f"states must be 'plant' or 'all', got {states!r}")
    if labels is not None and len(labels) != len(controllers):
        raise ValueError(f"{len(labels)} labels for {len(controllers)} controllers")
    for c in controllers:
        c.check_fits(plant)
    ax = new_axes((7.0, 5.0)) if ax is None else ax
    colors = list(colors or RESPONSE_COLORS)
    x0 = np.ones(plant.n) if x0 is None else np.asarray(x0, dtype=float)

    all_lines, responses, members = [], [], []
    for i, ctrl in enumerate(controllers):
        if member == "nominal":
            which: str | tuple[np.ndarray, np.ndarray] = "nominal"
            members.append("nominal")
        else:
            v = verify(plant, ctrl, samples=samples, seed=seed, certificate=False)
            which = v.worst_member
            members.append(f"worst member ({v.worst_kind}, margin {v.worst_margin:.3g} rad)")
        resp = simulate_closed_loop(plant, ctrl, which, t_final=t_final, steps=steps, x0=x0,
                                    dx0=dx0, method=method)
        responses.append(resp)
        name = labels[i] if labels is not None else f"$n_c$ = {ctrl.order}"
        color = colors[i % len(colors)]
        lw = max(2.4 - 0.6 * i, 1.1)  # earlier controllers wider: coinciding curves stay visible
        X = np.atleast_2d(resp.states)
        count = plant.n if states == "plant" else X.shape[0]
        lines = []
        for j in range(count):
            state = f"$x_{{{j + 1}}}$" if j < plant.n else f"$x_{{c{j - plant.n + 1}}}$"
            (ln,) = ax.plot(resp.time, X[j], color=color, lw=lw,
                            ls=STATE_STYLES[j % len(STATE_STYLES)], label=f"{name}: {state}")
            lines.append(ln)
        all_lines.append(lines)
    ax.axhline(0.0, color="0.6", lw=0.6, zorder=0.5)
    ax.set_xlabel("time $t$")
    ax.set_ylabel("state $x_i(t)$")
    ax.set_xlim(0.0, t_final)
    ax.grid(True, lw=0.4, alpha=0.5)
    if title is not None:
        ax.set_title(title)
    leg = None
    if legend:
        ncol = len(controllers) if len(controllers) <= 4 else 2
        leg = ax.legend(fontsize="small", ncol=ncol, loc="upper center",  # below: hides nothing
                        bbox_to_anchor=(0.5, -0.14), frameon=False)
    return ResponsePlot(ax, all_lines, responses, members, leg)
