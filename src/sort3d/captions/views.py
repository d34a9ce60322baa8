"""Which frames show an object, how well, and the crops and object pixels of the best views.

For every object and frame (vectorised over objects and surface samples, one frame at a time):

- the oriented box's faces that face the camera are sampled on a 7 x 7 grid (edges included); each
  sample carries its share of the projected area: (face area / samples) x cos(view angle) x the image
  area per unit solid angle (pinhole: ``d / z^3``; equirectangular: ``1 / (d^2 cos(latitude))``);
- ``in_image``: weighted share of samples in front of the camera and inside the image;
- ``unoccluded``: weighted share not hidden where a depth measurement exists (a sample is hidden when
  the depth image is closer than the sample by more than ``0.04 m + 2 %`` of its depth; samples
  without a measurement count as visible);
- ``visible`` = share both inside the image and unoccluded;
- ``bbox``: the pixel box of the visible (unoccluded, in-front) samples, clipped to the image
  (equirectangular: columns unwrapped around the object's centre, so x0 may be < 0 or x1 > W);
- ``area``: bbox area / image area; ``center_dist``: bbox centre to image centre / half diagonal
  (equirectangular: vertical offset only, columns wrap);
- geometric ``score = visible x area / (area + 0.05) x (1 - 0.5 center_dist)``, 0 when
  ``visible < min_visible`` or the bbox is smaller than ``min_pixels`` on a side.

Crops come at three zoom levels: ``tight`` (the bbox), ``context`` (+25 % of its size on each side),
``wide`` (+50 %, SORT3D's padded crop), clamped to the image (wrapped for 360-degree frames).
Object pixels: the tight crop's pixels whose depth back-projects inside the box (grown by
``0.03 m + 1 %`` of the distance); without depth, the pixels whose ray hits the box (its silhouette).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .boxes import face_samples, inside_box, ray_box_hits
from .camera import NEAR, Camera, world_to_camera
from .frames import FrameSet

LEVELS = ("tight", "context", "wide")
MARGINS = (0.0, 0.25, 0.5)
AREA_TARGET = 0.05


@dataclass
class ViewStats:
    """Per (object, frame) visibility; arrays are (N, F) unless noted."""

    rows: np.ndarray  # (N,) scene rows
    visible: np.ndarray
    in_image: np.ndarray
    unoccluded: np.ndarray
    area: np.ndarray
    center_dist: np.ndarray
    distance: np.ndarray  # camera to box centre, metres
    bbox: np.ndarray  # (N, F, 4) x0, y0, x1, y1 (pixels, exclusive end)
    score: np.ndarray

    def best(self, i: int, k: int) -> list[int]:
        """Frame rows of the ``k`` best views of object ``i`` (position in ``rows``), best first."""
        s = self.score[i]
        order = np.argsort(-s, kind="stable")
        return [int(f) for f in order[:k] if s[f] > 0]


def view_stats(
    frames: FrameSet,
    centers: np.ndarray,
    sizes: np.ndarray,
    headings: np.ndarray,
    rows: np.ndarray | None = None,
    samples: int = 7,
    min_visible: float = 0.2,
    min_pixels: int = 16,
) -> ViewStats:
    """Visibility of every box in every frame (see the module doc)."""
    cam = frames.camera
    N, F = len(centers), len(frames)
    pts, normals, fcent, areas = face_samples(centers, sizes, headings, samples)
    S = pts.shape[2]
    out = {k: np.zeros((N, F)) for k in ("visible", "in_image", "unoccluded", "area", "center_dist", "distance")}
    bbox = np.zeros((N, F, 4), dtype=np.int64)
    small = np.zeros((N, F), dtype=bool)
    W, H = cam.width, cam.height
    flat = pts.reshape(-1, 3)
    for f in range(F):
        T = frames.poses[f]
        C = T[:3, 3]
        to_cam = fcent - C  # (N, 6, 3)
        facing = -(normals * to_cam).sum(-1) > 0  # (N, 6) faces turned towards the camera
        pc = world_to_camera(flat, T)
        u, v, d, ok = cam.project(pc)
        u, v, d, ok = (a.reshape(N, -1) for a in (u, v, d, ok))
        # weight = the sample's share of the projected area (image area per unit surface area)
        rel = (C - pts).reshape(N, 6, S, 3)
        rng = np.maximum(np.linalg.norm(rel, axis=-1), 1e-6)
        cos_i = np.clip((normals[:, :, None, :] * rel).sum(-1) / rng, 0.0, None)
        pcs = pc.reshape(N, 6, S, 3)
        if cam.wraps:
            coslat = np.maximum(np.hypot(pcs[..., 0], pcs[..., 2]) / rng, 0.05)
            dens = 1.0 / (rng ** 2 * coslat)
        else:
            dens = rng / np.maximum(pcs[..., 2], NEAR) ** 3
        w = ((areas / S)[:, :, None] * cos_i * dens * facing[:, :, None]).reshape(N, -1)
        if cam.wraps:
            uc, _, _, _ = cam.project(world_to_camera(np.asarray(centers, float), T))
            u = uc[:, None] + (u - uc[:, None] + W / 2) % W - W / 2
            inimg = ok & (v >= 0) & (v < H)
        else:
            inimg = ok & (u >= 0) & (u < W) & (v >= 0) & (v < H)
        unocc = np.ones_like(ok)
        depth = frames.depth(f)
        if depth is not None and frames.depth_camera is not None:
            dc = frames.depth_camera
            ud, vd, dd, okd = dc.project(pc)
            ud, vd, dd, okd = (a.reshape(N, -1) for a in (ud, vd, dd, okd))
            if dc.wraps:
                ud = ud % dc.width
            ui = np.floor(ud).astype(np.int64)
            vi = np.floor(vd).astype(np.int64)
            ind = okd & (ui >= 0) & (ui < dc.width) & (vi >= 0) & (vi < dc.height)
            dm = np.zeros(ui.shape, dtype=np.float32)
            dm[ind] = depth[vi[ind], ui[ind]]
            meas = ind & (dm > 0)
            unocc = ~(meas & (dm < dd - (0.04 + 0.02 * dd)))
        wsum = w.sum(1)
        safe = np.maximum(wsum, 1e-12)
        out["in_image"][:, f] = (w * inimg).sum(1) / safe
        out["unoccluded"][:, f] = (w * (unocc & ok)).sum(1) / safe
        vis_pts = inimg & unocc
        out["visible"][:, f] = np.where(wsum > 0, (w * vis_pts).sum(1) / safe, 0.0)
        # bbox of the unoccluded samples in front of the camera, on faces that face it
        use = ok & unocc & (w > 0)
        big = 1e9
        x0 = np.where(use, u, big).min(1)
        x1 = np.where(use, u, -big).max(1)
        y0 = np.where(use, v, big).min(1)
        y1 = np.where(use, v, -big).max(1)
        has = use.any(1)
        if cam.wraps:
            x1 = np.minimum(x1, x0 + W)
        else:
            x0, x1 = np.clip(x0, 0, W), np.clip(x1, 0, W)
        y0, y1 = np.clip(y0, 0, H), np.clip(y1, 0, H)
        bx = np.stack([np.floor(x0), np.floor(y0), np.ceil(x1), np.ceil(y1)], axis=1)
        bx = np.where(has[:, None], bx, 0).astype(np.int64)
        bbox[:, f] = bx
        bw = (bx[:, 2] - bx[:, 0]).clip(0)
        bh = (bx[:, 3] - bx[:, 1]).clip(0)
        out["area"][:, f] = bw * bh / float(W * H)
        cx = (bx[:, 0] + bx[:, 2]) / 2
        cy = (bx[:, 1] + bx[:, 3]) / 2
        if cam.wraps:
            out["center_dist"][:, f] = np.abs(cy - H / 2) / (H / 2)
        else:
            out["center_dist"][:, f] = np.hypot(cx - W / 2, cy - H / 2) / np.hypot(W / 2, H / 2)
        out["distance"][:, f] = np.linalg.norm(np.asarray(centers, float) - C, axis=1)
        small[:, f] = (bw < min_pixels) | (bh < min_pixels) | ~has
    score = (
        out["visible"]
        * out["area"] / (out["area"] + AREA_TARGET)
        * (1.0 - 0.5 * out["center_dist"])
    )
    score = np.where((out["visible"] >= min_visible) & ~small, score, 0.0)
    return ViewStats(
        rows=np.arange(N) if rows is None else np.asarray(rows, dtype=np.int64),
        bbox=bbox,
        score=score,
        **out,
    )


def level_boxes(bbox: np.ndarray, camera: Camera) -> list[tuple[int, int, int, int]]:
    """The three crop boxes (tight, context, wide) of a tight bbox, clamped (rows; columns too for
    pinhole frames)."""
    x0, y0, x1, y1 = (int(v) for v in bbox)
    w, h = x1 - x0, y1 - y0
    out = []
    for m in MARGINS:
        dx, dy = int(round(m * w)), int(round(m * h))
        a0, a1 = x0 - dx, x1 + dx
        b0, b1 = max(0, y0 - dy), min(camera.height, y1 + dy)
        if camera.wraps:
            if a1 - a0 > camera.width:
                c = (a0 + a1) // 2
                a0, a1 = c - camera.width // 2, c - camera.width // 2 + camera.width
        else:
            a0, a1 = max(0, a0), min(camera.width, a1)
        out.append((a0, b0, a1, b1))
    return out


def cut(image: np.ndarray, box: tuple[int, int, int, int], wraps: bool) -> np.ndarray:
    """The pixels of ``box`` (x0, y0, x1, y1); columns wrap around for 360-degree frames."""
    x0, y0, x1, y1 = box
    if wraps:
        cols = np.arange(x0, x1) % image.shape[1]
        return np.ascontiguousarray(image[y0:y1][:, cols])
    return np.ascontiguousarray(image[y0:y1, x0:x1])


def crops(frames: FrameSet, f: int, bbox: np.ndarray) -> list[np.ndarray]:
    """The three zoom levels of one view (``LEVELS`` order)."""
    img = frames.color(f)
    return [cut(img, b, frames.camera.wraps) for b in level_boxes(bbox, frames.camera)]


def _erode(mask: np.ndarray) -> np.ndarray:
    m = mask.copy()
    m[1:] &= mask[:-1]
    m[:-1] &= mask[1:]
    m[:, 1:] &= mask[:, :-1]
    m[:, :-1] &= mask[:, 1:]
    return m


def object_mask(
    frames: FrameSet, f: int, bbox: np.ndarray, center: np.ndarray, size: np.ndarray, heading: float
) -> tuple[np.ndarray, bool]:
    """(mask over the tight crop, used_depth): the object's own pixels (see the module doc), eroded by
    one pixel against colour bleeding at the edges."""
    cam = frames.camera
    x0, y0, x1, y1 = (int(v) for v in bbox)
    if x1 <= x0 or y1 <= y0:
        return np.zeros((0, 0), dtype=bool), False
    rr, cc = np.meshgrid(np.arange(y0, y1), np.arange(x0, x1), indexing="ij")
    if cam.wraps:
        cc = cc % cam.width
    rays = cam.pixel_rays(rr, cc)  # (h, w, 3) camera frame
    T = frames.poses[f]
    R, C = T[:3, :3], T[:3, 3]
    depth = frames.depth(f)
    dc = frames.depth_camera
    if depth is not None and dc is not None:
        ud, vd, _, okd = dc.project(rays)
        if dc.wraps:
            ud = ud % dc.width
        ui, vi = np.floor(ud).astype(np.int64), np.floor(vd).astype(np.int64)
        ind = okd & (ui >= 0) & (ui < dc.width) & (vi >= 0) & (vi < dc.height)
        dm = np.zeros(rays.shape[:2], dtype=np.float32)
        dm[ind] = depth[vi[ind], ui[ind]]
        if cam.wraps:
            dirs = rays / np.linalg.norm(rays, axis=-1, keepdims=True)
            pc = dirs * dm[..., None]
        else:
            pc = rays * dm[..., None]
        world = pc @ R.T + C
        dist = float(np.linalg.norm(np.asarray(center) - C))
        mask = (dm > 0) & inside_box(world, center, size, heading, margin=0.03 + 0.01 * dist)
        return _erode(mask), True
    dirs = (rays @ R.T).reshape(-1, 3)
    t = ray_box_hits(C, dirs, np.asarray(center, float)[None], np.asarray(size, float)[None], np.array([heading]))
    mask = np.isfinite(t[:, 0]).reshape(rr.shape)
    return _erode(mask), False
