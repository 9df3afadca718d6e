"""The report page: built from a small set of saved runs, every image, video and link it references
exists; in headless Chromium no image fails to load; regressions between two summaries are flagged."""

import json
import os
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from skelsph.case import load_case
from skelsph.report.page import build_report, regressions
from skelsph.studies.throughput import measure_throughput
from skelsph.run import run_case

SMALL = {  # short runs: the page needs saved results, not passing ones
    "free_fall": {},
    "hydrostatic_column_2d": {"time.end": 0.05, "time.output_interval": 0.025},
    "sphere_keyframe_2d": {"time.end": 0.3, "time.output_interval": 0.1, "time.observe_interval": 0.1},
}


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            if a.get(key):
                self.refs.append((tag, a[key]))


def _local_refs(page: Path) -> list[tuple[str, str]]:
    p = _Refs()
    p.feed(page.read_text())
    return [(t, r) for t, r in p.refs if not r.startswith(("http:", "https:", "#", "mailto:"))]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    runs = root / "out" / "runs"
    for name, overrides in SMALL.items():
        run_case(load_case(name, tier="coarse", overrides=overrides), runs / name, progress=False)
    perf = measure_throughput({"2d_1k": ("dam_break_2d", 0.05715 / 16)}, steps=1, threads=(1,))
    from skelsph.studies import calibration

    budget = calibration.budget_verdict("make report", {"cases": 100.0, "faults": 20.0},
                                        {"unit_seconds": 2 * calibration.REFERENCE_UNIT_SECONDS})
    page = build_report(runs, root / "out", "coarse", previous=None, perf=perf, sweeps=[], movies=True, budget=budget)
    return page


@pytest.mark.xdist_group("report_page")  # one process builds the module's report fixture
def test_the_page_states_the_time_budget_in_calibration_units(report):
    """The budget's verdict on the page: each phase in seconds and units, the total against the budget in
    units (here a machine twice as slow as the reference one: 120 s are 29 units of 439)."""
    text = report.read_text()
    assert "Time budget (make report)" in text and "calibration units" in text
    assert "120 s = 29.27 units, met" in text


@pytest.mark.xdist_group("report_page")  # one process builds the module's report fixture
def test_every_reference_exists(report):
    out = report.parent
    assert (out / "how_it_works.html").exists()
    for page in (report, out / "how_it_works.html"):
        refs = _local_refs(page)
        assert refs, f"{page.name} references nothing"
        missing = [r for _, r in refs if not (out / r.split("#")[0]).exists()]
        assert not missing, f"{page.name}: missing {missing}"
    index_refs = dict((r, t) for t, r in _local_refs(report))
    assert any(r.endswith(".mp4") for r in index_refs), "no movie on the page"
    assert "sphere_keyframe_2d_strip.png" in index_refs and "control_reeb_graphs.png" in index_refs
    assert "scaling.png" in index_refs and "hydrostatic_pressure.png" in index_refs
    for case in SMALL:  # each run's directory, resolved case and metrics are linked
        assert f"runs/{case}/metrics.json" in index_refs and f"runs/{case}/case.toml" in index_refs
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["cases"]) == set(SMALL) and summary["provenance"]["tier"] == "coarse"


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


@pytest.mark.xdist_group("report_page")  # one process builds the module's report fixture
@pytest.mark.skipif(_chromium() is None, reason="no chromium on this machine (.ci/run installs the Debian package)")
def test_page_loads_in_headless_chromium(report, tmp_path):
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--no-first-run", "--allow-file-access-from-files",
             f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000"]
    url = report.resolve().as_uri()
    env = {**os.environ, "DBUS_SESSION_BUS_ADDRESS": "/dev/null"}
    dom = subprocess.run([_chromium(), *flags, "--dump-dom", url], capture_output=True, text=True, timeout=180, env=env)
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert 'data-broken-images="0"' in dom.stdout, "an image failed to load (or the load handler never ran)"
    n_images = int(dom.stdout.split('data-images="')[1].split('"')[0])
    assert n_images == sum(t == "img" for t, _ in _local_refs(report)) >= 5
    shot = tmp_path / "page.png"
    r = subprocess.run([_chromium(), *flags, "--window-size=1300,4000", "--hide-scrollbars", f"--screenshot={shot}", url],
                       capture_output=True, text=True, timeout=180, env=env)
    assert r.returncode == 0 and shot.exists(), r.stderr[-2000:]
    import matplotlib.image

    img = matplotlib.image.imread(shot)
    assert img.shape[0] == 4000 and img.std() > 0.05, "the screenshot is blank"


def _summary(value, passed=True, wall=10.0):
    return {"cases": {"c": {"variant": "numba", "passed": passed, "wall_seconds": wall,
                            "metrics": {"err": {"value": value, "passed": passed}}}},
            "performance": {"rows": []}, "provenance": {"commit": "x", "date": "d"}}


def test_regressions_flag_changes_beyond_the_thresholds():
    assert regressions(_summary(1.0), None) == []
    assert regressions(_summary(1.05), _summary(1.0)) == []  # 5 %: below the 10 % threshold
    flags = regressions(_summary(1.2), _summary(1.0))
    assert [f["what"] for f in flags] == ["err"] and flags[0]["change"] == "+20.0%"
    flags = regressions(_summary(1.0, passed=False), _summary(1.0))
    assert flags[0]["change"] == "now FAILS" and flags[0]["severity"] == "fail"
    flags = regressions(_summary(1.0, wall=14.0), _summary(1.0, wall=10.0))
    assert [f["what"] for f in flags] == ["wall time (s)"]


def test_a_run_that_passed_only_by_the_reference_is_flagged():
    cur = _summary(1.0)
    cur["cases"]["c"]["first_attempt"] = {"variant": "numba", "passed": False}
    flags = regressions(cur, _summary(1.0))
    assert [f["severity"] for f in flags] == ["fail"] and "only when rerun with the reference" in flags[0]["change"]


def test_from_results_takes_one_run_folder_named_anyhow_and_hides_empty_sections(tmp_path):
    """`report --from-results` on the folder `skelsph run` writes (CASE-TIER): the page has that run, and
    sections with nothing to show (stability, control, the paper's figures) are left out."""
    from skelsph.report.page import run_report

    run = tmp_path / "free_fall-coarse"
    run_case(load_case("free_fall", tier="coarse"), run, progress=False, frames=False)
    metrics = json.loads((run / "metrics.json").read_text())
    metrics["reference_rerun"] = "skipped: 5.09e+07 particle-steps"  # as page._run_case records it
    (run / "metrics.json").write_text(json.dumps(metrics))
    assert run_report("coarse", tmp_path / "page", from_results=run, perf=False, movies=False) == 0
    html = (tmp_path / "page" / "index.html").read_text()
    summary = json.loads((tmp_path / "page" / "summary.json").read_text())
    assert list(summary["cases"]) == ["free_fall"]
    assert "the reference's rerun skipped: 5.09e+07 particle-steps" in html  # a kept compiled verdict says so
    assert summary["cases"]["free_fall"]["reference_rerun"].startswith("skipped")
    for hidden in ('id="stability"', 'id="control"', 'id="paper"', 'id="validation"'):
        assert hidden not in html, hidden
    assert 'id="summary"' in html


@pytest.mark.parametrize("n_particles,iterations,reruns", [(1000, None, True), (10**6, None, False),
                                                       (1000, 10.0, True), (1000, 25.0, False)])
def test_a_failed_fast_run_is_rerun_with_the_reference_only_within_the_budget(monkeypatch, tmp_path, n_particles,
                                                                              iterations, reruns):
    """1e6 particle-steps rerun, 1e9 do not; with DFSPH each Jacobi iteration is a pass over the pairs:
    1e6 x (1 + 10 + 1) = 1.2e7 rerun, 1e6 x (1 + 25 + 1) = 2.7e7 do not (REFERENCE_RERUN_MAX 2e7)."""
    import skelsph.run
    from skelsph.report import page

    calls = []

    def fake_run_case(case, out, variant="reference", **kw):
        calls.append(variant)
        Path(out).mkdir(parents=True, exist_ok=True)
        out = {"passed": variant == "reference", "metrics": {}, "wall_seconds": 1.0, "n_particles": n_particles,
               "n_steps": 1000, "particle_steps_per_second": 1e6}
        if iterations is not None:
            out["pressure_solver"] = {"density_iterations_per_step": iterations, "divergence_iterations_per_step": 1.0}
        return out

    monkeypatch.setattr(skelsph.run, "run_case", fake_run_case)
    r = page._run_case("free_fall", "coarse", str(tmp_path), ("numba", False), 1)
    assert calls == (["numba", "reference"] if reruns else ["numba"])
    assert ("first_attempt" in r) == reruns and ("reference_rerun" in r) != reruns
    assert json.loads((tmp_path / "free_fall" / "metrics.json").read_text())["passed"] == reruns
