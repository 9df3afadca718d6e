"""A fair search of each control method's free parameters, with equal budgets.

The paper gives no gains, so the published method is a family over its free parameters, and a claim
about it is a claim about its best member; the same holds for the suite's skeletal method. Each method
of a figure case is searched the same way, on the coarse tier, with the same number of evaluations:

  1. a landscape: the grid of the method's two strongest parameters (5 x 4 = 20 runs), drawn on the page;
  2. the edges: each of the two one step beyond the grid on the side of the best point (2 runs), so a
     landscape still rising at its edge is followed;
  3. stages, one parameter at a time from the best point so far (2 values each, 5 stages = 10 runs);
     a value is kept when it scores better.
The 3D hands, whose coarse runs take minutes, search every other grid value (3 x 2) and three stages
(not the contour spacing, whose fits take a quarter of an hour): 14 evaluations for each method (``SMALL``).

A point's score is the smallest gate ratio over the gated case's non-invariant gates at that tier
(value / min for a minimum, max / value for a maximum): >= 1 passes every gate. Both methods are scored
against the same gates (the published row's case file gates nothing; its scene's gated case does).

Every evaluation is a sweep point (skelsph.studies.sweep: its key is the resolved case, the variant and
the code version); a repeated search reuses every finished run of the same resolved case whose commit
ran the same physics code (``physics_version``: the git trees of PHYSICS_PATHS). ``search.json`` per
(case, method) records every evaluation (each with its commit), the landscape and the best member.

Repeats: the best member of every method is run again with the fluid jittered by ``JITTER`` spacings and
seeds 1..``SEEDS`` (``repeats``): the spread the claims' margins must exceed. ``confirm`` runs every
method's best member once at the fine tier, with the same parameters.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

CONTROL = "effects.skeletal_control"
# (case of the skeletal row, case of the published row) per figure case; the distance-field and
# volume-sampling rows are overrides of the skeletal row's case (skelsph.studies.claims)
ROWS = {
    "sphere_keyframe_2d": ("sphere_keyframe_2d", "sphere_keyframe_2d_paper"),
    "sphere_keyframe_3d": ("sphere_keyframe_3d", "sphere_keyframe_3d_paper"),
    "letters_path_2d": ("letters_path_2d", "letters_path_2d_paper"),
    "hand_smoke_3d": ("hand_smoke_3d", "hand_smoke_3d_paper"),
    "hand_liquid_3d": ("hand_liquid_3d", "hand_liquid_3d_paper"),
}
METHODS = ("published", "skeletal")
# the 3D hands (a coarse run costs minutes) search a sub-grid of every other value of each axis (3 x 2) and
# three stages, the contour spacing left out (a fit of a hand with contours at half the spacing took over a
# quarter of an hour, SLSQP over the weights and radii of hundreds of particles): 14 evaluations for every
# method, at least the 6 and 12 of the rows before
SMALL = {"hand_smoke_3d": ((0, 2, 4), (1, 3), (1, 2, 3)), "hand_liquid_3d": ((0, 2, 4), (1, 3), (1, 2, 3))}
JITTER = 0.05  # spacings: the repeats' uniform random displacement of the initial fluid
SEEDS = 3
GRID_SHAPE = (5, 4)
STAGE_VALUES = 2


# Where every search starts: the values of the searched keys in the case files before any search (the
# gains the cases had, the skeleton's spacings, kappa and the step at their defaults), so a search is
# the same whatever its best member has since written into the case file.
_NU = {"sphere_keyframe_2d": 1e-3, "letters_path_2d": 1e-4, "hand_smoke_3d": 1e-4, "hand_liquid_3d": 2e-3}
_STIFFNESS = {"sphere_keyframe_2d": 16.0, "sphere_keyframe_3d": 16.0, "letters_path_2d": 4.0, "hand_smoke_3d": 4.0,
              "hand_liquid_3d": 100.0}
_CONTOURS = {"sphere_keyframe_2d": 0.03, "sphere_keyframe_3d": 0.03, "letters_path_2d": 0.0, "hand_smoke_3d": 0.0,
             "hand_liquid_3d": 0.025}
_PUBLISHED_GAINS = {"sphere_keyframe_2d": (10.0, 20.0), "sphere_keyframe_3d": (20.0, 30.0), "letters_path_2d": (20.0, 30.0),
                    "hand_smoke_3d": (20.0, 30.0), "hand_liquid_3d": (20.0, 30.0)}


def start(figure_case: str, method: str) -> dict:
    """The overrides every point of ``method``'s search on ``figure_case`` starts from (see above)."""
    skeletal_nu = {"sphere_keyframe_3d": 0.03}
    nu_key = ("effects.viscosity_mueller2003.kinematic_viscosity" if method == "published"
              else "effects.viscosity_morris1997.kinematic_viscosity")
    nu = _NU.get(figure_case, 1e-3) if method == "published" else skeletal_nu.get(figure_case, _NU.get(figure_case))
    wa, wv = _PUBLISHED_GAINS[figure_case] if method == "published" else (10.0, 30.0)
    out = {f"{CONTROL}.attraction_weight": wa, f"{CONTROL}.velocity_weight": wv,
           f"{CONTROL}.contour_spacing": _CONTOURS[figure_case], f"{CONTROL}.kappa": 2.0,
           "fluid.eos.stiffness": _STIFFNESS[figure_case], nu_key: nu, "time.cfl_number": 0.25}
    if method == "skeletal":
        out.update({f"{CONTROL}.field_weight": 100.0, f"{CONTROL}.field_level": 0.5})
    return out


def space(figure_case: str, method: str, case) -> tuple[list[tuple[str, list]], list[tuple[str, list]]]:
    """(the landscape's two axes, the stages) of ``method`` on ``figure_case`` (``case``: its loaded case
    file): each a list of (override key, values). Multiplicative values are taken about the start."""
    s0 = start(figure_case, method)
    control = case.effect("skeletal_control")
    contour, arc = s0[f"{CONTROL}.contour_spacing"], control["max_arc_spacing"]
    contours = [0.0, contour / 2] if contour > 0 else [arc, arc / 2]
    stiffness = s0["fluid.eos.stiffness"]
    nu_key = next(k for k in s0 if k.endswith("kinematic_viscosity"))
    nu = s0[nu_key]
    if method == "published":
        grid = [(f"{CONTROL}.attraction_weight", [2.5, 5.0, 10.0, 20.0, 40.0]),
                (f"{CONTROL}.velocity_weight", [7.5, 15.0, 30.0, 60.0])]
        stages = [(f"{CONTROL}.contour_spacing", contours), (f"{CONTROL}.kappa", [1.5, 3.0]),
                  ("fluid.eos.stiffness", [0.5 * stiffness, 2.0 * stiffness]), (nu_key, [0.3 * nu, 3.0 * nu]),
                  ("time.cfl_number", [0.15, 0.4])]
    elif method == "skeletal":
        grid = [(f"{CONTROL}.field_weight", [30.0, 100.0, 300.0, 1000.0, 3000.0]),
                (f"{CONTROL}.field_level", [0.4, 0.5, 0.6, 0.7])]
        wa, wv = s0[f"{CONTROL}.attraction_weight"], s0[f"{CONTROL}.velocity_weight"]
        stages = [(f"{CONTROL}.contour_spacing", contours), (f"{CONTROL}.attraction_weight", [0.25 * wa, 4.0 * wa]),
                  (f"{CONTROL}.velocity_weight", [0.25 * wv, 4.0 * wv]), (f"{CONTROL}.kappa", [1.5, 3.0]),
                  ("fluid.eos.stiffness", [0.5 * stiffness, 2.0 * stiffness])]
    else:
        raise KeyError(f"no search space for method {method!r} (known: {', '.join(METHODS)})")
    assert [len(v) for _, v in grid] == list(GRID_SHAPE) and all(len(v) == STAGE_VALUES for _, v in stages)
    if figure_case in SMALL:  # the same sub-grid and stages for every method (SMALL)
        rows, cols, kept = SMALL[figure_case]
        grid = [(grid[0][0], [grid[0][1][i] for i in rows]), (grid[1][0], [grid[1][1][j] for j in cols])]
        stages = [stages[k] for k in kept]
    return grid, stages


def beyond(values: list[float], upward: bool) -> float:
    """One grid step past the last (``upward``) or the first value: the same difference for a level (an
    axis inside (0, 1)), the same ratio for a gain (any other positive axis)."""
    a, b = (values[-2], values[-1]) if upward else (values[1], values[0])
    if 0.0 < min(values) and max(values) < 1.0:
        return round(b + (b - a), 12)
    return b * b / a


def gates(name: str, tier: str) -> dict:
    """{metric: tolerance} of the gated case ``name`` at ``tier`` (invariants left out)."""
    from skelsph.case import load_case

    tol = load_case(name, tier=tier)["validation"]["tolerances"]
    return {k: t for k, t in tol.items() if not t.get("invariant")}


def score(metrics: dict, tolerances: dict) -> float:
    """The smallest gate ratio (module doc); a missing or non-finite metric scores 0."""
    ratios = []
    for k, t in tolerances.items():
        v = metrics.get(k)
        if v is None or not math.isfinite(v):
            return 0.0
        if t.get("min") is not None:
            ratios.append(v / t["min"])
        if t.get("max") is not None:
            ratios.append(t["max"] / v if v > 0 else math.inf)
    return min(ratios) if ratios else 0.0


# the code a run's result depends on: a finished run is reused by a later commit whose copy of these paths
# is identical (the page, the studies and the command line may change around it)
PHYSICS_PATHS = ("reference", "variants", "skelsph/validators", "skelsph/run", "skelsph/build.py", "skelsph/case.py",
                 "skelsph/output.py", "skelsph/guard.py", "skelsph/data.py", "skelsph/analytic.py", "skelsph/eulerian.py",
                 "skelsph/skeleton_cache.py")


def physics_version(commit: str | None = None) -> str | None:
    """The git tree ids of PHYSICS_PATHS at ``commit`` (default: the working tree, None when those paths
    differ from HEAD or there is no clone), joined: equal strings mean byte-identical physics code."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        if commit is None:
            if subprocess.run(["git", "diff", "--quiet", "HEAD", "--", *PHYSICS_PATHS], cwd=root, timeout=10).returncode:
                return None
            commit = "HEAD"
        out = subprocess.run(["git", "rev-parse", *(f"{commit}:{p}" for p in PHYSICS_PATHS)], cwd=root,
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return " ".join(out.stdout.split()) if out.returncode == 0 else None


def _reusable(store: Path, current: str | None) -> dict[tuple[str, str], dict]:
    """{(case hash, variant): result} of the finished runs in ``store`` whose commit ran the same physics."""
    if current is None or not (store / "points").exists():
        return {}
    found, versions = {}, {}
    for f in sorted((store / "points").glob("*/result.json")):
        r = json.loads(f.read_text())
        commit = (r.get("commit") or "").split("+")[0]
        if r.get("status") != "ok" or "+" in (r.get("commit") or "") or not commit:
            continue
        if commit not in versions:
            versions[commit] = physics_version(commit)
        if versions[commit] == current:
            found[(r["case_hash"], r["variant"])] = r
    return found


def _run(points_overrides: list[dict], name: str, tier: str, out: Path, jobs: int | None) -> list[dict]:
    from .claims import shape_end
    from .executor import executor
    from .sweep import points, run_sweep

    base = shape_end(name)  # the runs stop once their shape metrics are taken
    pts = []
    for ov in points_overrides:
        pts += points([name], tier, ["numba+fallback"], {k: [v] for k, v in {**base, **ov}.items()})
    reuse = _reusable(out / "points_store", physics_version())
    done = {p["key"]: {**reuse[(p["case_hash"], p["variant"])], "overrides": p["overrides"], "cached": True}
            for p in pts if (p["case_hash"], p["variant"]) in reuse}
    todo = [p for p in pts if p["key"] not in done]
    if todo:
        with executor("local", jobs, fresh_workers=True) as pool:
            ran = run_sweep(todo, out / "points_store", pool, threads=1)
        done.update({p["key"]: r for p, r in zip(todo, ran)})
    return [done[p["key"]] for p in pts]


def _record(r: dict, tolerances: dict) -> dict:
    m = r.get("metrics") or {}
    return {"overrides": r["overrides"], "status": r["status"], "score": score(m, tolerances) if m else 0.0,
            "metrics": {k: m.get(k) for k in ("iou", "part_iou_min", "iou_later", "iou_start", "density_inside_mean",
                                              "density_inside_max", "coverage_deficit", "misplaced_fraction",
                                              *tolerances) if k in m},
            "wall_seconds": r.get("wall_seconds"), "commit": r.get("commit"), "error": r.get("error")}


def search(figure_case: str, method: str, tier: str = "coarse", out: str | Path = "reports/sweeps/search",
           jobs: int | None = None) -> dict:
    """Search ``method`` on ``figure_case`` (module doc); writes and returns out/<case>-<method>/search.json."""
    from skelsph.case import load_case
    from skelsph.output import write_json

    skeletal, published = ROWS[figure_case]
    name = published if method == "published" else skeletal
    tolerances = gates(skeletal, tier)
    grid, stages = space(figure_case, method, load_case(name, tier=tier))
    s0 = start(figure_case, method)
    out = Path(out)
    (ka, va), (kb, vb) = grid
    landscape = [{**s0, ka: a, kb: b} for a in va for b in vb]
    records = [_record(r, tolerances) for r in _run(landscape, name, tier, out, jobs)]
    best = max(records, key=lambda r: (r["score"], r["metrics"].get("iou") or 0.0))
    log = []
    # the edges: each axis one step beyond the grid on the side of its best point, so a landscape still
    # rising at its edge is followed (2 runs, every method alike)
    edges = [(k, [beyond(v, v.index(best["overrides"][k]) >= len(v) / 2)]) for k, v in grid]
    for key, values in edges + stages:
        trial = [{**best["overrides"], key: v} for v in values]
        tried = [_record(r, tolerances) for r in _run(trial, name, tier, out, jobs)]
        records += tried
        better = max(tried, key=lambda r: (r["score"], r["metrics"].get("iou") or 0.0))
        kept = better["score"] > best["score"]
        log.append({"key": key, "values": values, "scores": [t["score"] for t in tried], "kept": kept})
        if kept:
            best = better
        print(f"search {figure_case} {method}: stage {key}: scores {[round(t['score'], 4) for t in tried]}, "
              f"best {best['score']:.4f}", file=sys.stderr)
    result = {"case": figure_case, "method": method, "run_case": name, "tier": tier, "gated_by": skeletal, "start": s0,
              "tolerances": tolerances, "evaluations": len(records),
              "landscape": {"axes": [ka, kb], "values": [va, vb],
                            "score": [[records[i * len(vb) + j]["score"] for j in range(len(vb))] for i in range(len(va))],
                            "iou": [[records[i * len(vb) + j]["metrics"].get("iou") for j in range(len(vb))]
                                    for i in range(len(va))]},
              "stages": log, "best": best, "records": records}
    (out / f"{figure_case}-{method}").mkdir(parents=True, exist_ok=True)
    write_json(out / f"{figure_case}-{method}" / "search.json", result)
    return result


def repeats(figure_case: str, rows: dict[str, tuple[str, dict]], tier: str = "coarse",
            out: str | Path = "reports/sweeps/search", jobs: int | None = None) -> dict:
    """Run each row (label -> (case name, overrides)) with the fluid jittered, seeds 1..SEEDS, and the
    unjittered run; writes out/<case>-repeats.json with every score and IoU, and each row's range."""
    from skelsph.output import write_json

    skeletal, _ = ROWS[figure_case]
    tolerances = gates(skeletal, tier)
    result = {"case": figure_case, "tier": tier, "jitter": JITTER, "seeds": SEEDS, "rows": {}}
    for label, (name, overrides) in rows.items():
        runs = [dict(overrides)] + [{**overrides, "fluid_blocks.0.jitter": JITTER, "case.seed": s}
                                    for s in range(1, SEEDS + 1)]
        recs = [_record(r, tolerances) for r in _run(runs, name, tier, Path(out), jobs)]
        ious = [r["metrics"].get("iou") for r in recs if r["metrics"].get("iou") is not None]
        result["rows"][label] = {"case": name, "overrides": overrides, "records": recs,
                                 "iou_range": [min(ious), max(ious)] if ious else None,
                                 "score_range": [min(r["score"] for r in recs), max(r["score"] for r in recs)]}
    Path(out).mkdir(parents=True, exist_ok=True)
    write_json(Path(out) / f"{figure_case}-repeats.json", result)
    return result


def confirm(figure_case: str, rows: dict[str, tuple[str, dict]], tier: str = "fine",
            out: str | Path = "reports/sweeps/search", jobs: int | None = None) -> dict:
    """Run each row (label -> (case name, overrides)) once at ``tier`` with the parameters the coarse search
    chose (one parameter set per case across tiers); writes out/<case>-<tier>.json."""
    from skelsph.output import write_json

    skeletal, _ = ROWS[figure_case]
    tolerances = gates(skeletal, tier)
    result = {"case": figure_case, "tier": tier, "rows": {}}
    for label, (name, overrides) in rows.items():
        rec = _record(_run([dict(overrides)], name, tier, Path(out), jobs)[0], tolerances)
        result["rows"][label] = {"case": name, "overrides": overrides, **rec}
    Path(out).mkdir(parents=True, exist_ok=True)
    write_json(Path(out) / f"{figure_case}-{tier}.json", result)
    return result


def load(out: str | Path = "reports/sweeps/search") -> dict:
    """{(case, method): search.json} and {case: repeats.json} of every saved search."""
    out = Path(out)
    found = {}
    for f in sorted(out.glob("*/search.json")):
        r = json.loads(f.read_text())
        found[(r["case"], r["method"])] = r
    reps = {json.loads(f.read_text())["case"]: json.loads(f.read_text()) for f in sorted(out.glob("*-repeats.json"))}
    fine = {json.loads(f.read_text())["case"]: json.loads(f.read_text()) for f in sorted(out.glob("*-fine.json"))}
    return {"searches": found, "repeats": reps, "fine": fine}
