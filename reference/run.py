"""Running a case: the time loop, observations, frames, and the results directory.

A run directory holds
  case.toml          the resolved case (tier and overrides applied); case_hash.txt its hash
  frames/*.vtp       frames, indexed by series.pvd (ParaView, pyvista.get_reader)
  observations.json  the validator's observations over time
  state.npz          the final state
  progress.jsonl     a progress log (one JSON object per line)
  metrics.json       written last: its presence means the run completed
"""

from __future__ import annotations

import json
import math
import os
import sys
import time as wallclock
from pathlib import Path

import numpy as np
import tomli_w

from .build import build
from .case import Case
from .output import git_commit, library_versions, write_frame, write_json, write_pvd, write_state


class SimulationError(RuntimeError):
    """The state became non-finite; the message names step, time, quantity and particle."""


def _check_finite(sim) -> None:
    st = sim.state
    for name in ("position", "velocity"):
        arr = getattr(st, name)
        bad = ~np.isfinite(arr).all(axis=1)
        if np.any(bad):
            idx = int(np.flatnonzero(bad)[0])
            raise SimulationError(f"step {sim.n_steps}, t = {st.time:.6g} s: {name} of particle {idx} is not finite")


def evaluate_metrics(case: Case, values: dict[str, float]) -> tuple[dict, bool]:
    """Attach each metric's tolerance from the case and decide pass/fail."""
    tolerances = case["validation"]["tolerances"] if case["validation"] else {}
    metrics, passed = {}, True
    for name, value in values.items():
        tol = tolerances.get(name)
        ok = None
        if tol is not None:
            ok = value is not None and math.isfinite(value)
            if ok and tol["max"] is not None:
                ok = value <= tol["max"]
            if ok and tol["min"] is not None:
                ok = value >= tol["min"]
            passed = passed and ok
        metrics[name] = {"value": value, "tolerance": tol, "passed": ok}
    for name in tolerances:
        if name not in values:
            metrics[name] = {"value": None, "tolerance": tolerances[name], "passed": False}
            passed = False
    return metrics, passed


class Progress:
    """tqdm bar on a terminal, JSON lines in the run directory always."""

    def __init__(self, case: Case, out: Path, show: bool):
        self.log = open(out / "progress.jsonl", "w")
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


def run_case(case: Case, out_dir: str | Path, variant: str = "reference", frames: bool = True,
             progress: bool = True) -> dict:
    """Run ``case`` to its end time and write its results directory. Returns the metrics.json dict."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if (out / "metrics.json").exists():
        os.remove(out / "metrics.json")  # an old result must not pass for this run's
    sim = build(case, variant)
    (out / "case.toml").write_text(tomli_w.dumps(_toml_ready(case.data)))
    (out / "case_hash.txt").write_text(case.hash + "\n")
    t_cfg = case["time"]
    t_end = t_cfg["end"]
    frame_dir = out / "frames"
    if frames:
        frame_dir.mkdir(exist_ok=True)
    series: list[tuple[float, str]] = []
    history: list[dict] = []
    next_output = sim.state.time
    next_observe = sim.state.time
    bar = Progress(case, out, progress)
    start = wallclock.perf_counter()
    cpu_start = wallclock.thread_time()
    eps = 1e-12 * max(1.0, t_end)
    try:
        while True:
            t = sim.state.time
            if sim.validator is not None and t >= next_observe - eps:
                history.append(sim.validator.observe(sim))
                next_observe += t_cfg["observe_interval"]
            if frames and t >= next_output - eps:
                name = f"frame_{len(series):05d}.vtp"
                write_frame(frame_dir / name, sim.state)
                series.append((t, f"frames/{name}"))
                write_pvd(out / "series.pvd", series)
                next_output += t_cfg["output_interval"]
            if t >= t_end - eps:
                break
            dt = sim.step(t_end)
            if sim.n_steps % 10 == 0:
                _check_finite(sim)
            bar.update(sim, dt)
    finally:
        bar.close()
        write_json(out / "observations.json", history)
    _check_finite(sim)
    wall = wallclock.perf_counter() - start
    sim.wall_seconds = wall
    sim.cpu_seconds = wallclock.thread_time() - cpu_start
    write_state(out / "state.npz", sim.state)
    values = sim.validator.evaluate(sim, history) if sim.validator is not None else {}
    metrics, passed = evaluate_metrics(case, values)
    n_fluid = sim.state.n_fluid
    result = {
        "case": case.name,
        "case_hash": case.hash,
        "tier": case.tier,
        "variant": variant,
        "dimension": case.dim,
        "n_fluid": n_fluid,
        "n_particles": sim.state.n,
        "n_steps": sim.n_steps,
        "simulated_time": sim.state.time - t_cfg["start"],
        "wall_seconds": wall,
        "cpu_seconds": sim.cpu_seconds,
        "particle_steps_per_second": n_fluid * sim.n_steps / wall if wall > 0 else math.nan,
        "neighbour_searches": sim.stats.neighbour_searches,
        "colour_field_builds": sim.stats.colour_field_builds,
        "wall_crossings": sim.n_wall_crossings,
        "left_domain": sim.n_left_domain,
        "metrics": metrics,
        "passed": passed,
        "effects_info": {e.name: e.info(float(sim.state.mass[sim.state.fluid].mean()))
                         for e in sim.effects if hasattr(e, "info")},
        "versions": library_versions(),
        "threads": 1,  # the reference is single-threaded numpy/scipy
        "cpu_count": os.cpu_count(),
        "git_commit": git_commit(),
    }
    write_json(out / "metrics.json", result)
    return result


def _toml_ready(obj):
    """tomli_w cannot write None or inf: drop None, write inf as a large string-free float."""
    if isinstance(obj, dict):
        return {k: _toml_ready(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list):
        return [_toml_ready(v) for v in obj if v is not None]
    return obj
