"""The object filter: two scripted queries, JSON-only parsing, id validation and the recall net."""

from __future__ import annotations

import pytest

from sort3d.llm.config import LLMConfig
from sort3d.llm.filter import filter_objects, head_candidates, recall_net
from sort3d.llm.jsonparse import JSONReplyError, parse_json_reply
from sort3d.llm.testing import ScriptedProvider
from sort3d.scene.model import make_scene


@pytest.fixture
def scene():
    objs = [
        dict(id=10, label="pillow", center=[1, 1, 0.6], size=[0.4, 0.3, 0.2], caption="a white pillow with stripes"),
        dict(id=11, label="pillow", center=[1.5, 1, 0.6], size=[0.4, 0.3, 0.2]),
        dict(id=12, label="couch", center=[1.2, 1, 0.4], size=[2.0, 0.9, 0.8]),
        dict(id=13, label="office chair", center=[4, 4, 0.45], size=[0.6, 0.6, 0.9]),
        dict(id=14, label="window", center=[0, 3, 1.5], size=[0.1, 1.2, 1.2]),
        dict(id=15, label="trash can", center=[3, 0.3, 0.2], size=[0.3, 0.3, 0.4]),
        dict(id=16, label="wall", center=[0, 2, 1.5], size=[0.1, 4, 3]),
    ]
    return make_scene("f", objs)


def prov(script):
    return ScriptedProvider(script, config=LLMConfig(base_url="http://x.invalid/v1", model="m", backoff_base=0))


def test_two_queries_and_validation(scene):
    p = prov([("text", '{"objects": ["white pillow with stripes", "sofa"]}'),
              ("text", '{"ids": ["12", 10, 999, "abc", true]}')])
    r = filter_objects(p, scene, "the striped white pillow on the sofa")
    assert r.phrases == ["white pillow with stripes", "sofa"]
    assert r.llm_ids == [10, 12]
    assert r.rejected_ids == [999, "abc", True]
    # the other pillow (same class: the distractor) is kept by the recall net
    assert r.ids == [10, 11, 12]
    assert 14 not in r.ids and 16 not in r.ids
    # the selection query showed captions with the labels
    assert "white pillow with stripes" in p.requests[1]["messages"][1]["content"]


def test_recall_net_keeps_target_the_model_dropped(scene):
    p = prov([("text", '{"objects": ["trash can", "window"]}'), ("text", '{"ids": [14]}')])
    r = filter_objects(p, scene, "the bin closest to the window")
    assert 15 in r.ids  # the target survives although the selection query dropped it
    assert r.net_ids == [14, 15]


def test_bad_json_is_an_error_not_eval(scene):
    p = prov([("text", "['pillow']"), ("text", "[10, 11]")])
    r = filter_objects(p, scene, "the pillow on the couch")
    assert r.phrases == [] and any("extraction" in e for e in r.errors)
    assert r.llm_ids == [10, 11]  # a bare JSON array is accepted
    assert {10, 11, 12} <= set(r.ids)  # n-grams of the sentence feed the recall net


def test_labels_mode_makes_no_requests(scene):
    p = prov([])
    r = filter_objects(p, scene, "the office chair near the trash can", mode="labels")
    assert p.requests == [] and r.ids == [13, 15]


def test_nothing_matches_keeps_everything(scene):
    p = prov([("text", '{"objects": []}'), ("text", '{"ids": []}')])
    r = filter_objects(p, scene, "the thing over there")
    assert r.all_objects and r.ids == sorted(int(i) for i in scene.ids)
    assert filter_objects(None, scene, "x", mode="none").all_objects
    with pytest.raises(ValueError, match="unknown filter mode"):
        filter_objects(None, scene, "x", mode="clip")


def test_head_candidates_and_net():
    assert head_candidates("white pillow with black stripes") == ["white pillow", "pillow"]
    assert head_candidates("chair that is brown") == ["chair"]
    assert head_candidates("tall office chair") == ["tall office chair", "office chair", "chair"]
    s = make_scene("h", [dict(id=1, label="office chair", center=[0, 0, 0], size=[1, 1, 1]),
                         dict(id=2, label="desk", center=[2, 0, 0], size=[1, 1, 1])])
    assert recall_net(s, ["black chair"], "the black chair").tolist() == [True, False]


def test_parse_json_reply():
    assert parse_json_reply('```json\n{"a": 1}\n```') == {"a": 1}
    assert parse_json_reply('Sure! {"ids": [1]} hope that helps') == {"ids": [1]}
    assert parse_json_reply("[1, 2]", list) == [1, 2]
    with pytest.raises(JSONReplyError):
        parse_json_reply("{'a': 1}")
    with pytest.raises(JSONReplyError, match="empty"):
        parse_json_reply("")


def test_filtered_prompt_smaller_than_sort3d_style_full_list():
    from sort3d.bench.prompt_size import sort3d_style_rows
    from sort3d.llm.agent import render_objects
    from sort3d.llm.pricing import count_text_tokens

    objs = [dict(id=k, label=["chair", "table", "lamp", "shelf", "box"][k % 5], center=[k * 0.37, -k * 0.21, 0.5],
                 size=[0.5, 0.4, 0.9]) for k in range(40)]
    s = make_scene("big", objs)
    r = filter_objects(None, s, "the lamp next to the shelf", mode="labels")
    assert set(s.label_of(i) for i in r.ids) == {"lamp", "shelf"}
    ours = count_text_tokens(render_objects(s, r.ids))
    theirs = count_text_tokens(sort3d_style_rows(s))
    assert len(r.ids) == 16 and ours < 0.6 * theirs  # 16 of 40 objects shown, in well under 60 % of the tokens
    assert sort3d_style_rows(s).startswith("[[0, 'chair', 'chair', ")  # SORT3D's str(list) rows
