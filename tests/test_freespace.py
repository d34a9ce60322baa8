"""Free-space estimation from boxes: properties on synthetic rooms, scans without a floor, timing bound."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sort3d.scene.freespace import (
    estimate_free_space,
    floor_height,
    obstacle_mask,
    room_polygon,
)
from sort3d.scene.geometry import footprint_polygons
from sort3d.scene.io import load_scene
from sort3d.scene.model import make_scene

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SCANNET = SHARED / "scannet" / "scenes"
NO_FLOOR = ["scene0055_02", "scene0182_01", "scene0301_02", "scene0473_01", "scene0493_00", "scene0525_01",
            "scene0631_02"]


def room(objects, floor=True, walls=True):
    objs = []
    if floor:
        objs.append({"id": 100, "label": "floor", "center": [2.5, 2.0, -0.02], "size": [5.0, 4.0, 0.04]})
    if walls:
        objs += [
            {"id": 101, "label": "wall", "center": [2.5, -0.05, 1.3], "size": [5.0, 0.1, 2.6]},
            {"id": 102, "label": "wall", "center": [2.5, 4.05, 1.3], "size": [5.0, 0.1, 2.6]},
            {"id": 103, "label": "wall", "center": [-0.05, 2.0, 1.3], "size": [0.1, 4.0, 2.6]},
            {"id": 104, "label": "wall", "center": [5.05, 2.0, 1.3], "size": [0.1, 4.0, 2.6]},
        ]
    return make_scene("room", objs + objects)


def footprint_distance(scene, pts, k):
    poly = footprint_polygons(scene, "obb")[k]
    return shapely.distance(poly, shapely.points(pts[:, :2]))


def test_points_avoid_dilated_obstacles_and_stay_in_room():
    s = room([
        {"id": 1, "label": "table", "center": [2.5, 2.0, 0.4], "size": [1.2, 0.8, 0.8], "heading": 0.4},
        {"id": 2, "label": "chair", "center": [1.0, 1.0, 0.45], "size": [0.5, 0.5, 0.9]},
    ])
    pts = estimate_free_space(s, resolution=0.1, robot_radius=0.25)
    assert len(pts) > 300
    for k in (s.index_of(1), s.index_of(2)):
        assert footprint_distance(s, pts, k).min() > 0.25 - 1e-9
    poly = room_polygon(s)
    assert shapely.contains_xy(poly, pts[:, 0], pts[:, 1]).all()
    # wall clearance: the room is eroded by the robot radius
    assert pts[:, 0].min() >= 0.25 and pts[:, 0].max() <= 4.75 and pts[:, 1].min() >= 0.25
    assert np.allclose(pts[:, 2], floor_height(s)) and np.isclose(floor_height(s), -0.04)
    # the grid spacing is the resolution
    xs = np.unique(np.round(pts[:, 0], 6))
    assert np.allclose(np.diff(xs).min(), 0.1)


def test_flat_high_and_structure_objects_do_not_block():
    s = room([
        {"id": 1, "label": "rug", "center": [2.5, 2.0, 0.005], "size": [2.0, 1.5, 0.01]},
        {"id": 2, "label": "shelf", "center": [1.0, 2.0, 2.2], "size": [1.0, 0.4, 0.3]},  # bottom 2.05 m
        {"id": 3, "label": "ceiling", "center": [2.5, 2.0, 2.62], "size": [5.0, 4.0, 0.04]},
        {"id": 4, "label": "box", "center": [4.0, 3.0, 0.2], "size": [0.4, 0.4, 0.4]},
    ])
    mask = obstacle_mask(s)
    blocking = {int(i) for i in s.ids[mask]}
    assert blocking == {4, 101, 102, 103, 104}
    pts = estimate_free_space(s)
    # points exist on the rug and under the high shelf
    assert (np.abs(pts[:, 0] - 2.5) < 0.3).any() and (np.abs(pts[:, 0] - 1.0) < 0.1).any()


def test_without_floor_uses_wall_hull():
    s = room([{"id": 1, "label": "bed", "center": [1.0, 2.0, 0.3], "size": [2.0, 1.6, 0.6]}], floor=False)
    pts = estimate_free_space(s)
    assert len(pts) > 100
    assert pts[:, 0].min() > -0.1 and pts[:, 0].max() < 5.1 and pts[:, 1].max() < 4.1
    assert footprint_distance(s, pts, s.index_of(1)).min() > 0.25 - 1e-9


def test_without_floor_or_walls_uses_object_extent():
    s = make_scene("bare", [
        {"id": 1, "label": "table", "center": [0.0, 0.0, 0.4], "size": [1.0, 1.0, 0.8]},
        {"id": 2, "label": "chair", "center": [3.0, 2.0, 0.45], "size": [0.5, 0.5, 0.9]},
    ])
    pts = estimate_free_space(s, robot_radius=0.1)
    assert len(pts) > 0
    assert pts[:, 0].min() >= -0.5 and pts[:, 0].max() <= 3.25 and pts[:, 1].max() <= 2.25
    assert np.isclose(pts[0, 2], 0.0)


def test_partial_floor_segment_is_ignored():
    s = make_scene("partial", [
        {"id": 0, "label": "floor", "center": [0.5, 0.5, 0.0], "size": [1.0, 1.0, 0.02]},
        {"id": 1, "label": "wall", "center": [3.0, -0.05, 1.3], "size": [6.0, 0.1, 2.6]},
        {"id": 2, "label": "wall", "center": [3.0, 5.05, 1.3], "size": [6.0, 0.1, 2.6]},
        {"id": 3, "label": "sofa", "center": [4.0, 3.0, 0.4], "size": [2.0, 0.9, 0.8]},
    ])
    assert room_polygon(s).area > 20  # the wall hull, not the 1 m^2 floor piece


def test_cramped_room_relaxes_clearance():
    s = make_scene("closet", [
        {"id": 0, "label": "floor", "center": [0.4, 0.4, 0.0], "size": [0.8, 0.8, 0.02]},
        {"id": 1, "label": "box", "center": [0.2, 0.4, 0.2], "size": [0.3, 0.8, 0.4]},
    ])
    pts = estimate_free_space(s)
    assert len(pts) > 0
    assert footprint_distance(s, pts, 1).min() > 0


def test_empty_scene_and_bad_parameters():
    s = make_scene("empty", [])
    assert estimate_free_space(s).shape == (0, 3)
    with pytest.raises(ValueError, match="resolution must be a positive number"):
        estimate_free_space(room([]), resolution=0)
    with pytest.raises(ValueError, match="robot_radius must be >= 0"):
        estimate_free_space(room([]), robot_radius=-1)


box = st.tuples(
    st.floats(0.3, 4.7), st.floats(0.3, 3.7),  # centre
    st.floats(0.1, 1.5), st.floats(0.1, 1.5), st.floats(0.1, 1.5),  # size
    st.floats(-3.1, 3.1),  # heading
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(box, min_size=1, max_size=8), st.sampled_from([0.05, 0.1]), st.sampled_from([0.0, 0.2, 0.3]))
def test_property_free_points_clear_of_obstacles(boxes, res, radius):
    objs = [
        {"id": k + 1, "label": "box", "center": [cx, cy, sz / 2], "size": [sx, sy, sz], "heading": h}
        for k, (cx, cy, sx, sy, sz, h) in enumerate(boxes)
    ]
    s = room(objs)
    pts = estimate_free_space(s, resolution=res, robot_radius=radius)
    poly = room_polygon(s)
    if len(pts) == 0:
        return
    assert shapely.contains_xy(poly, pts[:, 0], pts[:, 1]).all()
    # whichever clearance step was used, no point is inside any blocking footprint
    for k in np.flatnonzero(obstacle_mask(s)):
        assert footprint_distance(s, pts, k).min() > -1e-9
        assert not shapely.contains_xy(footprint_polygons(s, "obb")[k], pts[:, 0], pts[:, 1]).any()


@settings(max_examples=25, deadline=None)
@given(st.lists(box, min_size=1, max_size=5))
def test_property_full_radius_when_room_is_roomy(boxes):
    # few small boxes in a 5 x 4 m room: the first (full-radius) attempt always succeeds
    objs = [
        {"id": k + 1, "label": "box", "center": [cx, cy, 0.2], "size": [min(sx, 0.6), min(sy, 0.6), 0.4],
         "heading": h}
        for k, (cx, cy, sx, sy, _sz, h) in enumerate(boxes)
    ]
    s = room(objs)
    pts = estimate_free_space(s, robot_radius=0.25)
    assert len(pts) > 0
    for k in range(len(objs)):
        assert footprint_distance(s, pts, s.index_of(k + 1)).min() > 0.25 - 1e-9


@pytest.mark.parametrize("scan", NO_FLOOR)
def test_scannet_scans_without_floor(scan):
    p = SCANNET / f"{scan}.json"
    if not p.exists():
        pytest.skip(f"shared data not available: {p}")
    s = load_scene(p)
    assert not any(lab == "floor" for lab in s.labels)
    assert s.free_space_source == "estimated" and len(s.free_space) > 20


def test_large_scannet_scene_is_fast():
    p = SCANNET / "scene0673_04.json"  # 132 objects, the largest scan
    if not p.exists():
        pytest.skip(f"shared data not available: {p}")
    s = load_scene(p, estimate_free=False)
    estimate_free_space(s)  # warm caches of this scene object
    best = min(_timed(lambda: estimate_free_space(load_scene(p, estimate_free=False))) for _ in range(3))
    assert best < 0.25, f"free space took {best * 1000:.1f} ms"  # measured ~5 ms; generous for slow CI
    load = min(_timed(lambda: load_scene(p, estimate_free=False)) for _ in range(3))
    assert load < 0.1, f"loading took {load * 1000:.1f} ms"  # measured ~2 ms


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t
