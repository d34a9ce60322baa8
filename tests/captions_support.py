"""Shared helpers for the captions tests: synthetic frames folders with exact ground truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sort3d.captions.camera import Camera, look_at
from sort3d.captions.synthetic import (
    PAINTS,
    orbit_poses,
    pinhole_camera,
    room_bounds,
    synthetic_scene,
    write_frames,
)
from sort3d.scene.model import Scene, make_scene


def painted_frames(root: Path, n_objects: int = 12, n_frames: int = 12, model: str = "pinhole", seed: int = 0,
                   depth: bool = True):
    scene, painted, room = synthetic_scene(n_objects, seed)
    cam = pinhole_camera(160, 120) if model == "pinhole" else Camera("equirectangular", 320, 160)
    poses = orbit_poses(scene, n_frames, room, seed=seed, model=model)
    colors = np.array([PAINTS[p] for p in painted], float)
    rendered = write_frames(root, scene, colors, cam, poses, room=room_bounds(room), depth=depth)
    return scene, painted, colors, cam, poses, rendered


def occlusion_scene() -> tuple[Scene, np.ndarray]:
    """A red box (id 1) hidden behind a blue panel (id 2) from camera 0; visible from cameras 1 and 2."""
    scene = make_scene("occl", [
        {"id": 1, "label": "box", "center": [4.0, 3.0, 0.5], "size": [1.0, 1.0, 1.0]},
        {"id": 2, "label": "panel", "center": [2.5, 3.0, 1.0], "size": [0.1, 3.0, 2.0]},
    ])
    colors = np.array([PAINTS["red"], PAINTS["blue"]], float)
    return scene, colors


def occlusion_poses() -> np.ndarray:
    return np.stack([
        look_at([1.0, 3.0, 1.0], [4.0, 3.0, 0.5]),  # behind the panel
        look_at([4.0, 0.8, 1.2], [4.0, 3.0, 0.5]),  # side view, 2.2 m
        look_at([7.2, 3.0, 1.2], [4.0, 3.0, 0.5]),  # far side, 3.2 m
    ])
