"""Running a case: build it, step it under trackers, evaluate its validator, write its directory.

A run directory holds
  case.toml          the resolved case (tier and overrides applied); case_hash.txt its hash
  frames/*.vtp       frames, indexed by series.pvd (ParaView, pyvista.get_reader)
  observations.json  the validator's observations over time
  state.npz          the final state
  progress.jsonl     a progress log (one JSON object per line)
  pressure_solves.csv  a pressure solver's every step (DFSPH: time, dt, each solve's iterations and final
                     error: the solver's solve_columns)
  checkpoint.npz     the latest checkpoint while the run is going (removed when it completes)
  failure.json       why a run stopped (guard failure), with last_good_state.npz beside it
  metrics.json       written last: its presence means the run completed

Checkpoints (skelsph.run.checkpoint) are explicit state, written every ``time.checkpoint_interval``
simulated seconds, every ``time.checkpoint_wall_interval`` wall seconds and on SIGINT. ``resume_run(dir)``
rebuilds the simulation from case.toml and loads the latest; the result is bitwise identical to an
uninterrupted run (tests/skelsph/test_resume.py), because nothing in a step depends on the wall clock. A
checkpoint is only read back by the code version that wrote it and only for the case whose hash it carries.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import time
from pathlib import Path

import tomli_w

from skelsph.schema import CaseError
from skelsph.build import build
from skelsph.case import Case, load_case
from skelsph.guard import RunGuard, SimulationError
from skelsph.output import code_version, provenance, working_tree, write_csv, write_json, write_state
from skelsph.validators import resolve_validator
from variants import get_variant

from .checkpoint import CHECKPOINT, read_checkpoint, write_checkpoint
from .companions import run_companions
from .loop import advance
from .result import evaluate_metrics, run_record
from .trackers import (CheckpointTracker, ClockTracker, FrameTracker, GuardTracker, ObserveTracker,
                       ProgressTracker, RunInterrupted)

__all__ = ["run_case", "resume_run", "SimulationError", "RunInterrupted", "evaluate_metrics", "CHECKPOINT",
           "make_validator"]


def make_validator(case: Case):
    """The case's validator (None without a [validation] table)."""
    v = case["validation"]
    if v is None:
        return None
    cls = resolve_validator(v["type"], case.file)
    return cls({k: val for k, val in v.items() if k not in ("type", "tolerances")}, case)


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


class Run:
    """One run: the simulation, its validator and its trackers, and the directory they write."""

    def __init__(self, case: Case, sim, validator, out: Path, frames: bool, progress: bool, append: bool):
        self.case, self.sim, self.out, self.validator = case, sim, out, validator
        self.setup: dict[str, float] = {}  # wall seconds of what the run needs besides stepping
        t = case["time"]
        t0, t1 = sim.state.time, t["end"]
        self.guard = RunGuard(case["guard"], sim)
        self.clock = ClockTracker()
        self.observe = ObserveTracker(self.validator, t0, t["observe_interval"], t1) if self.validator else None
        if frames and not _installed("pyvista"):  # a core install: run, write no frames
            print("warning: pyvista is not installed: no frames written (pip install 'skelsph[viz]' for them)",
                  file=sys.stderr)
            frames = False
        self.trackers = {
            "observe": self.observe,
            "frames": FrameTracker(out, t0, t["output_interval"], t1) if frames else None,
            "checkpoint": CheckpointTracker(self.save, out, t0, t["checkpoint_interval"], t["checkpoint_wall_interval"], t1),
            "guard": GuardTracker(self.guard),
            "progress": ProgressTracker(case.name, out, t["start"], t1, progress, append),
            "clock": self.clock,
        }
        self.trackers = {k: v for k, v in self.trackers.items() if v is not None}

    def save(self, sim) -> None:
        write_checkpoint(self.out / CHECKPOINT, {
            "case_hash": self.case.hash, "git_commit": code_version(), "simulation": sim.state_dict(),
            "validator": vars_of(self.validator), "trackers": {k: tr.state_dict() for k, tr in self.trackers.items()}})

    def restore(self, data: dict) -> None:
        self.sim.load_state_dict(data["simulation"])
        if self.validator is not None:
            self.validator.load_state_dict(data["validator"])
        for name, d in data["trackers"].items():
            if name in self.trackers:
                self.trackers[name].load_state_dict(d)
        self.guard.load_state_dict(data["trackers"]["guard"], self.sim)

    def execute(self, max_steps: int | None = None) -> dict:
        case, sim, out = self.case, self.sim, self.out
        t_end = case["time"]["end"]
        history = self.observe.history if self.observe else []
        try:
            advance(sim, list(self.trackers.values()), t_end, max_steps)
        except SimulationError as exc:
            write_state(out / "last_good_state.npz", self.guard.last_good)
            write_json(out / "failure.json", {**exc.as_dict(), "last_good_step": self.guard.last_good_step,
                                              "last_good_time": self.guard.last_good.time, "case": case.name,
                                              "case_hash": case.hash})
            raise
        finally:
            write_json(out / "observations.json", history)
            if sim.pressure_solver is not None:  # every step's solves, what each ended with
                write_csv(out / "pressure_solves.csv", sim.pressure_solver.solve_columns, sim.pressure_solver.solves)
        self.guard.check(sim, sim.stats.dt_chosen)
        write_state(out / "state.npz", sim.state)
        if sim.state.time < t_end - 1e-12 * max(1.0, t_end):
            return {"case": case.name, "complete": False, "n_steps": sim.n_steps, "time": sim.state.time,
                    "passed": True, "metrics": {}, "wall_seconds": self.clock.wall_seconds}
        values = {}
        if self.validator is not None:
            t0 = time.perf_counter()
            companions = run_companions(self.validator, case, sim)
            self.setup["companions"] = time.perf_counter() - t0
            values = self.validator.evaluate(sim, history, companions)
            if sim.pressure_solver is not None:  # a solve that stopped at its cap is a failure, not a result
                ps = sim.pressure_solver.summary()
                values["capped_solves"] = float(ps["capped_density_solves"] + ps["capped_divergence_solves"])
        metrics, passed = evaluate_metrics(case, values, self.validator)
        result = run_record(case, sim, self.validator, metrics, passed, self.clock, self.setup)
        write_json(out / "metrics.json", result)
        if (out / CHECKPOINT).exists():
            os.remove(out / CHECKPOINT)  # complete: metrics.json is the record now
        return result


def vars_of(validator) -> dict:
    """A validator's own state (what observe() accumulated), as plain values and arrays."""
    return {} if validator is None else validator.state_dict()


def run_case(case: Case, out_dir: str | Path, variant: str = "reference", frames: bool = True,
             progress: bool = True, max_steps: int | None = None, fallback: bool = False,
             threads: int | None = None) -> dict:
    """Run ``case`` to its end time and write its results directory. Returns the metrics.json dict.

    ``max_steps`` stops after that many steps (a smoke run: no metrics.json is written, the returned
    dict has ``complete = False``). A guard failure raises SimulationError after writing failure.json
    and last_good_state.npz; SIGINT raises RunInterrupted after writing a checkpoint. ``threads``: the
    compiled variants' thread count (default: one below variants.THREADS_PAY_FROM fluid particles,
    every core above; recorded in metrics.json)."""
    out = Path(out_dir)
    t0 = time.perf_counter()
    sim = build(case, variant, fallback=fallback)  # refuses bad input before anything is written
    build_seconds = time.perf_counter() - t0
    impl = get_variant(variant)
    impl.set_threads(threads or impl.default_threads(sim.state.n_fluid))
    validator = make_validator(case)
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("metrics.json", "failure.json", "last_good_state.npz", CHECKPOINT):
        if (out / stale).exists():
            os.remove(out / stale)  # an old result must not pass for this run's
    (out / "case.toml").write_text(tomli_w.dumps(toml_ready(case.data)))
    (out / "case_hash.txt").write_text(case.hash + "\n")
    write_json(out / "run.json", {"variant": variant, "fallback": fallback, "threads": impl.threads(),  # for --resume
                                  "provenance": provenance(), "working_tree": working_tree()})
    run = Run(case, sim, validator, out, frames, progress, append=False)
    run.setup["build"] = build_seconds
    return run.execute(max_steps)


def resume_run(out_dir: str | Path, frames: bool = True, progress: bool = True) -> dict:
    """Continue the run in ``out_dir`` from its latest checkpoint."""
    import json

    out = Path(out_dir)
    where = str(out / CHECKPOINT)
    if (out / "metrics.json").exists():
        raise CaseError(str(out), "--resume", str(out), "this run is complete (metrics.json exists); nothing to resume")
    if not (out / CHECKPOINT).exists():
        raise CaseError(str(out), "--resume", str(out), f"no checkpoint ({CHECKPOINT}) in this directory")
    data = read_checkpoint(out / CHECKPOINT)
    hash_file = out / "case_hash.txt"
    if hash_file.exists() and hash_file.read_text().strip() != data["case_hash"]:
        raise CaseError(where, "case_hash", data["case_hash"], f"does not match {hash_file} ({hash_file.read_text().strip()})")
    commit = code_version()  # the commit and any uncommitted change: a checkpoint fits the code that wrote it
    if data["git_commit"] != commit:
        raise CaseError(where, "git_commit", data["git_commit"], f"written by another code version (now {commit}); "
                        "rerun the case instead")
    case = load_case(out / "case.toml", tier=None)
    if case.hash != data["case_hash"]:
        raise CaseError(where, "case_hash", data["case_hash"], f"case.toml resolves to another case ({case.hash})")
    spec = json.loads((out / "run.json").read_text()) if (out / "run.json").exists() else {}
    t0 = time.perf_counter()
    sim = build(case, spec.get("variant", "reference"), fallback=spec.get("fallback", False))
    get_variant(sim.variant).set_threads(spec.get("threads", 1))
    run = Run(case, sim, make_validator(case), out, frames, progress, append=True)
    run.setup["build"] = time.perf_counter() - t0  # this segment's
    run.restore(data)
    return run.execute()


def toml_ready(obj):
    """tomli_w cannot write None or inf: drop None, write inf as a large string-free float."""
    if isinstance(obj, dict):
        return {k: toml_ready(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list):
        return [toml_ready(v) for v in obj if v is not None]
    return obj
