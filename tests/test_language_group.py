"""The compiler on same-class relations: "by itself", "next to the other chair", "between the other two"."""

from __future__ import annotations

import pytest

from sort3d.language import compile_utterance
from sort3d.language.compiler import compile_debug
from sort3d.program.executor import execute
from sort3d.scene.model import make_scene


def _scene():
    objs = [
        # two chairs side by side (1, 2) and one on its own (3); a desk and a door far from all of them
        dict(id=1, label="chair", center=[0.0, 0.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=2, label="chair", center=[0.6, 0.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=3, label="chair", center=[4.0, 3.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=10, label="desk", center=[4.0, -3.0, 0.4], size=[1.2, 0.6, 0.8]),
        dict(id=20, label="door", center=[-3.0, 3.0, 1.0], size=[1.0, 0.1, 2.0]),
        # three monitors in a row on the desk; 12 is the middle one but listed last
        dict(id=11, label="monitor", center=[3.6, -3.0, 1.0], size=[0.4, 0.1, 0.3]),
        dict(id=13, label="monitor", center=[4.4, -3.0, 1.0], size=[0.4, 0.1, 0.3]),
        dict(id=12, label="monitor", center=[4.0, -3.0, 1.0], size=[0.4, 0.1, 0.3]),
    ]
    return make_scene("group-lang", objs)


def _answer(text, scene):
    prog = compile_utterance(text, scene)
    return execute(prog, scene).target_id, prog


@pytest.mark.parametrize("text", [
    "the chair by itself",
    "pick the chair that sits all alone",
    "the lone chair",
    "the isolated chair",
    "the chair on its own",
    "the chair that is separate from the others",
    "choose the chair which stands apart from the rest",
    "the chair farthest from the other chairs",
    "the chair furthest away from the other two chairs",
    "the chair that is not next to the other chair",
])
def test_isolated_chair(text):
    s = _scene()
    got, prog = _answer(text, s)
    assert got == 3, text
    assert any(getattr(st, "tool", None) == "rank_within_group" for st in prog.steps)


@pytest.mark.parametrize("text", [
    "the chair next to the other chair",
    "the chair closest to the other chairs",
    "the chair beside another chair",
])
def test_clustered_chair(text):
    s = _scene()
    got, prog = _answer(text, s)
    assert got in (1, 2), text
    step = next(st for st in prog.steps if getattr(st, "tool", None) == "rank_within_group")
    assert step.args["relation"] == "clustered"


def test_second_closest_to_the_other_chairs_is_the_loner():
    got, _ = _answer("the second closest chair to the other chairs", _scene())
    assert got == 2


@pytest.mark.parametrize("text", [
    "the monitor between the other two monitors",
    "the monitor in between the other monitors",
    "the middle monitor",
    "the monitor in the middle",
])
def test_middle_monitor(text):
    got, _ = _answer(text, _scene())
    assert got == 12, text


def test_lone_word_does_not_take_the_target_as_anchor():
    _prog, parse, notes = compile_debug("the lone chair", _scene())
    assert parse.target is not None and parse.target.head == "chair"
    assert not any("dropped" in n for n in notes)


def test_by_itself_combines_with_another_relation():
    # both chairs 1/2 are near each other; "near the door" alone prefers chair 1; "by itself" wins as the
    # last-mentioned anchorless ordering
    s = _scene()
    got, prog = _answer("the chair near the door that is by itself", s)
    tools = [getattr(st, "tool", None) for st in prog.steps]
    assert "rank_within_group" in tools and "find_near" in tools
    assert got == 3


def test_other_class_anchor_is_unchanged():
    got, prog = _answer("the chair closest to the door", _scene())
    assert got == 1
    assert all(getattr(st, "tool", None) != "rank_within_group" for st in prog.steps)


def test_separate_from_another_class_is_farthest():
    got, prog = _answer("the chair separate from the desk", _scene())
    assert any(getattr(st, "tool", None) == "order_by_distance" for st in prog.steps)
    assert got == 3  # chair 3 is 5.45 m from the desk, chair 1 3.99 m


def test_middle_with_a_viewpoint_stays_the_viewers_order():
    got, prog = _answer("facing the door, the monitor in the middle", _scene())
    tools = [getattr(st, "tool", None) for st in prog.steps]
    assert "order_left_to_right" in tools and "rank_within_group" not in tools
    assert got == 12


def test_middle_of_the_room_is_not_the_groups_middle():
    _got, prog = _answer("the chair in the middle of the room", _scene())
    assert all(getattr(st, "tool", None) != "rank_within_group" for st in prog.steps)


def _walls_scene():
    objs = [
        # wall A (y = -1.5, two segments) with three chairs against it; wall B (y = 1.5) with two chairs and a
        # window; a fourth chair stands in the middle of the room between the walls
        dict(id=1, label="wall", center=[-1.0, -1.55, 1.25], size=[2.0, 0.1, 2.5]),
        dict(id=2, label="wall", center=[1.0, -1.55, 1.25], size=[2.0, 0.1, 2.5]),
        dict(id=3, label="wall", center=[0.0, 1.55, 1.25], size=[4.0, 0.1, 2.5]),
        dict(id=4, label="window", center=[2.0, 1.55, 1.5], size=[1.0, 0.1, 1.0]),
        dict(id=10, label="chair", center=[-1.0, -1.2, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=11, label="chair", center=[1.0, -1.2, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=12, label="chair", center=[0.0, -1.2, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=13, label="chair", center=[-0.3, 1.2, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=14, label="chair", center=[2.0, 1.2, 0.6], size=[0.5, 0.5, 1.2]),
        dict(id=15, label="chair", center=[0.4, 0.3, 0.45], size=[0.5, 0.5, 0.9]),
    ]
    return make_scene("walls-lang", objs)


@pytest.mark.parametrize("text", [
    "There are three chairs on a wall. It is the one in the middle.",
    "the middle one of the three chairs against the wall",
    "the chair in the middle of the three chairs by the wall",
])
def test_ordering_within_the_counted_group(text):
    # the middle of the three chairs standing together against one wall, not of all the chairs (15), nor
    # of those within a relation's threshold
    s = _walls_scene()
    got, prog = _answer(text, s)
    assert got == 12, (text, prog.steps)


def test_floor_objects_on_a_wall_stand_against_it():
    # nothing hangs on the walls: "on the wall" ranks by closeness (the chair in the middle of the room is
    # not on a wall)
    s = _walls_scene()
    prog = compile_utterance("the chair on the wall", s)
    assert any(getattr(st, "tool", None) == "find_near" for st in prog.steps)
    assert execute(prog, s).target_id != 15


@pytest.mark.parametrize("text", [
    "It is a chair against the wall, the middle one of the three.",
    "the chair by the wall, in the middle of the three",
])
def test_bare_count_after_of_is_the_group_size(text):
    s = _walls_scene()
    got, prog = _answer(text, s)
    assert got == 12, (text, prog.steps)
    assert "three" not in prog.ignored_words


def test_the_side_with_a_count_names_the_group():
    # "the side with three chairs": the three standing together against wall A, their middle one (12); the
    # "with" is no relation to the other chairs (the clustered reading would pick another)
    s = _walls_scene()
    got, prog = _answer("On the side with 3 chairs pushed against the wall, the middle chair.", s)
    assert got == 12, prog.steps
    assert not any(getattr(st, "tool", None) == "rank_within_group" and st.args.get("relation") == "clustered"
                   for st in prog.steps)


def test_a_counted_group_with_no_other_constraint_stands_together():
    # "the side with two monitors, the bigger one": one of the two standing together (21, 22), not the
    # largest monitor of the room (33)
    s = make_scene("monitors", [
        dict(id=21, label="monitor", center=[0.0, 0.0, 1.0], size=[0.4, 0.1, 0.3]),
        dict(id=22, label="monitor", center=[0.5, 0.0, 1.0], size=[0.6, 0.1, 0.4]),
        dict(id=31, label="monitor", center=[4.0, 0.0, 1.0], size=[0.4, 0.1, 0.3]),
        dict(id=32, label="monitor", center=[5.5, 0.0, 1.0], size=[0.4, 0.1, 0.3]),
        dict(id=33, label="monitor", center=[7.0, 0.0, 1.0], size=[0.8, 0.1, 0.5]),
    ])
    got, prog = _answer("The side with two monitors, the bigger one.", s)
    assert got == 22, prog.steps


def test_the_others_count_is_not_the_group():
    s = _scene()
    p, parse, _ = compile_debug("the monitor in the middle of the other two", s)
    assert parse.target.number is None
    assert execute(p, s).target_id == 12


def _two_tables_scene():
    objs = [
        # a floor 6 x 6 m centred at the origin; table 1 by the wall, table 2 in the middle of the room
        dict(id=30, label="floor", center=[0.0, 0.0, 0.0], size=[6.0, 6.0, 0.05]),
        dict(id=1, label="table", center=[2.4, 2.4, 0.4], size=[1.0, 0.8, 0.8]),
        dict(id=2, label="table", center=[0.1, 0.0, 0.4], size=[1.0, 0.8, 0.8]),
    ]
    return make_scene("two-tables", objs)


@pytest.mark.parametrize("text, want", [
    ("there is a wooden table. placed in the middle of the room.", 2),
    ("the table is placed in the center of the room.", 2),
])
def test_verb_in_before_the_middle_of_the_room_is_a_location(text, want):
    # the "in" of "placed in" opens the room-middle phrase (the table nearer the room centre), not a
    # containment relation with no anchor
    got, _prog = _answer(text, _two_tables_scene())
    assert got == want
