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


# ------------------------------------------------------------------ the LLM engine: captions from the filter's ids
def _llm_cfg():
    from sort3d.llm.config import LLMConfig

    return LLMConfig(base_url="http://scripted.invalid/v1", model="scripted-model", backoff_base=0.0,
                     max_agent_steps=4, max_retries=0, cache_path=None)


def _pick_by_caption(colour: str, seen: list[str]):
    """A scripted reasoning turn: read the object list the model was shown and pick the chair whose
    caption names ``colour`` (so the pick is only right when the captions reached the reasoning stage)."""
    import json as _json

    def reply(request):
        user = [m for m in request["messages"] if m["role"] == "user"][-1]["content"]
        seen.append(user)
        listed = user.split("\nInstruction:", 1)[0]
        rows = _json.loads(listed[listed.index("[["):])  # [id, label, x, y, z, dx, dy, dz, (front), (caption)]
        pick = [r[0] for r in rows if r[1] == "chair" and isinstance(r[-1], str) and colour in r[-1]]
        return ("tool", "pick_object", {"object_id": pick[0] if pick else rows[0][0]})

    return reply


def test_llm_engine_captions_exactly_the_filtered_ids(painted) -> None:
    from sort3d.llm.testing import ScriptedProvider

    scene, names, fs = painted
    rows = [k for k, lab in enumerate(scene.labels) if lab == "chair"]
    chairs = [int(scene.ids[k]) for k in rows]
    k = rows[1]
    seen: list[str] = []
    lazy = LazyCaptioner(fs)
    # the model's filter keeps one chair; the recall net adds the other (same class): both are captioned
    script = [("text", '{"objects": ["chair"]}'), ("text", f'{{"ids": [{chairs[0]}]}}'),
              _pick_by_caption(names[k], seen)]
    res = ground(scene, f"the {names[k]} chair", engine="llm",
                 llm_config=ScriptedProvider(script, config=_llm_cfg())).to_dict()
    assert "captions" not in res  # no captioner: the result has no captions block
    script = [("text", '{"objects": ["chair"]}'), ("text", f'{{"ids": [{chairs[0]}]}}'),
              _pick_by_caption(names[k], seen)]
    res = ground(scene, f"the {names[k]} chair", engine="llm", captioner=lazy,
                 llm_config=ScriptedProvider(script, config=_llm_cfg())).to_dict()
    kept = sorted(res["filtered_ids"])
    assert kept == sorted(chairs)
    assert res["captions"]["stages"] == ["llm_filter"]
    assert res["captions"]["captioned"] == kept and res["captions"]["requested"] == kept
    assert lazy.captioned == len(kept)  # nothing but the kept ids
    assert res["target_id"] == int(scene.ids[k])  # the reasoning stage saw the captions
    assert "The chair is" in seen[-1] and "The chair is" not in seen[0]  # the run without a captioner saw none
    assert res["timing_ms"]["caption"] > 0 and any("captioned 2 object(s)" in n for n in res["notes"])
    # a later request reuses them: no new captions
    script = [("text", '{"objects": ["chair"]}'), ("text", f'{{"ids": {chairs}}}'),
              _pick_by_caption(names[rows[0]], seen)]
    res2 = ground(scene, f"the {names[rows[0]]} chair", engine="llm", captioner=lazy,
                  llm_config=ScriptedProvider(script, config=_llm_cfg())).to_dict()
    assert res2["captions"]["captioned"] == [] and res2["captions"]["reused"] == kept
    assert res2["target_id"] == int(scene.ids[rows[0]]) and lazy.captioned == len(kept)


def test_llm_engine_server_down_falls_back_with_utterance_captions(painted) -> None:
    from sort3d.llm.provider import ProviderError
    from sort3d.llm.testing import ScriptedProvider

    scene, names, fs = painted
    rows = [k for k, lab in enumerate(scene.labels) if lab == "chair"]
    k = rows[0]
    lazy = LazyCaptioner(fs)
    down = ProviderError("connection refused", reason="connection")
    res = ground(scene, f"the {names[k]} chair", engine="llm", captioner=lazy,
                 llm_config=ScriptedProvider([down, down, down], config=_llm_cfg())).to_dict()
    assert res["fallback"] is True
    assert res["captions"]["stages"] == ["utterance"]  # the filter never ran: the offline stand-in
    assert sorted(res["captions"]["captioned"]) == sorted(int(scene.ids[r]) for r in rows)
    assert res["target_id"] == int(scene.ids[k])  # the offline fallback used the captions


def test_caption_failure_is_an_error_of_the_result(painted, tmp_path) -> None:
    import shutil

    scene, names, fs = painted
    copy = tmp_path / "frames"
    shutil.copytree(fs.root, copy)
    lazy = LazyCaptioner(load_frames(copy))
    for p in (copy / "color").iterdir():
        p.write_bytes(b"not a jpeg")
    res = ground(scene, "the chair", captioner=lazy).to_dict()
    assert res["target_id"] is not None  # answered without the captions
    assert any(e.startswith("captions (utterance):") for e in res["errors"])
    assert res["captions"]["captioned"] == []


def test_moved_object_is_captioned_again(painted) -> None:
    import dataclasses

    scene, names, fs = painted
    lazy = LazyCaptioner(fs)
    a = int(scene.ids[0])
    lazy.ensure(scene, [a])
    assert lazy.ensure_report(scene, [a]).reused == [a]
    moved = dataclasses.replace(scene, obb_center=scene.obb_center.copy())
    moved.obb_center[0, 0] += 0.05
    rep = lazy.ensure_report(moved, [a])
    assert rep.captioned == [a] and lazy.captioned == 2


def test_hybrid_captions_the_request_then_the_escalated_filter(painted) -> None:
    from sort3d.llm.testing import ScriptedProvider

    scene, names, fs = painted
    rows = [k for k, lab in enumerate(scene.labels) if lab == "chair"]
    chairs = sorted(int(scene.ids[k]) for k in rows)
    lazy = LazyCaptioner(fs)
    seen: list[str] = []
    # "zorbly" is not understood offline: the hybrid engine escalates (filter = labels + the draft's ids)
    res = ground(scene, f"the zorbly {names[rows[1]]} chair", engine="hybrid", captioner=lazy,
                 llm_config=ScriptedProvider([_pick_by_caption(names[rows[1]], seen)], config=_llm_cfg())).to_dict()
    assert res["hybrid"]["escalated"] is True
    assert res["captions"]["stages"] == ["utterance", "llm_filter"]
    extra = sorted(set(res["filtered_ids"]) - set(chairs))
    assert res["captions"]["captioned"] == sorted(chairs + extra)  # the chairs by the first stage
    assert set(res["captions"]["reused"]) >= set(chairs)  # the second stage found them done
    assert lazy.captioned == len(chairs) + len(extra)  # plus whatever else the filter kept
    assert res["target_id"] == int(scene.ids[rows[1]]) and "The chair is" in seen[-1]


def test_bench_lazy_caption_small(tmp_path) -> None:
    import json as _json

    from typer.testing import CliRunner

    from sort3d.cli import app

    r = CliRunner().invoke(app, ["bench", "lazy-caption", "--objects", "10", "--frames", "10", "--queries", "6",
                                 "--work", str(tmp_path / "w"), "--out", str(tmp_path / "o.json")])
    assert r.exit_code == 0, r.output
    res = _json.loads((tmp_path / "o.json").read_text())
    assert res["requests_that_captioned"] + res["requests_that_reused"] == 6
    assert res["requests_that_captioned"] >= 1 and 0 < res["share_of_scene_captioned"] <= 1
    assert res["accuracy_unique_colour_label"] == 1.0  # painted colours are named exactly
    assert res["caption_ms_p50_captioning_requests"] > (res["caption_ms_p50_reusing_requests"] or 0)
    bad = CliRunner().invoke(app, ["bench", "lazy-caption", "--queries", "0"])
    assert bad.exit_code == 2 and "must be positive" in bad.output


def test_cli_ground_frames(painted, tmp_path) -> None:
    import json as _json

    from typer.testing import CliRunner

    from sort3d.cli import app
    from sort3d.scene.io_native import save_native

    scene, names, fs = painted
    save_native(scene, tmp_path / "s.json")
    k = [r for r, lab in enumerate(scene.labels) if lab == "chair"][1]
    r = CliRunner().invoke(app, ["ground", f"the {names[k]} chair", "--scene", str(tmp_path / "s.json"),
                                 "--frames", str(fs.root)])
    assert r.exit_code == 0, r.output
    out = _json.loads(r.stdout)
    assert out["target_id"] == int(scene.ids[k]) and out["captions"]["backend"] == "offline"
    r = CliRunner().invoke(app, ["ground", "the chair", "--scene", str(tmp_path / "s.json"), "--vlm-model", "x"])
    assert r.exit_code == 2 and "--vlm-model needs --frames DIR" in r.output
    bad = tmp_path / "empty"
    bad.mkdir()
    r = CliRunner().invoke(app, ["ground", "the chair", "--scene", str(tmp_path / "s.json"), "--frames", str(bad)])
    assert r.exit_code == 2 and "color" in r.output and "Traceback" not in r.output
