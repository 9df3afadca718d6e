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
