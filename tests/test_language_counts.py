"""Counted and explicitly other members of the target's own class (``sort3d.language.counts`` and the
compiler's use of it): "two other monitors to the right of it", "between two other chairs", "next to the
other three pillows", "the picture above another picture", "another gray trash can"."""

from __future__ import annotations

from sort3d.language import compile_utterance, explain_parse
from sort3d.language.counts import between_order, near_count_order, side_count_order, stack_order
from sort3d.program.executor import execute
from sort3d.program.ir import CallStep, Program
from sort3d.scene.model import make_scene


def _answer(p: Program, scene) -> int | None:
    return execute(p, scene).target_id


def _tools(p: Program) -> list[str]:
    return [s.tool for s in p.steps if isinstance(s, CallStep)]


def _two_rows():
    # two rows of three monitors: x = 0, 0.6, 1.2 and x = 5, 5.6, 6.2
    objs = [dict(id=i + 1, label="monitor", center=[x, 0.0, 1.0], size=[0.5, 0.2, 0.4])
            for i, x in enumerate([0.0, 0.6, 1.2, 5.0, 5.6, 6.2])]
    return make_scene("rows", objs)


def test_side_count_is_read_against_each_candidates_own_neighbours():
    scene = _two_rows()
    ids = [1, 2, 3, 4, 5, 6]
    coord = {i: float(scene.centers[scene.index_of(i), 0]) for i in ids}  # left to right = +x
    # "there are two other monitors to the right of it": the left end of either row, not only the room's leftmost
    order, held = side_count_order(scene, ids, ids, coord, 2, 1)
    assert held == 2 and set(order[:2]) == {1, 4}
    # "to the left of it are two other monitors": the right ends
    order, held = side_count_order(scene, ids, ids, coord, 2, -1)
    assert set(order[:held]) == {3, 6}
    # "one monitor to the right of it": its nearest one is on the right (never for a row's right end)
    order, held = side_count_order(scene, ids, ids, coord, 1, 1)
    assert {1, 4} <= set(order[:held]) and not {3, 6} & set(order[:held])


def test_between_two_others_is_local():
    scene = _two_rows()
    ids = [1, 2, 3, 4, 5, 6]
    order, held = between_order(scene, ids, ids)
    assert set(order[:held]) == {2, 5}


def test_near_count_needs_that_many_close_members():
    objs = [dict(id=i + 1, label="pillow", center=[x, 0.0, 0.5], size=[0.4, 0.3, 0.3])
            for i, x in enumerate([0.0, 0.45, 0.9, 1.35])]
    objs.append(dict(id=9, label="pillow", center=[4.0, 0.0, 0.5], size=[0.4, 0.3, 0.3]))
    scene = make_scene("pillows", objs)
    ids = [1, 2, 3, 4, 9]
    order, held = near_count_order(scene, ids, ids, 3)  # "next to the other three pillows"
    assert set(order[:held]) == {1, 2, 3, 4}
    assert order[0] in {2, 3}  # its third nearest is closest for the inner ones


def _pictures():
    return make_scene("pictures", [
        # a column of two on one wall; two side by side on another, higher than both
        dict(id=1, label="picture", center=[0.0, 3.0, 1.0], size=[0.6, 0.05, 0.4]),
        dict(id=2, label="picture", center=[0.0, 3.0, 1.6], size=[0.6, 0.05, 0.4]),
        dict(id=3, label="picture", center=[3.0, 0.0, 1.9], size=[0.6, 0.05, 0.4]),
        dict(id=4, label="picture", center=[4.0, 0.0, 2.0], size=[0.6, 0.05, 0.4]),
        dict(id=10, label="door", center=[1.5, 3.0, 1.0], size=[0.9, 0.1, 2.0]),
    ])


def test_stack_order():
    scene = _pictures()
    ids = [1, 2, 3, 4]
    order, held = stack_order(scene, ids, ids, True, None)  # above another picture: one below it
    assert order[:held] == [2]
    order, held = stack_order(scene, ids, ids, False, None)  # below another picture
    assert order[:held] == [1]
    order, held = stack_order(scene, ids, ids, True, 2)  # "with two pictures below it": none
    assert held == 0


def test_picture_above_another_picture_is_the_stacked_one():
    scene = _pictures()
    # the whole class's top-most (4) is not above another picture; picture 2 is (picture 1 under it)
    p = compile_utterance("the picture that is above another picture", scene)
    assert _answer(p, scene) == 2
    p = compile_utterance("the picture under another picture", scene)
    assert _answer(p, scene) == 1


def test_box_under_another_box():
    scene = make_scene("boxes", [
        dict(id=1, label="box", center=[0.0, 0.0, 0.2], size=[0.4, 0.4, 0.4]),
        dict(id=2, label="box", center=[0.0, 0.0, 0.6], size=[0.4, 0.4, 0.4]),
        dict(id=3, label="box", center=[3.0, 0.0, 0.1], size=[0.3, 0.3, 0.2]),  # the lowest, alone
    ])
    p = compile_utterance("the box under another box", scene)
    assert _answer(p, scene) == 1
    p = compile_utterance("the box on top of the other box", scene)
    assert _answer(p, scene) == 2


def test_other_and_count_are_parsed_on_the_anchor():
    scene = _two_rows()
    t = explain_parse("the monitor is on the desk. there are two other monitors to the right of it.", scene).target
    assert t is not None and t.head == "monitor"
    a = t.mods[-1].anchors[0]
    assert a.other and a.number == 2 and t.mods[-1].kind == "left"
    t = explain_parse("the monitor next to a similar monitor", scene).target
    assert t is not None and t.mods[-1].anchors[0].other


def test_counted_others_on_a_side_uses_the_view_ordering():
    scene = _two_rows()
    p = compile_utterance("this is a monitor. there are two other monitors to the right of it.", scene)
    assert "order_left_to_right" in _tools(p)
    assert any(isinstance(st, CallStep) and "2 of its 2 nearest of its class" in st.why for st in p.steps)
    got = _answer(p, scene)
    # the end of a row of three with both neighbours on one side: 1 or 4 from one side, 3 or 6 from the other
    assert got in {1, 3, 4, 6}


def test_next_to_the_other_three_pillows():
    objs = [dict(id=i + 1, label="pillow", center=[x, 0.0, 0.5], size=[0.4, 0.3, 0.3], color=[200, 60, 60])
            for i, x in enumerate([0.0, 0.45, 0.9, 1.35])]
    # a pair: the big white pillow 9 (the attributes alone pick it) next to one other pillow, not three
    objs.append(dict(id=9, label="pillow", center=[4.0, 0.0, 0.5], size=[0.7, 0.4, 0.4], color=[250, 250, 250]))
    objs.append(dict(id=10, label="pillow", center=[4.3, 0.0, 0.5], size=[0.4, 0.3, 0.3], color=[200, 60, 60]))
    objs[1]["color"] = [215, 215, 215]
    objs[1]["size"] = [0.5, 0.32, 0.32]
    scene = make_scene("pillows", objs)
    p = compile_utterance("the big white pillow next to the other three pillows", scene)
    assert _answer(p, scene) == 2


def test_another_member_with_the_same_words_is_never_the_candidate_itself():
    # two stacked gray pillows; the greyest is the lower one, which is the target
    scene = make_scene("stack", [
        dict(id=1, label="pillow", center=[0.0, 0.0, 0.6], size=[0.5, 0.5, 0.2], color=[128, 128, 128]),
        dict(id=2, label="pillow", center=[0.0, 0.0, 0.8], size=[0.5, 0.5, 0.2], color=[136, 136, 136]),
        dict(id=3, label="pillow", center=[3.0, 0.0, 0.6], size=[0.5, 0.5, 0.2], color=[200, 60, 60]),
    ])
    # "another gray pillow" is another member of the class, not the greyest one (the target itself)
    p = compile_utterance("this is a gray pillow. it is below another gray pillow", scene)
    assert _answer(p, scene) == 1
    # without "another" the speaker's words single out a different object: the greyest is the anchor
    p = compile_utterance("the pillow below the gray pillow", scene)
    assert _answer(p, scene) != 1


def test_a_word_for_the_own_class_after_with_is_its_face():
    scene = make_scene("screens", [
        dict(id=1, label="monitor", center=[0.0, 0.0, 1.0], size=[0.5, 0.2, 0.4], color=[230, 120, 200]),
        dict(id=2, label="monitor", center=[0.8, 0.0, 1.0], size=[0.5, 0.2, 0.4], color=[20, 20, 20]),
        dict(id=3, label="monitor", center=[4.0, 0.0, 1.0], size=[0.5, 0.2, 0.4], color=[30, 30, 30]),
    ])
    p = compile_utterance("the monitor with a pink screen", scene)
    assert _answer(p, scene) == 1
    t = explain_parse("the monitor with a pink screen", scene).target
    assert t is not None and "pink" in t.attrs and not t.mods


def test_a_counted_group_is_one_that_stands_apart():
    # a row of four chairs 0.6 m apart and, far away, a row of exactly three 0.7 m apart: "the three" are
    # the row of three (the tightest three would be part of the row of four)
    objs = [dict(id=i + 1, label="chair", center=[x, 0.0, 0.45], size=[0.5, 0.5, 0.9])
            for i, x in enumerate([0.0, 0.6, 1.2, 1.8])]
    objs += [dict(id=i + 11, label="chair", center=[x, 5.0, 0.45], size=[0.5, 0.5, 0.9])
             for i, x in enumerate([0.0, 0.7, 1.4])]
    scene = make_scene("rows of chairs", objs)
    p = compile_utterance("the middle one of the three chairs", scene)
    assert _answer(p, scene) == 12


def test_counts_on_both_sides_give_the_position_in_the_row():
    objs = [dict(id=i + 1, label="chair", center=[x, 0.0, 0.45], size=[0.5, 0.5, 0.9])
            for i, x in enumerate([0.0, 0.6, 1.2, 1.8])]
    scene = make_scene("row of chairs", objs)
    ids = [1, 2, 3, 4]
    coord = {i: float(scene.centers[scene.index_of(i), 0]) for i in ids}
    # "two chairs to the right, and one chair to the left": two of its three nearest on the right
    order, held = side_count_order(scene, ids, ids, coord, 2, 1, total=3)
    assert order[:held] == [2]
    order, held = side_count_order(scene, ids, ids, coord, 1, -1, total=3)
    assert order[:held] == [2]
    t = explain_parse("the chair is in a row of chairs. there are two chairs to the right, and one chair to the left.",
                      scene).target
    assert t is not None and t.head == "chair"
    sides = [(x.kind, x.anchors[0].number) for x in t.mods if x.anchors]
    assert sides == [("left", 2), ("right", 1)]  # the target is left of two chairs and right of one


def test_the_nth_from_an_object_counts_from_it():
    scene = make_scene("desks", [
        dict(id=1, label="desk", center=[0.0, 4.0, 0.4], size=[1.2, 0.6, 0.8]),
        dict(id=2, label="desk", center=[0.0, 2.5, 0.4], size=[1.2, 0.6, 0.8]),
        dict(id=3, label="desk", center=[0.0, 1.0, 0.4], size=[1.2, 0.6, 0.8]),
        dict(id=9, label="window", center=[0.0, 4.9, 1.5], size=[1.2, 0.1, 1.0]),
    ])
    for text in ("the 2nd desk from the window", "the second desk from the window"):
        p = compile_utterance(text, scene)
        assert "order_by_distance" in _tools(p), text
        assert _answer(p, scene) == 2, text
    # "the third desk from the window": the farthest of three
    p = compile_utterance("the third desk from the window", scene)
    assert _answer(p, scene) == 3


def test_left_of_another_member_has_its_nearest_member_on_that_side():
    # a white monitor, a black one, a white one in a row by a wall, and a black one alone at the far end: "left
    # of another monitor" holds for those whose nearest monitor is on their right (seen from the room side)
    scene = make_scene("monitors", [
        dict(id=1, label="monitor", center=[0.0, 0.0, 1.0], size=[0.5, 0.2, 0.4], color=[240, 240, 240]),
        dict(id=2, label="monitor", center=[0.6, 0.0, 1.0], size=[0.5, 0.2, 0.4], color=[20, 20, 20]),
        dict(id=3, label="monitor", center=[1.1, 0.0, 1.0], size=[0.5, 0.2, 0.4], color=[240, 240, 240]),
        dict(id=4, label="monitor", center=[5.0, 0.0, 1.0], size=[0.5, 0.2, 0.4], color=[20, 20, 20]),
        dict(id=8, label="wall", center=[2.5, 0.5, 1.5], size=[8.0, 0.1, 3.0]),
        dict(id=9, label="wall", center=[2.5, -4.5, 1.5], size=[8.0, 0.1, 3.0]),
    ])
    p = compile_utterance("this is a black monitor. it is to the left of another monitor.", scene)
    steps = [st for st in p.steps if isinstance(st, CallStep) and "1 of its 1 nearest" in st.why]
    assert steps, [st.model_dump() for st in p.steps]
    held = set(steps[0].args["target"])
    assert held in ({1, 2}, {3, 4})  # which end is "left" depends on the default observer's side
    assert _answer(p, scene) == (2 if held == {1, 2} else 4)


def test_a_predicative_unit_noun_is_the_target():
    scene = make_scene("rolls", [
        dict(id=1, label="toilet", center=[0.0, 0.0, 0.4], size=[0.4, 0.7, 0.8]),
        dict(id=2, label="toilet paper", center=[0.0, 0.25, 0.85], size=[0.12, 0.12, 0.1]),
        dict(id=3, label="toilet paper", center=[0.0, 0.25, 0.95], size=[0.12, 0.12, 0.1]),
        dict(id=4, label="toilet paper", center=[1.5, 0.0, 0.05], size=[0.12, 0.12, 0.1]),
    ])
    text = "the toilet paper is in a stack on the toilet. it is the highest roll in the pile."
    t = explain_parse(text, scene).target
    assert t is not None and t.head == "toilet paper" and t.sup == ("bottom", -1)
    assert _answer(compile_utterance(text, scene), scene) == 3
