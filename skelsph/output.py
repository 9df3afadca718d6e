"""Run outputs: frames as .vtp with a .pvd series index, the raw final state as .npz, JSON files.

Every file is written to a temporary name and renamed into place, so a run that fails or is killed
never leaves a half-written file, and files already written stay intact.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def write_json(path: Path, obj) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, default=_json_default) + "\n").encode())


def write_csv(path: Path, columns: tuple[str, ...], rows) -> None:
    """A table of numbers as CSV (one header line of ``columns``), written atomically."""
    lines = [",".join(columns)] + [",".join(repr(float(v)) for v in row) for row in rows]
    atomic_write_bytes(path, ("\n".join(lines) + "\n").encode())


def _json_default(o):
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def points3(position: np.ndarray) -> np.ndarray:
    if position.shape[1] == 3:
        return position
    return np.column_stack([position, np.zeros(len(position))])


FRAME_UNITS = ("points m", "velocity m/s", "density kg/m^3", "pressure Pa", "scalar (the case's scalar unit)",
               "kind (see kind_meaning)", "mass kg", "id (particle index, the same in every frame)")


def save_mesh(mesh, path: Path) -> None:
    """Write a pyvista mesh atomically (a temporary file, then a rename): a failing run leaves no half file."""
    tmp = Path(path).with_name(f".tmp_{Path(path).name}")
    mesh.save(str(tmp))
    os.replace(tmp, path)


def write_frame(path: Path, state) -> None:
    """One frame as VTK PolyData (.vtp) with point data velocity, density, pressure, scalar, kind, mass
    and id (the particle's index, constant over the run), and field data that describe them: ``time`` (s),
    ``units`` (one "name unit" line per array) and ``kind_meaning`` ("0 FLUID", "1 WALL", ...)."""
    import pyvista as pv

    from reference.state import ParticleKind

    cloud = pv.PolyData(points3(state.position))
    cloud.point_data["velocity"] = points3(state.velocity)
    cloud.point_data["density"] = state.density
    cloud.point_data["pressure"] = state.pressure
    cloud.point_data["scalar"] = state.scalar
    cloud.point_data["kind"] = state.kind.astype(np.int32)
    cloud.point_data["mass"] = state.mass
    cloud.point_data["id"] = np.arange(len(state.mass), dtype=np.int64)
    cloud.field_data["time"] = np.array([state.time], dtype=np.float64)
    cloud.field_data["units"] = list(FRAME_UNITS)
    cloud.field_data["kind_meaning"] = [f"{k.value} {k.name}" for k in ParticleKind]
    save_mesh(cloud, path)


def write_skeleton_frame(path: Path, control, t: float) -> None:
    """The skeletal particles of a control effect at time t as VTK PolyData: point data velocity (m/s),
    control_radius h_c (m), rbf_weight W_c (kg/m^3) and force_scale s_c (1, or W_c / rho0 with the
    paper's fitted weighting); field data time and units, as the fluid frames."""
    import pyvista as pv

    x, v, h = control.motion.state(t)
    cloud = pv.PolyData(points3(np.asarray(x, float)))
    cloud.point_data["velocity"] = points3(np.asarray(v, float))
    cloud.point_data["control_radius"] = np.asarray(h, float)
    cloud.point_data["rbf_weight"] = np.asarray(control.motion.weights_at(t), float)
    cloud.point_data["force_scale"] = np.asarray(control.scales(t), float)
    cloud.field_data["time"] = np.array([t], dtype=np.float64)
    cloud.field_data["units"] = ["points m", "velocity m/s", "control_radius m", "rbf_weight kg/m^3", "force_scale 1"]
    save_mesh(cloud, path)


def write_target(path: Path, target, spacing: float) -> None:
    """A keyframe's target for ParaView: in 3D its surface (the zero level of its signed distance sampled
    at ``spacing``, marching cubes), in 2D the centres of its voxels."""
    import pyvista as pv

    from reference.control.voxels import voxelise

    grid = voxelise(target, spacing, pad=2)
    if target.dim == 3:
        image = pv.ImageData(dimensions=grid.mask.shape, spacing=(spacing,) * 3, origin=tuple(grid.origin + 0.5 * spacing))
        # VTK orders image points x fastest; the grid's centres run z fastest (C order of an ij mesh)
        image.point_data["signed_distance"] = target.signed_distance(grid.centres()).reshape(grid.mask.shape).ravel(order="F")
        mesh = image.contour([0.0], scalars="signed_distance")
    else:
        mesh = pv.PolyData(points3(grid.occupied()))
    save_mesh(mesh, path)


def find_runs(folder: Path) -> dict[str, Path]:
    """Run directories under ``folder`` by the case they ran (metrics.json's ``case``), whatever their
    names (``skelsph run`` writes CASE-TIER, the report CASE): the folder itself if it is one run, else its
    children; of two runs of one case, the newer."""
    import json

    folder = Path(folder)
    candidates = [folder] if (folder / "metrics.json").exists() else sorted(p for p in folder.iterdir() if p.is_dir()) \
        if folder.exists() else []
    runs: dict[str, Path] = {}
    for d in candidates:
        f = d / "metrics.json"
        if not f.exists():
            continue
        try:
            case = json.loads(f.read_text())["case"]
        except (ValueError, KeyError):
            continue
        if case not in runs or f.stat().st_mtime > (runs[case] / "metrics.json").stat().st_mtime:
            runs[case] = d
    return runs


def write_pvd(path: Path, entries: list[tuple[float, str]]) -> None:
    """ParaView series index: one DataSet per (time, relative file name)."""
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1">', "  <Collection>"]
    for t, name in entries:
        lines.append(f'    <DataSet timestep="{t:.9g}" part="0" file={quoteattr(name)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    atomic_write_bytes(path, "\n".join(lines).encode())


def write_state(path: Path, state) -> None:
    """Final state: arrays position, velocity, density, pressure, mass, kind, scalar and the time."""
    tmp = Path(path).with_name(f".tmp_{Path(path).stem}.npz")
    np.savez(tmp, position=state.position, velocity=state.velocity, density=state.density,
             pressure=state.pressure, mass=state.mass, kind=state.kind, scalar=state.scalar,
             time=np.float64(state.time))
    os.replace(tmp, path)


def load_state(path: Path):
    from reference.state import ParticleState

    z = np.load(path)
    scalar = z["scalar"] if "scalar" in z.files else None
    return ParticleState(z["position"], z["velocity"], z["mass"], z["kind"], float(z["time"]), z["density"], z["pressure"],
                         scalar)


def git_commit() -> str | None:
    """The commit of the code that ran, or None outside a git clone (an installed wheel)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                             text=True, timeout=5)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def working_tree() -> dict:
    """Provenance of the code that ran: the commit, whether tracked files differ from it (``dirty``),
    and a hash of that difference (``diff_sha256``, 12 hex digits), so a run from a modified tree is
    never recorded as the clean commit. Outside a clone all three are None (unknown, not clean)."""
    import hashlib

    commit = git_commit()
    if commit is None:
        return {"commit": None, "dirty": None, "diff_sha256": None}
    try:
        diff = subprocess.run(["git", "diff", "HEAD"], cwd=Path(__file__).parent, capture_output=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        diff = b""
    return {"commit": commit, "dirty": bool(diff), "diff_sha256": hashlib.sha256(diff).hexdigest()[:12] if diff else None}


def code_version() -> str:
    """The git commit, plus a hash of the uncommitted changes to tracked files when there are any
    ("unknown" outside a clone)."""
    tree = working_tree()
    if tree["commit"] is None:
        return "unknown"
    return tree["commit"] if not tree["dirty"] else f"{tree['commit']}+{tree['diff_sha256']}"


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo), else what the platform module knows."""
    import platform

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance() -> dict:
    """Where and when a run ran: UTC timestamp, host, CPU, platform and the command line (None where
    unknown), for metrics.json and run.json."""
    import datetime
    import platform

    return {"timestamp": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "host": platform.node() or None, "cpu": cpu_model() or None, "platform": platform.platform() or None,
            "command": list(sys.argv) if sys.argv and sys.argv[0] else None}


# every library whose version can shape a result or a figure (those not installed are left out)
LIBRARIES = ("numpy", "scipy", "numba", "pyvista", "vtk", "pde", "cvxpy", "matplotlib", "imageio", "jinja2", "tqdm")


def library_versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    from skelsph import __version__

    names = {"pde": "py-pde"}
    out = {"python": sys.version.split()[0], "skelsph": __version__}
    for lib in LIBRARIES:
        try:
            out[names.get(lib, lib)] = version(names.get(lib, lib))
        except PackageNotFoundError:
            pass
    return out
