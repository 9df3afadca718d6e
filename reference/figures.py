"""Validation figures, drawn only from saved run directories (metrics.json, observations.json,
state.npz, case.toml), so a report can be rebuilt without simulating.

Each function takes run directories and writes one PNG; ``validation_figures`` draws every figure
that the available runs allow (the page around them is reference.report's).
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .output import load_state  # noqa: E402
from .validators import load_data  # noqa: E402

plt.rcParams.update({"font.size": 11, "axes.grid": True, "grid.alpha": 0.3, "figure.dpi": 110})


def _load(run: Path):
    metrics = json.loads((run / "metrics.json").read_text())
    case = tomllib.loads((run / "case.toml").read_text())
    return metrics, case


def hydrostatic_figure(runs: list[Path], out: Path) -> Path:
    fig, axes = plt.subplots(1, len(runs), figsize=(5.2 * len(runs), 4.6), squeeze=False)
    for ax, run in zip(axes[0], runs):
        metrics, case = _load(run)
        st = load_state(run / "state.npz")
        up = case["case"]["dimension"] - 1
        H = case["validation"]["fill_height"]
        g = abs(next(e for e in case["effects"] if e["type"] == "gravity")["acceleration"][up])
        rho0 = case["fluid"]["rest_density"]
        floor = case["boundary"]["container_lower"][up]
        y = st.position[st.fluid, up] - floor
        p = st.pressure[st.fluid]
        ax.plot(p / (rho0 * g * H), (H - y) / H, ".", ms=2.5, alpha=0.6, label="SPH fluid particles")
        d = np.linspace(0, 1, 50)
        ax.plot(d, d, "k-", lw=1.5, label=r"exact $\rho_0 g (H - y)$")
        ax.invert_yaxis()
        l1 = metrics["metrics"]["pressure_l1"]["value"]
        ax.set_title(f"{metrics['case']} ({metrics['tier']}, n={metrics['n_fluid']})\nL1 error {100 * l1:.2f} % of $\\rho_0 g H$")
        ax.set_xlabel(r"pressure / $\rho_0 g H$")
        ax.set_ylabel("depth (H - y) / H")
        ax.legend(loc="lower left", fontsize=9)
    fig.tight_layout()
    path = out / "hydrostatic_pressure.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def dam_break_figure(runs: list[Path], out: Path) -> Path:
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.6))
    data_plotted = False
    for run in runs:
        metrics, case = _load(run)
        obs = json.loads((run / "observations.json").read_text())
        T = np.array([o["T"] for o in obs])
        Z = np.maximum.accumulate(np.array([o["Z"] for o in obs]))
        Hh = np.array([o["H"] for o in obs])
        s = metrics["metrics"]["front_shift"]["value"]
        label = f"{metrics['case']} (n={metrics['n_fluid']})"
        if not data_plotted:
            front, _ = load_data(case["validation"]["front_data"], "case", "front_data")
            ax1.plot(front[:, 0], front[:, 1], "ko", ms=5, mfc="none", label="Martin & Moyce 1952 (n²=2)")
            if case["validation"].get("residual_data"):
                res, _ = load_data(case["validation"]["residual_data"], "case", "residual_data")
                ax2.plot(res[:, 0], res[:, 1], "ko", ms=5, mfc="none", label="Martin & Moyce 1952 (n²=2)")
            data_plotted = True
        line, = ax1.plot(T, Z, "--", lw=1.2, label=f"{label}, raw")
        ax1.plot(T + s, Z, "-", lw=1.8, color=line.get_color(), label=f"{label}, shifted s = {s:.3f}")
        ax2.plot(T, Hh, "-", lw=1.8, color=line.get_color(), label=label)
    ax1.set_xlabel(r"T = t $\sqrt{2g/a}$")
    ax1.set_ylabel("front Z = x / a")
    ax1.set_xlim(0, 3.5)
    ax1.set_ylim(1, 4.5)
    ax1.set_title("surge front")
    ax1.legend(fontsize=8)
    ax2.set_xlabel(r"T = t $\sqrt{2g/a}$")
    ax2.set_ylabel(r"residual height H = $\eta$ / (2a)")
    ax2.set_title("residual column at the back wall")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    path = out / "dam_break.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def control_figure(runs: list[Path], out: Path) -> Path:
    """Per control run: the final fluid against the last keyframe's target with its skeletal particles
    (3D: projected on x-z), and the IoU over time."""
    from .control.targets import make_target
    from .control.voxels import voxelise

    has_unc = [bool((_load(r)[0].get("validator_info") or {}).get("uncontrolled")) for r in runs]
    rows = 3 if any(has_unc) else 2
    fig, axes = plt.subplots(rows, len(runs), figsize=(4.2 * len(runs), 3.8 * rows), squeeze=False)
    for col, run in enumerate(runs):
        metrics, case = _load(run)
        st = load_state(run / "state.npz")
        control = next(e for e in case["effects"] if e["type"] == "skeletal_control")
        last = sorted(control["keyframes"], key=lambda k: k["time"])[-1]
        dim = case["case"]["dimension"]
        target = make_target(last["target"], dim)
        a, b = (0, 1) if dim == 2 else (0, 2)
        ax = axes[0][col]
        grid = voxelise(target, case["sph"]["spacing"])
        occ = grid.occupied()
        ax.plot(occ[:, a], occ[:, b], "s", color="0.85", ms=3, label="target voxels")
        f = st.fluid
        ax.plot(st.position[f, a], st.position[f, b], ".", ms=1.5, color="tab:blue", label="fluid")
        if (~f).any():
            ax.plot(st.position[~f, a], st.position[~f, b], ".", ms=1, color="0.4", label="wall")
        kf = metrics.get("effects_info", {}).get("skeletal_control", {}).get("keyframes", [])
        if kf:
            sk = np.array(kf[-1]["skeletal_positions"])
            ax.plot(sk[:, a], sk[:, b], "r*", ms=6, label="skeletal particles")
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)" if dim == 2 else "z (m)")
        iou = metrics["metrics"]["iou"]["value"]
        ax.set_title(f"{metrics['case']}\nt = {st.time:.2f} s, IoU {iou:.3f}", fontsize=10)
        ax.legend(fontsize=7, loc="best")
        obs = json.loads((run / "observations.json").read_text())
        ax2 = axes[1][col]
        ax2.plot([o["t"] for o in obs], [o["iou"] for o in obs], "-o", ms=3, label="controlled")
        unc = metrics["metrics"].get("iou_uncontrolled", {}).get("value")
        if unc is not None:
            ax2.axhline(unc, color="tab:red", ls="--", label=f"no control: {unc:.2f}")
        tol = metrics["metrics"]["iou"]["tolerance"]
        if tol and tol.get("min") is not None:
            ax2.axhline(tol["min"], color="k", ls=":", label=f"gate {tol['min']}")
        ax2.set_xlabel("t (s)")
        ax2.set_ylabel("IoU with the last keyframe")
        ax2.set_ylim(0, 1)
        ax2.legend(fontsize=8)
        if rows == 3:
            ax3 = axes[2][col]
            unc = (metrics.get("validator_info") or {}).get("uncontrolled")
            if unc:
                up = np.array(unc["position"])
                ax3.plot(occ[:, a], occ[:, b], "s", color="0.85", ms=3, label="target voxels")
                ax3.plot(up[:, a], up[:, b], ".", ms=1.5, color="tab:red", label="fluid, no control")
                ax3.set_aspect("equal")  # limits: target and uncontrolled fluid both in view
                ax3.set_xlabel("x (m)")
                ax3.set_ylabel("y (m)" if dim == 2 else "z (m)")
                ax3.set_title(f"the same case without control, t = {unc['time']:.2f} s", fontsize=10)
                ax3.legend(fontsize=7, loc="best")
            else:
                ax3.set_axis_off()
    fig.tight_layout()
    path = out / "control_shapes.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def channel_flow_figure(runs: list[Path], out: Path) -> Path:
    """Per channel-flow run: SPH row means, the series and py-pde's finest grid at the three comparison
    times; below, each method's RMS error at every grid size and the SPH one."""
    from . import analytic

    fig, axes = plt.subplots(2, len(runs), figsize=(5.2 * len(runs), 8.0), squeeze=False)
    for col, run in enumerate(runs):
        metrics, case = _load(run)
        v = case["validation"]
        obs = json.loads((run / "observations.json").read_text())
        info = metrics["validator_info"]
        L, nu = v["channel_width"], v["kinematic_viscosity"]
        wall = v.get("wall_y", 0.0)
        if v["flow"] == "poiseuille":
            u_ref = v["body_force"] * L**2 / (8 * nu)
            series = lambda y, t: analytic.poiseuille_series(y - wall, t, L, nu, v["body_force"])  # noqa: E731
        else:
            u_ref = v["wall_speed"]
            series = lambda y, t: analytic.couette_series(y - wall, t, L, nu, v["wall_speed"])  # noqa: E731
        ax = axes[0][col]
        t_obs = np.array([o["t"] for o in obs])
        yy = np.linspace(wall, wall + L, 200)
        gy = np.array(info["grid_y"])
        for k, (target, (tg, ug)) in enumerate(zip(v["times"], info["grid_profiles"])):
            o = obs[int(np.argmin(np.abs(t_obs - target)))]
            colour = f"C{k}"
            ax.plot(np.array(o["u"]) / u_ref, (np.array(o["y"]) - wall) / L, "o", ms=4, color=colour,
                    label=f"SPH, nu t / L^2 = {o['t'] * nu / L**2:.4g}")
            ax.plot(series(yy, o["t"]) / u_ref, (yy - wall) / L, "-", color=colour, lw=1)
            ax.plot(np.array(ug) / u_ref, (gy - wall) / L, "x", ms=4, color=colour)
        ax.plot([], [], "k-", lw=1, label="series (Morris 1997)")
        ax.plot([], [], "kx", label=f"py-pde, {info['grid'][-1]['cells']} cells")
        ax.set_xlabel("u / u_ref")
        ax.set_ylabel("y / L")
        ax.set_title(f"{metrics['case']}", fontsize=10)
        ax.legend(fontsize=7)
        ax = axes[1][col]
        cells = [g["cells"] for g in info["grid"]]
        for k, label in enumerate(("early", "mid", "steady")):
            ax.loglog(cells, [g["errors"][f"rms_error_{label}"] for g in info["grid"]], "s--", color=f"C{k}",
                      label=f"py-pde {label}")
            n_sph = L / case["sph"]["spacing"]
            ax.loglog([n_sph], [metrics["metrics"][f"rms_error_{label}"]["value"]], "o", ms=8, color=f"C{k}",
                      label=f"SPH {label}")
        ax.set_xlabel("cells or particles across the channel")
        ax.set_ylabel("RMS |u - u_series| / u_ref")
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path = out / "channel_flows.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def taylor_green_figure(runs: list[Path], out: Path) -> Path:
    """u_max and kinetic energy against time for each Taylor-Green run, with the exact decay."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    exact_drawn = False
    for k, run in enumerate(runs):
        metrics, case = _load(run)
        obs = json.loads((run / "observations.json").read_text())
        t = np.array([o["t"] for o in obs])
        if not exact_drawn:
            data, _ = load_data(case["validation"]["data"], str(run / "case.toml"), "validation.data")
            axes[0].semilogy(data[:, 0], data[:, 1], "k-", lw=1.2, label="exact")
            axes[1].semilogy(data[:, 0], data[:, 2], "k-", lw=1.2, label="exact")
            exact_drawn = True
        m = metrics["metrics"]
        label = f"{metrics['case']}: u_max err {m['umax_rel_error']['value']:.3f}, rate err {m['decay_rate_rel_error']['value']:.3f}"
        axes[0].semilogy(t, [o["umax"] for o in obs], "-", color=f"C{k}", label=label)
        if "umode" in obs[0]:
            axes[0].semilogy(t, [o["umode"] for o in obs], ":", color=f"C{k}", label=f"{metrics['case']}: mode amplitude")
        axes[1].semilogy(t, [o["energy"] for o in obs], "-", color=f"C{k}", label=metrics["case"])
    t_max = max(json.loads((run / "observations.json").read_text())[-1]["t"] for run in runs)
    for ax in axes:
        ax.set_xlim(0.0, 1.05 * t_max)
    axes[0].set_ylabel("u_max / U")
    axes[1].set_ylabel("mean kinetic energy per mass / U^2")
    for ax in axes:
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=7)
    fig.suptitle("Taylor-Green vortex, Re = 100")
    fig.tight_layout()
    path = out / "taylor_green.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def diffusion_figure(runs: list[Path], out: Path) -> Path:
    """The scalar through the blob's centre at the end: SPH particles, exact, py-pde's finest grid."""
    fig, axes = plt.subplots(1, len(runs), figsize=(5.4 * len(runs), 4.4), squeeze=False)
    for ax, run in zip(axes[0], runs):
        metrics, case = _load(run)
        v = case["validation"]
        st = load_state(run / "state.npz")
        f = st.fluid
        c = np.asarray(v["center"])
        dx = case["sph"]["spacing"]
        row = f & (np.abs(st.position[:, 0] - c[0]) < 0.5 * dx + 1e-12)
        ax.plot(st.position[row, 1], st.scalar[row], "o", ms=4, label="SPH (Cleary & Monaghan)")
        y = np.linspace(v.get("center")[1] - 0.3, v.get("center")[1] + 0.3, 300)
        w2 = v["width"] ** 2 + 2 * v["diffusivity"] * st.time
        amp = v.get("amplitude", 1.0) * v["width"] ** 2 / w2
        ax.plot(y, amp * np.exp(-((y - c[1]) ** 2) / (2 * w2)), "k-", lw=1, label="exact")
        info = metrics["validator_info"]
        ax.plot(info["grid_y"], info["grid_profile"], "x", ms=4, label=f"py-pde {info['grid'][-1]['cells']}^2")
        ax.set_xlabel("y (m) at x = centre")
        ax.set_ylabel("scalar")
        m = metrics["metrics"]
        ax.set_title(f"{metrics['case']}, t = {st.time:.3g} s: L2 SPH {m['l2_error']['value']:.3g}, "
                     f"grid {m['grid_l2_error']['value']:.3g}", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "diffusion.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def advection_figure(runs: list[Path], out: Path) -> Path:
    """Per advection run: the exact field and py-pde's at T/2, the SPH field (on the finest grid) and
    py-pde's at T, and each grid's peak loss and L2 error against its wall time beside the SPH run."""
    fig, axes = plt.subplots(len(runs), 5, figsize=(22, 4.3 * len(runs)), squeeze=False)
    for row, run in enumerate(runs):
        metrics, case = _load(run)
        info = metrics["validator_info"]
        m = metrics["metrics"]
        n = info["grid"][-1]["cells"]
        ext = [0, case["validation"].get("length", 1.0)] * 2
        panels = ((info["exact_field_mid"], "exact, t = T/2"),
                  (info["grid_field_mid"], f"py-pde {n}^2, T/2: peak loss {m['grid_peak_loss_mid']['value']:.3f}"),
                  (info["sph_grid_field"], f"SPH at T: peak loss {m['peak_loss']['value']:.1e}"),
                  (info["grid_field"], f"py-pde {n}^2 at T: peak loss {m['grid_peak_loss']['value']:.2g}"))
        for ax, (field, title) in zip(axes[row][:4], panels):
            im = ax.imshow(np.array(field).T, origin="lower", extent=ext, vmin=-0.1, vmax=1, cmap="viridis")
            ax.set_title(f"{metrics['case']}\n{title}", fontsize=9)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
        fig.colorbar(im, ax=axes[row][3], fraction=0.046)
        ax = axes[row][4]
        w = [g["wall_seconds"] for g in info["grid"]]
        for key, marker in (("peak_loss", "s--"), ("l2_error", "^--")):
            ax.loglog(w, [max(g["errors_mid"][key], 1e-16) for g in info["grid"]], marker, label=f"py-pde {key} (T/2)")
            ax.loglog(w, [max(g["errors"][key], 1e-16) for g in info["grid"]], marker, mfc="none", label=f"py-pde {key} (T)")
        ax.loglog([metrics["wall_seconds"]], [max(m["l2_error"]["value"], 1e-16)], "o", ms=8, label="SPH l2_error (T)")
        ax.loglog([metrics["wall_seconds"]], [max(m["peak_loss"]["value"], 1e-16)], "*", ms=10, label="SPH peak loss, mass change")
        for g, wall in zip(info["grid"], w):
            ax.annotate(f"{g['cells']}^2", (wall, max(g["errors_mid"]["l2_error"], 1e-16)), fontsize=7)
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("error (1e-16 = exactly zero)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / "advection.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def validation_figures(runs_dir: Path, out: Path) -> list[Path]:
    """Every figure the saved runs under ``runs_dir`` allow; returns the PNG paths."""
    runs_dir, out = Path(runs_dir), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = [d for d in sorted(runs_dir.iterdir()) if (d / "metrics.json").exists()]
    by_type: dict[str, list[Path]] = {}
    for run in runs:
        _, case = _load(run)
        if case.get("validation"):
            by_type.setdefault(case["validation"]["type"], []).append(run)
    figures = []
    if "hydrostatic_exact" in by_type:
        figures.append(hydrostatic_figure(by_type["hydrostatic_exact"], out))
    if "dam_break_martin_moyce" in by_type:
        figures.append(dam_break_figure(by_type["dam_break_martin_moyce"], out))
    if "shape_match" in by_type:
        figures.append(control_figure(by_type["shape_match"], out))
    eulerian = (("channel_flow_series", channel_flow_figure), ("taylor_green_decay", taylor_green_figure),
                ("diffusion_gaussian", diffusion_figure), ("advection_transport", advection_figure))
    for vtype, draw in eulerian:
        if vtype in by_type:
            figures.append(draw(by_type[vtype], out))
    for conv in sorted(runs_dir.glob("*/convergence.json")):  # studies saved beside the runs
        figures.append(convergence_figure(json.loads(conv.read_text()), out))
    return figures


def convergence_figure(summary: dict, out: Path) -> Path:
    """Error against resolution (SPH particles per length, py-pde cells per length) and against wall
    time, for each metric of a convergence study (reference.convergence)."""
    metrics = summary["metrics"]
    fig, axes = plt.subplots(2, len(metrics), figsize=(4.4 * len(metrics), 7.6), squeeze=False)
    sph, grid = summary["sph"], summary["grid"]
    for k, m in enumerate(metrics):
        order = summary["orders"][m]
        n = [r["N"] for r in sph]
        e = [r["errors"][m] for r in sph]
        w = [r["wall_seconds"] for r in sph]
        gm = [g for g in grid if m in g.get("errors", {})]
        ax = axes[0, k]
        ax.loglog(n, e, "o-", label=f"SPH (order {order['sph']:.2f})")
        if gm:
            ax.loglog([g["cells"] for g in gm], [g["errors"][m] for g in gm], "s--",
                      label=f"py-pde (order {order['grid']:.2f})")
        ax.set_xlabel("particles or cells per length")
        ax.set_ylabel(m)
        ax.legend(fontsize=9)
        ax = axes[1, k]
        ax.loglog(w, e, "o-", label="SPH")
        if gm:
            ax.loglog([g["wall_seconds"] for g in gm], [g["errors"][m] for g in gm], "s--", label="py-pde")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel(m)
        ax.legend(fontsize=9)
    fig.suptitle(f"{summary['case']}: error against resolution and cost")
    fig.tight_layout()
    path = Path(out) / f"convergence_{summary['case']}.png"
    fig.savefig(path)
    plt.close(fig)
    return path
