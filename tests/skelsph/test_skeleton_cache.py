"""The keyframe fits shared through a folder (skelsph/skeleton_cache.py): a second process loads the
first one's fit, equal to a fresh one, with the timings of when it was made; another code or another key
never reads it."""

import numpy as np

from skelsph import skeleton_cache


def _sphere_key_and_skeleton():
    from reference.control.pipeline import skeletonise
    from reference.control.targets import make_target

    target = make_target({"type": "sphere", "center": [0.0, 0.0], "radius": 0.05}, 2)
    return "sphere-2d-key", skeletonise(target, 0.01, 1000.0, 0.03, 0.01, 0.03, 0.0)


def test_a_fit_made_once_is_loaded_by_another_process(tmp_path, monkeypatch):
    key, sk = _sphere_key_and_skeleton()
    first = skeleton_cache.FolderMemo(tmp_path)
    assert key not in first
    first[key] = sk
    files = list(tmp_path.glob("*.pkl"))
    assert len(files) == 1 and not list(tmp_path.glob("*.tmp"))
    second = skeleton_cache.FolderMemo(tmp_path)  # a new process: an empty memory, the same folder
    assert key in second
    loaded = second[key]
    assert np.array_equal(loaded.fit.weights, sk.fit.weights)
    assert np.array_equal(loaded.particles.position, sk.particles.position)
    assert loaded.timings == sk.timings  # the set-up seconds of when the fit was made
    assert "other-key" not in second
    monkeypatch.setattr(skeleton_cache, "_code_digest", lambda: "changed control code")
    assert key not in skeleton_cache.FolderMemo(tmp_path)  # a changed skeleton or fit code misses
    monkeypatch.undo()
    assert key in skeleton_cache.FolderMemo(tmp_path)
    files[0].write_bytes(b"not a pickle")
    assert key not in skeleton_cache.FolderMemo(tmp_path)  # an unreadable file is a miss, not an error


def test_the_build_passes_its_fit_cache_and_replaces_no_global(tmp_path, monkeypatch):
    """The fit cache is explicit state: a build hands it to the control through SimulationInfo (the folder
    of $SKELSPH_SKELETON_CACHE by default, one memo per folder); the reference's own memo is left alone."""
    from reference.effects import skeletal_control
    from skelsph.build import build
    from skelsph.case import load_case

    before = dict(skeletal_control.PROCESS_FITS)
    monkeypatch.delenv(skeleton_cache.ENV, raising=False)
    assert skeleton_cache.fit_cache() is None
    monkeypatch.setenv(skeleton_cache.ENV, str(tmp_path))
    memo = skeleton_cache.fit_cache()
    assert isinstance(memo, skeleton_cache.FolderMemo) and memo.folder == tmp_path and skeleton_cache.fit_cache() is memo
    mine: dict = {}
    sim = build(load_case("sphere_keyframe_2d"), fit_cache=mine)
    control = sim.effect("skeletal_control")
    assert control._fits is mine and len(mine) >= 2  # one skeleton and fit per distinct keyframe target
    assert skeletal_control.PROCESS_FITS == before
