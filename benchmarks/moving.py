"""Fluid in motion for the benchmarks (``skelsph.studies.throughput``): the dam-break column at
mid-collapse, T = t sqrt(2 g / a) = 1, reached once per case, spacing and overrides with the numba
variant and cached as an explicit checkpoint in ``.benchmarks/states/`` (git-ignored; the set-up of that
state is excluded from every timing: a user pays it once per run, not per step)."""

from pathlib import Path

from skelsph.studies import throughput
from skelsph.studies.throughput import A, front, t_start, verlet_builds  # noqa: F401  (the benchmarks' names)

STATES = Path(__file__).resolve().parent.parent / ".benchmarks" / "states"


def moving_sim(name: str, spacing: float, variant: str = "numba", overrides: dict | None = None):
    """``throughput.moving_sim`` with the state cached in ``STATES``."""
    return throughput.moving_sim(name, spacing, variant, overrides, cache=STATES)
