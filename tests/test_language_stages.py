"""Direct tests of the language stages: tokens, chunks, parse, constraint plan, builder."""

from __future__ import annotations

import copy

import pytest

from sort3d.language.builder import ProgramBuilder
from sort3d.language.chunks import Chunk, ChunkKind, chunk, classify_word
from sort3d.language.compiler import compile_debug
from sort3d.language.constraints import (
    OrdinalConstraint,
    RelationConstraint,
    SuperlativeConstraint,
    plan_constraints,
)
from sort3d.language.mentions import Mention, Mod
from sort3d.language.nouns import noun_index
from sort3d.language.parser import parse_chunks, split_commands
from sort3d.language.tokens import tokenize
from sort3d.program.ir import CallStep, VarRef
from sort3d.scene.model import make_scene

K = ChunkKind


@pytest.fixture(scope="module")
def scene():
    objs = [
        dict(id=1, label="chair", center=[0.0, 0.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=2, label="chair", center=[2.0, 0.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=3, label="chair", center=[4.0, 0.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=10, label="desk", center=[2.0, 0.9, 0.4], size=[1.2, 0.6, 0.8]),
        dict(id=20, label="window", center=[0.0, 4.9, 1.5], size=[1.2, 0.1, 1.0]),
        dict(id=40, label="couch", center=[0.5, 4.0, 0.3], size=[2.0, 0.9, 0.6]),
        dict(id=41, label="couch", center=[4.5, 4.0, 0.3], size=[2.0, 0.9, 0.6]),
        dict(id=50, label="pillow", center=[0.5, 4.0, 0.7], size=[0.4, 0.4, 0.2]),
        dict(id=51, label="pillow", center=[4.5, 4.0, 0.7], size=[0.4, 0.4, 0.2]),
        dict(id=70, label="trash can", center=[5.5, 1.0, 0.3], size=[0.4, 0.4, 0.6]),
    ]
    return make_scene("stages", objs)


def chunks_of(text, scene):
    return chunk(tokenize(text), noun_index(scene))


def parse_of(text, scene):
    index = noun_index(scene)
    return parse_chunks(chunk(tokenize(text), index), index)


# ------------------------------------------------------------------ tokens
@pytest.mark.parametrize("text, toks", [
    ("The chair isn't near the desk.", ["the", "chair", "is", "not", "near", "the", "desk", "."]),
    ("its the one on the left", ["it", "is", "the", "one", "on", "the", "left"]),
    ("the desk's lamp", ["the", "desk", "lamp"]),
    ("night-stand / trash_can", ["night", "stand", "trash", "can"]),
    ("It\u2019s they're", ["it", "is", "they", "are"]),
    ("", []),
    # a function word typed twice is one; other repeated words stay
    ("at the the end of the table", ["at", "the", "end", "of", "the", "table"]),
    ("next to to the desk", ["next", "to", "the", "desk"]),
    ("very very big", ["very", "very", "big"]),
])
def test_tokenize(text, toks):
    assert tokenize(text) == toks


# ------------------------------------------------------------------ chunks
def test_chunk_kinds_and_longest_match(scene):
    ch = chunks_of("facing the window, the second trash can not next to the desk", scene)
    kinds = [c.kind for c in ch]
    assert kinds == [K.VIEW, K.DET, K.NOUN, K.PUNCT, K.DET, K.ORD, K.NOUN, K.NEG, K.REL, K.DET, K.NOUN]
    assert ch[6].toks == ("trash", "can") and ch[6].value == "trash can"
    assert ch[8].value == "near" and ch[5].value == 2
    assert all(isinstance(c.kind, ChunkKind) for c in ch)
    assert isinstance(ch, tuple)


def test_chunk_light_colour_vs_noun(scene):
    ch = chunks_of("the light gray chair", scene)
    assert [c.kind for c in ch] == [K.DET, K.ATTR, K.ATTR, K.NOUN]


def test_classify_word_without_is_negated_with():
    out = classify_word("without", 0)
    assert [(c.kind, c.value) for c in out] == [(K.NEG, None), (K.REL, "with")]
    assert classify_word("3rd", 0)[0] == Chunk(K.ORD, ("3rd",), 3, 0)
    assert classify_word("zzyzx", 5)[0].kind == K.UNK


def test_chunks_are_frozen(scene):
    c = chunks_of("the chair", scene)[0]
    with pytest.raises(AttributeError):
        c.kind = K.UNK  # type: ignore[misc]


# ------------------------------------------------------------------ parse
def test_parse_target_relation_anchor(scene):
    p = parse_of("the chair next to the desk", scene)
    t = p.target
    assert t is not None and t.head == "chair" and len(t.mods) == 1
    mod = t.mods[0]
    assert mod.kind == "near" and mod.anchors[0].head == "desk" and not mod.neg


def test_parse_nesting_follows_the_scene(scene):
    # two couches: "next to the window" modifies the couch; one desk: it stays on the pillow
    p = parse_of("the pillow on the couch next to the window", scene)
    couch = p.target.mods[0].anchors[0]
    assert p.target.head == "pillow" and [m.kind for m in p.target.mods] == ["on"]
    assert couch.head == "sofa" and [m.kind for m in couch.mods] == ["near"]
    p2 = parse_of("the chair near the desk next to the window", scene)
    assert [m.kind for m in p2.target.mods] == ["near", "near"]


def test_parse_negation_and_viewpoint(scene):
    p = parse_of("facing the window, the chair that is not next to the desk", scene)
    assert p.target.head == "chair"
    assert [(v.role, v.obj.head) for v in p.views] == [("facing", "window")]
    assert p.target.mods[0].neg and p.target.mods[0].kind == "near"


def test_parse_negation_stops_at_the_sentence_end(scene):
    # "no" before an unknown word negates nothing in the next sentence
    p = parse_of("a chair with no frills. it is next to the desk.", scene)
    assert p.target.head == "chair"
    assert [(m.kind, m.neg, m.anchors[0].head) for m in p.target.mods] == [("near", False, "desk")]
    p2 = parse_of("the chair that is not. next to the desk", scene)
    assert not any(m.neg for m in p2.target.mods)


@pytest.mark.parametrize("text, mods", [
    ("the chair on the far side", [("farthest", None)]),
    ("the chair on this side", [("closest", None)]),  # the viewer's near side (front-to-back from the viewer)
    ("the chair on either side", []),
    ("the chair on one side of the desk", [("near", "desk")]),
    ("the chair on the desk", [("on", "desk")]),
    ("the chair on the middle left.", [("middle", None), ("left", None)]),
])
def test_parse_on_a_side_is_no_support(scene, text, mods):
    # "on the far side" / "on this side" name no support ("on top"): only what the side words say is read
    p = parse_of(text, scene)
    assert [(m.kind, m.anchors[0].head if m.anchors else None) for m in p.target.mods] == mods


@pytest.mark.parametrize("text, mods", [
    ("it is the chair closest to the corner.", [("corner", None)]),
    ("the chair further from the corner", [("corner", -1)]),
    ("the chair closest to the corner of the room", [("corner", None)]),
])
def test_parse_closest_to_the_corner_ranks_by_the_room_corner(scene, text, mods):
    p = parse_of(text, scene)
    assert p.target.head == "chair"
    assert [(m.kind, m.ordinal) for m in p.target.mods] == mods


def test_parse_closest_to_the_corner_of_an_object_is_no_room_corner(scene):
    p = parse_of("the chair closest to the corner of the desk", scene)
    assert [m.kind for m in p.target.mods] != ["corner"]


def test_parse_facing_mid_sentence_is_a_relation(scene):
    p = parse_of("the chair facing the desk", scene)
    assert p.views == [] and p.target.mods[0].kind == "facing"


def test_parse_does_not_change_its_input(scene):
    ch = chunks_of("the chair facing the desk, not the one by the window", scene)
    before = copy.deepcopy(ch)
    parse_chunks(ch, noun_index(scene))
    assert ch == before


def test_parse_ordinal_moves_to_ordering_relation(scene):
    p = parse_of("the second chair from the left", scene)
    assert p.target.head == "chair" and p.target.ordinal == 2


def test_parse_one_waits_for_noun(scene):
    p = parse_of("the one closest to the window is the chair", scene)
    assert p.target.head == "chair" and p.target.mods[0].kind == "closest"


def test_split_commands(scene):
    segs = split_commands(chunks_of("go to the desk, then go to the chair by the window", scene))
    assert [[c.word for c in s] for s in segs] == [["the", "desk"], ["the", "chair", "by", "the", "window"]]


def test_navigation_parse(scene):
    p = parse_of("go between the couches and then go to the desk", scene)
    assert len(p.nav) == 2 and p.nav[0].nav_between is not None and p.nav[1].target.head == "desk"


# ------------------------------------------------------------------ constraint plan
def test_plan_ordinal_moves_without_mutating():
    left = Mod(kind="left", words=["from", "the", "left"], pos=0)
    m = Mention(head="chair", ordinal=2, mods=[left])
    snapshot = copy.deepcopy(m)
    plan = plan_constraints(m)
    assert m == snapshot  # the mention is not changed
    assert plan.ordinal is None
    assert plan.items == (RelationConstraint(mod=left, ordinal=2, pos=0),) and plan.primary is plan.items[0]


def test_plan_primary_is_last_ordering_else_last_relation():
    near = Mod(kind="near", anchors=[Mention(head="desk")], pos=0)
    closest = Mod(kind="closest", anchors=[Mention(head="window")], pos=1)
    plan = plan_constraints(Mention(head="chair", mods=[closest, near]))
    assert [it.pos for it in plan.items] == [0, 1]
    assert isinstance(plan.primary, RelationConstraint) and plan.primary.kind == "closest"
    assert len(plan.soft) == 1 and plan.soft[0].kind == "near"
    plan2 = plan_constraints(Mention(head="chair", mods=[near], sup=("volume", -1), sup_pos=3))
    assert isinstance(plan2.primary, SuperlativeConstraint) and plan2.primary.index == -1
    plan3 = plan_constraints(Mention(head="chair", ordinal=3))
    assert plan3.primary == OrdinalConstraint(k=3) and plan3.primary.index == 2


def test_plan_exclusions_and_attributes():
    neg = Mod(kind="near", anchors=[Mention(head="desk")], neg=True, pos=0)
    plan = plan_constraints(Mention(head="chair", mods=[neg], attrs=["white", "zzz"], neg_attrs=["black"]))
    assert [x.kind for x in plan.exclusions] == ["near"] and plan.items == () and plan.primary is None
    assert plan.attrs == ("white",) and plan.rejected_attrs == ("zzz",) and plan.neg_attrs == ("black",)


# ------------------------------------------------------------------ builder and compiler
def test_builder_evaluates_calls(scene):
    b = ProgramBuilder(scene, noun_index(scene))
    v = b.call("find_near", {"target": "chair", "anchor": "desk"}, "near the desk")
    assert v == "s1" and isinstance(b.steps[0], CallStep)
    ids = b.ranking(v)
    assert ids is not None and sorted(ids) == [1, 2, 3] and b.holds(v) is not None
    assert b.ids_of(VarRef(var=v, take=1)) == ids[:1]
    assert b.ids_of("couch") == [40, 41] and b.count([3, 4]) == 2
    assert b.call("find_near", {"target": "chair", "anchor": [999]}, "bad") is None  # dropped, noted
    assert b.notes and len(b.steps) == 1


def test_compile_does_not_change_the_parse(scene):
    prog, parse, _ = compile_debug("the second chair from the left, not the one near the couch", scene)
    index = noun_index(scene)
    again = parse_chunks(chunk(tokenize("the second chair from the left, not the one near the couch"), index), index)
    assert repr(parse) == repr(again) and parse.target.ordinal == 2
    assert prog.steps


def test_joint_scoring_gives_tied_attribute_scores_the_same_credit():
    """"the brown chair next to the desk" among chairs of one colour: the colour cannot tell them apart, so
    it must not favour the lower id; the closer chair wins."""
    objs = [
        dict(id=1, label="chair", center=[0.0, 0.0, 0.45], size=[0.5, 0.5, 0.9], color=[90, 50, 20]),
        dict(id=2, label="chair", center=[1.9, 0.0, 0.45], size=[0.5, 0.5, 0.9], color=[90, 50, 20]),
        dict(id=3, label="chair", center=[8.0, 6.0, 0.45], size=[0.5, 0.5, 0.9], color=[90, 50, 20]),
        dict(id=10, label="desk", center=[1.0, 0.0, 0.4], size=[1.2, 0.6, 0.8]),
    ]
    sc = make_scene("tied", objs)
    from sort3d.program.executor import execute

    prog, _, _ = compile_debug("the brown chair next to the desk", sc)
    assert any(isinstance(s, CallStep) and s.tool == "intersect" for s in prog.steps)
    assert execute(prog, sc).target_id == 2


def test_material_word_the_scene_cannot_judge_is_ignored():
    """"the lamp on the wooden table" with no captions: "wooden" cannot pick one table, so the anchor is any
    table (not the lowest id of a tie), and the word is reported as ignored."""
    objs = [
        dict(id=1, label="lamp", center=[0.0, 0.0, 0.95], size=[0.2, 0.2, 0.3]),
        dict(id=2, label="lamp", center=[5.0, 1.2, 0.15], size=[0.2, 0.2, 0.3]),
        dict(id=10, label="table", center=[0.0, 0.0, 0.4], size=[1.2, 0.6, 0.8]),
        dict(id=11, label="table", center=[5.0, 0.0, 0.4], size=[1.2, 0.6, 0.8]),
    ]
    sc = make_scene("wood", objs)
    from sort3d.program.executor import execute

    prog, _, _ = compile_debug("the lamp on the wooden table", sc)
    assert not any(isinstance(s, CallStep) and s.tool == "filter_attributes" for s in prog.steps)
    assert execute(prog, sc).target_id == 1
    assert "wooden" in prog.ignored_words


def test_joint_scoring_of_several_constraints():
    objs = [
        dict(id=1, label="chair", center=[0.0, 0.0, 0.45], size=[0.5, 0.5, 0.9], color=[250, 250, 250]),
        dict(id=2, label="chair", center=[4.0, 0.0, 0.45], size=[0.5, 0.5, 0.9], color=[90, 50, 20]),
        dict(id=3, label="chair", center=[4.0, 3.0, 0.45], size=[0.5, 0.5, 0.9], color=[250, 250, 250]),
        dict(id=10, label="desk", center=[4.0, 0.8, 0.4], size=[1.2, 0.6, 0.8]),
        dict(id=20, label="door", center=[4.0, 3.9, 1.0], size=[0.9, 0.1, 2.0]),
    ]
    sc = make_scene("joint", objs)
    from sort3d.program.executor import execute

    # white: 1 and 3; next to the desk: 2 (and 3 is closer than 1); by the door: 3
    prog, _, _ = compile_debug("the white chair next to the desk, by the door", sc)
    joint = [s for s in prog.steps if isinstance(s, CallStep) and s.tool == "intersect"]
    assert joint and "joint" in joint[0].why
    assert execute(prog, sc).target_id == 3
    # one ordering stays categorical: "the leftmost" is not outvoted
    prog2, _, _ = compile_debug("the leftmost white chair", sc)
    assert not any(isinstance(s, CallStep) and s.tool == "intersect" for s in prog2.steps)
