"""Object attributes from images: best views, crops, CLIP view scoring, VLM and offline captions.

``load_frames(dir)`` reads a frames folder (ScanNet export layout, pinhole or equirectangular);
``caption_scene(scene, frames, ids, vlm=..., clip=...)`` returns the scene with ``caption`` and
``color_names`` filled in; ``LazyCaptioner(frames, vlm=..., clip=...)`` captions objects on demand
(``ensure(scene, ids)``, ``prepare(scene, utterance)``; ``sort3d.engine.ground(..., captioner=...)``).
See ``docs/captions.md``. Heavy dependencies (Pillow, torch / open_clip) are imported lazily.
"""

from .errors import CaptionError
from .frames import FrameSet, load_frames
from .pipeline import (
    CaptionOptions,
    LazyCaptioner,
    ObjectCaption,
    apply_captions,
    caption_objects,
    caption_scene,
)

__all__ = [
    "CaptionError",
    "CaptionOptions",
    "FrameSet",
    "LazyCaptioner",
    "ObjectCaption",
    "apply_captions",
    "caption_objects",
    "caption_scene",
    "load_frames",
]
