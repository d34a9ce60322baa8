"""Camera models: pinhole (ScanNet intrinsics) and 360-degree equirectangular.

Camera frame (both models): OpenCV axes, x right, y down, z forward; poses are camera-to-world 4x4
matrices. Pixel convention: pixel ``(row, col)`` covers ``[col, col + 1) x [row, row + 1)``.

- **Pinhole**: ``u = fx x / z + cx`` with OpenCV's integer pixel centres (ScanNet intrinsics).
  ``Camera.project`` returns edge coordinates (OpenCV ``u + 0.5``) so that for both models the pixel
  index is ``floor(u)``. Depth images store the z depth.
- **Equirectangular**: longitude ``atan2(x, z)`` (0 = image centre column, positive to the right),
  latitude ``atan2(-y, hypot(x, z))`` (positive up); ``u = (lon / 2 pi + 0.5) W``,
  ``v = (0.5 - lat / pi) H``. Depth images store the range (distance along
  the ray). Columns wrap around.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MODELS = ("pinhole", "equirectangular")
NEAR = 0.05  # metres: points closer than this to the camera plane / centre are not projected


@dataclass(frozen=True)
class Camera:
    """A camera model and its image size. ``K`` is the 3x3 intrinsic matrix (pinhole only)."""

    model: str
    width: int
    height: int
    K: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"unknown camera model {self.model!r}; choose one of {', '.join(MODELS)}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera image size must be positive, got {self.width}x{self.height}")
        if self.model == "pinhole":
            if self.K is None:
                raise ValueError("a pinhole camera needs a 3x3 intrinsic matrix")
            K = np.asarray(self.K, dtype=float)
            if K.shape != (3, 3) or K[0, 0] <= 0 or K[1, 1] <= 0:
                raise ValueError(f"bad intrinsic matrix (need 3x3 with fx, fy > 0): {K.tolist()}")

    @property
    def wraps(self) -> bool:
        return self.model == "equirectangular"

    def scaled(self, width: int, height: int, K: np.ndarray | None = None) -> Camera:
        """The same camera at another resolution (the depth image); ``K`` overrides the scaled matrix."""
        if self.model == "equirectangular":
            return Camera("equirectangular", width, height)
        if K is None:
            assert self.K is not None
            s = np.diag([width / self.width, height / self.height, 1.0])
            K = s @ np.asarray(self.K, float)
        return Camera("pinhole", width, height, np.asarray(K, float))

    # ------------------------------------------------------------------ projection
    def project(self, pc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Camera-frame points (..., 3) -> (u, v, depth, ok). ``depth`` is what a depth image of this
        model stores (z for pinhole, range for equirectangular); ``ok`` is False behind the camera."""
        x, y, z = pc[..., 0], pc[..., 1], pc[..., 2]
        if self.model == "pinhole":
            assert self.K is not None
            ok = z > NEAR
            zs = np.where(ok, z, 1.0)
            K = self.K
            u = K[0, 0] * x / zs + K[0, 1] * y / zs + K[0, 2] + 0.5
            v = K[1, 1] * y / zs + K[1, 2] + 0.5
            return u, v, z, ok
        r = np.sqrt(x * x + y * y + z * z)
        lon = np.arctan2(x, z)
        lat = np.arctan2(-y, np.hypot(x, z))
        u = (lon / (2 * np.pi) + 0.5) * self.width
        v = (0.5 - lat / np.pi) * self.height
        return u, v, r, r > NEAR

    def pixel_rays(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Camera-frame rays through pixel centres. Pinhole: z = 1 (so ``ray * z_depth`` is the point);
        equirectangular: unit length (so ``ray * range`` is the point)."""
        rows = np.asarray(rows, float)
        cols = np.asarray(cols, float)
        if self.model == "pinhole":
            assert self.K is not None
            K = self.K
            y = (rows - K[1, 2]) / K[1, 1]
            x = (cols - K[0, 2] - K[0, 1] * y) / K[0, 0]
            return np.stack([x, y, np.ones_like(x)], axis=-1)
        lon = ((cols + 0.5) / self.width - 0.5) * 2 * np.pi
        lat = (0.5 - (rows + 0.5) / self.height) * np.pi
        c = np.cos(lat)
        return np.stack([c * np.sin(lon), -np.sin(lat), c * np.cos(lon)], axis=-1)

    def to_dict(self) -> dict:
        d: dict = {"model": self.model, "width": self.width, "height": self.height}
        if self.K is not None:
            d["K"] = np.asarray(self.K).round(6).tolist()
        return d


def world_to_camera(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """World points (..., 3) into the frame of a camera with camera-to-world ``pose`` (4x4)."""
    R = pose[:3, :3]
    t = pose[:3, 3]
    return (np.asarray(points, float) - t) @ R


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera-to-world pose of an OpenCV camera at ``eye`` looking at ``target`` (z up world)."""
    eye = np.asarray(eye, float)
    f = np.asarray(target, float) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(up, float))
    if np.linalg.norm(r) < 1e-9:
        r = np.cross(f, np.array([0.0, 1.0, 0.0]))
    r /= np.linalg.norm(r)
    d = np.cross(f, r)  # image "down"
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = r, d, f, eye
    return T
