"""Run SPlisHSPlasH (PyPI ``pysplishsplash``) WCSPH on the skelsph dam-break scene and time a window of
its steps in motion, or run WCSPH or DFSPH from rest to T = 5 (time to solution).

    python splishsplash_scene.py DIM SPACING START_STEPS WINDOW_STEPS OUT_DIR
    python splishsplash_scene.py tts DIM SPACING METHOD T_END OUT_DIR      # METHOD: wcsph | dfsph

Time to solution: DFSPH (SPlisHSPlasH's simulationMethod 4) with its own defaults, the adaptive CFL step
(cflMethod 1, factor 0.5, at most 0.005 s), maxError 0.01 %, maxErrorV 0.1 %, divergence solver on;
WCSPH with the fixed step DT below (SPlisHSPlasH's CFL rule reads the particle speed only, not the sound
speed). Every 1 ms of simulated time the script reads the positions (numpy, from the position field
buffer) and records the front Z = (max x + dx / 2) / a and the residual height H = (max y within 2 dx
of the back wall + dx / 2) / (2 a), as skelsph's observables do, over the particles inside the box; the
most particles ever found outside it is ``outside`` (at a/158.75 in 2D some leave it through the
boundary and fly off at hundreds of m/s). The seconds spent reading are measured and left out of the
wall time. Prints one JSON line: ``{"steps", "wall_seconds", "observe_seconds",
"samples": [[t, Z, H], ...]}``.

Runs in its own process: the wheel needs its bundled GL libraries preloaded (LD_PRELOAD, set by the
benchmark) and cannot be re-initialised within one process. The scene matches skelsph's dam break: the
Martin & Moyce column (a x 2a, a = 0.05715 m; in 3D a deep, between walls where skelsph's depth is
periodic), a closed box 9a x 4a around it, WCSPH (Becker & Teschner 2007,
stiffness 50 000 Pa, exponent 7), Akinci 2012 boundary particles, cubic-spline kernel with support radius
4 particle radii = 2 spacings, a fixed time step, no viscosity, no output. It runs START_STEPS steps
untimed (from rest to mid-collapse: the benchmark passes the steps to skelsph's ``moving.t_start()``),
then times the next WINDOW_STEPS steps from a time-step callback (CompactNSearch searches every step, so
the window holds WINDOW_STEPS searches). Prints one JSON line after SPlisHSPlasH's own log (which gives
the particle counts): ``{"window_steps", "window_seconds", "front_start", "front_end", "time_start"}``,
the fronts Z = max x / a at the window's ends showing that the fluid moved.
"""

import json
import sys
import time
from pathlib import Path

A = 0.05715  # m
DT = 2e-5  # s, fixed step (below the CFL limit at these spacings)

# the unit cube centred at the origin, outward-facing triangles (as SPlisHSPlasH's data/models/UnitBox.obj)
BOX_OBJ = """v -0.5 -0.5 0.5
v 0.5 -0.5 0.5
v -0.5 0.5 0.5
v 0.5 0.5 0.5
v -0.5 0.5 -0.5
v 0.5 0.5 -0.5
v -0.5 -0.5 -0.5
v 0.5 -0.5 -0.5
f 1 2 3
f 3 2 4
f 3 4 5
f 5 4 6
f 5 6 7
f 7 6 8
f 7 8 1
f 1 8 2
f 2 8 4
f 4 8 6
f 7 1 5
f 5 1 3
"""


def scene(dim: int, spacing: float, steps: int, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    (out / "box.obj").write_text(BOX_OBJ)
    depth = A  # 3D: the column is a x 2a x a, between walls (skelsph: a periodic depth a)
    box_lower, box_upper = [0.0, 0.0, -depth / 2], [9 * A, 4 * A, depth / 2]
    if dim == 2:
        box_lower[2], box_upper[2] = -0.5, 0.5
    centre = [(u + l) / 2 for u, l in zip(box_upper, box_lower)]
    cfg = {
        "Configuration": {"pause": False, "sim2D": dim == 2, "particleRadius": spacing / 2, "simulationMethod": 0,
                          "gravitation": [0, -9.81, 0], "cflMethod": 0, "timeStepSize": DT,
                          "stopAt": steps * DT * (1 - 1e-6), "boundaryHandlingMethod": 0,
                          "enableVTKExport": False, "enablePartioExport": False, "enableStateExport": False},
        "Materials": [{"id": "Fluid", "density0": 1000, "viscosityMethod": 0, "stiffness": 50000, "exponent": 7}],
        "RigidBodies": [{"geometryFile": str(out / "box.obj"), "translation": centre,
                         "scale": [u - l for u, l in zip(box_upper, box_lower)], "isDynamic": False, "isWall": True,
                         "mapInvert": True, "mapThickness": 0.0, "mapResolution": [20, 20, 20], "samplingMode": 1}],
        "FluidBlocks": [{"denseMode": 0, "start": [spacing / 2, spacing / 2, -depth / 2 + spacing / 2 if dim == 3 else -0.5],
                         "end": [A, 2 * A, depth / 2 if dim == 3 else 0.5]}],
    }
    path = out / "scene.json"
    path.write_text(json.dumps(cfg, indent=1))
    return path


def time_to_solution(dim: int, spacing: float, method: str, t_end: float, out: Path) -> None:
    import numpy as np
    import pysplishsplash as sph

    path = scene(dim, spacing, 1, out)
    cfg = json.loads(path.read_text())
    c = cfg["Configuration"]
    c["stopAt"] = t_end
    if method == "dfsph":
        c.update({"simulationMethod": 4, "cflMethod": 1, "cflFactor": 0.5, "cflMaxTimeStepSize": 0.005,
                  "maxError": 0.01, "maxErrorV": 0.1, "enableDivergenceSolver": True})
    elif method != "wcsph":
        raise SystemExit(f"unknown method {method!r} (wcsph | dfsph)")
    path.write_text(json.dumps(cfg, indent=1))
    base = sph.Exec.SimulatorBase()
    base.init(useGui=False, sceneFile=str(path), outputDir=str(out / "output"))
    record = {"method": method, "steps": 0, "observe_seconds": 0.0, "samples": []}
    next_sample = [0.0]

    def observe(t):
        t0 = time.perf_counter()
        fluid = sph.Simulation.getCurrent().getFluidModel(0)
        x = np.array(fluid.getFieldBuffer("position"), copy=False)[:fluid.numActiveParticles()]
        inside = (x[:, 0] >= 0.0) & (x[:, 0] <= 9 * A) & (x[:, 1] >= 0.0) & (x[:, 1] <= 4 * A)
        record["outside"] = max(record.get("outside", 0), int((~inside).sum()))  # particles out of the box
        x = x[inside]
        near = x[:, 0] < 2 * spacing
        height = (x[near, 1].max() + spacing / 2) / (2 * A) if near.any() else 0.0
        record["samples"].append([t, float((x[:, 0].max() + spacing / 2) / A), float(height)])
        record["observe_seconds"] += time.perf_counter() - t0

    def after_step():
        record["steps"] += 1
        t = sph.TimeManager.getCurrent().getTime()
        if t >= next_sample[0]:
            observe(t)
            next_sample[0] += 1e-3

    base.setTimeStepCB(after_step)
    t0 = time.perf_counter()
    base.run()
    record["wall_seconds"] = time.perf_counter() - t0 - record["observe_seconds"]
    print(json.dumps(record))


def main() -> None:
    if sys.argv[1] == "tts":
        time_to_solution(int(sys.argv[2]), float(sys.argv[3]), sys.argv[4], float(sys.argv[5]), Path(sys.argv[6]))
        return
    dim, spacing, start, window = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    out = Path(sys.argv[5])
    import pysplishsplash as sph

    base = sph.Exec.SimulatorBase()
    base.init(useGui=False, sceneFile=str(scene(dim, spacing, start + window + 1, out)), outputDir=str(out / "output"))
    record = {"window_steps": window}
    steps = [0]

    def front() -> float:
        fluid = sph.Simulation.getCurrent().getFluidModel(0)
        return float(max(fluid.getPosition(i)[0] for i in range(fluid.numActiveParticles()))) / A

    def after_step():  # called by run() after every step; the front is read outside the timed window
        steps[0] += 1
        if steps[0] == start:
            record["front_start"] = front()
            record["time_start"] = sph.TimeManager.getCurrent().getTime()
            record["t0"] = time.perf_counter()
        elif steps[0] == start + window:
            record["window_seconds"] = time.perf_counter() - record.pop("t0")
            record["front_end"] = front()

    base.setTimeStepCB(after_step)
    base.run()  # (run() cleans the simulation up: nothing of it may be touched after)
    print(json.dumps(record))


if __name__ == "__main__":
    main()
