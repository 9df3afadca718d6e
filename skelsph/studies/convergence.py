"""Convergence studies: one case run at several particle spacings, beside its grid (py-pde) solutions.

A case with a ``[convergence]`` table names the spacings (m) and the error metrics of its validator to
follow. ``run_convergence`` runs the case once per spacing (frames off), reads each run's metrics and
wall time, and computes the observed order p of each metric from the least-squares slope of
log(error) against log(N), N = ``length`` / spacing (particles per length; ``eulerian.observed_order``).
The grid side comes from the validator's ``grid`` table (py-pde at several cell counts, written into
every run's metrics.json as ``validator_info``), so both methods' errors, orders and wall times sit in
one convergence.json, and ``figures.convergence_figure`` draws error against resolution and against
wall time for both.

``[convergence.tolerances]`` may bound the orders: ``<metric>_order = { min = 0.8 }``. A metric named in
``extrapolate`` (a signed error that levels off, e.g. an impact's lateness) is fitted as e0 + C dx^p over
the ladder (``richardson``); ``<metric>_extrapolated`` and ``<metric>_richardson_order`` bound e0 and p.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from skelsph.schema import CaseError

from .executor import run_calls, worker_count

def _run_one(name: str, spacing: float, overrides: dict, out: Path, variant: str = "reference") -> dict:
    from skelsph.case import load_case
    from skelsph.run import run_case

    case = load_case(name, tier=None, overrides={**overrides, "sph.spacing": spacing})
    return run_case(case, out, variant=variant, fallback=variant != "reference", frames=False, progress=False)


def run_convergence(name: str, out: str | Path, overrides: dict | None = None, jobs: int | None = None,
                    variant: str = "numba") -> dict:
    """Run the study of case ``name`` into ``out`` and write convergence.json and convergence.png; each
    spacing runs with ``variant`` (the compiled one by default, with the reference's code for any
    effect it has no twin of: its agreement with the reference is tested)."""
    from skelsph import eulerian
    from skelsph.case import load_case
    from skelsph.output import write_json

    overrides = dict(overrides or {})
    base = load_case(name, tier=None, overrides=overrides)  # refuses bad input before anything runs
    conv = base["convergence"]
    if conv is None:
        raise CaseError(base.file, "convergence", "<missing>", "this case declares no [convergence] study")
    from skelsph.run import make_validator

    spacings = list(conv["spacings"])
    for s in spacings:  # each spacing must load (memory estimate, domain, its validator) before anything is written
        make_validator(load_case(name, tier=None, overrides={**overrides, "sph.spacing": s}))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = worker_count(jobs, len(spacings))
    print(f"convergence of {base.name}: {len(spacings)} spacings on {jobs} process(es)", file=sys.stderr)
    dirs = [out / f"N{conv['length'] / s:.4g}" for s in spacings]
    calls = [(name, s, overrides, d, variant) for s, d in zip(spacings[::-1], dirs[::-1])]
    results = run_calls(_run_one, calls, jobs=jobs)[::-1]  # the finest first, so the pool finishes together
    sizes = [conv["length"] / s for s in spacings]
    sph = []
    for s, n, d, r in zip(spacings, sizes, dirs, results):
        sph.append({"spacing": s, "N": n, "run_dir": d.name, "wall_seconds": r["wall_seconds"],
                    "n_fluid": r["n_fluid"], "passed": r["passed"],
                    "errors": {m: r["metrics"][m]["value"] for m in conv["metrics"]}})
    grid = (results[-1].get("validator_info") or {}).get("grid", [])
    orders = {}
    for m in conv["metrics"]:
        sph_order = eulerian.observed_order(sizes, [row["errors"][m] for row in sph])
        gm = [row for row in grid if m in row.get("errors", {})]
        grid_order = eulerian.observed_order([g["cells"] for g in gm], [g["errors"][m] for g in gm]) if gm else None
        orders[m] = {"sph": sph_order, "grid": grid_order}
    extrapolated = {}
    for m in conv.get("extrapolate", []):
        order, limit = richardson(spacings, [row["errors"][m] for row in sph])
        extrapolated[m] = {"spacings": spacings, "values": [row["errors"][m] for row in sph],
                           "richardson_order": order, "extrapolated": limit}
    checks = {}
    for key, tol in conv["tolerances"].items():
        m = next((m for m in extrapolated if key in (f"{m}_extrapolated", f"{m}_richardson_order")), None)
        value = (extrapolated[m][key[len(m) + 1:]] if m is not None else orders[key[: -len("_order")]]["sph"])
        ok = math.isfinite(value) and (tol["min"] is None or value >= tol["min"]) and (tol["max"] is None or value <= tol["max"])
        checks[key] = {"value": value, "tolerance": tol, "passed": bool(ok)}
    summary = {"case": base.name, "variant": variant, "length": conv["length"], "metrics": conv["metrics"], "sph": sph,
               "grid": grid, "orders": orders, "extrapolated": extrapolated, "checks": checks,
               "self_convergence": self_convergence(dirs, sizes, conv["series"], conv["series_axis"]),
               "passed": all(c["passed"] for c in checks.values())}
    write_json(out / "convergence.json", summary)

    summary["figure"] = str(convergence_figure(summary, out))
    return summary


def richardson(spacings: list[float], values: list[float]) -> tuple[float, float]:
    """Fit e(dx) = e0 + C dx^p to a ladder of three or more spacings (least squares; exact for three) and
    return (p, e0): the observed order and the value extrapolated to dx -> 0 (Richardson 1911; Roache
    1998 §5 for unequal ratios). p is searched in [-4, 8]: a ladder that moves away as dx falls has
    p <= 0, and then no limit (e0 nan); a best p on either end of the range means the ladder is not in
    its asymptotic range (no order fits it), and both are nan."""
    import numpy as np
    from scipy.optimize import minimize_scalar

    h, e = np.asarray(spacings, float), np.asarray(values, float)
    if len(h) < 3 or not np.all(np.isfinite(e)):
        return math.nan, math.nan
    h = h / h.max()  # the fit is scale-free in dx

    def fit(p: float):
        basis = np.column_stack([np.ones_like(h), h ** p])
        coef, *_ = np.linalg.lstsq(basis, e, rcond=None)
        return coef, float(np.sum((basis @ coef - e) ** 2))

    grid = np.linspace(-4.0, 8.0, 241)
    grid = grid[np.abs(grid) > 1e-9]
    start = grid[int(np.argmin([fit(p)[1] for p in grid]))]
    best = minimize_scalar(lambda p: fit(p)[1], bounds=(max(start - 0.05, -4.0), min(start + 0.05, 8.0)), method="bounded")
    p = float(best.x)
    if p <= -4.0 + 1e-3 or p >= 8.0 - 1e-3:
        return math.nan, math.nan
    return (p, float(fit(p)[0][0])) if p > 0 else (p, math.nan)


def self_convergence(dirs: list[Path], sizes: list[float], series: list[str], axis: str) -> dict:
    """How far each observed series moves between successive resolutions: for runs k and k+1, the mean
    |y_k+1(x) - y_k(x)| over the finer run's observations x within both runs' ranges (the coarser one
    linearly interpolated). A solution that converges at order p moves by ~C N^-p, so successive
    differences fall by (N_k+1 / N_k)^p; their observed order is the least-squares slope of log
    difference against log N (of the finer run of each pair). This is the convergence of the simulation
    to its own limit, which a comparison with an experiment cannot show when the model leaves out some of
    the experiment's physics (the error against the data then levels off at that model error)."""
    import json

    import numpy as np

    from skelsph import eulerian

    if not series:
        return {}
    obs = []
    for d in dirs:
        rows = json.loads((d / "observations.json").read_text())
        obs.append({key: np.array([r[key] for r in rows if key in r and axis in r], dtype=float)
                    for key in [axis, *series]})
    out = {}
    for key in series:
        diffs, ns = [], []
        for a, b, n in zip(obs[:-1], obs[1:], sizes[1:]):
            xa, xb = a[axis], b[axis]
            if len(a[key]) < 2 or len(b[key]) < 1:
                continue
            sel = (xb >= xa.min()) & (xb <= xa.max())
            diffs.append(float(np.mean(np.abs(b[key][sel] - np.interp(xb[sel], xa, a[key])))))
            ns.append(n)
        out[key] = {"N": ns, "differences": diffs,
                    "order": eulerian.observed_order(ns, diffs) if len(diffs) >= 2 else math.nan}
    return out


def print_convergence(summary: dict) -> None:
    ms = summary["metrics"]
    print(f"{summary['case']}: SPH (N = {summary['length']:.3g} m / spacing)")
    w = {m: max(20, len(m) + 2) for m in ms}  # a column as wide as its metric's name
    print("  " + "N".ljust(8) + "wall s".ljust(9) + "".join(m.ljust(w[m]) for m in ms))
    for row in summary["sph"]:
        print("  " + f"{row['N']:<8.4g}{row['wall_seconds']:<9.1f}" + "".join(f"{row['errors'][m]:<{w[m]}.4g}" for m in ms))
    if summary["grid"]:
        print("py-pde (cells)")
        for row in summary["grid"]:
            errs = row.get("errors", {})
            print("  " + f"{row['cells']:<8d}{row['wall_seconds']:<9.2f}" + "".join(
                f"{errs[m]:<{w[m]}.4g}" if m in errs else "-".ljust(w[m]) for m in ms))
    print("observed orders")
    for m, o in summary["orders"].items():
        g = "-" if o["grid"] is None else f"{o['grid']:.2f}"
        print(f"  {m:32s} SPH {o['sph']:.2f}   py-pde {g}")
    for m, x in (summary.get("extrapolated") or {}).items():
        ladder = ", ".join(f"dx {s:.4g}: {v:.4g}" for s, v in zip(x["spacings"], x["values"]))
        print(f"  {m}: {ladder}; Richardson order {x['richardson_order']:.2f}, at dx -> 0 {x['extrapolated']:.4g}")
    for key, c in summary["checks"].items():
        tol = c["tolerance"]
        bounds = " and ".join(f"{b} {tol[b]:g}" for b in ("min", "max") if tol.get(b) is not None)
        print(f"  {key}: {c['value']:.3g} {'PASS' if c['passed'] else 'FAIL'} ({bounds})")
    if summary.get("self_convergence"):
        print("self-convergence (mean |y_finer - y_coarser| between successive resolutions, N of the finer)")
        for key, sc in summary["self_convergence"].items():
            pairs = ", ".join(f"N {n:.4g}: {d:.4g}" for n, d in zip(sc["N"], sc["differences"]))
            print(f"  {key:24s} {pairs}   order {sc['order']:.2f}")


def convergence_figure(summary: dict, out: Path) -> Path:
    """Error against resolution (SPH particles per length, py-pde cells per length) and against wall
    time, for each metric of a convergence study (skelsph.studies.convergence)."""
    from skelsph.plotting import pyplot

    plt = pyplot()
    metrics = summary["metrics"]
    selfc = summary.get("self_convergence") or {}
    cols = len(metrics) + (1 if selfc else 0)
    fig, axes = plt.subplots(2, cols, figsize=(4.4 * cols, 7.6), squeeze=False)
    if selfc:  # the last column: how far each series moves between successive resolutions
        ax = axes[0, -1]
        for key, sc in selfc.items():
            if sc["differences"]:
                ax.loglog(sc["N"], sc["differences"], "o-", label=f"{key} (order {sc['order']:.2f})")
        ax.set_xlabel("particles per length (the finer run of each pair)")
        ax.set_ylabel("mean |y_finer - y_coarser|")
        ax.set_title("self-convergence", fontsize=10)
        ax.legend(fontsize=9)
        axes[1, -1].axis("off")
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
