"""Every docstring reference to equations.md resolves inside the repository (docs/equations.md): each
section sign §N or §N.M names a heading of it, each AN a row of its table of open ambiguities."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_equations_reference_resolves():
    text = (ROOT / "docs" / "equations.md").read_text()
    sections = set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)[. ]", text, flags=re.M))
    rows = set(re.findall(r"^\| (A\d+) \|", text, flags=re.M))
    assert {"0", "5", "6.4", "7.3"} <= sections and {"A1", "A5"} <= rows
    missing = []
    for path in [*ROOT.glob("reference/**/*.py"), *ROOT.glob("variants/**/*.py"), *ROOT.glob("skelsph/**/*.py")]:
        for ref in re.findall(r"equations\.md((?:[ ,;(]*(?:§\d+(?:\.\d+)?|A\d+))+)", path.read_text()):
            for sec in re.findall(r"§(\d+(?:\.\d+)?)", ref):
                if sec not in sections:
                    missing.append((path.name, f"§{sec}"))
            for row in re.findall(r"A\d+", ref):
                if row not in rows:
                    missing.append((path.name, row))
    assert not missing, missing


def test_the_readme_is_a_front_page_not_a_log():
    """At most 10,000 characters; its first two commands set up and run the main job, then the tests; no
    dates, UTC times or commit hashes (measured figures live in the generated pages)."""
    text = (ROOT / "README.md").read_text()
    assert len(text) <= 10_000, len(text)
    commands = re.findall(r"^(make \w+)", text, flags=re.M)
    assert commands[:2] == ["make report", "make test"], commands
    assert not re.search(r"\b20\d\d-[01]\d-[0-3]\d\b", text), "a date"
    assert not re.search(r"\b\d{1,2}:\d{2}( UTC)?\b", text), "a time of day"
    hashes = [w for w in re.findall(r"\b[0-9a-f]{7,40}\b", text) if re.search(r"\d", w) and re.search(r"[a-f]", w)]
    assert not hashes, hashes


def test_the_metadata_names_the_one_version_and_the_package_is_typed():
    """CITATION.cff cites the version skelsph/__init__.py defines; the wheel ships py.typed."""
    import tomllib

    import skelsph

    root = Path(__file__).resolve().parents[1]
    cff = (root / "CITATION.cff").read_text()
    assert f'version: "{skelsph.__version__}"' in cff
    project = tomllib.loads((root / "pyproject.toml").read_text())
    assert "py.typed" in project["tool"]["setuptools"]["package-data"]["skelsph"]
    assert (root / "skelsph" / "py.typed").exists()
    assert {"keywords", "classifiers", "authors"} <= set(project["project"])


def test_case_headers_are_short_and_the_code_holds_no_dated_notes():
    """A case file's header states the case (at most 15 lines); measurement stories live in docs/notes/.
    No date in the code or the case files: a measurement's date belongs to the page that shows it."""
    long = {p.name: n for p in ROOT.glob("skelsph/cases/**/*.toml")
            if (n := next(i for i, line in enumerate(p.read_text().splitlines() + [""]) if not line.startswith("#"))) > 15}
    assert not long, long
    dated = [f"{p.relative_to(ROOT)}:{i + 1}" for p in [*ROOT.glob("reference/**/*.py"), *ROOT.glob("variants/**/*.py"),
                                                         *ROOT.glob("skelsph/**/*.py"), *ROOT.glob("skelsph/cases/**/*.toml")]
             for i, line in enumerate(p.read_text().splitlines()) if re.search(r"\b20\d\d-[01]\d-[0-3]\d\b", line)]
    assert not dated, dated


def test_the_docs_build_strictly_from_a_plain_mkdocs_build(tmp_path):
    """`mkdocs build --strict` alone (its hook writes the generated pages); math is rendered by MathJax,
    the CLI page lists every subcommand and the API page documents run_case."""
    import shutil
    import subprocess
    import sys

    import pytest

    pytest.importorskip("mkdocstrings", reason="the docs extra (pip install 'skelsph[docs]') is not installed; "
                        "make test installs it, so only a partial install skips the docs build")
    mkdocs = shutil.which("mkdocs", path=str(Path(sys.executable).parent))
    out = subprocess.run([mkdocs, "build", "--strict", "--quiet", "--site-dir", str(tmp_path / "site")], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    site = tmp_path / "site"
    assert 'class="arithmatex"' in (site / "equations" / "index.html").read_text()
    cli = (site / "cli" / "index.html").read_text()
    from skelsph.cli import build_parser

    commands = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction").choices
    assert all(f'id="{name}"' in cli for name in commands), [n for n in commands if f'id="{n}"' not in cli]
    assert "Run <code>case</code> to its end time" in (site / "api" / "index.html").read_text()
