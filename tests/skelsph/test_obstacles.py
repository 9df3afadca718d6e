"""Obstacles (``[[obstacles]]``: solid boxes of wall particles inside the domain) and delta-SPH density
diffusion (``sph.density_diffusion``): how a case declares them, the clear errors for bad ones, and the
compiled variant against the reference on a 2D dam break against a block with both."""

import numpy as np
import pytest

from skelsph.schema import CaseError
from reference.state import ParticleKind
from skelsph.build import build, obstacle_particles
from skelsph.case import load_case

CASE = """
[case]
name = "dam_break_block_2d"
description = "test: a 2D dam break against a block"
dimension = 2
[time]
end = 0.3
step = "adaptive"
output_interval = 0.1
observe_interval = 0.01
[fluid]
rest_density = 1000.0
eos = { type = "ideal_gas", stiffness = 400.0, clamp_negative = true }
[sph]
spacing = 0.005
support_factor = 3.0
density_kernel = "wendland_c2"
density = "continuity"
density_diffusion = 0.1
[domain]
lower = [-0.02, -0.02]
upper = [0.42, 0.3]
[boundary]
container_lower = [0.0, 0.0]
container_upper = [0.4, 0.25]
walls = ["x-", "x+", "y-"]
layers = 3
no_slip = false
[[obstacles]]
name = "block"
lower = [0.25, 0.0]
upper = [0.29, 0.04]
[[fluid_blocks]]
lower = [0.0, 0.0]
upper = [0.1, 0.15]
[[effects]]
type = "gravity"
acceleration = [0.0, -9.81]
[[effects]]
type = "pressure_monaghan1992"
kernel = "wendland_c2"
[[effects]]
type = "artificial_viscosity_monaghan1992"
alpha = 0.02
kernel = "wendland_c2"
"""


def _write(tmp_path, text=CASE):
    path = tmp_path / "dam_break_block_2d.toml"
    path.write_text(text)
    return path


def test_an_obstacle_is_a_solid_block_of_wall_particles_centred_in_its_box(tmp_path):
    case = load_case(_write(tmp_path), tier=None)
    sim = build(case)
    st = sim.state
    dx = case["sph"]["spacing"]
    block = np.all((st.position > [0.25, 0.0]) & (st.position < [0.29, 0.04]), axis=1)
    assert np.count_nonzero(block) == 8 * 8  # 0.04 / 0.005 cells on each axis
    assert np.all(st.kind[block] == ParticleKind.WALL)
    pts = obstacle_particles([0.0, 0.0], [0.043, 0.02], dx)  # 8.6 cells: 9, centred on the box
    assert pts.shape == (9 * 4, 2)
    assert pts[:, 0].min() - dx / 2 == pytest.approx(0.0215 - 4.5 * dx)


@pytest.mark.parametrize("edit,key", [
    ('upper = [0.29, 0.04]', "obstacles[0].upper"),     # replaced below with a bad value
    ('lower = [0.25, 0.0]', "obstacles[0].lower"),
])
def test_bad_obstacles_are_refused_with_file_key_and_value(tmp_path, edit, key):
    bad = {"obstacles[0].upper": 'upper = [0.24, 0.04]', "obstacles[0].lower": 'lower = [0.25, -0.5]'}[key]
    path = _write(tmp_path, CASE.replace(edit, bad, 1))
    with pytest.raises(CaseError) as err:
        load_case(path, tier=None)
    assert err.value.key == key and path.name in str(err.value)


def test_an_obstacle_needs_the_wall_model_and_must_not_hold_fluid(tmp_path):
    no_walls = CASE.split("[boundary]")[0] + "[[obstacles]]" + CASE.split("[[obstacles]]")[1]
    with pytest.raises(CaseError, match="need a \\[boundary\\]"):
        load_case(_write(tmp_path, no_walls), tier=None)
    over = CASE.replace("lower = [0.25, 0.0]", "lower = [0.05, 0.0]").replace("upper = [0.29, 0.04]", "upper = [0.09, 0.04]")
    with pytest.raises(CaseError, match="start inside the obstacle block"):
        build(load_case(_write(tmp_path, over), tier=None))


def test_density_diffusion_needs_the_continuity_form(tmp_path):
    path = _write(tmp_path, CASE.replace('density = "continuity"', 'density = "summation"'))
    with pytest.raises(CaseError) as err:
        load_case(path, tier=None)
    assert err.value.key == "sph.density_diffusion"


def test_the_hydrostatic_density_diffusion_needs_gravity_and_a_known_form(tmp_path):
    """sph.density_diffusion_form = "fourtakas2019" takes g from the gravity effect: without one the
    build refuses it, naming the key; an unknown form is refused by the case's schema."""
    hydrostatic = CASE.replace("density_diffusion = 0.1", 'density_diffusion = 0.1\ndensity_diffusion_form = "fourtakas2019"')
    assert build(load_case(_write(tmp_path, hydrostatic), tier=None)).settings.density_diffusion_gravity is not None
    gravity = '[[effects]]\ntype = "gravity"\nacceleration = [0.0, -9.81]\n'
    assert gravity in hydrostatic
    weightless = hydrostatic.replace(gravity, "")
    with pytest.raises(CaseError) as err:
        build(load_case(_write(tmp_path, weightless), tier=None))
    assert err.value.key == "sph.density_diffusion_form" and "gravity" in str(err.value)
    with pytest.raises(CaseError, match="must be one of"):
        load_case(_write(tmp_path, CASE.replace("density_diffusion = 0.1", 'density_diffusion_form = "plain"')), tier=None)


def test_compiled_obstacle_and_density_diffusion_match_the_reference(tmp_path):
    case = load_case(_write(tmp_path), tier=None)
    ref, var = build(case), build(case, "numba")
    assert "reference" not in set(var.implementations.values())  # every effect compiled, no fallback
    for n in range(150):
        ref.step(1.0)
        var.step(1.0)
        if n == 0:
            for f in ("position", "velocity", "density"):
                a, b = getattr(ref.state, f), getattr(var.state, f)
                assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max(), f
    for f in ("position", "velocity", "density"):
        a, b = getattr(ref.state, f), getattr(var.state, f)
        assert np.abs(a - b).max() <= 1e-8 * np.abs(a).max(), f


def test_the_fluid_goes_around_the_block_not_through_it(tmp_path):
    """0.3 s: the front reaches the block (x = 0.25 m at about 0.15 s) and climbs it; no fluid centre may
    sit more than dx/2 inside it (wall_crossings counts the obstacle's faces too)."""
    case = load_case(_write(tmp_path), tier=None)
    sim = build(case, "numba")
    while sim.state.time < case["time"]["end"]:
        sim.step(case["time"]["end"])
    x = sim.state.position[sim.state.fluid]
    assert x[:, 0].max() > 0.29  # it went past the block
    assert sim.n_wall_penetrations == 0
