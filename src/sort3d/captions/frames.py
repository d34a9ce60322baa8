"""Posed frames on disk: the ScanNet export layout, pinhole or 360-degree equirectangular.

Layout of a frames folder::

    color/<i>.jpg               RGB frames (.jpg, .jpeg or .png), <i> an integer
    depth/<i>.png               optional, single-channel uint16, millimetres by default
    pose/<i>.txt                4x4 camera-to-world matrix (OpenCV camera axes), one per colour frame
    intrinsic/intrinsic_color.txt   pinhole only: 4x4 (ScanNet) or 3x3 intrinsic matrix
    intrinsic/intrinsic_depth.txt   pinhole with depth of another resolution
    camera.json                 optional: {"model": "pinhole" | "equirectangular", "depth_scale": 1000}

The camera model comes from the ``camera`` argument (the ``--camera`` flag), else ``camera.json``,
else pinhole. Every file is validated on load (headers of every image, every pose); a problem raises
``CaptionError`` naming the file. ScanNet marks frames without tracking with a non-finite pose: such
frames are skipped and listed in ``FrameSet.skipped``.
"""

from __future__ import annotations

import json
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .camera import MODELS, Camera
from .errors import CaptionError, missing_extra

COLOR_EXTS = (".jpg", ".jpeg", ".png")
DEPTH_MODES = ("I;16", "I;16L", "I;16B", "I")


def _pil() -> Any:
    try:
        from PIL import Image
    except ImportError as e:
        raise missing_extra("images", "reading frames", e) from None
    return Image


def read_matrix(path: Path, shape_ok: tuple[tuple[int, int], ...] = ((4, 4),), what: str = "matrix") -> np.ndarray:
    """A whitespace-separated numeric matrix; CaptionError naming the file when it is not one."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CaptionError(f"{path}: missing ({what})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise CaptionError(f"{path}: cannot read ({type(e).__name__})") from None
    rows = [ln.split() for ln in text.strip().splitlines() if ln.strip()]
    try:
        vals = [[float(x) for x in r] for r in rows]
    except ValueError:
        raise CaptionError(f"{path}: {what} must contain numbers only") from None
    widths = {len(r) for r in vals}
    if len(widths) != 1 or (len(vals), widths.pop()) not in shape_ok:
        want = " or ".join(f"{a}x{b}" for a, b in shape_ok)
        raise CaptionError(f"{path}: {what} must be a {want} matrix, got {len(vals)} rows of {[len(r) for r in vals]} values")
    return np.array(vals, dtype=float)


def _check_pose(T: np.ndarray, path: Path) -> bool:
    """True for a usable pose, False for a ScanNet "no tracking" pose (non-finite); CaptionError otherwise."""
    if not np.isfinite(T).all():
        return False
    if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-6):
        raise CaptionError(f"{path}: the last row of a 4x4 pose must be 0 0 0 1, got {T[3].tolist()}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-3) or np.linalg.det(R) < 0:
        raise CaptionError(f"{path}: the rotation part of the pose is not a rotation (orthonormal, det +1)")
    return True


def _intrinsic(path: Path) -> np.ndarray:
    M = read_matrix(path, ((4, 4), (3, 3)), "intrinsic matrix")
    K = M[:3, :3]
    if not np.isfinite(K).all():
        raise CaptionError(f"{path}: intrinsic matrix has non-finite values")
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]):
        raise CaptionError(f"{path}: not an intrinsic matrix (need fx, fy > 0 and last row 0 0 1)")
    return K


class _LRU:
    def __init__(self, size: int):
        self.size = size
        self.data: OrderedDict[Any, Any] = OrderedDict()
        self.lock = threading.Lock()

    def get(self, key: Any, make: Any) -> Any:
        with self.lock:
            if key in self.data:
                self.data.move_to_end(key)
                return self.data[key]
        v = make()
        with self.lock:
            self.data[key] = v
            while len(self.data) > self.size:
                self.data.popitem(last=False)
        return v


@dataclass
class FrameSet:
    """Posed frames (validated). Images are read on demand and kept in a small LRU cache."""

    root: Path
    camera: Camera
    depth_camera: Camera | None
    frame_ids: list[int]
    poses: np.ndarray  # (F, 4, 4) camera-to-world
    color_paths: list[Path]
    depth_paths: list[Path | None]
    depth_scale: float = 1000.0
    skipped: list[str] = field(default_factory=list)
    cache_size: int = 16

    def __post_init__(self) -> None:
        self._colors = _LRU(self.cache_size)
        self._depths = _LRU(self.cache_size)

    def __len__(self) -> int:
        return len(self.frame_ids)

    @property
    def has_depth(self) -> np.ndarray:
        return np.array([p is not None for p in self.depth_paths], dtype=bool)

    def color(self, f: int) -> np.ndarray:
        """(H, W, 3) uint8 RGB of frame row ``f``."""
        return self._colors.get(f, lambda: self._read_color(f))

    def depth(self, f: int) -> np.ndarray | None:
        """(Hd, Wd) float32 metres of frame row ``f`` (0 = no measurement), None without a depth file."""
        if self.depth_paths[f] is None:
            return None
        return self._depths.get(f, lambda: self._read_depth(f))

    def _read_color(self, f: int) -> np.ndarray:
        path = self.color_paths[f]
        Image = _pil()
        try:
            with Image.open(path) as im:
                arr = np.asarray(im.convert("RGB"))
        except (OSError, ValueError) as e:
            raise CaptionError(f"{path}: not a readable image ({e})") from None
        if arr.shape[:2] != (self.camera.height, self.camera.width):
            raise CaptionError(
                f"{path}: image is {arr.shape[1]}x{arr.shape[0]}, expected {self.camera.width}x{self.camera.height} "
                "like the other colour frames"
            )
        return arr

    def _read_depth(self, f: int) -> np.ndarray:
        path = self.depth_paths[f]
        assert path is not None and self.depth_camera is not None
        Image = _pil()
        try:
            with Image.open(path) as im:
                mode = im.mode
                if mode not in DEPTH_MODES:
                    raise CaptionError(f"{path}: depth must be a single-channel 16-bit PNG, got mode {mode}")
                arr = np.asarray(im)
        except (OSError, ValueError) as e:
            if isinstance(e, CaptionError):
                raise
            raise CaptionError(f"{path}: not a readable depth image ({e})") from None
        if arr.ndim != 2 or arr.shape != (self.depth_camera.height, self.depth_camera.width):
            raise CaptionError(
                f"{path}: depth image is {arr.shape[::-1]}, expected {self.depth_camera.width}x{self.depth_camera.height}"
            )
        if arr.dtype.kind == "i" and (arr.min() < 0 or arr.max() > 65535):
            raise CaptionError(f"{path}: depth values must be in 0..65535 (uint16)")
        return arr.astype(np.float32) / np.float32(self.depth_scale)


def _frame_number(p: Path) -> int:
    try:
        return int(p.stem)
    except ValueError:
        raise CaptionError(f"{p}: frame files must be named <integer>{p.suffix} (ScanNet export layout)") from None


def _camera_json(root: Path) -> dict[str, Any]:
    p = root / "camera.json"
    if not p.exists():
        return {}
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise CaptionError(f"{p}: cannot read ({type(e).__name__})") from None
    except json.JSONDecodeError as e:
        raise CaptionError(f"{p}: not valid JSON ({e.msg} at line {e.lineno})") from None
    if not isinstance(d, dict):
        raise CaptionError(f"{p}: must be a JSON object like {{\"model\": \"pinhole\"}}")
    unknown = set(d) - {"model", "depth_scale"}
    if unknown:
        raise CaptionError(f"{p}: unknown field(s) {sorted(unknown)}; allowed: model, depth_scale")
    if "model" in d and d["model"] not in MODELS:
        raise CaptionError(f"{p}: model must be one of {', '.join(MODELS)}, got {d['model']!r}")
    if "depth_scale" in d:
        s = d["depth_scale"]
        if isinstance(s, bool) or not isinstance(s, int | float) or not math.isfinite(s) or s <= 0:
            raise CaptionError(f"{p}: depth_scale must be a positive number (depth units per metre), got {s!r}")
    return d


def load_frames(
    root: str | Path,
    camera: str | None = None,
    depth_scale: float | None = None,
    stride: int = 1,
    max_frames: int | None = None,
) -> FrameSet:
    """Validate and index a frames folder (see the module doc). ``camera`` overrides camera.json."""
    root = Path(root)
    if not root.is_dir():
        raise CaptionError(f"{root}: frames folder does not exist or is not a folder")
    if stride < 1:
        raise CaptionError(f"stride must be >= 1, got {stride}")
    cfg = _camera_json(root)
    model = camera or cfg.get("model", "pinhole")
    if model not in MODELS:
        raise CaptionError(f"unknown camera model {model!r}; choose one of {', '.join(MODELS)}")
    scale = float(depth_scale if depth_scale is not None else cfg.get("depth_scale", 1000.0))
    if not scale > 0:
        raise CaptionError(f"depth scale must be positive, got {scale}")
    cdir = root / "color"
    if not cdir.is_dir():
        raise CaptionError(f"{cdir}: missing (colour frames color/<i>.jpg)")
    files = [p for p in cdir.iterdir() if p.suffix.lower() in COLOR_EXTS]
    if not files:
        raise CaptionError(f"{cdir}: no colour frames (.jpg / .png)")
    numbered = sorted(((_frame_number(p), p) for p in files), key=lambda t: t[0])
    seen: dict[int, Path] = {}
    for i, p in numbered:
        if i in seen:
            raise CaptionError(f"{p}: frame {i} appears twice (also {seen[i].name})")
        seen[i] = p
    numbered = numbered[::stride]
    if max_frames is not None:
        numbered = numbered[: max(0, int(max_frames))]
    Image = _pil()
    ddir = root / "depth"
    has_depth_dir = ddir.is_dir()
    ids: list[int] = []
    poses: list[np.ndarray] = []
    cpaths: list[Path] = []
    dpaths: list[Path | None] = []
    skipped: list[str] = []
    size: tuple[int, int] | None = None
    dsize: tuple[int, int] | None = None
    for i, p in numbered:
        ppath = root / "pose" / f"{i}.txt"
        T = read_matrix(ppath, ((4, 4),), "pose")
        if not _check_pose(T, ppath):
            skipped.append(f"{ppath.name}: non-finite pose (no tracking), frame skipped")
            continue
        try:
            with Image.open(p) as im:
                s = im.size
        except (OSError, ValueError) as e:
            raise CaptionError(f"{p}: not a readable image ({e})") from None
        if size is None:
            size = s
        elif s != size:
            raise CaptionError(f"{p}: image is {s[0]}x{s[1]}, the first frame is {size[0]}x{size[1]}")
        dp: Path | None = ddir / f"{i}.png" if has_depth_dir else None
        if dp is not None and not dp.exists():
            dp = None
        if dp is not None:
            try:
                with Image.open(dp) as im:
                    ds, mode = im.size, im.mode
            except (OSError, ValueError) as e:
                raise CaptionError(f"{dp}: not a readable depth image ({e})") from None
            if mode not in DEPTH_MODES:
                raise CaptionError(f"{dp}: depth must be a single-channel 16-bit PNG (uint16 millimetres), got mode {mode}")
            if dsize is None:
                dsize = ds
            elif ds != dsize:
                raise CaptionError(f"{dp}: depth image is {ds[0]}x{ds[1]}, the first is {dsize[0]}x{dsize[1]}")
        ids.append(i)
        poses.append(T)
        cpaths.append(p)
        dpaths.append(dp)
    if not ids:
        raise CaptionError(f"{root}: no usable frames (every pose is non-finite)")
    assert size is not None
    W, H = size
    if model == "pinhole":
        K = _intrinsic(root / "intrinsic" / "intrinsic_color.txt")
        cam = Camera("pinhole", W, H, K)
    else:
        cam = Camera("equirectangular", W, H)
    dcam: Camera | None = None
    if dsize is not None:
        if model == "pinhole":
            kd = root / "intrinsic" / "intrinsic_depth.txt"
            if kd.exists():
                dcam = Camera("pinhole", dsize[0], dsize[1], _intrinsic(kd))
            elif dsize == size:
                dcam = cam
            else:
                raise CaptionError(
                    f"{kd}: missing, and the depth images ({dsize[0]}x{dsize[1]}) differ in size from the colour "
                    f"images ({W}x{H})"
                )
        else:
            dcam = cam.scaled(dsize[0], dsize[1])
    return FrameSet(root, cam, dcam, ids, np.stack(poses), cpaths, dpaths, scale, skipped)
