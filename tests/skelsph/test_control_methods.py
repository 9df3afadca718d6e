"""The control methods are kept apart: a row of the published, skeletal or volume-sampling method never
reads the target's geometry while stepping (the distance-field row does, and the count proves the
counter sees it); each method refuses what it does not allow, naming the file and key; the RBF shape
force is the skeleton's own density model, pushing fluid up its gradient below the level."""

import numpy as np
import pytest

from reference.control import targets
from skelsph.schema import CaseError
from skelsph.build import build
from skelsph.case import load_case

CONTROL = "effects.skeletal_control"
DISTANCE_FIELD = {f"{CONTROL}.method": "distance_field", f"{CONTROL}.confinement_weight": 300.0}
VOLUME = {f"{CONTROL}.method": "volume_sampling", f"{CONTROL}.placement": "volume", f"{CONTROL}.weighting": "uniform",
          f"{CONTROL}.volume_count": "skeleton"}


def _geometry_calls_while_stepping(monkeypatch, name, overrides, variant, steps=12, start=None):
    """Build the case (the skeleton and its fit may read the target), then count every call of a
    target's signed_distance or inside during ``steps`` steps."""
    case = load_case(name, tier="coarse", overrides={**overrides, **({"time.start": start} if start else {})})
    sim = build(case, variant, fallback=True)
    calls = {"n": 0}
    for cls in [c for c in vars(targets).values() if isinstance(c, type) and issubclass(c, targets.Target)]:
        for method in ("signed_distance", "inside"):
            if method in vars(cls):
                original = vars(cls)[method]

                def counted(self, *a, _f=original, **k):
                    calls["n"] += 1
                    return _f(self, *a, **k)

                monkeypatch.setattr(cls, method, counted)
    for _ in range(steps):
        sim.step(case["time"]["end"])
    return calls["n"]


@pytest.mark.slow(seconds=20)
@pytest.mark.parametrize("variant", ["reference", "numba"])
@pytest.mark.parametrize("name,overrides,start", [
    ("sphere_keyframe_2d", {}, 0.7),                # skeletal: the disk held (the RBF shape force acts)
    ("sphere_keyframe_2d_paper", {}, 0.7),          # published
    ("sphere_keyframe_2d_paper", VOLUME, 0.7),      # volume sampling
    ("letters_path_2d", {}, None),                  # skeletal, scripted paths
])
def test_no_method_but_the_distance_field_reads_the_target_while_stepping(monkeypatch, name, overrides, start, variant):
    assert _geometry_calls_while_stepping(monkeypatch, name, overrides, variant, start=start) == 0


@pytest.mark.parametrize("variant", ["reference", "numba"])
def test_the_counter_sees_the_distance_field_read_the_target(monkeypatch, variant):
    """The positive control: the same count on the distance-field row is at least one call a step."""
    assert _geometry_calls_while_stepping(monkeypatch, "sphere_keyframe_2d", DISTANCE_FIELD, variant, start=0.7) >= 12


@pytest.mark.parametrize("name,overrides,key", [
    ("sphere_keyframe_2d", {f"{CONTROL}.confinement_weight": 300.0}, f"{CONTROL}.confinement_weight"),
    ("sphere_keyframe_2d", {f"{CONTROL}.method": "distance_field"}, f"{CONTROL}.confinement_weight"),
    ("sphere_keyframe_2d", {f"{CONTROL}.placement": "volume"}, f"{CONTROL}.placement"),
    ("sphere_keyframe_2d_paper", {f"{CONTROL}.field_weight": 100.0}, f"{CONTROL}.field_weight"),
    ("sphere_keyframe_2d_paper", {f"{CONTROL}.weighting": "uniform"}, f"{CONTROL}.weighting"),
    ("sphere_keyframe_2d_paper", {**VOLUME, f"{CONTROL}.field_weight": 100.0}, f"{CONTROL}.field_weight"),
    ("sphere_keyframe_2d", {f"{CONTROL}.method": "published"}, "effects.pressure_monaghan1992"),
    ("sphere_keyframe_2d_paper", {"sph.density_kernel": "wendland_c2"}, "sph.density_kernel"),
])
def test_each_method_refuses_what_it_does_not_allow(name, overrides, key):
    if overrides.get(f"{CONTROL}.method") == "published":  # the skeletal row's own additions are refused first
        overrides = {**overrides, f"{CONTROL}.field_weight": 0.0}
    with pytest.raises(CaseError) as err:
        build(load_case(name, overrides=overrides))
    assert err.value.key == key and err.value.file.endswith(f"{name}.toml")


def test_every_control_case_names_its_method():
    from skelsph.case import available_cases, read_case_tables

    for path in available_cases():
        for e in read_case_tables(path).get("effects", []):
            if e.get("type") == "skeletal_control":
                assert e.get("method") in ("published", "skeletal"), path.name
    with pytest.raises(CaseError, match="method"):
        load_case("sphere_keyframe_2d", overrides={f"{CONTROL}.method": "mine"})


def _control(name="sphere_keyframe_2d", **overrides):
    case = load_case(name, overrides={f"{CONTROL}.{k}": v for k, v in overrides.items()})
    sim = build(case)
    return case, sim.effect("skeletal_control")


def test_the_shape_field_is_the_fitted_rbf_density_moved_with_the_skeleton():
    """rho^ of the shape force at the held keyframe is the fit's own density model (to the 3 r_c cut-off,
    exp(-9) of each term), and its gradient matches central differences of that model (the untruncated
    sum: the cut-off's small step would dominate a difference taken across it)."""
    case, control = _control()
    fit = control.skeletons[-1].fit
    rng = np.random.default_rng(1)
    x = np.array([0.15, 0.0]) + rng.uniform(-0.12, 0.12, (400, 2))
    rho, grad = control.field(x, 1.0)
    np.testing.assert_allclose(rho, fit.density(x), rtol=0, atol=2e-3 * fit.weights.max())
    step = 1e-6
    for k in range(2):
        e = np.zeros(2)
        e[k] = step
        fd = (fit.density(x + e) - fit.density(x - e)) / (2 * step)
        np.testing.assert_allclose(grad[:, k], fd, rtol=1e-4, atol=2e-3 * np.abs(grad).max())


def test_the_shape_force_pushes_up_the_field_below_the_level_and_nowhere_above():
    case, control = _control(field_weight=50.0, field_level=0.5)
    dx = case["sph"]["spacing"]
    rho0 = case["fluid"]["rest_density"]
    centre = np.array([[0.15, 0.0]])
    line = centre + np.outer(np.linspace(0.0, 0.14, 300), [1.0, 0.0])
    rho, grad = control.field(line, 1.0)
    a = control.shape_force(line, 1.0)
    norm = np.linalg.norm(grad, axis=1)
    phi = (0.5 * rho0 - rho) / np.where(norm > 0, norm, np.inf)  # first-order distance below the level
    inside = phi < -0.5 * dx
    assert inside[0] and np.all(a[inside] == 0)  # within the shape (a half spacing inside): no force
    outside = (phi > 0.5 * dx) & (norm > 0)
    assert outside.any()
    np.testing.assert_allclose(np.linalg.norm(a[outside], axis=1), 50.0, rtol=1e-12)  # the full W_f
    cos = np.einsum("ij,ij->i", a[outside], grad[outside]) / (50.0 * norm[outside])
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)  # up the gradient of rho^
    assert np.all(a[outside][:, 0] < 0)  # towards the disk's centre along this ray
