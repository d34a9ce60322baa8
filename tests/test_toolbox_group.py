"""rank_within_group: same-class relations ranked against the other members of a group."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import scene_of
from sort3d.scene.model import make_scene
from sort3d.toolbox.registry import call_tool


def _chair(i, x, y=0.0, label="chair"):
    return dict(id=i, label=label, center=[x, y, 0.45], size=[0.5, 0.5, 0.9])


def _scene(objs):
    return scene_of(*objs, scene_id="group-test")


def test_isolated_and_clustered_on_a_pair_and_a_loner():
    s = _scene([_chair(1, 0.0), _chair(2, 0.6), _chair(3, 4.0), dict(id=9, label="table", center=[2, 3, 0.4],
                                                                         size=[1, 1, 0.8])])
    iso = call_tool(s, "rank_within_group", {"target": "chair", "relation": "isolated"})
    assert iso.ids[0] == 3
    assert iso.evidence[0]["holds"] is True
    assert iso.evidence[0]["nearest_other_m"] == pytest.approx(2.9, abs=1e-6)
    assert iso.evidence[0]["nearest_other_id"] == 2
    assert [e["holds"] for e in iso.evidence[1:]] == [False, False]
    assert "chair 3" in iso.message and "2.90 m" in iso.message
    clu = call_tool(s, "rank_within_group", {"target": "chair", "relation": "clustered"})
    assert clu.ids == [1, 2, 3]  # 1 and 2 tie at 0.10 m: id order
    assert [e["holds"] for e in clu.evidence] == [True, True, False]
    assert 9 not in iso.ids + clu.ids


def test_middle_of_three_in_a_diagonal_row():
    # a row along the diagonal, listed out of order: the middle one has an other member on each side
    s = _scene([_chair(5, 4.0, 4.0), _chair(6, 0.0, 0.0), _chair(7, 2.1, 1.9)])
    r = call_tool(s, "rank_within_group", {"target": "chair", "relation": "middle"})
    assert r.ids[0] == 7
    assert r.evidence[0]["others_before"] == 1 and r.evidence[0]["others_after"] == 1
    assert r.evidence[0]["holds"] is True
    assert [e["holds"] for e in r.evidence[1:]] == [False, False]


def test_single_member_is_isolated_never_clustered():
    s = _scene([_chair(1, 0.0), dict(id=2, label="table", center=[0.5, 0, 0.4], size=[1, 1, 0.8])])
    iso = call_tool(s, "rank_within_group", {"target": "chair", "relation": "isolated"})
    assert iso.ids == [1]
    assert iso.evidence[0]["holds"] is True and iso.evidence[0]["nearest_other_m"] is None
    assert iso.evidence[0]["nearest_other_id"] == -1
    assert "no other member" in iso.message
    clu = call_tool(s, "rank_within_group", {"target": "chair", "relation": "clustered"})
    assert clu.ids == [1] and clu.evidence[0]["holds"] is False
    mid = call_tool(s, "rank_within_group", {"target": "chair", "relation": "middle"})
    assert mid.ids == [1]


def test_two_members_have_no_middle_and_tie_by_id():
    s = _scene([_chair(8, 3.0), _chair(4, 0.0)])
    for rel in ("isolated", "clustered", "middle"):
        r = call_tool(s, "rank_within_group", {"target": "chair", "relation": rel})
        assert r.ids == [4, 8]  # symmetric: equal scores, id order
    mid = call_tool(s, "rank_within_group", {"target": "chair", "relation": "middle"})
    assert not any(e["holds"] for e in mid.evidence)
    iso = call_tool(s, "rank_within_group", {"target": "chair", "relation": "isolated"})
    assert all(e["holds"] for e in iso.evidence)  # 2.5 m apart: each is by itself


def test_coincident_centres_are_deterministic():
    s = _scene([_chair(3, 1.0), _chair(1, 1.0), _chair(2, 1.0)])
    for rel in ("isolated", "clustered", "middle"):
        r1 = call_tool(s, "rank_within_group", {"target": "chair", "relation": rel})
        r2 = call_tool(s, "rank_within_group", {"target": "chair", "relation": rel})
        assert r1.ids == r2.ids == [1, 2, 3]
        assert all(np.isfinite(r1.scores))
    clu = call_tool(s, "rank_within_group", {"target": "chair", "relation": "clustered"})
    assert all(e["holds"] and e["nearest_other_m"] == 0.0 for e in clu.evidence)
    mid = call_tool(s, "rank_within_group", {"target": "chair", "relation": "middle"})
    assert not any(e["holds"] for e in mid.evidence)  # nobody strictly on either side


def test_subset_targets_compared_with_the_whole_group():
    s = _scene([_chair(1, 0.0), _chair(2, 0.6), _chair(3, 4.0), _chair(4, 8.0)])
    # among 1 and 3 only, 3 is farther from the others; against all chairs, 1 touches chair 2
    r = call_tool(s, "rank_within_group", {"target": [1, 3], "relation": "clustered", "group": "chair"})
    assert r.ids == [1, 3]
    assert r.evidence[0]["nearest_other_id"] == 2
    alone = call_tool(s, "rank_within_group", {"target": [1, 3], "relation": "clustered"})
    assert alone.evidence[0]["nearest_other_m"] == pytest.approx(3.5, abs=1e-6)


def test_bad_arguments_give_clear_errors():
    s = _scene([_chair(1, 0.0)])
    with pytest.raises(ValueError, match="relation"):
        call_tool(s, "rank_within_group", {"target": "chair", "relation": "lonely"})
    with pytest.raises(ValueError, match="no object labelled 'sofa'"):
        call_tool(s, "rank_within_group", {"target": "sofa", "relation": "isolated"})
    with pytest.raises(ValueError, match="no object labelled 'sofa'"):
        call_tool(s, "rank_within_group", {"target": "chair", "relation": "isolated", "group": "sofa"})
    with pytest.raises(ValueError):
        call_tool(s, "rank_within_group", {"target": "chair", "relation": "isolated", "extra": 1})


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=8),
       st.floats(0, 2 * np.pi))
def test_rigid_motion_keeps_the_loner(pts, angle):
    """Rotating and shifting the whole scene does not change which member is most isolated."""
    objs = [dict(id=i + 1, label="box", center=[x, y, 0.1], size=[0.2, 0.2, 0.2], heading=0.0)
            for i, (x, y) in enumerate(pts)]
    r0 = call_tool(make_scene("a", objs), "rank_within_group", {"target": "box", "relation": "isolated"})
    c, sn = np.cos(angle), np.sin(angle)
    rot = [dict(o, center=[c * o["center"][0] - sn * o["center"][1] + 3.0,
                           sn * o["center"][0] + c * o["center"][1] - 1.0, 0.1], heading=angle) for o in objs]
    r1 = call_tool(make_scene("b", rot), "rank_within_group", {"target": "box", "relation": "isolated"})
    g0 = [e["nearest_other_m"] for e in r0.evidence]
    g1 = [e["nearest_other_m"] for e in r1.evidence]
    if g0[0] > g0[1] + 0.2:  # a clear winner stays the winner (rotated AABBs grow by < 0.1 m a side)
        assert r1.ids[0] == r0.ids[0]
    assert g1[0] == pytest.approx(max(g1), abs=1e-6)
