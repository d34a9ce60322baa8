"""Object attributes from images: best views, crops, CLIP view scoring, VLM and offline captions.

See ``docs/captions.md``. Heavy dependencies (Pillow, torch / open_clip) are imported lazily.
"""
