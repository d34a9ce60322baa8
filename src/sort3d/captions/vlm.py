"""VLM captions through any OpenAI-compatible chat endpoint (vLLM, llama.cpp, Ollama, OpenAI).

One request per object: the best view's crop (JPEG, base64 data URL image part) and SORT3D's template
("describe the <label> ... colour, material, shape ... formatted as 'The <label> is <color>,
<material>, <shape>.'"). Requests go out in batches of ``batch_size`` through ``concurrency`` worker
threads; the stdlib HTTP client is used (no extra dependency). Captions are cached in sqlite by
(crop hash, model, prompt), so a rerun makes no requests. Retries on timeouts, 429 and 5xx with
exponential backoff; every failure is a ``CaptionError`` naming the server and the problem.
"""

from __future__ import annotations

import base64
import io
import json
import re
import time
import urllib.error
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from .cache import CaptionCache, crop_key
from .errors import CaptionError, missing_extra

SYSTEM_PROMPT = "You describe objects in images for a robot. Answer with one sentence."
PROMPT = (
    "Describe the {label} in this image using colour, material, shape, affordances and other meaningful "
    "attributes, formatted as: 'The {label} is <color>, <material>, <shape>.'"
)
MAX_CAPTION_CHARS = 300


def encode_jpeg(crop: np.ndarray, quality: int = 90) -> bytes:
    try:
        from PIL import Image
    except ImportError as e:
        raise missing_extra("images", "encoding crops", e) from None
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(crop)).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def clean_caption(text: Any, label: str) -> str:
    """The first sentence of a model answer, without quotes / markdown; CaptionError when empty."""
    if not isinstance(text, str):
        raise CaptionError(f"the VLM returned no text for the {label} (got {type(text).__name__})")
    t = re.sub(r"<think>.*?</think>", " ", text, flags=re.S)
    t = t.replace("*", " ").replace("`", " ").strip().strip("\"'").strip()
    t = " ".join(t.split())
    m = re.match(r"(.+?[.!?])[\"']?(\s|$)", t)
    if m:
        t = m.group(1)
    t = t[:MAX_CAPTION_CHARS].strip().strip("\"'").strip()
    if not t:
        raise CaptionError(f"the VLM returned an empty caption for the {label}")
    return t


@dataclass
class VLMConfig:
    base_url: str
    model: str
    api_key: str | None = None
    timeout: float = 60.0
    max_tokens: int = 120
    temperature: float = 0.0
    batch_size: int = 16
    concurrency: int = 4
    max_retries: int = 2
    cache_path: str | None = None
    jpeg_quality: int = 90

    def __post_init__(self) -> None:
        if not re.match(r"^https?://", self.base_url or ""):
            raise CaptionError(f"VLM base URL must start with http:// or https://, got {self.base_url!r}")
        if not self.model or not self.model.strip():
            raise CaptionError("VLM model name is empty (--vlm-model)")
        for name in ("batch_size", "concurrency"):
            if int(getattr(self, name)) < 1:
                raise CaptionError(f"VLM {name} must be >= 1")
        if self.timeout <= 0:
            raise CaptionError("VLM timeout must be positive")


class VLMCaptioner:
    """Captions crops with a chat model (see the module doc)."""

    name = "vlm"

    def __init__(self, config: VLMConfig):
        self.config = config
        self.cache = CaptionCache(config.cache_path) if config.cache_path else None
        self.requests = 0
        self.url = config.base_url.rstrip("/") + "/chat/completions"

    def prompt(self, label: str) -> str:
        return PROMPT.format(label=label)

    def _post(self, payload: dict[str, Any]) -> dict[str, Any]:
        cfg = self.config
        data = json.dumps(payload).encode("utf-8")
        headers = {"Content-Type": "application/json"}
        if cfg.api_key:
            headers["Authorization"] = f"Bearer {cfg.api_key}"
        delay = 0.5
        for attempt in range(cfg.max_retries + 1):
            req = urllib.request.Request(self.url, data=data, headers=headers, method="POST")
            try:
                with urllib.request.urlopen(req, timeout=cfg.timeout) as r:
                    body = r.read()
                self.requests += 1
                try:
                    out = json.loads(body)
                except json.JSONDecodeError:
                    raise CaptionError(f"{self.url}: the server did not answer with JSON") from None
                if not isinstance(out, dict):
                    raise CaptionError(f"{self.url}: unexpected answer (not a JSON object)")
                return out
            except urllib.error.HTTPError as e:
                self.requests += 1
                retry = e.code == 429 or e.code >= 500
                if not retry or attempt == cfg.max_retries:
                    detail = e.read()[:300].decode("utf-8", "replace")
                    raise CaptionError(f"{self.url}: HTTP {e.code} ({detail.strip() or e.reason})") from None
            except (urllib.error.URLError, TimeoutError, ConnectionError) as e:
                if attempt == cfg.max_retries:
                    reason = getattr(e, "reason", e)
                    raise CaptionError(f"{self.url}: cannot reach the VLM server ({reason})") from None
            time.sleep(delay)
            delay *= 2
        raise CaptionError(f"{self.url}: no answer")  # pragma: no cover - loop always returns or raises

    def caption_one(self, label: str, crop: np.ndarray) -> dict[str, Any]:
        """{"caption", "cached"} for one crop."""
        cfg = self.config
        jpeg = encode_jpeg(crop, cfg.jpeg_quality)
        prompt = self.prompt(label)
        key = crop_key(jpeg, cfg.model, SYSTEM_PROMPT + "\n" + prompt)
        if self.cache is not None:
            hit = self.cache.get(key)
            if hit is not None and isinstance(hit.get("caption"), str):
                return {"caption": hit["caption"], "cached": True}
        url = "data:image/jpeg;base64," + base64.b64encode(jpeg).decode("ascii")
        payload = {
            "model": cfg.model,
            "messages": [
                {"role": "system", "content": SYSTEM_PROMPT},
                {"role": "user", "content": [
                    {"type": "text", "text": prompt},
                    {"type": "image_url", "image_url": {"url": url}},
                ]},
            ],
            "max_tokens": cfg.max_tokens,
            "temperature": cfg.temperature,
        }
        out = self._post(payload)
        try:
            text = out["choices"][0]["message"]["content"]
        except (KeyError, IndexError, TypeError):
            raise CaptionError(f"{self.url}: answer has no choices[0].message.content") from None
        cap = clean_caption(text, label)
        if self.cache is not None:
            self.cache.put(key, {"caption": cap, "model": cfg.model})
        return {"caption": cap, "cached": False}

    def caption_many(self, items: list[tuple[str, np.ndarray]], progress: Any = None) -> list[dict[str, Any]]:
        """Captions for (label, crop) pairs, in order: batches of ``batch_size`` over the worker pool."""
        cfg = self.config
        out: list[dict[str, Any]] = []
        with ThreadPoolExecutor(max_workers=cfg.concurrency) as pool:
            for s in range(0, len(items), cfg.batch_size):
                batch = items[s:s + cfg.batch_size]
                out.extend(pool.map(lambda it: self.caption_one(it[0], it[1]), batch))
                if progress is not None:
                    progress(len(batch))
        return out

    def describe(self) -> dict[str, Any]:
        return {"backend": "vlm", "model": self.config.model, "base_url": self.config.base_url}
