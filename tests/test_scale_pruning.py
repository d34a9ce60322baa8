"""The pruned large-map paths give exactly what the full pair matrices give (random scenes, with ties)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sort3d.bench import scale
from sort3d.engine import ground
from sort3d.navigation import graph as G
from sort3d.scene import observer as vp
from sort3d.scene.io import scene_from_dict
from sort3d.scene.model import Scene, make_scene
from sort3d.toolbox.relations import _prune, between, near, vertical

LABELS = ("chair", "table", "lamp", "shelf", "wall")


def random_scene(seed: int, n: int, grid: bool, dataset: str) -> Scene:
    """n objects in a 12 x 12 m area; ``grid`` snaps centres and sizes to coarse steps (exact ties,
    touching and stacked boxes)."""
    rng = np.random.default_rng(seed)
    objs = []
    for i in range(n):
        c = rng.uniform(0, 12, 3) * np.array([1, 1, 0.15])
        s = rng.uniform(0.2, 2.0, 3)
        if grid:
            c, s = np.round(c * 2) / 2, np.maximum(np.round(s * 4) / 4, 0.25)
        o = {"id": i, "label": LABELS[int(rng.integers(len(LABELS)))], "center": c.tolist(), "size": s.tolist()}
        if rng.random() < 0.4:
            o["heading"] = float(rng.choice([0.0, np.pi / 2, rng.uniform(-np.pi, np.pi)]))
        objs.append(o)
    return make_scene(f"r{seed}", objs, dataset=dataset)


scenes = st.builds(
    random_scene,
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(2, 60),
    grid=st.booleans(),
    dataset=st.sampled_from(["scannet", "irefvla"]),
)


def _rows(scene: Scene, label: str) -> np.ndarray:
    return np.flatnonzero([lab == label for lab in scene.labels])


def _split(scene: Scene, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    rows = np.arange(scene.n)
    mask = rng.random(scene.n) < 0.5
    return rows[mask], rows[~mask]


@settings(max_examples=60, deadline=None)
@given(scene=scenes, seed=st.integers(0, 1000))
def test_nearest_anchor_pruned_equals_full(scene, seed):
    t, a = _split(scene, seed)
    if len(t) == 0 or len(a) == 0:
        return
    p = near.distances(scene, t, a, prune=True)
    f = near.distances(scene, t, a, prune=False)
    for key in ("primary", "secondary", "surface", "penetration", "centre", "k"):
        assert np.array_equal(p[key], f[key]), key
    assert p["metric"] == f["metric"]


@settings(max_examples=60, deadline=None)
@given(scene=scenes, seed=st.integers(0, 1000), on=st.booleans())
def test_support_pruned_equals_full(scene, seed, on):
    t, a = _split(scene, seed)
    if len(t) == 0 or len(a) == 0:
        return
    box = scene.conv.box
    kp, vp_ = vertical._support_best(scene, t, a, box, on, prune=True)
    kf, vf = vertical._support_best(scene, t, a, box, on, prune=False)
    assert np.array_equal(kp, kf)
    for x, y in zip(vp_, vf, strict=True):
        assert np.array_equal(x, y)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(20, 120), grid=st.booleans())
def test_between_pairs_pruned_equals_full(seed, n, grid):
    scene = random_scene(seed, n, grid, "scannet")
    A, B = _split(scene, seed)
    if len(A) == 0 or len(B) == 0:
        return
    assert np.array_equal(between._pairs(scene, A, B, prune=True), between._pairs(scene, A, B, prune=False))
    assert np.array_equal(between._pairs(scene, A, A, prune=True), between._pairs(scene, A, A, prune=False))


@settings(max_examples=40, deadline=None)
@given(scene=scenes, seed=st.integers(0, 1000), gap=st.sampled_from([0.0, 0.3, 1.0]))
def test_clearance_pruned_equals_full(scene, seed, gap):
    rng = np.random.default_rng(seed)
    pts = np.round(rng.uniform(-1, 13, (300, 2)) * 4) / 4
    rows = np.arange(scene.n)
    assert np.array_equal(vp.clear_of(scene, pts, rows, gap, prune=True),
                          vp.footprint_clearance(scene, pts, rows) >= gap)


@settings(max_examples=40, deadline=None)
@given(scene=scenes, seed=st.integers(0, 1000))
def test_sight_line_pieces_equal_plain_query(scene, seed):
    rng = np.random.default_rng(seed)
    a = np.round(rng.uniform(-1, 13, (200, 2)) * 2) / 2
    b = a + np.round(rng.normal(0, 6, (200, 2)) * 2) / 2
    seg = np.stack([a, b], axis=1)
    rows = np.arange(scene.n)
    assert np.array_equal(vp._segments_blocked(scene, seg, rows, pieces=True),
                          vp._segments_blocked(scene, seg, rows, pieces=False))


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(1, 400), d=st.integers(1, 4))
def test_first_of_cells_matches_unique(seed, m, d):
    cells = np.random.default_rng(seed).integers(-30, 30, (m, d))
    first, inv = G.first_of_cells(cells)
    _, f2, i2 = np.unique(cells, axis=0, return_index=True, return_inverse=True)
    assert np.array_equal(first, f2) and np.array_equal(inv, i2.reshape(-1))


def test_best_anchor_far_search_tie_rule():
    # no near pairs: every anchor scores by |x - y| only; ties go to the first anchor
    y = np.array([1.0, 0.5, 0.5, 2.0])
    k = _prune.best_anchor(2, 4, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0),
                           np.array([0.5, 1.6]), y, lambda x, v: -np.abs(x - v))
    assert k.tolist() == [1, 3]


def _strip(x):
    """A result without its timings."""
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if k not in ("latency_ms", "timing_ms", "elapsed_ms")}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


@pytest.fixture(scope="module")
def tiled() -> Scene:
    return scene_from_dict(scale.tiled_map_document(1500))


def test_typical_queries_identical_pruned_and_full(tiled, monkeypatch):
    pruned = {q: _strip(ground(tiled, q).to_dict()) for _, q in scale.QUERIES}
    for mod in (near, _prune, vertical):
        monkeypatch.setattr(mod, "PRUNE_MIN_PAIRS", 10**12)
    monkeypatch.setattr(vp, "PIECES_MIN_BLOCKERS", 10**12)
    monkeypatch.setattr(between, "PAIRS_PRUNE_MIN", 10**12)
    monkeypatch.setattr(vp, "SMALL_VIEW_ELEMS", 10**12)
    tiled.invalidate()
    full = {q: _strip(ground(tiled, q).to_dict()) for _, q in scale.QUERIES}
    assert pruned == full
    assert all(r["target_id"] is not None or r.get("steps") for r in full.values())


def test_tiled_map_has_the_requested_size_and_labels():
    doc = scale.tiled_map_document(130)
    assert len(doc["objects"]) == 130
    assert len({o["id"] for o in doc["objects"]}) == 130
    s = scene_from_dict(doc)
    assert {"chair", "table", "sofa", "bookshelf"} <= set(s.labels)
    assert s.free_space is not None and len(s.free_space) > 0
    with pytest.raises(ValueError):
        scale.tiled_map_document(0)


def test_free_space_graph_is_reused_and_invalidated(tiled):
    g = G.free_space_graph(tiled)
    assert G.free_space_graph(tiled) is g  # one build per revision
    rev = tiled.revision
    tiled.free_space = tiled.free_space[: len(tiled.free_space) // 2]  # an update: a new revision
    assert tiled.revision == rev + 1
    g2 = G.free_space_graph(tiled)
    assert g2 is not g and len(g2.points) == len(tiled.free_space)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(1, 600), floors=st.integers(1, 4))
def test_level_pairs_match_one_xy_tree(seed, m, floors):
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    pts = np.round(rng.uniform(0, 3, (m, 3)) * 10) / 10
    pts[:, 2] = rng.integers(0, floors, m) * 0.3 + np.round(rng.uniform(0, 0.2, m), 2)
    got = G.level_pairs(pts, 0.16, 0.35)
    want = cKDTree(pts[:, :2]).query_pairs(0.16, output_type="ndarray")
    want = want[np.abs(pts[want[:, 0], 2] - pts[want[:, 1], 2]) <= 0.35]
    canon = [{tuple(sorted(p)) for p in x.tolist()} for x in (got, want)]
    assert canon[0] == canon[1]


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(1, 80), k=st.integers(1, 60), snap=st.booleans())
def test_seen_spread_equals_the_arctan_matrix(seed, m, k, snap):
    rng = np.random.default_rng(seed)
    pts, objs = rng.uniform(0, 10, (m, 2)), rng.uniform(0, 10, (k, 2))
    if snap:  # grid points: exact ties, objects on the field-of-view edge
        pts, objs = np.round(pts), np.round(objs)
    c = objs.mean(axis=0)
    to_c = c - pts
    fwd = to_c / np.maximum(np.hypot(*to_c.T), 1e-9)[:, None]
    rel = objs[None] - pts[:, None]
    bearing = np.arctan2(rel[..., 0] * fwd[:, None, 1] - rel[..., 1] * fwd[:, None, 0],
                         np.einsum("mkd,md->mk", rel, fwd))
    seen = np.abs(bearing) <= np.deg2rad(vp.VIEW_HALF_ANGLE_DEG)
    spread = np.where(seen.any(1), np.where(seen, bearing, -np.inf).max(1) - np.where(seen, bearing, np.inf).min(1), 0)
    chunk = max(1, int(rng.integers(1, 500)))
    frac, got = vp._seen_spread(pts, fwd, objs, chunk_elems=chunk)
    assert np.array_equal(frac, seen.mean(axis=1)) and np.array_equal(got, spread)
    old = vp.SMALL_VIEW_ELEMS
    vp.SMALL_VIEW_ELEMS = 0  # the large-map path on the same input
    try:
        frac, got = vp._seen_spread(pts, fwd, objs, chunk_elems=chunk)
    finally:
        vp.SMALL_VIEW_ELEMS = old
    assert np.array_equal(frac, seen.mean(axis=1)) and np.array_equal(got, spread)


def test_bench_scale_measures_a_small_map_in_its_own_process(tmp_path):
    from typer.testing import CliRunner

    from sort3d.cli import app

    out = tmp_path / "scale.json"
    res = CliRunner().invoke(app, ["bench", "scale", "--sizes", "100", "--repeats", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    (row,) = __import__("json").loads(out.read_text())
    assert row["n_objects"] == 100 and row["rooms"] == 3 and row["free_points"] > 0
    assert set(row["first_ms"]) == {name for name, _ in scale.QUERIES} == set(row["warm_ms"])
    assert row["answers"]["closest"] is not None and row["peak_rss_mb"] > 0
    assert "| 100 |" in res.output


@pytest.mark.parametrize("args", [["--sizes", "ten"], ["--sizes", "0"], ["--repeats", "0"]])
def test_bench_scale_rejects_bad_options(args):
    from typer.testing import CliRunner

    from sort3d.cli import app

    res = CliRunner().invoke(app, ["bench", "scale", *args])
    assert res.exit_code != 0 and "Traceback" not in res.output


@settings(max_examples=60, deadline=None)
@given(scene=scenes, seed=st.integers(0, 1000))
def test_between_parts_for_all_pairs_equal_pair_by_pair(scene, seed):
    from sort3d.scene import geometry as geo

    rng = np.random.default_rng(seed)
    rows = np.arange(scene.n)
    pairs = rng.integers(0, scene.n, (int(rng.integers(1, 12)), 2))
    t = rows[rng.random(scene.n) < 0.6]
    hulls = geo.pair_hulls(scene, pairs)
    occ = geo.hull_occupancy_pairs(scene, hulls, t)
    ov = geo.overlap_ratio_pairs(scene, t[None, None, :], pairs[:, :, None], "obb")
    for p, (a, b) in enumerate(pairs):
        hull = geo.hull_of_footprints(scene, [a, b], "obb")
        assert hulls[p].equals_exact(hull, 0.0)
        assert np.array_equal(occ[p], geo.hull_occupancy(scene, hull, t, "obb"))
        want = geo.overlap_ratios(scene, t, [a, b], "obb")
        assert np.array_equal(ov["r_t"][p], want["r_t"]) and np.array_equal(ov["iom"][p], want["iom"])
