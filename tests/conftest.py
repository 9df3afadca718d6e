import os

# pytest-xdist runs one test process per core (`make test`: -n auto): numba's threads in each would
# oversubscribe the cores (a small run then takes 10-30x longer). One thread per test process; the
# benchmarks (not collected here) measure threads.
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skelsph.case import load_case


def _skeleton_folder(tmp_path_factory) -> Path:
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the workers' folders share this parent: the controlling process's folder
    return root / "skeleton_cache"


def pytest_sessionstart(session):
    """With test processes (pytest-xdist, `make test`): compile the numba loops once, into numba's cache,
    before they start (tests/warm_numba.py: two processes side by side, the 2D and the 3D loops), so that
    the test processes load them rather than each compiling them (on a fresh checkout, about a minute
    of each process's time). SKELSPH_NO_WARM=1 skips it."""
    if os.environ.get("PYTEST_XDIST_WORKER") or os.environ.get("SKELSPH_NO_WARM"):
        return
    if not getattr(session.config.option, "numprocesses", None):
        return  # one process: it compiles each loop once, as it meets it
    script = Path(__file__).with_name("warm_numba.py")
    # the keyframe fits it makes (the sphere's) go to the folder the test processes share (_shared_skeleton_fits)
    env = {**os.environ, "SKELSPH_SKELETON_CACHE": str(_skeleton_folder(session.config._tmp_path_factory))}
    procs = [subprocess.Popen([sys.executable, str(script), group], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, env=env) for group in ("2d", "3d")]
    for proc in procs:
        out, _ = proc.communicate()
        if proc.returncode != 0:  # the tests that need the loops compile them, and fail where it matters
            print(f"tests/warm_numba.py failed (rc {proc.returncode}):\n{out[-2000:]}", file=sys.stderr)


def pytest_collection_modifyitems(config, items):
    """The longest tests first (``@pytest.mark.slow(seconds=...)``, a rough cost on one core; ``slow``
    alone counts 10 s), so the test processes do not wait at the end on one that started last."""
    def cost(item):
        mark = item.get_closest_marker("slow")
        return 0.0 if mark is None else float(mark.kwargs.get("seconds", 10))

    items.sort(key=cost, reverse=True)  # stable: the others keep their order


@pytest.fixture(scope="session", autouse=True)
def _shared_skeleton_fits(tmp_path_factory):
    """The test processes of one session share the keyframe fits they make (skelsph/skeleton_cache.py):
    the hand's skeleton and RBF fit (10-30 s) is made once, not once per test process and case variant."""
    os.environ.setdefault("SKELSPH_SKELETON_CACHE", str(_skeleton_folder(tmp_path_factory)))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def load():
    return load_case
