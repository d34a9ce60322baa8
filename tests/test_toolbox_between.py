"""find_between on hand-built scenes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import box
from sort3d.scene.model import make_scene
from sort3d.toolbox.registry import ToolError, call_tool
from sort3d.toolbox.relations.between import gap_fill


@pytest.fixture
def scene():
    return make_scene("b", [
        box(1, "bed", (0, 0, 0.3), (2.0, 1.6, 0.6)),
        box(2, "bed", (4, 0, 0.3), (2.0, 1.6, 0.6)),
        box(3, "nightstand", (2, 0.3, 0.3), (0.5, 0.5, 0.6)),  # between the beds
        box(4, "nightstand", (2, 3.0, 0.3), (0.5, 0.5, 0.6)),  # off the corridor
        box(5, "nightstand", (-2, 0, 0.3), (0.5, 0.5, 0.6)),  # beyond a bed
        box(6, "lamp", (2, 0, 2.5), (0.3, 0.3, 0.3)),  # between in xy but far above
        box(7, "lamp", (2, 0.3, 0.5), (0.2, 0.2, 0.4)),
        box(8, "cabinet", (8, 0, 0.4), (1, 0.6, 0.8)),
        box(9, "shelf", (8, 0, 1.25), (1, 0.6, 0.1)),  # stacked between two cabinets
        box(10, "cabinet", (8, 0, 2.1), (1, 0.6, 0.8)),
        box(11, "shelf", (6, 0, 1.25), (1, 0.6, 0.1)),
    ])


def test_between_corridor(scene):
    r = call_tool(scene, "find_between", {"target": "nightstand", "anchor_a": [1], "anchor_b": [2]})
    assert r.ids[0] == 3 and r.evidence[0]["holds"]
    assert r.evidence[0]["occupancy"] == pytest.approx(1.0)
    assert not any(e["holds"] for e in r.evidence[1:])
    assert r.evidence[0]["anchor_ids"] == [1, 2]


def test_between_is_unordered(scene):
    a = call_tool(scene, "find_between", {"target": "nightstand", "anchor_a": [1], "anchor_b": [2]})
    b = call_tool(scene, "find_between", {"target": "nightstand", "anchor_a": [2], "anchor_b": [1]})
    assert a.ids == b.ids and a.scores == b.scores


def test_between_needs_the_height_band(scene):
    r = call_tool(scene, "find_between", {"target": "lamp", "anchor_a": [1], "anchor_b": [2]})
    assert r.ids == [7, 6]
    assert r.evidence[0]["holds"] and not r.evidence[1]["holds"]


def test_between_label_sets_and_same_class_anchors(scene):
    r = call_tool(scene, "find_between", {"target": "nightstand", "anchor_a": "bed", "anchor_b": "bed"})
    assert r.ids[0] == 3 and r.evidence[0]["holds"]


def test_stacked_between(scene):
    r = call_tool(scene, "find_between", {"target": "shelf", "anchor_a": [10], "anchor_b": [8]})
    assert r.ids == [9, 11]
    assert r.evidence[0]["stacked"] and r.evidence[0]["holds"]
    assert not r.evidence[1]["holds"]


def test_between_rotated_anchors():
    # anchors on a diagonal, oriented along it; the target sits in the middle of the diagonal corridor
    s = make_scene("rot", [
        box(1, "chair", (0, 0, 0.45), (0.5, 0.5, 0.9), heading=0.785398),
        box(2, "chair", (3, 3, 0.45), (0.5, 0.5, 0.9), heading=0.785398),
        box(3, "table", (1.5, 1.5, 0.4), (0.4, 0.4, 0.8), heading=0.785398),
        box(4, "table", (3, 0, 0.4), (0.4, 0.4, 0.8), heading=0.785398),
    ])
    r = call_tool(s, "find_between", {"target": "table", "anchor_a": [1], "anchor_b": [2]})
    assert r.ids == [3, 4] and r.evidence[0]["holds"] and not r.evidence[1]["holds"]


def test_between_errors(scene):
    with pytest.raises(ToolError, match="two different anchor objects"):
        call_tool(scene, "find_between", {"target": "nightstand", "anchor_a": [1], "anchor_b": [1]})
    with pytest.raises(ToolError, match="no target candidates left"):
        call_tool(scene, "find_between", {"target": [1, 2], "anchor_a": [1], "anchor_b": [2]})
    with pytest.raises(ToolError, match="anchor_b"):
        call_tool(scene, "find_between", {"target": "nightstand", "anchor_a": [1], "anchor_b": "piano"})


def test_between_coincident_anchor_centres():
    s = make_scene("c", [box(1, "box", (0, 0, 0), (1, 1, 1)), box(2, "box", (0, 0, 0), (2, 2, 2)),
                         box(3, "ball", (0, 0, 0), (0.1, 0.1, 0.1)), box(4, "ball", (5, 0, 0), (0.1, 0.1, 0.1))])
    r = call_tool(s, "find_between", {"target": "ball", "anchor_a": [1], "anchor_b": [2]})
    assert r.ids == [3, 4]


def test_between_prefers_the_target_filling_the_gap():
    """"The nightstand between the bed and the wall": the wall runs far past the bed, so the corridor of the
    two is large. The nightstand in the 0.5 m gap (touching both) ranks before one also inside the corridor,
    nearer the line joining the anchors' centres but 0.25 m from the bed and 0.45 m from the wall."""
    s = make_scene("g", [
        box(1, "bed", (0, 0, 0.3), (2.0, 2.0, 0.6)),
        box(2, "wall", (1.55, 2.0, 1.5), (0.1, 6.0, 3.0)),
        box(3, "nightstand", (1.25, -0.5, 0.3), (0.5, 0.5, 0.6)),  # in the gap, off the centre line
        box(4, "nightstand", (0.8, 1.5, 0.3), (0.5, 0.5, 0.6)),  # near the centre line, in neither gap
    ])
    r = call_tool(s, "find_between", {"target": "nightstand", "anchor_a": "bed", "anchor_b": "wall"})
    assert all(e["occupancy"] == pytest.approx(1.0) for e in r.evidence)
    assert r.evidence[0]["distance_to_line_m"] > r.evidence[1]["distance_to_line_m"]
    assert r.ids == [3, 4]
    f = gap_fill(s, s.indices([3, 4]), np.array([[0, 1]]))[0]
    assert f[0] == pytest.approx(0.0) and f[1] == pytest.approx(1.4)


@settings(max_examples=50, deadline=None)
@given(gap=st.integers(4, 128).map(lambda v: v / 32), w=st.integers(2, 64).map(lambda v: v / 32),
       off=st.integers(0, 64).map(lambda v: v / 32))
def test_gap_fill_is_zero_for_a_target_touching_both_and_grows_off_the_gap(gap, w, off):
    """For any gap between two boxes: a target spanning the gap exactly leaves nothing open (0), and moving
    the target sideways out of the gap never makes it fill the gap better."""
    s = make_scene("f", [box(1, "box", (0, 0, 0.5), (1, 1, 1)), box(2, "box", (1 + gap, 0, 0.5), (1, 1, 1)),
                         box(3, "cup", (0.5 + gap / 2, 0, 0.5), (gap, w, 1)),
                         box(4, "cup", (0.5 + gap / 2, 0.5 + w / 2 + off, 0.5), (gap, w, 1))])
    f = gap_fill(s, s.indices([3, 4]), np.array([[0, 1]]))[0]
    assert f[0] == pytest.approx(0.0, abs=1e-9)
    assert f[1] >= f[0] - 1e-12
