"""Trackers: what the time loop does besides stepping, each with its own interval.

A tracker is told ``start(sim)`` once, ``handle(sim)`` before each step (and once more at the end, with
``final=True``), and ``finish(sim)`` when the loop ends however it ends (py-pde's trackers and PySDM's
observers work the same way). The loop itself (skelsph.run.loop) knows none of them.

  ObserveTracker      the validator's observations every ``time.observe_interval`` (simulated s)
  FrameTracker        a .vtp frame and the series.pvd index every ``time.output_interval``
  CheckpointTracker   an explicit checkpoint every ``time.checkpoint_interval`` simulated seconds, every
                      ``time.checkpoint_wall_interval`` wall seconds, and on SIGINT
  GuardTracker        the run-time guard after each step (skelsph.guard)
  ProgressTracker     a tqdm bar on a terminal, a line every LINE_SECONDS otherwise, progress.jsonl always
  ClockTracker        wall and CPU seconds over every segment of a resumed run
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time as wallclock
from pathlib import Path

from skelsph.output import write_frame, write_pvd, write_skeleton_frame, write_target

EPS = 1e-12  # relative slack of an interval's due time, so a step that lands on it counts


class Tracker:
    """Base: every hook does nothing; ``state_dict``/``load_state_dict`` carry its bookkeeping through checkpoints."""

    def start(self, sim) -> None:
        pass

    def handle(self, sim, final: bool = False) -> None:
        pass

    def after_step(self, sim, dt: float) -> None:
        pass

    def finish(self, sim) -> None:
        pass

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, d: dict) -> None:
        pass


class Interval:
    """Due every ``every`` simulated seconds from ``start`` (``every`` <= 0: never). ``skip``: a step past
    several due times counts once (checkpoints); otherwise each due time is answered in turn."""

    def __init__(self, start: float, every: float, t_end: float, skip: bool = False):
        self.next, self.every, self.eps, self.skip = start, every, EPS * max(1.0, t_end), skip

    def due(self, t: float) -> bool:
        if self.every <= 0 or t < self.next - self.eps:
            return False
        self.next += self.every
        while self.skip and self.next <= t + self.eps:
            self.next += self.every
        return True


class ClockTracker(Tracker):
    """Wall and CPU (this thread) seconds of the loop, over every segment of a resumed run."""

    def __init__(self):
        self.wall_before = self.cpu_before = 0.0
        self.segments = 1

    def start(self, sim):
        self.t_wall, self.t_cpu = wallclock.perf_counter(), wallclock.thread_time()

    @property
    def wall_seconds(self) -> float:
        return self.wall_before + wallclock.perf_counter() - self.t_wall

    @property
    def cpu_seconds(self) -> float:
        return self.cpu_before + wallclock.thread_time() - self.t_cpu

    def state_dict(self):
        return {"wall": self.wall_seconds, "cpu": self.cpu_seconds, "segments": self.segments}

    def load_state_dict(self, d):
        self.wall_before, self.cpu_before, self.segments = d["wall"], d["cpu"], d["segments"] + 1


class ObserveTracker(Tracker):
    def __init__(self, validator, t0: float, every: float, t_end: float):
        self.validator, self.interval, self.history = validator, Interval(t0, every, t_end), []

    def handle(self, sim, final=False):
        if self.interval.due(sim.state.time):
            self.history.append(self.validator.observe(sim))

    def state_dict(self):
        return {"next": self.interval.next, "history": self.history}

    def load_state_dict(self, d):
        self.interval.next, self.history = d["next"], d["history"]


class FrameTracker(Tracker):
    """Fluid frames (series.pvd); with a skeletal control also its skeletal particles (skeleton.pvd) and
    the last keyframe's target (target.vtp), so that a figure can be rebuilt in ParaView."""

    def __init__(self, out: Path, t0: float, every: float, t_end: float):
        self.out, self.interval, self.series = out, Interval(t0, every, t_end), []

    @staticmethod
    def _control(sim):
        return sim.effect("skeletal_control")

    def start(self, sim):
        (self.out / "frames").mkdir(exist_ok=True)
        control = self._control(sim)
        if control is not None and not (self.out / "target.vtp").exists():
            write_target(self.out / "target.vtp", control.skeletons[-1].target, sim.spacing / 2)

    def handle(self, sim, final=False):
        if self.interval.due(sim.state.time):
            name = f"frame_{len(self.series):05d}.vtp"
            write_frame(self.out / "frames" / name, sim.state)
            self.series.append((sim.state.time, f"frames/{name}"))
            write_pvd(self.out / "series.pvd", self.series)
            control = self._control(sim)
            if control is not None:
                sk = name.replace("frame_", "skeleton_")
                write_skeleton_frame(self.out / "frames" / sk, control, sim.state.time)
                write_pvd(self.out / "skeleton.pvd", [(t, f.replace("frame_", "skeleton_")) for t, f in self.series])

    def state_dict(self):
        return {"next": self.interval.next, "series": self.series}

    def load_state_dict(self, d):
        self.interval.next, self.series = d["next"], [tuple(e) for e in d["series"]]


class GuardTracker(Tracker):
    def __init__(self, guard):
        self.guard = guard

    def after_step(self, sim, dt):
        self.guard.after_step(sim, dt, sim.stats.dt_chosen)

    def state_dict(self):
        return self.guard.state_dict()

    def load_state_dict(self, d):
        self.guard.pending = d  # put back by the runner once the simulation is restored


class ProgressTracker(Tracker):
    """Every 20 steps: advance the bar (on a terminal; elsewhere, e.g. a log file or CI, print a line to
    stderr at most every ``LINE_SECONDS`` of wall time), append a JSON line (step, time, dt, governing limit, wall seconds inside step() so far)."""

    LINE_SECONDS = 5.0

    def __init__(self, name: str, out: Path, t0: float, t1: float, show: bool, append: bool):
        self.name, self.path, self.t0, self.t1, self.show, self.append = name, out / "progress.jsonl", t0, t1, show, append
        self.bar = self.log = None
        self.lines = False

    def start(self, sim):
        self.log = open(self.path, "a" if self.append else "w")
        self.last = sim.state.time
        if self.show and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=self.t1 - self.t0, initial=self.last - self.t0, desc=self.name, unit="s(sim)",
                            leave=False)
        elif self.show:
            self.lines, self.wall0 = True, wallclock.perf_counter()
            self.next_line = self.wall0 + self.LINE_SECONDS

    def after_step(self, sim, dt):
        if sim.n_steps % 20:
            return
        t = sim.state.time
        if self.bar is not None:
            self.bar.update(t - self.last)
        elif self.lines and wallclock.perf_counter() >= self.next_line:
            now = wallclock.perf_counter()
            done = (t - self.t0) / max(self.t1 - self.t0, 1e-300)
            print(f"{self.name}: t = {t:.4g} of {self.t1:.4g} s ({100 * done:.0f} %), step {sim.n_steps}, "
                  f"{now - self.wall0:.0f} s wall", file=sys.stderr, flush=True)
            self.next_line = now + self.LINE_SECONDS
        self.log.write(json.dumps({"step": sim.n_steps, "time": t, "dt": dt, "limit": sim.stats.limit,
                                   "step_seconds": round(sim.stats.step_seconds, 6)}) + "\n")
        self.log.flush()
        self.last = t

    def finish(self, sim):
        if self.bar is not None:
            self.bar.close()
        if self.log is not None:
            self.log.close()


class RunInterrupted(KeyboardInterrupt):
    """SIGINT during a run: a checkpoint was written; ``str()`` says how to resume."""


class CheckpointTracker(Tracker):
    """Writes ``save(sim)`` (skelsph.run.checkpoint) when due; SIGINT sets a flag that the next step
    boundary answers with a checkpoint and RunInterrupted (never mid-step)."""

    def __init__(self, save, out: Path, t0: float, every: float, wall_every: float, t_end: float):
        self.save, self.out = save, out
        self.interval = Interval(t0, every, t_end, skip=True)
        self.wall_every = wall_every
        self.requested = False
        self.previous = None

    def start(self, sim):
        self.last_wall = wallclock.perf_counter()
        if threading.current_thread() is threading.main_thread():
            self.previous = signal.signal(signal.SIGINT, self._handle)

    def _handle(self, signum, frame):
        self.requested = True

    def handle(self, sim, final=False):
        if final:
            return
        now = wallclock.perf_counter()
        due_sim = sim.n_steps > 0 and self.interval.due(sim.state.time)
        due_wall = self.wall_every > 0 and now - self.last_wall >= self.wall_every
        if due_sim or due_wall or self.requested:
            self.save(sim)
            self.last_wall = now
            if self.requested:
                raise RunInterrupted(f"interrupted at step {sim.n_steps}, t = {sim.state.time:.6g} s; "
                                     f"checkpoint written; resume with: skelsph run --resume {self.out}")

    def finish(self, sim):
        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)
            self.previous = None

    def state_dict(self):
        return {"next": self.interval.next}

    def load_state_dict(self, d):
        self.interval.next = d["next"]
