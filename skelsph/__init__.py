"""skelsph, the suite: cases as data, building and running them, validators, studies, the report and the CLI.

The physics is the reference implementation in :mod:`reference` (it imports nothing of this package);
faster implementations of it are in :mod:`variants`, reached through :mod:`variants`' registry.

Import names: the distribution installs three top-level packages, ``skelsph``, ``reference`` and
``variants``, side by side (the repository's layout, so the oracle stays importable on its own). A
``reference`` or ``variants`` found elsewhere on the path (another distribution's, or a folder of that
name in the working directory) would run other physics under skelsph's name, so importing skelsph
refuses it with both paths (:func:`check_import_names`).
"""

from __future__ import annotations

__version__ = "0.1.0"

OWN_PACKAGES = ("reference", "variants")


def check_import_names() -> None:
    """Raise ImportError unless ``reference`` and ``variants`` resolve to the folders beside this package."""
    import importlib.util
    from pathlib import Path

    home = Path(__file__).resolve().parent.parent
    for name in OWN_PACKAGES:
        spec = importlib.util.find_spec(name)
        where = [Path(p).resolve() for p in (spec.submodule_search_locations or [])] if spec else []
        if home / name not in where:
            found = ", ".join(map(str, where)) or (spec.origin if spec else "nowhere")
            raise ImportError(f"skelsph needs its own top-level package {name!r} ({home / name}), but "
                              f"'import {name}' finds {found}: another package or folder of that name comes first on "
                              f"the path; run from another folder or install skelsph in its own virtual environment")


check_import_names()
