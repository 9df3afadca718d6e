"""The impact_pressure validator (SPHERIC test 2, Kleefsman et al. 2005): its probe reads the pressure
of the fluid beside a wall and 0 when dry; its impact time and first peak come from the series as
defined; the measured series passes its own gates, and series that arrive late or peak too high fail."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from reference.smoothing_kernels import make_kernel
from reference.state import ParticleKind, ParticleState
from skelsph.case import load_case
from skelsph.validators import VALIDATORS
from skelsph.validators.impact_pressure import first_peak, impact_time, probe_pressure

DX = 0.01


def _half_space(fluid_pressure=500.0, gap=0.0):
    """3D lattice: wall particles at x < 0, fluid at gap < x < 3 dx (support 3 dx)."""
    g = (np.arange(-6, 6) + 0.5) * DX
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    wall = x[:, 0] < 0
    keep = wall | ((x[:, 0] > gap) & (x[:, 0] < 3 * DX))
    x, wall = x[keep], wall[keep]
    kind = np.where(wall, ParticleKind.WALL, ParticleKind.FLUID).astype(np.int8)
    st = ParticleState(x, np.zeros_like(x), np.full(len(x), 1000.0 * DX**3), kind)
    st.density[:] = 1000.0
    st.pressure[:] = np.where(wall, 0.0, fluid_pressure)
    fi = np.flatnonzero(st.fluid)
    return st, cKDTree(x[fi]), fi, cKDTree(x[~st.fluid])


def test_a_submerged_probe_on_a_wall_reads_the_fluid_pressure():
    st, tree, fi, walls = _half_space(500.0)
    kernel = make_kernel("wendland_c2", 3 * DX, 3)
    p, share = probe_pressure(st, np.zeros(3), kernel, tree, fi, walls, DX**3)
    assert p == pytest.approx(500.0)
    assert share == pytest.approx(1.0, abs=0.1)


def test_a_probe_with_too_little_fluid_reads_dry():
    st, tree, fi, walls = _half_space(500.0, gap=2 * DX)  # a sheet of fluid passing 2 dx off the face
    kernel = make_kernel("wendland_c2", 3 * DX, 3)
    p, share = probe_pressure(st, np.array([0.0, 0.0, 0.0]), kernel, tree, fi, walls, DX**3)
    assert share < 0.5 and p == 0.0


def test_impact_time_and_first_peak_as_defined():
    t = np.linspace(0, 3, 301)
    p = np.where(t < 1.5, 0.0, 2.0 * np.exp(-(t - 1.6) ** 2 / 0.01))
    ti = impact_time(t, p, 0.25)
    assert ti == pytest.approx(1.5)  # the first sample of the jump (to 0.74)
    assert first_peak(t, p, ti, 0.5) == pytest.approx(2.0, rel=1e-3)
    assert math.isnan(impact_time(t, np.zeros_like(t), 0.25))


def _evaluate(transform):
    case = load_case("dam_break_obstacle_3d", tier="coarse")
    v = VALIDATORS["impact_pressure"](case["validation"], case)
    T = np.linspace(0.0, 2.53, 2531)
    history = [{"t": x / v._time_scale, "T": x} for x in T]
    for name, (_, data) in v._probes.items():
        td, pd = transform(data[:, 0], data[:, 1])
        held = pd[np.clip(np.searchsorted(td, T, side="right") - 1, 0, None)]
        # a dense record: the samples held up to the impact (so the rise starts at its sample), linear after
        P = np.where(T < impact_time(td, pd, 0.25), held, np.interp(T, td, pd))
        for h, val in zip(history, P):
            h[f"P_{name}"] = float(val)
    sim = SimpleNamespace(n_wall_crossings=0, n_wall_penetrations=0)
    metrics = v.evaluate(sim, history, {})
    tol = case["validation"]["tolerances"]
    return {k: (metrics[k], metrics[k] <= tol[k]["max"]) for k in tol}


def test_the_measured_series_passes_its_own_gates():
    verdicts = _evaluate(lambda t, p: (t, p))
    assert all(ok for _, ok in verdicts.values()), verdicts
    # the record read through its own filter: averaging over one sampling interval moves part of the rise
    # before the impact sample (P3's interval is 0.063 in T), a few per cent of the impulse
    assert all(value < 0.03 for value, _ in verdicts.values()), verdicts


@pytest.mark.parametrize("wrong,failing", [
    (lambda t, p: (t, p * 1.5), "pressure_impulse_rel_error"),      # impacts 50 % too hard
    (lambda t, p: (t, p * 0.5), "pressure_impulse_rel_error"),      # and 50 % too soft
    (lambda t, p: (t, np.where(t > 1.75, 0.2 * p, p)), "pressure_impulse_rel_error_P1"),  # a spike, no load after
])
def test_wrong_physics_fails_the_gates(wrong, failing):
    verdicts = _evaluate(wrong)
    assert not any(ok for k, (_, ok) in verdicts.items() if k.startswith(failing)), verdicts


@pytest.mark.parametrize("ladder, passes", [
    ([0.067, 0.058, 0.052], True),    # converging (order 1.5 in dx) towards about 3 % late
    ([0.120, 0.101, 0.090], False),   # converging, but towards 7 % late: a model error resolution will not close
    ([0.040, 0.055, 0.075], False),   # moving away as dx falls: no limit (order <= 0)
])
def test_the_impact_time_is_judged_by_its_richardson_limit(ladder, passes):
    """The case's [convergence] gates on its dx ladder: the lateness at dx -> 0 within 5 % and a positive
    order; a per-tier lateness is only reported."""
    import math

    from skelsph.studies.convergence import richardson

    case = load_case("dam_break_obstacle_3d", tier="coarse")
    conv = case["convergence"]
    order, limit = richardson(conv["spacings"], ladder)
    tol = conv["tolerances"]
    ok = (math.isfinite(limit) and tol["impact_lateness_P1_extrapolated"]["min"] <= limit
          <= tol["impact_lateness_P1_extrapolated"]["max"] and order >= tol["impact_lateness_P1_richardson_order"]["min"])
    assert ok is passes, (order, limit)
    assert "impact_time_rel_error_P1" not in case["validation"]["tolerances"]


def test_its_state_goes_into_a_checkpoint():
    """A checkpoint stores the validator's public state as JSON (skelsph.run.vars_of): the kernel and the
    data stay private."""
    import json

    from skelsph.run import vars_of

    case = load_case("dam_break_obstacle_3d", tier="coarse")
    json.dumps(vars_of(VALIDATORS["impact_pressure"](case["validation"], case)))
