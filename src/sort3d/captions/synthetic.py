"""Synthetic posed frames with exact answers: coloured boxes in a room, ray-cast from known poses.

Used by the tests and by ``sort3d bench caption``. ``render`` ray-casts every pixel against the
oriented boxes (and the inside of the room box) and returns colour, depth (z for pinhole, range for
equirectangular) and the id of the box seen at each pixel, so visibility, occlusion and colours have
exact ground truth. Faces are shaded by orientation (top 1.0, sides 0.93 / 0.97, bottom 0.85) and a
little seeded noise is added.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..scene.attributes import color_prototype
from ..scene.model import Scene, make_scene
from .boxes import box_axes, box_corners, face_samples, ray_box_hits
from .camera import NEAR, Camera, look_at, world_to_camera
from .errors import missing_extra

# painted colours: the main palette prototype of each name (sort3d.scene.attributes); the painted name
# is the expected answer
PAINTS: dict[str, tuple[int, int, int]] = {
    name: color_prototype(name)
    for name in ("red", "green", "blue", "yellow", "orange", "purple", "pink", "white", "black", "gray", "brown",
                 "beige")
}
LABELS = ("chair", "table", "box", "cabinet", "stool", "bin", "crate", "shelf", "ottoman", "nightstand")
ROOM_COLORS = {"floor": (150, 150, 155), "wall": (225, 228, 230), "ceiling": (245, 245, 242)}
_SHADE = np.array([0.93, 0.93, 0.97, 0.97, 1.0, 0.85])  # +x, -x, +y, -y, +z, -z


@dataclass
class Rendered:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) metres (z for pinhole, range for equirectangular); 0 = nothing hit
    ids: np.ndarray  # (H, W) box index seen at each pixel, -1 = room / nothing


def _hit_face(local: np.ndarray, half: np.ndarray) -> np.ndarray:
    r = np.abs(local) / np.maximum(half, 1e-9)
    ax = np.argmax(r, axis=-1)
    sg = np.take_along_axis(local, ax[..., None], axis=-1)[..., 0] < 0
    return ax * 2 + sg.astype(np.int64)  # 0 +x, 1 -x, 2 +y, 3 -y, 4 +z, 5 -z


def _screen_windows(
    camera: Camera, pose: np.ndarray, centers: np.ndarray, sizes: np.ndarray, headings: np.ndarray
) -> list[tuple[int, int, int, int]]:
    """Pixel windows (r0, r1, c0, c1; columns may exceed W for wrapped frames) that contain each box's
    projection; the whole image when the projection cannot be bounded (a box behind / around the camera)."""
    H, W = camera.height, camera.width
    full = (0, H, 0, W)
    if not len(centers):
        return []
    pts, _, _, _ = face_samples(centers, sizes, headings, 7)
    pc = world_to_camera(pts.reshape(-1, 3), pose)
    u, v, _, ok = camera.project(pc)
    n = len(centers)
    u, v, ok = u.reshape(n, -1), v.reshape(n, -1), ok.reshape(n, -1)
    out: list[tuple[int, int, int, int]] = []
    pad = 2 + int(0.02 * H)
    for k in range(n):
        if not ok[k].any():  # entirely behind the camera
            out.append((0, 0, 0, 0))
            continue
        if not ok[k].all():  # straddles the near plane: bound the part in front (exact for a convex box)
            cc = world_to_camera(box_corners(centers[k:k + 1], sizes[k:k + 1], headings[k:k + 1])[0], pose)
            keep = [cc[i] for i in range(8) if cc[i, 2] > NEAR]
            for i in range(8):
                for j in range(8):
                    if bin(i ^ j).count("1") == 1 and cc[i, 2] > NEAR >= cc[j, 2]:
                        a = (cc[i, 2] - 2 * NEAR) / (cc[i, 2] - cc[j, 2])
                        keep.append(cc[i] + min(a, 1.0) * (cc[j] - cc[i]))
            uu, vv, _, _ = camera.project(np.array(keep))
            c0, c1 = max(0, int(np.floor(uu.min())) - pad), min(W, int(np.ceil(uu.max())) + pad)
            r0, r1 = max(0, int(np.floor(vv.min())) - pad), min(H, int(np.ceil(vv.max())) + pad)
            out.append((r0, r1, c0, c1))
            continue
        uk = u[k]
        if camera.wraps:
            uc = uk[0]
            uk = uc + (uk - uc + W / 2) % W - W / 2
            if uk.max() - uk.min() > W / 2:
                out.append(full)
                continue
            c0, c1 = int(np.floor(uk.min())) - pad, int(np.ceil(uk.max())) + pad
        else:
            c0, c1 = max(0, int(np.floor(uk.min())) - pad), min(W, int(np.ceil(uk.max())) + pad)
        r0, r1 = max(0, int(np.floor(v[k].min())) - pad), min(H, int(np.ceil(v[k].max())) + pad)
        out.append((r0, r1, c0, c1))
    return out


def render(
    camera: Camera,
    pose: np.ndarray,
    centers: np.ndarray,
    sizes: np.ndarray,
    headings: np.ndarray,
    colors: np.ndarray,
    room: tuple[np.ndarray, np.ndarray] | None = None,
    noise: float = 2.0,
    seed: int = 0,
    chunk: int = 8192,
) -> Rendered:
    """Ray-cast one frame (see the module doc)."""
    H, W = camera.height, camera.width
    rr, cc = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    rays = camera.pixel_rays(rr.reshape(-1), cc.reshape(-1))
    R, C = pose[:3, :3], pose[:3, 3]
    dirs = rays @ R.T
    centers = np.asarray(centers, float).reshape(-1, 3)
    sizes = np.asarray(sizes, float).reshape(-1, 3)
    headings = np.asarray(headings, float).reshape(-1)
    colors = np.asarray(colors, float).reshape(-1, 3)
    P = len(dirs)
    t_best = np.full(P, np.inf)
    idx = np.full(P, -1, dtype=np.int64)
    flat_t = t_best.reshape(H, W)
    flat_i = idx.reshape(H, W)
    dirs_img = dirs.reshape(H, W, 3)
    for k, win in enumerate(_screen_windows(camera, pose, centers, sizes, headings)):
        r0, r1, c0, c1 = win
        if r1 <= r0 or c1 <= c0:
            continue
        cols = np.arange(c0, c1) % W
        sub = dirs_img[r0:r1][:, cols].reshape(-1, 3)
        for s in range(0, len(sub), chunk):
            t = ray_box_hits(C, sub[s:s + chunk], centers[k:k + 1], sizes[k:k + 1], headings[k:k + 1])[:, 0]
            rr_, cc_ = np.divmod(np.arange(s, s + len(t)), c1 - c0)
            rr_ += r0
            cc_ = cols[cc_]
            closer = t < flat_t[rr_, cc_]
            flat_t[rr_[closer], cc_[closer]] = t[closer]
            flat_i[rr_[closer], cc_[closer]] = k
    rgb = np.zeros((P, 3))
    hit = idx >= 0
    if hit.any():
        kk = idx[hit]
        pts = C + dirs[hit] * t_best[hit, None]
        Rk = box_axes(headings[kk])
        local = np.einsum("pji,pj->pi", Rk, pts - centers[kk])
        face = _hit_face(local, sizes[kk] / 2)
        rgb[hit] = colors[kk] * _SHADE[face][:, None]
    if room is not None:
        lo, hi = (np.asarray(a, float) for a in room)
        miss = ~hit
        if miss.any():
            t_room = ray_box_hits(C, dirs[miss], ((lo + hi) / 2)[None], (hi - lo)[None], np.zeros(1), inside=True)[:, 0]
            pts = C + dirs[miss] * np.where(np.isfinite(t_room), t_room, 0.0)[:, None]
            face = _hit_face(pts - (lo + hi) / 2, (hi - lo) / 2)
            col = np.where(
                (face == 5)[:, None], ROOM_COLORS["floor"], np.where((face == 4)[:, None], ROOM_COLORS["ceiling"], ROOM_COLORS["wall"])
            )
            rgb[miss] = col
            t_best[miss] = t_room
    if noise > 0:
        rgb += np.random.default_rng(seed).normal(0.0, noise, rgb.shape)
    depth = np.where(np.isfinite(t_best), t_best, 0.0)
    return Rendered(
        rgb=np.clip(np.round(rgb), 0, 255).astype(np.uint8).reshape(H, W, 3),
        depth=depth.reshape(H, W),
        ids=idx.reshape(H, W),
    )


def room_for(n_objects: int) -> tuple[float, float, float]:
    """A 4:3 room with about 1.5 m^2 of floor per object (at least 8 x 6 m), 3 m high."""
    a = max(48.0, 1.5 * n_objects)
    return (round(float(np.sqrt(a * 4 / 3)), 2), round(float(np.sqrt(a * 3 / 4)), 2), 3.0)


def synthetic_scene(
    n_objects: int = 12, seed: int = 0, room: tuple[float, float, float] | None = None
) -> tuple[Scene, list[str], tuple[float, float, float]]:
    """A room with ``n_objects`` non-overlapping painted boxes on the floor (every third rotated).
    Returns the scene (no colours, captions or colour names: those are what the captioner must find),
    the painted colour name of each object, and the room size."""
    room = room or room_for(n_objects)
    rng = np.random.default_rng(seed)
    names = list(PAINTS)
    placed: list[tuple[float, float, float]] = []
    objs: list[dict] = []
    painted: list[str] = []
    tries = 0
    while len(objs) < n_objects and tries < 20000:
        tries += 1
        ln, w = rng.uniform(0.3, 0.9, 2)
        h = rng.uniform(0.3, 1.2)
        r = 0.5 * float(np.hypot(ln, w))
        x = rng.uniform(r + 0.1, room[0] - r - 0.1)
        y = rng.uniform(r + 0.1, room[1] - r - 0.1)
        if any(np.hypot(x - a, y - b) < r + c + 0.15 for a, b, c in placed):
            continue
        placed.append((x, y, r))
        k = len(objs)
        paint = names[k % len(names)] if k < len(names) else names[int(rng.integers(len(names)))]
        o = {"id": k + 1, "label": LABELS[k % len(LABELS)], "center": [x, y, h / 2], "size": [ln, w, h]}
        if k % 3 == 1:
            o["heading"] = float(rng.uniform(-np.pi, np.pi))
        objs.append(o)
        painted.append(paint)
    if len(objs) < n_objects:
        raise ValueError(f"cannot place {n_objects} objects in a {room[0]}x{room[1]} m room")
    return make_scene(f"synthetic_{seed}", objs), painted, room


def room_bounds(room: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(3), np.array(room, float)


def orbit_poses(
    scene: Scene, n_frames: int, room: tuple[float, float, float], seed: int = 0, model: str = "pinhole"
) -> np.ndarray:
    """Camera-to-world poses: cameras at 1.2-1.8 m inside the room; pinhole cameras look at a random
    object (with a small random offset), equirectangular ones look horizontally in a random direction."""
    rng = np.random.default_rng(seed + 1000)
    poses = []
    for _ in range(n_frames):
        for _try in range(100):
            eye = np.array([rng.uniform(0.4, room[0] - 0.4), rng.uniform(0.4, room[1] - 0.4), rng.uniform(1.2, 1.8)])
            lo, hi = scene.aabb_min - 0.2, scene.aabb_max + 0.2
            if not ((eye >= lo) & (eye <= hi)).all(axis=1).any():
                break
        if model == "pinhole" and scene.n:
            k = int(rng.integers(scene.n))
            target = scene.obb_center[k] + rng.normal(0, 0.3, 3)
        else:
            a = rng.uniform(-np.pi, np.pi)
            target = eye + np.array([np.cos(a), np.sin(a), 0.0])
        poses.append(look_at(eye, target))
    return np.stack(poses)


def pinhole_camera(width: int = 320, height: int = 240, fov_deg: float = 70.0) -> Camera:
    f = width / 2 / np.tan(np.radians(fov_deg) / 2)
    return Camera("pinhole", width, height, np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]]))


def write_frames(
    root: str | Path,
    scene: Scene,
    colors: np.ndarray,
    camera: Camera,
    poses: np.ndarray,
    room: tuple[np.ndarray, np.ndarray] | None = None,
    depth: bool = True,
    camera_json: bool = True,
    jpeg_quality: int = 92,
    noise: float = 2.0,
    geometry: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> list[Rendered]:
    """Render and write a frames folder in the ScanNet export layout (see ``frames.py``).
    ``geometry`` = (centres, sizes, headings, colours) renders other boxes than the scene's (e.g. a
    two-colour object made of two boxes inside one scene box)."""
    try:
        from PIL import Image
    except ImportError as e:
        raise missing_extra("images", "writing synthetic frames", e) from None
    root = Path(root)
    for sub in ("color", "pose", "intrinsic") + (("depth",) if depth else ()):
        (root / sub).mkdir(parents=True, exist_ok=True)
    if camera.model == "pinhole":
        assert camera.K is not None
        K4 = np.eye(4)
        K4[:3, :3] = camera.K
        np.savetxt(root / "intrinsic" / "intrinsic_color.txt", K4, fmt="%.6f")
        np.savetxt(root / "intrinsic" / "intrinsic_depth.txt", K4, fmt="%.6f")
    if camera_json:
        (root / "camera.json").write_text(json.dumps({"model": camera.model, "depth_scale": 1000}), encoding="utf-8")
    out = []
    for i, T in enumerate(poses):
        geo = geometry or (scene.obb_center, scene.obb_size, scene.obb_heading, colors)
        r = render(camera, T, *geo, room=room, noise=noise, seed=i)
        Image.fromarray(r.rgb).save(root / "color" / f"{i}.jpg", quality=jpeg_quality)
        if depth:
            mm = np.clip(np.round(r.depth * 1000.0), 0, 65535).astype(np.uint16)
            Image.fromarray(mm).save(root / "depth" / f"{i}.png")
        np.savetxt(root / "pose" / f"{i}.txt", T, fmt="%.8f")
        out.append(r)
    return out
