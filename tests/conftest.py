import os

# pytest-xdist runs one test process per core (`make test`: -n auto): numba's or BLAS's threads in each
# would oversubscribe the cores (a small run or a fit then takes many times longer). One thread per test
# process, for numba (read when numba is imported; with one thread its loops compile as plain loops,
# variants/numba/jit.py), BLAS and OpenMP (set here for subprocesses, limited here for this one); the
# benchmarks (not collected here) measure threads.
for _var in ("NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np
import pytest

from skelsph.case import load_case
from skelsph.studies.executor import share_the_cores

share_the_cores(int(os.environ["OPENBLAS_NUM_THREADS"]))  # numpy may have been imported before this file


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
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the workers' folders share this parent
    os.environ.setdefault("SKELSPH_SKELETON_CACHE", str(root / "skeleton_cache"))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def load():
    return load_case


def _whole_suite(config) -> bool:
    """The test run `make test` makes (no paths or -k given), in the controlling process."""
    return (not hasattr(config, "workerinput") and config.args_source != pytest.Config.ArgsSource.ARGS
            and not config.getoption("keyword") and not config.getoption("markexpr"))


def pytest_sessionstart(session):
    import time

    session.config._skelsph_t0 = time.perf_counter()


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """After the whole suite: its wall time in calibration units against the `make test` budget
    (skelsph/studies/calibration.py), the workload timed once the workers are done."""
    import time

    if not _whole_suite(config) or not hasattr(config, "_skelsph_t0"):
        return
    from skelsph.studies import calibration

    elapsed = time.perf_counter() - config._skelsph_t0
    verdict = calibration.budget_verdict("make test", {"tests": elapsed}, calibration.measure())
    terminalreporter.write_line(calibration.describe(verdict))
