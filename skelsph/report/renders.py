"""Renders of saved runs for the report: frame strips and MP4 movies of the control cases, the paper's
figures 2-4 reproduced from runs, drawn off screen with pyvista (VTK's EGL window; no display needed).

Particles are drawn as points coloured by speed (m/s); for liquids (cases with walls) the free surface
is drawn as well: the iso-surface 0.5 of the SPH colour field c(x) = sum_j (m_j / rho_j) W(|x - x_j|, h)
(Monaghan 1992 interpolation of the constant 1; Wendland C2 kernel, h = the case's support radius)
sampled on a grid of half the particle spacing. Every frame comes from the run's ``frames/*.vtp`` series
(``series.pvd``), so the renders can be redrawn from saved results without simulating.

If off-screen rendering is unavailable (no EGL), ``render_available()`` is False and the report says so
and draws nothing from this module.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skelsph.case import Case

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")  # skip the X attempt (practical notes)

FRAME_PX = (480, 400)  # width, height of one strip panel in pixels
MOVIE_PX = (640, 480)
MOVIE_FPS = 10


@dataclass
class Frame:
    time: float  # s
    position: np.ndarray  # (n, 3) m (2D runs padded with z = 0)
    velocity: np.ndarray  # (n, 3) m/s
    fluid: np.ndarray  # (n,) bool
    mass: np.ndarray  # kg
    density: np.ndarray  # kg/m^3


def series(run: Path) -> list[tuple[float, Path]]:
    """(time, file) of every frame in ``run/series.pvd``."""
    pvd = Path(run) / "series.pvd"
    if not pvd.exists():
        return []
    root = ET.parse(pvd).getroot()
    return [(float(d.get("timestep")), pvd.parent / d.get("file")) for d in root.iter("DataSet")]


def read_frame(t: float, path: Path) -> Frame:
    import pyvista as pv

    mesh = pv.read(path)
    p = np.asarray(mesh.points, float)
    v = np.asarray(mesh.point_data["velocity"], float)
    if v.shape[1] == 2:
        v = np.column_stack([v, np.zeros(len(v))])
    kind = np.asarray(mesh.point_data["kind"])
    return Frame(t, p, v, kind == 0, np.asarray(mesh.point_data["mass"], float),
                 np.asarray(mesh.point_data["density"], float))


def pick_frames(run: Path, times: list[float]) -> list[Frame]:
    """The saved frames nearest to ``times`` (s)."""
    s = series(run)
    if not s:
        return []
    ts = np.array([t for t, _ in s])
    return [read_frame(*s[int(np.argmin(abs(ts - t)))]) for t in times]


def render_available() -> bool:
    """True if pyvista can draw off screen here (tried once per process)."""
    global _AVAILABLE
    if _AVAILABLE is None:
        try:
            import pyvista as pv

            pl = pv.Plotter(off_screen=True, window_size=(32, 32))
            pl.add_mesh(pv.Sphere())
            img = pl.screenshot(return_img=True)
            pl.close()
            _AVAILABLE = img is not None and img.size > 0
        except Exception:  # noqa: BLE001 - any VTK/EGL failure means: no renders
            _AVAILABLE = False
    return _AVAILABLE


_AVAILABLE = None


def colour_surface(frame: Frame, support_radius: float, spacing: float):
    """Iso-surface 0.5 of the SPH colour field of the fluid particles (see module doc), a pyvista mesh."""
    import pyvista as pv
    from scipy.spatial import cKDTree

    from reference.smoothing_kernels import make_kernel

    f = frame.fluid
    x, vol = frame.position[f], frame.mass[f] / frame.density[f]
    kernel = make_kernel("wendland_c2", support_radius, 3)
    lo, hi = x.min(axis=0) - support_radius, x.max(axis=0) + support_radius
    d = spacing / 2
    dims = np.ceil((hi - lo) / d).astype(int) + 1
    grid = pv.ImageData(dimensions=dims, spacing=(d, d, d), origin=lo)
    pts = np.asarray(grid.points)
    pairs = cKDTree(pts).sparse_distance_matrix(cKDTree(x), support_radius, output_type="coo_matrix")
    c = np.bincount(pairs.row, weights=vol[pairs.col] * kernel.value(pairs.data), minlength=len(pts))
    grid.point_data["colour"] = c
    return grid.contour([0.5], scalars="colour")


def _camera(pl, bounds, dim, view):
    lo, hi = bounds
    centre = (lo + hi) / 2
    size = float(np.max(hi - lo))
    if dim == 2:
        pl.camera_position = [(centre[0], centre[1], size * 2.2), (centre[0], centre[1], 0.0), (0, 1, 0)]
        pl.camera.parallel_projection = True
        pl.camera.parallel_scale = 0.55 * max(hi[1] - lo[1], (hi[0] - lo[0]) * FRAME_PX[1] / FRAME_PX[0])
    else:
        direction = np.array(view, float)
        direction /= np.linalg.norm(direction)
        pl.camera_position = [tuple(centre + 2.0 * size * direction), tuple(centre), (0, 0, 1)]


def draw(frame: Frame, dim: int, bounds, title: str, window, surface=None, view=(1.0, -1.6, 0.9),
         speed_max: float | None = None, show_walls: bool = True, extra=None, scalar_bar: bool = True):
    """One off-screen image (H, W, 3 uint8) of ``frame``."""
    import pyvista as pv

    pl = pv.Plotter(off_screen=True, window_size=window)
    pl.set_background("white")
    f = frame.fluid
    speed = np.linalg.norm(frame.velocity[f], axis=1)
    vmax = speed_max or max(float(speed.max(initial=0.0)), 1e-9)
    if surface is not None and surface.n_points:
        pl.add_mesh(surface, color="#6fa8dc", smooth_shading=True, specular=0.3, opacity=0.85)
    cloud = pv.PolyData(frame.position[f])
    cloud.point_data["speed (m/s)"] = speed
    pl.add_mesh(cloud, scalars="speed (m/s)", cmap="viridis", clim=(0.0, vmax), point_size=6 if dim == 2 else 4,
                render_points_as_spheres=True, opacity=0.35 if surface is not None else 1.0,
                show_scalar_bar=scalar_bar,
                scalar_bar_args={"title": "speed (m/s)", "vertical": True, "position_x": 0.86, "position_y": 0.1,
                                 "height": 0.7, "width": 0.05, "title_font_size": 12, "label_font_size": 11,
                                 "color": "black", "fmt": "%.2g"})
    if show_walls and (~f).any():
        pl.add_mesh(pv.PolyData(frame.position[~f]), color="#8c8c8c", point_size=2, render_points_as_spheres=True)
    if extra is not None:
        for mesh, kw in extra:
            pl.add_mesh(mesh, **kw)
    pl.add_text(title, position="upper_left", font_size=11, color="black")
    _camera(pl, bounds, dim, view)
    img = pl.screenshot(return_img=True)
    pl.close()
    return img


def _case(run: Path) -> Case:
    return Case.of_run(run)


def _bounds(case: dict, frames: list[Frame]) -> tuple[np.ndarray, np.ndarray]:
    """The box to frame: the fluid over all chosen frames, padded."""
    pts = np.vstack([fr.position[fr.fluid] for fr in frames])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.08 * float(np.max(hi - lo))
    return lo - pad, hi + pad


def _frame_bounds(frame: Frame, frames: list[Frame], dim: int, common):
    """2D: the common box (the motion reads across the strip). 3D: a box of the largest frame's size
    centred on this frame's fluid, so a shape that travels stays large enough to see."""
    if dim == 2:
        return common
    size = max(float(np.max(np.ptp(fr.position[fr.fluid], axis=0))) for fr in frames) * 1.1
    lo, hi = frame.position[frame.fluid].min(axis=0), frame.position[frame.fluid].max(axis=0)
    centre = (lo + hi) / 2
    return centre - size / 2, centre + size / 2


def target_overlay(run: Path, case: dict):
    """(time from which the last keyframe's shape is the target, [(mesh, style)]) for ``draw``'s extra:
    the run's target.vtp (FrameTracker) as a red silhouette, in 3D a translucent surface, in 2D its voxel
    centres just behind the fluid; (inf, None) when the run has no target."""
    import json

    import pyvista as pv

    path = Path(run) / "target.vtp"
    control = next((e for e in case["effects"] if e["type"] == "skeletal_control"), None)
    if control is None or not path.exists():
        return float("inf"), None
    frames = sorted(control["keyframes"], key=lambda k: k["time"])
    last = json.dumps(frames[-1]["target"], sort_keys=True)
    since = float(frames[-1]["time"])
    for k in reversed(frames):
        if json.dumps(k["target"], sort_keys=True) != last:
            break
        since = float(k["time"])
    if control.get("paths"):  # the groups reach their place when the last path ends
        since = max([float(p["end"]) for p in control["paths"]] + [float(frames[-1]["time"])])
    mesh = pv.read(str(path))
    if case["case"]["dimension"] == 2:
        pts = np.asarray(mesh.points, float).copy()
        pts[:, 2] = -1e-3
        return since, [(pv.PolyData(pts), {"color": "#f4a3a3", "point_size": 5, "render_points_as_spheres": False})]
    return since, [(mesh, {"color": "#d62728", "opacity": 0.18, "smooth_shading": True})]


def strip(run: Path, times: list[float], out: Path, title: str, surface: bool = False, view=(1.0, -1.6, 0.9)) -> Path:
    """A row of frames of ``run`` at ``times`` (nearest saved frames), one PNG; from the time the last
    keyframe's shape is the target, its silhouette (red) overlays the fluid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    case = _case(run)
    dim = case["case"]["dimension"]
    frames = pick_frames(run, times)
    bounds = _bounds(case, frames)
    h = case.support_radius
    vmax = max(float(np.linalg.norm(fr.velocity[fr.fluid], axis=1).max(initial=0)) for fr in frames) or 1e-9
    since, overlay = target_overlay(run, case)
    fig, axes = plt.subplots(1, len(frames), figsize=(3.3 * len(frames), 3.0))
    for ax, fr in zip(np.atleast_1d(axes), frames):
        surf = colour_surface(fr, h, case.spacing) if surface and dim == 3 else None
        held = overlay is not None and fr.time >= since - 1e-9
        label = f"t = {fr.time:.2f} s" + (" (red: target)" if held else "")
        ax.imshow(draw(fr, dim, _frame_bounds(fr, frames, dim, bounds), label, FRAME_PX, surf, view,
                       vmax, scalar_bar=False, extra=overlay if held else None))
        ax.set_axis_off()
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 0.9, 1))
    sm = plt.cm.ScalarMappable(cmap="viridis", norm=matplotlib.colors.Normalize(0.0, vmax))
    fig.colorbar(sm, cax=fig.add_axes((0.91, 0.15, 0.012, 0.65)), label="fluid speed (m/s)")
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def movie(run: Path, out: Path, title: str, surface: bool = False, view=(1.0, -1.6, 0.9), max_frames: int = 60) -> Path:
    """An MP4 of every saved frame of ``run`` (at most ``max_frames``, evenly chosen), MOVIE_FPS frames/s."""
    import imageio.v2 as imageio

    case = _case(run)
    dim = case["case"]["dimension"]
    s = series(run)
    pick = np.unique(np.linspace(0, len(s) - 1, min(max_frames, len(s))).round().astype(int))
    frames = [read_frame(*s[k]) for k in pick]
    bounds = _bounds(case, frames)
    h = case.support_radius
    vmax = max(float(np.linalg.norm(fr.velocity[fr.fluid], axis=1).max(initial=0)) for fr in frames) or 1e-9
    with imageio.get_writer(out, fps=MOVIE_FPS, codec="libx264", quality=6, macro_block_size=16) as w:
        for fr in frames:
            surf = colour_surface(fr, h, case.spacing) if surface and dim == 3 else None
            w.append_data(draw(fr, dim, _frame_bounds(fr, frames, dim, bounds), f"{title}   t = {fr.time:.2f} s",
                               MOVIE_PX, surf, view, vmax))
    return out


def keyframe_times(case: dict) -> list[float]:
    control = next((e for e in case["effects"] if e["type"] == "skeletal_control"), None)
    return [] if control is None else sorted(float(k["time"]) for k in control["keyframes"])


HAND_VIEW = (0.35, -1.6, 0.55)  # the hand lies in the x-z plane: look at its palm, slightly from above
DEFAULT_VIEW = (1.0, -1.6, 0.9)
# (case name, figure stem, caption, times as fractions of the end time or "keyframes", liquid surface, view)
PAPER_FIGURES = [  # each figure names the control method that produced it (skelsph.studies.claims)
    ("hand_smoke_3d", "paper_fig2_hand_smoke", "Fig. 2: keyframed smoke forming a hand, by the skeletal method",
     "keyframes", False, HAND_VIEW),
    ("hand_liquid_3d", "paper_fig3a_hand_liquid", "Fig. 3a: viscous liquid hand (keyframed), by the skeletal method",
     "keyframes", True, HAND_VIEW),
    ("hand_liquid_3d", "paper_fig3b_hand_floor", "Fig. 3b: the liquid hand released onto the floor, by the skeletal method",
     "release", True, (1.0, -1.6, 0.9)),
    ("letters_path_2d", "paper_fig4_letters", "Fig. 4: smoke forming the letters SPH along scripted paths, by the "
     "skeletal method", [0.0, 0.25, 0.5, 0.75, 1.0], False, DEFAULT_VIEW),
    ("hand_smoke_3d_paper", "paper_fig2_hand_smoke_published", "Fig. 2 by the method as published (hand_smoke_3d_paper)",
     "keyframes", False, HAND_VIEW),
    ("hand_liquid_3d_paper", "paper_fig3a_hand_liquid_published",
     "Fig. 3a by the method as published (hand_liquid_3d_paper)", "keyframes", True, HAND_VIEW),
    ("letters_path_2d_paper", "paper_fig4_letters_published", "Fig. 4 by the method as published (letters_path_2d_paper)",
     [0.0, 0.25, 0.5, 0.75, 1.0], False, DEFAULT_VIEW),
    ("claims/df-hand_smoke_3d", "paper_fig2_hand_smoke_distance_field", "Fig. 2 by distance-field feedback (the target's "
     "signed distance every step: an upper bound, not skeletal control)", "keyframes", False, HAND_VIEW),
    ("claims/df-letters_path_2d", "paper_fig4_letters_distance_field", "Fig. 4 by distance-field feedback (an upper "
     "bound, not skeletal control)", [0.0, 0.25, 0.5, 0.75, 1.0], False, DEFAULT_VIEW),
    ("sphere_keyframe_2d", "sphere_keyframe_2d_strip", "sphere keyframe (2D): a block driven into a disk, by the "
     "skeletal method", [0.0, 0.25, 0.5, 0.75, 1.0], False, DEFAULT_VIEW),
    ("sphere_keyframe_3d", "sphere_keyframe_3d_strip", "sphere keyframe (3D): a cube driven into a sphere, by the "
     "skeletal method", [0.0, 0.25, 0.5, 0.75, 1.0], False, DEFAULT_VIEW),
]


def _render(kind: str, args: tuple) -> Path:
    """One strip or movie (a worker's call in control_renders)."""
    return (strip if kind == "strip" else movie)(*args)


def control_renders(runs_dir: Path, out: Path, movies: bool = True, jobs: int | None = None) -> list[tuple[Path, str]]:
    """Every strip (PNG) and movie (MP4) the saved control runs allow: [(path, caption)], in PAPER_FIGURES'
    order. Each is drawn by its own call on ``jobs`` processes (default one per core; they share nothing:
    each reads its run's frames and writes one file), started by spawn, not fork: this process may hold an
    EGL context already (render_available), which a forked child must not inherit. The movies go first,
    the longest calls (a 3D movie with the liquid's surface draws up to 60 colour-field iso-surfaces)."""
    out.mkdir(parents=True, exist_ok=True)
    if not render_available():
        return []
    from skelsph.output import find_runs

    runs = find_runs(runs_dir)
    tasks = []  # (kind, args, caption, liquid surface)
    for name, stem, caption, when, surface, view in PAPER_FIGURES:
        run = runs.get(name) or (runs_dir / name if "/" in name and (runs_dir / name / "metrics.json").exists() else None)
        if run is None or not series(run):
            continue
        case = _case(run)
        end = float(case["time"]["end"])
        if when == "keyframes":
            times = keyframe_times(case)
        elif when == "release":
            control = next(e for e in case["effects"] if e["type"] == "skeletal_control")
            release = float(control.get("release_time", end))
            times = list(np.linspace(release, end, 4))
        else:
            times = [w * end for w in when]
        tasks.append(("strip", (run, times, out / f"{stem}.png", caption, surface, view), caption, surface))
        if movies and when != "release" and not name.endswith("_paper") and "/" not in name:
            tasks.append(("movie", (run, out / f"{stem}.mp4", name, surface, view), caption + " (movie)", surface))
    order = sorted(range(len(tasks)), key=lambda k: (tasks[k][0] != "movie", not tasks[k][3]))  # movies, surfaces first
    workers = max(1, min(jobs or os.cpu_count() or 1, len(tasks)))
    if workers == 1:
        paths = {k: _render(tasks[k][0], tasks[k][1]) for k in order}
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {k: pool.submit(_render, tasks[k][0], tasks[k][1]) for k in order}
            paths = {k: f.result() for k, f in futures.items()}
    return [(paths[k], tasks[k][2]) for k in range(len(tasks))]
