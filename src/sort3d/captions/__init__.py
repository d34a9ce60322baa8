"""Object attributes from images: best views, crops, CLIP view scoring, VLM and offline captions.

``load_frames(dir)`` reads a frames folder (ScanNet export layout, pinhole or equirectangular);
``caption_scene(scene, frames, ids, vlm=..., clip=...)`` returns the scene with ``caption`` and
``color_names`` filled in; ``LazyCaptioner(frames, vlm=..., clip=...)`` captions objects on demand
(``ensure(scene, ids)``, ``prepare(scene, utterance)``; ``sort3d.engine.ground(..., captioner=...)``);
``CaptionerConfig`` holds the frames folder and backend settings of the CLI, the service and the ROS node.
See ``docs/captions.md``. Heavy dependencies (Pillow, torch / open_clip) are imported lazily.
"""

from .config import CaptionerConfig
from .errors import CaptionError
from .frames import FrameSet, load_frames
from .pipeline import (
    CaptionOptions,
    LazyCaptioner,
    LazyReport,
    ObjectCaption,
    apply_captions,
    caption_objects,
    caption_scene,
)

__all__ = [
    "CaptionError",
    "CaptionerConfig",
    "CaptionOptions",
    "FrameSet",
    "LazyCaptioner",
    "LazyReport",
    "ObjectCaption",
    "apply_captions",
    "caption_objects",
    "caption_scene",
    "load_frames",
]
