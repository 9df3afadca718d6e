"""Time budgets in calibration units: a fixed workload measured at the start of a build, so that a budget
judges the code and not the machine.

A wall-clock budget (make test 10 min, make report 15 min, the fine report 45 min) is met or missed by
the machine as much as by the code: on these shared machines the same build's speed drifts 10-40 %
within hours. So every report, and a whole `make test`, first times ``WORKLOAD`` (a numpy and a numba
kernel of fixed size, single-threaded, a few seconds together); one calibration unit is its median wall
time on the machine at that moment, and each phase is stated in seconds and in units. The budgets are
held in units, fixed on the machine the history first recorded (machine id ``REFERENCE_MACHINE``, where
one unit took ``REFERENCE_UNIT_SECONDS``): a machine 1.5x slower then takes 1.5x the seconds for the same
units, and a regression shows as more units, not as more seconds.

The workload defines the unit: never change it without measuring ``REFERENCE_UNIT_SECONDS`` again on
the reference machine (and saying so in the history). It depends on nothing else of skelsph, so an
optimisation of the suite's own loops does not move the unit.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

# wall-clock budgets on the reference machine (s), the project's targets
BUDGET_SECONDS = {"make test": 600.0, "make report": 900.0, "fine report": 2700.0}
REFERENCE_MACHINE = "7e8cba392393"  # skelsph.studies.history.machine()["id"] of the history's first record
REFERENCE_UNIT_SECONDS = 2.05  # the median of `measure()` there: see docs/notes/constants.md
BUDGET_UNITS = {name: seconds / REFERENCE_UNIT_SECONDS for name, seconds in BUDGET_SECONDS.items()}

NUMPY_SIZE = 2_000_000  # values sorted and transformed per repeat
NUMPY_REPEATS = 16
NUMBA_SIZE = 1_600_000  # points of the banded pair sum
NUMBA_BAND = 48  # neighbours on each side


def _numpy_work() -> float:
    """Sorts and elementwise transcendental sums on fixed random data: memory-bound numpy, one thread."""
    x = np.random.default_rng(20261225).random(NUMPY_SIZE)
    total = 0.0
    for _ in range(NUMPY_REPEATS):
        y = np.sort(x)
        total += float(np.exp(-y * y).cumsum()[-1])
    return total


def _numba_kernel():
    import numba

    @numba.njit(cache=False)
    def band_sum(x, band):
        """sum over i, |i - j| <= band, of exp(-(x_i - x_j)^2): a pair loop like SPH's, without its data."""
        n, s = len(x), 0.0
        for i in range(n):
            for j in range(max(0, i - band), min(n, i + band + 1)):
                d = x[i] - x[j]
                s += math.exp(-d * d)
        return s

    return band_sum


def _timed(fn, *args) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def measure(repeats: int = 3) -> dict:
    """The workload ``repeats`` times; ``unit_seconds`` is the median of the totals (numpy + numba; numpy
    alone where numba is not installed, flagged). The numba kernel's compilation is excluded."""
    try:
        kernel = _numba_kernel()
        x = np.random.default_rng(7).random(NUMBA_SIZE) * 10.0
        kernel(x[:100], 2)  # compile
    except ImportError:
        kernel = None
    runs = []
    for _ in range(repeats):
        numpy_s = _timed(_numpy_work)
        numba_s = _timed(kernel, x, NUMBA_BAND) if kernel is not None else None
        runs.append({"numpy_seconds": numpy_s, "numba_seconds": numba_s, "total": numpy_s + (numba_s or 0.0)})
    return {"unit_seconds": statistics.median(r["total"] for r in runs),
            "numpy_seconds": statistics.median(r["numpy_seconds"] for r in runs),
            "numba_seconds": statistics.median(r["numba_seconds"] for r in runs) if kernel is not None else None,
            "complete": kernel is not None, "repeats": runs}


def budget_verdict(name: str, phase_seconds: dict[str, float], calibration: dict) -> dict:
    """Each phase in seconds and units, their total, and whether the budget ``name`` (BUDGET_UNITS) is met."""
    unit = calibration["unit_seconds"]
    total = sum(phase_seconds.values())
    budget = BUDGET_UNITS[name]
    return {"budget": name, "unit_seconds": unit, "budget_units": budget,
            "budget_seconds_here": budget * unit, "reference_seconds": BUDGET_SECONDS[name],
            "phases": {k: {"seconds": v, "units": v / unit} for k, v in phase_seconds.items()},
            "total_seconds": total, "total_units": total / unit, "met": total / unit <= budget,
            "margin": (budget - total / unit) / budget, "calibration_complete": calibration.get("complete", True)}


def describe(verdict: dict) -> str:
    """One line: the total in seconds and units against the budget."""
    return (f"{verdict['budget']}: {verdict['total_seconds']:.0f} s = {verdict['total_units']:.0f} calibration units "
            f"(1 unit = {verdict['unit_seconds']:.2f} s here); budget {verdict['budget_units']:.0f} units "
            f"({verdict['reference_seconds']:.0f} s on the reference machine, {verdict['budget_seconds_here']:.0f} s here): "
            f"{'met' if verdict['met'] else 'OVER'} (margin {100 * verdict['margin']:+.0f} %)")
