"""Validation figures, drawn only from saved run directories (metrics.json, observations.json,
state.npz, case.toml), so a report can be rebuilt without simulating.

Each function takes run directories and writes one PNG; ``validation_figures`` draws every figure
that the available runs allow and writes a small index.html beside them.
"""

from __future__ import annotations

import html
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

    fig, axes = plt.subplots(2, len(runs), figsize=(4.2 * len(runs), 7.6), squeeze=False)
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
    fig.tight_layout()
    path = out / "control_shapes.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def validation_figures(runs_dir: Path, out: Path) -> list[Path]:
    """Every figure the saved runs under ``runs_dir`` allow, plus index.html; returns the PNG paths."""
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
    write_index(runs, figures, out)
    return figures


def write_index(runs: list[Path], figures: list[Path], out: Path) -> None:
    rows = []
    for run in runs:
        m = json.loads((run / "metrics.json").read_text())
        link = html.escape(str(Path(run).resolve().relative_to(out.resolve()))) if Path(run).resolve().is_relative_to(out.resolve()) else html.escape(str(run))
        for name, v in m["metrics"].items():
            tol = v["tolerance"]
            tol_s = "" if tol is None else " ".join(f"{k} {t:.4g}" for k, t in tol.items() if t is not None)
            status = {True: "pass", False: "FAIL", None: "info"}[v["passed"]]
            val = "-" if v["value"] is None else f"{v['value']:.4g}"
            rows.append(f"<tr class='{status}'><td><a href='{link}'>{html.escape(m['case'])}</a></td><td>{html.escape(name)}</td>"
                        f"<td>{val}</td><td>{html.escape(tol_s)}</td><td>{status}</td></tr>")
        rows.append(f"<tr><td>{html.escape(m['case'])}</td><td>wall time (s) / particle-steps per s</td>"
                    f"<td>{m['wall_seconds']:.1f} / {m['particle_steps_per_second']:.3g}</td><td></td><td>info</td></tr>")
    imgs = "\n".join(f"<figure><img src='{f.name}' alt='{f.stem}'><figcaption>{f.stem}</figcaption></figure>" for f in figures)
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>skelsph validation</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:3px 8px}}
tr.FAIL{{background:#fdd}}tr.pass{{background:#efe}}img{{max-width:100%}}</style></head><body>
<h1>skelsph validation</h1>
<table><tr><th>case</th><th>metric</th><th>value</th><th>tolerance</th><th>result</th></tr>
{''.join(rows)}</table>
{imgs}
</body></html>
"""
    (out / "index.html").write_text(page)
