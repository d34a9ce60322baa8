"""The free-space graph after an object edit, updated locally from the previous revision's graph, is the
graph a full rebuild gives (same links, same components); the grid neighbour search is the KD-tree's."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from sort3d.navigation import go_near
from sort3d.navigation import graph as G
from sort3d.scene.edit import apply_object_patch, scene_after_patch
from sort3d.scene.io import load_demo_scene, scene_from_dict, scene_to_dict


def _link_set(g: G.FreeSpaceGraph) -> set[tuple[int, int]]:
    assert g.links is not None
    lo, hi = np.minimum(g.links[:, 0], g.links[:, 1]), np.maximum(g.links[:, 0], g.links[:, 1])
    return set(zip(lo.tolist(), hi.tolist(), strict=True))


def _partition(labels: np.ndarray) -> np.ndarray:
    """Component labels renumbered by first appearance (equal partitions give equal arrays)."""
    _, first = np.unique(labels, return_index=True)
    remap = np.empty(int(labels.max()) + 1, dtype=np.int64)
    remap[labels[np.sort(first)]] = np.arange(len(first))
    return remap[labels]


def _assert_same_graph(got: G.FreeSpaceGraph, want: G.FreeSpaceGraph) -> None:
    assert np.array_equal(got.points, want.points)
    assert got.spacing == want.spacing and got.open_count == want.open_count
    assert _link_set(got) == _link_set(want)
    assert np.array_equal(_partition(got.labels), _partition(want.labels))
    assert sorted(got.sizes.tolist()) == sorted(want.sizes.tolist())


def test_object_patch_updates_the_graph_locally_and_equals_a_rebuild():
    room = load_demo_scene()
    doc = scene_to_dict(room)
    doc.pop("free_space", None)  # a mapper's objects only: the free space is estimated from them
    doc.pop("free_space_source", None)
    before = scene_from_dict(doc)
    g0 = G.free_space_graph(before)
    assert g0 is not None and g0.built == "full" and before.free_space_source == "estimated"
    chair = next(o for o in doc["objects"] if o["label"] == "chair" and "obb" in o)
    moved = {k: v for k, v in chair.items() if k not in ("center", "size", "aabb_min", "aabb_max")}
    c = chair["obb"]["center"]
    moved["obb"] = {**chair["obb"], "center": [c[0] + 0.6, c[1] - 0.4, c[2]]}  # the chair moved
    box = {"id": 9001, "label": "box", "center": [float(g0.points[0, 0]) + 1.0, float(g0.points[0, 1]) + 1.0, 0.3],
           "size": [0.5, 0.5, 0.6]}  # a new box
    gone = next(o["id"] for o in doc["objects"] if o["label"] in ("plant", "lamp"))  # and one gone
    new_doc = apply_object_patch(doc, [moved, box], [gone])
    after = scene_after_patch(before, new_doc)
    g1 = G.free_space_graph(after)
    assert g1 is not None and g1.built == "update"
    assert not np.array_equal(g1.points, g0.points)  # the edit changed the free space
    fresh = scene_from_dict(new_doc)
    want = G.free_space_graph(fresh)
    assert want is not None and want.built == "full"
    _assert_same_graph(g1, want)
    # and the answers: the same waypoint for every object from both graphs
    for oid in [int(i) for i in after.ids[:12]]:
        assert go_near(after, oid) == go_near(fresh, oid)


def test_unchanged_free_space_is_reused_after_an_object_edit():
    room = load_demo_scene()
    doc = scene_to_dict(room)
    doc["free_space_source"] = "file"  # a mapped free space: the objects do not change it
    before = scene_from_dict(doc)
    g0 = G.free_space_graph(before)
    assert g0 is not None
    chair = next(o for o in doc["objects"] if o["label"] == "chair")
    after = scene_after_patch(before, apply_object_patch(doc, [], [chair["id"]]))
    g1 = G.free_space_graph(after)
    assert g1 is not None and g1.built == "same" and g1.labels is g0.labels
    # assigning an object field of a scene carries the graph over too
    before.labels = [*before.labels]
    assert G.free_space_graph(before).built == "same"


def _grid_points(seed: int, w: int, h: int, floors: int, jitter: bool) -> np.ndarray:
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(w), np.arange(h), indexing="ij")
    xy = np.column_stack([gx.ravel(), gy.ravel()]).astype(float) * 0.1
    out = []
    for f in range(floors):
        keep = np.ones(len(xy), dtype=bool)
        for _ in range(int(rng.integers(0, 6))):  # furniture holes and walls
            c = rng.uniform(0, [w * 0.1, h * 0.1])
            half = rng.uniform(0.05, [0.6, 0.6])
            keep &= ~(np.abs(xy - c) <= half).all(axis=1)
        z = np.full(int(keep.sum()), 3.0 * f) + (rng.uniform(0, 0.3) if rng.random() < 0.3 else 0.0)
        out.append(np.column_stack([xy[keep], z]))
    pts = np.concatenate(out)
    if jitter:
        pts[:, :2] += rng.uniform(-0.02, 0.02, (len(pts), 2))
    return np.round(pts, 4)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), w=st.integers(4, 40), h=st.integers(4, 40), floors=st.integers(1, 2),
       jitter=st.booleans(), r=st.floats(0.05, 1.2))
def test_local_update_equals_full_rebuild(seed, w, h, floors, jitter, r):
    p0 = _grid_points(seed, w, h, floors, jitter)
    assume(len(p0) >= 3)
    rng = np.random.default_rng(seed + 1)
    c = p0[int(rng.integers(len(p0))), :2]
    near = np.hypot(*(p0[:, :2] - c).T) <= r
    # remove the points of a disc, or (half the time) add a block of new grid points next to the map
    if rng.random() < 0.5:
        p1 = p0[~near] if (~near).sum() >= 2 else p0
    else:
        extra = np.column_stack([np.arange(3) * 0.1 + w * 0.1, np.full(3, 0.1), np.zeros(3)])
        p1 = np.concatenate([p0[~near], extra])
    old = G.build_graph(p0, "file")
    got = G.update_graph(old, p1, "file")
    want = G.build_graph(p1, "file")
    _assert_same_graph(got, want)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(2, 500), floors=st.integers(1, 3), radius=st.sampled_from([0.16, 0.45]))
def test_grid_pairs_equal_the_kd_tree_pairs(seed, m, floors, radius):
    rng = np.random.default_rng(seed)
    k = rng.integers(0, 25, (m, 2))
    k = np.unique(k, axis=0)
    pts = np.column_stack([k * 0.1, rng.integers(0, floors, len(k)) * 0.3 + np.round(rng.uniform(0, 0.2, len(k)), 2)])
    lat = G.lattice_coords(pts[:, :2], 0.1)
    assert lat is not None
    got = G.lattice_pairs(pts, lat, 0.1, radius, 0.35)
    want = cKDTree(pts[:, :2]).query_pairs(radius, output_type="ndarray")
    want = want[np.abs(pts[want[:, 0], 2] - pts[want[:, 1], 2]) <= 0.35]
    canon = [{tuple(sorted(p)) for p in x.tolist()} for x in (got, want)]
    assert canon[0] == canon[1]


def test_service_patch_carries_the_graph_to_the_new_revision():
    pytest.importorskip("fastapi")
    from fastapi.testclient import TestClient

    from sort3d.service.app import ServiceConfig, create_app
    from sort3d.service.store import MemoryStore

    doc = scene_to_dict(load_demo_scene(), include_free_space=False)
    sid = doc["scene_id"]
    with TestClient(create_app(ServiceConfig(), MemoryStore())) as c:
        assert c.put(f"/scenes/{sid}", json=doc).status_code in (200, 201)
        go = {"utterance": "go to the table", "engine": "offline"}
        first = c.post(f"/scenes/{sid}/ground", json=go)
        assert first.status_code == 200 and first.json()["steps"]
        lamp = next(o for o in doc["objects"] if o["label"] in ("plant", "lamp"))
        r = c.patch(f"/scenes/{sid}/objects", json={"delete": [lamp["id"]]})
        assert r.status_code == 200
        rev = r.json()["revision"]
        scene = c.app.state.cache.get((sid, rev))
        g = G.free_space_graph(scene)
        assert g is not None and g.built == "update"
        want = G.free_space_graph(scene_from_dict(scene_to_dict(scene, include_free_space=False)))
        assert want is not None
        _assert_same_graph(g, want)
        again = c.post(f"/scenes/{sid}/ground", json=go)
        assert again.status_code == 200 and again.json()["steps"]


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), w=st.integers(3, 30), h=st.integers(3, 30), floors=st.integers(1, 2))
@example(seed=33341, w=3, h=3, floors=1)  # two points 0.2 m apart: a 0.2 m lattice, no skip
def test_skipping_the_point_search_on_flat_grids_keeps_the_components(seed, w, h, floors):
    p = _grid_points(seed, w, h, floors, jitter=False)
    assume(len(p) >= 2)
    fast = G.build_graph(p, "file")
    orig = G._point_pairs_are_bridges
    try:
        G._point_pairs_are_bridges = lambda *a: False  # type: ignore[assignment]
        slow = G.build_graph(p, "file")
    finally:
        G._point_pairs_are_bridges = orig  # type: ignore[assignment]
    assert fast.reps is not None and fast.rep_of is not None
    if abs(fast.spacing - 0.1) < 1e-9:  # the skip applies on a flat 0.1 m grid (a few scattered points can
        # read as a coarser lattice, e.g. two points 0.2 m apart, where it must not apply)
        assert orig(fast.spacing, p[:, 2], p[fast.reps[fast.rep_of], 2])
    assert np.array_equal(_partition(fast.labels), _partition(slow.labels))
