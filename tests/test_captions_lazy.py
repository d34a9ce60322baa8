"""Lazy captions: only the requested objects, once; the engine hook."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from captions_support import painted_frames
from sort3d.captions import LazyCaptioner, load_frames
from sort3d.captions.pipeline import ids_in_utterance
from sort3d.engine import ground


@pytest.fixture(scope="module")
def painted(tmp_path_factory):
    root = tmp_path_factory.mktemp("lazy") / "frames"
    scene, names, colors, cam, poses, rendered = painted_frames(root, 12, 14, seed=1)
    return scene, names, load_frames(root)


class CountingVLM:
    """A VLM stand-in that records which labels it was asked about (captions from the crop's mean colour)."""

    def __init__(self) -> None:
        self.asked: list[str] = []
        self.lock = threading.Lock()

    def caption_many(self, items, progress=None):
        with self.lock:
            self.asked += [lab for lab, _ in items]
        return [{"caption": f"The {lab} is seen.", "cached": False} for lab, _ in items]


def test_ensure_captions_only_the_given_ids_once(painted) -> None:
    scene, names, fs = painted
    vlm = CountingVLM()
    lazy = LazyCaptioner(fs, vlm=vlm)
    a, b = int(scene.ids[0]), int(scene.ids[1])
    s1 = lazy.ensure(scene, [a])
    assert lazy.captioned == 1 and vlm.asked == [scene.labels[0]]
    assert s1.captions[0] == f"The {scene.labels[0]} is seen." and s1.captions[1] is None
    assert scene.captions[0] is None  # the input scene is not modified
    s2 = lazy.ensure(scene, [a, b])
    assert lazy.captioned == 2 and len(vlm.asked) == 2  # a is not captioned again
    assert s2.captions[0] and s2.captions[1]
    s3 = lazy.ensure(scene, [b])
    assert len(vlm.asked) == 2 and s3.captions[0]  # earlier captions of the scene are kept
    assert lazy.ensure(scene, []).captions[:2] == s2.captions[:2]  # no new ids: the known captions


def test_existing_captions_are_not_replaced_by_default(painted) -> None:
    scene, names, fs = painted
    lazy = LazyCaptioner(fs, vlm=CountingVLM())
    from sort3d.captions.pipeline import apply_captions

    pre = apply_captions(scene, [])
    pre.captions[2] = "The box is from the map."
    out = lazy.ensure(pre, [int(scene.ids[2])])
    assert out.captions[2] == "The box is from the map." and lazy.captioned == 0


def test_prepare_takes_the_objects_the_request_names(painted) -> None:
    scene, names, fs = painted
    ids = ids_in_utterance(scene, "the chair next to the table")
    want = [int(i) for i, lab in zip(scene.ids, scene.labels, strict=True) if lab in ("chair", "table")]
    assert sorted(ids) == sorted(want)
    lazy = LazyCaptioner(fs)
    out = lazy.prepare(scene, "the chair next to the table")
    done = [int(i) for i, c in zip(scene.ids, out.captions, strict=True) if c]
    assert set(done) <= set(want) and len(done) >= 1


def test_engine_hook_captions_then_grounds(painted) -> None:
    scene, names, fs = painted
    # two chairs (rows 0 and 10) painted differently: the colour decides
    rows = [k for k, lab in enumerate(scene.labels) if lab == "chair"]
    assert len(rows) == 2 and names[rows[0]] != names[rows[1]]
    lazy = LazyCaptioner(fs)
    k = rows[1]
    res = ground(scene, f"the {names[k]} chair", captioner=lazy).to_dict()
    assert res["target_id"] == int(scene.ids[k])
    assert lazy.captioned == 2  # both chairs, nothing else
    res2 = ground(scene, f"the {names[rows[0]]} chair", captioner=lazy).to_dict()
    assert res2["target_id"] == int(scene.ids[rows[0]]) and lazy.captioned == 2
    assert np.isnan(scene.colors).all()  # the caller's scene is untouched
