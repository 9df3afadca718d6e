"""The core install (numpy, scipy, tomli-w, tqdm) runs the reference; every optional library is an
extra, and a command that needs a missing one says so in one line, naming the extra, and exits 2. The
missing libraries are simulated by an import blocker in a subprocess (CI also installs the bare wheel in
a fresh environment, .ci/run)."""

import os
import re
import subprocess
import sys
import textwrap

import pytest

BLOCKER = textwrap.dedent('''
    import sys, importlib.abc
    OPTIONAL = {"numba", "llvmlite", "pyvista", "vtk", "imageio", "imageio_ffmpeg", "matplotlib", "jinja2", "pde",
                "cvxpy", "clarabel", "dask", "distributed"}
    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in OPTIONAL:
                raise ModuleNotFoundError(f"No module named {name!r} (blocked)", name=name)
    sys.meta_path.insert(0, Block())
    from skelsph.cli import main
    sys.exit(main(sys.argv[1:]))
''')


def core_only(tmp_path, *args):
    # without the session's shared keyframe fits (tests/conftest.py): a core install makes its own, and a
    # fit another test made would let a control run skip the cross-check whose extra is missing
    env = {k: v for k, v in os.environ.items() if k != "SKELSPH_SKELETON_CACHE"}
    return subprocess.run([sys.executable, "-c", BLOCKER, *args], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path, env=env)


def test_the_core_lists_the_cases_and_runs_a_case_with_the_reference(tmp_path):
    r = core_only(tmp_path, "cases")
    assert r.returncode == 0 and "free_fall" in r.stdout and "hand_smoke_3d_paper" in r.stdout
    r = core_only(tmp_path, "run", "free_fall", "--out", str(tmp_path / "ff"))  # as `skelsph cases` suggests
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "ff" / "metrics.json").exists() and not (tmp_path / "ff" / "frames").exists()
    assert "warning: pyvista is not installed: no frames written" in r.stderr


@pytest.mark.parametrize("args,extra", [
    (["run", "free_fall", "--no-frames", "--variant", "numba", "--out", "ff2"], "numba"),
    (["run", "sphere_keyframe_2d", "--no-frames", "--out", "sk"], "crosscheck"),
    (["run", "diffusion_2d", "--no-frames", "--out", "d"], "eulerian"),
])
def test_a_missing_extra_is_one_line_naming_it(tmp_path, args, extra):
    r = core_only(tmp_path, *args)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    # the error is one line; a run that takes over 5 s before it also prints progress lines (trackers.py)
    progress = re.compile(r"^\S+: t = \S+ of \S+ s \(\d+ %\), step \d+, \d+ s wall$")
    lines = [ln for ln in r.stderr.splitlines()
             if ln.strip() and not ln.startswith(("validating", "  ")) and not progress.match(ln)]
    assert len(lines) == 1 and f"skelsph[{extra}]" in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / args[args.index("--out") + 1]).exists()  # found before any work: nothing written


def test_the_report_names_every_missing_extra_at_once_before_any_work(tmp_path):
    r = core_only(tmp_path, "report", "--out", "page")
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    for extra in ("numba", "report", "crosscheck", "eulerian"):
        assert extra in r.stderr.split("pip install")[1], r.stderr
    assert not (tmp_path / "page").exists()


def test_a_foreign_reference_package_first_on_the_path_is_refused(tmp_path):
    """A folder named reference in the working directory would shadow skelsph's physics: importing
    skelsph stops with both paths."""
    import subprocess
    import sys

    (tmp_path / "reference").mkdir()
    (tmp_path / "reference" / "__init__.py").write_text("")
    out = subprocess.run([sys.executable, "-c", "import skelsph"], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 1 and "skelsph needs its own top-level package 'reference'" in out.stderr
    assert str(tmp_path / "reference") in out.stderr
