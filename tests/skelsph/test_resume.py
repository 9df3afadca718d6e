"""Checkpoints, resume and reproducibility.

A run killed mid-way (SIGKILL: the last periodic checkpoint; SIGINT: a checkpoint written at the next
step boundary) resumes with ``skelsph run --resume DIR`` to a result bitwise identical to an
uninterrupted run; two runs of the same case and seed are bitwise identical."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from skelsph.case import load_case
from skelsph.cli import main
from skelsph.run import CHECKPOINT, run_case

CASE = "long_hydrostatic_column_2d"
SETTINGS = ["time.end=2.0", "time.checkpoint_interval=0.05", "time.output_interval=0.5"]


def arrays(run_dir: Path) -> dict:
    z = np.load(run_dir / "state.npz")
    return {k: z[k] for k in z.files}


def assert_bitwise_equal(a: Path, b: Path) -> None:
    sa, sb = arrays(a), arrays(b)
    assert sa.keys() == sb.keys()
    for k in sa:
        assert sa[k].dtype == sb[k].dtype and sa[k].shape == sb[k].shape, k
        assert sa[k].tobytes() == sb[k].tobytes(), f"{k} differs"
    assert json.loads((a / "observations.json").read_text()) == json.loads((b / "observations.json").read_text())
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (a, b))
    assert ma["n_steps"] == mb["n_steps"]
    assert {k: m["value"] for k, m in ma["metrics"].items()} == {k: m["value"] for k, m in mb["metrics"].items()}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("whole") / "run"
    from skelsph.case import parse_override

    case = load_case(CASE, overrides=dict(parse_override(s) for s in SETTINGS))
    run_case(case, out, frames=False, progress=False)
    assert not (out / CHECKPOINT).exists()  # a complete run keeps no checkpoint
    return out


def start_run(out: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "skelsph.cli", "run", CASE, "--out", str(out), "--no-frames"]
    for s in SETTINGS:
        cmd += ["--set", s]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_checkpoint(proc, out: Path, after_bytes: int = 0) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if (out / CHECKPOINT).exists():
            time.sleep(0.3)  # a few more steps past it
            return
        assert proc.poll() is None, f"run ended before its first checkpoint: {proc.communicate()}"
        time.sleep(0.02)
    raise AssertionError("no checkpoint within 120 s")


@pytest.mark.xdist_group("resume_run")  # one process builds the module's uninterrupted fixture
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "SIGINT"])
def test_killed_run_resumes_bitwise_identical(tmp_path, uninterrupted, sig, capsys):
    out = tmp_path / "run"
    proc = start_run(out)
    wait_for_checkpoint(proc, out)
    assert proc.poll() is None, "the run finished before it could be interrupted"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if sig == signal.SIGINT:
        assert proc.returncode == 130, err
        assert "--resume" in err and "Traceback" not in err
    else:
        assert proc.returncode == -signal.SIGKILL
    assert not (out / "metrics.json").exists()  # an interrupted run never looks complete
    assert (out / CHECKPOINT).exists()
    rc = main(["run", "--resume", str(out), "--no-frames"])
    assert rc == 0, capsys.readouterr().err
    assert_bitwise_equal(out, uninterrupted)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["run_segments"] == 2
    assert not (out / CHECKPOINT).exists()


@pytest.mark.xdist_group("resume_run")  # one process builds the module's uninterrupted fixture
def test_resume_refuses_a_complete_run_and_a_missing_checkpoint(tmp_path, uninterrupted, capsys):
    assert main(["run", "--resume", str(uninterrupted)]) == 2
    assert "complete" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["run", "--resume", str(tmp_path / "empty")]) == 2
    assert "no checkpoint" in capsys.readouterr().err


def test_resume_refuses_a_corrupt_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / CHECKPOINT).write_bytes(b"not a pickle")
    assert main(["run", "--resume", str(out)]) == 2
    err = capsys.readouterr().err
    assert "cannot be read" in err and "Traceback" not in err


def test_two_runs_of_the_same_case_and_seed_are_bitwise_identical(tmp_path):
    """The jittered case draws random offsets from case.seed; another seed gives another start."""
    overrides = {"time.end": 0.05}
    for name in ("a", "b"):
        run_case(load_case("coincident_particles_2d", overrides=overrides), tmp_path / name, frames=False, progress=False)
    assert_bitwise_equal(tmp_path / "a", tmp_path / "b")
    run_case(load_case("coincident_particles_2d", overrides={**overrides, "case.seed": 8}), tmp_path / "c",
             frames=False, progress=False)
    assert arrays(tmp_path / "a")["position"].tobytes() != arrays(tmp_path / "c")["position"].tobytes()
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert m["threads"] == 1 and "numpy" in m["versions"] and "scipy" in m["versions"]


@pytest.mark.parametrize("variant", ["reference", "numba"])
def test_leapfrog_continuity_resumes_bitwise_identical(tmp_path, variant):
    """Checkpoints are explicit state: leapfrog's cached a^n and the velocity and density its evaluation
    saw, the continuity density and every counter come back from checkpoint.npz into a freshly built
    simulation (the numba variant included: its neighbour lists are rebuilt, and the loops skip candidates
    beyond the support, so the sums are unchanged)."""
    overrides = {"time.integrator": "leapfrog_kdk", "sph.density": "continuity", "time.end": 0.02,
                 "time.checkpoint_interval": 0.004, "time.output_interval": 0.01}
    case = load_case("dam_break_2d", overrides=overrides)
    run_case(case, tmp_path / "whole", variant=variant, frames=False, progress=False)
    part = run_case(case, tmp_path / "part", variant=variant, frames=False, progress=False, max_steps=60)
    assert part["complete"] is False and (tmp_path / "part" / CHECKPOINT).exists()
    from skelsph.run import resume_run

    resume_run(tmp_path / "part", frames=False, progress=False)
    assert_bitwise_equal(tmp_path / "part", tmp_path / "whole")


def test_a_dfsph_checkpoint_keeps_every_steps_solve_record(tmp_path):
    """The DFSPH stepper's per-step record of its solves (pressure_solves.csv) goes through a checkpoint
    whole: a simulation restored from one continues the same record, so a resumed run's file has every
    step's row."""
    from skelsph.build import build
    from skelsph.run.checkpoint import read_checkpoint, write_checkpoint

    case = load_case("hydrostatic_column_2d_dfsph", tier="coarse")
    sim = build(case, "numba")
    for _ in range(4):
        sim.step(case["time"]["end"])
    write_checkpoint(tmp_path / "c.npz", {"simulation": sim.state_dict()})
    again = build(case, "numba")
    again.load_state_dict(read_checkpoint(tmp_path / "c.npz")["simulation"])
    assert again.pressure_solver.solves == sim.pressure_solver.solves and len(sim.pressure_solver.solves) == 4
    sim.step(case["time"]["end"])
    again.step(case["time"]["end"])  # the restored run builds its neighbour lists anew: rounding may differ
    assert again.pressure_solver.solves[:4] == sim.pressure_solver.solves[:4]
    assert np.allclose(again.pressure_solver.solves[4], sim.pressure_solver.solves[4], rtol=1e-9, atol=0.0)
