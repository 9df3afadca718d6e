"""matplotlib for figures drawn from saved runs: the Agg backend (no display) and the house style."""

from __future__ import annotations


def pyplot():
    """matplotlib.pyplot with the Agg backend and the suite's style."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 11, "axes.grid": True, "grid.alpha": 0.3, "figure.dpi": 110})
    return plt


def load_run(run):
    """(metrics.json, the resolved Case of its case.toml) of a saved run directory."""
    import json
    from pathlib import Path

    from skelsph.schema import Case

    run = Path(run)
    return json.loads((run / "metrics.json").read_text()), Case.of_run(run)
