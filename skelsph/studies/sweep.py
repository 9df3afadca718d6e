"""Accuracy-against-cost sweeps: cases x spacings x variants x options, one table and a Pareto plot per case.

Each point is one run of a case with a set of overrides and a variant. Its key is a hash of the
resolved case (``Case.hash``, which covers every override), the variant and the code version (git
commit, plus a hash of uncommitted changes), so a repeated sweep reuses every finished point and an interrupted one resumes where it
stopped: a point's ``result.json`` is written atomically when it ends. A failing point (bad input, a
guard stop, any exception) is recorded with ``status = "failed"`` and its error; the sweep goes on.

The runner is written against ``concurrent.futures.Executor``: a local process pool by default (one
fresh process per point, so its peak memory is the point's own), or a dask.distributed cluster
(``dask://HOST:PORT``, through ``Client.get_executor()``). Each point runs numba with
``threads`` threads (local: cores / processes), so parallel points do not oversubscribe the cores.

Accuracy of a point is summarised as ``worst_ratio``: the largest value / max-tolerance over the
metrics with a max tolerance (<= 1 means every such gate passes); ``passed`` is the case's own verdict.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import os
import sys
import time
import traceback
from concurrent.futures import Executor
from pathlib import Path

from skelsph.schema import CaseError

from variants import parse_spec

from skelsph.output import code_version

from .executor import run_calls


def parse_option(text: str) -> tuple[str, list]:
    """``key=v1,v2,...`` -> (key, [values]) with each value parsed as in ``--set``. Keys joined by
    ``+`` are linked: every one of them takes the same value in a point (e.g. one smoothing kernel for
    the density and every force: ``sph.density_kernel+effects.pressure_monaghan1992.kernel=...``)."""
    from skelsph.case import parse_override

    if "=" not in text:
        raise CaseError("--option", "option", text, "expected KEY=VALUE1,VALUE2,...")
    key, values = text.split("=", 1)
    first = key.split("+")[0]
    return key, [parse_override(f"{first}={v}")[1] for v in _top_level_split(values) if v != ""]


def _top_level_split(text: str) -> list[str]:
    """Split on the commas outside brackets, braces and quotes, so a value may be a TOML inline table or
    array (``fluid.eos={type="tait", sound_speed=20.0},{type="ideal_gas", stiffness=400.0}``)."""
    parts, depth, quote, current = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(current).strip())
            current = []
            continue
        current.append(ch)
    parts.append("".join(current).strip())
    return parts


def parse_variant(spec: str) -> tuple[str, bool]:
    """``numba+fallback`` -> ("numba", True): effects the variant lacks run the reference's
    (the names come from the variant registry, ``variants.variant_specs()``)."""
    try:
        return parse_spec(spec)
    except KeyError as exc:
        raise CaseError("--variants", "variants", spec, str(exc.args[0])) from None


def points(cases: list[str], tier: str | list[str], variants: list[str], options: dict[str, list]) -> list[dict]:
    """Every combination, each with its resolved case hash and key (bad input is refused here).
    ``tier`` may be a list: the sweep then runs every tier (each with its own spacing and tolerances)."""
    from skelsph.case import load_case

    for v in variants:
        parse_variant(v)
    commit = code_version()
    keys = list(options)
    out = []
    tiers = [tier] if isinstance(tier, str) else list(tier)
    for name, tier in itertools.product(cases, tiers):
        for combo in itertools.product(*(options[k] for k in keys)):
            overrides = {sub: v for k, v in zip(keys, combo) for sub in k.split("+")}  # linked keys share v
            case = load_case(name, tier=tier, overrides=overrides)
            source = str(Path(name).resolve()) if Path(name).suffix == ".toml" else name  # a case file, or a name
            for variant in variants:
                key = hashlib.sha256(json.dumps([case.hash, variant, commit]).encode()).hexdigest()[:16]
                out.append({"case": case.name, "source": source, "tier": tier, "variant": variant,
                            "overrides": overrides, "case_hash": case.hash, "commit": commit, "key": key,
                            "scene": scene_of(case), "solver": solver_of(case)})
    return out


def scene_of(case) -> str:
    """The scene a case solves (``[case] scene``, else its name): the points of one scene share a plot."""
    return case["case"].get("scene") or case.name


def solver_of(case) -> str:
    """The case's pressure solver: ``weakly_compressible`` (an equation of state) or ``dfsph``."""
    return (case.data.get("pressure_solver") or {}).get("type", "weakly_compressible")


def _scene(r: dict) -> str:
    return r.get("scene") or r["case"]


def _solver(r: dict) -> str:
    return r.get("solver") or "weakly_compressible"


def run_point(point: dict, out_dir: str) -> dict:
    """Run one point (in a worker process) and write its result.json; never raises."""
    import resource

    from skelsph.case import load_case
    from skelsph.output import write_json
    from skelsph.run import run_case

    where = Path(out_dir) / "points" / point["key"]
    where.mkdir(parents=True, exist_ok=True)
    record = dict(point)
    t0 = time.perf_counter()
    try:
        case = load_case(point.get("source", point["case"]), tier=point["tier"], overrides=point["overrides"])
        variant, fallback = parse_variant(point["variant"])
        r = run_case(case, where / "run", variant=variant, frames=False, progress=False, fallback=fallback,
                     threads=point.get("threads"))
        ratios = {k: x for k, m in r["metrics"].items() if (x := gate_ratio(m)) is not None}
        record.update({"status": "ok", "passed": r["passed"], "wall_seconds": r["wall_seconds"],
                       "particle_steps_per_second": r["particle_steps_per_second"], "n_fluid": r["n_fluid"],
                       "worst_ratio": max(ratios.values()) if ratios else None,
                       "worst_metric": max(ratios, key=ratios.get) if ratios else None,
                       "skeletal_particles": (r.get("effects_info", {}).get("skeletal_control") or {}).get(
                           "control_particles"),  # the moving skeletal particles of a control case
                       "metrics": {k: m["value"] for k, m in r["metrics"].items()}})
    except BaseException as exc:  # a failing point is data, not the end of the sweep
        record.update({"status": "failed", "passed": False, "wall_seconds": time.perf_counter() - t0,
                       "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=3)})
        if isinstance(exc, KeyboardInterrupt):
            raise
    record["peak_memory_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    write_json(where / "result.json", record)
    return record


def run_sweep(pts: list[dict], out: str | Path, executor: Executor | None, threads: int | None = None,
              force: bool = False) -> list[dict]:
    """Run the points not yet done (reusing finished result.json files; ``force``: rerun every point) and
    write sweep.csv/json.
    ``threads``: numba threads per point (recorded; not part of the key). ``executor`` None: run
    nothing, tabulate the finished points and mark the others ``status = "not run"``."""
    out = Path(out)
    pts = [{**p, "threads": threads} for p in pts]
    out.mkdir(parents=True, exist_ok=True)
    results, todo = {}, []
    for p in pts:
        done = out / "points" / p["key"] / "result.json"
        if done.exists() and not force:
            results[p["key"]] = {**json.loads(done.read_text()), "cached": True}
        else:
            todo.append(p)
    print(f"sweep: {len(pts)} points, {len(results)} cached, {len(todo) if executor else 0} to run", file=sys.stderr)
    if executor is None:
        for p in todo:
            results[p["key"]] = {**p, "status": "not run", "passed": False, "wall_seconds": None, "cached": False}
        todo = []
    finished = [0]

    def done(k, res):
        p = todo[k]
        if isinstance(res, BaseException):  # the worker itself died
            results[p["key"]] = {**p, "status": "failed", "passed": False, "error": f"{type(res).__name__}: {res}",
                                 "cached": False}
        else:
            results[p["key"]] = {**res, "cached": False}
        r = results[p["key"]]
        finished[0] += 1
        print(f"  [{finished[0]}/{len(todo)}] {r['case']} {r['variant']} {r['overrides']}: {r['status']}"
              f"{'' if r['status'] == 'ok' else ' (' + r.get('error', '') + ')'}", file=sys.stderr)

    from skelsph import skeleton_cache

    skeleton_cache.share_in(out / "skeleton_cache")  # points that differ only in gains share one fit per keyframe
    run_calls(run_point, [(p, str(out)) for p in todo], on_done=done, catch=True, pool=executor)
    ordered = [results[p["key"]] for p in pts]
    write_table(ordered, out)
    return ordered


def collect(out: str | Path, cases: list[str] | None = None) -> list[dict]:
    """Every finished point saved under ``out/points`` (whatever code version it ran at; each records
    its commit), optionally only those of ``cases``, in a stable order; writes sweep.csv/json."""
    out = Path(out)
    results = [json.loads(f.read_text()) for f in sorted((out / "points").glob("*/result.json"))]
    results = [r for r in results if cases is None or r["case"] in cases]
    results.sort(key=lambda r: (r["case"], r["tier"], r["variant"], json.dumps(r["overrides"], sort_keys=True)))
    write_table(results, out)
    return results


COLUMNS = ("case", "scene", "solver", "tier", "variant", "options", "threads", "status", "passed", "worst_ratio", "wall_seconds",
           "particle_steps_per_second", "n_fluid", "skeletal_particles", "peak_memory_bytes", "key", "error")


def write_table(results: list[dict], out: Path) -> None:
    from skelsph.output import write_json

    write_json(out / "sweep.json", {"points": results})
    tmp = out / "sweep.csv.tmp"
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        metric_names = sorted({m for r in results for m in r.get("metrics", {})})
        w.writerow(list(COLUMNS) + metric_names)
        for r in results:
            row = [json.dumps(r["overrides"], sort_keys=True) if c == "options" else r.get(c, "") for c in COLUMNS]
            w.writerow(row + [r.get("metrics", {}).get(m, "") for m in metric_names])
    os.replace(tmp, out / "sweep.csv")


def gate_ratio(metric: dict) -> float | None:
    """How a metric stands against its gate as one number, > 1 outside it: value / max for a maximum,
    min / value for a minimum (an IoU below its minimum is failing, not the best point); the larger
    with both. None for gates at 0 (exact counts: no ratio) and ungated metrics."""
    tol, v = metric.get("tolerance"), metric.get("value")
    if not tol or v is None:
        return None
    out = []
    if tol.get("max"):
        out.append(v / tol["max"])
    if tol.get("min"):
        out.append(tol["min"] / v if v > 0 else float("inf"))
    return max(out) if out else None


def pareto(results: list[dict]) -> list[bool]:
    """Non-dominated points of (wall_seconds, worst_ratio), both smaller-better; only points that pass
    every gate can be on the front."""
    ok = [r["status"] == "ok" and bool(r.get("passed")) and r.get("worst_ratio") is not None
          and r.get("wall_seconds") is not None for r in results]
    flags = []
    for a, ra in zip(ok, results):
        if not a:
            flags.append(False)
            continue
        dominated = any(b and rb is not ra and rb["wall_seconds"] <= ra["wall_seconds"]
                        and rb["worst_ratio"] <= ra["worst_ratio"]
                        and (rb["wall_seconds"] < ra["wall_seconds"] or rb["worst_ratio"] < ra["worst_ratio"])
                        for b, rb in zip(ok, results))
        flags.append(not dominated)
    return flags


def cheapest_passing(results: list[dict]) -> dict[tuple[str, str], dict | None]:
    """Per (case, tier), the passing point with the smallest wall time (None where none passes)."""
    out = {}
    for r in results:
        key = (r["case"], r["tier"])
        best = out.get(key)
        if r["status"] == "ok" and r["passed"] and (best is None or r["wall_seconds"] < best["wall_seconds"]):
            out[key] = r
        out.setdefault(key, None)
    return out


def _label(overrides: dict) -> str:
    """Short point label: the last part of each key; linked keys (same value in a row) shown once."""
    parts, last = [], object()
    for k, v in overrides.items():
        if v != last:  # a table (an EOS) by its type
            parts.append(f"{k.split('.')[-1]}={v.get('type', v) if isinstance(v, dict) else v}")
        last = v
    return ", ".join(parts)


def _label_125(value, _pos):
    import math

    if value <= 0:
        return ""
    mantissa = round(value / 10 ** math.floor(math.log10(value) + 1e-12), 6)
    return f"{value:g}" if mantissa in (1.0, 2.0, 5.0) else ""


def plain_formatter():
    import matplotlib.ticker

    return matplotlib.ticker.FuncFormatter(_label_125)


SOLVER_MARKERS = {"weakly_compressible": "o", "dfsph": "s"}  # circle: an equation of state; square: DFSPH


def pareto_figures(results: list[dict], out: Path) -> list[Path]:
    """Per (scene, tier): worst metric / tolerance against wall time, log axes with matplotlib's own
    formatters; points numbered, the numbers explained in pareto_SCENE_TIER.csv (case, solver, options,
    variant, verdict); passing non-dominated points in red, other passing points grey, failing points
    black; the marker says the pressure solver (circle: weakly compressible, square: DFSPH), so the cases
    of one scene run by either solver (same gates) sit on one accuracy-cost plane."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for scene, tier in sorted({(_scene(r), r["tier"]) for r in results}):
        rs = [r for r in results if _scene(r) == scene and r["tier"] == tier]
        front = pareto(rs)
        solvers = sorted({_solver(r) for r in rs})
        fig, ax = plt.subplots(figsize=(6.4, 4.6))
        rows = []
        for r, f in zip(rs, front):
            if r["status"] != "ok" or r.get("worst_ratio") is None or r.get("wall_seconds") is None:
                continue
            n = len(rows) + 1
            marker = SOLVER_MARKERS.get(_solver(r), "D")
            if f:
                style = dict(marker=marker, color="tab:red", ms=8, ls="none")
            elif r.get("passed"):
                style = dict(marker=marker, color="0.55", ms=6, ls="none")
            else:  # failing: an open black marker (a cross for the weakly compressible solver, as before)
                style = (dict(marker="x", color="k", ms=7, ls="none") if marker == "o"
                         else dict(marker=marker, mfc="none", mec="k", ms=7, ls="none"))
            ax.plot(r["wall_seconds"], r["worst_ratio"], **style)
            ax.annotate(str(n), (r["wall_seconds"], r["worst_ratio"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
            rows.append({"point": n, "case": r["case"], "solver": _solver(r), "variant": r["variant"],
                         "options": _label(r["overrides"]), "passed": r.get("passed"),
                         "non_dominated": f, "worst_ratio": r["worst_ratio"], "wall_seconds": r["wall_seconds"]})
        ax.axhline(1.0, color="k", ls=":", lw=1, label="every gate at its tolerance")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("worst metric / tolerance (> 1: outside a gate)")
        ax.plot([], [], "o", color="tab:red", label="passes, non-dominated")
        ax.plot([], [], "o", color="0.55", label="passes, dominated")
        ax.plot([], [], "x", color="k", label="fails a gate")
        if len(solvers) > 1 or solvers != ["weakly_compressible"]:
            for name in solvers:
                ax.plot([], [], SOLVER_MARKERS.get(name, "D"), mfc="none", mec="k", label=f"solver: {name}")
        n_failed = sum(r["status"] != "ok" for r in rs)
        ax.set_title(f"{scene} ({tier} tier): accuracy against cost" + (f" ({n_failed} points did not run)" if n_failed else ""),
                     fontsize=10)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out / f"pareto_{scene}_{tier}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        with open(out / f"pareto_{scene}_{tier}.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["point"])
            w.writeheader()
            w.writerows(rows)
        paths.append(path)
    return paths
