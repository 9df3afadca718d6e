"""The "How it works" page: one step of the reference, stage by stage, each with a small figure drawn by
calling the module that implements it (no number on the page is typed by hand).

The fluid stages use the 2D dam break (dam_break_2d, coarse tier: 800 fluid particles, Wendland C2 at
support 3 dx, Adami walls) after ``STEPS`` steps of the reference, so the column has started to move;
the control stages use the letters target of letters_path_2d and the sphere keyframe case.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

STEPS = 400  # reference steps of the dam break before the snapshot (about 0.04 s: the column is collapsing)


@lru_cache(maxsize=1)
def _dam_break():
    from skelsph.build import build
    from skelsph.case import load_case

    sim = build(load_case("dam_break_2d", tier="coarse"))
    for _ in range(STEPS):
        sim.step(1.0)
    return sim


def _save(fig, out: Path, name: str) -> Path:
    fig.tight_layout()
    path = out / f"how_{name}.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def kernels_figure(out: Path) -> Path:
    from reference.smoothing_kernels import make_kernel

    r = np.linspace(0, 1, 300)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    top, bottom = 0.0, 0.0
    for name in ("poly6", "spiky", "viscosity", "cubic_spline", "wendland_c2"):
        k = make_kernel(name, 1.0, 2)
        axes[0].plot(r, k.value(r), label=name)
        axes[1].plot(r, k.dwdr(r), label=name)
        if name != "viscosity":  # Müller's viscosity kernel is singular at r = 0: let it leave the axes
            top, bottom = max(top, float(k.value(r).max())), min(bottom, float(k.dwdr(r).min()))
    axes[0].set_ylim(0, 1.15 * top)
    axes[1].set_ylim(1.15 * bottom, 0.1 * abs(bottom))
    axes[0].set_xlabel("r / support radius")
    axes[0].set_ylabel("W(r) (1/m^2 for support 1 m)")
    axes[0].set_title("2D kernels, normalised: integral of W = 1")
    axes[1].set_xlabel("r / support radius")
    axes[1].set_ylabel("dW/dr")
    axes[1].set_title("their slopes (the pressure force uses them)")
    for ax in axes:
        ax.legend(fontsize=8)
    return _save(fig, out, "kernels")


def neighbours_figure(out: Path) -> Path:
    from reference.context import StepContext

    sim = _dam_break()
    st, s = sim.state, sim.settings
    ctx = StepContext(st, s)
    pairs = ctx.pairs
    H = s.support_radius
    f = np.flatnonzero(st.fluid)
    i = f[np.argmin(np.linalg.norm(st.position[f] - np.median(st.position[f], axis=0), axis=1))]
    nb = pairs.j[pairs.i == i]
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    ax.plot(st.position[st.fluid, 0], st.position[st.fluid, 1], ".", color="tab:blue", ms=3, label="fluid")
    ax.plot(st.position[~st.fluid, 0], st.position[~st.fluid, 1], ".", color="0.6", ms=3, label="wall particles")
    ax.plot(st.position[nb, 0], st.position[nb, 1], "o", mfc="none", mec="tab:red", ms=6, label=f"{len(nb)} neighbours of i")
    ax.plot(*st.position[i], "k*", ms=12, label="particle i")
    ax.add_patch(plt.Circle(st.position[i], H, fill=False, ls="--", color="k"))
    ax.set_xlim(st.position[i, 0] - 2.5 * H, st.position[i, 0] + 2.5 * H)
    ax.set_ylim(st.position[i, 1] - 2.5 * H, st.position[i, 1] + 2.5 * H)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"support radius H = {H * 1000:.2f} mm: the k-d tree returns every particle inside the circle", fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    return _save(fig, out, "neighbours")


def _scatter(ax, st, values, label, cmap="viridis", sel=None):
    sel = st.fluid if sel is None else sel
    sc = ax.scatter(st.position[sel, 0], st.position[sel, 1], c=values[sel], s=9, cmap=cmap)
    plt.colorbar(sc, ax=ax, label=label)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def density_figure(out: Path) -> Path:
    from reference.context import StepContext

    sim = _dam_break()
    st = sim.state
    ctx = StepContext(st, sim.settings)
    rho0 = sim.settings.eos.rest_density
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    _scatter(axes[0], st, st.density / rho0, "density / rest density")
    axes[0].set_title("density (continuity form, Monaghan 1992 eq. 2.8)", fontsize=10)
    h = sim.settings.support_radius
    lo, hi = st.position[st.fluid].min(axis=0) - h, st.position[st.fluid].max(axis=0) + h
    near = np.all((st.position >= lo) & (st.position <= hi), axis=1)
    _scatter(axes[1], st, ctx.pressure, "pressure (Pa)", cmap="magma", sel=near)
    axes[1].set_title("pressure p = k (rho - rho0); walls: Adami 2012 eq. 27", fontsize=10)
    return _save(fig, out, "density")


def forces_figure(out: Path) -> Path:
    from reference.context import StepContext

    sim = _dam_break()
    st = sim.state
    ctx = StepContext(st, sim.settings)
    fig, axes = plt.subplots(1, len(sim.effects), figsize=(4.6 * len(sim.effects), 4.0))
    f = st.fluid
    for ax, e in zip(np.atleast_1d(axes), sim.effects):
        a = e.acceleration(ctx)
        mag = np.linalg.norm(a[f], axis=1)
        ax.quiver(st.position[f, 0], st.position[f, 1], a[f, 0], a[f, 1], mag, cmap="plasma", scale_units="xy",
                  angles="xy", scale=float(np.percentile(mag, 95) or 1.0) / (3 * sim.spacing), width=0.004)
        ax.set_aspect("equal")
        ax.set_title(f"{e.name}\nmedian |a| = {np.median(mag):.3g} m/s^2", fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    return _save(fig, out, "forces")


def timestep_figure(out: Path) -> Path:
    from reference.context import StepContext
    from reference.timestep import time_step_limits

    sim = _dam_break()
    ctx = StepContext(sim.state, sim.settings)
    a = sum(e.acceleration(ctx) for e in sim.effects)
    limits = time_step_limits(ctx, sim.effects, a, sim.time_settings)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    names = list(limits)
    axes[0].barh(names, [limits[n] for n in names], color="tab:blue")
    axes[0].set_xscale("log")
    axes[0].set_xlabel("time-step limit (s)")
    axes[0].set_title("the smallest limit sets dt", fontsize=10)
    counts = sim.stats.limit_counts
    axes[1].bar(list(counts), list(counts.values()), color="tab:green")
    axes[1].set_ylabel(f"steps (of the first {sim.n_steps})")
    axes[1].set_title("which limit governed each step so far", fontsize=10)
    return _save(fig, out, "timestep")


@lru_cache(maxsize=2)
def _skeletons(name: str):
    from skelsph.report.control_figures import control_skeletons

    return control_skeletons(name)


def reeb_figure(out: Path) -> Path:
    from skelsph.report.control_figures import reeb_axes

    case, eff = _skeletons("letters_path_2d")
    sk = eff.skeletons[-1]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
    grid = sk.grid
    axis = sk.graph.axis
    lo = grid.origin
    extent = (lo[0], lo[0] + grid.mask.shape[0] * grid.spacing, lo[1], lo[1] + grid.mask.shape[1] * grid.spacing)
    axes[0].imshow(grid.mask.T, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=3)
    coord = lo[axis] + (np.arange(grid.mask.shape[axis]) + 0.5) * grid.spacing
    for c in coord[::3]:
        (axes[0].axhline if axis == 1 else axes[0].axvline)(c, color="tab:blue", lw=0.5, alpha=0.6)
    axes[0].set_aspect("equal")
    axes[0].set_title(f"level sets of the height function (axis {'xyz'[axis]}); every 3rd slice drawn", fontsize=10)
    axes[0].set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    reeb_axes(axes[1], sk, 2, f"Reeb graph: {len(sk.graph.nodes)} nodes, {len(sk.graph.arcs)} arcs; skeletal particles")
    return _save(fig, out, "reeb")


def rbf_figure(out: Path) -> Path:
    from skelsph.report.control_figures import rbf_slice_axes

    case, eff = _skeletons("letters_path_2d")
    fig, ax = plt.subplots(figsize=(8, 4.6))
    rbf_slice_axes(ax, eff.skeletons[-1], 2, case["fluid"]["rest_density"], "RBF density fitted to the target")
    return _save(fig, out, "rbf")


def control_force_figure(out: Path) -> Path:
    from skelsph.build import build
    from skelsph.case import load_case
    from reference.context import StepContext

    case = load_case("sphere_keyframe_2d", tier="coarse")
    run = build(case, "numba", fallback=True)  # the state a third of the way, by the compiled variant (held to
    target_t = 0.3 * run.time_settings["end"]  # the reference by tests/variants); the force drawn, the reference's
    while run.state.time < target_t:
        run.step(target_t)
    sim = build(case)
    sim.state = run.state
    eff = sim.effect("skeletal_control")
    st = sim.state
    a = eff.acceleration(StepContext(st, sim.settings))
    sk = eff.motion.state(st.time)[0]
    fig, ax = plt.subplots(figsize=(6.4, 5.4))
    mag = np.linalg.norm(a, axis=1)
    ax.quiver(st.position[:, 0], st.position[:, 1], a[:, 0], a[:, 1], mag, cmap="plasma", width=0.004)
    if sk is not None:
        ax.plot(sk[:, 0], sk[:, 1], "r*", ms=8, label="skeletal particles now")
        ax.legend(fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"control acceleration at t = {st.time:.2f} s (attraction + velocity terms)", fontsize=10)
    return _save(fig, out, "control_force")


STAGES = [
    ("Smoothing kernels", "reference/smoothing_kernels.py", kernels_figure,
     "Every field is a kernel-weighted sum over neighbours. Müller 2003's poly6 (density), spiky (pressure gradient) and "
     "viscosity kernels, the cubic spline and Wendland C2: each vanishes at the support radius H and integrates to one."),
    ("Neighbours", "reference/neighbours.py", neighbours_figure,
     "Only particles closer than the support radius H interact. The reference finds them with scipy's k-d tree "
     "(cKDTree.query_pairs; periodic axes through its boxsize); the pairs (i, j, r_ij, |r_ij|) are built once per step and "
     "shared by every effect. The numba variant bins particles in cells of side H instead, and keeps Verlet candidate "
     "lists within 1.15 H that it rebuilds only when a particle has moved more than 0.075 H."),
    ("Density and pressure", "reference/context.py", density_figure,
     "The density is either summed (rho_i = sum_j m_j W_ij) or integrated from its rate (continuity); the equation of state "
     "turns it into pressure. Wall particles get their pressure from the fluid next to them (Adami 2012)."),
    ("Forces", "reference/effects/pressure_monaghan1992.py", forces_figure,
     "Each declared effect adds an acceleration: gravity, the symmetric pressure gradient (Monaghan 1992) and artificial "
     "viscosity here. A scene simulates only the effects its case file declares."),
    ("The time step", "reference/timestep.py", timestep_figure,
     "The adaptive step is the smallest of the limits the declared effects impose: acoustic CFL, viscous, capillary and "
     "force limits; the integrator (symplectic Euler here) then advances velocities and positions."),
    ("Reeb graph", "reference/control/reeb.py", reeb_figure,
     "Control starts from a target shape: voxelised, sliced along its principal axis, and the connected pieces of "
     "consecutive slices are linked into a Reeb graph; nodes, arcs (and optionally contours) get skeletal particles."),
    ("RBF density fit", "reference/control/rbf.py", rbf_figure,
     "A Gaussian RBF with centres at the skeletal particles is fitted to the target's density (ridge regression, lambda "
     "by GCV, positive weights by SLSQP, cross-checked by cvxpy and NNLS): each skeletal particle knows how much fluid it carries."),
    ("Control forces", "reference/effects/skeletal_control.py", control_force_figure,
     "As the skeletal particles move along keyframes or paths, they pull nearby fluid with an attraction force and a "
     "velocity-matching force (Thuerey et al. 2006 style), within their control radii."),
]


def how_it_works(out: Path) -> list[dict]:
    """Draw every stage's figure into ``out``: [{title, text, figure, module}]."""
    out.mkdir(parents=True, exist_ok=True)
    return [{"title": t, "module": m, "figure": draw(out), "text": text} for t, m, draw, text in STAGES]
