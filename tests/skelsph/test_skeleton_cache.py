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


def test_install_replaces_the_memo_only_when_a_folder_is_named(tmp_path, monkeypatch):
    from reference.effects import skeletal_control

    monkeypatch.setattr(skeletal_control, "_SKELETONS", {"kept": 1})
    monkeypatch.delenv(skeleton_cache.ENV, raising=False)
    skeleton_cache.install()
    assert skeletal_control._SKELETONS == {"kept": 1}
    monkeypatch.setenv(skeleton_cache.ENV, str(tmp_path))
    skeleton_cache.install()
    memo = skeletal_control._SKELETONS
    assert isinstance(memo, skeleton_cache.FolderMemo) and memo.folder == tmp_path and memo["kept"] == 1
    skeleton_cache.install()
    assert skeletal_control._SKELETONS is memo  # idempotent
