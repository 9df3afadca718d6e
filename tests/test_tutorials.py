"""The tutorials work as written: the add-a-case tutorial's commands are run in an empty folder (its
cases are seconds long); the commands of the others (hours of simulation) are parsed by the command line
and name cases that exist."""

import json
import os
import re
import shlex
import subprocess
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest
import tomli_w
import tomllib

from skelsph.case import available_cases, load_case
from skelsph.cli import build_parser
from skelsph.run import run_case
from skelsph.validators import VALIDATORS, resolve_validator
from skelsph.validators.stability import Stability

TUTORIALS = Path(__file__).resolve().parents[1] / "docs" / "tutorials"


def blocks(page: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", (TUTORIALS / page).read_text(), flags=re.M | re.S)


@pytest.mark.slow(seconds=12)
def test_the_add_a_case_tutorial_runs_as_written(tmp_path, monkeypatch):
    script = "set -e\n" + "\n".join(blocks("add-a-case.md", "bash"))
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    out = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    monkeypatch.setattr(sys, "path", list(sys.path))  # loading it imports the tutorial's my_checks from its folder:
    monkeypatch.setitem(sys.modules, "my_checks", None)  # both are put back after the test
    del sys.modules["my_checks"]
    assert load_case(tmp_path / "my_box.toml", tier=None).name == "my_box"
    metrics = json.loads((tmp_path / "runs" / "my_box" / "metrics.json").read_text())
    energy = metrics["metrics"]["energy_growth_max"]
    assert energy["unit"] == "1" and energy["meaning"].startswith("max over the run of (KE + PE)")
    assert energy["passed"] and metrics["verdict"] == "passed"
    assert "energy_growth_max" in out.stdout


def test_a_measure_declares_its_unit_and_meaning(tmp_path):
    """The observables snippet of the tutorial, on the free-fall case: its unit and meaning reach metrics.json."""
    snippet = next(b for b in blocks("add-a-case.md", "toml") if 'type = "observables"' in b)
    data = tomllib.loads(next(p for p in available_cases() if p.stem == "free_fall").read_text())
    data["case"]["name"] = "my_fall"
    data["validation"] = tomllib.loads(snippet)["validation"]
    data["validation"]["measures"][0]["from_time"] = 0.0
    (tmp_path / "my_fall.toml").write_text(tomli_w.dumps(data))
    result = run_case(load_case(tmp_path / "my_fall.toml", tier=None), tmp_path / "run", frames=False, progress=False)
    late = result["metrics"]["late_speed"]
    assert (late["unit"], late["meaning"]) == ("m/s", "largest particle speed after 0.5 s")
    # thrown at v0 = (1, 2) m/s: the largest speed is the last, |(1, 2 - g t)| at t = 0.5 s
    assert late["value"] == pytest.approx((1.0 + (2.0 - 9.81 * 0.5) ** 2) ** 0.5, rel=1e-9)


def test_a_validator_from_an_entry_point_is_found_by_name(monkeypatch):
    class FromAPackage(Stability):
        pass

    monkeypatch.setitem(sys.modules, "my_pkg_checks", type(sys)("my_pkg_checks"))
    sys.modules["my_pkg_checks"].FromAPackage = FromAPackage
    monkeypatch.setattr("importlib.metadata.entry_points", lambda group: [
        EntryPoint("from_a_package", "my_pkg_checks:FromAPackage", group)] if group == "skelsph.validators" else [])
    try:
        assert resolve_validator("from_a_package", "my.toml") is FromAPackage
    finally:
        VALIDATORS.pop("from_a_package", None)


def _commands(page: str) -> list[str]:
    lines = []
    for block in blocks(page, "(?:bash|sh|console)?"):
        for line in block.replace("\\\n", " ").splitlines():
            for part in line.split("&&"):
                part = part.split(" #")[0].strip()
                if part.startswith("skelsph "):
                    lines.append(part)
    return lines


@pytest.mark.parametrize("page", ["paper-figures.md", "regressions.md"])
def test_the_long_tutorials_commands_parse_and_name_real_cases(page):
    commands = _commands(page)
    assert commands, page
    parser = build_parser()
    names = {p.stem for p in available_cases()}
    for command in commands:
        try:
            args = parser.parse_args(shlex.split(command)[1:])
        except SystemExit:
            pytest.fail(f"{page}: {command!r} does not parse")
        named = [args.case] if getattr(args, "case", None) else list(getattr(args, "cases", None) or [])
        assert set(named) <= names, (page, command, set(named) - names)
