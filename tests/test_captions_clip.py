"""CLIP view scoring with a small randomly initialised open_clip model (no weights exist here).

Skipped when open_clip / torch are not installed, unless SORT3D_REQUIRE_CLIP=1 (CI), which turns the
skip into a failure.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from captions_support import painted_frames
from sort3d.captions.clip import ClipScorer
from sort3d.captions.errors import CaptionError
from sort3d.captions.frames import load_frames
from sort3d.captions.pipeline import CaptionOptions, caption_scene
from sort3d.captions.views import LEVELS

ARCH = "ViT-S-32-alt"  # the smallest open_clip architecture that builds in about a second on 2 cores

try:
    import open_clip  # noqa: F401
    import torch
except ImportError as e:  # pragma: no cover - depends on the environment
    if os.environ.get("SORT3D_REQUIRE_CLIP") == "1":
        raise RuntimeError(f"SORT3D_REQUIRE_CLIP=1 but open_clip / torch cannot be imported: {e}") from e
    pytest.skip(f"the clip extra is not installed ({e}); pip install 'sort3d[clip]'", allow_module_level=True)



@pytest.fixture(scope="module")
def scorer() -> ClipScorer:
    torch.manual_seed(0)
    return ClipScorer(ARCH, allow_random=True, threads=2)


@pytest.fixture(scope="module")
def painted(tmp_path_factory):
    root = tmp_path_factory.mktemp("clip") / "frames"
    scene, names, colors, cam, poses, rendered = painted_frames(root, 6, 10, seed=5)
    return scene, load_frames(root)


def test_similarity_shape_and_determinism(scorer: ClipScorer) -> None:
    crops = [np.full((30, 40, 3), c, np.uint8) for c in ((200, 35, 35), (45, 90, 200), (240, 240, 240))]
    a = scorer.similarity(crops, "chair")
    b = scorer.similarity(crops, "chair")
    assert a.shape == (3,) and np.isfinite(a).all()
    assert np.allclose(a, b)
    assert not np.allclose(a, scorer.similarity(crops, "refrigerator"))
    assert abs(a).max() <= scorer._scale + abs(scorer._bias) + 1e-4  # cosine x logit scale


def test_local_weights_file_is_loaded(scorer: ClipScorer, tmp_path: Path) -> None:
    path = tmp_path / "w.pt"
    torch.save(scorer._net.state_dict(), path)
    loaded = ClipScorer(ARCH, path)
    crops = [np.random.default_rng(0).integers(0, 255, (32, 32, 3), dtype=np.uint8)]
    assert np.allclose(loaded.similarity(crops, "lamp"), scorer.similarity(crops, "lamp"), atol=1e-4)
    assert loaded.describe()["random_init"] is False


def test_no_download_paths(tmp_path: Path) -> None:
    with pytest.raises(CaptionError, match="local weights"):
        ClipScorer(ARCH)
    with pytest.raises(CaptionError, match="does not exist"):
        ClipScorer(ARCH, tmp_path / "missing.pt")
    with pytest.raises(CaptionError, match="hub / directory schemas are not used"):
        ClipScorer("hf-hub:apple/DFN5B-CLIP-ViT-H-14-378", tmp_path / "x.pt")
    with pytest.raises(CaptionError, match="unknown open_clip architecture"):
        ClipScorer("ViT-Nope", allow_random=True)
    bad = tmp_path / "bad.pt"
    torch.save({"nothing": torch.zeros(1)}, bad)
    with pytest.raises(CaptionError, match="cannot load as"):
        ClipScorer(ARCH, bad)


def test_clip_reranks_the_geometric_candidates(scorer: ClipScorer, painted) -> None:
    scene, fs = painted
    opts = CaptionOptions(k=2, clip_candidates=4)
    _, rep = caption_scene(scene, fs, [int(i) for i in scene.ids[:2]], clip=scorer, options=opts)
    checked = 0
    for o in rep["objects"]:
        if not o["views"]:
            continue
        best = [max(v["clip"]) for v in o["views"]]
        assert best == sorted(best, reverse=True)  # views ordered by CLIP, not by geometry
        for v in o["views"]:
            assert len(v["clip"]) == 3 and v["level"] == LEVELS[int(np.argmax(v["clip"]))]
        # the kept views are the CLIP best of the geometric candidates: recompute independently
        from sort3d.captions.boxes import scene_boxes
        from sort3d.captions.views import crops, view_stats

        k = scene.index_of(o["id"])
        st = view_stats(fs, *scene_boxes(scene, [k]))
        cand = st.best(0, 4)
        sims = {int(fs.frame_ids[f]): float(scorer.similarity(crops(fs, f, st.bbox[0, f]), scene.labels[k]).max())
                for f in cand}
        want = sorted(sims, key=lambda f: -sims[f])[:2]
        assert [v["frame"] for v in o["views"]] == want
        checked += 1
    assert checked >= 2


def test_lazy_captioner_from_settings_uses_local_clip_weights(scorer: ClipScorer, painted, tmp_path: Path) -> None:
    """The settings of `sort3d serve / ros / ground --frames ... --clip-model --clip-weights`: the lazy
    captioner ranks views with the local weights (the same similarities as the scorer they came from)."""
    from sort3d.captions.config import CaptionerConfig

    scene, fs = painted
    path = tmp_path / "w.pt"
    torch.save(scorer._net.state_dict(), path)
    lazy = CaptionerConfig(frames=str(fs.root), clip_model=ARCH, clip_weights=str(path), k=2).lazy()
    assert lazy.clip is not None and lazy.clip.weights == str(path) and lazy.vlm is None
    oid = int(scene.ids[0])
    rep = lazy.ensure_report(scene, [oid])
    assert rep.captioned == [oid]
    (done,) = lazy.known(scene.scene_id)
    assert done.views and all(len(v["clip"]) == 3 for v in done.views)
    f = fs.frame_ids.index(done.views[0]["frame"])
    from sort3d.captions.views import crops

    bbox = np.array(done.views[0]["bbox"])
    want = scorer.similarity(crops(fs, f, bbox), scene.labels[0])
    assert np.allclose(done.views[0]["clip"], np.round(want, 4), atol=1e-3)
    with pytest.raises(CaptionError, match="go together"):
        CaptionerConfig(frames=str(fs.root), clip_model=ARCH)
