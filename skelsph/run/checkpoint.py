"""Checkpoints as explicit state: arrays and plain values, never a pickle of the object graph.

``checkpoint.npz`` holds the Simulation's ``state_dict()`` (particle arrays, time, counters, the
integrator's cache, each effect's and constraint's own state) and each tracker's bookkeeping, with the
case hash and the commit that wrote it; arrays are npz entries, everything else one JSON entry. A resume
builds the Simulation afresh from the run's case.toml and loads this state into it, so a checkpoint
survives any refactor that keeps the state's names.
"""

from __future__ import annotations

import io
import json

import numpy as np

from skelsph.schema import CaseError

from skelsph.output import atomic_write_bytes

CHECKPOINT = "checkpoint.npz"
CHECKPOINT_FORMAT = 2


def _encode(obj, arrays: dict):
    if isinstance(obj, np.ndarray):
        key = f"a{len(arrays)}"
        arrays[key] = obj
        return {"__array__": key}
    if isinstance(obj, dict):
        return {str(k): _encode(v, arrays) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v, arrays) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _decode(obj, arrays):
    if isinstance(obj, dict):
        if set(obj) == {"__array__"}:
            return np.array(arrays[obj["__array__"]])
        return {k: _decode(v, arrays) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v, arrays) for v in obj]
    return obj


def write_checkpoint(path, content: dict) -> None:
    """Write ``content`` (nested dicts/lists of arrays and plain values) atomically."""
    arrays: dict[str, np.ndarray] = {}
    meta = json.dumps({"format": CHECKPOINT_FORMAT, "content": _encode(content, arrays)})
    buf = io.BytesIO()
    np.savez(buf, __meta__=np.array(meta), **arrays)
    atomic_write_bytes(path, buf.getvalue())


def read_checkpoint(path) -> dict:
    """The content ``write_checkpoint`` wrote; a CaseError naming the file for anything else."""
    where = str(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["__meta__"]))
            arrays = {k: z[k] for k in z.files if k != "__meta__"}
    except Exception as exc:  # a truncated or foreign file: numpy and zipfile raise several types
        raise CaseError(where, "checkpoint", path.name, f"cannot be read ({type(exc).__name__}: {exc})") from None
    if meta.get("format") != CHECKPOINT_FORMAT:
        raise CaseError(where, "format", meta.get("format"), f"unknown checkpoint format (expected {CHECKPOINT_FORMAT})")
    return _decode(meta["content"], arrays)
