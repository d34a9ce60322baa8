"""CLIP view scoring with open_clip (extra ``clip``): similarity of a crop to its object's label.

``ClipScorer(model, weights)`` builds the open_clip architecture ``model`` with no pretrained weights
and loads ``weights`` (a local .pt / .bin / .safetensors state dict, or .npz for big_vision SigLIP)
with ``open_clip.load_checkpoint``: nothing is ever downloaded (``hf-hub:`` names are refused, and
the Hugging Face hub is set offline while the model is built). ``weights=None`` is only accepted
with ``allow_random=True`` (a randomly initialised model, for tests).

Similarity = cos(image, text) x exp(logit_scale) (+ logit_bias when the model has one), as SORT3D
computes it; the text is ``"a photo of a <label>"``.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CaptionError, missing_extra


def _import() -> tuple[Any, Any]:
    try:
        import open_clip
        import torch
    except ImportError as e:
        raise missing_extra("clip", "CLIP view scoring", e) from None
    return open_clip, torch


class ClipScorer:
    """Crop-to-label similarities (see the module doc). Thread-safe; text features are cached."""

    def __init__(
        self,
        model: str,
        weights: str | Path | None = None,
        *,
        device: str = "cpu",
        allow_random: bool = False,
        batch_size: int = 16,
        threads: int | None = None,
    ):
        if not isinstance(model, str) or not model.strip():
            raise CaptionError("CLIP model name is empty (e.g. ViT-H-14-378-quickgelu for DFN5B)")
        if model.startswith(("hf-hub:", "local-dir:")):
            raise CaptionError(
                f"CLIP model {model!r}: give an architecture name and --clip-weights PATH; hub / directory schemas are not used"
            )
        if weights is None and not allow_random:
            raise CaptionError("CLIP needs local weights (--clip-weights PATH); nothing is downloaded")
        if weights is not None and not Path(weights).is_file():
            raise CaptionError(f"{weights}: CLIP weights file does not exist")
        open_clip, torch = _import()
        if model not in open_clip.list_models():
            raise CaptionError(f"unknown open_clip architecture {model!r} (see open_clip.list_models())")
        if threads:
            torch.set_num_threads(int(threads))
        old = os.environ.get("HF_HUB_OFFLINE")
        os.environ["HF_HUB_OFFLINE"] = "1"
        try:
            net, _, preprocess = open_clip.create_model_and_transforms(model, pretrained=None, device=device)
            if weights is not None:
                try:
                    open_clip.load_checkpoint(net, str(weights), strict=True)
                except Exception as e:  # wrong architecture, corrupt file, ...
                    raise CaptionError(f"{weights}: cannot load as {model} weights ({type(e).__name__}: {e})") from None
            tokenizer = open_clip.get_tokenizer(model)
        finally:
            if old is None:
                os.environ.pop("HF_HUB_OFFLINE", None)
            else:
                os.environ["HF_HUB_OFFLINE"] = old
        net.eval()
        self.model_name = model
        self.weights = None if weights is None else str(weights)
        self.device = device
        self.batch_size = max(1, int(batch_size))
        self._torch = torch
        self._net = net
        self._pre = preprocess
        self._tok = tokenizer
        self._text: dict[str, Any] = {}
        self._lock = threading.Lock()
        scale = getattr(net, "logit_scale", None)
        bias = getattr(net, "logit_bias", None)
        self._scale = float(scale.exp().item()) if scale is not None else 1.0
        self._bias = float(bias.item()) if bias is not None else 0.0

    def _text_feature(self, label: str) -> Any:
        if label not in self._text:
            torch = self._torch
            with torch.no_grad():
                t = self._net.encode_text(self._tok([f"a photo of a {label}"]).to(self.device))
                self._text[label] = t / t.norm(dim=-1, keepdim=True)
        return self._text[label]

    def image_features(self, crops: list[np.ndarray]) -> Any:
        """L2-normalised image features (n, d) of RGB uint8 crops."""
        from PIL import Image

        torch = self._torch
        feats = []
        with torch.no_grad():
            for s in range(0, len(crops), self.batch_size):
                batch = torch.stack([self._pre(Image.fromarray(c)) for c in crops[s:s + self.batch_size]]).to(self.device)
                f = self._net.encode_image(batch)
                feats.append(f / f.norm(dim=-1, keepdim=True))
        return torch.cat(feats) if feats else torch.zeros((0, 1))

    def similarity(self, crops: list[np.ndarray], label: str) -> np.ndarray:
        """(len(crops),) similarities of the crops to ``label``."""
        bad = [i for i, c in enumerate(crops) if c.ndim != 3 or c.shape[0] < 1 or c.shape[1] < 1]
        if bad:
            raise CaptionError(f"empty crop(s) at {bad} given to CLIP")
        if not crops:
            return np.zeros(0)
        with self._lock:
            img = self.image_features(crops)
            txt = self._text_feature(label)
            sims = (img @ txt.T)[:, 0].float().cpu().numpy()
        return sims * self._scale + self._bias

    def describe(self) -> dict[str, Any]:
        return {"model": self.model_name, "weights": self.weights, "random_init": self.weights is None}
