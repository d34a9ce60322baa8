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


def _floor(lo, hi, objs, step=0.1):
    """Free-space grid over the room [lo, hi]^2, without the points under the objects' footprints."""
    import numpy as np

    g = np.arange(lo + step / 2, hi, step)
    pts = np.array([[x, y, 0.0] for x in g for y in g])
    keep = np.ones(len(pts), bool)
    for o in objs:
        c, sz = np.asarray(o["center"][:2]), np.asarray(o["size"][:2])
        keep &= ~np.all(np.abs(pts[:, :2] - c) <= sz / 2, axis=1)
    return pts[keep]


@pytest.fixture(scope="module")
def office():
    """A 6 x 6 m room (x, y in -3..3): cabinets against the west and north walls, a table, a desk in the north-east corner
    with a monitor on it and a chair south of it, a bed with its head at the south wall."""
    objs = [
        dict(id=1, label="cabinet", center=[-2.75, 2.0, 0.5], size=[0.5, 1.0, 1.0]),
        dict(id=2, label="cabinet", center=[0.5, 2.75, 0.5], size=[1.0, 0.5, 1.0]),
        dict(id=3, label="desk", center=[2.5, 2.6, 0.37], size=[1.0, 0.8, 0.75]),
        dict(id=4, label="monitor", center=[2.5, 2.8, 0.95], size=[0.5, 0.15, 0.4]),
        dict(id=5, label="chair", center=[2.5, 1.8, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=6, label="bed", center=[-1.0, -2.0, 0.3], size=[1.4, 2.0, 0.6]),
        dict(id=7, label="table", center=[-1.2, 2.0, 0.4], size=[0.8, 0.8, 0.8]),
    ]
    floor = [o for o in objs if o["label"] != "monitor"]
    return make_scene("office", objs, free_space=_floor(-3.0, 3.0, floor))


def test_estimated_fronts_face_the_open_floor(office):
    from sort3d.language.orientation import estimated_fronts

    f = estimated_fronts(office)
    rows = office.indices([1, 2, 4, 6])
    # the room centre would give diagonals; the open floor gives the side away from the wall
    assert f[rows[0]] == pytest.approx([1.0, 0.0], abs=1e-6)  # cabinet at the west wall faces east
    assert f[rows[1]] == pytest.approx([0.0, -1.0], abs=1e-6)  # cabinet at the north wall faces south
    assert f[rows[2]] == pytest.approx([0.0, -1.0], abs=1e-6)  # the monitor faces the chair at its desk
    assert f[rows[3]] == pytest.approx([0.0, 1.0], abs=1e-6)  # the bed faces along its length (its foot)


def test_non_seats_facing_a_table_use_their_front(office):
    """Only seats get their estimated front from a table; a cabinet facing a table is read from its front."""
    prog = compile_utterance("the cabinet facing the table", office)
    assert any("by its front" in (getattr(s, "why", "") or "") for s in prog.steps)
    assert answer("the cabinet facing the table", office) == 1
    assert answer("the cabinet with its back to the table", office) == 2


def test_facing_another_of_its_class():
    """"The chair facing the other chair": each candidate's front against the others of its class."""
    objs = [
        dict(id=1, label="chair", center=[0.0, 0.0, 0.45], size=[0.5, 0.5, 0.9], front=[0.0, -1.0]),
        dict(id=2, label="chair", center=[2.0, 0.0, 0.45], size=[0.5, 0.5, 0.9], front=[-1.0, 0.0]),
        dict(id=3, label="chair", center=[4.0, 0.0, 0.45], size=[0.5, 0.5, 0.9], front=[1.0, 0.0]),
        dict(id=4, label="lamp", center=[0.0, -2.0, 0.5], size=[0.3, 0.3, 1.0]),
    ]
    sc = make_scene("chairs", objs)
    assert answer("the chair facing another chair", sc) == 2
    assert answer("the chair facing the other chair", sc) == 2


def test_they_are_facing_is_the_objects_own_facing(dining):
    """"They are facing X" describes the objects (as "it is facing X"), it is not a viewpoint."""
    p = parse_of("these are chairs. they are facing the tv.", dining)
    assert p.views == [] and [m.kind for m in p.target.mods] == ["facing"]
    assert answer("these are chairs. they are facing the tv.", dining) == 2


def test_facing_after_a_table_is_the_targets():
    """Tables have no front to face with: "a chair at a table facing the tv" is the chair facing the tv
    (also when the scene has several tables, where a relation after one would describe that table)."""
    objs = [
        dict(id=1, label="table", center=[0.0, 0.0, 0.4], size=[1.6, 0.9, 0.8]),
        dict(id=2, label="chair", center=[0.0, -0.8, 0.45], size=[0.5, 0.5, 0.9]),  # faces north, the tv
        dict(id=3, label="chair", center=[0.0, 0.8, 0.45], size=[0.5, 0.5, 0.9]),  # faces south
        dict(id=4, label="tv", center=[0.0, 3.0, 1.2], size=[1.2, 0.1, 0.7]),
        dict(id=5, label="table", center=[4.0, 0.0, 0.4], size=[0.8, 0.8, 0.8]),
    ]
    sc = make_scene("two-tables", objs)
    p = parse_of("there is a chair. it is at a table facing the tv.", sc)
    assert [m.kind for m in p.target.mods] == ["near", "facing"]
    assert answer("there is a chair. it is at a table facing the tv.", sc) == 2


def test_with_its_back_to_a_wall_is_right_behind_it():
    """Every chair has its back to one of the room's walls; "with its back to the wall" is the one whose
    back is at a wall (within a metre or so), not the one best aligned with a far wall."""
    objs = [
        dict(id=1, label="wall", center=[0.0, 3.0, 1.2], size=[6.0, 0.1, 2.4]),
        dict(id=2, label="wall", center=[3.0, 0.0, 1.2], size=[0.1, 6.0, 2.4]),
        dict(id=10, label="chair", center=[0.0, -1.0, 0.45], size=[0.5, 0.5, 0.9], front=[0.0, -1.0]),  # 4 m
        dict(id=11, label="chair", center=[2.4, 0.0, 0.45], size=[0.5, 0.5, 0.9], front=[-0.8, 0.6]),  # 0.55 m
        dict(id=12, label="lamp", center=[-2.0, -2.0, 0.5], size=[0.3, 0.3, 1.0]),
    ]
    sc = make_scene("backs", objs)
    assert answer("the chair with its back to the wall", sc) == 11


def test_not_facing_removes_the_ones_that_face_it():
    """"The chair that is not facing the desk": the negation removes the seats whose front (estimated: the
    table it stands at) faces the desk, not the ones the viewer sees in front of it."""
    objs = [
        dict(id=1, label="desk", center=[0.0, 0.0, 0.37], size=[1.2, 0.6, 0.75]),
        dict(id=2, label="chair", center=[0.0, -0.7, 0.45], size=[0.5, 0.5, 0.9]),  # at the desk
        dict(id=3, label="chair", center=[0.0, 1.2, 0.45], size=[0.5, 0.5, 0.9], front=[0.0, 1.0]),  # turned away
        dict(id=4, label="lamp", center=[-2.5, 2.5, 0.5], size=[0.3, 0.3, 1.0]),
    ]
    sc = make_scene("not-facing", objs)
    assert answer("the chair that is not facing the desk", sc) == 3


def test_in_front_of_an_anchor_without_a_known_front_uses_its_estimated_front():
    """A desk faces the chair at it (south); the open floor is north, so the default observer looks south
    and would see the north box "in front of" the desk. With no viewpoint said, the desk's own front is used."""
    objs = [
        dict(id=1, label="desk", center=[0.0, 0.0, 0.37], size=[1.2, 0.6, 0.75]),
        dict(id=2, label="chair", center=[0.0, -0.7, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=10, label="box", center=[1.0, -0.9, 0.2], size=[0.4, 0.4, 0.4]),
        dict(id=11, label="box", center=[1.0, 0.9, 0.2], size=[0.4, 0.4, 0.4]),
    ]
    free = [[x, 3.0, 0.0] for x in (-0.5, 0.0, 0.5)]
    sc = make_scene("desk-front", objs, free_space=free)
    from sort3d.language.orientation import estimated_fronts

    assert estimated_fronts(sc)[0] == pytest.approx([0.0, -1.0])  # the desk faces its chair
    assert answer("the box in front of the desk", sc) == 10
    assert answer("the box behind the desk", sc) == 11
    # a viewpoint said keeps the observer's reading
    p = compile_utterance("facing the desk from the north, the box in front of the desk", sc)
    assert not any("own front" in (s.why or "") for s in p.steps)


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


def test_a_comparison_among_one_is_within_the_variant_with_several_objects():
    """"The larger table" with one table and two coffee tables: a comparison contrasts members of one kind, the
    variant with several members; the lone table (larger than both) is not among them."""
    objs = [dict(id=1, label="table", center=[0.0, 0.0, 0.4], size=[1.8, 0.9, 0.8]),
            dict(id=2, label="coffee table", center=[3.0, 0.0, 0.25], size=[0.6, 0.6, 0.5]),
            dict(id=3, label="coffee table", center=[5.0, 0.0, 0.25], size=[1.0, 0.6, 0.5]),
            dict(id=4, label="end table", center=[7.0, 0.0, 0.3], size=[0.4, 0.4, 0.6])]
    sc = make_scene("tables", objs)
    assert answer("the larger table", sc) == 3
    assert answer("the smaller table", sc) == 2
    assert answer("the table", sc) == 1  # no comparison: the class as said
    # no variant with several members: every variant is compared ("the smallest table" is the end table)
    sc2 = make_scene("tables2", [o for o in objs if o["id"] != 3])
    assert answer("the smallest table", sc2) == 4


def test_a_size_word_on_one_object_picks_by_size_among_its_variants():
    """"The small table" with one table and an end table: the size sets the object apart from its kind.
    A broader class counts when no label shares the head word ("the big printer" and a copier)."""
    objs = [dict(id=1, label="table", center=[0.0, 0.0, 0.4], size=[1.6, 0.9, 0.8]),
            dict(id=2, label="end table", center=[2.0, 0.0, 0.3], size=[0.5, 0.5, 0.6]),
            dict(id=3, label="printer", center=[0.0, 3.0, 0.9], size=[0.4, 0.4, 0.3]),
            dict(id=4, label="copier", center=[2.0, 3.0, 0.6], size=[0.7, 0.6, 1.2]),
            dict(id=5, label="sofa", center=[4.0, 0.0, 0.4], size=[2.0, 0.9, 0.8])]
    sc = make_scene("sizes", objs)
    assert answer("the small table", sc) == 2
    assert answer("the big table", sc) == 1
    assert answer("the table", sc) == 1  # no size word: the class as said
    assert answer("there is a large white printer.", sc) == 4
    assert answer("the small printer", sc) == 3
    assert answer("the printer", sc) == 3
    assert answer("the big sofa", sc) == 5  # no variants: the one sofa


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


# ------------------------------------------------------------------ parts of a table's footprint
@pytest.fixture(scope="module")
def long_table():
    """A 2.4 m x 1.0 m table along x with a chair at each short end and two along a long side."""
    objs = [
        dict(id=1, label="table", center=[0.0, 0.0, 0.38], size=[2.4, 1.0, 0.76]),
        dict(id=2, label="chair", center=[1.55, 0.0, 0.45], size=[0.5, 0.5, 0.9]),  # east end
        dict(id=3, label="chair", center=[-0.4, 0.75, 0.45], size=[0.5, 0.5, 0.9]),  # north side
        dict(id=4, label="chair", center=[0.4, 0.75, 0.45], size=[0.5, 0.5, 0.9]),  # north side
        dict(id=5, label="chair", center=[0.4, -2.5, 0.45], size=[0.5, 0.5, 0.9]),  # far away
        dict(id=6, label="lamp", center=[0.9, 0.75, 0.8], size=[0.3, 0.3, 1.6]),
        dict(id=7, label="box", center=[3.0, 3.0, 0.2], size=[0.4, 0.4, 0.4]),  # square: no ends
        dict(id=8, label="cup", center=[3.45, 3.0, 0.1], size=[0.1, 0.1, 0.1]),
        dict(id=9, label="cup", center=[3.0, 3.45, 0.1], size=[0.1, 0.1, 0.1]),
    ]
    return make_scene("long_table", objs)


@pytest.mark.parametrize("text", ["the chair at the end of the table", "the chair on the end of the table",
                                  "the chair at the head of the table", "the chair on the short side of the table",
                                  "this is a chair. it is at the end of the table."])
def test_end_of_a_table_is_beyond_its_short_side(long_table, text):
    assert answer(text, long_table) == 2, text


def test_long_side_of_a_table_is_beside_it(long_table):
    p = parse_of("the chair at the long side of the table", long_table)
    assert [m.kind for m in p.target.mods] == ["long_side"]
    assert answer("the chair at the long side of the table near the lamp", long_table) == 4


def test_end_of_a_square_object_is_by_it(long_table):
    """A footprint with no ends: the plain "near" reading (both cups are by the box)."""
    p = compile_utterance("the cup at the end of the box", long_table)
    assert any(s.tool == "find_near" for s in p.steps if getattr(s, "op", "") == "call")


# ------------------------------------------------------------------ anchors the scene does not have
@pytest.fixture(scope="module")
def no_window():
    objs = [
        dict(id=1, label="radiator", center=[0.0, 3.9, 0.4], size=[1.2, 0.15, 0.6]),
        dict(id=2, label="chair", center=[0.0, 0.5, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=3, label="chair", center=[0.0, 3.2, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=4, label="kitchen counter", center=[3.0, 0.0, 0.45], size=[2.0, 0.6, 0.9]),
        dict(id=5, label="stool", center=[1.0, 2.0, 0.35], size=[0.4, 0.4, 0.7]),
        dict(id=6, label="stool", center=[3.0, 0.6, 0.35], size=[0.4, 0.4, 0.7]),
        dict(id=7, label="massage chair", center=[-2.0, 0.5, 0.5], size=[0.8, 0.9, 1.0]),
        dict(id=8, label="bathroom vanity", center=[0.0, 4.6, 0.45], size=[1.0, 0.5, 0.9]),
        dict(id=9, label="footstool", center=[0.8, 3.4, 0.2], size=[0.4, 0.4, 0.4]),
    ]
    return make_scene("no_window", objs)


@pytest.mark.parametrize("text, expected", [
    ("the chair closest to the window", 3),  # the radiator stands under it
    ("the chair nearest the air conditioner", 3),
    ("the stool at the bar", 6),  # a bar is a counter
    ("the stool next to the coffee maker", 6),  # appliances stand on the counter
    ("the chair closest to the recliner", 2),
    ("the chair nearest the sink", 3),  # a sink stands in its vanity
    ("the chair closest to the footrest", 3),  # a footrest is a footstool
])
def test_a_missing_anchor_is_read_through_what_stands_there(no_window, text, expected):
    assert answer(text, no_window) == expected, text


def test_a_proxy_is_never_a_target(no_window):
    """A radiator is no window: "the window" itself stays not found."""
    p = compile_utterance("the window on the left", no_window)
    assert execute(p, no_window).target_id is None


# ------------------------------------------------------------------ contact and height
@pytest.fixture(scope="module")
def wall_room():
    objs = [
        dict(id=1, label="wall", center=[0.0, 3.0, 1.5], size=[6.0, 0.1, 3.0]),
        dict(id=2, label="chair", center=[-1.0, 2.3, 0.45], size=[0.5, 0.5, 0.9]),  # 0.45 m off the wall
        dict(id=3, label="chair", center=[1.0, 2.7, 0.45], size=[0.5, 0.5, 0.9]),  # touching it
        dict(id=4, label="chair", center=[0.0, 0.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=5, label="book", center=[2.0, 0.0, 0.1], size=[0.3, 0.2, 0.05]),
        dict(id=6, label="book", center=[2.0, 0.0, 0.5], size=[0.3, 0.2, 0.05]),
        dict(id=7, label="book", center=[2.0, 0.0, 0.9], size=[0.3, 0.2, 0.05]),
        dict(id=8, label="lamp", center=[-1.8, 2.3, 0.8], size=[0.3, 0.3, 1.6]),
    ]
    return make_scene("wall_room", objs)


def test_against_the_wall_is_contact_not_nearness(wall_room):
    """Both chairs by the wall are "near" it (within the adaptive 0.5-1 m); only one is against it."""
    assert answer("the chair against the wall", wall_room) == 3
    assert answer("the chair that is up against the wall", wall_room) == 3
    assert answer("the chair against the wall closest to the lamp", wall_room) == 3
    assert answer("the chair that is not against the wall", wall_room) != 3


def test_second_closest_to_a_missing_ground_is_second_lowest(wall_room):
    assert answer("the book second closest to the ground", wall_room) == 6
    assert answer("the book closest to the ground", wall_room) == 5


def test_the_opposite_side_of_the_room_from_x_is_far_from_x(wall_room):
    p = parse_of("the chair on the opposite side of the room from the lamp", wall_room)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("farthest", ["lamp"])]
    assert answer("the chair on the opposite side of the room from the lamp", wall_room) == 3


def test_far_left_side_of_the_table_is_an_ordering_at_the_table(long_table):
    p = parse_of("it is a chair. it is on the far left side of the table.", long_table)
    assert p.target.sup == ("left", 0)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("near", ["table"])]
    assert "table" not in compile_utterance("the chair to the far right of the table", long_table).ignored_words
    p = parse_of("the chair on the far left side of the room", long_table)
    assert p.target.mods == []  # a room side is no anchor


@pytest.fixture(scope="module")
def desk_chairs():
    objs = [
        dict(id=1, label="desk", center=[0.0, 0.0, 0.38], size=[1.6, 0.8, 0.76]),
        dict(id=2, label="chair", center=[1.05, 0.0, 0.45], size=[0.5, 0.5, 0.9]),  # touching the desk's end
        dict(id=3, label="chair", center=[0.3, 0.3, 0.45], size=[0.5, 0.5, 0.9]),  # pushed in under the desk
        dict(id=4, label="chair", center=[-0.5, 0.85, 0.45], size=[0.5, 0.5, 0.9]),  # pulled out
        dict(id=5, label="chair", center=[3.0, 2.0, 0.45], size=[0.5, 0.5, 0.9]),  # elsewhere
        dict(id=6, label="lamp", center=[1.5, 0.0, 0.8], size=[0.3, 0.3, 1.6]),
    ]
    return make_scene("desk_chairs", objs)


@pytest.mark.parametrize("text, expected", [
    ("the chair pushed under the desk closest to the lamp", 3), ("the chair tucked into the desk nearest the lamp", 3),
    ("the chair that is pulled into the desk, closest to the lamp", 3), ("the chair pulled out from the desk", 4),
    ("the chair pushed away from the desk", 4),
])
def test_how_far_a_seat_is_pushed_in(desk_chairs, text, expected):
    assert answer(text, desk_chairs) == expected, text


def test_a_part_word_read_as_a_filler_still_names_its_object(long_table):
    """"on the side of the table": "side" is a filler word, the anchor is the table (by it); with a posture
    verb ("resting on the side of") the object is on that rim."""
    p = parse_of("the cup close to the side of the table", long_table)
    assert [(m.kind, [(a.head, a.part) for a in m.anchors]) for m in p.target.mods] == [("near", [("table", "side")])]
    p = parse_of("the cup resting on the side of the table", long_table)
    assert [m.kind for m in p.target.mods] == ["on"]
    p = parse_of("the chair on the short side of the table", long_table)
    assert [m.kind for m in p.target.mods] == ["end_of"]


def test_shape_words_link_to_the_anchor_noun(long_table):
    p = parse_of("the cup on an oval shaped white table", long_table)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("on", ["table"])]
    p = parse_of("the lamp next to the l shaped table", long_table)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("near", ["table"])]


def test_a_part_of_the_target_is_no_anchor(long_table):
    """"the chair has a cream colored seat": the seat is the chair's own, not another seat in the room."""
    p = compile_utterance("the chair has a cream colored seat", long_table)
    assert not any(getattr(s, "tool", "") == "rank_within_group" for s in p.steps)
    assert "seat" not in p.ignored_words


@pytest.mark.parametrize("text", ["the chair with a black back", "the chair has four legs and a bent back",
                                  "the couch with no back", "the table with a curved top"])
def test_a_part_read_as_a_relation_word_describes_the_object(long_table, text):
    """"back" / "top" after an adjective or "with (no)" is a part of the object, not "in the back"."""
    p = parse_of(text, long_table)
    assert not [m for m in p.target.mods if m.kind in {"behind", "top"}], p.target
    assert parse_of("the chair in the back", long_table).target.mods[0].kind == "behind"


def test_the_parts_of_its_own_class_are_no_anchor():
    """"the shelf has three shelves": its own shelves, not the shelves next to it."""
    objs = [dict(id=1, label="shelf", center=[0.0, 0.0, 1.0], size=[1.0, 0.4, 2.0]),
            dict(id=2, label="shelf", center=[3.0, 0.0, 1.0], size=[1.0, 0.4, 2.0]),
            dict(id=3, label="shelf", center=[3.8, 0.0, 1.0], size=[0.5, 0.4, 2.0])]
    scene = make_scene("shelves", objs)
    p = compile_utterance("the shelf has three shelves", scene)
    assert not any(getattr(s, "tool", "") == "rank_within_group" for s in p.steps)
    assert "table" in parse_of("the table with a black top", make_scene("t", [
        dict(id=1, label="table", center=[0.0, 0.0, 0.4], size=[1.0, 1.0, 0.8])])).target.head


def test_the_foot_of_a_bed_is_the_end_away_from_the_wall():
    objs = [dict(id=1, label="wall", center=[0.0, 2.0, 1.5], size=[0.1, 4.0, 3.0]),
            dict(id=2, label="wall", center=[6.0, 2.0, 1.5], size=[0.1, 4.0, 3.0]),
            dict(id=3, label="bed", center=[1.3, 2.0, 0.3], size=[2.0, 1.4, 0.6]),  # head at the west wall
            dict(id=4, label="box", center=[0.15, 2.0, 0.2], size=[0.1, 0.1, 0.4]),  # between the wall and the head
            dict(id=5, label="box", center=[2.7, 2.0, 0.2], size=[0.4, 0.4, 0.4])]  # at the foot
    scene = make_scene("bedroom", objs)
    assert answer("the box at the foot of the bed", scene) == 5
    assert answer("the box at the head of the bed", scene) == 4


def test_a_room_word_before_the_noun_is_a_region():
    """"the kitchen sink" when the scene only says "sink": the sink by the kitchen's objects."""
    objs = [dict(id=1, label="sink", center=[0.0, 0.0, 0.8], size=[0.6, 0.5, 0.3]),
            dict(id=2, label="sink", center=[6.0, 0.0, 0.8], size=[0.6, 0.5, 0.3]),
            dict(id=3, label="refrigerator", center=[7.0, 0.0, 0.9], size=[0.8, 0.8, 1.8]),
            dict(id=4, label="stove", center=[5.0, 0.0, 0.45], size=[0.7, 0.6, 0.9]),
            dict(id=5, label="toilet", center=[1.0, 0.5, 0.4], size=[0.5, 0.7, 0.8]),
            dict(id=6, label="chair", center=[0.0, 3.0, 0.45], size=[0.5, 0.5, 0.9]),
            dict(id=7, label="chair", center=[3.0, 3.0, 0.45], size=[0.5, 0.5, 0.9]),
            dict(id=8, label="desk", center=[6.0, 3.0, 0.4], size=[1.2, 0.6, 0.8])]
    scene = make_scene("flat2", objs)
    assert answer("the kitchen sink", scene) == 2
    assert answer("the bathroom sink", scene) == 1
    assert parse_of("the office chair", scene).target.mods == []  # a kind of chair, not a room


def test_the_seating_area_is_where_the_couch_is():
    objs = [dict(id=1, label="couch", center=[0.0, 0.0, 0.4], size=[2.0, 0.9, 0.8]),
            dict(id=2, label="lamp", center=[5.0, 0.0, 0.8], size=[0.3, 0.3, 1.6]),
            dict(id=3, label="lamp", center=[1.5, 0.5, 0.8], size=[0.3, 0.3, 1.6])]
    assert answer("the lamp in the seating area", make_scene("living", objs)) == 3


def test_there_is_x_by_this_y_makes_y_the_target():
    sc = make_scene("existential", [
        dict(id=1, label="cabinet", center=[0.0, 0.0, 0.5], size=[0.8, 0.5, 1.0]),
        dict(id=2, label="cabinet", center=[4.0, 0.0, 0.5], size=[0.8, 0.5, 1.0]),
        dict(id=3, label="plant", center=[4.0, 0.6, 0.3], size=[0.3, 0.3, 0.6]),
        dict(id=4, label="trash can", center=[0.0, 2.0, 0.3], size=[0.4, 0.4, 0.6]),
        dict(id=5, label="trash can", center=[4.0, 2.0, 0.3], size=[0.4, 0.4, 0.6]),
        dict(id=6, label="dispenser", center=[0.0, 2.0, 1.4], size=[0.3, 0.2, 0.4]),
    ])
    p = parse_of("there are some plants next to this cabinet", sc)
    assert p.target is not None and p.target.head == "cabinet"
    assert answer("there are some plants next to this cabinet", sc) == 2
    # "there is no X above this Y": the Y with no X above it
    assert answer("there is no dispenser above this trash can.", sc) == 5
    # no "this": the existential's object stays the target
    assert answer("there is a plant next to the cabinet", sc) == 3
    p = parse_of("there is a plant on this wall", sc)
    assert p.target is not None and p.target.head == "plant"


def test_what_can_be_seen_is_not_the_target():
    sc = make_scene("seen", [
        dict(id=1, label="table", center=[0.0, 1.0, 0.4], size=[1.0, 0.8, 0.8]),
        dict(id=2, label="door", center=[0.0, 0.0, 1.0], size=[0.9, 0.1, 2.0]),
        dict(id=3, label="door", center=[5.0, 4.0, 1.0], size=[0.9, 0.1, 2.0]),
        dict(id=4, label="chair", center=[3.0, 3.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=5, label="chair", center=[0.0, 3.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=6, label="lamp", center=[0.0, 3.5, 0.3], size=[0.3, 0.3, 0.6]),
    ])
    p = parse_of("a table can be seen next to the door.", sc)
    assert p.target is not None and p.target.head == "door"
    assert answer("a table can be seen next to the door.", sc) == 2
    assert answer("it is a chair. a lamp can also be seen next to it.", sc) == 5


def test_looking_for_is_a_selection_cue_not_a_viewpoint():
    sc = make_scene("looking-for", [
        dict(id=1, label="door", center=[0.0, 0.0, 1.0], size=[0.9, 0.1, 2.0]),
        dict(id=2, label="door", center=[4.0, 0.0, 1.0], size=[0.9, 0.1, 2.0]),
        dict(id=3, label="desk", center=[2.0, 3.0, 0.4], size=[1.2, 0.6, 0.8]),
    ])
    p = parse_of("in the room the left door opens into, you are looking for the desk", sc)
    assert p.target is not None and p.target.head == "desk" and not p.views
    assert answer("in the room the left door opens into, you are looking for the desk", sc) == 3


def test_a_comparison_among_one_takes_in_labels_with_the_written_head_word():
    # "bin" names the trash can, but "the lowest bin" compares: the storage bins are bins too
    sc = make_scene("bins", [
        dict(id=1, label="trash can", center=[0.0, 0.0, 0.3], size=[0.4, 0.4, 0.6]),
        dict(id=2, label="storage bin", center=[2.0, 0.0, 0.15], size=[0.4, 0.4, 0.3]),
        dict(id=3, label="storage bin", center=[2.0, 0.0, 0.5], size=[0.4, 0.4, 0.3]),
    ])
    assert answer("the lowest bin", sc) == 2
    assert answer("the bin", sc) == 1


def test_the_one_takes_the_plural_group_of_its_own_sentence():
    # "the correct one" waits for a noun, but not past its sentence: the next sentence's noun is another object
    sc = make_scene("group-one", [
        dict(id=1, label="table", center=[0.0, 3.0, 0.4], size=[1.0, 1.0, 0.8]),
        dict(id=2, label="table", center=[3.0, 3.0, 0.4], size=[1.0, 1.0, 0.8]),
        dict(id=3, label="person", center=[3.0, 3.8, 0.9], size=[0.5, 0.4, 1.8]),
        dict(id=4, label="person", center=[-3.0, 0.0, 0.9], size=[0.5, 0.4, 1.8]),
    ])
    text = "facing the tables, the correct one is near the wall. there is a person by it."
    p = parse_of(text, sc)
    assert p.target is not None and p.target.head == "table"


def test_a_structure_before_a_noun_is_a_modifier():
    sc = make_scene("wall-compound", [
        dict(id=1, label="wall", center=[0.0, 1.0, 1.5], size=[6.0, 0.1, 3.0]),
        dict(id=2, label="paper towel dispenser", center=[0.0, 0.9, 1.3], size=[0.3, 0.15, 0.4]),
        dict(id=3, label="sink", center=[0.0, 0.6, 0.8], size=[0.5, 0.4, 0.2]),
    ])
    p = parse_of("the wall paper dispenser. it is above the sink.", sc)
    assert p.target is not None and p.target.head == "dispenser" and "wall" not in p.target.alt_heads
    assert answer("the wall paper dispenser. it is above the sink.", sc) == 2


def test_the_others_and_style_words_before_one_are_no_target_nouns():
    sc = make_scene("others", [
        dict(id=1, label="bag", center=[0.0, 0.0, 0.3], size=[0.3, 0.3, 0.4]),
        dict(id=2, label="bag", center=[1.0, 0.0, 0.3], size=[0.8, 0.3, 0.4]),
        dict(id=3, label="bag", center=[2.0, 0.0, 0.3], size=[0.3, 0.3, 0.4]),
    ])
    p = parse_of("facing the bags, it is wider than the others.", sc)
    assert p.target is not None and p.target.head == "bag"
    p = parse_of("facing the bags, it is the large sized one.", sc)
    assert p.target is not None and p.target.head == "bag" and p.target.attrs == ["large"]
    assert answer("facing the bags, it is the large sized one.", sc) == 2


def test_a_label_written_in_two_words_before_the_phrase_tables():
    # "the back pack": the scene's "backpack", not "the back" (behind)
    sc = make_scene("backpack", [
        dict(id=1, label="backpack", center=[0.0, 0.0, 0.3], size=[0.3, 0.2, 0.5]),
        dict(id=2, label="chair", center=[0.5, 0.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=3, label="chair", center=[4.0, 0.0, 0.45], size=[0.5, 0.5, 0.9]),
    ])
    p = parse_of("the back pack next to the chair", sc)
    assert p.target is not None and p.target.head == "backpack"
    assert answer("the back pack next to the chair", sc) == 1


def test_a_part_named_as_the_target_names_its_owner():
    sc = make_scene("armrests", [
        dict(id=1, label="chair", center=[0.0, 0.0, 0.45], size=[0.6, 0.6, 0.9]),
        dict(id=2, label="desk", center=[0.0, 1.0, 0.4], size=[1.2, 0.6, 0.8]),
        dict(id=3, label="bed", center=[4.0, 0.0, 0.3], size=[2.0, 1.6, 0.6]),
    ])
    assert answer("it is dark and in front of the desk. there are two armrests on it.", sc) == 1
    assert answer("the headboard", sc) == 3


# ------------------------------------------------------------------ no target class named
@pytest.fixture(scope="module")
def washroom():
    return make_scene("washroom", [
        dict(id=1, label="sink", center=[0.0, 0.3, 0.85], size=[0.5, 0.4, 0.2]),
        dict(id=2, label="paper towel dispenser", center=[0.0, 0.05, 1.5], size=[0.3, 0.1, 0.4]),
        dict(id=3, label="soap dispenser", center=[3.0, 0.05, 1.2], size=[0.1, 0.1, 0.2]),
        dict(id=4, label="trash can", center=[1.0, 0.4, 0.3], size=[0.4, 0.4, 0.6]),
        dict(id=5, label="wall", center=[1.5, 0.0, 1.5], size=[5.0, 0.05, 3.0]),
        dict(id=6, label="object", center=[1.0, 0.3, 0.65], size=[0.2, 0.2, 0.1]),
        dict(id=7, label="towel rack", center=[3.0, 0.05, 0.9], size=[0.5, 0.1, 0.1]),
    ])


def test_a_pronoun_subject_with_no_class_is_any_object(washroom):
    # "it is wall mounted": the wall is where it is fixed; "under it a sink can be seen": it is above the sink
    p = parse_of("it is wall mounted. under it a sink can also be seen.", washroom)
    assert p.target is not None and p.target.classless and p.target.head is None
    assert sorted((m.kind, m.anchors[0].head) for m in p.target.mods) == [("above", "sink"), ("on", "wall")]
    assert answer("it is wall mounted. under it a sink can also be seen.", washroom) == 2
    # never a wall, never the anchor's own object
    assert answer("it is above the sink.", washroom) == 2


def test_a_generic_head_is_any_object_not_the_catch_all_label(washroom):
    # the scene's "object" label is one class among others; "the object" names no class
    assert answer("the object that is on the wall. it is next to the towel rack.", washroom) == 3
    assert answer("the object is a trash can.", washroom) == 4


def test_a_noun_described_against_it_is_not_the_class_less_target():
    sc = make_scene("couch", [
        dict(id=1, label="couch", center=[0.0, 0.0, 0.4], size=[2.0, 0.9, 0.8], front=[0.0, 1.0, 0.0]),
        dict(id=2, label="coffee table", center=[0.0, 1.3, 0.25], size=[1.0, 0.6, 0.5]),
        dict(id=3, label="lamp", center=[3.0, 0.0, 0.8], size=[0.3, 0.3, 1.6]),
        dict(id=4, label="cup", center=[0.0, 1.3, 0.55], size=[0.1, 0.1, 0.1]),
    ])
    text = "this is low and is in front of the couch. there is a cup sitting on top of it."
    p = parse_of(text, sc)
    assert p.target is not None and p.target.classless
    assert ("has_on", "cup") in [(m.kind, m.anchors[0].head) for m in p.target.mods]
    assert answer(text, sc) == 2
    # a facing / standing viewpoint keeps its object's class ("facing the lamps, it is the left one")
    assert not parse_of("facing the couch, the one on the left", sc).target.classless


def test_a_relation_to_the_other_spelling_of_the_class_keeps_the_written_label():
    # "recycling bin" and "trash can" are one normalised class; the scene labels both: the trash can is the
    # anchor, not another member of the target's own class (no widening to the storage bins)
    sc = make_scene("bins", [
        dict(id=1, label="trash can", center=[1.0, 0.0, 0.3], size=[0.4, 0.4, 0.6], color=[120, 120, 120]),
        dict(id=2, label="recycling bin", center=[0.4, 0.0, 0.3], size=[0.4, 0.4, 0.6], color=[120, 120, 120]),
        dict(id=3, label="storage bin", center=[-1.0, 0.0, 0.3], size=[0.4, 0.4, 0.6], color=[20, 40, 200]),
        dict(id=4, label="storage bin", center=[-2.0, 0.0, 0.3], size=[0.4, 0.4, 0.6], color=[20, 40, 200]),
    ])
    assert answer("the recycling bin is blue. it is to the left of the trash can.", sc) == 2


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


def test_the_size_of_flat_panels_is_their_face_not_their_depth():
    # an open door's box is deep, a closed one thin: "the smallest of the doors" compares the door leaves
    sc = make_scene("doors", [
        dict(id=1, label="door", center=[0.0, 0.0, 1.0], size=[0.9, 0.08, 1.95]),
        dict(id=2, label="door", center=[3.0, 0.0, 1.0], size=[0.22, 0.55, 1.9]),
        dict(id=3, label="door", center=[6.0, 0.0, 1.0], size=[0.9, 0.08, 2.0]),
        dict(id=4, label="box", center=[0.0, 2.0, 0.2], size=[0.3, 0.3, 0.3]),
        dict(id=5, label="box", center=[1.0, 2.0, 0.2], size=[0.5, 0.3, 0.3]),
    ])
    assert answer("the smallest of the doors", sc) == 2
    assert answer("the largest door", sc) == 3
    # solid objects keep their volume
    assert answer("the smallest box", sc) == 4


def test_with_an_object_in_front_of_it_or_behind_it_is_beside_the_target():
    # "the table with the chair in front of it": the chair is at the table (its own front, which the scene
    # does not record), not the viewer's front-most chair nor a relation of the chair
    sc = make_scene("with-front", [
        dict(id=1, label="table", center=[0.0, 0.0, 0.4], size=[1.2, 0.8, 0.8]),
        dict(id=2, label="table", center=[4.0, 0.0, 0.4], size=[1.2, 0.8, 0.8]),
        dict(id=3, label="chair", center=[4.0, -0.8, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=4, label="chair", center=[-2.0, 3.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=5, label="door", center=[5.5, -1.2, 1.0], size=[0.9, 0.06, 2.0]),
        dict(id=6, label="door", center=[-6.0, -3.0, 1.0], size=[0.9, 0.06, 2.0]),
        dict(id=7, label="plant", center=[-1.0, 0.0, 0.4], size=[0.4, 0.4, 0.8]),
    ])
    assert answer("the table with the chair in front of it", sc) == 2
    assert answer("the table with a plant behind it", sc) == 1
    assert answer("the door has a chair in front of it", sc) == 5
    for text in ("the table with the chair in front of it", "the door has a chair in front of it",
                 "the table with a plant behind it"):
        p = parse_of(text, sc)
        assert [m.kind for m in p.target.mods] == ["near"], text
        assert p.target.mods[0].anchors[0].mods == [], text  # the chair is not ranked front to back
        steps = compile_utterance(text, sc).steps
        assert [s.tool for s in steps if s.op == "call"] == ["find_near"], text


def test_with_an_object_under_or_above_it_puts_the_target_on_the_other_side():
    # "the table with a box under it": the table is above the box (not the lowest box, then near it)
    sc = make_scene("with-under", [
        dict(id=1, label="table", center=[0.0, 0.0, 0.4], size=[1.2, 0.8, 0.8]),
        dict(id=2, label="table", center=[4.0, 0.0, 0.4], size=[1.2, 0.8, 0.8]),
        dict(id=3, label="box", center=[4.0, 0.0, 0.15], size=[0.3, 0.3, 0.3]),
        dict(id=4, label="box", center=[-2.0, 3.0, 0.15], size=[0.3, 0.3, 0.3]),
        dict(id=5, label="picture", center=[0.0, 0.4, 1.6], size=[0.6, 0.05, 0.5]),
        dict(id=6, label="picture", center=[-6.0, 0.4, 1.6], size=[0.6, 0.05, 0.5]),
    ])
    assert answer("the table with a box under it", sc) == 2
    assert answer("the table with a picture above it", sc) == 1
    tools_of = [s.tool for s in compile_utterance("the table with the box beneath it", sc).steps if s.op == "call"]
    assert tools_of == ["find_above"]
    tools_of = [s.tool for s in compile_utterance("the table with a box next to it", sc).steps if s.op == "call"]
    assert tools_of == ["find_near"]


# ------------------------------------------------------------------ sides and middles of an anchor
@pytest.fixture(scope="module")
def meeting_table():
    """A 3.0 m x 1.0 m table along x; three chairs on its north side, two on its south side, one at its east
    end; a podium north of it, a window south-west of it, a door east of it; two cups on its top."""
    objs = [
        dict(id=1, label="table", center=[0.0, 0.0, 0.38], size=[3.0, 1.0, 0.76]),
        dict(id=2, label="chair", center=[-1.0, 0.75, 0.45], size=[0.5, 0.5, 0.9]),  # north
        dict(id=3, label="chair", center=[0.0, 0.75, 0.45], size=[0.5, 0.5, 0.9]),  # north, middle
        dict(id=4, label="chair", center=[1.0, 0.75, 0.45], size=[0.5, 0.5, 0.9]),  # north
        dict(id=5, label="chair", center=[-1.0, -0.75, 0.45], size=[0.5, 0.5, 0.9]),  # south
        dict(id=6, label="chair", center=[0.1, -0.75, 0.45], size=[0.5, 0.5, 0.9]),  # south, middle
        dict(id=7, label="chair", center=[1.85, 0.0, 0.45], size=[0.5, 0.5, 0.9]),  # east end
        dict(id=8, label="podium", center=[0.0, 2.5, 0.6], size=[0.6, 0.6, 1.2]),
        dict(id=9, label="window", center=[-1.0, -3.0, 1.2], size=[1.2, 0.1, 1.2]),
        dict(id=10, label="door", center=[4.0, 0.0, 1.0], size=[0.1, 0.9, 2.0]),
        dict(id=11, label="cup", center=[1.2, 0.3, 0.8], size=[0.1, 0.1, 0.1]),
        dict(id=12, label="cup", center=[0.1, -0.2, 0.8], size=[0.1, 0.1, 0.1]),
    ]
    return make_scene("meeting_table", objs)


@pytest.mark.parametrize("text, face", [
    ("the chair on the same side of the table as the podium", "same"),
    ("the chair on the side of the table by the window", "same"),
    ("the chair on the side of the table facing the window", "same"),
    ("the chair on the side of the table closest to the podium", "same"),
    ("the chair on the far side of the table from the podium", "opposite"),
    ("the chair on the opposite side of the table from the podium", "opposite"),
    ("the chair on the far side of the table", "viewer_far"),
    ("the chair on the near side of the table", "viewer_near"),
])
def test_a_side_of_an_anchor_named_by_another_object_parses(meeting_table, text, face):
    p = parse_of(text, meeting_table)
    mods = [(m.kind, [a.head for a in m.anchors], m.side_face) for m in p.target.mods]
    assert mods[0] == ("side_of", ["table"], face)
    # "by / closest to the window" also places the chair itself; "as", "from", "facing" only name the side
    assert [m[0] for m in mods[1:]] == (["near"] if " by " in text else ["closest"] if "closest" in text else [])
    assert compile_utterance(text, meeting_table).ignored_words == []


@pytest.mark.parametrize("text, expected", [
    ("the chair on the same side of the table as the podium, closest to the door", 4),
    ("the chair on the side of the table by the window, closest to the door", 6),
    ("the chair on the side of the table facing the podium, farthest from the door", 2),
    ("the chair on the far side of the table from the podium, closest to the door", 6),
    ("the chair closest to the door", 7),  # (without a side: the end chair)
])
def test_a_side_of_an_anchor_named_by_another_object(meeting_table, text, expected):
    assert answer(text, meeting_table) == expected, text


def test_the_middle_of_an_elongated_anchor(meeting_table):
    """"in the middle of the table": by the middle third of its length (a chair at the middle of a long side, a
    cup at the centre of its top); "in between the table" stays near it."""
    p = parse_of("the chair in the middle of the table", meeting_table)
    assert [m.kind for m in p.target.mods] == ["middle_of"]
    assert answer("the chair in the middle of the table closest to the window", meeting_table) == 6
    assert answer("the chair in the center of the table", meeting_table) == 3
    assert answer("the cup in the middle of the table", meeting_table) == 12
    assert [m.kind for m in parse_of("the chair in between the table", meeting_table).target.mods] == ["near"]


def test_side_and_middle_orders_in_the_anchor_frame(meeting_table):
    import numpy as np

    from sort3d.language.placement import middle_order, side_order
    chairs = [2, 3, 4, 5, 6, 7]
    order, held = side_order(meeting_table, chairs, [1], np.array([[0.0, 2.5]]))
    assert held == 3 and set(order[:3]) == {2, 3, 4}
    order, held = side_order(meeting_table, chairs, [1], np.array([[0.0, 2.5]]), opposite=True)
    assert held == 2 and set(order[:2]) == {5, 6}
    order, held = side_order(meeting_table, chairs, [1], np.array([[5.0, 0.2]]))  # off its east end
    assert (order[0], held) == (7, 1)
    order, held = middle_order(meeting_table, chairs, [1])
    assert held == 2 and order[:2] == [3, 6]
    assert middle_order(meeting_table, [11, 12], [8]) is None  # nothing on the (square) podium


def test_the_middle_of_a_square_anchor_is_for_what_stands_on_it():
    sc = make_scene("coffee-table", [
        dict(id=1, label="table", center=[0.0, 0.0, 0.2], size=[1.0, 1.0, 0.4]),
        dict(id=2, label="cup", center=[0.35, 0.3, 0.45], size=[0.1, 0.1, 0.1]),
        dict(id=3, label="cup", center=[0.05, -0.05, 0.45], size=[0.1, 0.1, 0.1]),
        dict(id=4, label="chair", center=[0.0, 0.8, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=5, label="chair", center=[0.8, 0.0, 0.45], size=[0.5, 0.5, 0.9]),
    ])
    assert answer("the cup in the middle of the table", sc) == 3
    from sort3d.language.placement import middle_order
    assert middle_order(sc, [2, 3], [1]) == ([3, 2], 1)  # on it: the one nearest its centre
    assert middle_order(sc, [4, 5], [1]) is None  # chairs around a square table have no middle


def test_a_constraint_holding_for_one_candidate_keeps_its_rank_credit():
    """Joint scoring: "at the end of the table" holds for one chair only (an explicit list of one); that chair is
    also the first of that constraint's order, so it gets the rank credit a ranked constraint ("near the lamp",
    holding for another chair) gives its best candidate: a weak second constraint does not outvote it."""
    sc = make_scene("end-and-near", [
        dict(id=1, label="table", center=[0.0, 0.0, 0.38], size=[2.4, 1.0, 0.76]),
        dict(id=2, label="chair", center=[1.55, 0.0, 0.45], size=[0.5, 0.5, 0.9]),  # east end
        dict(id=3, label="chair", center=[-0.4, 0.75, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=4, label="chair", center=[0.4, 0.75, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=5, label="chair", center=[0.4, -2.5, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=6, label="lamp", center=[0.3, 1.35, 0.8], size=[0.3, 0.3, 1.6]),
    ])
    assert answer("the chair at the end of the table, near the lamp", sc) == 2


def test_the_left_side_of_an_object_is_its_face_on_the_viewers_left():
    """"on the left / right side of the bed": beside the bed's face on the viewer's left, or on that half of it
    (a pillow on the bed), not anywhere left of the bed (the pillow on the floor 3 m away)."""
    sc = make_scene("bed-sides", [
        dict(id=1, label="bed", center=[0.0, 0.0, 0.3], size=[2.0, 1.6, 0.6]),
        dict(id=2, label="pillow", center=[0.7, 0.4, 0.65], size=[0.4, 0.6, 0.15]),
        dict(id=3, label="pillow", center=[0.7, -0.4, 0.65], size=[0.4, 0.6, 0.15]),
        dict(id=4, label="pillow", center=[-3.0, 2.0, 0.3], size=[0.4, 0.6, 0.15]),
        dict(id=5, label="nightstand", center=[1.0, 1.2, 0.3], size=[0.5, 0.5, 0.6]),
        dict(id=6, label="nightstand", center=[1.0, -1.2, 0.3], size=[0.5, 0.5, 0.6]),
        dict(id=7, label="lamp", center=[3.0, 0.0, 0.5], size=[0.3, 0.3, 1.0]),
    ])
    p = parse_of("the pillow on the left side of the bed", sc)
    assert [(m.kind, m.side_face, m.side_kind) for m in p.target.mods] == [("side_of", "viewer_left", "left")]
    assert answer("facing the lamp, the pillow on the left side of the bed", sc) == 2
    assert answer("facing the lamp, the pillow on the right side of the bed", sc) == 3
    assert answer("facing the lamp, the nightstand on the right side of the bed", sc) == 6
    # "the far left side of the table" stays an ordering at it
    assert parse_of("the pillow on the far left side of the bed", sc).target.sup == ("left", 0)


def test_a_face_named_by_a_direction(meeting_table):
    import numpy as np

    from sort3d.language.placement import side_order
    chairs = [2, 3, 4, 5, 6, 7]
    order, held = side_order(meeting_table, chairs, [1], direction=np.array([0.0, 1.0]))  # north
    assert held == 3 and set(order[:3]) == {2, 3, 4}
    order, held = side_order(meeting_table, chairs, [1], direction=np.array([1.0, 0.2]))  # east: the end
    assert (order[0], held) == (7, 1)
    order, held = side_order(meeting_table, [11, 12], [1], direction=np.array([0.0, -1.0]))  # on its top: the half
    assert (order[0], held) == (12, 1)
    assert side_order(meeting_table, chairs, [1]) is None  # neither a point nor a direction


def test_a_side_named_by_a_long_object_is_where_it_is_nearest():
    """"the side of the table by the wall": the wall's footprint point nearest the table names the face (off the
    table's east end here), not the wall's centre (which lies off its north side)."""
    sc = make_scene("side-by-wall", [
        dict(id=1, label="table", center=[0.0, 0.0, 0.38], size=[3.0, 1.0, 0.76]),
        dict(id=2, label="chair", center=[-1.0, 0.75, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=3, label="chair", center=[1.0, 0.75, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=4, label="chair", center=[1.85, 0.0, 0.45], size=[0.5, 0.5, 0.9]),  # east end
        dict(id=5, label="chair", center=[-1.85, 0.0, 0.45], size=[0.5, 0.5, 0.9]),  # west end
        dict(id=6, label="wall", center=[4.0, 3.0, 1.5], size=[0.1, 8.0, 3.0]),
    ])
    assert answer("the chair on the side of the table by the wall", sc) == 4


@pytest.mark.parametrize("text, expected", [("the box at the headboard", 2), ("the box near the head board", 2),
                                            ("the box by the footboard", 3)])
def test_a_part_that_ends_its_owner_is_that_end(text, expected):
    """"at the headboard" (no headboard object in the scan) is at the head of the bed: its end at the room's
    boundary; "by the footboard" the other end."""
    sc = make_scene("bed-ends", [
        dict(id=1, label="bed", center=[0.0, 0.0, 0.3], size=[2.0, 1.6, 0.6]),
        dict(id=2, label="box", center=[-1.3, 0.3, 0.15], size=[0.3, 0.3, 0.3]),
        dict(id=3, label="box", center=[1.3, 0.0, 0.15], size=[0.3, 0.3, 0.3]),
        dict(id=4, label="wall", center=[-1.6, 0.0, 1.5], size=[0.1, 5.0, 3.0]),
        dict(id=5, label="door", center=[4.0, 0.0, 1.0], size=[0.1, 0.9, 2.0]),
    ])
    p = parse_of(text, sc)
    assert [(m.kind, [(a.head, a.part) for a in m.anchors]) for m in p.target.mods][0][1][0][0] == "bed"
    assert answer(text, sc) == expected
    assert compile_utterance(text, sc).ignored_words == []
# ------------------------------------------------------------------ branch `inverse`
@pytest.fixture(scope="module")
def two_tables():
    return make_scene("inverse", [
        dict(id=1, label="table", center=[0.0, 0.0, 0.4], size=[1.2, 0.8, 0.8]),
        dict(id=2, label="table", center=[4.0, 0.0, 0.4], size=[1.2, 0.8, 0.8]),
        dict(id=3, label="lamp", center=[4.0, 0.0, 1.0], size=[0.3, 0.3, 0.4]),  # on table 2
        dict(id=4, label="lamp", center=[-3.0, 3.0, 0.2], size=[0.3, 0.3, 0.4]),  # on the floor, far away
        dict(id=5, label="towel", center=[0.0, 0.0, 0.25], size=[0.4, 0.1, 0.3]),  # hanging under table 1
        dict(id=6, label="towel", center=[-3.0, -3.0, 0.25], size=[0.4, 0.1, 0.3]),
    ])


@pytest.mark.parametrize("text, expected", [
    ("the table with a lamp sitting on top of it", 2),
    ("the table has a lamp placed on it", 2),
    ("the table that has a lamp resting on it", 2),
    ("the table has towels hanging below it", 1),
    ("the table with a towel hanging under it", 1),
])
def test_a_placement_participle_before_the_relation_to_it_keeps_the_inverse(two_tables, text, expected):
    """"has towels hanging below it", "with a lamp sitting on top of it": a participle between the possessed
    object and its relation back to the host; the host stands in the inverse relation (not on / below the
    object itself, and the participle is understood)."""
    p = parse_of(text, two_tables)
    assert p.target.head == "table"
    kinds = [m.kind for m in p.target.mods]
    assert kinds == (["has_on"] if expected == 2 else ["above"]), text
    assert not p.ignored
    assert answer(text, two_tables) == expected


@pytest.fixture(scope="module")
def pillows():
    return make_scene("inverse-pillows", [
        dict(id=1, label="pillow", center=[0.0, 0.0, 0.5], size=[0.5, 0.5, 0.2], color=[240, 240, 240]),
        dict(id=2, label="pillow", center=[0.0, 0.0, 0.7], size=[0.5, 0.5, 0.2], color=[230, 210, 30]),
        dict(id=3, label="pillow", center=[2.0, 0.0, 0.5], size=[0.5, 0.5, 0.2], color=[240, 240, 240]),
        dict(id=4, label="pillow", center=[2.0, 0.0, 0.7], size=[0.5, 0.5, 0.2], color=[40, 40, 200]),
        dict(id=5, label="couch", center=[1.0, 0.0, 0.2], size=[3.0, 0.9, 0.4]),
    ])


def test_an_indefinite_member_after_a_relation_to_the_target_is_another_one(pillows):
    """"... . on top of the pillow is a yellow pillow": the yellow pillow is another member of the class; the
    target is under it (the yellow is not the target's colour)."""
    text = "this white pillow is on the couch. on top of the pillow is a yellow pillow."
    p = parse_of(text, pillows)
    assert p.target.attrs == ["white"]
    inv = p.target.mods[-1]
    assert inv.kind == "has_on" and inv.anchors[0].head == "pillow" and inv.anchors[0].attrs == ["yellow"]
    assert answer(text, pillows) == 1
    assert answer("this white pillow is on the couch. on top of the pillow is a blue pillow.", pillows) == 3
    # the definite subject is still the target again
    p = parse_of("this is a white pillow. on top of the couch is the pillow.", pillows)
    assert p.target.attrs == ["white"] and p.target.mods[-1].kind == "on"


@pytest.fixture(scope="module")
def desks():
    return make_scene("inverse-desks", [
        dict(id=1, label="desk", center=[0.0, 0.0, 0.37], size=[1.2, 0.7, 0.74]),
        dict(id=2, label="desk", center=[3.0, 0.0, 0.37], size=[1.2, 0.7, 0.74]),
        dict(id=3, label="desk", center=[6.0, 0.0, 0.37], size=[1.2, 0.7, 0.74]),
        dict(id=4, label="monitor", center=[3.0, 0.1, 0.95], size=[0.5, 0.1, 0.4], color=[20, 20, 20]),
        dict(id=5, label="keyboard", center=[3.0, -0.2, 0.76], size=[0.4, 0.15, 0.03], color=[20, 20, 20]),
        dict(id=6, label="monitor", center=[6.0, 0.1, 0.95], size=[0.5, 0.1, 0.4], color=[235, 235, 235]),
        dict(id=7, label="book", center=[0.2, 0.0, 0.78], size=[0.2, 0.3, 0.05], color=[200, 30, 30]),
        dict(id=8, label="box", center=[-3.0, 3.0, 0.2], size=[0.4, 0.4, 0.4], color=[30, 30, 200]),
        dict(id=9, label="door", center=[8.0, 2.0, 1.0], size=[0.9, 0.06, 2.0]),
    ])


@pytest.mark.parametrize("text, expected", [
    ("the desk with a red item on it", 1),
    ("the desk that has a red object on it", 1),
    ("the desk has a black item on it", 2),
])
def test_a_generic_anchor_is_any_object_its_attributes_fit(desks, text, expected):
    """"has a pink item on it", "it has objects on it": a generic noun as an anchor names some object of any
    class (not the antecedent of a pronoun), picked by its attributes."""
    p = parse_of(text, desks)
    a = p.target.mods[0].anchors[0]
    assert p.target.mods[0].kind == "has_on" and a.classless and not a.pronoun
    assert answer(text, desks) == expected


def test_a_generic_anchor_no_object_fits_is_dropped(desks):
    # nothing in the scene reads green: the relation is dropped (not "any object at all")
    prog = compile_utterance("the desk with green objects on it", desks)
    assert [s.tool for s in prog.steps if s.op == "call"] == ["select"]
    assert "green" in prog.ignored_words


def test_attributes_joined_by_and_stay_one_noun_phrase(desks):
    p = parse_of("the desk has a red and white item on it", desks)
    assert p.target.attrs == []
    assert p.target.mods[0].anchors[0].attrs == ["red", "white"]


def test_subjects_conjoined_after_an_inverted_opening_relation_are_anchors_too(desks):
    """"on it is a monitor and a keyboard", "on it, there is one monitor, one keyboard, and one mouse"."""
    for text in ("this is a desk. on it is a monitor and a keyboard.",
                 "this is a desk. on it, there is one monitor, one keyboard, and one mouse."):
        p = parse_of(text, desks)
        mod = p.target.mods[-1]
        assert mod.kind == "has_on" and [a.head for a in mod.anchors] == ["monitor", "keyboard"], text
        assert answer(text, desks) == 2


def test_what_can_be_seen_keeps_its_own_with_phrase():
    """"a table with chairs can be seen in front of the bed": the table (with its chairs) is seen from the
    target; with no target yet, the target is the bed, behind the table."""
    sc = make_scene("inverse-seen", [
        dict(id=1, label="bed", center=[0.0, 0.0, 0.3], size=[2.0, 1.6, 0.6]),
        dict(id=2, label="bed", center=[0.0, 6.0, 0.3], size=[2.0, 1.6, 0.6]),
        dict(id=3, label="table", center=[0.0, 2.0, 0.4], size=[1.0, 0.8, 0.8]),
        dict(id=4, label="table", center=[5.0, 6.0, 0.4], size=[1.0, 0.8, 0.8]),
        dict(id=5, label="chair", center=[0.6, 2.0, 0.45], size=[0.5, 0.5, 0.9]),
    ])
    text = "a table with a chair can be seen in front of the bed."
    p = parse_of(text, sc)
    assert p.target.head == "bed"
    seen = p.target.mods[0].anchors[0]
    assert seen.head == "table" and [(m.kind, m.anchors[0].head) for m in seen.mods] == [("with", "chair")]
    assert answer(text, sc) == 1


def test_a_later_subject_related_to_an_earlier_anchor_describes_that_anchor(desks):
    """"the chair is at a desk. there is a monitor on the desk.": the desk the chair is at has the monitor
    on it (the sentence about the monitor says something about that desk)."""
    sc = make_scene("inverse-anchor", [
        dict(id=1, label="desk", center=[0.0, 0.0, 0.37], size=[1.2, 0.7, 0.74]),
        dict(id=2, label="desk", center=[4.0, 0.0, 0.37], size=[1.2, 0.7, 0.74]),
        dict(id=3, label="chair", center=[0.0, -0.7, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=4, label="chair", center=[4.0, -0.7, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=5, label="monitor", center=[4.0, 0.1, 0.95], size=[0.5, 0.1, 0.4]),
    ])
    for text in ("the chair is at a desk. there is a monitor on the desk.",
                 "the chair is at a desk. a monitor is kept on the desk."):
        p = parse_of(text, sc)
        desk = p.target.mods[0].anchors[0]
        assert desk.head == "desk" and [(m.kind, m.anchors[0].head) for m in desk.mods] == [("has_on", "monitor")]
        assert "monitor" not in p.ignored
        assert answer(text, sc) == 4


def test_and_after_a_possessed_object_with_its_tail_is_another_possessed_object(desks):
    """"it has a monitor on top and a keyboard in front of it", "the desk has a monitor on it and a window
    behind it": the second object after "and" is the host's too (not a loose noun phrase, not the first
    object's)."""
    p = parse_of("this is a desk. it has a monitor on top and a keyboard in front of it.", desks)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("has_on", ["monitor"]),
                                                                              ("near", ["keyboard"])]
    assert "keyboard" not in p.ignored
    p = parse_of("the door near the desk with a monitor on it and a keyboard on it", desks)
    desk = p.target.mods[0].anchors[0]
    assert [(m.kind, m.anchors[0].head) for m in desk.mods] == [("has_on", "monitor"), ("has_on", "keyboard")]
    p = parse_of("the desk that has a monitor on it, and a keyboard in front of it", desks)
    assert [m.kind for m in p.target.mods] == ["has_on", "near"]
    # a new subject after "on it and": not a second anchor of "on"
    p = parse_of("this is a desk. there is a monitor on it and a keyboard in front of the monitor.", desks)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("has_on", ["monitor"])]


@pytest.mark.parametrize("text", ["the desk with books stacked on top of it", "the desk has a box placed on top of it"])
def test_placement_verbs_before_on_top_of(desks, text):
    p = parse_of(text, desks)
    assert [m.kind for m in p.target.mods] == ["has_on"] and not p.ignored


@pytest.mark.parametrize("text", ["the desk that the keyboard is on", "the desk the keyboard sits on",
                                  "the desk which the keyboard is lying on."])
def test_a_relative_clause_with_the_target_as_stranded_object(desks, text):
    """"the desk (that) the keyboard is on": the clause's subject is another object; the target has it on."""
    p = parse_of(text, desks)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [("has_on", ["keyboard"])]
    assert answer(text, desks) == 2


def test_participles_before_a_side_of_its_own(pillows):
    """"it has another pillow on its right and a pillow laying flat on its left": the second pillow is on the
    target's left (the target is right of it), read through the participle and "flat"."""
    p = parse_of("this is a white pillow. it has a pillow on its right and a pillow laying flat on its left.",
                 pillows)
    assert [(m.kind, m.anchors[0].head) for m in p.target.mods] == [("left", "pillow"), ("right", "pillow")]
    assert p.target.attrs == ["white"]


@pytest.mark.parametrize("text, kind, anchor", [
    ("this is a desk. there is a monitor on top.", "has_on", "monitor"),
    ("this is a desk. a monitor sits on top.", "has_on", "monitor"),
    ("this is a desk. a box is underneath.", "above", "box"),
])
def test_another_objects_anchorless_vertical_relation_is_to_the_target(desks, text, kind, anchor):
    """"... . there is a monitor on top.": on top of the target (the monitor needs something to be on)."""
    p = parse_of(text, desks)
    assert [(m.kind, [a.head for a in m.anchors]) for m in p.target.mods] == [(kind, [anchor])]


@pytest.mark.parametrize("text, anchors", [
    ("this is a desk. a monitor and a keyboard are on it.", ["monitor", "keyboard"]),
    ("this is a desk. there is a monitor, a box and a keyboard on top of it.", ["monitor", "box", "keyboard"]),
])
def test_conjoined_subjects_related_to_the_target_are_all_anchors(desks, text, anchors):
    p = parse_of(text, desks)
    mod = p.target.mods[-1]
    assert mod.kind == "has_on" and [a.head for a in mod.anchors] == anchors
    assert answer(text, desks) == 2


def test_conjoined_seen_objects_each_relate_to_the_target():
    """"a table and a lamp can be seen next to it": one inverse relation per seen object."""
    sc = make_scene("inverse-seen-two", [
        dict(id=1, label="chair", center=[0.0, 0.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=2, label="chair", center=[5.0, 0.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=3, label="table", center=[5.8, 0.0, 0.4], size=[1.0, 0.8, 0.8]),
        dict(id=4, label="table", center=[0.8, 0.0, 0.4], size=[1.0, 0.8, 0.8]),
        dict(id=5, label="lamp", center=[5.0, 0.8, 0.5], size=[0.3, 0.3, 1.0]),
    ])
    text = "this is a chair. a table and a lamp can be seen next to it."
    p = parse_of(text, sc)
    assert [(m.kind, m.anchors[0].head) for m in p.target.mods] == [("near", "table"), ("near", "lamp")]
    assert answer(text, sc) == 2


def _desks_with_things(things):
    objs = [dict(id=k + 1, label="desk", center=[3.0 * k, 0.0, 0.37], size=[1.2, 0.7, 0.74]) for k in range(3)]
    for n, (label, desk) in enumerate(things):
        objs.append(dict(id=10 + n, label=label, center=[3.0 * (desk - 1) + 0.3 * n - 0.3, 0.1, 0.8],
                         size=[0.15, 0.1, 0.12]))
    objs.append(dict(id=20, label="door", center=[8.0, 1.0, 1.0], size=[0.9, 0.06, 2.0]))
    return make_scene("inverse-nothing", objs)


@pytest.mark.parametrize("text, expected", [
    ("the desk with nothing on it", 1),
    ("the desk that does not have anything on it", 1),
    ("the desk that has something on it and is closest to the door", 3),
])
def test_indefinite_pronouns_as_held_objects(text, expected):
    """"with nothing on it", "does not have anything on it", "has something on it": some object of any class
    (negated for "nothing")."""
    sc = _desks_with_things([("cup", 2), ("monitor", 3)])
    assert answer(text, sc) == expected


def test_anything_besides_leaves_out_a_class():
    """"without anything on it besides a monitor": objects other than monitors."""
    sc = _desks_with_things([("monitor", 1), ("cup", 1), ("cup", 2), ("monitor", 3)])
    text = "the desk without anything on it besides a monitor"
    assert parse_of(text, sc).target.mods[0].anchors[0].but == ["monitor"]
    assert answer(text, sc) == 3


@pytest.mark.parametrize("text", ["the bed with nightstands on both sides", "the bed with a nightstand on either side of it",
                                  "the bed has a nightstand to the left and to the right of it"])
def test_possessed_objects_on_two_opposite_sides_put_the_host_between_them(text):
    """"with nightstands on both sides", "has a pillow to the right and left": the host is between them."""
    sc = make_scene("inverse-both", [
        dict(id=1, label="bed", center=[0.0, 0.0, 0.3], size=[2.0, 1.6, 0.6]),
        dict(id=2, label="bed", center=[0.0, 5.0, 0.3], size=[2.0, 1.6, 0.6]),
        dict(id=3, label="nightstand", center=[-1.3, 5.0, 0.3], size=[0.5, 0.5, 0.6]),
        dict(id=4, label="nightstand", center=[1.3, 5.0, 0.3], size=[0.5, 0.5, 0.6]),
        dict(id=5, label="nightstand", center=[1.3, 0.0, 0.3], size=[0.5, 0.5, 0.6]),
    ])
    p = parse_of(text, sc)
    assert [m.kind for m in p.target.mods] == ["between"] and not p.ignored
    assert answer(text, sc) == 2


def test_an_ordinal_beyond_the_kept_group_counts_among_more():
    """"It is on the bed and the fourth from the left, in the middle": "in the middle" keeps three of five
    pillows, but a fourth one is counted among more of them: the ordering runs again on all of them (before:
    an out-of-range pick that took the first)."""
    objs = [dict(id=i, label="pillow", center=[0.5 * i, 0.0, 0.6], size=[0.4, 0.2, 0.3]) for i in range(1, 6)]
    objs.append(dict(id=9, label="bed", center=[1.5, 0.3, 0.3], size=[3.5, 2.0, 0.5]))
    sc = make_scene("pillows", objs)
    text = "there is a pillow. it is on the bed and the fourth from the left, in the middle."
    prog = compile_utterance(text, sc)
    res = execute(prog, sc)
    order = [s for s in prog.steps if s.op == "call" and s.tool == "order_left_to_right"]
    assert len(order) == 2 and order[-1].args["target"].take is None
    assert not res.errors
    # the viewer's left-to-right order of the row, counted among all five
    full = execute(compile_utterance("the pillow on the bed, fourth from the left", sc), sc).target_id
    assert res.target_id == full
    # an ordinal within the kept group stays within it
    prog2 = compile_utterance("there is a pillow. it is on the bed and the second from the left, in the middle.", sc)
    assert len([s for s in prog2.steps if s.op == "call" and s.tool == "order_left_to_right"]) == 1
