"""The paper's claims, measured: the extra runs they need and the table of verdicts.

Each figure case runs four control methods, each named in its row (reference.effects.skeletal_control):

  published        CASE_paper.toml: the paper as written (Müller 2003 SPH, fitted weights, its forces),
                   at its best member of the equal-budget search (skelsph.studies.search)
  skeletal         CASE.toml: the suite's best member of what the skeleton and its fit carry (the RBF
                   shape force), gated; it reads no target geometry while stepping
  distance_field   df-CASE: the skeletal row plus the confinement by the target's signed distance, an
                   upper bound (distance-field feedback is not skeletal control)
  volume_sampling  volume-CASE: the published row with its skeletal particles replaced by as many
                   control particles on a lattice through the target, uniform gains, no fit (Thürey 2006)

The paper's claims are about its own method, so their runs vary the published row:

  no_contours          hand_liquid_3d_paper without contour particles (contours: a plausible surface)
  count:<L>            sphere_keyframe_2d_paper with arc and contour spacing L (resolution for cost)
  uniform:<case>       the published row with uniform gains instead of its fitted weights (a skeletal
                       row: uniform weighting is not the published method)
  mean_pressure        hydrostatic_column_2d with Müller's mean-pressure force in place of Monaghan's

Verdict rules (thresholds from the paper's wording and the issue's targets, never from a run). Where
two rows are compared, the difference must exceed the spread of the repeated runs of the best members
(skelsph.studies.search.repeats: seeds of the initial jitter), else it is "within the spread":
  * control costs little: holds when the published rows' control share of the step is <= 0.2 in every
    figure case (benchmarks/test_control_cost.py asserts the same bound at >= 10k particles), partly <= 0.5;
  * fewer resources than volume sampling: at the same control-particle count, holds when the published
    row's IoU exceeds the baseline's by more than the spread in every case, partly in some;
  * contours give a plausible surface: holds when the liquid hand's surface Chamfer distance with
    contours is at least 10 % below the one without, partly when it is below at all;
  * count trades resolution for cost: holds when IoU and control time both increase with the number
    of skeletal particles, partly when only one of them does;
  * the published method forms the shapes: holds when every published row reaches its case's IoU gate
    (its lowest repeat), partly when some do;
  * the fit's weights help the control: holds when the fitted IoU exceeds the uniform one by more than
    the spread in every case, partly in some;
  * the skeleton and its fit carry the shapes (the suite's skeletal method): holds when every skeletal
    row passes every gate, partly when some do;
  * Müller's mean-pressure force is a correct pressure gradient: does not hold when the hydrostatic
    column's bottom pressure is off by more than the case's own gate (it is 2 rho0 g H for a force of
    half the gradient), holds when it passes that gate.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from .executor import run_calls, worker_count
from .search import ROWS

FIGURE_CASES = tuple(ROWS)
WEIGHTING_CASES = FIGURE_CASES
COUNT_SPACINGS = (0.06, 0.03, 0.015)  # m
CONTROL = "effects.skeletal_control"
METHOD_LABELS = {"published": "published (the paper)", "skeletal": "skeletal (the suite)",
                 "distance_field": "distance-field feedback (upper bound)", "volume_sampling": "volume sampling (Thürey 2006)"}
# W_s (m/s^2) of the distance-field rows per tier: the confinement weights the earlier sweeps chose
# (reports/sweeps/distance_field/: sphere_confinement, hand_gains, liquid_gains, letters_gains, letters_fine)
DISTANCE_FIELD_WEIGHT = {"sphere_keyframe_2d": {"coarse": 300.0, "fine": 300.0},
                         "sphere_keyframe_3d": {"coarse": 600.0, "fine": 600.0},
                         "hand_smoke_3d": {"coarse": 600.0, "fine": 300.0},
                         "hand_liquid_3d": {"coarse": 600.0, "fine": 600.0},
                         "letters_path_2d": {"coarse": 100.0, "fine": 600.0}}


FRAMED_CLAIMS = ("df-hand_smoke_3d", "df-letters_path_2d")


def method_rows(case: str, tier: str) -> dict[str, tuple[str, dict]]:
    """{method: (case file, overrides)} of the four rows of figure case ``case`` (module doc)."""
    skeletal, published = ROWS[case]
    weight = DISTANCE_FIELD_WEIGHT[case].get(tier, DISTANCE_FIELD_WEIGHT[case]["coarse"])
    return {"published": (published, {}), "skeletal": (skeletal, {}),
            "distance_field": (skeletal, {f"{CONTROL}.method": "distance_field", f"{CONTROL}.confinement_weight": weight}),
            "volume_sampling": (published, {f"{CONTROL}.method": "volume_sampling", f"{CONTROL}.placement": "volume",
                                            f"{CONTROL}.weighting": "uniform", f"{CONTROL}.volume_count": "skeleton"})}


def claim_runs(tier: str = "coarse") -> list[tuple[str, str, dict]]:
    """(label, case, overrides) of the runs the claims need beyond the report's cases."""
    runs = []
    for c in FIGURE_CASES:
        rows = method_rows(c, tier)
        runs.append((f"df-{c}", *rows["distance_field"]))
        runs.append((f"volume-{c}", *rows["volume_sampling"]))  # runs whole: its control share is compared
    # the runs whose claims read only the shape (IoU, surface) stop once it is measured
    papers = [ROWS[c][1] for c in WEIGHTING_CASES]
    shape_only = {c: shape_end(c) for c in papers}
    runs.append(("no_contours-hand_liquid_3d_paper", "hand_liquid_3d_paper",
                 {f"{CONTROL}.contour_spacing": 0.0, **shape_only["hand_liquid_3d_paper"]}))
    runs += [(f"count_{L:g}-sphere_keyframe_2d_paper", "sphere_keyframe_2d_paper",
              {f"{CONTROL}.max_arc_spacing": L, f"{CONTROL}.contour_spacing": L}) for L in COUNT_SPACINGS]
    runs += [(f"uniform-{c}", c, {f"{CONTROL}.method": "skeletal", f"{CONTROL}.weighting": "uniform", **shape_only[c]})
             for c in papers]
    runs.append(("mean_pressure-hydrostatic_column_2d", "hydrostatic_column_2d",
                 {"effects.pressure_monaghan1992.lattice_correction": False,  # the published form, as published
                  "effects.pressure_monaghan1992.type": "pressure_mueller2003"}))
    return runs


def shape_end(name: str) -> dict:
    """{"time.end": t} when case ``name`` runs on past the time its shape metrics need (the metric time,
    plus ``later`` and one observation interval), else {}."""
    from skelsph.case import load_case

    case = load_case(name, tier=None)
    v, t = case["validation"], case["time"]
    keyframes = case.effect("skeletal_control")["keyframes"]
    metric = v.get("metric_time", -1.0)
    metric = metric if metric is not None and metric >= 0 else max(k["time"] for k in keyframes)
    need = metric + (v.get("later") or 0.0) + t["observe_interval"]
    return {"time.end": round(need, 9)} if need < t["end"] else {}


def _run_one(label: str, name: str, tier: str, overrides: dict, out: str, threads: int) -> dict:
    from skelsph.case import load_case
    from skelsph.run import run_case

    case = load_case(name, tier=tier, overrides=overrides)
    frames = label in FRAMED_CLAIMS  # the distance-field rows beside the paper's figures
    return run_case(case, Path(out) / label, variant="numba", fallback=True, frames=frames, progress=False,
                    threads=threads)


def run_claims(tier: str, out: Path, jobs: int | None = None) -> None:
    """Run every claim run into ``out``/<label> (numba, no frames)."""
    import os

    from skelsph.case import load_case

    runs = claim_runs(tier)
    for label, name, ov in runs:
        load_case(name, tier=tier, overrides=ov)  # bad input is refused before anything runs
    out.mkdir(parents=True, exist_ok=True)
    jobs = worker_count(jobs, len(runs))
    threads = max(1, (os.cpu_count() or 1) // jobs)
    order = sorted(runs, key=lambda r: -load_case(r[1], tier=tier).dim)  # 3D first

    def done(k, r):
        if isinstance(r, BaseException):  # the claim that needs this run is left out of the table
            print(f"  claims: {order[k][0]}: failed ({r})", file=sys.stderr)
            return
        key = "iou" if "iou" in r["metrics"] else next(iter(r["metrics"]))
        print(f"  claims: {order[k][0]}: {key} {r['metrics'][key]['value']:.3g} ({r['wall_seconds']:.1f} s)",
              file=sys.stderr)

    run_calls(_run_one, [(label, name, tier, ov, str(out), threads) for label, name, ov in order], jobs=jobs,
              on_done=done, catch=True)


def _one(r: dict, key: str):
    return (r["metrics"].get(key) or {}).get("value")


def _metrics(path: Path) -> dict | None:
    """metrics.json of the run at ``path``, or of the run of case ``path.name`` in ``path.parent`` whatever
    its folder's name (skelsph.output.find_runs)."""
    f = path / "metrics.json"
    if f.exists():
        return json.loads(f.read_text())
    from skelsph.output import find_runs

    run = find_runs(path.parent).get(path.name)
    return json.loads((run / "metrics.json").read_text()) if run else None


def figures(m: dict) -> dict:
    """The numbers of one control run that the claims and the page's methods table use."""
    v = {k: x["value"] for k, x in m["metrics"].items()}
    info = (m.get("effects_info") or {}).get("skeletal_control") or {}
    setup = info.get("setup_seconds_per_keyframe") or []
    prof = ((m.get("profile") or {}).get("effect_share") or {}).get("skeletal_control")
    failed = [k for k, x in m["metrics"].items() if x.get("passed") is False]
    return {"case": m["case"], "tier": m["tier"], "n_fluid": m["n_fluid"], "iou": v.get("iou"),
            "part_iou_min": v.get("part_iou_min"), "parts": (m.get("validator_info") or {}).get("parts") or [],
            "iou_later": v.get("iou_later"), "iou_start": v.get("iou_start"), "chamfer_over_dx": v.get("chamfer_over_dx"),
            "surface_chamfer_over_dx": v.get("surface_chamfer_over_dx"),
            "density_inside_mean": v.get("density_inside_mean"), "density_inside_max": v.get("density_inside_max"),
            "coverage_deficit": v.get("coverage_deficit"), "misplaced_fraction": v.get("misplaced_fraction"),
            "control_share": v.get("control_share", prof), "control_particles": info.get("control_particles"),
            "setup_seconds": float(sum(setup)) if setup else None, "wall_seconds": m["wall_seconds"],
            "method": info.get("method"), "placement": info.get("placement", "skeleton"),
            "weighting": info.get("weighting", "uniform"), "failed": failed,
            "iou_gate": ((m["metrics"].get("iou") or {}).get("tolerance") or {}).get("min")}


def side_by_side(runs_dir: Path, claims_dir: Path | None = None, search_dir: Path | None = None) -> list[dict]:
    """Per figure case: its four methods' figures (module doc), each None where it did not run, and the
    spread of each method's repeats (search.repeats in ``search_dir``, default reports/sweeps/search;
    None where none was saved)."""
    from .search import load

    repeats = load(search_dir or "reports/sweeps/search")["repeats"]
    rows = []
    for c in FIGURE_CASES:
        skeletal, published = ROWS[c]
        found = {"published": _metrics(runs_dir / published), "skeletal": _metrics(runs_dir / skeletal),
                 "distance_field": _metrics(claims_dir / f"df-{c}") if claims_dir else None,
                 "volume_sampling": _metrics(claims_dir / f"volume-{c}") if claims_dir else None}
        if any(found.values()):
            spread = {k: (r.get("iou_range") or None) for k, r in (repeats.get(c) or {}).get("rows", {}).items()}
            gate = found["skeletal"] and figures(found["skeletal"])["iou_gate"]
            rows.append({"case": c, "gate": gate, "spread": spread,
                         **{k: figures(m) if m else None for k, m in found.items()}})
    return rows


def _fmt(x, spec=".3f"):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _width(row: dict, *methods: str) -> float:
    """The widest IoU range of the repeats of ``methods`` in a methods row (0 where none was saved)."""
    return max([(r[1] - r[0]) for m in methods if (r := (row.get("spread") or {}).get(m))] or [0.0])


def _beats(a: float | None, b: float | None, spread: float) -> bool:
    return a is not None and b is not None and a - b > spread


def _claim_cost(runs_dir: Path, claims_dir: Path, sbs: list[dict]) -> dict | None:
    """Control costs little (the paper's method): its row, or None without its runs."""
    published = [r["published"] for r in sbs if r["published"]]
    if published:
        shares = {b["case"]: b["control_share"] for b in published}
        worst = max(s for s in shares.values() if s is not None)
        verdict = "holds" if worst <= 0.2 else "partly" if worst <= 0.5 else "does not hold"
        return {"claim": "control costs little (§1, §6)",
                "measured": "control share of the step (numba, published rows): " + ", ".join(
                    f"{b['case']} {_fmt(b['control_share'], '.2f')} ({b['n_fluid']} particles)" for b in published)
                + "; skeleton + fit set-up: " + ", ".join(f"{b['case']} {_fmt(b['setup_seconds'], '.2f')} s"
                                                          for b in published),
                "verdict": verdict, "rule": "every share <= 0.2 holds, <= 0.5 partly"}
    return None


def _claim_resources(runs_dir: Path, claims_dir: Path, sbs: list[dict]) -> dict | None:
    """Fewer resources than volume sampling, at matched counts: its row, or None without its runs."""
    pairs = [(r, r["published"], r["volume_sampling"]) for r in sbs if r["published"] and r["volume_sampling"]]
    if pairs:
        better = [_beats(b["iou"], v["iou"], _width(r, "published", "volume_sampling")) for r, b, v in pairs]
        verdict = "holds" if all(better) else "partly" if any(better) else "does not hold"
        return {"claim": "skeletal particles need fewer resources than control particles sampled through "
                         "the volume (§1, §2)",
                "measured": "; ".join(
                    f"{b['case']}: IoU {_fmt(b['iou'])} published vs {_fmt(v['iou'])} volume at "
                    f"{b['control_particles']} vs {v['control_particles']} control particles (spread "
                    f"{_fmt(_width(r, 'published', 'volume_sampling'))}), share {_fmt(b['control_share'], '.2f')} vs "
                    f"{_fmt(v['control_share'], '.2f')}" for r, b, v in pairs),
                "verdict": verdict, "rule": "at the same count, the published IoU above the baseline's by more "
                                            "than the repeats' spread in every case holds, in some partly"}
    return None


def _claim_contours(runs_dir: Path, claims_dir: Path, sbs: list[dict]) -> dict | None:
    """Contours give the liquid a plausible surface: its row, or None without its runs."""
    with_c = _metrics(runs_dir / "hand_liquid_3d_paper")
    without = _metrics(claims_dir / "no_contours-hand_liquid_3d_paper")
    if with_c and without:
        a, b = figures(with_c), figures(without)
        sa, sb = a["surface_chamfer_over_dx"], b["surface_chamfer_over_dx"]
        verdict = "holds" if sa <= 0.9 * sb else "partly" if sa < sb else "does not hold"
        return {"claim": "contour particles give the liquid a plausible surface (§4)",
                "measured": f"hand_liquid_3d_paper surface Chamfer / dx {_fmt(sa)} with contours "
                            f"({a['control_particles']} skeletal particles) vs {_fmt(sb)} without "
                            f"({b['control_particles']}); IoU {_fmt(a['iou'])} vs {_fmt(b['iou'])}",
                "verdict": verdict, "rule": "at least 10 % lower with contours holds, lower at all partly"}
    return None


def _claim_count(runs_dir: Path, claims_dir: Path, sbs: list[dict]) -> dict | None:
    """The number of skeletal particles trades resolution for cost: its row, or None without its runs."""
    counts = []
    for L in COUNT_SPACINGS:
        m = _metrics(claims_dir / f"count_{L:g}-sphere_keyframe_2d_paper")
        if m:
            f = figures(m)
            counts.append((f["control_particles"], f["iou"], (f["control_share"] or 0) * f["wall_seconds"], L))
    if len(counts) == len(COUNT_SPACINGS):
        counts.sort()
        iou_up = all(b[1] >= a[1] for a, b in zip(counts, counts[1:]))
        cost_up = all(b[2] >= a[2] for a, b in zip(counts, counts[1:]))
        verdict = "holds" if iou_up and cost_up else "partly" if iou_up or cost_up else "does not hold"
        return {"claim": "the number of skeletal particles trades resolution for cost (§5)",
                "measured": "sphere_keyframe_2d_paper: " + "; ".join(
                    f"L = {L:g} m: {n} particles, IoU {_fmt(i)}, control {_fmt(t, '.2f')} s" for n, i, t, L in counts),
                "verdict": verdict, "rule": "IoU and control time both rising with the count holds"}
    return None


def _claim_published_forms(runs_dir: Path, claims_dir: Path, sbs: list[dict]) -> dict | None:
    """The published method forms the shapes: its row, or None without its runs."""
    judged = [(r, r["published"]) for r in sbs if r["published"] and r["gate"]]
    if judged:
        lowest = {r["case"]: min(p["iou"], *(r["spread"].get("published") or [p["iou"]])) for r, p in judged}
        reach = [lowest[r["case"]] >= r["gate"] for r, _ in judged]
        verdict = "holds" if all(reach) else "partly" if any(reach) else "does not hold"
        return {"claim": "the published method (Müller SPH, fitted weights, its forces, at its best member) "
                         "forms the shapes",
                "measured": "; ".join(f"{r['case']}: IoU {_fmt(p['iou'])} (lowest repeat {_fmt(lowest[r['case']])}, "
                                      f"gate {_fmt(r['gate'], '.2f')}, margin {_fmt(lowest[r['case']] - r['gate'], '+.3f')})"
                                      for r, p in judged),
                "verdict": verdict, "rule": "every published row's lowest repeat at its case's IoU gate holds"}
    return None


def _claim_fitted_weights(runs_dir: Path, claims_dir: Path, sbs: list[dict]) -> dict | None:
    """The fit's weights help the control: its row, or None without its runs."""
    fw = [(r, figures(u), r["published"]) for r in sbs
          if r["published"] and (u := _metrics(claims_dir / f"uniform-{ROWS[r['case']][1]}"))]
    if fw:
        better = [_beats(f["iou"], u["iou"], _width(r, "published")) for r, u, f in fw]
        verdict = "holds" if all(better) else "partly" if any(better) else "does not hold"
        return {"claim": "assigning the fit's weights to the skeletal particles (§4.1) helps the control",
                "measured": "; ".join(f"{r['case']}: IoU {_fmt(f['iou'])} fitted vs {_fmt(u['iou'])} uniform "
                                      f"(spread {_fmt(_width(r, 'published'))})" for r, u, f in fw),
                "verdict": verdict, "rule": "fitted IoU above uniform by more than the spread in every case holds"}
    return None


def _claim_skeletal_carries(runs_dir: Path, claims_dir: Path, sbs: list[dict]) -> dict | None:
    """The skeleton and its fit carry the shapes (the suite's skeletal method): its row, or None without
    its runs."""
    skel = [r["skeletal"] for r in sbs if r["skeletal"]]
    if skel:
        ok = [not f["failed"] for f in skel]
        verdict = "holds" if all(ok) else "partly" if any(ok) else "does not hold"
        return {"claim": "the skeleton and its fit alone carry the shapes (the suite's skeletal method: the RBF "
                         "shape force, no target geometry while stepping)",
                "measured": "; ".join(f"{f['case']}: IoU {_fmt(f['iou'])}, worst part {_fmt(f['part_iou_min'])}"
                                      + (f", fails {', '.join(f['failed'])}" if f["failed"] else ", every gate met")
                                      for f in skel),
                "verdict": verdict, "rule": "every skeletal row passing every gate holds, some partly"}
    return None


def _claim_mean_pressure(runs_dir: Path, claims_dir: Path, sbs: list[dict]) -> dict | None:
    """Müller's mean-pressure force: its row, or None without its runs."""
    sym, mean = _metrics(runs_dir / "hydrostatic_column_2d"), _metrics(claims_dir / "mean_pressure-hydrostatic_column_2d")
    if sym and mean:
        tol = (mean["metrics"].get("bottom_pressure_error") or {}).get("tolerance") or {}
        e_mean, e_sym = _one(mean, "bottom_pressure_error"), _one(sym, "bottom_pressure_error")
        ok = e_mean is not None and tol.get("max") is not None and e_mean <= tol["max"]
        return {"claim": "Müller's mean-pressure force (p_i + p_j) / (2 rho_i rho_j) (the paper's SPH) gives the "
                         "pressure gradient",
                "measured": f"hydrostatic_column_2d bottom pressure error {_fmt(e_mean, '.3g')} with it against "
                            f"{_fmt(e_sym, '.3g')} with Monaghan's symmetric form (gate {_fmt(tol.get('max'), '.3g')}); "
                            f"pressure L1 {_fmt(_one(mean, 'pressure_l1'), '.3g')} against "
                            f"{_fmt(_one(sym, 'pressure_l1'), '.3g')}. The column keeps its Wendland C2 kernel, not "
                            "the paper's spiky one; about 0.04 of the ratio p / exact comes from Adami's wall term, "
                            "written for the full-gradient form",
                "verdict": "holds" if ok else "does not hold",
                "rule": "the column's bottom pressure within the case's gate holds"}
    return None


CLAIMS = (_claim_cost, _claim_resources, _claim_contours, _claim_count, _claim_published_forms,  # the table's rows,
          _claim_fitted_weights, _claim_skeletal_carries, _claim_mean_pressure)  # in its order


def claims_table(runs_dir: Path, claims_dir: Path, search_dir: Path | None = None) -> list[dict]:
    """The rows of the claims table (module doc), from the saved runs; a claim whose runs are missing is
    left out."""
    sbs = side_by_side(runs_dir, claims_dir, search_dir)
    rows = (claim(runs_dir, claims_dir, sbs) for claim in CLAIMS)
    return [row for row in rows if row is not None]
