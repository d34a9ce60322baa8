"""The free-space graph of navigation: free points, their links and connected components.

Links (the reachability rule of :mod:`sort3d.navigation.waypoints`): two free points are linked when
they are at most ``1.6`` grid spacings apart in xy and at most ``MAX_STEP_Z`` apart in z; narrow gaps
(doorways pinched off by the erosion of the free space) are bridged by one *representative* point per
coarse cell (``BRIDGE_GAP / 3`` wide, per height band), representatives at most ``BRIDGE_GAP`` apart on
one level being linked, and every point linked to its cell's representative.

No link joins two *floors* (runs of free-point heights without a gap wider than ``FLOOR_GAP``), so the
free points are cut into floors (:class:`FreeSpaceMap`, kept on the scene per revision:
``FREE_SPACE_MAP``) and each floor's graph is built on first use: a navigation command builds the floors
at its targets' heights (and the robot's), not the whole building. A floor's graph is :func:`build_graph`
of its points; the neighbour search is cheap on the usual free space — points on a regular
grid (estimated free space, voxelised maps): each point's neighbours are found among the few grid
offsets within the link radius in a dense index of the grid nodes, with exactly the distances a
KD-tree would test (other point sets take KD-trees per height band). Components are found on the
representatives (every point is linked to its own), so the component search runs on a few times fewer
nodes; on a flat grid the point pairs are all inside a cell or bridged, and their search is skipped.

After an edit of the scene's objects (``sort3d.scene.edit.scene_after_patch``) each floor's graph of the
new revision is updated from the previous revision's graph at its heights (:func:`update_graph`): the
links of points far from every added or removed free point are kept, only those near a change are searched again, and the components are
recomputed on the kept and new links — the same components as a full rebuild.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..scene.freespace import estimate_free_space
from ..scene.model import Scene, Slot

MAX_STEP_Z = 0.35  # free points further apart in z than this are not linked (different floors)
BRIDGE_GAP = 0.45  # free-space gaps narrower than this (doorways) are crossed
OPEN_RADIUS = 0.3  # clearance radius (a robot's half width): points with free space all around win
LINK_SPACINGS = 1.6  # points closer than this many grid spacings (xy) are linked
LATTICE_TOL = 1e-3  # points within this share of a spacing of a grid node count as on the grid


@dataclass
class FreeSpaceGraph:
    points: np.ndarray  # (M, 3)
    spacing: float
    labels: np.ndarray  # (M,) component id
    sizes: np.ndarray  # (C,) points per component
    tree: cKDTree  # xy tree
    source: str  # "file" | "estimated"
    open_radius: float  # radius of the openness test
    open_count: float  # neighbour count of a point in fully open free space
    # the links the components came from (kept for the local update after an edit): node ids are
    # representative rows (``reps``) when bridging is on, else point rows
    links: np.ndarray | None = None  # (L, 2) int64
    reps: np.ndarray | None = None  # (R,) point row of each representative
    rep_of: np.ndarray | None = None  # (M,) representative number of each point
    built: str = "full"  # "full" | "update" (from the previous revision's graph) | "same" (points unchanged)

    def openness(self, xy: np.ndarray) -> np.ndarray:
        """How open the free space around each point is, in [0, 1] (low next to walls / obstacles)."""
        if len(xy) == 0:
            return np.zeros(0)
        counts = np.asarray(self.tree.query_ball_point(xy, self.open_radius, return_length=True), dtype=float)
        # 90 % of a fully open neighbourhood counts as open (absorbs grid quantisation)
        return np.clip(counts / max(0.9 * self.open_count, 1.0), 0.0, 1.0)


def _xy_tree(xy: np.ndarray) -> cKDTree:
    """A KD-tree of the free points' xy, built for speed (unbalanced, large leaves): the same answers."""
    return cKDTree(xy, leafsize=64, balanced_tree=False, compact_nodes=False)


def estimate_spacing(xy: np.ndarray, tree: cKDTree) -> float:
    """The grid spacing of free points: the median nearest-neighbour distance of a sample."""
    m = len(xy)
    if m < 2:
        return 0.1
    step = max(1, m // 2000)
    d, _ = tree.query(xy[::step], k=2)
    nn = d[:, 1]
    nn = nn[nn > 1e-9]
    return float(np.median(nn)) if len(nn) else 0.1


def free_points(scene: Scene) -> tuple[np.ndarray | None, str]:
    """The scene's finite free-space points (M, 3) and their source; estimated when the scene has none."""
    fs = scene.free_space
    if fs is not None and len(fs):
        pts = np.asarray(fs, dtype=float).reshape(-1, 3)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if len(pts):
            return pts, scene.free_space_source if scene.free_space_source != "none" else "file"
    try:
        pts = estimate_free_space(scene)
    except ValueError:
        return None, "none"
    if pts is None:
        return None, "none"
    pts = np.asarray(pts, dtype=float)
    if pts.ndim != 2 or pts.shape[1] < 2 or len(pts) == 0:
        return None, "none"
    if pts.shape[1] == 2:
        z0 = float(scene.aabb_min[:, 2].min()) if scene.n else 0.0
        pts = np.column_stack([pts, np.full(len(pts), z0)])
    pts = pts[:, :3]
    pts = pts[np.isfinite(pts).all(axis=1)]
    return (pts, "estimated") if len(pts) else (None, "none")


# ------------------------------------------------------------------------------ neighbour pairs
def level_pairs(pts: np.ndarray, radius: float, step: float) -> np.ndarray:
    """(P, 2) index pairs of points at most ``radius`` apart in xy and ``step`` apart in z (any point set).

    The points are cut into z bands ``step`` high and only a band and the two above it are searched
    together, so the stacked floors of a building (same xy, another height) cost nothing — the same
    pairs as one xy tree filtered by the height difference."""
    z = pts[:, 2]
    band = np.floor(z / step).astype(np.int64)
    order = np.argsort(band, kind="stable")
    bands, starts = np.unique(band[order], return_index=True)
    ends = np.r_[starts[1:], len(order)]
    members = {int(b): order[s0:e0] for b, s0, e0 in zip(bands, starts, ends, strict=True)}
    trees = {b: cKDTree(pts[m, :2]) for b, m in members.items()}
    out: list[np.ndarray] = []
    for b, m in members.items():
        p = trees[b].query_pairs(radius, output_type="ndarray")
        if len(p):
            out.append(m[p])
        for nb in (b + 1, b + 2):
            if nb not in trees:
                continue
            hits = trees[b].sparse_distance_matrix(trees[nb], radius, output_type="ndarray")
            if len(hits):
                out.append(np.column_stack([m[hits["i"]], members[nb][hits["j"]]]))
    if not out:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.concatenate(out).astype(np.int64, copy=False)
    return pairs[np.abs(z[pairs[:, 0]] - z[pairs[:, 1]]) <= step]


def lattice_coords(xy: np.ndarray, spacing: float) -> np.ndarray | None:
    """(M, 2) integer grid coordinates when every point lies on one ``spacing`` grid (within
    ``LATTICE_TOL`` spacings of a node), else None."""
    if len(xy) == 0 or not spacing > 0:
        return None
    f = (xy - xy.min(axis=0)) / spacing
    k = np.rint(f)
    if float(np.abs(f - k).max()) > LATTICE_TOL or float(k.max()) >= 2.0**28:
        return None
    return k.astype(np.int64)


def _within(pts: np.ndarray, i: np.ndarray, j: np.ndarray, r2: float) -> np.ndarray:
    d0, d1 = pts[i, 0] - pts[j, 0], pts[i, 1] - pts[j, 1]
    return np.asarray(d0 * d0 + d1 * d1 <= r2)


def _expand(lo: np.ndarray, cnt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row i repeated cnt[i] times, and the positions lo[i], lo[i] + 1, ... lo[i] + cnt[i] - 1."""
    rows = np.repeat(np.arange(len(cnt)), cnt)
    run = np.arange(len(rows)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    return rows, lo[rows] + run


def _grid_index(k: np.ndarray, lo: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points sorted by grid node, and per node of a dense (shape) grid, row-major, the first sorted
    position and the count: the points of node n are ``order[first[n]:first[n] + count[n]]``."""
    flat = (k[:, 0] - lo[0]) * shape[1] + (k[:, 1] - lo[1])
    order = np.argsort(flat, kind="stable")
    count = np.bincount(flat, minlength=shape[0] * shape[1])
    first = np.cumsum(count) - count
    return order, first, count


Emit = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _stack(i: np.ndarray, j: np.ndarray) -> np.ndarray:
    return np.column_stack([i, j])


def lattice_pairs(pts: np.ndarray, k: np.ndarray, spacing: float, radius: float, step: float,
                  emit: Emit = _stack) -> np.ndarray:
    """:func:`level_pairs` for points on a grid (``k`` their integer grid coordinates).

    Per height band (as in :func:`level_pairs`), each point's candidate neighbours are the points at the
    grid offsets that can lie within ``radius`` (the grid tolerance as margin), looked up in a dense
    index of the band's grid nodes; the exact xy distance and height difference then decide, as in the
    KD-tree search. ``emit(i, j)`` turns each batch of pairs into the rows kept (default: the pairs)."""
    m = len(pts)
    if m < 2:
        return np.zeros((0, 2), dtype=np.int64)
    reach = radius / spacing + 4.0 * LATTICE_TOL
    R = int(np.floor(reach))
    offsets = [(dx, dy) for dx in range(-R, R + 1) for dy in range(-R, R + 1) if dx * dx + dy * dy <= reach * reach]
    # offsets surely within the radius whatever the grid tolerance: no distance test needed
    inner = [np.hypot(dx, dy) + 4.0 * LATTICE_TOL < radius / spacing for dx, dy in offsets]
    z = pts[:, 2]
    band = np.floor(z / step).astype(np.int64)
    border = np.argsort(band, kind="stable")
    bands, starts = np.unique(band[border], return_index=True)
    ends = np.r_[starts[1:], m]
    members = {int(b): border[s0:e0] for b, s0, e0 in zip(bands, starts, ends, strict=True)}
    r2 = radius * radius
    out: list[np.ndarray] = []
    for b, mb in members.items():
        kb = k[mb]
        lo, hi = kb.min(axis=0) - R, kb.max(axis=0) + R
        shape = (int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1))
        if shape[0] * shape[1] > 16 * len(mb) + 100_000:  # a sparse band: the KD-tree search is cheaper
            sub = level_pairs(np.column_stack([pts[mb, :2], np.zeros(len(mb))]), radius, step)
            sub = mb[sub[np.abs(z[mb[sub[:, 0]]] - z[mb[sub[:, 1]]]) <= step]]
            out.append(emit(sub[:, 0], sub[:, 1]))
            others = [nb for nb in (b + 1, b + 2) if nb in members]
            for nb in others:
                tb, tn = cKDTree(pts[mb, :2]), cKDTree(pts[members[nb], :2])
                hits = tb.sparse_distance_matrix(tn, radius, output_type="ndarray")
                if len(hits):
                    i, j = mb[hits["i"]], members[nb][hits["j"]]
                    ok = np.abs(z[i] - z[j]) <= step
                    out.append(emit(i[ok], j[ok]))
            continue
        for nb in (b, b + 1, b + 2):
            if nb not in members:
                continue
            mt = members[nb]
            kt = k[mt]
            inside = ((kt >= lo) & (kt <= hi)).all(axis=1)
            mt, kt = mt[inside], kt[inside]
            if len(mt) == 0:
                continue
            base = (kb[:, 0] - lo[0]) * shape[1] + (kb[:, 1] - lo[1])
            flat_t = (kt[:, 0] - lo[0]) * shape[1] + (kt[:, 1] - lo[1])
            single = np.full(shape[0] * shape[1], -1, dtype=np.int64)
            single[flat_t] = mt
            if int(np.count_nonzero(single >= 0)) == len(mt):  # one point per node: a direct lookup
                order = first = count = None
            else:
                order, first, count = _grid_index(kt, lo, shape)
                tgt = mt[order]
            cross = nb != b  # another band: the height difference decides (within a band it is < step)
            for (dx, dy), sure in zip(offsets, inner, strict=True):
                if not cross and (dx < 0 or (dx == 0 and dy <= 0)):
                    continue  # within one band each unordered pair once (same-node pairs below)
                at = base + (dx * shape[1] + dy)
                if order is None:
                    j = single[at]
                    has = np.flatnonzero(j >= 0)
                    if len(has) == 0:
                        continue
                    i, j = mb[has], j[has]
                    ok = np.ones(len(i), dtype=bool) if sure else _within(pts, i, j, r2)
                    if cross:
                        ok &= np.abs(z[i] - z[j]) <= step
                    out.append(emit(i[ok], j[ok]))
                    continue
                assert first is not None and count is not None
                cnt = count[at]
                has = np.flatnonzero(cnt)
                if len(has) == 0:
                    continue
                start = first[at[has]]
                if int(cnt[has].max()) == 1:
                    i, j = mb[has], tgt[start]
                else:
                    rows, pos = _expand(start, cnt[has])
                    i, j = mb[has[rows]], tgt[pos]
                ok = np.ones(len(i), dtype=bool) if sure else _within(pts, i, j, r2)
                if cross:
                    ok &= np.abs(z[i] - z[j]) <= step
                out.append(emit(i[ok], j[ok]))
            if not cross and order is not None:  # points sharing a grid node (duplicates): each pair once
                assert first is not None and count is not None
                start, cnt = first[base], count[base]
                multi = np.flatnonzero(cnt > 1)
                if len(multi):
                    rows, pos = _expand(start[multi], cnt[multi])
                    i, j = mb[multi[rows]], tgt[pos]
                    out.append(emit(i[i < j], j[i < j]))
    if not out:
        return np.zeros((0, 2), dtype=np.int64)
    return np.concatenate(out)


def first_of_cells(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For integer cell rows (M, D): the first point of each distinct cell (in lexicographic cell order)
    and each point's cell number — ``np.unique(cells, axis=0, return_index=True, return_inverse=True)``,
    computed on one int64 key per row (a 1-D sort, several times faster) when the key cannot overflow."""
    lo = cells.min(axis=0)
    span = cells.max(axis=0) - lo + 1
    if len(cells) and float(np.prod(span.astype(float))) < 2.0**62:
        key = np.zeros(len(cells), dtype=np.int64)
        for d in range(cells.shape[1]):  # row-major: preserves the lexicographic order of the rows
            key = key * int(span[d]) + (cells[:, d] - lo[d])
        order = np.argsort(key, kind="stable")  # stable: the first point of a cell comes first
        sk = key[order]
        new = np.r_[True, sk[1:] != sk[:-1]]
        first = order[new]
        inv = np.empty(len(key), dtype=np.int64)
        inv[order] = np.cumsum(new) - 1
        return first, inv
    else:
        _, first, inv = np.unique(cells, axis=0, return_index=True, return_inverse=True)
    return first, inv.reshape(-1)


def neighbour_pairs(pts: np.ndarray, spacing: float, radius: float, step: float,
                    lattice: np.ndarray | None, emit: Emit = _stack) -> np.ndarray:
    """Linked pairs of ``pts``: the grid search when ``lattice`` coordinates are given, else KD-trees
    (``emit`` as in :func:`lattice_pairs`)."""
    if lattice is not None:
        return lattice_pairs(pts, lattice, spacing, radius, step, emit)
    p = level_pairs(pts, radius, step)
    return emit(p[:, 0], p[:, 1]) if len(p) else p


# ------------------------------------------------------------------------------ the graph
def _representatives(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The representative point of each coarse bridging cell and each point's cell number."""
    cell = np.floor(pts[:, :2] / (BRIDGE_GAP / 3.0)).astype(np.int64)
    zbin = np.floor(pts[:, 2] / MAX_STEP_Z).astype(np.int64)
    return first_of_cells(np.column_stack([cell, zbin]))


def _links(pts: np.ndarray, spacing: float, lattice: np.ndarray | None, reps: np.ndarray | None,
           rep_of: np.ndarray | None, rows: np.ndarray | None = None) -> np.ndarray:
    """The links (node pairs) among the points ``rows`` of ``pts`` (all when None): with bridging, the
    bridges between their representatives plus their point pairs mapped to representatives (those within
    one cell, or already a bridge, left out: they change no component); without bridging, the point pairs."""
    radius = LINK_SPACINGS * spacing
    sub = pts if rows is None else pts[rows]
    lat = None if lattice is None else (lattice if rows is None else lattice[rows])

    def ids(local: np.ndarray) -> np.ndarray:
        return local if rows is None else rows[local]

    if reps is None or rep_of is None:
        pairs = neighbour_pairs(sub, spacing, radius, MAX_STEP_Z, lat)
        return _unique_links(ids(pairs), len(pts))
    if rows is None:
        wr = np.arange(len(reps))
    else:
        inside = np.zeros(len(pts), dtype=bool)
        inside[rows] = True
        wr = np.flatnonzero(inside[reps])  # the representatives among the rows
    rpts = pts[reps]
    rlat = None if lattice is None else lattice[reps[wr]]
    rpairs = wr[neighbour_pairs(rpts[wr], spacing, BRIDGE_GAP, MAX_STEP_Z, rlat)] if len(wr) > 1 \
        else np.zeros((0, 2), dtype=np.int64)
    node = rep_of if rows is None else rep_of[rows]
    if lat is not None and _point_pairs_are_bridges(spacing, sub[:, 2], rpts[node, 2]):
        return _unique_links(rpairs, len(reps))
    mapped = neighbour_pairs(sub, spacing, radius, MAX_STEP_Z, lat, _point_links(rpts, node))
    return _unique_links(np.concatenate([rpairs, mapped]), len(reps))


def _point_pairs_are_bridges(spacing: float, z: np.ndarray, rep_z: np.ndarray) -> bool:
    """Whether, for points on a grid, every point pair is inside one cell or already a bridge, so the point
    search can be skipped: a link joins grid neighbours (at most one spacing apart per axis, which is less
    than a cell), so their cells are adjacent and the cells' representatives lie less than 2 cells per
    axis apart (2 x 0.15 x sqrt 2 = 0.42 m < BRIDGE_GAP); and when every point has its representative's
    height, the pair's height difference is the representatives' (<= MAX_STEP_Z)."""
    cell = BRIDGE_GAP / 3.0
    one_step = int(np.floor(LINK_SPACINGS + 4.0 * LATTICE_TOL)) == 1
    reach = (1.0 + 2.0 * LATTICE_TOL) * spacing  # a link's largest offset along an axis
    return bool(one_step and reach < cell and 2.0 * cell * np.sqrt(2.0) < BRIDGE_GAP * (1 - 1e-6)
                and np.array_equal(z, rep_z))


def _point_links(rpts: np.ndarray, node: np.ndarray) -> Emit:
    """Point pairs -> representative pairs (``node``: each point's representative), leaving out self
    links and pairs that are bridges anyway (a bridge: representatives at most ``BRIDGE_GAP`` apart in xy,
    with a rounding margin so a left-out pair is surely found by the bridge search, and ``MAX_STEP_Z`` in z)."""
    g2 = BRIDGE_GAP * BRIDGE_GAP * (1 - 1e-9)

    def emit(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        a, b = node[i], node[j]
        other = a != b
        a, b = a[other], b[other]
        d0, d1 = rpts[a, 0] - rpts[b, 0], rpts[a, 1] - rpts[b, 1]
        bridge = (d0 * d0 + d1 * d1 <= g2) & (np.abs(rpts[a, 2] - rpts[b, 2]) <= MAX_STEP_Z)
        return np.column_stack([a[~bridge], b[~bridge]])

    return emit


def _unique_links(pairs: np.ndarray, n: int) -> np.ndarray:
    """The links without self links, as int32 pairs when the ids fit (a link may repeat: the components
    do not change, and sorting them out would cost more than it saves)."""
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int32)
    keep = pairs[pairs[:, 0] != pairs[:, 1]]
    return keep.astype(np.int32) if n < 2**31 else keep


def _components(links: np.ndarray, n: int) -> np.ndarray:
    adj = coo_matrix((np.ones(len(links), dtype=np.int8), (links[:, 0], links[:, 1])), shape=(n, n))
    return np.asarray(connected_components(adj, directed=False)[1])


def _assemble(pts: np.ndarray, source: str, tree: cKDTree, spacing: float, links: np.ndarray,
              reps: np.ndarray | None, rep_of: np.ndarray | None) -> FreeSpaceGraph:
    m = len(pts)
    if reps is not None and rep_of is not None:
        labels = _components(links, len(reps))[rep_of]
    else:
        labels = _components(links, m)
    sizes = np.bincount(labels)
    open_radius = max(OPEN_RADIUS, 2.5 * spacing)
    sample = pts[:: max(1, m // 2000), :2]
    counts = np.asarray(tree.query_ball_point(sample, open_radius, return_length=True), dtype=float)
    open_count = float(np.percentile(counts, 95)) if len(counts) else 1.0
    return FreeSpaceGraph(pts, spacing, labels, sizes, tree, source, open_radius, open_count, links, reps, rep_of)


def _bridging(spacing: float) -> bool:
    return BRIDGE_GAP > LINK_SPACINGS * spacing


def build_graph(pts: np.ndarray, source: str) -> FreeSpaceGraph:
    """The free-space graph of ``pts`` (M, 3), from scratch."""
    xy = pts[:, :2]
    tree = _xy_tree(xy)
    spacing = estimate_spacing(xy, tree)
    lattice = lattice_coords(xy, spacing)
    reps, rep_of = _representatives(pts) if _bridging(spacing) else (None, None)
    links = _links(pts, spacing, lattice, reps, rep_of)
    return _assemble(pts, source, tree, spacing, links, reps, rep_of)


def _match_rows(old: np.ndarray, new: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Rows of two point sets matched by exact coordinates: (old -> new row or -1, new -> old row or -1);
    None when a set has duplicate points or the matched points are not in the same order in both."""
    both = np.concatenate([old, new])
    src = np.r_[np.zeros(len(old), np.int8), np.ones(len(new), np.int8)]
    order = np.lexsort((src, both[:, 2], both[:, 1], both[:, 0]))
    b = both[order]
    same = np.r_[(b[1:] == b[:-1]).all(axis=1), False]  # row k equals row k + 1
    s = src[order]
    if (same[:-1] & (s[:-1] == s[1:])).any():
        return None  # a duplicate point within one revision
    pair = np.flatnonzero(same[:-1] & (s[:-1] == 0) & (s[1:] == 1))
    io, inew = order[pair], order[pair + 1] - len(old)
    if len(io) > 1 and not np.all(np.diff(inew[np.argsort(io)]) > 0):
        return None
    old_to_new = np.full(len(old), -1, dtype=np.int64)
    new_to_old = np.full(len(new), -1, dtype=np.int64)
    old_to_new[io], new_to_old[inew] = inew, io
    return old_to_new, new_to_old


def update_graph(old: FreeSpaceGraph, pts: np.ndarray, source: str) -> FreeSpaceGraph:
    """The graph of ``pts`` from the graph ``old`` of a previous revision whose points differ only locally.

    Points are matched between the revisions by their exact coordinates. Links are kept where nothing
    near them changed: a link whose endpoints (points, or representatives and their cells) are farther
    than the largest link reach from every added or removed point joins the same points in both
    revisions. The links near a change are searched again in a window around it; the components are
    recomputed on all links. Falls back to a full build when the spacing, the grid or the points' order
    changed (the representatives would differ) or when most of the map changed.
    """
    if len(pts) == 0 or old.links is None:
        return build_graph(pts, source)
    if len(pts) == len(old.points) and np.array_equal(pts, old.points):
        return FreeSpaceGraph(old.points, old.spacing, old.labels, old.sizes, old.tree, source, old.open_radius,
                              old.open_count, old.links, old.reps, old.rep_of, "same")
    xy = pts[:, :2]
    tree = _xy_tree(xy)
    spacing = estimate_spacing(xy, tree)
    bridging = _bridging(spacing)
    lattice = lattice_coords(xy, spacing)
    if bridging != (old.reps is not None) or not _same_links(old.spacing, spacing, lattice is not None):
        return build_graph(pts, source)
    match = _match_rows(old.points, pts)
    if match is None:
        return build_graph(pts, source)  # duplicate points or the kept points changed order
    old_to_new, new_to_old = match
    added, removed = pts[new_to_old < 0], old.points[old_to_new < 0]
    changed = np.concatenate([added, removed])
    if len(changed) > len(pts) // 2:
        return build_graph(pts, source)
    reps, rep_of = _representatives(pts) if bridging else (None, None)
    # a link can only change when one of its ends is within this reach of a change: a point pair's ends
    # are <= link radius apart, a representative is <= a cell diagonal from the points of its cell, and a
    # bridge joins representatives <= BRIDGE_GAP apart
    cell_diag = (BRIDGE_GAP / 3.0) * np.sqrt(2.0)
    reach = (LINK_SPACINGS * spacing + 2 * cell_diag + BRIDGE_GAP if bridging else LINK_SPACINGS * spacing)
    reach = reach * (1 + 1e-9) + 1e-9
    ctree = cKDTree(changed[:, :2])
    near_new = np.asarray(ctree.query(xy, distance_upper_bound=reach)[0]) <= reach
    near_old = np.asarray(ctree.query(old.points[:, :2], distance_upper_bound=reach)[0]) <= reach
    # kept links: map old node ids to new ones; drop those touching a node near a change
    if bridging:
        assert old.reps is not None and reps is not None
        old_node_new = np.full(len(old.reps), -1, dtype=np.int64)
        new_rep_of_point = np.full(len(pts), -1, dtype=np.int64)
        new_rep_of_point[reps] = np.arange(len(reps))
        mapped = old_to_new[old.reps]
        ok = mapped >= 0
        old_node_new[ok] = new_rep_of_point[mapped[ok]]
        old_near = near_old[old.reps]
        new_near_nodes = near_new[reps]
    else:
        old_node_new = old_to_new
        old_near = near_old
        new_near_nodes = near_new
    a, b = old.links[:, 0], old.links[:, 1]
    keep = ~old_near[a] & ~old_near[b] & (old_node_new[a] >= 0) & (old_node_new[b] >= 0)
    kept = np.column_stack([old_node_new[a[keep]], old_node_new[b[keep]]])
    # new links near the change: search a window of points around it (reach + the link reach again)
    win = np.flatnonzero(np.asarray(ctree.query(xy, distance_upper_bound=2 * reach)[0]) <= 2 * reach)
    local = _links(pts, spacing, lattice, reps, rep_of, win)
    if len(local):
        local = local[new_near_nodes[local[:, 0]] | new_near_nodes[local[:, 1]]]
    links = _unique_links(np.concatenate([kept, local]), len(reps) if reps is not None else len(pts))
    g = _assemble(pts, source, tree, spacing, links, reps, rep_of)
    g.built = "update"
    return g


def _same_links(s_old: float, s_new: float, on_grid: bool) -> bool:
    """Whether links searched with spacing ``s_old`` are those a search with ``s_new`` finds: the same
    spacing, or (points on a grid) spacings within 1e-9 of each other whose grid offsets are all inside
    or all outside both link radii by more than the grid tolerance (no distance decides near the radius)."""
    if s_old == s_new:
        return True
    if not on_grid or abs(s_old - s_new) > 1e-9 * max(s_old, s_new):
        return False
    for s in (s_old, s_new):
        for radius in (LINK_SPACINGS * s, BRIDGE_GAP):
            reach = radius / s
            R = int(np.floor(reach + 4.0 * LATTICE_TOL))
            d = np.hypot(*np.meshgrid(np.arange(R + 2), np.arange(R + 2)))
            if (np.abs(d - reach) <= 4.0 * LATTICE_TOL + 1e-6).any():
                return False
    return True


# ------------------------------------------------------------------------------ floors, built lazily
FLOOR_GAP = 1.5  # free points whose heights are more than this apart, with no height between, are on two floors


@dataclass
class FloorSeed:
    """A previous revision's graph of one floor, offered to the floor of the next revision at its heights."""

    zlo: float
    zhi: float
    graph: FreeSpaceGraph


class FreeSpaceMap:
    """The free-space points of a scene cut into *floors*, with each floor's graph built on first use.

    A floor is a run of free-point heights without a gap wider than ``FLOOR_GAP``: no link joins two floors
    (links need ``MAX_STEP_Z`` < ``FLOOR_GAP`` in z), so the components of the whole map are those of its
    floors, and a query builds only the graphs of the floors it touches. A floor's graph is
    :func:`build_graph` of its points in their order in the map (a map of one floor: the graph of all
    points, as before). After an object edit the previous revision's floor graphs are offered as seeds:
    a floor at the same heights is updated from its seed (:func:`update_graph`: the graph a rebuild gives).
    """

    def __init__(self, points: np.ndarray, source: str, seeds: list[FloorSeed] | None = None) -> None:
        self.points = points
        self.source = source
        z = points[:, 2]
        levels = np.unique(z)
        cut = np.flatnonzero(np.diff(levels) > FLOOR_GAP)
        self.zlo = levels[np.r_[0, cut + 1]]  # (F,) lowest and highest free-point height of each floor
        self.zhi = levels[np.r_[cut, len(levels) - 1]]
        if len(self.zlo) == 1:
            self.rows = [np.arange(len(points))]
        else:
            floor = np.searchsorted(self.zlo, z, side="right") - 1
            order = np.argsort(floor, kind="stable")
            bounds = np.searchsorted(floor[order], np.arange(len(self.zlo) + 1))
            self.rows = [order[bounds[f]:bounds[f + 1]] for f in range(len(self.zlo))]
        self.counts = np.array([len(r) for r in self.rows])
        self._graphs: dict[int, FreeSpaceGraph] = {}
        self._seeds = list(seeds or [])
        self._whole: FreeSpaceGraph | None = None

    @property
    def n_floors(self) -> int:
        return len(self.rows)

    def built(self) -> list[int]:
        """The floors whose graph has been built."""
        return sorted(self._graphs)

    def graph(self, f: int) -> FreeSpaceGraph:
        """The graph of floor ``f`` (built on first use, from a seed of the previous revision when one
        lies at its heights)."""
        g = self._graphs.get(f)
        if g is None:
            pts = self.points[self.rows[f]] if self.n_floors > 1 else self.points
            seed = next((s for s in self._seeds if s.zlo <= self.zhi[f] and s.zhi >= self.zlo[f]), None)
            if seed is not None:
                self._seeds.remove(seed)
                g = update_graph(seed.graph, pts, self.source)
            else:
                g = build_graph(pts, self.source)
            self._graphs[f] = g
        return g

    def seeds(self) -> list[FloorSeed]:
        """This revision's floor graphs (and the seeds it has not used) for the next revision."""
        own = [FloorSeed(float(self.zlo[f]), float(self.zhi[f]), g) for f, g in self._graphs.items()]
        return own + [s for s in self._seeds if not any(s.zlo <= o.zhi and s.zhi >= o.zlo for o in own)]

    def floors_at(self, zlo: float, zhi: float) -> list[int]:
        """The floors with free-point heights inside [zlo, zhi] (possibly: a floor's range overlaps it)."""
        return [int(f) for f in np.flatnonzero((self.zhi >= zlo) & (self.zlo <= zhi))]

    def floor_of(self, row: int) -> tuple[int, int]:
        """The floor of map row ``row`` and its position in that floor's graph."""
        if self.n_floors == 1:
            return 0, row
        f = int(np.searchsorted(self.zlo, self.points[row, 2], side="right") - 1)
        return f, int(np.searchsorted(self.rows[f], row))

    def largest_component(self, unsure: Callable[[int, int], bool]) -> tuple[int, int]:
        """Bounds (lo, hi) of the largest component of the whole map, tightened by building the unbuilt
        floor with the most points while ``unsure(lo, hi)``: lo is the largest component among the built
        floors, hi also counts every unbuilt floor's points (a component never has more)."""
        while True:
            lo = max((int(g.sizes.max()) for g in self._graphs.values() if len(g.sizes)), default=0)
            rest = [f for f in range(self.n_floors) if f not in self._graphs]
            hi = max([lo, *(int(self.counts[f]) for f in rest)])
            if lo == hi or not rest or not unsure(lo, hi):
                return lo, hi
            self.graph(max(rest, key=lambda f: (int(self.counts[f]), -f)))

    def whole(self) -> FreeSpaceGraph:
        """The graph of the whole map (every floor built): the floor's graph itself on a one-floor map,
        otherwise the floors' graphs side by side (points in floor order, component ids made distinct)."""
        if self.n_floors == 1:
            return self.graph(0)
        if self._whole is None:
            graphs = [self.graph(f) for f in range(self.n_floors)]
            offsets = np.cumsum([0] + [len(g.sizes) for g in graphs])
            pts = np.concatenate([g.points for g in graphs])
            g0 = graphs[0]
            self._whole = FreeSpaceGraph(
                pts, min(g.spacing for g in graphs), np.concatenate([g.labels + o for g, o in zip(graphs, offsets, strict=False)]),
                np.concatenate([g.sizes for g in graphs]), _xy_tree(pts[:, :2]), self.source, g0.open_radius,
                g0.open_count, built="floors")
        return self._whole


def _map_of(scene: Scene) -> FreeSpaceMap | None:
    pts, source = free_points(scene)
    if pts is None:
        return None
    prev = scene.cache.inherited(FREE_SPACE_MAP)
    return FreeSpaceMap(pts, source, prev.seeds() if isinstance(prev, FreeSpaceMap) else None)


FREE_SPACE_MAP: Slot[FreeSpaceMap | None] = Slot("navigation free-space map", uses_free_space=True, carry=True)


def free_space_map(scene: Scene) -> FreeSpaceMap | None:
    """The free-space points of ``scene`` by floor, each floor's graph built on first use (cached on the scene)."""
    return scene.cache.slot(FREE_SPACE_MAP, lambda: _map_of(scene))


def free_space_graph(scene: Scene) -> FreeSpaceGraph | None:
    """The free-space points of ``scene`` with their connected components, over every floor (cached on the
    scene). Navigation builds only the floors a command touches (:func:`free_space_map`)."""
    m = free_space_map(scene)
    return None if m is None else m.whole()
