"""Geometry extensions used by the relation tools (scene/geometry.py)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import box
from sort3d.scene import geometry as geo
from sort3d.scene.model import Region, make_scene


def test_box_distance_gap_touch_overlap():
    s = make_scene("t", [box(0, "box", (0, 0, 0.5), (1, 1, 1)), box(1, "box", (2, 0, 0.5), (1, 1, 1)),
                         box(2, "box", (1, 0, 0.5), (1, 1, 1)), box(3, "box", (2, 2, 0.5), (1, 1, 1)),
                         box(4, "box", (0.2, 0, 0.5), (1, 1, 1))])
    d = geo.pairwise_box_distance(s, [0], [1, 2, 3, 4], "aabb")[0]
    assert d == pytest.approx([1.0, 0.0, np.sqrt(2.0), 0.0])
    # the OBB prism distance equals the AABB one for axis-aligned boxes
    assert geo.pairwise_box_distance(s, [0], [1, 2, 3, 4], "obb")[0] == pytest.approx(d)


def test_box_distance_rotated_obb_uses_oriented_footprint():
    # a 45-degree rotated unit square facing the other box's corner with one of its edges
    s = make_scene("t", [box(0, "box", (0, 0, 0.5), (1, 1, 1), heading=np.pi / 4), box(1, "box", (2, 2, 0.5), (1, 1, 1))])
    d_obb = geo.pairwise_box_distance(s, [0], [1], "obb")[0, 0]
    assert d_obb == pytest.approx(1.5 * np.sqrt(2) - 0.5)
    # its AABB is looser, so the AABB distance is smaller; "tight" takes the larger
    d_aabb = geo.pairwise_box_distance(s, [0], [1], "aabb")[0, 0]
    assert d_aabb < d_obb
    assert geo.pairwise_box_distance(s, [0], [1], "tight")[0, 0] == pytest.approx(d_obb)


def test_vertical_gap_and_z_distance():
    s = make_scene("t", [box(0, "box", (0, 0, 0.5), (1, 1, 1)), box(1, "box", (0, 0, 1.6), (0.5, 0.5, 0.2))])
    assert geo.z_gap(s, [0], [1])[0, 0] == pytest.approx(0.5)
    assert geo.z_gap(s, [1], [0])[0, 0] == pytest.approx(-1.7)
    assert geo.pairwise_box_distance(s, [0], [1], "obb")[0, 0] == pytest.approx(0.5)


def test_overlap_ratios_and_degenerate_footprints():
    s = make_scene("t", [box(0, "box", (0, 0, 0), (2, 2, 1)), box(1, "box", (1, 0, 0), (2, 2, 1)),
                         box(2, "box", (0.5, 0.5, 0), (0, 0, 0)), box(3, "box", (5, 5, 0), (0, 0, 0))])
    ov = geo.overlap_ratios(s, [1, 2, 3], [0], "aabb")
    assert ov["r_t"][0] == pytest.approx([0.5, 1.0, 0.0])
    assert ov["iom"][0, 0] == pytest.approx(0.5)
    ov_obb = geo.overlap_ratios(s, [1, 2, 3], [0], "obb")
    assert ov_obb["r_t"][0] == pytest.approx([0.5, 1.0, 0.0])


def test_hull_occupancy_and_segment_distance():
    s = make_scene("t", [box(0, "box", (0, 0, 0.5), (1, 1, 1)), box(1, "box", (4, 0, 0.5), (1, 1, 1)),
                         box(2, "box", (2, 0, 0.5), (0.5, 0.5, 1)), box(3, "box", (2, 3, 0.5), (0.5, 0.5, 1)),
                         box(4, "box", (2, 0.5, 0.5), (0.5, 1.0, 1)), box(5, "box", (2, 0.2, 0.5), (0, 0, 0))])
    hull = geo.hull_of_footprints(s, [0, 1])
    occ = geo.hull_occupancy(s, hull, [2, 3, 4, 5])
    assert occ == pytest.approx([1.0, 0.0, 0.5, 1.0])
    d, t = geo.segment_distance(np.array([[2, 1], [-1, 0]]), np.array([0, 0]), np.array([4, 0]))
    assert d == pytest.approx([1.0, 1.0]) and t == pytest.approx([0.5, -0.25])
    # degenerate segment
    d0, _ = geo.segment_distance(np.array([[3, 4]]), np.array([0, 0]), np.array([0, 0]))
    assert d0 == pytest.approx([5.0])


def test_axis_betweenness_symmetric_and_requires_alignment():
    s = make_scene("t", [box(0, "box", (0, 0, 0.5), (1, 1, 1)), box(1, "box", (3, 0, 0.5), (1, 1, 1)),
                         box(2, "box", (1.5, 0, 0.5), (0.8, 0.8, 1)), box(3, "box", (1.5, 3, 0.5), (0.8, 0.8, 1)),
                         box(4, "box", (1.5, 0, 3.0), (0.8, 0.8, 0.5))])
    ab = geo.axis_betweenness(s, [2, 3, 4], 0, 1)
    ba = geo.axis_betweenness(s, [2, 3, 4], 1, 0)
    assert ab["holds"].tolist() == [True, False, False]
    assert ab["holds"].tolist() == ba["holds"].tolist()
    assert ab["g_a"] == pytest.approx(ba["g_b"])
    # coincident anchor centres: nothing is between, no crash
    s2 = make_scene("t", [box(0, "box", (0, 0, 0), (1, 1, 1)), box(1, "box", (0, 0, 0), (1, 1, 1)), box(2, "box", (1, 0, 0), (1, 1, 1))])
    assert not geo.axis_betweenness(s2, [2], 0, 1)["holds"].any()


def test_stacked_betweenness():
    s = make_scene("t", [box(0, "box", (0, 0, 0.5), (1, 1, 1)), box(1, "box", (0, 0, 2.5), (1, 1, 1)),
                         box(2, "box", (0, 0, 1.5), (0.8, 0.8, 0.8)), box(3, "box", (3, 0, 1.5), (0.8, 0.8, 0.8))])
    assert geo.stacked_betweenness(s, [2, 3], 1, 0).tolist() == [True, False]


def _room(theta: float, side: float = 6.0):
    """Four walls of a square room rotated by theta about the origin."""
    objs = []
    R = geo.rot2(theta)
    for k, (c, sz) in enumerate([((side / 2, 0), (side, 0.2)), ((side / 2, side), (side, 0.2)),
                                 ((0, side / 2), (0.2, side)), ((side, side / 2), (0.2, side))]):
        cxy = R @ np.array(c, float)
        objs.append({"id": k, "label": "wall", "center": [cxy[0], cxy[1], 1.5], "size": [sz[0], sz[1], 3.0],
                     "heading": theta})
    return objs


@pytest.mark.parametrize("theta", [0.0, np.pi / 6, np.pi / 4])
def test_room_corners_from_walls_follow_rotation(theta):
    s = make_scene("r", _room(theta))
    corners, src = geo.room_corners(s)
    assert src == "walls/floor"
    assert len(corners) == 4
    R = geo.rot2(theta)
    expected = np.array([R @ np.array(p, float) for p in [(0, 0), (6, 0), (6, 6), (0, 6)]])
    # every true corner has a detected corner within the wall thickness
    for e in expected:
        assert np.min(np.linalg.norm(corners - e, axis=1)) < 0.25


def test_room_polygon_fallbacks():
    # region box, free space, object extent, nothing
    objs = [box(0, "box", (1, 1, 0.5), (0.5, 0.5, 1)), box(1, "box", (3, 2, 0.5), (0.5, 0.5, 1))]
    s = make_scene("r", objs, region_ids=np.array([7, 7]),
                   regions=[Region(7, "room", np.array([2.0, 2.0, 1.0]), np.array([4.0, 4.0, 2.0]))])
    poly, src = geo.room_polygon(s, 7)
    assert src == "region box" and poly.area == pytest.approx(16.0)
    fs = np.array([[0, 0, 0], [5, 0, 0], [5, 5, 0], [0, 5, 0], [2, 2, 0]], float)
    s2 = make_scene("r", objs, free_space=fs)
    poly2, src2 = geo.room_polygon(s2)
    assert src2 == "free space" and poly2.area == pytest.approx(25.0)
    poly3, src3 = geo.room_polygon(make_scene("r", objs))
    assert src3 == "object extent" and poly3.area > 0
    assert geo.room_polygon(make_scene("e", [])) == (None, "none")
    assert len(geo.room_corners(make_scene("e", []))[0]) == 0


def test_polygon_corners_drops_collinear_vertices():
    poly = shapely.Polygon([(0, 0), (2, 0), (4, 0), (4, 4), (0, 4)])
    c = geo.polygon_corners(poly)
    assert len(c) == 4


def test_size_metrics():
    s = make_scene("t", [box(0, "box", (0, 0, 0), (1, 2, 3)), box(1, "box", (0, 0, 0), (0, 0, 0))])
    assert geo.size_metric(s, [0, 1], "volume") == pytest.approx([6, 0])
    assert geo.size_metric(s, [0], "footprint") == pytest.approx([2])
    assert geo.size_metric(s, [0], "largest_face") == pytest.approx([6])
    assert geo.size_metric(s, [0], "height") == pytest.approx([3])
    assert geo.size_metric(s, [0], "length") == pytest.approx([3])
    with pytest.raises(ValueError, match="unknown size metric"):
        geo.size_metric(s, [0], "weight")


def test_region_volume_uses_axis_aligned_extent():
    reg = Region(1, "r", np.zeros(3), np.array([2.0, 1.0, 1.0]), heading=np.pi / 2)
    s = make_scene("t", [], regions=[reg])
    assert geo.region_volume(s, 1) == pytest.approx(2.0)
    assert geo.region_volume(s, 9) is None


def test_measured_box_by_dataset():
    assert geo.measured_box(make_scene("t", [], dataset="scannet")) == "aabb"
    assert geo.measured_box(make_scene("t", [], dataset="irefvla")) == "obb"


coord = st.integers(-400, 400).map(lambda v: v / 64)
size = st.integers(0, 160).map(lambda v: v / 64)
heading = st.floats(-np.pi, np.pi, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(c1=st.tuples(coord, coord, coord), s1=st.tuples(size, size, size), h1=heading,
       c2=st.tuples(coord, coord, coord), s2=st.tuples(size, size, size), h2=heading,
       theta=st.floats(-np.pi, np.pi, allow_nan=False), dx=coord, dy=coord)
def test_obb_distance_invariant_under_rigid_motion(c1, s1, h1, c2, s2, h2, theta, dx, dy):
    def scene(rot, t):
        R = geo.rot2(rot)
        objs = []
        for i, (c, s, h) in enumerate([(c1, s1, h1), (c2, s2, h2)]):
            xy = R @ np.array(c[:2]) + np.array(t)
            objs.append(box(i, "box", (xy[0], xy[1], c[2]), s, heading=h + rot))
        return make_scene("h", objs)

    a = scene(0.0, (0.0, 0.0))
    b = scene(theta, (dx, dy))
    d_a = geo.pairwise_box_distance(a, [0], [1], "obb")[0, 0]
    d_b = geo.pairwise_box_distance(b, [0], [1], "obb")[0, 0]
    assert d_a == pytest.approx(d_b, abs=1e-6)
    assert d_a >= 0
    # symmetric
    assert geo.pairwise_box_distance(a, [1], [0], "obb")[0, 0] == pytest.approx(d_a, abs=1e-9)
