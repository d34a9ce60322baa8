"""Whole descriptions (issue 12): constructions of multi-sentence, human-written referring expressions,
each on a small hand-built scene (our own sentences)."""

from __future__ import annotations

import pytest

from sort3d.language import compile_utterance
from sort3d.language.chunks import chunk
from sort3d.language.nouns import noun_index
from sort3d.language.parser import parse_chunks
from sort3d.language.tokens import tokenize
from sort3d.program.executor import execute
from sort3d.scene.model import make_scene


@pytest.fixture(scope="module")
def room():
    objs = [
        dict(id=1, label="lamp", center=[0.0, 0.0, 1.2], size=[0.3, 0.3, 0.4]),
        dict(id=2, label="lamp", center=[3.0, 0.0, 1.2], size=[0.3, 0.3, 0.4]),
        dict(id=3, label="box", center=[0.0, 0.0, 0.2], size=[0.4, 0.4, 0.4]),
        dict(id=4, label="chair", center=[3.0, 0.8, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=5, label="chair", center=[1.5, 3.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=6, label="whiteboard", center=[1.5, 4.0, 1.5], size=[1.5, 0.05, 1.0]),
        dict(id=7, label="copier", center=[1.5, 3.7, 0.5], size=[0.6, 0.5, 1.0]),
        dict(id=8, label="curtain", center=[-1.0, 2.0, 1.3], size=[0.1, 1.0, 2.4]),
        dict(id=9, label="jar", center=[-0.5, 3.0, 0.3], size=[0.3, 0.3, 0.6]),
    ]
    return make_scene("descriptions", objs)


def parse_of(text, scene):
    index = noun_index(scene)
    return parse_chunks(chunk(tokenize(text), index), index)


def answer(text, scene):
    return execute(compile_utterance(text, scene), scene).target_id


# ------------------------------------------------------------------ "below it is a box"
def test_relation_to_it_naming_another_object_is_inverted(room):
    p = parse_of("this is a lamp. below it is a box.", room)
    assert p.target.head == "lamp"
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("above", ["box"])]
    assert answer("this is a lamp. below it is a box.", room) == 1
    assert answer("there is a whiteboard on the wall. below it is a copier.", room) == 6


def test_no_target_switch_after_a_pronoun_anchor(room):
    """"next to that is a chair": "that" is an anchor, so "is a chair" is no selection cue."""
    p = parse_of("this is a whiteboard. next to that is a chair.", room)
    assert p.target.head == "whiteboard"
    p = parse_of("there are two lamps. it is the lamp on the left.", room)
    assert p.target.head == "lamp"  # a real cue still switches


def test_anchorless_relation_after_a_loose_noun_phrase_describes_it(room):
    p = parse_of("this is a lamp. there is a chair on the right side.", room)
    assert p.target.head == "lamp" and p.target.mods == []


# ------------------------------------------------------------------ appearance and extent words
def test_colour_looking_is_appearance_not_a_viewpoint(room):
    p = parse_of("this is a grey looking chair. it is next to the copier.", room)
    assert p.target.head == "chair" and p.views == []
    assert [m.kind for m in p.target.mods] == ["near"]
    assert answer("this is a grey looking chair. it is next to the copier.", room) == 5


def test_floor_to_ceiling_is_no_noun(room):
    p = parse_of("these are floor to ceiling curtains covering the wall.", room)
    assert p.target.head == "curtain"
    assert "floor" not in p.ignored and "ceiling" not in p.ignored


def test_speaker_words_for_scene_labels(room):
    assert answer("a brown metallic jug, about two feet tall", room) == 9  # jug -> jar


# ------------------------------------------------------------------ corners of objects
def test_corner_of_an_object_is_by_that_object(room):
    def mods(text):
        return [(m.kind, [a.head for a in m.anchors]) for m in parse_of(text, room).target.mods]

    assert mods("the chair at the corner of the copier") == [("near", ["copier"])]
    assert mods("the lamp on the corner of the box") == [("on", ["box"])]
    assert mods("the chair in the corner of the room")[0][0] == "corner"


def test_not_the_short_name_of_the_target_class():
    objs = [dict(id=1, label="toilet paper", center=[0.0, 0.0, 0.8], size=[0.1, 0.1, 0.1]),
            dict(id=2, label="toilet paper", center=[2.0, 0.0, 0.8], size=[0.1, 0.1, 0.1]),
            dict(id=3, label="sink", center=[0.0, 0.2, 0.4], size=[0.6, 0.5, 0.8]),
            dict(id=4, label="toilet", center=[2.0, 0.5, 0.4], size=[0.5, 0.7, 0.8])]
    sc = make_scene("tp", objs)
    p = parse_of("the toilet paper on the sink, not the paper behind the toilet", sc)
    assert [(m.kind, m.neg) for m in p.target.mods] == [("on", False), ("behind", True)]


# ------------------------------------------------------------------ objects' own facing
@pytest.fixture(scope="module")
def dining():
    """A table with a chair on each long side, a tv north of it and a window east of the room."""
    objs = [
        dict(id=1, label="table", center=[0.0, 0.0, 0.4], size=[1.6, 0.9, 0.8]),
        dict(id=2, label="chair", center=[0.0, -0.8, 0.45], size=[0.5, 0.5, 0.9]),  # south side: faces north
        dict(id=3, label="chair", center=[0.0, 0.8, 0.45], size=[0.5, 0.5, 0.9]),  # north side: faces south
        dict(id=4, label="tv", center=[0.0, 3.0, 1.2], size=[1.2, 0.1, 0.7]),
        dict(id=5, label="armchair", center=[3.0, 0.0, 0.45], size=[0.8, 0.8, 0.9], front=[-1.0, 0.0]),
        dict(id=6, label="armchair", center=[3.0, 2.0, 0.45], size=[0.8, 0.8, 0.9], front=[0.0, -1.0]),
    ]
    return make_scene("dining", objs)


def test_estimated_fronts_seats_face_their_table(dining):
    from sort3d.language.orientation import estimated_fronts

    f = estimated_fronts(dining)
    assert f[1] == pytest.approx([0.0, 1.0]) and f[2] == pytest.approx([0.0, -1.0])
    assert f[4] == pytest.approx([-1.0, 0.0])  # a known front is kept


def test_facing_and_back_to_use_the_object_front(dining):
    assert answer("the chair facing the tv", dining) == 2
    assert answer("the chair with its back to the tv", dining) == 3
    assert answer("the chair facing away from the tv", dining) == 3
    assert answer("the armchair facing the table", dining) == 5  # known fronts: 5 looks west at the table
    assert answer("the armchair with its back to the table", dining) == 6  # 6 looks south, its back north
    p = parse_of("this is a chair. it is facing away from the tv.", dining)
    assert p.views == [] and [m.kind for m in p.target.mods] == ["back_to"]


# ------------------------------------------------------------------ viewpoints given by a side
@pytest.fixture(scope="module")
def square_room():
    objs = [
        dict(id=1, label="closet", center=[2.7, 0.0, 1.0], size=[0.6, 1.2, 2.0]),
        dict(id=2, label="wall", center=[0.0, 3.0, 1.2], size=[6.0, 0.1, 2.4]),
        dict(id=3, label="wall", center=[0.0, -3.0, 1.2], size=[6.0, 0.1, 2.4]),
        dict(id=4, label="wall", center=[-3.0, 0.0, 1.2], size=[0.1, 6.0, 2.4]),
        dict(id=10, label="chair", center=[-1.0, 0.5, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=11, label="chair", center=[1.0, 0.5, 0.45], size=[0.5, 0.5, 0.9]),
    ]
    return make_scene("square", objs)


@pytest.mark.parametrize(("text", "side"), [
    ("with the closet on your right, the chair on the left", "side_right"),
    ("when the closet is to your left, pick the chair on the left", "side_left"),
    ("keeping the closet on your right, it is the left chair", "side_right"),
])
def test_side_viewpoint_parse(square_room, text, side):
    p = parse_of(text, square_room)
    assert p.target.head == "chair"
    assert [(v.role, v.obj.head) for v in p.views] == [(side, "closet")]


def test_side_viewpoint_turns_the_observer(square_room):
    # closet (east) on your right: you face north, so the west chair is on the left; on your left: the east one
    assert answer("with the closet on your right, the chair on the left", square_room) == 10
    assert answer("with the closet on your left, the chair on the left", square_room) == 11
    assert answer("if the closet is on your left, choose the chair on the right", square_room) == 10


def test_the_target_on_your_left_is_no_side_viewpoint(square_room):
    p = parse_of("the chair on your left", square_room)
    assert p.views == [] and [m.kind for m in p.target.mods] == ["left"]


# ------------------------------------------------------------------ regions that are not objects
@pytest.fixture(scope="module")
def flat():
    """A kitchen (fridge, stove) in the west, a bathroom (toilet, tub) in the east, a sink in each."""
    objs = [
        dict(id=1, label="refrigerator", center=[-4.0, 0.0, 0.9], size=[0.8, 0.7, 1.8]),
        dict(id=2, label="stove", center=[-3.0, 1.0, 0.45], size=[0.7, 0.6, 0.9]),
        dict(id=3, label="sink", center=[-3.5, 1.0, 0.85], size=[0.6, 0.5, 0.2]),
        dict(id=4, label="toilet", center=[4.0, 0.0, 0.4], size=[0.4, 0.7, 0.8]),
        dict(id=5, label="bathtub", center=[4.0, 2.0, 0.3], size=[0.8, 1.7, 0.6]),
        dict(id=6, label="sink", center=[3.2, 1.0, 0.85], size=[0.5, 0.4, 0.2]),
        dict(id=7, label="towel", center=[3.3, 1.0, 1.2], size=[0.3, 0.1, 0.5]),
        dict(id=8, label="towel", center=[-3.4, 1.2, 1.0], size=[0.3, 0.1, 0.4]),
    ]
    return make_scene("flat", objs)


@pytest.mark.parametrize(("text", "expected"), [
    ("the sink in the bathroom", 6),
    ("select the sink in the kitchen area", 3),
    ("the sink furthest from the kitchen", 6),
    ("the towel that is not in the bathroom", 8),
])
def test_named_rooms_are_read_through_their_objects(flat, text, expected):
    assert answer(text, flat) == expected


def test_region_markers_exclude_the_target_class(flat):
    from sort3d.language.regions import region_key, region_marker_ids

    assert region_key(["the", "kitchen", "area"]) == "kitchen" and region_key(["the", "room"]) is None
    assert region_marker_ids(flat, "bathroom", [4]) == [5]  # "the toilet in the bathroom": the tub only


# ------------------------------------------------------------------ comparisons need two objects
def test_a_comparison_among_one_takes_in_label_variants():
    objs = [dict(id=1, label="cabinet", center=[0.0, 0.0, 1.8], size=[0.6, 0.4, 0.6]),
            dict(id=2, label="kitchen cabinets", center=[1.0, 0.0, 0.4], size=[0.6, 0.6, 0.8]),
            dict(id=3, label="kitchen cabinets", center=[2.0, 0.0, 1.8], size=[0.6, 0.4, 0.6])]
    sc = make_scene("cabinets", objs)
    assert answer("the lower cabinet", sc) == 2
    assert answer("the cabinet", sc) == 1  # no comparison: the class as said
    assert answer("the cabinet next to the kitchen cabinets", sc) == 1


# ------------------------------------------------------------------ noun phrases across commas, generic cues
def test_attributes_joined_by_a_comma_stay_one_noun_phrase(room):
    p = parse_of("a tall, metallic jar next to the curtain", room)
    assert p.target.head == "jar" and p.target.attrs == ["tall", "metallic"]


def test_the_object_is_the_x_switches_the_target(room):
    p = parse_of("there is a copier in this room. the highlighted object is the grey, small lamp.", room)
    assert p.target.head == "lamp"


def test_through_the_door_is_an_entering_viewpoint():
    objs = [dict(id=1, label="door", center=[0.0, -3.0, 1.0], size=[1.0, 0.1, 2.0]),
            dict(id=2, label="jar", center=[1.0, 1.0, 0.3], size=[0.3, 0.3, 0.6])]
    sc = make_scene("hall", objs)
    p = parse_of("through the door, on the right side, sits a brown, metallic jug.", sc)
    assert p.target.head == "jug" and [v.role for v in p.views] == ["enter"]  # jug: the jar at compile time


def test_a_shape_noun_predicate_keeps_its_colour():
    """"the door is a blue rectangle": the shape noun is an attribute, so the colour before it counts."""
    objs = [dict(id=1, label="door", center=[0.0, 0.0, 1.0], size=[0.9, 0.1, 2.0], color=[200, 200, 200]),
            dict(id=2, label="door", center=[3.0, 0.0, 1.0], size=[0.9, 0.1, 2.0], color=[40, 70, 190])]
    sc = make_scene("doors", objs)
    p = parse_of("this is a door. the door is a blue rectangle.", sc)
    assert p.target.head == "door" and "blue" in p.target.attrs
    assert answer("this is a door. the door is a blue rectangle.", sc) == 2


# ------------------------------------------------------------------ sentences about other objects (branch srmulti)
def test_a_sentence_about_another_object_adds_no_constraint_to_the_target(room):
    """"this lamp is by the box. the chair is in the corner.": the second sentence describes the chair."""
    p = parse_of("this is a lamp. the chair is next to the whiteboard.", room)
    assert p.target.head == "lamp" and p.target.mods == []
    assert answer("this is the lamp above the box. the chair is next to the whiteboard.", room) == 1
    p = parse_of("this is a lamp. there is a chair in the room. it is above the box.", room)
    assert [m.kind for m in p.target.mods] == ["above"]  # "it" is the target again


def test_a_relation_of_another_object_to_the_target_is_inverted(room):
    """"there is a box under the lamp" / "a box is below it": the lamp is above the box."""
    for text in ("this is a lamp. there is a box below the lamp.", "this is a lamp. a box is under it."):
        p = parse_of(text, room)
        assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("above", ["box"])], text
        assert answer(text, room) == 1


def test_the_target_class_again_as_a_later_subject_is_the_target():
    """"the small armchair. the chair is next to the lamp": "the chair" is the armchair again;
    "there is a chair ..." (indefinite) is another one."""
    objs = [dict(id=1, label="armchair", center=[0.0, 0.0, 0.45], size=[0.8, 0.8, 0.9]),
            dict(id=2, label="armchair", center=[4.0, 0.0, 0.45], size=[0.8, 0.8, 0.9]),
            dict(id=3, label="lamp", center=[4.0, 1.0, 0.8], size=[0.3, 0.3, 1.6])]
    sc = make_scene("armchairs", objs)
    p = parse_of("this is an armchair. the chair is next to the lamp.", sc)
    assert [m.kind for m in p.target.mods] == ["near"]
    assert answer("this is an armchair. the chair is next to the lamp.", sc) == 2
    p = parse_of("this is an armchair. there is a chair next to the lamp.", sc)
    assert p.target.mods == []


def test_a_sentence_opening_with_a_relation_to_the_target_noun_is_inverted(room):
    """"directly above the box is a lamp" with the box the target: the box is below the lamp."""
    text = "this is a box. directly below the box is a lamp."
    p = parse_of("this is a box. directly above the box is a lamp.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("below", ["lamp"])]
    p = parse_of("this is a chair. next to the chair a whiteboard is there.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("near", ["whiteboard"])]
    assert parse_of(text, room).target.mods[0].kind == "above"


def test_other_members_of_the_class_in_a_later_sentence_are_not_the_target(room):
    """"... . there is another lamp to the right of it": the other lamp is right of the target (so the target
    is left of it); a plain count ("there are two lamps. it is the one on the left") stays the target's group."""
    p = parse_of("this is a lamp. there is another lamp to the right of it.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("left", ["lamp"])]
    p = parse_of("this is a lamp above a box. there are other lamps far from the box.", room)
    assert [m.kind for m in p.target.mods] == ["above"]
    assert answer("this is a lamp above a box. there are other lamps far from the box.", room) == 1


def test_an_anchorless_opening_relation_before_another_object_is_inverted(room):
    """"this is a lamp. below, there is a box": the box is below the lamp, so the lamp is above it."""
    p = parse_of("this is a lamp. below, there is a box.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("above", ["box"])]
    assert answer("this is a lamp. below, there is a box.", room) == 1


def test_another_object_in_front_of_the_target_is_read_as_near(room):
    """"this is a chair. there is a whiteboard behind it": in the chair's own frame, so only nearness counts
    (the chair by the whiteboard); "to the left of it" of another class says nothing."""
    p = parse_of("this is a chair. there is a whiteboard behind it.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("near", ["whiteboard"])]
    assert answer("this is a chair. there is a whiteboard behind it.", room) == 5
    assert parse_of("this is a chair. there is a whiteboard to the left of it.", room).target.mods == []


def test_an_anchor_named_again_is_constrained_by_its_sentence():
    """"a chair at a table. the table is white.": the colour (and relations) constrain the table, not the chair."""
    objs = [dict(id=1, label="chair", center=[0.0, 0.8, 0.45], size=[0.5, 0.5, 0.9], color=[200, 200, 200]),
            dict(id=2, label="chair", center=[4.0, 0.8, 0.45], size=[0.5, 0.5, 0.9], color=[200, 200, 200]),
            dict(id=3, label="table", center=[0.0, 0.0, 0.4], size=[1.2, 0.8, 0.8], color=[40, 40, 40]),
            dict(id=4, label="table", center=[4.0, 0.0, 0.4], size=[1.2, 0.8, 0.8], color=[235, 235, 235])]
    sc = make_scene("tables", objs)
    text = "this is a chair at a table. the table is white."
    p = parse_of(text, sc)
    assert p.target.attrs == [] and p.target.mods[0].anchors[0].attrs == ["white"]
    assert answer(text, sc) == 2
    assert answer("this is a chair at a table. the table is black.", sc) == 1


def test_another_of_the_class_after_a_relation_to_it_is_inverted(room):
    """"this is a lamp. beside it is another lamp": that other lamp is no mention of the target."""
    p = parse_of("this is a chair. to the left of it is another chair and below it is a copier.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("right", ["chair"]),
                                                                              ("above", ["copier"])]


def test_a_sentence_opening_with_a_relation_to_an_anchor_describes_that_anchor(room):
    """"the chair is next to the whiteboard. below the whiteboard is a copier.": a fact about the whiteboard."""
    p = parse_of("the chair is next to the whiteboard. below the whiteboard is a copier.", room)
    assert [m.kind for m in p.target.mods] == ["near"]
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods[0].anchors[0].mods] == [("above", ["copier"])]
    assert parse_of("this is a chair. to the left of the box is a jar.", room).target.mods == []


def test_behind_it_is_another_object_is_read_as_near(room):
    """"this is a chair. behind it is a whiteboard": the chair's own back, so only nearness is read."""
    p = parse_of("this is a chair. behind it is a whiteboard.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("near", ["whiteboard"])]
    assert answer("this is a chair. behind it is a whiteboard.", room) == 5


def test_left_of_it_is_another_class_is_not_read(room):
    """"this is a chair. to the left of it is a whiteboard": stated from the chair's side (an unrecorded
    viewpoint), not read; the same for another chair is ("to the left of it is another chair")."""
    assert parse_of("this is a chair. to the left of it is a whiteboard.", room).target.mods == []
    assert [m.kind for m in parse_of("this is a chair. to the left of it is another chair.", room).target.mods] \
        == ["right"]


def test_with_an_object_on_its_side_is_beside_it(room):
    """"it has a whiteboard on its left" / "with a copier to its front": beside it, not on it nor an ordering;
    another of its own class on one side ranks the target to the other side."""
    for text in ("this is a chair. it has a copier on its left.", "this is a chair with a copier to its front."):
        p = parse_of(text, room)
        assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("near", ["copier"])], text
        assert answer(text, room) == 5
    p = parse_of("this is a lamp. it has another lamp on its right.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("left", ["lamp"])]


def test_on_its_side_is_a_side_of_the_object_its_names(room):
    """"it is next to the whiteboard, on its left" is left of the whiteboard; "the copier is on its left"
    (a sentence about another object) adds nothing to the target; "to its right is a copier" neither."""
    p = parse_of("this is a chair. it is next to the whiteboard, on its left.", room)
    assert [(m.kind, [getattr(a.antecedent, "head", None) for a in m.anchors]) for m in p.target.mods][-1] \
        == ("left", ["whiteboard"])
    assert parse_of("this is a chair. the copier is on its left.", room).target.mods == []
    assert parse_of("this is a chair. to its right is a copier.", room).target.mods == []


def test_got_an_object_to_its_side_is_beside_the_target(room):
    """"it's got a copier to its left": the copier is beside the chair (not the chair left of the copier);
    "it is by the whiteboard, to its left" stays the whiteboard's left."""
    p = parse_of("this is a chair. it's got a copier to its left.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("near", ["copier"])]
    assert answer("this is a chair. it's got a copier to its left.", room) == 5
    p = parse_of("this is a chair. it is by the whiteboard, to its left.", room)
    assert p.target.mods[-1].kind == "left" and p.target.mods[-1].anchors[0].antecedent.head == "whiteboard"


def test_with_an_object_to_the_side_of_it(room):
    """"with another lamp to the right of it" ranks the target left of it; a part the scene does not have
    ("the lamp with the switch on the right") keeps the ordering."""
    p = parse_of("this is a lamp, with another lamp to the right of it.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("left", ["lamp"])]
    p = parse_of("this is a chair with a copier to the left of it.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("near", ["copier"])]
    assert answer("this is a chair with a copier to the left of it.", room) == 5
    p = parse_of("the lamp with the switch on the right", room)
    assert [m.kind for m in p.target.mods][-1] == "right"


def test_a_member_of_the_class_related_to_it_is_another_one(room):
    """"this is a lamp. there is a lamp to the left of it": that lamp is another one (the target is right
    of it), not a second mention of the target."""
    p = parse_of("this is a lamp. there is a lamp to the left of it.", room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("right", ["lamp"])]
