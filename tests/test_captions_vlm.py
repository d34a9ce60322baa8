"""The VLM path against a local OpenAI-compatible server started here (no real VLM is run): the
server answers with a caption computed from the crop's pixels."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from captions_support import FakeVLM, fake_vlm_server, painted_frames
from sort3d.captions.errors import CaptionError
from sort3d.captions.frames import load_frames
from sort3d.captions.pipeline import caption_scene
from sort3d.captions.vlm import VLMCaptioner, VLMConfig, clean_caption


@pytest.fixture()
def server() -> Iterator[tuple[str, FakeVLM]]:
    with fake_vlm_server() as got:
        yield got


@pytest.fixture(scope="module")
def painted(tmp_path_factory):
    root = tmp_path_factory.mktemp("vlm") / "frames"
    scene, names, colors, cam, poses, rendered = painted_frames(root, 10, 12, seed=4)
    return scene, names, load_frames(root)


def test_vlm_captions_and_colour_names(server, painted, tmp_path: Path) -> None:
    url, state = server
    scene, names, fs = painted
    vlm = VLMCaptioner(VLMConfig(base_url=url, model="fake-vl", api_key="k", cache_path=str(tmp_path / "c.sqlite")))
    new, rep = caption_scene(scene, fs, vlm=vlm)
    done = [o for o in rep["objects"] if o["caption"]]
    assert done and len(state.requests) == len(done)
    r0 = state.requests[0]
    assert r0["path"] == "/v1/chat/completions" and r0["auth"] == "Bearer k"
    assert r0["body"]["model"] == "fake-vl"
    assert "colour, material, shape" in r0["body"]["messages"][1]["content"][0]["text"]
    right = 0
    for o in done:
        k = scene.index_of(o["id"])
        assert o["backend"] == "vlm"
        assert re.fullmatch(rf"The {scene.labels[k]} is [a-z ]+, plastic, boxy\.", o["caption"])  # first sentence only
        assert new.captions[k] == o["caption"]
        right += o["color_names"][:1] == [names[k]]
    assert right >= 0.9 * len(done)
    # second run: every caption from the cache, no request
    n = len(state.requests)
    vlm2 = VLMCaptioner(VLMConfig(base_url=url, model="fake-vl", cache_path=str(tmp_path / "c.sqlite")))
    new2, rep2 = caption_scene(scene, fs, vlm=vlm2)
    assert len(state.requests) == n and vlm2.requests == 0
    assert new2.captions == new.captions and all(o["colors"]["cached"] for o in rep2["objects"] if o["caption"])
    # another model name is another cache key
    vlm3 = VLMCaptioner(VLMConfig(base_url=url, model="other-vl", cache_path=str(tmp_path / "c.sqlite")))
    caption_scene(scene, fs, [int(done[0]["id"])], vlm=vlm3)
    assert len(state.requests) == n + 1


def test_vlm_requests_run_concurrently(server, painted) -> None:
    url, state = server
    state.delay = 0.2
    scene, _, fs = painted
    vlm = VLMCaptioner(VLMConfig(base_url=url, model="m", concurrency=4, batch_size=8))
    caption_scene(scene, fs, vlm=vlm)
    assert state.max_active >= 2


def test_vlm_retries_then_succeeds(server) -> None:
    url, state = server
    state.fail = [503, 429]
    vlm = VLMCaptioner(VLMConfig(base_url=url, model="m", max_retries=2))
    crop = np.full((20, 20, 3), (200, 35, 35), np.uint8)
    assert vlm.caption_one("box", crop)["caption"] == "The box is red, plastic, boxy."
    assert len(state.requests) == 3


@pytest.mark.parametrize(("fail", "match"), [([400], "HTTP 400"), ([500, 500, 500], "HTTP 500")])
def test_vlm_http_errors_are_clear(server, fail, match) -> None:
    url, state = server
    state.fail = list(fail)
    vlm = VLMCaptioner(VLMConfig(base_url=url, model="m", max_retries=2))
    with pytest.raises(CaptionError, match=match):
        vlm.caption_one("box", np.zeros((8, 8, 3), np.uint8))


@pytest.mark.parametrize(("raw", "match"), [(b"not json", "did not answer with JSON"), (b'{"choices": []}', "no choices"),
                                            (b'{"choices": [{"message": {"content": "  "}}]}', "empty caption")])
def test_vlm_bad_answers(server, raw, match) -> None:
    url, state = server
    state.raw = raw
    with pytest.raises(CaptionError, match=match):
        VLMCaptioner(VLMConfig(base_url=url, model="m")).caption_one("box", np.zeros((8, 8, 3), np.uint8))


def test_vlm_unreachable() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    vlm = VLMCaptioner(VLMConfig(base_url=f"http://127.0.0.1:{port}/v1", model="m", max_retries=0, timeout=2))
    with pytest.raises(CaptionError, match="cannot reach the VLM server"):
        vlm.caption_one("box", np.zeros((8, 8, 3), np.uint8))


def test_vlm_config_validation() -> None:
    with pytest.raises(CaptionError, match="http"):
        VLMConfig(base_url="127.0.0.1:8000", model="m")
    with pytest.raises(CaptionError, match="model name is empty"):
        VLMConfig(base_url="http://x", model=" ")
    with pytest.raises(CaptionError, match="concurrency"):
        VLMConfig(base_url="http://x", model="m", concurrency=0)


def test_clean_caption() -> None:
    assert clean_caption('"The chair is black, leather." Extra.', "chair") == "The chair is black, leather."
    assert clean_caption("<think>hmm</think>The cup is red", "cup") == "The cup is red"
    with pytest.raises(CaptionError):
        clean_caption(None, "cup")


def test_cli_vlm_flags(server, painted, tmp_path: Path, monkeypatch) -> None:
    from typer.testing import CliRunner

    from sort3d.cli import app
    from sort3d.scene.io_native import load_native, save_native

    url, state = server
    scene, names, fs = painted
    save_native(scene, tmp_path / "s.json")
    monkeypatch.setenv("MY_VLM_KEY", "secret")
    args = ["caption", "--scene", str(tmp_path / "s.json"), "--frames", str(fs.root), "--out", str(tmp_path / "o.json"),
            "--vlm-base-url", url, "--vlm-model", "fake-vl", "--vlm-api-key-env", "MY_VLM_KEY",
            "--vlm-cache", str(tmp_path / "c.sqlite"), "--vlm-concurrency", "2", "--objects", str(int(scene.ids[0]))]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    assert len(state.requests) == 1 and state.requests[0]["auth"] == "Bearer secret"
    out = load_native(tmp_path / "o.json", estimate_free=False)
    assert out.captions[0].endswith(", plastic, boxy.")
    r2 = CliRunner().invoke(app, args)
    assert r2.exit_code == 0 and len(state.requests) == 1  # cached
    state.fail = [401]
    r3 = CliRunner().invoke(app, [*args[:-2], "--objects", str(int(scene.ids[1]))])
    assert r3.exit_code == 2 and "HTTP 401" in r3.output


def test_progress_counts_every_object_once(server, painted) -> None:
    """The progress bar of `sort3d caption` advances by the callback: one step per object, with the
    offline captioner (per object) and with the VLM (per batch), objects not visible included."""
    import dataclasses

    url, state = server
    scene, names, fs = painted
    far = dataclasses.replace(scene, obb_center=scene.obb_center.copy(), aabb_min=scene.aabb_min.copy(),
                              aabb_max=scene.aabb_max.copy())
    far.obb_center[0] += 100.0  # object 0 far outside the room: in no frame
    far.aabb_min[0] += 100.0
    far.aabb_max[0] += 100.0
    for vlm in (None, VLMCaptioner(VLMConfig(base_url=url, model="fake-vl", batch_size=3))):
        steps: list[int] = []
        _, rep = caption_scene(far, fs, vlm=vlm, progress=steps.append)
        assert sum(steps) == far.n
        assert rep["objects"][0]["caption"] is None and rep["objects"][0]["note"].startswith("not visible")
        if vlm is not None:
            assert max(steps) == 3 and len(state.requests) == far.n - 1  # batches of 3; no request for object 0


def test_lazy_captions_fall_back_to_offline_while_the_vlm_is_down(server, painted) -> None:
    from sort3d.captions.pipeline import LazyCaptioner
    from sort3d.engine import ground

    url, state = server
    scene, names, fs = painted
    rows = [k for k, lab in enumerate(scene.labels) if lab == scene.labels[0]]
    lazy = LazyCaptioner(fs, vlm=VLMCaptioner(VLMConfig(base_url=url, model="fake-vl", max_retries=0)))
    state.fail = [503] * len(rows)
    res = ground(scene, f"the {scene.labels[0]}", captioner=lazy).to_dict()
    assert any("the VLM failed, offline captions used" in e and "HTTP 503" in e for e in res["errors"])
    assert res["captions"]["captioned"] == sorted(int(scene.ids[k]) for k in rows)
    assert lazy.known(scene.scene_id) == []  # not kept: the next request asks the VLM again
    res2 = ground(scene, f"the {scene.labels[0]}", captioner=lazy).to_dict()
    assert not res2["errors"] and res2["captions"]["captioned"] == res["captions"]["captioned"]
    assert all(r.backend == "vlm" for r in lazy.known(scene.scene_id))
