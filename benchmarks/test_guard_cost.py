"""Cost of the run-time guard against the step it protects (issue: below 2 % of the step time).

The guard checks every ``guard.interval`` steps (default 10); its cost per step is one check divided
by the interval. Measured on the 2D dam break in motion (mid-collapse, ``moving.py``) at ~5k and ~50k
fluid particles (a/dx = 50, 158), same run, same process: the median of the check and the median of a step. Ratio in extra_info; the target asserted.
"""

import time

import numpy as np
import pytest

from skelsph.case import load_case
from skelsph.guard import RunGuard

from moving import A, moving_sim


def sim_case(per_width):
    return load_case("dam_break_2d", tier="coarse", overrides={"sph.spacing": A / per_width})


@pytest.mark.parametrize("per_width", [50, 158], ids=["2d_5k", "2d_50k"])
def test_guard_cost_against_the_step(benchmark, per_width):
    sim = moving_sim("dam_break_2d", A / per_width, "reference")
    guard = RunGuard(sim_case(per_width)["guard"], sim)
    sim.step(1.0)
    step_times = []
    for _ in range(3):
        t0 = time.perf_counter()
        sim.step(1.0)
        step_times.append(time.perf_counter() - t0)
    step = float(np.median(step_times))
    benchmark.pedantic(guard.check, args=(sim, sim.stats.dt_chosen), rounds=20, iterations=1)
    check = benchmark.stats.stats.median
    per_step = check / guard.interval
    benchmark.extra_info.update({"n_fluid": sim.state.n_fluid, "step_seconds": step, "check_seconds": check,
                                 "interval": guard.interval, "cost_fraction_per_step": per_step / step})
    assert per_step < 0.02 * step, f"guard {per_step:.3g} s per step vs step {step:.3g} s"
