"""Figures of the control methods: the search landscapes and the root cause of an unfilled shape.

* ``landscape_figures``: per figure case, the IoU over the grid of each method's two strongest
  parameters (skelsph.studies.search), the best point of the grid circled and the best member's
  score in the title;
* ``root_cause_figure``: per figure case, from the saved runs of the published and skeletal rows, at the
  metric time: each skeletal particle's coverage deficit alpha_c (the pull it still exerts) and the fluid
  particles nearest it against those that fill the target's voxels nearest it (where the fluid went),
  and the coverage deficit and misplaced fraction over time.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def _short(key: str) -> str:
    return key.split(".")[-1]


def search_rows(searches: dict) -> list[dict]:
    """Rows of the page's search table, one per (case, method)."""
    rows = []
    for (case, method), s in sorted(searches.items()):
        start = s.get("start") or {}
        best = {_short(k): v for k, v in s["best"]["overrides"].items() if k != "time.end" and start.get(k) != v}
        commits = sorted({(r.get("commit") or "")[:12] for r in s["records"]})
        rows.append({"case": case, "method": method, "evaluations": s["evaluations"], "best": s["best"],
                     "best_text": ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                                            for k, v in best.items()) or "the search's start",
                     "commit": ", ".join(commits)})
    return rows


def confirmation_rows(saved: dict) -> list[dict]:
    """Rows of the page's table of the best members run again: the repeats' IoU range (coarse) and the
    fine tier with the same parameters, per (case, method)."""
    rows = []
    for case in sorted(set(saved["repeats"]) | set(saved["fine"])):
        reps = (saved["repeats"].get(case) or {}).get("rows", {})
        fine = (saved["fine"].get(case) or {}).get("rows", {})
        for method in ("published", "skeletal", "distance_field", "volume_sampling"):
            r, f = reps.get(method), fine.get(method)
            if r or f:
                rows.append({"case": case, "method": method, "iou_range": (r or {}).get("iou_range"),
                             "fine_iou": ((f or {}).get("metrics") or {}).get("iou"),
                             "fine_part": ((f or {}).get("metrics") or {}).get("part_iou_min"),
                             "fine_score": (f or {}).get("score"), "fine_status": (f or {}).get("status")})
    return rows


def landscape_figures(searches: dict, out: Path) -> list[tuple[Path, str]]:
    from skelsph.plotting import pyplot

    plt = pyplot()
    figures = []
    for case in sorted({c for c, _ in searches}):
        methods = [m for m in ("published", "skeletal") if (case, m) in searches]
        fig, axes = plt.subplots(1, len(methods), figsize=(5.2 * len(methods), 4.2), squeeze=False)
        for ax, method in zip(axes[0], methods):
            s = searches[(case, method)]
            land = s["landscape"]
            iou = np.array([[np.nan if v is None else v for v in row] for row in land["iou"]], float)
            image = ax.imshow(iou.T, origin="lower", cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
            va, vb = land["values"]
            ax.set_xticks(range(len(va)), [f"{v:g}" for v in va])
            ax.set_yticks(range(len(vb)), [f"{v:g}" for v in vb])
            ax.set_xlabel(_short(land["axes"][0]))
            ax.set_ylabel(_short(land["axes"][1]))
            for i in range(len(va)):
                for j in range(len(vb)):
                    if np.isfinite(iou[i, j]):
                        ax.text(i, j, f"{iou[i, j]:.2f}", ha="center", va="center", fontsize=7,
                                color="w" if iou[i, j] < 0.6 else "k")
            score = np.array(land["score"], float)
            i, j = np.unravel_index(np.nanargmax(score), score.shape)
            ax.plot(i, j, "o", mfc="none", mec="r", ms=18, mew=2)
            ax.set_title(f"{method}: IoU over the grid ({s['evaluations']} evaluations)\n"
                         f"best member: score {s['best']['score']:.3f}, IoU {s['best']['metrics'].get('iou') or 0:.3f}",
                         fontsize=9)
            fig.colorbar(image, ax=ax, shrink=0.8, label="IoU")
        fig.suptitle(f"{case}: the search landscapes (coarse tier; circle: the grid's best score)", fontsize=10)
        fig.tight_layout()
        path = out / f"search_{case}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        figures.append((path, f"{case}: IoU over each method's two strongest parameters, equal budgets "
                              "(skelsph search); the stages that follow the grid are in search.json."))
    return figures


def root_cause_figure(runs_dir: Path, out: Path, cases: dict) -> list[tuple[Path, str]]:
    """``cases``: {figure case: (skeletal case, published case)} (skelsph.studies.search.ROWS)."""
    from skelsph.output import find_runs
    from skelsph.plotting import pyplot

    plt = pyplot()
    found = find_runs(runs_dir)
    rows = [(c, m, found.get(name)) for c, names in cases.items() for m, name in zip(("skeletal", "published"), names)]
    rows = [(c, m, r) for c, m, r in rows if r is not None and (r / "observations.json").exists()]
    if not rows:
        return []
    fig, axes = plt.subplots(len(rows), 2, figsize=(11, 2.6 * len(rows)), squeeze=False)
    for (case, method, run), (ax0, ax1) in zip(rows, axes):
        info = json.loads((run / "metrics.json").read_text()).get("validator_info") or {}
        sk = info.get("skeletal") or {}
        if sk:
            order = np.argsort(sk["expected"])
            x = np.arange(len(order))
            ax0.bar(x, np.array(sk["expected"])[order], color="0.8", label="target's share (T_c)")
            ax0.plot(x, np.array(sk["held"])[order], "b.", ms=4, label="fluid held (N_c)")
            ax0.plot(x, np.array(sk["carried"])[order], "g_", ms=5, label="fit's count (n_c)")
            ax2 = ax0.twinx()
            ax2.plot(x, np.array(sk["alpha"])[order], "r-", lw=0.8)
            ax2.set_ylim(0, 1.05)
            ax2.set_ylabel("alpha_c", color="r", fontsize=8)
            ax0.set_xlabel("skeletal particle (by target share)", fontsize=8)
            ax0.set_ylabel("fluid particles", fontsize=8)
            ax0.legend(fontsize=6, loc="upper left")
        ax0.set_title(f"{case}, {method}: at the metric time", fontsize=9)
        obs = json.loads((run / "observations.json").read_text())
        t = [o["t"] for o in obs]
        ax1.plot(t, [o.get("coverage_deficit", np.nan) for o in obs], "r-", label="coverage deficit (mean alpha_c)")
        ax1.plot(t, [o.get("misplaced_fraction", np.nan) for o in obs], "b-", label="misplaced fraction")
        ax1.plot(t, [o["iou"] for o in obs], "k-", label="IoU")
        ax1.set_ylim(0, 1.05)
        ax1.set_xlabel("t (s)", fontsize=8)
        ax1.legend(fontsize=6)
    fig.tight_layout()
    path = out / "control_root_cause.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return [(path, "Why the shapes fill or not: per skeletal particle at the metric time, the fluid it holds (its "
                   "nearest particles) against the target's share nearest it and the fit's count n_c, with its "
                   "coverage deficit alpha_c (red); and over time the mean deficit, the misplaced fraction and the IoU.")]
