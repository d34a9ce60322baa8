"""The offline captioner: dominant colours of an object's own pixels, named with the project palette,
plus size and height words from its box.

Pixels (the depth-consistent pixels of the best views, see ``views.object_mask``) are subsampled
(at most 4,000, evenly), converted to CIE Lab and clustered with k-means (k = 3, deterministic
farthest-point start, 12 iterations). Each cluster is named by ``sort3d.scene.attributes.color_name``
of its mean RGB; clusters with the same name merge; names covering >= 25 % of the pixels are kept,
largest share first (the first is always kept). ``color_names`` holds their base names ("dark brown"
-> "brown", what IRef-VLA style colour names use); the caption keeps the full names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene.attributes import COLOR_BASES, color_name, object_attributes, srgb_to_lab
from ..scene.model import Scene

MAX_PIXELS = 4000
MIN_SHARE = 0.25


@dataclass
class ColorSummary:
    names: list[str]  # full palette names, largest share first
    shares: list[float]
    rgb: list[float] | None  # mean RGB of the dominant cluster
    pixels: int

    @property
    def bases(self) -> list[str]:
        return list(dict.fromkeys(base_name(n) for n in self.names))


def base_name(name: str) -> str:
    """"dark brown" -> "brown"; names that are their own base stay."""
    last = name.split()[-1]
    return last if last in COLOR_BASES else name


def _kmeans(lab: np.ndarray, k: int, iters: int = 12) -> np.ndarray:
    """Cluster labels of Lab points: farthest-point initialisation from the median point."""
    n = len(lab)
    k = min(k, n)
    start = int(np.argmin(((lab - np.median(lab, axis=0)) ** 2).sum(1)))
    centers = [lab[start]]
    d = ((lab - centers[0]) ** 2).sum(1)
    for _ in range(1, k):
        j = int(np.argmax(d))
        if d[j] < 25.0:  # everything is within 5 Lab units of a centre already
            break
        centers.append(lab[j])
        d = np.minimum(d, ((lab - lab[j]) ** 2).sum(1))
    c = np.array(centers)
    lbl = np.zeros(n, dtype=np.int64)
    for _ in range(iters):
        lbl = np.argmin(((lab[:, None, :] - c[None]) ** 2).sum(-1), axis=1)
        new = np.array([lab[lbl == j].mean(0) if (lbl == j).any() else c[j] for j in range(len(c))])
        if np.allclose(new, c, atol=1e-3):
            break
        c = new
    return lbl


def dominant_colors(pixels: np.ndarray, k: int = 3, min_share: float = MIN_SHARE) -> ColorSummary:
    """Dominant named colours of RGB pixels (P, 3) uint8 / float 0-255 (see the module doc)."""
    px = np.asarray(pixels, float).reshape(-1, 3)
    if len(px) == 0:
        return ColorSummary([], [], None, 0)
    if len(px) > MAX_PIXELS:
        px = px[np.linspace(0, len(px) - 1, MAX_PIXELS).astype(np.int64)]
    lbl = _kmeans(srgb_to_lab(px), k)
    share: dict[str, float] = {}
    rgb_of: dict[str, np.ndarray] = {}
    for j in np.unique(lbl):
        m = lbl == j
        mean = px[m].mean(0)
        nm = color_name(mean)
        if nm is None:
            continue
        s = float(m.mean())
        if nm not in share or s > share[nm]:
            rgb_of.setdefault(nm, mean)
        share[nm] = share.get(nm, 0.0) + s
    order = sorted(share, key=lambda n: -share[n])
    keep = [n for i, n in enumerate(order) if i == 0 or share[n] >= min_share]
    return ColorSummary(
        names=keep,
        shares=[round(share[n], 4) for n in keep],
        rgb=[round(float(x), 2) for x in rgb_of[keep[0]]] if keep else None,
        pixels=int(len(pixels)),
    )


def _join(words: list[str]) -> str:
    if len(words) <= 1:
        return "".join(words)
    return ", ".join(words[:-1]) + " and " + words[-1]


def box_words(scene: Scene, row: int) -> list[str]:
    """Size and height words of one object from its box, relative to its class (``object_attributes``)."""
    a = object_attributes(scene)[row]
    size = {"big": "big", "small": "small", "medium": "medium-sized"}[a["size"]]
    height = {"tall": "tall", "short": "short", "medium": "of medium height"}[a["height"]]
    words = [size, height]
    words += [w for w in a["shape"] if w in ("long", "wide", "thin", "flat")]
    return words


def offline_caption(label: str, colors: ColorSummary, words: list[str]) -> str:
    """"The chair is red and white, small and tall." (no colour clause when no pixel was seen)."""
    parts = []
    if colors.names:
        parts.append(_join(colors.names[:2]))
    parts.append(_join(words))
    return f"The {label} is " + ", ".join(p for p in parts if p) + "."
