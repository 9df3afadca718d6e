"""Running a case: the time loop, observations, frames, and the results directory.

A run directory holds
  case.toml          the resolved case (tier and overrides applied); case_hash.txt its hash
  frames/*.vtp       frames, indexed by series.pvd (ParaView, pyvista.get_reader)
  observations.json  the validator's observations over time
  state.npz          the final state
  progress.jsonl     a progress log (one JSON object per line)
  checkpoint.pkl     the latest checkpoint while the run is going (removed when it completes)
  failure.json       why a run stopped (guard failure), with last_good_state.npz beside it
  metrics.json       written last: its presence means the run completed

Checkpoints pickle the whole Simulation (state, integrator caches, effect and validator state) with the
loop's bookkeeping, atomically (write, then rename), every ``time.checkpoint_interval`` simulated seconds
and every ``time.checkpoint_wall_interval`` wall seconds, and on SIGINT. ``resume_run(dir)`` continues
from the latest; the result is bitwise identical to an uninterrupted run (tests/test_resume.py), because
nothing in a step depends on the wall clock. A checkpoint is only read back by the code version that
wrote it (the commit is checked) and only for the case whose hash it carries.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time as wallclock
from pathlib import Path

import tomli_w

from .build import build
from .case import Case
from .guard import RunGuard, SimulationError
from .output import (atomic_write_bytes, git_commit, library_versions, write_frame, write_json, write_pvd,
                     write_state)
from .params import CaseError
from .timestep import NoTimeStepLimit

CHECKPOINT = "checkpoint.pkl"
CHECKPOINT_FORMAT = 1

__all__ = ["run_case", "resume_run", "SimulationError", "RunInterrupted", "evaluate_metrics"]


class RunInterrupted(KeyboardInterrupt):
    """SIGINT during a run: a checkpoint was written; ``str()`` says how to resume."""


def evaluate_metrics(case: Case, values: dict[str, float]) -> tuple[dict, bool]:
    """Attach each metric's tolerance from the case and decide pass/fail."""
    tolerances = case["validation"]["tolerances"] if case["validation"] else {}
    metrics, passed = {}, True
    for name, value in values.items():
        value = None if value is None else float(value)
        tol = tolerances.get(name)
        ok = None
        if tol is not None:
            ok = value is not None and math.isfinite(value)
            if ok and tol["max"] is not None:
                ok = value <= tol["max"]
            if ok and tol["min"] is not None:
                ok = value >= tol["min"]
            passed = passed and ok
        metrics[name] = {"value": value, "tolerance": tol, "passed": None if ok is None else bool(ok)}
    for name in tolerances:
        if name not in values:
            metrics[name] = {"value": None, "tolerance": tolerances[name], "passed": False}
            passed = False
    return metrics, passed


class Progress:
    """tqdm bar on a terminal, JSON lines in the run directory always."""

    def __init__(self, case: Case, out: Path, show: bool, append: bool = False):
        self.log = open(out / "progress.jsonl", "a" if append else "w")
        self.t0, self.t1 = case["time"]["start"], case["time"]["end"]
        self.bar = None
        if show and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=self.t1 - self.t0, desc=case.name, unit="s(sim)", leave=False)
        self.last = self.t0

    def update(self, sim, dt):
        """Every 20 steps: advance the bar, append a JSON line (step, time, dt, governing limit)."""
        if sim.n_steps % 20:
            return
        t = sim.state.time
        if self.bar is not None:
            self.bar.update(t - self.last)
        self.log.write(json.dumps({"step": sim.n_steps, "time": t, "dt": dt, "limit": sim.stats.limit}) + "\n")
        self.log.flush()
        self.last = t

    def close(self):
        if self.bar is not None:
            self.bar.close()
        self.log.close()


class _Loop:
    """The time loop's bookkeeping (pickled into checkpoints with the Simulation)."""

    def __init__(self, sim):
        t = sim.state.time
        self.series: list[tuple[float, str]] = []
        self.history: list[dict] = []
        self.next_output = t
        self.next_observe = t
        self.next_checkpoint = t
        self.wall_before = 0.0  # wall and CPU seconds of earlier segments of a resumed run
        self.cpu_before = 0.0
        self.segments = 1


class _Interrupt:
    """SIGINT sets a flag; the loop checkpoints at the next step boundary (never mid-step)."""

    def __init__(self):
        self.requested = False
        self.previous = None

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            self.previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        self.requested = True

    def __exit__(self, *exc):
        import signal

        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)
        return False


def _write_checkpoint(out: Path, sim, loop: _Loop) -> bool:
    """Write the checkpoint; False (and a warning) if the simulation cannot be pickled, so that a
    checkpoint problem never stops a run that is going well."""
    import pickle

    try:
        blob = pickle.dumps({"format": CHECKPOINT_FORMAT, "case_hash": sim.case.hash, "git_commit": git_commit(),
                             "step": sim.n_steps, "time": sim.state.time, "sim": sim, "loop": loop},
                            protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError) as exc:
        print(f"warning: {sim.case.name}: checkpoints disabled, the simulation cannot be pickled ({exc})",
              file=sys.stderr)
        return False
    atomic_write_bytes(out / CHECKPOINT, blob)
    return True


def run_case(case: Case, out_dir: str | Path, variant: str = "reference", frames: bool = True,
             progress: bool = True, max_steps: int | None = None, fallback: bool = False) -> dict:
    """Run ``case`` to its end time and write its results directory. Returns the metrics.json dict.

    ``max_steps`` stops after that many steps (a smoke run: no metrics.json is written, the returned
    dict has ``complete = False``). A guard failure raises SimulationError after writing failure.json
    and last_good_state.npz; SIGINT raises RunInterrupted after writing a checkpoint."""
    out = Path(out_dir)
    sim = build(case, variant, fallback=fallback)  # refuses bad input before anything is written
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("metrics.json", "failure.json", "last_good_state.npz", CHECKPOINT):
        if (out / stale).exists():
            os.remove(out / stale)  # an old result must not pass for this run's
    (out / "case.toml").write_text(tomli_w.dumps(_toml_ready(case.data)))
    (out / "case_hash.txt").write_text(case.hash + "\n")
    loop = _Loop(sim)
    return _advance(sim, loop, out, frames, progress, max_steps, append=False)


def resume_run(out_dir: str | Path, frames: bool = True, progress: bool = True) -> dict:
    """Continue the run in ``out_dir`` from its latest checkpoint."""
    import pickle

    out = Path(out_dir)
    where = str(out / CHECKPOINT)
    if (out / "metrics.json").exists():
        raise CaseError(str(out), "--resume", str(out), "this run is complete (metrics.json exists); nothing to resume")
    if not (out / CHECKPOINT).exists():
        raise CaseError(str(out), "--resume", str(out), f"no checkpoint ({CHECKPOINT}) in this directory")
    try:
        data = pickle.loads((out / CHECKPOINT).read_bytes())
    except Exception as exc:  # a truncated or foreign file: pickle raises several types
        raise CaseError(where, "checkpoint", CHECKPOINT, f"cannot be read ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        raise CaseError(where, "format", data.get("format") if isinstance(data, dict) else "?",
                        f"unknown checkpoint format (expected {CHECKPOINT_FORMAT})")
    hash_file = out / "case_hash.txt"
    if hash_file.exists() and hash_file.read_text().strip() != data["case_hash"]:
        raise CaseError(where, "case_hash", data["case_hash"], f"does not match {hash_file} ({hash_file.read_text().strip()})")
    commit = git_commit()
    if data["git_commit"] != commit:
        raise CaseError(where, "git_commit", data["git_commit"], f"written by another code version (now {commit}); "
                        "rerun the case instead")
    sim, loop = data["sim"], data["loop"]
    loop.segments += 1
    return _advance(sim, loop, out, frames, progress, None, append=True)


def _advance(sim, loop: _Loop, out: Path, frames: bool, progress: bool, max_steps: int | None,
             append: bool) -> dict:
    case = sim.case
    t_cfg = case["time"]
    t_end = t_cfg["end"]
    frame_dir = out / "frames"
    if frames:
        frame_dir.mkdir(exist_ok=True)
    guard = getattr(sim, "guard", None)
    if guard is None:
        guard = sim.guard = RunGuard(case["guard"], sim)
    bar = Progress(case, out, progress, append=append)
    start = wallclock.perf_counter()
    cpu_start = wallclock.thread_time()
    last_wall_checkpoint = start
    checkpoints_ok = True
    eps = 1e-12 * max(1.0, t_end)
    steps_here = 0
    try:
        with _Interrupt() as interrupt:
            while True:
                t = sim.state.time
                if sim.validator is not None and t >= loop.next_observe - eps:
                    loop.history.append(sim.validator.observe(sim))
                    loop.next_observe += t_cfg["observe_interval"]
                if frames and t >= loop.next_output - eps:
                    name = f"frame_{len(loop.series):05d}.vtp"
                    write_frame(frame_dir / name, sim.state)
                    loop.series.append((t, f"frames/{name}"))
                    write_pvd(out / "series.pvd", loop.series)
                    loop.next_output += t_cfg["output_interval"]
                if t >= t_end - eps or (max_steps is not None and steps_here >= max_steps):
                    break
                now = wallclock.perf_counter()
                due_sim = t_cfg["checkpoint_interval"] > 0 and t >= loop.next_checkpoint - eps and sim.n_steps > 0
                due_wall = t_cfg["checkpoint_wall_interval"] > 0 and now - last_wall_checkpoint >= t_cfg["checkpoint_wall_interval"]
                if interrupt.requested and not checkpoints_ok:
                    raise RunInterrupted(f"interrupted at step {sim.n_steps}, t = {t:.6g} s; no checkpoint "
                                         "(this simulation cannot be pickled)")
                if (due_sim or due_wall or interrupt.requested) and checkpoints_ok:
                    if due_sim:
                        while loop.next_checkpoint <= t + eps:
                            loop.next_checkpoint += t_cfg["checkpoint_interval"]
                    loop.wall_before += now - start
                    loop.cpu_before += wallclock.thread_time() - cpu_start
                    start, cpu_start = now, wallclock.thread_time()
                    checkpoints_ok = _write_checkpoint(out, sim, loop)
                    last_wall_checkpoint = now
                    if interrupt.requested:
                        done = f"checkpoint written; resume with: skelsph run --resume {out}" if checkpoints_ok \
                            else "no checkpoint (this simulation cannot be pickled)"
                        raise RunInterrupted(f"interrupted at step {sim.n_steps}, t = {t:.6g} s; {done}")
                try:
                    dt = sim.step(t_end)
                except NoTimeStepLimit as exc:
                    raise SimulationError(sim.n_steps, t, "time step", -1, math.inf, str(exc)) from None
                steps_here += 1
                guard.after_step(sim, dt, sim.stats.dt_chosen)
                bar.update(sim, dt)
    except SimulationError as exc:
        write_state(out / "last_good_state.npz", guard.last_good)
        write_json(out / "failure.json", {**exc.as_dict(), "last_good_step": guard.last_good_step,
                                          "last_good_time": guard.last_good.time, "case": case.name,
                                          "case_hash": case.hash})
        raise
    finally:
        bar.close()
        write_json(out / "observations.json", loop.history)
    guard.check(sim, sim.stats.dt_chosen)
    wall = loop.wall_before + wallclock.perf_counter() - start
    sim.wall_seconds = wall
    sim.cpu_seconds = loop.cpu_before + wallclock.thread_time() - cpu_start
    write_state(out / "state.npz", sim.state)
    if max_steps is not None and sim.state.time < t_end - eps:
        return {"case": case.name, "complete": False, "n_steps": sim.n_steps, "time": sim.state.time,
                "passed": True, "metrics": {}, "wall_seconds": wall}
    values = sim.validator.evaluate(sim, loop.history) if sim.validator is not None else {}
    metrics, passed = evaluate_metrics(case, values)
    n_fluid = sim.state.n_fluid
    result = {
        "case": case.name,
        "case_hash": case.hash,
        "tier": case.tier,
        "variant": sim.variant,
        "implementations": getattr(sim, "implementations", None),
        "complete": True,
        "dimension": case.dim,
        "n_fluid": n_fluid,
        "n_particles": sim.state.n,
        "n_steps": sim.n_steps,
        "simulated_time": sim.state.time - t_cfg["start"],
        "wall_seconds": wall,
        "cpu_seconds": sim.cpu_seconds,
        "run_segments": loop.segments,
        "particle_steps_per_second": n_fluid * sim.n_steps / wall if wall > 0 else math.nan,
        "neighbour_searches": sim.stats.neighbour_searches,
        "colour_field_builds": sim.stats.colour_field_builds,
        "time_step_limits": dict(sim.stats.limit_counts),
        "smallest_dt": sim.stats.smallest_dt,
        "wall_crossings": sim.n_wall_crossings,
        "left_domain": sim.n_left_domain,
        "wall_contacts": sim.n_wall_contacts,
        "metrics": metrics,
        "passed": passed,
        "validator_info": getattr(sim.validator, "extra", None),
        "effects_info": {e.name: e.info(float(sim.state.mass[sim.state.fluid].mean()))
                         for e in sim.effects if hasattr(e, "info")},
        "versions": library_versions(),
        "threads": 1,  # the reference is single-threaded numpy/scipy
        "thread_environment": {k: os.environ[k] for k in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS",
                                                           "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS") if k in os.environ},
        "cpu_count": os.cpu_count(),
        "git_commit": git_commit(),
    }
    write_json(out / "metrics.json", result)
    if (out / CHECKPOINT).exists():
        os.remove(out / CHECKPOINT)  # complete: metrics.json is the record now
    return result


def _toml_ready(obj):
    """tomli_w cannot write None or inf: drop None, write inf as a large string-free float."""
    if isinstance(obj, dict):
        return {k: _toml_ready(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list):
        return [_toml_ready(v) for v in obj if v is not None]
    return obj
