"""Conversations in the ROS node's logic (sort3d.ros.core, no ROS): a ``session_id`` in the JSON query
reads a turn against that session's previous answer; the rclpy loopback test is in test_ros_node.py."""

from __future__ import annotations

import json

import pytest

from sort3d.ros import core as ros_core
from sort3d.ros.convert import CUBE, MarkerData, yaw_to_quaternion
from sort3d.ros.core import GroundingCore, Query, parse_request


def cube(i: int, label: str, x: float, y: float, sx: float = 0.5, sy: float = 0.5, sz: float = 0.9,
         rgb: tuple[float, float, float] = (0.5, 0.25, 0.0)) -> MarkerData:
    return MarkerData(id=i, ns="objects", type=CUBE, frame_id="map", position=(x, y, sz / 2),
                      orientation=yaw_to_quaternion(0.0), scale=(sx, sy, sz), color=(*rgb, 1.0), text=label)


@pytest.fixture
def core() -> GroundingCore:
    c = GroundingCore()
    c.apply_markers([
        cube(0, "floor", 4, 4, 8, 8, 0.02),
        cube(1, "table", 2, 2, 1.0, 0.8, 0.75),
        cube(2, "chair", 2.9, 2.0, rgb=(0.8, 0.1, 0.1)),
        cube(3, "chair", 4.2, 5.0, rgb=(0.1, 0.2, 0.8)),
        cube(4, "lamp", 5.8, 5.0, 0.3, 0.3, 1.5),
    ])
    return c


def test_parse_request_fields_and_errors():
    assert parse_request("the chair") == Query("the chair")
    q = parse_request('{"utterance": "the chair", "session_id": "robot-1:kitchen", "request_id": 4}')
    assert q == Query("the chair", 4, "robot-1:kitchen", False)
    assert parse_request('{"utterance": "x", "session_id": "s", "new_session": true}').new_session is True
    for bad, match in [('{"utterance": "x", "session_id": ""}', "session_id must be"),
                       ('{"utterance": "x", "session_id": "a b"}', "session_id must be"),
                       ('{"utterance": "x", "session_id": "' + "a" * 129 + '"}', "session_id must be"),
                       ('{"utterance": "x", "session_id": 7}', "session_id must be"),
                       ('{"utterance": "x", "session_id": "s", "new_session": "yes"}', "new_session must be"),
                       ('{"utterance": "x", "new_session": true}', "needs a session_id"),
                       ('{"utterance": "x", "session": "s"}', "unknown field")]:
        with pytest.raises(ValueError, match=match):
            parse_request(bad)


def test_a_session_reads_follow_ups_against_its_previous_answer(core: GroundingCore):
    r = core.answer("the chair", session_id="s1").result
    assert r["status"] == "ambiguous" and {o["id"] for o in r["options"]} == {2, 3}
    rep = core.answer("the one by the lamp", session_id="s1")
    assert rep.result["target_id"] == 3 and rep.result["status"] == "found" and rep.goal is not None
    assert rep.result["context"]["followup"] == "refine"
    rep = core.answer("no, the other one", session_id="s1")
    assert rep.result["target_id"] == 2 and rep.result["status"] == "found" and rep.goal is not None
    assert rep.result["context"] == {"followup": "other", "previous_target_id": 3, "excluded": [3]}
    rep = core.answer("yes", session_id="s1")
    assert rep.result["target_id"] == 2 and rep.result["context"]["followup"] == "confirm"
    rep = core.answer("and then go to the lamp", session_id="s1")
    assert [s["ids"] for s in rep.result["steps"]] == [[2], [4]]


def test_answering_a_question_with_a_colour(core: GroundingCore):
    core.answer("the chair", session_id="c")
    r = core.answer("the red one", session_id="c").result
    assert r["target_id"] == 2 and r["status"] == "found" and r["context"]["followup"] == "refine"


def test_sessions_are_separate_and_plain_queries_have_none(core: GroundingCore):
    core.answer("the chair", session_id="a")
    core.answer("the chair closest to the lamp", session_id="b")  # b's previous answer: chair 3
    r = core.answer("no, the other one", session_id="b").result
    assert r["target_id"] == 2
    r = core.answer("no, the other one", session_id="a").result  # a's previous answer was a question
    assert r["context"]["followup"] == "other"
    r = core.answer("the one by the lamp").result  # no session: a new request, no context
    assert "context" not in r
    r = core.answer("the one by the lamp", session_id="fresh").result
    assert "context" not in r


def test_new_session_forgets_the_previous_answer(core: GroundingCore):
    core.answer("the chair closest to the lamp", session_id="s")
    assert core.answer("yes", session_id="s").result["target_id"] == 3
    r = core.answer("yes", session_id="s", new_session=True).result
    assert "context" not in r and r["target_id"] is None


def test_sessions_are_bounded_and_stored_without_the_trace(core: GroundingCore, monkeypatch):
    monkeypatch.setattr(ros_core, "MAX_SESSIONS", 3)
    for k in range(5):
        core.answer("the lamp", session_id=f"s{k}")
    assert list(core.sessions) == ["s2", "s3", "s4"]
    assert "trace" not in core.sessions["s4"] and "program" not in core.sessions["s4"]
    json.dumps(core.sessions["s4"])  # plain JSON


def test_no_map_and_failed_turns_leave_the_session_alone():
    c = GroundingCore()
    r = c.answer("the chair", session_id="s").result
    assert "no map yet" in r["errors"][0] and c.sessions == {}
