"""The free-space graph by floor: navigation builds only the floors a command touches, and a building's
floors answer as each floor alone would; the "major" rule still compares with the whole map's largest
component; a floor's graph after an edit is updated from the previous revision's and equals a rebuild."""

from __future__ import annotations

import numpy as np
import pytest

from sort3d.navigation import go_between, go_near
from sort3d.navigation import graph as G
from sort3d.scene.io import load_demo_scene, scene_from_dict, scene_to_dict
from sort3d.scene.model import make_scene

STOREY = 3.0


def _storeys(n: int) -> list[dict]:
    """The demo room stacked ``n`` storeys high (ids offset by 1000 a storey): the document of each storey."""
    doc = scene_to_dict(load_demo_scene())
    fs = np.asarray(doc["free_space"], float)
    out = []
    for k in range(n):
        objs = []
        for o in doc["objects"]:
            new = {key: v for key, v in o.items() if key not in ("aabb_min", "aabb_max", "center", "size")}
            new["id"] = int(o["id"]) + 1000 * k
            if "obb" in o:
                c = o["obb"]["center"]
                new["obb"] = {**o["obb"], "center": [c[0], c[1], c[2] + STOREY * k]}
            else:
                lo, hi = np.asarray(o["aabb_min"], float), np.asarray(o["aabb_max"], float)
                new["center"] = ((lo + hi) / 2 + [0, 0, STOREY * k]).tolist()
                new["size"] = (hi - lo).tolist()
            objs.append(new)
        out.append({**doc, "scene_id": f"storey{k}", "objects": objs, "free_space": (fs + [0, 0, STOREY * k]).tolist()})
    return out


def test_a_buildings_floors_answer_as_each_floor_alone():
    docs = _storeys(3)
    building = {**docs[0], "scene_id": "storeys", "objects": [o for d in docs for o in d["objects"]],
                "free_space": [p for d in docs for p in d["free_space"]]}
    house = scene_from_dict(building)
    fmap = G.free_space_map(house)
    assert fmap is not None and fmap.n_floors == 3
    rng = np.random.default_rng(1)
    for k in (0, 2):
        room = scene_from_dict(docs[k])  # the storey alone
        lo, hi = room.extent()
        # objects well below the next storey (the level rule lets a 2.7 m wall see the floor above)
        ids = [int(i) for i, top in zip(room.ids, room.aabb_max[:, 2] - STOREY * k, strict=True) if top < 2.0]
        for j, oid in enumerate(ids[::3]):
            start = lo + rng.uniform(0, 1, 3) * (hi - lo)
            start[2] = lo[2] + rng.uniform(0, 1.2)  # near the floor: the storey above is > 1.5 m up
            assert go_near(house, oid) == go_near(room, oid)
            assert go_near(house, oid, start) == go_near(room, oid, start)
            other = ids[(3 * j + 7) % len(ids)]
            if other != oid:
                assert go_between(house, oid, other) == go_between(room, oid, other)
                assert go_between(house, oid, other, start) == go_between(room, oid, other, start)
    # and only the floors asked about were built
    assert fmap.built() == [0, 2]
    # the whole map's graph: every floor, its components side by side
    whole = G.free_space_graph(house)
    assert whole is not None and len(whole.points) == len(building["free_space"])
    assert fmap.built() == [0, 1, 2] and sorted(whole.sizes.tolist()) == sorted(3 * fmap.graph(0).sizes.tolist())


def test_one_floor_is_one_graph_of_all_points():
    room = load_demo_scene()
    fmap = G.free_space_map(room)
    assert fmap is not None and fmap.n_floors == 1
    g = G.free_space_graph(room)
    assert g is fmap.graph(0) and g is not None
    want = G.build_graph(np.asarray(room.free_space, float), "file")
    assert np.array_equal(g.points, want.points) and np.array_equal(g.labels, want.labels)


def _grid(x0: float, x1: float, y0: float, y1: float, z: float) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(x0, x1 + 1e-9, 0.1), np.arange(y0, y1 + 1e-9, 0.1))
    return np.round(np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)]), 4)


@pytest.mark.parametrize("big_first", [True, False])
def test_major_components_compare_with_the_largest_of_the_whole_map(big_first):
    # a large floor and, 3 m up, a 1 m^2 landing (not major: under 2 m^2 and under a quarter of the
    # large floor) and a 2 x 1 m balcony (major by area); the landing's answer needs the large floor
    big, landing, balcony = _grid(0, 6, 0, 6, 0.0), _grid(0, 0.9, 0, 0.9, STOREY), _grid(4, 6, 4, 5, STOREY)
    free = np.vstack([big, landing, balcony] if big_first else [landing, balcony, big])
    objs = [{"id": 1, "label": "box", "center": [0.45, 1.4, STOREY + 0.3], "size": [0.4, 0.4, 0.6]},
            {"id": 2, "label": "crate", "center": [5.0, 5.4, STOREY + 0.3], "size": [0.4, 0.4, 0.6]}]
    sc = make_scene("landing", objs, free_space=free)
    fmap = G.free_space_map(sc)
    assert fmap is not None and fmap.n_floors == 2
    up = 1  # floors are numbered from the lowest, whatever the order of the points
    assert go_near(sc, 2).status == "ok" and go_near(sc, 2).z == pytest.approx(STOREY)
    wp = go_near(sc, 1)
    assert wp.status == "unreachable" and "not connected" in (wp.reason or "")
    assert fmap.built() == [0, 1]  # the large floor was built to decide the landing
    # the same answers as the graph of the whole point set in one piece
    whole = G.build_graph(free, "file")
    sizes = whole.sizes
    major = (sizes >= 0.25 * sizes.max()) | (sizes * whole.spacing**2 >= 2.0)
    on_landing = np.flatnonzero((free[:, 2] == STOREY) & (free[:, 0] < 1.0))
    on_balcony = np.flatnonzero((free[:, 2] == STOREY) & (free[:, 0] > 3.0))
    assert not major[whole.labels[on_landing]].any() and major[whole.labels[on_balcony]].all()
    assert fmap.graph(up).sizes.max() == pytest.approx(len(balcony))


def test_a_floor_graph_is_updated_from_the_previous_revision():
    rng = np.random.default_rng(3)
    down, up = _grid(0, 4, 0, 3, 0.0), _grid(0, 4, 0, 3, STOREY)
    p0 = np.vstack([down, up])
    m0 = G.FreeSpaceMap(p0, "file")
    g0 = m0.graph(0)
    assert m0.built() == [0]
    c = down[int(rng.integers(len(down))), :2]
    gone = (np.hypot(*(p0[:, :2] - c).T) <= 0.5) & (p0[:, 2] == 0.0)  # a new object downstairs
    p1 = p0[~gone]
    m1 = G.FreeSpaceMap(p1, "file", m0.seeds())
    g1 = m1.graph(0)
    assert g1.built == "update" and g0.built == "full"
    want = G.build_graph(p1[p1[:, 2] == 0.0], "file")
    assert np.array_equal(g1.points, want.points) and np.array_equal(g1.labels, want.labels)
    assert m1.graph(1).built == "full"  # never built before: from scratch
    # unbuilt floors' seeds are passed further on; unchanged floors are reused as they are
    m2 = G.FreeSpaceMap(p1, "file", m1.seeds())
    assert m2.graph(0).built == "same" and m2.graph(1).built == "same"
