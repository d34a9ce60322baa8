"""Lazy captions for the service's stored scenes (``sort3d serve --frames DIR``).

Scene ``X``'s posed frames are the folder ``DIR/X`` (the layout of ``docs/captions.md``; a folder that
appears after start-up is picked up by the next request). Each scene gets one
``sort3d.captions.LazyCaptioner``, made on its first request; the CLIP model and the VLM client are
built once and shared by every scene. Captions live in this worker's memory (the VLM's sqlite cache,
``--vlm-cache``, is shared by workers and restarts).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from ..captions.config import CaptionerConfig
from ..captions.errors import CaptionError


class SceneCaptioners:
    """One lazy captioner per scene id whose frames folder exists under ``config.frames``."""

    def __init__(self, config: CaptionerConfig) -> None:
        if config.frames is None:
            raise CaptionError("the service's captioner needs a frames folder (--frames DIR)")
        root = Path(config.frames)
        if not root.is_dir():
            raise CaptionError(f"--frames {root}: not a folder")
        self.config = config
        self.root = root
        self.backends = config.build_backends()  # a bad CLIP weights file fails at start-up
        self._lazy: dict[str, Any] = {}
        self._lock = threading.Lock()

    def folder(self, scene_id: str) -> Path | None:
        p = self.root / scene_id
        return p if p.is_dir() else None

    def has_frames(self, scene_id: str) -> bool:
        return scene_id in self._lazy or self.folder(scene_id) is not None

    def get(self, scene_id: str) -> Any:
        """The scene's ``LazyCaptioner``, None when it has no frames folder; CaptionError when the folder
        does not validate (the message names the file)."""
        with self._lock:
            lazy = self._lazy.get(scene_id)
        if lazy is not None:
            return lazy
        where = self.folder(scene_id)
        if where is None:
            return None
        made = self.config.lazy(where, self.backends)  # validates the folder (outside the lock: other scenes go on)
        with self._lock:
            return self._lazy.setdefault(scene_id, made)

    def report(self, scene_id: str) -> dict[str, Any]:
        """``GET /scenes/{scene_id}/captions``: the frames and the captions made so far in this worker."""
        out: dict[str, Any] = {"scene_id": scene_id, "frames": self.folder(scene_id) is not None,
                               "backend": self.config.backend, "captioned": []}
        try:
            lazy = self.get(scene_id)
        except CaptionError as e:
            out["error"] = str(e)
            return out
        if lazy is None:
            return out
        out.update({"n_frames": len(lazy.frames), "camera": lazy.frames.camera.model,
                    "skipped_frames": list(lazy.frames.skipped)})
        out["captioned"] = sorted(
            ({"id": r.id, "label": r.label, "caption": r.caption, "color_names": r.color_names, "backend": r.backend}
             for r in lazy.known(scene_id)), key=lambda d: d["id"])
        return out


__all__ = ["SceneCaptioners"]
