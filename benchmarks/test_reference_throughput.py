"""Step time and fluid-particle-steps per second of the reference on the 2D dam break in motion (from
mid-collapse, ``moving.py``) at ~5k and ~50k fluid particles (column width a = 0.05715 m, a/dx = 50 and 158)."""

import pytest

from moving import A, moving_sim


@pytest.mark.parametrize("per_width", [50, 158], ids=["2d_5k", "2d_50k"])
def test_reference_dam_break_2d_step(benchmark, step_seconds, per_width):
    sim = moving_sim("dam_break_2d", A / per_width, "reference")
    sim.step(1.0)  # first step outside the timing
    median = step_seconds(sim, steps=3)
    n = sim.state.n_fluid
    benchmark.extra_info.update({"n_fluid": n, "n_particles": sim.state.n, "step_seconds": median,
                                 "fluid_particle_steps_per_second": n / median})
