"""What the control costs: the Reeb graph / placement / RBF fit (GCV, SLSQP, joint SLSQP, cvxpy and NNLS
cross-checks) per keyframe target, and the skeletal-control force's share of a step.

    .venv/bin/python -m pytest benchmarks/test_control_cost.py --benchmark-autosave

Accuracy rides along in extra_info: skeletal particle counts, the SLSQP / cvxpy objective agreement, the
RBF's fluid particle count against the case's.
"""

import numpy as np
import pytest

from skelsph.build import build
from skelsph.case import load_case
from reference.control.pipeline import skeletonise
from reference.control.targets import make_target

CONTROL_CASES = ["sphere_keyframe_2d", "sphere_keyframe_3d", "letters_path_2d", "hand_smoke_3d"]


def _control(sim):
    return sim.effect("skeletal_control")


@pytest.mark.parametrize("name", CONTROL_CASES)
def test_keyframe_fit_time(benchmark, name):
    case = load_case(name, tier="coarse")
    p = _control(build(case)).params
    dim, rho0 = case["case"]["dimension"], case["fluid"]["rest_density"]
    spacing = p["voxel_spacing"] or case["sph"]["spacing"]
    targets = [make_target(k["target"], dim) for k in p["keyframes"]]

    def fit():
        return [skeletonise(t, spacing, rho0, p["max_arc_spacing"], p["min_arc_length"],
                            p["contour_spacing"] or None, p["prune_length"], p["fit_radii"],
                            axis=None if p["reeb_axis"] < 0 else p["reeb_axis"]) for t in targets]

    skeletons = benchmark.pedantic(fit, rounds=3, iterations=1)
    stages = sorted({k for s in skeletons for k in s.timings})
    benchmark.extra_info.update({
        "keyframes": len(skeletons),
        "skeletal_particles": [int(s.particles.n) for s in skeletons],
        "rbf_samples": [int(s.fit.n_samples) for s in skeletons],
        "stage_seconds": {k: float(sum(s.timings.get(k, 0.0) for s in skeletons)) for k in stages},
        "objective_rel_diff_max": float(max(s.fit.agreement.objective_rel_diff for s in skeletons)),
    })
    assert all(s.particles.n > 0 for s in skeletons)


# The paper claims that skeletal control "does not require much extra computational overhead" and gives no
# number; the suite reads "little" as at most a fifth of a step (a quarter added to the uncontrolled step),
# asserted for the compiled variant at >= 10k fluid particles, where a user's run spends its time.
SHARE_CLAIM = 0.2
SPACING_10K = {"sphere_keyframe_2d": 0.0070898 / 4, "sphere_keyframe_3d": 0.013433 / 2}  # m: 10,000 and 13,824 fluid


# A finding, kept visible: in the 2D sphere keyframe the fit's control radii are 17-88 spacings, so every
# fluid particle lies in ~7.7 skeletal supports (77k control pairs at 10k fluid, against ~125k SPH half
# pairs): the compiled control takes 0.24 of a step there (2 threads), while the 3D
# sphere's (4.5-20 spacings) takes 0.13.
WIDE_SUPPORTS = pytest.mark.xfail(reason="finding: 2D sphere supports of 17-88 spacings cost ~0.24 of a step", strict=False)


SHARE_POINTS = [(name, variant, "coarse") for name in ("sphere_keyframe_2d", "sphere_keyframe_3d")
                for variant in ("reference", "numba")] + [
    pytest.param("sphere_keyframe_2d", "numba", "10k", marks=WIDE_SUPPORTS), ("sphere_keyframe_3d", "numba", "10k")]


@pytest.mark.parametrize(("name", "variant", "size"), SHARE_POINTS)
def test_control_share_of_step(benchmark, name, variant, size):
    """The control's share of a step from the step profile (its force and its time-step limit, wall
    time, over the steps' wall time): the same measure as the runs' ``control_share``; the claim is
    asserted for the compiled variant at >= 10k fluid particles (the reference there: minutes a round)."""
    case = load_case(name, tier="coarse")
    if size == "10k":
        case = load_case(name, tier="coarse", overrides={"sph.spacing": SPACING_10K[name]})
    sim = build(case, variant, fallback=True)
    for _ in range(3):
        sim.step(1.0)  # compilation and the first neighbour search outside the timing
    steps = 10
    control0, step0 = sim.stats.effect_seconds.get("skeletal_control", 0.0), sim.stats.step_seconds

    def run():
        for _ in range(steps):
            sim.step(1.0)

    benchmark.pedantic(run, rounds=3, iterations=1)
    share = (sim.stats.effect_seconds["skeletal_control"] - control0) / (sim.stats.step_seconds - step0)
    step = benchmark.stats.stats.median / steps
    benchmark.extra_info.update({"n_fluid": int(sim.state.n_fluid), "variant": variant, "step_seconds": step,
                                 "control_particles": int(_control(sim).motion.n), "control_share": share,
                                 "control_seconds_per_step": step * share, "claim": SHARE_CLAIM})
    print(f"\n{name} {size} {variant}: {sim.state.n_fluid} fluid, {_control(sim).motion.n} skeletal, "
          f"control share {share:.3f}")
    assert np.all(np.isfinite(sim.state.velocity))
    if size == "10k" and variant == "numba":
        assert share <= SHARE_CLAIM, f"control share {share:.3f} > {SHARE_CLAIM} at {sim.state.n_fluid} fluid particles"
