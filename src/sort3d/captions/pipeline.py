"""Frames + scene -> best views -> crops -> captions and colour names -> scene.

``caption_objects`` does the work for a set of objects; ``apply_captions`` returns a new ``Scene``
with ``captions`` / ``color_names`` (and ``colors`` when absent) filled in; ``caption_scene`` does
both and writes the chosen crops when asked. ``LazyCaptioner`` captions objects on demand, once,
for the engine, the service and the ROS node.

View choice: the geometric score (``views.py``) ranks every frame; with a ``ClipScorer`` the best
``clip_candidates`` frames are re-ranked by the CLIP similarity of their crops (max over the three
zoom levels) to the label, and the best level of the best view is the crop sent to the VLM. Without
CLIP the ``context`` level (+25 %) is sent.
"""

from __future__ import annotations

import dataclasses
import json
import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, TypedDict, Unpack

import numpy as np

from ..scene.attributes import COLOR_BASES, COLOR_WORDS, parse_attribute
from ..scene.labels import match_label, tokens
from ..scene.model import Scene
from .boxes import scene_boxes
from .colors import ColorSummary, base_name, box_words, dominant_colors, offline_caption
from .errors import CaptionError
from .frames import FrameSet
from .views import LEVELS, crops, cut, level_boxes, object_mask, view_stats


class ClipLike(Protocol):
    def similarity(self, crops: list[np.ndarray], label: str) -> np.ndarray: ...


class VLMLike(Protocol):
    def caption_many(self, items: list[tuple[str, np.ndarray]], progress: Any = None) -> list[dict[str, Any]]: ...


@dataclass
class CaptionOptions:
    k: int = 3  # best views kept per object
    clip_candidates: int = 8  # geometric best views re-ranked by CLIP
    samples: int = 7  # surface samples per face side
    min_visible: float = 0.2
    min_pixels: int = 16
    overwrite: bool = True  # re-caption objects that already have a caption
    fill_rgb: bool = True  # set color_rgb from the pixels when the scene has none

    def __post_init__(self) -> None:
        if self.k < 1 or self.clip_candidates < 1 or self.samples < 2:
            raise CaptionError("k and clip_candidates must be >= 1, samples >= 2")
        if not 0 <= self.min_visible <= 1:
            raise CaptionError("min_visible must be in [0, 1]")


@dataclass
class ObjectCaption:
    id: int
    label: str
    caption: str | None
    color_names: list[str]
    rgb: list[float] | None
    backend: str
    views: list[dict[str, Any]] = field(default_factory=list)
    colors: dict[str, Any] = field(default_factory=dict)
    note: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def caption_colors(text: str) -> list[str]:
    """Base colour names a caption mentions, in order ("dark grey and tan" -> ["gray", "beige"])."""
    toks = re.findall(r"[a-z]+", text.lower().replace("-", " "))
    out: list[str] = []
    i = 0
    while i < len(toks):
        if i + 1 < len(toks):
            pair = parse_attribute(f"{toks[i]} {toks[i + 1]}")
            if pair and len(pair) == 1 and pair[0] in COLOR_WORDS:
                out.append(base_name(pair[0]))
                i += 2
                continue
        one = parse_attribute(toks[i])
        if one and len(one) == 1 and (one[0] in COLOR_WORDS or one[0] in COLOR_BASES):
            out.append(base_name(one[0]))
        i += 1
    return list(dict.fromkeys(out))


def _rows(scene: Scene, ids: Any) -> np.ndarray:
    if ids is None:
        return np.arange(scene.n)
    ids = [int(i) for i in ids]
    missing = [i for i in ids if not scene.has_id(i)]
    if missing:
        raise CaptionError(f"object id(s) {missing} are not in scene {scene.scene_id}")
    return np.array(sorted({scene.index_of(i) for i in ids}), dtype=np.int64)


def _safe(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", label).strip("_")[:40] or "object"


def caption_objects(
    scene: Scene,
    frames: FrameSet,
    ids: Any = None,
    *,
    vlm: VLMLike | None = None,
    clip: ClipLike | None = None,
    options: CaptionOptions | None = None,
    crops_dir: str | Path | None = None,
    progress: Any = None,
    timings: dict[str, float] | None = None,
) -> list[ObjectCaption]:
    """Caption the given objects (all by default); see the module doc. ``progress(n)`` is called as
    objects finish; ``timings`` receives seconds per stage."""
    opt = options or CaptionOptions()
    rows = _rows(scene, ids)
    tm = timings if timings is not None else {}
    t0 = time.perf_counter()
    centers, sizes, headings = scene_boxes(scene, rows)
    stats = view_stats(frames, centers, sizes, headings, rows, samples=opt.samples, min_visible=opt.min_visible,
                       min_pixels=opt.min_pixels)
    tm["views_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    results: list[ObjectCaption] = []
    vlm_items: list[tuple[int, str, np.ndarray]] = []
    out_dir = Path(crops_dir) if crops_dir is not None else None
    for i, row in enumerate(rows):
        oid, label = int(scene.ids[row]), scene.labels[row]
        cand = stats.best(i, opt.clip_candidates if clip is not None else opt.k)
        views: list[dict[str, Any]] = []
        for f in cand:
            views.append({"frame": int(frames.frame_ids[f]), "_f": f, "score": round(float(stats.score[i, f]), 4),
                          "visible": round(float(stats.visible[i, f]), 3), "bbox": [int(x) for x in stats.bbox[i, f]],
                          "level": "context"})
        if clip is not None and views:
            for v in views:
                cs = crops(frames, v["_f"], stats.bbox[i, v["_f"]])
                sims = clip.similarity(cs, label)
                v["clip"] = [round(float(s), 4) for s in sims]
                v["level"] = LEVELS[int(np.argmax(sims))]
            views.sort(key=lambda v: -max(v["clip"]))
        views = views[: opt.k]
        if not views:
            results.append(ObjectCaption(oid, label, None, [], None, "none", [], {},
                                         note="not visible in any frame (no caption)"))
            if progress is not None:
                progress(1)
            continue
        pix = []
        used_depth = False
        for v in views:
            f = v["_f"]
            m, dep = object_mask(frames, f, stats.bbox[i, f], centers[i], sizes[i], float(headings[i]))
            used_depth |= dep
            bx = stats.bbox[i, f]
            img = cut(frames.color(f), (int(bx[0]), int(bx[1]), int(bx[2]), int(bx[3])), frames.camera.wraps)
            if m.size and img.shape[:2] == m.shape:
                pix.append(img[m])
        pixels = np.concatenate(pix) if pix else np.zeros((0, 3))
        summary: ColorSummary = dominant_colors(pixels)
        words = box_words(scene, int(row))
        res = ObjectCaption(
            oid, label, offline_caption(label, summary, words), summary.bases, summary.rgb, "offline", [],
            {"names": summary.names, "shares": summary.shares, "pixels": summary.pixels, "depth": used_depth},
        )
        if not summary.pixels:
            res.note = "no object pixels in the chosen views"
        best = views[0]
        if vlm is not None:
            lb = level_boxes(stats.bbox[i, best["_f"]], frames.camera)[LEVELS.index(best["level"])]
            vlm_items.append((len(results), label, cut(frames.color(best["_f"]), lb, frames.camera.wraps)))
        if out_dir is not None:
            d = out_dir / f"{oid}_{_safe(label)}"
            d.mkdir(parents=True, exist_ok=True)
            from .vlm import encode_jpeg

            for rank, v in enumerate(views):
                for lvl, c in zip(LEVELS, crops(frames, v["_f"], stats.bbox[i, v["_f"]]), strict=True):
                    (d / f"view{rank}_frame{v['frame']}_{lvl}.jpg").write_bytes(encode_jpeg(c))
        res.views = [{k: x for k, x in v.items() if k != "_f"} for v in views]
        results.append(res)
        if progress is not None and vlm is None:
            progress(1)
    tm["crops_colors_s"] = time.perf_counter() - t1
    if vlm is not None and vlm_items:
        t2 = time.perf_counter()
        answers = vlm.caption_many([(lab, c) for _, lab, c in vlm_items], progress=progress)
        for (pos, _, _), a in zip(vlm_items, answers, strict=True):
            r = results[pos]
            r.caption = a["caption"]
            r.backend = "vlm"
            named = caption_colors(a["caption"])
            if named:
                r.color_names = named
            r.colors["cached"] = bool(a.get("cached"))
        tm["vlm_s"] = time.perf_counter() - t2
    if out_dir is not None:
        for r in results:
            if r.views:
                d = out_dir / f"{r.id}_{_safe(r.label)}"
                (d / "caption.json").write_text(json.dumps(r.to_dict(), indent=1), encoding="utf-8")
    tm["total_s"] = time.perf_counter() - t0
    return results


def apply_captions(scene: Scene, results: list[ObjectCaption], overwrite: bool = True, fill_rgb: bool = True) -> Scene:
    """A new Scene with the results' captions, colour names (and RGB where the scene has none)."""
    caps = list(scene.captions)
    names = [list(x) for x in scene.color_names]
    colors = scene.colors.copy()
    for r in results:
        if r.caption is None or not scene.has_id(r.id):
            continue
        k = scene.index_of(r.id)
        if caps[k] and not overwrite:
            continue
        caps[k] = r.caption
        if r.color_names:
            names[k] = list(r.color_names)
        if fill_rgb and r.rgb is not None and np.isnan(colors[k]).any():
            colors[k] = r.rgb
    return dataclasses.replace(scene, captions=caps, color_names=names, colors=colors)


class CaptionArgs(TypedDict, total=False):
    """The keyword arguments ``caption_scene`` passes on to ``caption_objects``."""

    vlm: VLMLike | None
    clip: ClipLike | None
    options: CaptionOptions | None
    crops_dir: str | Path | None
    progress: Any


def caption_scene(scene: Scene, frames: FrameSet, ids: Any = None,
                  **kw: Unpack[CaptionArgs]) -> tuple[Scene, dict[str, Any]]:
    """Caption the objects (``caption_objects``, same arguments) and return (new scene, report
    {objects, timings_s, skipped_frames})."""
    opt = kw["options"] = kw.get("options") or CaptionOptions()
    tm: dict[str, float] = {}
    res = caption_objects(scene, frames, ids, timings=tm, **kw)
    new = apply_captions(scene, res, overwrite=opt.overwrite, fill_rgb=opt.fill_rgb)
    report = {
        "scene_id": scene.scene_id,
        "frames": len(frames),
        "camera": frames.camera.model,
        "captioned": sum(r.caption is not None for r in res),
        "objects": [r.to_dict() for r in res],
        "timings_s": {k: round(v, 4) for k, v in tm.items()},
        "skipped_frames": list(frames.skipped),
    }
    return new, report


def ids_in_utterance(scene: Scene, utterance: str) -> list[int]:
    """Objects whose label matches a 1-3 word span of the utterance (the lazy captioner's stand-in for
    the LLM filter when the caller has no filtered id list)."""
    toks = tokens(utterance)
    mask = np.zeros(scene.n, dtype=bool)
    for n in (1, 2, 3):
        for s in range(0, max(0, len(toks) - n + 1)):
            mask |= match_label(" ".join(toks[s:s + n]), scene)
    return [int(i) for i in scene.ids[mask]]


@dataclass
class LazyReport:
    """What one ``LazyCaptioner.ensure_report`` call did: the scene with the captions, the ids captioned
    for this call, those reused from earlier calls, those left with the caption the scene already had,
    and those not visible in any frame. ``vlm_error``: the VLM failed, so this call's captions are the
    offline captioner's (kept for this call only: the next call asks the VLM again)."""

    scene: Scene
    backend: str
    captioned: list[int] = field(default_factory=list)
    reused: list[int] = field(default_factory=list)
    kept: list[int] = field(default_factory=list)
    not_visible: list[int] = field(default_factory=list)
    seconds: float = 0.0
    vlm_error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"backend": self.backend, "captioned": list(self.captioned), "reused": list(self.reused),
                             "kept": list(self.kept), "not_visible": list(self.not_visible)}
        if self.vlm_error is not None:
            d["vlm_error"] = self.vlm_error
        return d


def _box_key(scene: Scene, row: int) -> tuple[Any, ...]:
    """An object's label and box to the millimetre: a moved or relabelled object is captioned again."""
    geo = np.concatenate([scene.obb_center[row], scene.obb_size[row], [scene.obb_heading[row]]])
    return (scene.labels[row], *np.round(geo * 1000.0).astype(np.int64).tolist())


class LazyCaptioner:
    """Caption objects on demand, once: ``ensure(scene, ids)`` returns the scene with captions for
    ``ids`` (and every object captioned before in this scene), captioning only the new ones (an object
    whose label or box changed counts as new). Thread-safe. ``prepare(scene, utterance)`` ensures the
    objects whose label the request names; ``ensure_report`` / ``prepare_report`` also say what was done."""

    def __init__(self, frames: FrameSet, *, vlm: VLMLike | None = None, clip: ClipLike | None = None,
                 options: CaptionOptions | None = None):
        self.frames = frames
        self.vlm = vlm
        self.clip = clip
        self.options = options or CaptionOptions(overwrite=False)
        self._done: dict[tuple[str, int], tuple[tuple[Any, ...], ObjectCaption]] = {}
        self._lock = threading.Lock()
        self.captioned = 0

    @property
    def backend(self) -> str:
        return "vlm" if self.vlm is not None else "offline"

    def known(self, scene_id: str) -> list[ObjectCaption]:
        """The captions made so far for objects of ``scene_id``."""
        with self._lock:
            return [r for (s, _), (_, r) in self._done.items() if s == scene_id]

    def ensure_report(self, scene: Scene, ids: Any) -> LazyReport:
        t0 = time.perf_counter()
        rows = _rows(scene, ids)
        sid = scene.scene_id
        rep = LazyReport(scene, self.backend)
        with self._lock:
            todo: list[int] = []
            for r in rows:
                oid = int(scene.ids[r])
                got = self._done.get((sid, oid))
                if got is not None and got[0] == _box_key(scene, int(r)):
                    (rep.not_visible if got[1].caption is None else rep.reused).append(oid)
                elif not self.options.overwrite and scene.captions[r]:
                    rep.kept.append(oid)  # the scene's own caption (from the map file) stays
                else:
                    todo.append(oid)
            fallback: list[ObjectCaption] = []
            if todo:
                try:
                    made = caption_objects(scene, self.frames, todo, vlm=self.vlm, clip=self.clip, options=self.options)
                except CaptionError as e:
                    if self.vlm is None:
                        raise
                    # the VLM is down: the offline captioner's colours for this call, the VLM next time
                    rep.vlm_error = str(e)
                    made = fallback = caption_objects(scene, self.frames, todo, clip=self.clip, options=self.options)
                for res in made:
                    if not fallback:
                        self._done[(sid, res.id)] = (_box_key(scene, scene.index_of(res.id)), res)
                    (rep.captioned if res.caption is not None else rep.not_visible).append(res.id)
                self.captioned += len(todo)
            known = [r for (s, i), (key, r) in self._done.items()
                     if s == sid and scene.has_id(i) and key == _box_key(scene, scene.index_of(i))] + fallback
        if known:
            rep.scene = apply_captions(scene, known, overwrite=self.options.overwrite, fill_rgb=self.options.fill_rgb)
        rep.seconds = time.perf_counter() - t0
        return rep

    def ensure(self, scene: Scene, ids: Any) -> Scene:
        return self.ensure_report(scene, ids).scene

    def prepare_report(self, scene: Scene, utterance: str) -> LazyReport:
        return self.ensure_report(scene, ids_in_utterance(scene, utterance))

    def prepare(self, scene: Scene, utterance: str) -> Scene:
        return self.prepare_report(scene, utterance).scene

    def __call__(self, scene: Scene, ids: Any) -> Scene:
        return self.ensure(scene, ids)
