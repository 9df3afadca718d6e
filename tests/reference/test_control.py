"""Control pipeline: targets, Reeb graph topology, skeletal placement, RBF fit cross-checks, control
forces and motion."""

import numpy as np
import pytest

from helpers import make_context
from reference.control.motion import KeyframeMotion, PathMotion
from reference.control.rbf import (Agreement, FitMismatch, design_matrix, fit_rbf, gcv, gcv_lambda)
from reference.control.reeb import build_reeb_graph
from reference.control.skeleton import place_skeletal_particles
from reference.control.targets import Box, Hand, Letters, MeshTarget, Sphere
from reference.control.voxels import iou, voxelise, voxelise_inside
from reference.effects import EFFECTS


def torus_grid(spacing=0.04):
    R, r = 1.0, 0.3  # upright: the ring stands in the x-z plane, height along z

    def inside(x):
        return (np.sqrt(x[:, 0] ** 2 + x[:, 2] ** 2) - R) ** 2 + x[:, 1] ** 2 <= r**2

    return voxelise_inside(inside, [-1.4, -0.4, -1.4], [1.4, 0.4, 1.4], spacing, 3)


@pytest.mark.parametrize("dim", [2, 3])
def test_sphere_reeb_graph_has_two_nodes_and_one_arc(dim):
    g = build_reeb_graph(voxelise(Sphere(np.zeros(dim), 1.0), 0.05), prune_length=0.1)
    assert len(g.nodes) == 2 and len(g.arcs) == 1
    assert g.count("minimum") == 1 and g.count("maximum") == 1 and g.n_loops == 0


def test_upright_torus_has_exactly_one_loop():
    g = build_reeb_graph(torus_grid(), axis=2, prune_length=0.1)
    assert g.n_loops == 1
    assert g.count("split") == 1 and g.count("merge") == 1
    lhs, rhs = g.identity_sides()
    assert lhs == rhs == 2


@pytest.mark.parametrize("dim", [2, 3])
def test_hand_has_one_maximum_per_finger_tip_and_the_counting_identity(dim):
    hand = Hand(np.zeros(dim), 1.0)
    g = build_reeb_graph(voxelise(hand, 0.04), prune_length=0.1)
    assert g.count("maximum") == 5  # four fingers and the thumb
    tips = [b for a, b, r in hand.segments[2:]]
    maxima = [n.position for n in g.nodes.values() if "maximum" in n.kind]
    for tip in tips:  # every finger tip has a maximum near it
        assert min(np.linalg.norm(m - tip) for m in maxima) < 0.15
    lhs, rhs = g.identity_sides()
    assert lhs == rhs and g.n_loops == 0


def test_empty_shape_is_refused():
    grid = voxelise_inside(lambda x: np.zeros(len(x), bool), [0, 0], [1, 1], 0.1, 2)
    with pytest.raises(ValueError, match="empty"):
        build_reeb_graph(grid)


def test_vtk_reeb_graph_agrees_on_node_and_loop_counts():
    """Cross-check with VTK's vtkPolyDataToReebGraphFilter on smooth triangulated surfaces of the same
    shapes (sphere of radius 1; upright torus R = 1, r = 0.3). Heights get a 1e-6 x + 1e-9 y tie-break
    (VTK returns an empty graph on the many equal heights of a marching-cubes surface). Run in a
    subprocess: VTK's Reeb code can crash the interpreter (practical-notes)."""
    import subprocess
    import sys

    script = r"""
import numpy as np, pyvista as pv, vtk
def reeb(m):
    m = m.triangulate().clean()
    m.clear_data()
    h = vtk.vtkDoubleArray(); h.SetName("height")
    for x, y, z in m.points:
        h.InsertNextValue(float(z + 1e-6 * x + 1e-9 * y))
    m.GetPointData().AddArray(h)
    f = vtk.vtkPolyDataToReebGraphFilter(); f.SetInputData(m); f.SetFieldId(0); f.Update()
    g = f.GetOutput()
    return g.GetNumberOfVertices(), g.GetNumberOfEdges()
s = pv.Sphere(radius=1.0, theta_resolution=60, phi_resolution=60)
t = pv.ParametricTorus(ringradius=1.0, crosssectionradius=0.3, u_res=80, v_res=40, w_res=2).rotate_x(90, inplace=False)
for name, m in (("sphere", s), ("torus", t)):
    v, e = reeb(m)
    print(name, v, e, e - v + 1)
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    if out.returncode != 0:
        pytest.skip(f"VTK Reeb graph filter unavailable or crashed: {out.stderr.strip()[-200:]}")
    counts = {line.split()[0]: list(map(int, line.split()[1:])) for line in out.stdout.strip().splitlines()
              if line.split() and line.split()[0] in ("sphere", "torus")}
    ours_sphere = build_reeb_graph(voxelise(Sphere(np.zeros(3), 1.0), 0.05), axis=2, prune_length=0.1)
    ours_torus = build_reeb_graph(torus_grid(), axis=2, prune_length=0.1)
    assert counts["sphere"][0] == len(ours_sphere.nodes) == 2
    assert counts["sphere"][2] == ours_sphere.n_loops == 0
    assert counts["torus"][0] == len(ours_torus.nodes) == 4
    assert counts["torus"][2] == ours_torus.n_loops == 1


def test_arc_particles_respect_max_spacing_and_min_length():
    grid = voxelise(Sphere(np.zeros(2), 1.0), 0.02)
    g = build_reeb_graph(grid)
    arc = g.arcs[0]
    sk = place_skeletal_particles(g, grid, max_arc_spacing=0.3, min_arc_length=0.0)
    n_arc = np.count_nonzero(sk.origin == 1)
    assert n_arc == int(np.ceil(arc.length / 0.3)) - 1
    pts = np.vstack([arc.polyline[0], sk.position[sk.origin == 1], arc.polyline[-1]])
    assert np.all(np.linalg.norm(np.diff(pts, axis=0), axis=1) <= 0.3 + 1e-9)
    none = place_skeletal_particles(g, grid, max_arc_spacing=0.3, min_arc_length=arc.length + 1)
    assert np.count_nonzero(none.origin == 1) == 0
    # fewer particles for a preview, and placement is deterministic
    coarse = place_skeletal_particles(g, grid, max_arc_spacing=0.8, contour_spacing=0.5)
    fine = place_skeletal_particles(g, grid, max_arc_spacing=0.3, contour_spacing=0.25)
    assert coarse.n < fine.n
    again = place_skeletal_particles(g, grid, max_arc_spacing=0.3, contour_spacing=0.25)
    np.testing.assert_array_equal(fine.position, again.position)
    contour = fine.position[fine.origin == 2]
    assert np.all(np.abs(np.linalg.norm(contour, axis=1) - 1.0) < 0.05)


def test_gcv_fixed_point_matches_direct_minimisation(rng):
    x = rng.uniform(-1, 1, size=(200, 2))
    y = (np.linalg.norm(x, axis=1) < 0.6).astype(float)
    centres = rng.uniform(-0.8, 0.8, size=(25, 2))
    H = design_matrix(x, centres, np.full(25, 0.3))
    lam, _ = gcv_lambda(H, y)
    grid = np.logspace(-6, 2, 400)
    best = grid[np.argmin([gcv(H, y, g) for g in grid])]
    assert gcv(H, y, lam) <= gcv(H, y, best) * (1 + 1e-6)


def write_sphere_stl(path):
    import pyvista as pv

    pv.Sphere(radius=0.1, center=(0.0, 0.0, 0.0), theta_resolution=40, phi_resolution=40).save(str(path))
    return path


TARGETS = {
    "sphere_2d": lambda tmp: (Sphere([0.0, 0.0], 0.1), 0.005),
    "sphere_3d": lambda tmp: (Sphere([0.0, 0.0, 0.0], 0.1), 0.01),
    "box_2d": lambda tmp: (Box([0.0, 0.0], [0.2, 0.1]), 0.005),
    "hand_2d": lambda tmp: (Hand([0.0, 0.0], 0.1), 0.004),
    "hand_3d": lambda tmp: (Hand([0.0, 0.0, 0.0], 0.1), 0.008),
    "letters_2d": lambda tmp: (Letters("SPH", [0.0, 0.0], 0.1), 0.003),
    "letters_3d": lambda tmp: (Letters("S", [0.0, 0.0, 0.0], 0.1, depth=0.03), 0.006),
    "mesh_3d": lambda tmp: (MeshTarget(write_sphere_stl(tmp / "sphere.stl")), 0.01),
}


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_slsqp_cvxpy_and_nnls_agree_on_every_target(name, tmp_path):
    target, dx = TARGETS[name](tmp_path)
    grid = voxelise(target, dx)
    g = build_reeb_graph(grid, prune_length=2 * dx)
    sk = place_skeletal_particles(g, grid, max_arc_spacing=0.03, min_arc_length=dx, contour_spacing=0.04)
    fit = fit_rbf(target, sk.position, 1000.0, dx)  # raises FitMismatch on disagreement
    a = fit.agreement
    assert a.objective_rel_diff <= 1e-6
    assert max(a.max_weight_diff_cvxpy, a.max_weight_diff_nnls) <= 1e-4
    assert np.all(fit.weights >= 0)
    # the fitted density separates inside from outside
    inside = grid.occupied()
    assert np.median(fit.density(inside)) > 0.5 * 1000.0


def test_mismatch_is_an_error():
    with pytest.raises(FitMismatch):
        Agreement(1.0, 1.1, 1.0, 0.0, 0.0).check()
    with pytest.raises(FitMismatch):
        Agreement(1.0, 1.0, 1.0, 1e-2, 0.0).check()


def test_mass_per_centre_is_the_integral_of_its_gaussian():
    """RBFFit.masses() (the mass each skeletal particle carries, n_i m) equals the integral of the fit's own
    density around that centre: quadrature of RBFFit.density, not of a formula written again here."""
    from scipy.integrate import quad

    from reference.control.rbf import RBFFit

    for d in (2, 3):
        h, W = 0.07, 3.0
        fit = RBFFit(centres=np.full((1, d), 0.3), radii=np.array([h]), weights=np.array([W]), lam=0.0,
                     gcv_iterations=0, agreement=None)
        surface = 2 * np.pi if d == 2 else 4 * np.pi
        along = np.eye(d)[0]

        def shell(r):
            return fit.density(fit.centres + r * along)[0] * surface * r ** (d - 1)

        assert quad(shell, 0, 20 * h)[0] == pytest.approx(fit.masses()[0], rel=1e-10)


def test_mesh_targets_refuse_missing_and_unreadable_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        MeshTarget(tmp_path / "none.stl")
    bad = tmp_path / "bad.stl"
    bad.write_text("not a mesh")
    with pytest.raises(ValueError):
        MeshTarget(bad)


def test_mesh_target_matches_the_analytic_sphere(tmp_path):
    mesh = MeshTarget(write_sphere_stl(tmp_path / "s.stl"))
    exact = Sphere([0.0, 0.0, 0.0], 0.1)
    lo, hi = [-0.12] * 3, [0.12] * 3
    a = voxelise_inside(mesh.inside, lo, hi, 0.01, 3)
    b = voxelise_inside(exact.inside, lo, hi, 0.01, 3)
    assert iou(a.mask, b.mask) > 0.9
    d = mesh.signed_distance(np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]]))
    assert d[0] == pytest.approx(-0.1, abs=0.005) and d[1] == pytest.approx(0.1, abs=0.005)


def test_letters_use_even_odd_fill():
    p = Letters("P", [0.0, 0.0], 1.0)
    lo, hi = p.bounds()
    # the counter (hole) of P is outside; the stem is inside
    assert not p.inside(np.array([[lo[0] + 0.55 * (hi[0] - lo[0]), 0.72]]))[0]
    assert p.inside(np.array([[lo[0] + 0.1 * (hi[0] - lo[0]), 0.3]]))[0]


def control_effect(info, keyframes, **params):
    cls = EFFECTS["skeletal_control"]
    full = {k: p.default for k, p in cls.parameters.items()}
    full.update({"method": "skeletal", "attraction_weight": 1.0, "velocity_weight": 1.0, "max_arc_spacing": 0.05,
                 "keyframes": keyframes})
    full.update(params)
    return cls(full, info)


def uniform_block(dx=0.01, half=0.15):
    ax = np.arange(-half, half + 1e-9, dx)
    X, Y = np.meshgrid(ax, ax, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel()])


def test_coverage_is_zero_inside_a_full_region_and_one_when_empty():
    x = uniform_block()
    dx = 0.01
    ctx, info = make_context(x, mass=np.full(len(x), 1000 * dx**2), support=3 * dx, density_kernel="wendland_c2")
    effect = control_effect(info, [{"time": 0.0, "target": {"type": "sphere", "center": [0.0, 0.0], "radius": 0.05}}])
    xc, vc, hc, c, i, d, dist, w = effect.control_pairs(ctx)
    V = ctx.state.mass[i] / ctx.density[i]
    coverage = np.bincount(c, weights=V * effect._normalised_poly6(dist, hc[c]), minlength=len(xc))
    inner = np.all(np.abs(xc) + hc[:, None] < 0.14, axis=1)
    assert inner.any()
    assert np.all(np.abs(coverage[inner] - 1.0) < 0.03)  # full region: alpha ~ 0
    far, info2 = make_context(x + 5.0, mass=np.full(len(x), 1000 * dx**2), support=3 * dx)
    a = effect.acceleration(far)
    assert np.all(a == 0)  # no fluid within reach: no force


def test_attraction_pulls_towards_the_skeletal_particle_and_velocity_force_relaxes():
    dx = 0.01
    x = np.array([[0.03, 0.0], [-0.03, 0.0], [0.0, 0.4]])
    ctx, info = make_context(x, mass=np.full(3, 1000 * dx**2), support=3 * dx)
    effect = control_effect(info, [{"time": 0.0, "target": {"type": "sphere", "center": [0.0, 0.0], "radius": 0.03}}],
                            attraction_weight=5.0, velocity_weight=0.0, max_arc_spacing=1.0, fit_radii=False)
    xc, _, hc, *_ = effect.control_pairs(ctx)
    a = effect.acceleration(ctx)
    assert a[0, 0] < 0 and a[1, 0] > 0  # both pulled towards the skeleton near the origin
    assert np.all(a[2] == 0)  # out of reach
    v = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    ctx2, _ = make_context(x, v, mass=np.full(3, 1000 * dx**2), support=3 * dx)
    effect.W_a, effect.W_v = 0.0, 2.0
    a2 = effect.acceleration(ctx2)
    assert a2[0, 0] < 0 and a2[1, 0] < 0  # skeleton at rest: the fluid is slowed
    limit = effect.time_step_limits(ctx2, {})["control_velocity"]
    *_, i, _, _, w = effect.control_pairs(ctx2)
    assert limit == pytest.approx(1.0 / (2.0 * np.bincount(i, weights=w).max()))


def test_detail_preserving_equals_plain_for_uniform_motion():
    x = uniform_block()
    dx = 0.01
    v = np.tile([0.3, -0.1], (len(x), 1))
    ctx, info = make_context(x, v, mass=np.full(len(x), 1000 * dx**2), support=3 * dx, density_kernel="wendland_c2")
    kf = [{"time": 0.0, "target": {"type": "sphere", "center": [0.0, 0.0], "radius": 0.05}}]
    plain = control_effect(info, kf, mode="plain").acceleration(ctx)
    detail = control_effect(info, kf, mode="detail_preserving").acceleration(ctx)
    np.testing.assert_allclose(detail, plain, rtol=1e-10, atol=1e-12)


def test_keyframes_are_matched_and_interpolated():
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[1.1, 1.0], [0.1, 1.0]])  # listed in the other order
    m = KeyframeMotion([0.0, 2.0], [a, b], [np.ones(2), np.full(2, 3.0)])
    x, v, r = m.state(1.0)
    np.testing.assert_allclose(x, [[0.05, 0.5], [1.05, 0.5]])  # matched to the nearest, not by index
    np.testing.assert_allclose(v, [[0.05, 0.5], [0.05, 0.5]])
    np.testing.assert_allclose(r, [2.0, 2.0])
    x_end, v_end, _ = m.state(5.0)
    np.testing.assert_allclose(x_end, [[0.1, 1.0], [1.1, 1.0]])
    assert np.all(v_end == 0)
    with pytest.raises(ValueError, match="increase"):
        KeyframeMotion([1.0, 0.5], [a, b], [np.ones(2), np.ones(2)])


def test_paths_move_groups_and_end_on_the_target():
    final = np.array([[0.0, 0.0], [1.0, 0.0]])
    paths = [{"group": 0, "offsets": [[0.0, -1.0], [0.0, 0.0]], "start": 0.0, "end": 1.0},
             {"group": 1, "offsets": [[-1.0, 0.0], [0.0, 0.0]], "start": 0.5, "end": 1.5}]
    m = PathMotion(final, np.ones(2), np.array([0, 1]), paths)
    x, v, _ = m.state(0.5)
    np.testing.assert_allclose(x, [[0.0, -0.5], [0.0, 0.0]])
    np.testing.assert_allclose(v, [[0.0, 1.0], [0.0, 0.0]])
    np.testing.assert_allclose(m.state(2.0)[0], final)
    with pytest.raises(ValueError, match="last offset"):
        PathMotion(final, np.ones(2), np.array([0, 1]), [{"group": 0, "offsets": [[0, 1], [0, 1]], "start": 0, "end": 1}])


def test_fitted_weighting_scales_each_skeletal_particle_by_its_weight():
    """The paper's form: s_c = W_c / rho0, so a skeletal particle the fit gives zero weight pulls with
    nothing, and the force is the uniform form's per-particle terms times s_c."""
    x = uniform_block(half=0.1)
    dx = 0.01
    v = np.tile([0.2, 0.1], (len(x), 1))
    ctx, info = make_context(x, v, mass=np.full(len(x), 1000 * dx**2), support=3 * dx, density_kernel="wendland_c2")
    kf = [{"time": 0.0, "target": {"type": "sphere", "center": [0.0, 0.0], "radius": 0.06}}]
    uniform = control_effect(info, kf, attraction_weight=3.0, velocity_weight=2.0, contour_spacing=0.03)
    fitted = control_effect(info, kf, attraction_weight=3.0, velocity_weight=2.0, contour_spacing=0.03, weighting="fitted")
    s = fitted.scales(0.0)
    np.testing.assert_allclose(s, fitted.skeletons[0].fit.weights / 1000.0)
    assert s.min() < 0.5 * s.max()  # the weights differ: the scaling is not a constant
    _, _, _, c, i, d, dist, w = uniform.control_pairs(ctx)
    a_f = fitted.acceleration(ctx)
    a_u = uniform.acceleration(ctx)
    assert not np.allclose(a_f, a_u)
    # the uniform effect given the fitted scales reproduces the fitted force: every term times s_c
    uniform.scales = lambda t: s
    np.testing.assert_allclose(uniform.acceleration(ctx), a_f, rtol=1e-12, atol=1e-15)
    limit_f = fitted.time_step_limits(ctx, {})["control_velocity"]
    assert limit_f == pytest.approx(1.0 / (2.0 * np.bincount(i, weights=s[c] * w).max()))


def test_confinement_pushes_outside_particles_back_and_leaves_inside_ones():
    """a^s = W_s min(1, phi'/dx) along -grad phi for phi' = phi + dx/2 > 0, nothing inside, while a
    keyframe's shape is held; none while the skeleton moves to another shape."""
    dx = 0.01
    R = 0.1
    x = np.array([[0.0, 0.0], [R - 0.2 * dx, 0.0], [R + 0.5 * dx, 0.0], [0.0, -(R + 3 * dx)], [0.5, 0.5]])
    ctx, info = make_context(x, mass=np.full(len(x), 1000 * dx**2), support=3 * dx)
    info.spacing = dx
    sphere = {"type": "sphere", "center": [0.0, 0.0], "radius": R}
    eff = control_effect(info, [{"time": 0.0, "target": sphere}, {"time": 1.0, "target": sphere}],
                         attraction_weight=0.0, velocity_weight=0.0, confinement_weight=40.0, contour_spacing=0.05,
                         method="distance_field")
    a = eff.confinement(x, 0.5)
    assert np.all(a[0] == 0)  # deep inside
    np.testing.assert_allclose(a[1], [-40.0 * 0.3, 0.0], atol=1e-9)  # phi' = 0.3 dx: 0.3 of W_s, inwards
    np.testing.assert_allclose(a[2], [-40.0, 0.0], atol=1e-9)  # phi' = dx: the full W_s
    np.testing.assert_allclose(a[3], [0.0, 40.0], atol=1e-9)
    np.testing.assert_allclose(a[4], 40.0 * -np.array([0.5, 0.5]) / np.hypot(0.5, 0.5), atol=1e-9)
    box = {"type": "box", "lower": [-0.5, -0.5], "upper": [-0.3, -0.3]}
    moving = control_effect(info, [{"time": 0.0, "target": box}, {"time": 1.0, "target": sphere}],
                            attraction_weight=0.0, velocity_weight=0.0, confinement_weight=40.0, contour_spacing=0.05,
                            method="distance_field")
    assert np.all(moving.confinement(x, 0.5) == 0)  # between two shapes: the skeleton alone moves the fluid
    assert np.any(moving.confinement(x, 1.5) != 0)  # after the last keyframe: held
    off = control_effect(info, [{"time": 0.0, "target": sphere}], attraction_weight=0.0, velocity_weight=0.0,
                         contour_spacing=0.05)
    assert np.all(off.acceleration(ctx) == 0)  # W_s = 0: no confinement


def test_keyframe_weights_interpolate_and_padding_splits_them():
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[0.0, 1.0]])  # one particle, repeated twice by the padding: each copy carries half
    m = KeyframeMotion([0.0, 2.0], [a, b], [np.ones(2), np.ones(1)], weights=[np.array([2.0, 4.0]), np.array([6.0])])
    np.testing.assert_allclose(m.weights[1], [3.0, 3.0])
    np.testing.assert_allclose(np.sort(m.weights_at(1.0)), [2.5, 3.5])


def test_every_hand_case_keeps_five_fingers_at_every_tier():
    """The Reeb graph of each hand keyframe, built as the case builds it (its voxel spacing, pruning,
    axis), at every tier, has five maxima: no two fingers fuse, no finger's leaf arc is pruned."""
    from skelsph.case import load_case
    from reference.control.targets import make_target

    for name in ("hand_smoke_3d", "hand_liquid_3d"):
        for tier in ("coarse", "fine"):
            case = load_case(name, tier=tier)
            p = case.effect("skeletal_control")
            spacing = p["voxel_spacing"] or case["sph"]["spacing"]
            for k in p["keyframes"]:
                if k["target"]["type"] != "hand":
                    continue
                axis = None if p["reeb_axis"] < 0 else p["reeb_axis"]
                graph = build_reeb_graph(voxelise(make_target(k["target"], 3), spacing), axis=axis,
                                         prune_length=p["prune_length"])  # as reference.control.pipeline builds it
                assert graph.count("maximum") == 5, (name, tier, graph.count("maximum"))
