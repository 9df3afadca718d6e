"""A folder of keyframe skeletons and RBF fits shared by the processes of one build (report, tests).

The skeletal-control effect keeps each keyframe's skeleton and fit, a pure function of the target and
the control's parameters, in the fit cache its simulation is built with (``SimulationInfo.fit_cache``,
keyed by those inputs; without one, a per-process memo of its own). The report runs the same hand in
several processes (its best configuration, the claims' uniform-gain run, ...), and each would fit it
again: 10-30 s per keyframe for a hand. When the environment names a folder (``SKELSPH_SKELETON_CACHE``),
``fit_cache`` gives the build a mapping that also reads and writes the folder, one pickle per key, so a
fit made by one process is loaded by the others. A file's name is the SHA-256 of the key and of the sources of ``reference/control`` (a changed
skeleton or fit code never reads an old file). The fit's timings travel with it: the set-up seconds a run
reports are those of the fit when it was made, and ``fits_reused`` counts the keyframes it did not make
(as for the in-process memo). The report uses a folder inside its runs folder; tests, one per session.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from collections.abc import MutableMapping
from pathlib import Path

ENV = "SKELSPH_SKELETON_CACHE"


def _code_digest() -> str:
    """The sources of reference/control and the versions of the libraries the fit calls."""
    from importlib.metadata import PackageNotFoundError, version

    import reference.control as control

    here = Path(control.__file__).parent
    libs = []
    for name in ("numpy", "scipy", "cvxpy", "vtk"):
        try:
            libs.append(f"{name}={version(name)}")
        except PackageNotFoundError:
            libs.append(f"{name}=-")
    return hashlib.sha256(b"".join(p.read_bytes() for p in sorted(here.glob("*.py"))) + ";".join(libs).encode()).hexdigest()


class FolderMemo(MutableMapping):
    """The in-process memo, backed by ``folder`` (a missing or unreadable file is a miss)."""

    def __init__(self, folder: Path, memory: dict | None = None):
        self.folder = Path(folder)
        self.memory = dict(memory or {})
        self.code = _code_digest()

    def _file(self, key: str) -> Path:
        return self.folder / (hashlib.sha256((self.code + key).encode()).hexdigest()[:32] + ".pkl")

    def __contains__(self, key) -> bool:
        if key in self.memory:
            return True
        try:
            self.memory[key] = pickle.loads(self._file(key).read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError):
            return False
        return True

    def __getitem__(self, key):
        if key not in self:
            raise KeyError(key)
        return self.memory[key]

    def __setitem__(self, key, value) -> None:
        self.memory[key] = value
        try:  # written under a temporary name, then renamed: a reader never sees half a file
            self.folder.mkdir(parents=True, exist_ok=True)
            tmp = self._file(key).with_suffix(f".{os.getpid()}.tmp")
            tmp.write_bytes(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
            os.replace(tmp, self._file(key))
        except (OSError, pickle.PicklingError, TypeError, AttributeError):  # a read-only or full disk, or an
            pass  # object that does not pickle: the memo still works in this process

    def __delitem__(self, key) -> None:
        self.memory.pop(key, None)
        self._file(key).unlink(missing_ok=True)

    def __iter__(self):
        return iter(self.memory)

    def __len__(self) -> int:
        return len(self.memory)


_MEMOS: dict[Path, FolderMemo] = {}  # one per folder in this process: its memory serves every build


def fit_cache() -> FolderMemo | None:
    """The fit cache a build passes to its simulation (SimulationInfo.fit_cache): the folder named by
    ``$SKELSPH_SKELETON_CACHE``, read and written through one memo per folder; None when unset (the
    control then keeps its own per-process memo)."""
    folder = os.environ.get(ENV)
    if not folder:
        return None
    folder = Path(folder)
    if folder not in _MEMOS:
        _MEMOS[folder] = FolderMemo(folder)
    return _MEMOS[folder]


def share_in(folder: Path) -> None:
    """Name ``folder`` for the processes this one starts from now on, unless a folder is named already."""
    os.environ.setdefault(ENV, str(folder))
