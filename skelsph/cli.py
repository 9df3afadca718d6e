"""Command line: ``skelsph run | validate | converge | sweep | cases | report``.

Exit status: 0 passed, 1 a metric failed, 2 bad input (one line ``error: FILE: key 'K' = VALUE: reason``,
no traceback, nothing written), 3 the run went wrong (the guard's one line naming step, time, quantity
and particle; failure.json and last_good_state.npz in the run directory), 130 interrupted (a checkpoint
was written: ``skelsph run --resume DIR`` continues).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from skelsph.guard import SimulationError
from skelsph.schema import CaseError
from variants import VARIANTS


def _overrides(pairs: list[str]) -> dict:
    from skelsph.case import parse_override

    return dict(parse_override(p) for p in pairs or [])


def cmd_cases(args) -> int:
    from skelsph.case import available_cases, load_case, read_case_tables

    rows = []
    for path in available_cases():
        raw = read_case_tables(path)
        c = raw.get("case", {})
        needs = ",".join(case_extras(load_case(path, tier=None))) or "-"  # beyond the core install
        rows.append((c.get("group", "canonical"), path.stem, f"{c.get('dimension', '?')}D",
                     ",".join(sorted(raw.get("tiers", {}))) or "-", needs, c.get("description", "")))
    print(f"{'case':28s} {'dim':4s} {'tiers':18s} {'needs':20s} description")
    for group in sorted({r[0] for r in rows}):
        print(f"\n[{group}]")
        for _, name, dim, tiers, needs, description in sorted(r for r in rows if r[0] == group):
            print(f"{name:28s} {dim:4s} {tiers:18s} {needs:20s} {description}")
    print(f"\n{len(rows)} cases; run one with `skelsph run CASE --tier coarse`")
    return 0


def cmd_show(args) -> int:
    """The resolved case (tier and --set applied) on stdout, a case file that loads; its gates, its particle
    count and an estimated cost on stderr."""
    import math

    import tomli_w

    from skelsph.build import check_memory, estimated_bytes
    from skelsph.case import load_case
    from skelsph.run import toml_ready

    case = load_case(args.case, tier=args.tier, overrides=_overrides(args.set))
    data = toml_ready(case.data)
    if args.as_name:  # a new case: its name is its file's stem
        data["case"]["name"] = args.as_name
        print(f"# {args.as_name}: resolved from {case.name} ({case.file}), tier {args.tier}")
    else:
        print(f"# {case.name} ({case.file}), tier {args.tier}, hash {case.hash[:16]}")
    print(tomli_w.dumps(data))

    def say(*a):
        print(*a, file=sys.stderr)

    v = case["validation"]
    say(f"needs: {', '.join(case_extras(case)) or 'the core install only'} (pip install 'skelsph[EXTRA]')")
    say("gates:" if v and v.get("tolerances") else "gates: none")
    for metric, tol in ((v or {}).get("tolerances") or {}).items():
        bounds = " and ".join(f"{k} {tol[k]:g}" for k in ("min", "max") if tol.get(k) is not None)
        say(f"  {metric:28s} {bounds}{'   (invariant)' if tol.get('invariant') else ''}")
    from skelsph.build import memory_limit_bytes

    dx, dim = case.spacing, case.dim
    n = check_memory(case, refuse=False)  # show estimates a case this machine cannot run, and says so
    n_fluid = len(case["fluid_points"]) + sum(
        math.prod(max(round((u - lo) / dx), 0) for lo, u in zip(b["lower"], b["upper"])) for b in case["fluid_blocks"])
    t = case["time"]
    eos = case["fluid"]["eos"]
    c = math.sqrt(eos["stiffness"]) if "stiffness" in eos else eos.get("sound_speed")
    if t["step"] == "fixed":
        dt, how = t["dt"], "fixed step"
    elif c:
        dt, how = t["cfl_number"] * 0.5 * case["sph"]["support_factor"] * dx / c, "acoustic CFL at rest (an upper bound)"
    else:
        dt, how = None, ""
    say(f"particles: about {n_fluid} fluid, {n} in all (fluid blocks and points: cases placed by the control "
          f"fit count theirs at build); memory about {estimated_bytes(n, dim, case['sph']['support_factor']) / 2**20:.0f} MiB")
    if estimated_bytes(n, dim, case["sph"]["support_factor"]) > memory_limit_bytes():
        say(f"memory: more than this machine's limit ({memory_limit_bytes() / 2**30:.3g} GiB): `skelsph run` refuses "
            "it here (SKELSPH_MEMORY_LIMIT changes the limit)")
    if dt:
        steps = t["end"] / dt
        at_least = "" if t["step"] == "fixed" else "at least "
        say(f"cost: end {t['end']:g} s, dt about {dt:.3g} s ({how}): {at_least}about {steps:.3g} steps, "
              f"{steps * n:.3g} particle-steps (numba: ~2e6 fluid-particle-steps/s on one core, see `skelsph throughput`)")
    return 0


def cmd_run(args) -> int:
    from skelsph.case import load_case
    from skelsph.run import resume_run, run_case

    if args.resume:
        if args.case or args.set:
            raise CaseError("--resume", "case", args.case or args.set, "--resume takes the run directory only")
        out = Path(args.resume)
        result = resume_run(out, frames=not args.no_frames)
    else:
        if not args.case:
            raise CaseError("skelsph run", "case", None, "name a case (see `skelsph cases`) or give --resume DIR")
        case = load_case(args.case, tier=args.tier, overrides=_overrides(args.set))
        check_extras([case], args.variant)
        out = Path(args.out or f"runs/{case.name}-{args.tier}")
        result = run_case(case, out, variant=args.variant, frames=not args.no_frames, max_steps=args.max_steps,
                          threads=args.threads,
                          fallback=args.fallback)
    if not result.get("complete", True):
        print(f"stopped after {result['n_steps']} steps at t = {result['time']:.6g} s (--max-steps); results in {out}")
        return 0
    _print_table([result])
    print(f"results in {out}")
    return 0 if result["passed"] else 1


def _print_table(results: list[dict]) -> None:
    rows = [("case", "metric", "value", "tolerance", "pass", "margin")]
    for r in results:
        for name, m in r["metrics"].items():
            tol = m["tolerance"]
            if tol is None:
                tol_s = "-"
            else:
                parts = []
                if tol.get("min") is not None:
                    parts.append(f">= {tol['min']:.4g}")
                if tol.get("max") is not None:
                    parts.append(f"<= {tol['max']:.4g}")
                tol_s = ", ".join(parts)
            v = m["value"]
            v_s = "-" if v is None else f"{v:.4g}"
            ok = {True: "PASS", False: "FAIL", None: "info"}[m["passed"]]
            if tol is not None and tol.get("invariant"):
                ok += " (invariant)"
            mg = m.get("margin")
            rows.append((r["case"], name, v_s, tol_s, ok, "-" if mg is None else f"{100 * mg:+.1f} %"))
        rows.append((r["case"], "(wall time, s)", f"{r['wall_seconds']:.1f}", "-", "info", "-"))
        if r.get("setup_seconds"):
            rows.append((r["case"], "(set-up, s)", ", ".join(f"{k} {v:.1f}" for k, v in r["setup_seconds"].items()),
                         "-", "info", "-"))
        rows.append((r["case"], "(verdict)", r.get("verdict", "-"), "-", "info", "-"))
    widths = [max(len(row[k]) for row in rows) for k in range(6)]
    for row in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths)))


def cmd_validate(args) -> int:
    out = Path(args.out or f"runs/validate-{args.tier}")
    from skelsph.studies.validate import validate

    results = validate(args.cases, args.tier, out, _overrides(args.set), frames=not args.no_frames, jobs=args.jobs,
                       variant=args.variant)
    _print_table(results)
    print(f"validation written to {out / 'validation.json'}")
    return 0 if all(r["passed"] for r in results) else 1


def cmd_converge(args) -> int:
    from skelsph.studies.convergence import print_convergence, run_convergence

    out = Path(args.out or f"runs/converge-{Path(args.case).stem}")
    summary = run_convergence(args.case, out, _overrides(args.set), jobs=args.jobs, variant=args.variant)
    print_convergence(summary)
    print(f"convergence written to {out / 'convergence.json'} and {summary['figure']}")
    return 0 if summary["passed"] else 1


def cmd_history(args) -> int:
    import json

    from skelsph.studies import history

    hdir = Path(args.dir) if args.dir else history.default_dir()
    for f in args.record or []:
        path = Path(f)
        if not path.is_file():
            print(f"error: {path}: no such summary (a report's summary.json or a validate run's validation.json)",
                  file=sys.stderr)
            return 2
        try:
            summary = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            print(f"error: {path}: not JSON ({exc})", file=sys.stderr)
            return 2
        print(f"recorded {path} into {history.record(history.entry_from_summary(summary), hdir)}")
    if args.run:
        if not args.cases:
            print("error: --run needs --cases (the cases each commit runs)", file=sys.stderr)
            return 2
        try:
            history.run_commits(args.run, args.cases, hdir, tier=args.tier, variant=args.variant)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    page = history.history_page(hdir, Path(args.out) if args.out else None)
    print(f"history: {len(history.load(hdir))} records; {page}")
    return 0


def cmd_sweep(args) -> int:
    from skelsph.studies.executor import executor
    from skelsph.studies.sweep import cheapest_passing, pareto_figures, parse_option, points, run_sweep

    options = dict(parse_option(o) for o in args.option or [])
    variants = [v for v in args.variants.split(",") if v]
    pts = points(args.cases, [t for t in args.tier.split(",") if t], variants, options)  # every point's case is checked first
    out = Path(args.out)
    import os

    if args.tabulate:
        from skelsph.studies.sweep import collect

        results = collect(out, args.cases)
        for (case, tier), best in cheapest_passing(results).items():
            print(f"cheapest passing {case} ({tier}): " + ("none" if best is None else
                  f"{best['variant']} {json.dumps(best['overrides'])} ({best['wall_seconds']:.1f} s)"))
        pareto_figures(results, out)
        print(f"sweep table (finished points only) written to {out / 'sweep.csv'}")
        return 0
    jobs = args.jobs or os.cpu_count() or 1
    threads = args.threads or (max(1, (os.cpu_count() or 1) // jobs) if args.executor == "local" else 1)
    with executor(args.executor, jobs, fresh_workers=True) as pool:
        results = run_sweep(pts, out, pool, threads=threads, force=args.force)
    figures = pareto_figures(results, out)
    print(f"{'case':24s} {'variant':10s} {'status':7s} {'pass':5s} {'worst/tol':>9s} {'wall s':>8s}  worst metric; options")
    for r in results:
        ratio = "-" if r.get("worst_ratio") is None else f"{r['worst_ratio']:.3g}"
        wall = "-" if r.get("wall_seconds") is None else f"{r['wall_seconds']:.1f}"
        why = r.get("worst_metric") or r.get("error", "")
        print(f"{r['case']:24s} {r['variant']:10s} {r['status']:7s} {str(r['passed']):5s} {ratio:>9s} {wall:>8s}  "
              f"{why}; {json.dumps(r['overrides'])}")
    for (case, tier), best in cheapest_passing(results).items():
        print(f"cheapest passing {case} ({tier}): " + ("none" if best is None else
              f"{best['variant']} {json.dumps(best['overrides'])} ({best['wall_seconds']:.1f} s)"))
    print(f"sweep written to {out / 'sweep.csv'}, {out / 'sweep.json'} and {len(figures)} Pareto figure(s)")
    if not any(r["passed"] for r in results):
        print("no point passed its gates", file=sys.stderr)
        return 1
    return 0 if all(r["status"] == "ok" for r in results) else 1


def cmd_report(args) -> int:
    if not args.from_results:  # every case the page runs, and the page's own libraries, before any work
        from skelsph.case import available_cases, load_case

        names = args.cases or [p.stem for p in available_cases()]
        check_extras([load_case(n, tier=None) for n in names], page=True)
    from skelsph.report.page import run_report

    if args.from_results:
        runs = Path(args.from_results)
        if not runs.is_dir() or not any((d / "metrics.json").exists() for d in runs.iterdir() if d.is_dir()):
            what = "does not exist" if not runs.exists() else "holds no run directory (a folder with metrics.json)"
            raise CaseError("skelsph report", "--from-results", str(runs), f"{what}: nothing to draw, nothing written")

    if args.convergence and not args.from_results:
        from skelsph.case import load_case
        from skelsph.studies.convergence import print_convergence, run_convergence

        for name in args.cases or ["hydrostatic_column_2d", "hydrostatic_column_3d", "dam_break_2d", "poiseuille_2d",
                                   "couette_2d", "diffusion_2d", "taylor_green_2d"]:
            if load_case(name, tier=None)["convergence"] is not None:
                print_convergence(run_convergence(name, Path(args.out) / "runs" / f"converge-{name}", jobs=args.jobs))
    sweeps = [Path(d) for d in args.sweeps] if args.sweeps else None
    from skelsph.studies.history import default_dir

    # a build of the whole suite is recorded in the history (a partial one only when --history names a folder)
    whole = not args.cases and not args.from_results
    history = None if args.no_history else (Path(args.history) if args.history else default_dir() if whole else None)
    return run_report(args.tier, Path(args.out), cases=args.cases or None, jobs=args.jobs,
                      from_results=Path(args.from_results) if args.from_results else None,
                      compare=Path(args.compare) if args.compare else None, sweeps=sweeps,
                      perf=not args.no_perf, movies=not args.no_movies, history=history)


def cmd_faults(args) -> int:
    from skelsph.studies.faults import run_faults

    out = Path(args.out)
    table = run_faults(out, jobs=args.jobs, variant=args.variant)
    print(f"{'fault':32s} {'case':22s} {'expected':10s} {'caught by'}")
    for r in table["faults"]:
        print(f"{r['fault']:32s} {r['case']:22s} {r['expected']:10s} {', '.join(r['failed_metrics']) or 'not caught'}")
    print(f"fault table written to {out / 'faults.json'}")
    return 0 if table["all_expected_caught"] else 1


def cmd_throughput(args) -> int:
    from skelsph.output import write_json
    from skelsph.report.page import scaling_figure
    from skelsph.studies.throughput import FULL_SIZES, PERF_SIZES, measure_throughput

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    perf = measure_throughput(FULL_SIZES if args.full else PERF_SIZES, steps=args.steps)
    write_json(out / "throughput.json", perf)
    scaling_figure(perf, out)
    print(f"from the column in motion (T = t sqrt(2g/a) = {perf['T_start']:g}); rebuilds: Verlet list builds per timed step")
    print(f"{'size':8s} {'n_fluid':>8s} {'impl':10s} {'thr':>3s} {'step s':>9s} {'fps/s':>9s} {'x ref':>6s} {'rebuilds':>8s}")
    for r in perf["rows"]:
        print(f"{r['label']:8s} {r['n_fluid']:8d} {r['implementation']:10s} {r['threads']:3d} {r['step_seconds']:9.4f} "
              f"{r['fluid_particle_steps_per_second']:9.3g} {r['speedup_vs_reference']:6.2f} {r['list_rebuilds_per_step']:8.2f}")
    print(f"throughput written to {out / 'throughput.json'} and {out / 'scaling.png'}")
    return 0


def cmd_search(args) -> int:
    """The fair search of each control method (skelsph.studies.search), then the repeats of the best members."""
    from skelsph.studies import search as S

    from skelsph.studies.claims import method_rows

    cases = args.cases or list(S.ROWS)
    for name in cases:
        if name not in S.ROWS:
            raise CaseError("search", "case", name, f"not a figure case (known: {', '.join(S.ROWS)})")
    for name in cases:
        for method in (args.methods.split(",") if args.methods else []):
            if method not in S.METHODS:
                raise CaseError("search", "--methods", method, f"expected {', '.join(S.METHODS)}")
            r = S.search(name, method, tier=args.tier, out=args.out, jobs=args.jobs)
            b = r["best"]
            print(f"{name:20s} {method:10s} {r['evaluations']:3d} evaluations  best score {b['score']:.4f}  "
                  f"IoU {b['metrics'].get('iou')}  {b['overrides']}")
        if args.repeats:
            S.repeats(name, method_rows(name, args.tier), tier=args.tier, out=args.out, jobs=args.jobs)
        if args.confirm:
            S.confirm(name, method_rows(name, args.confirm), tier=args.confirm, out=args.out, jobs=args.jobs)
    return 0


# optional dependencies: the module a command imported, the extra of pyproject.toml that brings it, and why
EXTRAS = {
    "numba": ("numba", "the compiled variants (--variant numba...)"),
    "llvmlite": ("numba", "the compiled variants (--variant numba...)"),
    "pyvista": ("viz", "frames (.vtp), mesh targets and renders; or run with --no-frames"),
    "vtk": ("viz", "frames (.vtp), mesh targets and renders; or run with --no-frames"),
    "imageio": ("viz", "the report's movies"),
    "imageio_ffmpeg": ("viz", "the report's movies"),
    "matplotlib": ("viz", "figures, and the letters target (its font outlines)"),
    "jinja2": ("report", "the report page"),
    "pde": ("eulerian", "the py-pde grid solutions (eulerian cases, convergence studies)"),
    "cvxpy": ("crosscheck", "the cvxpy cross-check of every RBF fit (control cases)"),
    "clarabel": ("crosscheck", "the cvxpy cross-check of every RBF fit (control cases)"),
    "dask": ("dask", "the dask executor (--executor dask://...)"),
    "distributed": ("dask", "the dask executor (--executor dask://...)"),
}


def missing_extra(module: str) -> str | None:
    """One line naming the extra to install for a missing optional module, or None (not an optional one)."""
    top = module.split(".")[0]
    if top not in EXTRAS:
        return None
    extra, what = EXTRAS[top]
    package = {"pde": "py-pde", "imageio_ffmpeg": "imageio-ffmpeg"}.get(top, top)
    return f"{package} is not installed; it is needed for {what}: pip install 'skelsph[{extra}]' (or skelsph[all])"


def _installed(module: str) -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def case_modules(case) -> set[str]:
    """The optional modules a run of ``case`` imports (its control's fit check and targets, its validator's
    companions), beyond the core."""
    from skelsph.validators import resolve_validator

    needed = set()
    if case.effect("skeletal_control") is not None:
        needed.add("cvxpy")  # every RBF fit is cross-checked
        for k in case.effect("skeletal_control")["keyframes"]:
            needed |= {"letters": {"matplotlib"}, "mesh": {"pyvista"}}.get(k["target"]["type"], set())
    validation = case["validation"]
    if validation:
        needed |= set(getattr(resolve_validator(validation["type"], case.file), "requires", ()))
    return needed


def case_extras(case) -> list[str]:
    """The extras (pyproject's optional-dependencies) that bring what ``case`` needs."""
    return sorted({EXTRAS[m][0] for m in case_modules(case)})


def check_extras(cases=(), variant: str = "reference", page: bool = False) -> None:
    """Refuse, before any work, a command whose cases or options need optional modules that are missing:
    one line naming every missing one and the extras that bring them (exit 2, nothing written)."""
    needed = {"numba"} if variant != "reference" else set()
    if page:
        needed |= {"numba", "jinja2", "matplotlib"}
    for case in cases:
        needed |= case_modules(case)
    missing = sorted(m for m in needed if not _installed(m))
    if missing:
        extras = sorted({EXTRAS[m][0] for m in missing})
        names = ", ".join(f"{ {'pde': 'py-pde'}.get(m, m)} ({EXTRAS[m][1]})" for m in missing)
        raise CaseError("the command", "extras", ", ".join(missing),
                        f"not installed: {names}: pip install 'skelsph[{','.join(extras)}]' (or skelsph[all])")


def _tiers() -> str:
    """The tiers the built-in cases define, for the help."""
    from skelsph.case import available_cases, read_toml

    names = sorted({t for p in available_cases() for t in (read_toml(p).get("tiers") or {})})
    return ", ".join(names) or "coarse"


TIER_HELP = (f"one of {_tiers()} (the built-in cases' tiers; a case file may define others, and one without "
             "[tiers] runs at any) (default: coarse)")


def _add_run(sub) -> None:
    p = sub.add_parser("run", help="run one case and write its results directory")
    p.add_argument("case", nargs="?", help="case name (see `skelsph cases`) or path to a .toml file")
    p.add_argument("--tier", default="coarse", help=TIER_HELP)
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a case key (repeatable)")
    p.add_argument("--out", help="results directory (default runs/CASE-TIER)")
    p.add_argument("--variant", default="reference", choices=tuple(VARIANTS),
                   help="which implementation runs the physics (default: reference)")
    p.add_argument("--fallback", action="store_true",
                   help="let the reference run the effects the variant lacks (recorded in metrics.json)")
    p.add_argument("--threads", type=int, help="threads of a compiled variant (default: 1 below 5000 fluid "
                   "particles, every core above; recorded in metrics.json)")
    p.add_argument("--no-frames", action="store_true", help="write no .vtp frames")
    p.add_argument("--resume", metavar="DIR", help="continue the interrupted run in DIR from its last checkpoint")
    p.add_argument("--max-steps", type=int, metavar="N", help="stop after N steps (a smoke run; no metrics)")
    p.set_defaults(func=cmd_run)


def _add_validate(sub) -> None:
    p = sub.add_parser("validate", help="run cases, print the metric table, exit 1 on any failure")
    p.add_argument("cases", nargs="*")
    p.add_argument("--tier", default="coarse", help=TIER_HELP)
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--out")
    p.add_argument("--no-frames", action="store_true")
    p.add_argument("--jobs", type=int, help="processes (default: one per core)")
    p.add_argument("--variant", default="reference", choices=tuple(VARIANTS),
                   help="implementation of every run (a compiled one with the reference's code where it has no twin)")
    p.set_defaults(func=cmd_validate)


def _add_show(sub) -> None:
    p = sub.add_parser("show", help="the resolved case, its gates, particle count and an estimated cost")
    p.add_argument("case")
    p.add_argument("--tier", default="coarse", help=TIER_HELP)
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--as", dest="as_name", metavar="NAME",
                   help="name the printed case NAME (to save as NAME.toml: a case's name is its file's stem)")
    p.set_defaults(func=cmd_show)


def _add_converge(sub) -> None:
    p = sub.add_parser("converge", help="run a case's [convergence] study: errors and orders, SPH and py-pde")
    p.add_argument("case")
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--out", help="results directory (default runs/converge-CASE)")
    p.add_argument("--jobs", type=int, help="processes (default: one per core)")
    p.add_argument("--variant", default="numba", choices=tuple(VARIANTS), help="implementation of every run (default numba)")
    p.set_defaults(func=cmd_converge)


def _add_sweep(sub) -> None:
    p = sub.add_parser("sweep", help="accuracy against cost: cases x options x variants, table and Pareto plots")
    p.add_argument("cases", nargs="+")
    p.add_argument("--tier", default="coarse", help="a tier or comma-separated tiers: " + TIER_HELP)
    p.add_argument("--option", action="append", metavar="KEY=V1,V2", help="an override and its values (repeatable)")
    p.add_argument("--variants", default="reference", help="comma-separated: reference,numba,numba+fallback")
    p.add_argument("--executor", default="local", help="local (process pool) or dask://HOST:PORT")
    p.add_argument("--jobs", type=int, help="local processes (default: one per core)")
    p.add_argument("--threads", type=int, help="numba threads per point (default: cores / jobs; dask: 1)")
    p.add_argument("--out", default="runs/sweep")
    p.add_argument("--tabulate", action="store_true", help="run nothing: table and figures of every finished point saved in --out (any code version)")
    p.add_argument("--force", action="store_true", help="rerun every point, also those with a saved result")
    p.set_defaults(func=cmd_sweep)


def _add_search(sub) -> None:
    p = sub.add_parser("search", help="the fair search of the control methods' free parameters (equal budgets)")
    p.add_argument("cases", nargs="*", help="figure cases (default: all five)")
    p.add_argument("--methods", default="published,skeletal",
                   help="comma-separated: published,skeletal (empty: no search, only --repeats / --confirm)")
    p.add_argument("--tier", default="coarse", help=TIER_HELP)
    p.add_argument("--out", default="reports/sweeps/search")
    p.add_argument("--jobs", type=int, help="processes (default: one per core)")
    p.add_argument("--repeats", action="store_true", help="then run every method's best member with jittered seeds")
    p.add_argument("--confirm", metavar="TIER", help="then run every method's best member once at TIER (e.g. fine)")
    p.set_defaults(func=cmd_search)


def _add_cases(sub) -> None:
    p = sub.add_parser("cases", help="list the cases")
    p.set_defaults(func=cmd_cases)


def _add_history(sub) -> None:
    p = sub.add_parser("history", help="accuracy and speed across commits: record builds, run old commits, write history.html")
    p.add_argument("--dir", help="the history folder (default reports/history; history.jsonl in it)")
    p.add_argument("--record", nargs="+", metavar="SUMMARY", help="add a report's summary.json or a validate run's validation.json")
    p.add_argument("--run", nargs="+", metavar="COMMIT", help="run --cases at each commit with its own code (git worktrees)")
    p.add_argument("--cases", nargs="+", help="the cases --run runs")
    p.add_argument("--tier", default="coarse", help=TIER_HELP)
    p.add_argument("--variant", default="numba", choices=tuple(VARIANTS), help="the implementation --run uses")
    p.add_argument("--out", help="where history.html goes (default: the history folder)")
    p.set_defaults(func=cmd_history)


def _add_report(sub) -> None:
    p = sub.add_parser("report", help="run every case and write the HTML report (reports/latest/index.html)")
    p.add_argument("cases", nargs="*", help="cases to run (default: every case with a validation table)")
    p.add_argument("--tier", default="coarse", help=TIER_HELP)
    p.add_argument("--out", default="reports/latest")
    p.add_argument("--from-results", help="rebuild figures from saved run directories, without simulating")
    p.add_argument("--convergence", action="store_true",
                   help="also run every [convergence] study (skelsph converge) and draw its figure")
    p.add_argument("--jobs", type=int, help="processes (default: one per core)")
    p.add_argument("--compare", metavar="SUMMARY", help="summary.json of the report to compare with "
                   "(default: the one already in --out, from the previous build)")
    p.add_argument("--sweeps", nargs="*", metavar="DIR", help="sweep result folders to draw (default: reports/sweeps/*)")
    p.add_argument("--no-perf", action="store_true", help="skip the quick throughput measurement")
    p.add_argument("--no-movies", action="store_true", help="frame strips only, no MP4")
    p.add_argument("--history", metavar="DIR", help="history folder this build is recorded in (default reports/history)")
    p.add_argument("--no-history", action="store_true", help="do not record this build in the history")
    p.set_defaults(func=cmd_report)


def _add_faults(sub) -> None:
    p = sub.add_parser("faults", help="inject plausible bugs (as case overrides) and show which metric catches each")
    p.add_argument("--out", default="runs/faults")
    p.add_argument("--jobs", type=int, help="processes (default: one per core)")
    p.add_argument("--variant", default="numba", choices=tuple(VARIANTS))
    p.set_defaults(func=cmd_faults)


def _add_throughput(sub) -> None:
    p = sub.add_parser("throughput", help="step time of reference and numba on the dam break at several sizes, and the scaling figure")
    p.add_argument("--full", action="store_true", help="up to 2D 100k and 3D 50k fluid particles (minutes)")
    p.add_argument("--steps", type=int, default=30, help="timed steps per point, from the column in motion (their mean)")
    p.add_argument("--out", default="runs/throughput")
    p.set_defaults(func=cmd_throughput)


def build_parser() -> argparse.ArgumentParser:
    """The command line: one subcommand per job (docs/cli.md is generated from it)."""
    from skelsph import __version__

    parser = argparse.ArgumentParser(prog="skelsph", description="controllable SPH: reference, validation, reports")
    parser.add_argument("--version", action="version", version=f"skelsph {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_run(sub)
    _add_validate(sub)
    _add_show(sub)
    _add_converge(sub)
    _add_sweep(sub)
    _add_search(sub)
    _add_cases(sub)
    _add_history(sub)
    _add_report(sub)
    _add_faults(sub)
    _add_throughput(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ModuleNotFoundError as exc:
        line = missing_extra(exc.name or "")
        if line is None:
            raise
        print(f"error: {line}", file=sys.stderr)
        return 2
    except CaseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"error: the run went wrong: {exc} (last good state and failure.json in the run directory)",
              file=sys.stderr)
        return 3
    except KeyboardInterrupt as exc:
        print(str(exc) or "interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `skelsph cases | head`: the reader left; say nothing more (Python docs, signal)
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
