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
