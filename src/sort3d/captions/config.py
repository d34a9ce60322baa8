"""The captioner settings shared by ``sort3d caption``, ``sort3d serve`` and ``sort3d ros``.

``CaptionerConfig`` holds the frames folder and the backend options (offline captioner by default;
CLIP model + local weights; VLM base URL + model). ``build_backends()`` makes the CLIP scorer and the
VLM client (``(vlm, clip)``, each None when not configured); ``lazy(frames_dir)`` makes a
``LazyCaptioner`` over a frames folder. Settings round-trip through ``to_dict`` / ``from_dict`` (the
service hands them to its worker processes as JSON). The API key is never stored here: only the name
of the environment variable that holds it.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .camera import MODELS
from .errors import CaptionError
from .frames import load_frames


@dataclass
class CaptionerConfig:
    frames: str | None = None  # a frames folder (ROS node) or a folder of per-scene folders (service)
    camera: str | None = None  # pinhole | equirectangular (default: camera.json, else pinhole)
    depth_scale: float | None = None
    stride: int = 1
    k: int = 3
    frame_cache: int = 16  # decoded frames kept in memory (lazy mode: later requests skip the reads)
    clip_model: str | None = None
    clip_weights: str | None = None
    vlm_base_url: str | None = None
    vlm_model: str | None = None
    vlm_api_key_env: str = "OPENAI_API_KEY"
    vlm_concurrency: int = 4
    vlm_batch_size: int = 16
    vlm_timeout: float = 60.0
    vlm_cache: str | None = None

    def __post_init__(self) -> None:
        if (self.vlm_base_url is None) != (self.vlm_model is None):
            raise CaptionError("--vlm-base-url and --vlm-model go together")
        if (self.clip_model is None) != (self.clip_weights is None):
            raise CaptionError("--clip-model and --clip-weights go together (weights are never downloaded)")
        if self.camera is not None and self.camera not in MODELS:
            raise CaptionError(f"unknown camera model {self.camera!r}; choose one of {', '.join(MODELS)}")
        if self.stride < 1 or self.k < 1 or self.frame_cache < 1:
            raise CaptionError("--stride, --k and --frame-cache must be >= 1")

    @property
    def backend(self) -> str:
        return "vlm" if self.vlm_model else "offline"

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CaptionerConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise CaptionError(f"unknown captioner setting(s) {unknown}")
        return cls(**d)

    def api_key(self) -> str | None:
        return os.environ.get(self.vlm_api_key_env) or None

    def build_backends(self) -> tuple[Any, Any]:
        """(VLM client or None, CLIP scorer or None); CaptionError for bad settings or a missing extra."""
        clip = None
        if self.clip_model is not None:
            from .clip import ClipScorer

            clip = ClipScorer(self.clip_model, self.clip_weights)
        vlm = None
        if self.vlm_base_url is not None and self.vlm_model is not None:
            from .vlm import VLMCaptioner, VLMConfig

            vlm = VLMCaptioner(VLMConfig(
                base_url=self.vlm_base_url, model=self.vlm_model, api_key=self.api_key(),
                concurrency=self.vlm_concurrency, batch_size=self.vlm_batch_size, timeout=self.vlm_timeout,
                cache_path=self.vlm_cache,
            ))
        return vlm, clip

    def lazy(self, frames_dir: str | Path | None = None, backends: tuple[Any, Any] | None = None) -> Any:
        """A ``LazyCaptioner`` over ``frames_dir`` (default: ``frames``); ``backends`` reuses a
        ``build_backends()`` pair (one CLIP model for many scenes)."""
        from .pipeline import CaptionOptions, LazyCaptioner

        where = frames_dir if frames_dir is not None else self.frames
        if where is None:
            raise CaptionError("no frames folder given (--frames DIR)")
        fs = dataclasses.replace(load_frames(where, camera=self.camera, depth_scale=self.depth_scale, stride=self.stride),
                                 cache_size=self.frame_cache)
        vlm, clip = backends if backends is not None else self.build_backends()
        return LazyCaptioner(fs, vlm=vlm, clip=clip, options=CaptionOptions(k=self.k, overwrite=False))


__all__ = ["CaptionerConfig"]
