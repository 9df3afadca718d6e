"""skelsph validate: run cases on the suite's executor, write validation.json."""

from __future__ import annotations

import sys
from pathlib import Path

from .executor import run_calls, worker_count


def _run_one(case, out: Path, frames: bool, variant: str = "reference") -> dict:
    from skelsph.run import run_case

    return run_case(case, out, variant=variant, fallback=variant != "reference", frames=frames, progress=False)


def validate(cases: list[str], tier: str, out: Path, overrides: dict | None = None, frames: bool = True,
             jobs: int | None = None, variant: str = "reference") -> list[dict]:
    """Run ``cases`` (default: every canonical case with a validation table) on ``jobs`` processes
    (default: one per core) with ``variant`` (a compiled one runs the reference's code for any effect it
    has no twin of) and write validation.json."""
    from skelsph.case import available_cases, load_case, read_case_tables
    from skelsph.output import write_json

    if not cases:
        cases = [p.stem for p in available_cases() if "validation" in read_case_tables(p)
                 and read_case_tables(p).get("case", {}).get("group", "canonical") == "canonical"]
    loaded = [load_case(name, tier=tier, overrides=overrides) for name in cases]  # refuse bad input first
    out.mkdir(parents=True, exist_ok=True)
    jobs = worker_count(jobs, len(loaded))
    # the longest cases first, so the pool finishes together (3D and walled cases before 2D)
    order = sorted(loaded, key=lambda c: (-c.dim, c["boundary"] is None))
    print(f"validating {len(order)} cases at the {tier} tier on {jobs} process(es)", file=sys.stderr)
    done = {}

    def report(k, r):
        done[order[k].name] = r
        print(f"  {r['case']}: {'passed' if r['passed'] else 'FAILED'} ({r['wall_seconds']:.1f} s)", file=sys.stderr)

    from skelsph import skeleton_cache

    skeleton_cache.share_in(out / "skeleton_cache")
    run_calls(_run_one, [(c, out / c.name, frames, variant) for c in order], jobs=jobs, on_done=report)
    results = [done[c.name] for c in loaded]
    summary = {"tier": tier, "variant": variant, "passed": all(r["passed"] for r in results),
               "cases": {r["case"]: {"passed": r["passed"], "run_dir": r["case"], "metrics": r["metrics"],
                                     "variant": r["variant"], "wall_seconds": r["wall_seconds"], "n_fluid": r["n_fluid"],
                                     "particle_steps_per_second": r["particle_steps_per_second"]} for r in results}}
    write_json(out / "validation.json", summary)
    return results


