"""Where the built-in cases and their literature data live (package data), and the data-file reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skelsph.schema import CaseError

CASES_DIR = Path(__file__).parent / "cases"
DATA_DIR = CASES_DIR / "data"


def load_data(file: str, case_file: str, key: str) -> tuple[np.ndarray, str]:
    """A literature CSV from skelsph/cases/data (``#`` header lines hold source and convention)."""
    path = DATA_DIR / file
    if not path.exists():
        raise CaseError(case_file, key, file, f"reference data file not found in {DATA_DIR}")
    lines = path.read_text().splitlines()
    header = " ".join(line[1:].strip() for line in lines if line.startswith("#"))
    body = [line for line in lines if line.strip() and not line.startswith("#")][1:]  # drop column names
    try:
        data = np.loadtxt(body, delimiter=",", ndmin=2)
    except ValueError as exc:
        raise CaseError(case_file, key, file, f"reference data is not a numeric CSV ({exc})") from None
    return data, header
