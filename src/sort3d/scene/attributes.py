"""Object attributes without a vision model: colour names, relative size / height, shape hints, caption words.

- **Colour**: the object's RGB goes to CIE Lab (D65); the name is the nearest prototype of a small palette
  (white, black, gray, brown, beige, red, orange, yellow, green, blue, purple, pink, plus light / dark
  variants and the IRef-VLA buckets maroon, olive, aqua, navy) under the CIE76 Lab distance. A colour
  word's score is ``0.85 exp(-(d_word - d_best) / 6) + 0.15 exp(-d_word / 25)``: >= 0.85 for the best
  name, and objects with the same name are ordered by closeness to the word's prototypes. In scans (colours
  that are only the mean of scanned points) the score is the mean of that reading and of the colour seen
  against the walls (colour constancy, von Kries: each object's colour scaled per linear-RGB channel by the
  gain that makes its reference white — half the walls' median colour, half its nearest wall's — a white
  of lightness 90); "light" / "dark" stay on the raw lightness.
  IRef-VLA dominant colour names (``scene.color_names``) take precedence: a named bucket scores 1 (0.9
  for the 2nd / 3rd name), other colours at most 0.35. A caption that names the colour scores 1; a
  caption naming only other colours caps the RGB score at 0.5.
- **Size / height**: relative to objects of the same class (``nyu_label`` when present, otherwise the
  normalised label; within the object's region for IRef-VLA scenes): 0.6 x rank percentile + 0.4 x a
  sigmoid of the log ratio to the class median. An object alone in its class gets an absolute prior
  (volume vs 0.1 m^3, height vs 0.8 m). Size metric: volume, or the largest face area for IRef-VLA
  scenes (what the IRef-VLA generator ranks by); in scans (``apparent``) the volume, but the largest face
  for a class of flat objects (windows, pictures, doors: its median box is flat), whose scanned depth is
  mostly noise.
- **High / low** (higher, lowest, ...): the top of the box above the floor, relative to the same class
  (so a tall floor-standing object is high, and so is a shelf mounted higher on the wall).
- **Shape** from box proportions: long, wide, narrow, thin, flat, square, rectangular, cube, round
  ("square": the two largest box dimensions about equal, i.e. the object's main face is square — a table
  top, an upright pillow, a picture; round-ish: a square footprint, capped at 0.8 unless a caption / label
  says round). "Skinny" / "slim" / "slender" are *narrow* (width for the height); "thin" is the smallest
  dimension; "rectangle" is rectangular.
- **Caption / label words**: colour, material and shape words in a caption count as attributes (score
  1); material words (wooden, metal, glass, ...) can only come from captions or labels (0.1 when a
  caption exists without the word, 0.3 when the object has no caption); ``attribute_evident`` says
  whether a scene can judge a word at all (a material word no caption or label names: no).
- **Misspellings**: a colour word with two neighbouring letters swapped, or one letter (not the first)
  left out of a word of 6+ letters ("bronw", "balck", "yello", "biege"), unless that is a known word.

``attribute_score(scene, rows, word)`` returns scores in [0, 1]; a word "holds" at ``>= MATCH``.
Multi-word phrases combine their words by product ("big brown"); "light"/"dark" + colour uses the
variant prototype when the palette has it, else colour x lightness.
"""

from __future__ import annotations

import re
import statistics
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import Sort3DError
from .geometry import safe_div, size_measure
from .labels import normalize
from .model import Scene, Slot

MATCH = 0.6  # a word "holds" for an object when its score reaches this
UNKNOWN = 0.3  # score when the evidence is missing (no colour, no caption)


class UnknownAttributeError(Sort3DError):
    """An attribute word that this module does not understand."""


# ----------------------------------------------------------------------------------------- palette
_PALETTE: list[tuple[str, str, tuple[int, int, int]]] = [
    # (name, base, sRGB)
    ("white", "white", (245, 245, 242)),
    ("white", "white", (225, 228, 230)),
    ("light gray", "gray", (190, 190, 190)),
    ("gray", "gray", (128, 128, 128)),
    ("gray", "gray", (150, 152, 155)),
    ("dark gray", "gray", (72, 72, 74)),
    ("black", "black", (22, 22, 24)),
    ("black", "black", (40, 38, 40)),
    ("brown", "brown", (130, 85, 50)),
    ("brown", "brown", (112, 94, 76)),
    ("brown", "brown", (150, 75, 30)),
    ("light brown", "brown", (178, 134, 92)),
    ("dark brown", "brown", (78, 50, 30)),
    ("dark brown", "brown", (62, 48, 40)),
    ("beige", "beige", (222, 204, 172)),
    ("beige", "beige", (200, 180, 145)),
    ("red", "red", (200, 35, 35)),
    ("red", "red", (175, 60, 55)),
    ("dark red", "red", (115, 25, 30)),
    ("maroon", "maroon", (128, 20, 30)),
    ("orange", "orange", (235, 130, 40)),
    ("orange", "orange", (225, 125, 50)),
    ("yellow", "yellow", (235, 215, 50)),
    ("light yellow", "yellow", (245, 235, 160)),
    ("olive", "olive", (128, 128, 30)),
    ("green", "green", (60, 150, 60)),
    ("green", "green", (95, 130, 80)),
    ("light green", "green", (150, 210, 140)),
    ("dark green", "green", (30, 85, 40)),
    ("aqua", "aqua", (60, 190, 200)),
    ("blue", "blue", (45, 90, 200)),
    ("blue", "blue", (80, 110, 160)),
    ("light blue", "blue", (150, 190, 230)),
    ("dark blue", "blue", (25, 35, 110)),
    ("navy", "navy", (20, 30, 90)),
    ("purple", "purple", (125, 55, 150)),
    ("light purple", "purple", (185, 150, 215)),
    ("pink", "pink", (240, 150, 185)),
    ("light pink", "pink", (250, 205, 218)),
]
_L_WEIGHT = 1.0
_COLOR_TAU = 6.0
_COLOR_TAU2 = 25.0

# the IRef-VLA buckets a colour word accepts: its palette base colour, plus the neighbouring buckets
# listed here (beige words have no bucket)
_BUCKET_NEIGHBOURS = {
    "red": {"maroon"}, "dark red": {"maroon"}, "green": {"olive"}, "dark green": {"olive"},
    "blue": {"navy", "aqua"}, "light blue": {"aqua"}, "dark blue": {"navy"},
    "light gray": {"white"}, "dark gray": {"black"},
}
_BUCKETS = {name: {base} | _BUCKET_NEIGHBOURS.get(name, set()) for name, base, _ in _PALETTE if base != "beige"}

COLOR_WORDS = frozenset(n for n, _, _ in _PALETTE)
COLOR_BASES = frozenset(b for _, b, _ in _PALETTE)
LIGHTNESS_WORDS = frozenset({"light", "dark"})
SIZE_WORDS = frozenset({"big", "small", "medium", "tall", "short", "high", "low"})
SHAPE_WORDS = frozenset({"long", "wide", "narrow", "thin", "flat", "square", "rectangular", "cube", "round"})
# states and postures the box shows: an open door swings out of its wall (its footprint is deep for its
# width), a closed one is flat in it; an upright object stands taller than its footprint
STATE_WORDS = frozenset({"open", "closed", "upright"})
# the classes (head noun of the label) that open and close by a door or a front swinging out of the box
# ("open" says nothing of a shelf, a curtain, a window or a door frame: every one of them scores the same)
_OPENABLE = frozenset({"door", "cabinet", "closet", "wardrobe", "cupboard", "locker"})
MATERIAL_WORDS = frozenset(
    {
        "wooden", "metal", "plastic", "glass", "leather", "fabric", "marble", "stone", "ceramic", "paper",
        "cardboard", "wicker", "velvet", "upholstered", "striped", "patterned", "floral", "checkered",
        "shiny", "soft", "modern", "old", "vintage", "transparent", "padded", "rolling", "folding",
    }
)

def _by_canonical(groups: dict[str, str]) -> dict[str, str]:
    """word -> canonical word, from ``{canonical: "word, word, ..."}``."""
    return {w.strip(): canon for canon, words in groups.items() for w in words.split(",")}


# word -> canonical attribute word, written grouped by the canonical word
SYNONYMS = _by_canonical({
    "gray": "grey",
    "light gray": "silver",
    "dark gray": "charcoal",
    "beige": "tan, cream, khaki",
    "white": "ivory, offwhite",
    "navy": "navy blue",
    "aqua": "cyan, teal, turquoise",
    "purple": "violet",
    "light purple": "lavender, lilac",
    "pink": "magenta, rose",
    "yellow": "gold, golden",
    "red": "crimson",
    "maroon": "burgundy, wine",
    "black": "ebony",
    "dark brown": "chocolate",
    "brown": "walnut",
    "big": "large, huge, giant, enormous, massive, oversized",
    "small": "little, tiny, mini, miniature, compact",
    "medium": "mid, average, moderate",
    "narrow": "skinny, slim, slender",  # an object's width ("the tall skinny cabinet"); "thin" is its depth
    "wide": "broad",
    "long": "elongated, lengthy",
    "round": "circular, rounded, cylindrical, oval",
    "cube": "cubic, cuboid, boxy",
    "square": "squared",
    "rectangular": "oblong, rectangle",
    "light": "bright, pale",
    "dark": "deep",
    "wooden": "wood",
    "metal": "metallic, steel, iron, aluminum",
    "fabric": "cloth",
    "transparent": "clear",
    "open": "opened, ajar, wide open, half open, partly open, partially open",
    "closed": "shut",
    "upright": "standing up, stood up, propped up",
})
_COMPARATIVES = _by_canonical({
    "big": "bigger, biggest, larger, largest, huger, hugest",
    "small": "smaller, smallest, littlest, tinier, tiniest",
    "tall": "taller, tallest",
    "high": "higher, highest",
    "short": "shorter, shortest",
    "low": "lower, lowest",
    "long": "longer, longest",
    "wide": "wider, widest",
    "thin": "thinner, thinnest",
    "narrow": "narrower, narrowest",
    "dark": "darker, darkest",
    "light": "lighter, lightest, brighter, brightest",
    "flat": "flatter, flattest",
})
_ISH = _by_canonical({
    "red": "reddish, redish",
    "brown": "brownish",
    "gray": "grayish, greyish",
    "blue": "bluish, blueish",
    "green": "greenish",
    "yellow": "yellowish",
    "pink": "pinkish",
    "purple": "purplish",
    "white": "whitish",
    "black": "blackish",
    "orange": "orangish, orangey",
    "beige": "beigeish",
})
_FILLER = {"very", "really", "quite", "slightly", "rather", "somewhat", "the", "a", "an", "and", "colored",
           "coloured", "color", "colour", "shaped", "sized", "size", "looking", "ish", "kind", "of", "sort",
           "in", "most", "more", "extra", "super", "fairly", "pretty"}
_ATOMS = COLOR_WORDS | COLOR_BASES | LIGHTNESS_WORDS | SIZE_WORDS | SHAPE_WORDS | STATE_WORDS | MATERIAL_WORDS


def _colour_typos() -> dict[str, str]:
    """Misspelt colour words -> the colour: two neighbouring letters swapped ("bronw", "balck"), or one letter
    left out with at least 5 letters left ("yello", "purpl"; shorter ones are often real words: "back",
    "brow"), never at the first letter, and not itself a word this module knows."""
    out: dict[str, str] = {}
    for w in sorted(COLOR_BASES | {"grey"}):
        if len(w) < 4:
            continue
        forms = {w[:i] + w[i + 1] + w[i] + w[i + 2:] for i in range(1, len(w) - 1)}
        forms |= {f for f in (w[:i] + w[i + 1:] for i in range(1, len(w))) if len(f) >= 5}
        for f in forms:
            if f != w and f not in SYNONYMS and f not in _ATOMS:
                out.setdefault(f, SYNONYMS.get(w, w))
    return out


_COLOUR_TYPOS = _colour_typos()


def _canon_token(t: str) -> str | None:
    t = t.lower()
    for table in (_COMPARATIVES, _ISH):
        if t in table:
            return table[t]
    t = SYNONYMS.get(t, t)
    if t not in _ATOMS:
        t = _COLOUR_TYPOS.get(t, t)
    return t if t in _ATOMS else None


def parse_attribute(word: str) -> list[str] | None:
    """Canonical atoms of an attribute phrase ("Light-Grey" -> ["light gray"], "big brown" -> ["big",
    "brown"], "dark pink" -> ["pink", "dark"]); None when some word is not understood."""
    if not isinstance(word, str):
        return None
    text = word.strip().lower().replace("_", " ").replace("-", " ")
    if not text:
        return None
    if text in SYNONYMS and SYNONYMS[text] in _ATOMS:
        return [SYNONYMS[text]]
    toks = [t for t in re.findall(r"[a-z]+", text) if t not in _FILLER]
    if not toks:
        return None
    atoms: list[str] = []
    i = 0
    while i < len(toks):
        if i + 1 < len(toks) and f"{toks[i]} {toks[i + 1]}" in SYNONYMS:
            atoms.append(SYNONYMS[f"{toks[i]} {toks[i + 1]}"])
            i += 2
            continue
        c = _canon_token(toks[i])
        if c is None:
            return None
        if c in LIGHTNESS_WORDS and i + 1 < len(toks):
            nxt = _canon_token(toks[i + 1])
            if nxt in COLOR_BASES or nxt in COLOR_WORDS:
                combo = f"{c} {nxt}"
                if combo in COLOR_WORDS:
                    atoms.append(combo)
                elif nxt is not None and " " not in nxt:
                    atoms.extend([nxt, c])
                else:
                    return None
                i += 2
                continue
        atoms.append(c)
        i += 1
    # dedupe, keep order
    return list(dict.fromkeys(atoms))


def is_comparative(word: str) -> bool:
    """Is some word of the phrase a comparative / superlative ("darker", "the lightest", "bigger")? Those
    compare the candidates, even when every one of them has the plain attribute."""
    return isinstance(word, str) and any(t in _COMPARATIVES for t in re.findall(r"[a-z]+", word.lower()))


def is_attribute_word(word: str) -> bool:
    """Does ``attribute_score`` understand this word / phrase?"""
    return parse_attribute(word) is not None


def attribute_vocabulary() -> dict[str, list[str]]:
    """The accepted attribute words by category (canonical words, then synonyms / inflections)."""
    return {
        "color": sorted(COLOR_WORDS | COLOR_BASES),
        "lightness": sorted(LIGHTNESS_WORDS),
        "size": sorted(SIZE_WORDS),
        "shape": sorted(SHAPE_WORDS),
        "state / posture": sorted(STATE_WORDS),
        "material (captions/labels only)": sorted(MATERIAL_WORDS),
        "synonyms": sorted(set(SYNONYMS) | set(_COMPARATIVES) | set(_ISH)),
    }


def vocabulary_summary() -> str:
    v = attribute_vocabulary()
    return (
        f"colours: {', '.join(v['color'])}; light/dark; sizes: {', '.join(v['size'])}; "
        f"shapes: {', '.join(v['shape'])}; materials (from captions): {', '.join(sorted(MATERIAL_WORDS)[:10])}...; "
        "synonyms such as grey, tan, large, little, tiny, huge, high, low, and -er/-est forms"
    )


# ------------------------------------------------------------------------------------ colour space
def _srgb_to_linear(rgb: np.ndarray) -> np.ndarray:
    """sRGB 0-255 (..., 3) to linear RGB 0-1 (the sRGB transfer curve undone)."""
    c = rgb / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def srgb_to_lab(rgb: np.ndarray) -> np.ndarray:
    """sRGB 0-255 (..., 3) to CIE Lab (D65). NaN in, NaN out."""
    return _linear_to_lab(_srgb_to_linear(np.asarray(rgb, dtype=float)))


def _linear_to_lab(lin: np.ndarray) -> np.ndarray:
    """Linear RGB 0-1 (..., 3) to CIE Lab (D65)."""
    m = np.array([[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750],
                  [0.0193339, 0.1191920, 0.9503041]])
    xyz = lin @ m.T / np.array([0.95047, 1.0, 1.08883])
    eps = 216 / 24389
    f = np.where(xyz > eps, np.cbrt(xyz), (24389 / 27 * xyz + 16) / 116)
    L = 116 * f[..., 1] - 16
    a = 500 * (f[..., 0] - f[..., 1])
    b = 200 * (f[..., 1] - f[..., 2])
    return np.stack([L, a, b], axis=-1)


def lab_to_lch(lab: np.ndarray) -> np.ndarray:
    lab = np.asarray(lab, float)
    C = np.hypot(lab[..., 1], lab[..., 2])
    h = np.degrees(np.arctan2(lab[..., 2], lab[..., 1])) % 360
    return np.stack([lab[..., 0], C, h], axis=-1)


_PAL_NAMES = [n for n, _, _ in _PALETTE]
_PAL_LAB = srgb_to_lab(np.array([p for _, _, p in _PALETTE], dtype=float))
_NAME_LIST = sorted(set(_PAL_NAMES))
_NAME_IDX = {n: k for k, n in enumerate(_NAME_LIST)}
_PROTO_NAME = np.array([_NAME_IDX[n] for n in _PAL_NAMES])


_BY_NAME = np.argsort(_PROTO_NAME, kind="stable")  # prototypes grouped by name, names in _NAME_LIST order
_NAME_STARTS = np.searchsorted(_PROTO_NAME[_BY_NAME], np.arange(len(_NAME_LIST)))
_PAL_LAB_BY_NAME = _PAL_LAB[_BY_NAME]


def _name_distances(lab: np.ndarray) -> np.ndarray:
    """(N, len(_NAME_LIST)) distance to each colour name (min over its prototypes)."""
    if not len(lab):
        return np.full((0, len(_NAME_LIST)), np.inf)
    w = np.array([_L_WEIGHT, 1.0, 1.0])
    d = np.sqrt((((lab[:, None, :] - _PAL_LAB_BY_NAME[None, :, :]) * w) ** 2).sum(-1))  # (N, P)
    return np.minimum.reduceat(d, _NAME_STARTS, axis=1)


def _family(word: str) -> list[int]:
    """Name columns a colour word accepts: a base word takes its variants ("gray" -> light/dark gray)."""
    if word in COLOR_BASES:
        return sorted({_NAME_IDX[n] for n, b, _ in _PALETTE if b == word})
    return [_NAME_IDX[word]]


def color_prototype(name: str) -> tuple[int, int, int]:
    """The main (first) sRGB prototype of the palette colour ``name`` ("red" -> (200, 35, 35))."""
    for word, _, rgb in _PALETTE:
        if word == name:
            return rgb
    raise KeyError(f"{name!r} is not a palette colour")


def color_name(rgb: ArrayLike) -> str | None:
    """The palette name of one RGB colour (0-255), None when unknown (NaN)."""
    rgb = np.asarray(rgb, dtype=float).reshape(1, 3)
    if np.isnan(rgb).any():
        return None
    return _NAME_LIST[int(np.argmin(_name_distances(srgb_to_lab(rgb))[0]))]


# -------------------------------------------------------------------------------- feature bundle
_WALL_WHITE_L = 90.0  # the lightness a white wall is taken to have


def _wall_balanced(scene: Scene, colors: np.ndarray, known: np.ndarray) -> np.ndarray | None:
    """Scanned colours seen against the white of the walls (colour constancy, von Kries in linear RGB): a
    scan's mean colours are dim and tinted by the room's light, which the walls (white, as a rule) show. Each
    object's reference white is half the walls' median colour and half the colour of the wall nearest its
    centre (the light differs across a room); its colour is scaled by ``white / reference`` per channel,
    ``white`` a neutral of lightness ``_WALL_WHITE_L``. Returns linear RGB (0-1, NaN where the colour
    is unknown), or None when the scene has no wall with a colour."""
    norm = scene.cache.norm_labels
    walls = np.array([k for k in range(scene.n) if known[k] and norm[k] == "wall"], dtype=np.int64)
    if not len(walls):
        return None
    lin = _srgb_to_linear(np.clip(np.where(known[:, None], colors, 0.0), 0.0, 255.0))
    centre = (scene.aabb_min[:, :2] + scene.aabb_max[:, :2]) / 2.0
    lo, hi = scene.aabb_min[walls, :2], scene.aabb_max[walls, :2]
    gap = np.linalg.norm(centre[:, None, :] - np.clip(centre[:, None, :], lo[None], hi[None]), axis=-1)  # (n, W)
    ref = 0.5 * np.median(lin[walls], axis=0)[None, :] + 0.5 * lin[walls][np.argmin(gap, axis=1)]
    white = ((_WALL_WHITE_L + 16.0) / 116.0) ** 3
    out = np.clip(lin * (white / np.maximum(ref, 1e-4)), 0.0, 1.0)
    out[~known] = np.nan
    return out


def _sig(x: ArrayLike) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.asarray(x, float)))


def _group_keys(scene: Scene) -> list[tuple[int, str]]:
    norm = scene.cache.norm_labels
    nyu = scene.nyu_labels or [None] * scene.n
    reg = scene.region_ids if (scene.region_ids is not None and scene.conv.group_by_region) else None
    return [
        (int(reg[k]) if reg is not None else 0, normalize(nyu[k]) if nyu[k] else norm[k]) for k in range(scene.n)
    ]


def _group_sorted(v: np.ndarray, groups: list[tuple[int, str]]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One lexsort of ``v`` (N,) by group, then value: (order, sorted values, where a group starts in that
    order (bool), each sorted row's group start index, each sorted row's group size)."""
    codes: dict[tuple[int, str], int] = {}
    g = np.array([codes.setdefault(k, len(codes)) for k in groups], dtype=np.int64)
    order = np.lexsort((v, g))
    gs, vs = g[order], v[order]
    new_group = np.r_[True, gs[1:] != gs[:-1]]
    gstart = np.maximum.accumulate(np.where(new_group, np.arange(len(v)), 0))
    gcount = np.bincount(gs, minlength=len(codes))[gs]
    return order, vs, new_group, gstart, gcount


def _relative(values: np.ndarray, groups: list[tuple[int, str]], ref: float | np.ndarray, tau_abs: float
              ) -> np.ndarray:
    """Per-object 'large' score of a positive metric relative to its group (see module doc). Vectorised:
    one lexsort gives within-group ranks (ties share the mean rank) and group medians."""
    v = np.maximum(np.round(np.asarray(values, float), 9), 1e-9)  # rounding: float noise is not a size difference
    n = len(v)
    if n == 0:
        return np.zeros(0)
    order, vs, new_group, gstart, gcount = _group_sorted(v, groups)
    idx = np.arange(n)
    new_run = new_group | np.r_[True, vs[1:] != vs[:-1]]
    rstart = np.maximum.accumulate(np.where(new_run, idx, 0))
    run_id = np.cumsum(new_run) - 1
    rend = np.bincount(run_id)[run_id] + rstart  # exclusive
    avg_rank = (rstart + rend - 1) / 2.0 - gstart
    med = (vs[gstart + (gcount - 1) // 2] + vs[gstart + gcount // 2]) / 2.0
    pct = safe_div(avg_rank, gcount - 1)
    rel = 0.6 * pct + 0.4 * _sig(np.log(vs / med) / 0.2)
    alone = _sig(np.log(vs / (ref[order] if isinstance(ref, np.ndarray) else ref)) / tau_abs)
    out = np.empty(n)
    out[order] = np.where(gcount > 1, rel, alone)
    return out


_FLAT = 0.35  # a box whose smallest side is under this share of its largest is flat (a window, a picture)
_FACE_REF = 0.2  # typical largest face (m^2) of a lone flat object


def _apparent_size(size: np.ndarray, dims: np.ndarray, groups: list[tuple[int, str]], ref: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The size "big" / "small" compares in a scan, and the lone-object reference of each row: the box volume,
    but for a class of flat objects (windows, pictures, doors, boards: the median object of the class is flat)
    the largest face, the size one sees; the depth of a flat object's scanned box is mostly noise (a window's
    sill and curtain). Decided per class, so that objects of one class are compared on one measure."""
    flatness = dims[:, 0] / np.maximum(dims[:, 2], 1e-6)
    by_group: dict[tuple[int, str], list[float]] = {}
    for g, x in zip(groups, flatness.tolist(), strict=True):
        by_group.setdefault(g, []).append(x)
    flat_group = {g: statistics.median(v) < _FLAT for g, v in by_group.items()}  # (small lists: no numpy)
    flat = np.array([flat_group[g] for g in groups], dtype=bool)
    face = size_measure(size, "largest_face") if len(size) else np.zeros(0)
    metric = np.where(flat, face, size.prod(axis=1) if len(size) else np.zeros(0))
    return metric, np.where(flat, _FACE_REF, ref)


def _group_median(values: np.ndarray, groups: list[tuple[int, str]]) -> np.ndarray:
    """Per object, the median of ``values`` over its group (:func:`_group_sorted`)."""
    v = np.asarray(values, float)
    n = len(v)
    if n == 0:
        return np.zeros(0)
    order, vs, _, gstart, gcount = _group_sorted(v, groups)
    out = np.empty(n)
    out[order] = (vs[gstart + (gcount - 1) // 2] + vs[gstart + gcount // 2]) / 2.0
    return out


def _clip01(x: ArrayLike) -> np.ndarray:
    return np.clip(x, 0.0, 1.0)


_FEATURES: Slot[dict[str, Any]] = Slot("attribute features")
_BALANCED: Slot[np.ndarray | None] = Slot("wall-balanced colour-name distances")
_SUMMARY: Slot[list[dict[str, Any]]] = Slot("per-object attribute summary")


def _features(scene: Scene) -> dict[str, Any]:
    def mk() -> dict[str, Any]:
        n = scene.n
        colors = np.asarray(scene.colors, float).reshape(n, 3)
        known = ~np.isnan(colors).any(axis=1)
        lab = np.full((n, 3), np.nan)
        if known.any():
            lab[known] = srgb_to_lab(np.clip(colors[known], 0, 255))
        dist = np.full((n, len(_NAME_LIST)), np.nan)
        if known.any():
            dist[known] = _name_distances(lab[known])

        size = np.maximum(scene.obb_size, 0.0)
        height = scene.aabb_max[:, 2] - scene.aabb_min[:, 2]
        xy = np.sort(size[:, :2], axis=1)  # (b, a): short, long footprint side
        a, b = xy[:, 1], xy[:, 0]
        dims = np.sort(size, axis=1)
        groups = _group_keys(scene)
        counts: dict[tuple[int, str], int] = {}
        for g in groups:
            counts[g] = counts.get(g, 0) + 1
        eps = 1e-6
        if scene.conv.size_metric == "apparent":
            metric, metric_ref = _apparent_size(size, dims, groups, scene.conv.size_ref)
        else:
            metric = size_measure(size, scene.conv.size_metric)
            metric_ref = np.full(n, scene.conv.size_ref)
        big = _relative(metric, groups, metric_ref, 0.9)
        tall = _relative(height, groups, 0.8, 0.5)
        from .freespace import floor_height

        top = np.maximum(scene.aabb_max[:, 2] - floor_height(scene), 0.01) if n else np.zeros(0)
        high = _relative(top, groups, 1.0, 0.5)
        rel_len = _relative(a, groups, 1.0, 0.5)
        multi = np.array([counts[g] > 1 for g in groups])
        aspect = _clip01((a / np.maximum(b, eps) - 1.3) / 1.2)
        long_s = np.where(multi, 0.5 * aspect + 0.5 * rel_len, aspect)
        wide_aspect = _clip01((a / np.maximum(height, eps) - 1.0) / 1.5)
        wide = np.where(multi, 0.5 * wide_aspect + 0.5 * rel_len, wide_aspect)
        square_fp = _clip01((b / np.maximum(a, eps) - 0.7) / 0.25)  # a square footprint
        # "square" describes the object's main face (a pillow standing up, a picture, a table top): the two
        # largest box dimensions are about equal
        square = _clip01((dims[:, 1] / np.maximum(dims[:, 2], eps) - 0.7) / 0.25)
        shape = {
            "long": long_s,
            "wide": wide,
            "narrow": 1.0 - wide,
            "thin": _clip01((0.35 - dims[:, 0] / np.maximum(dims[:, 2], eps)) / 0.25),
            "flat": _clip01((0.6 - height / np.maximum(a, eps)) / 0.45),
            "square": square,
            "rectangular": _clip01((0.85 - b / np.maximum(a, eps)) / 0.25),
            "cube": _clip01((dims[:, 0] / np.maximum(dims[:, 2], eps) - 0.6) / 0.3),
            "round": 0.8 * square_fp,
        }
        # open: the footprint's depth for its width (a door swung out of its wall, a cabinet with its door
        # out), relative to the same class; only for classes that open (others: the same score, no ranking)
        openable = np.array([norm.rsplit(" ", 1)[-1] in _OPENABLE for norm in scene.cache.norm_labels], dtype=bool)
        # a door swung into the room is scanned edge-on and partly hidden: its box is often shorter than
        # the class's usual height, which counts as depth too ((h_median / h)^2)
        h_rel = height / np.maximum(_group_median(height, groups), eps)
        depth = b / np.maximum(a, eps) / np.maximum(h_rel, 0.3) ** 2
        # half relative to the class, half absolute (a door 0.3 as deep as wide is half open): two closed
        # doors of three are both closed, not one of them "medium"
        opened = 0.5 * _relative(depth, groups, 0.3, 0.3) + 0.5 * _sig(np.log(np.maximum(depth, eps) / 0.3) / 0.3)
        shape["open"] = np.where(openable, opened, 1.0)
        shape["closed"] = np.where(openable, 1.0 - opened, 1.0)
        # upright: standing taller than its footprint is long (a pillow standing up vs one lying flat),
        # relative to the same class
        shape["upright"] = _relative(height / np.maximum(a, eps), groups, 0.6, 0.3)
        sizes = {"big": big, "small": 1.0 - big, "medium": 1.0 - np.abs(2 * big - 1.0), "tall": tall,
                 "short": 1.0 - tall, "high": high, "low": 1.0 - high}
        # caption and label words
        cap_atoms: list[set[str] | None] = []
        label_atoms: list[set[str]] = []
        for k in range(n):
            cap = scene.captions[k] if scene.captions else None
            cap_atoms.append(_text_atoms(cap) if cap else None)
            label_atoms.append({x for x in _text_atoms(scene.labels[k]) if x in MATERIAL_WORDS or x in SHAPE_WORDS})
        names = [list(x) for x in scene.color_names] if scene.color_names else [[] for _ in range(n)]
        # the rows whose score a text source can change (the per-row loops of _atom_scores visit only these)
        has_cap = np.array([c is not None for c in cap_atoms], dtype=bool)
        has_names = np.array([bool(x) for x in names], dtype=bool)
        has_label_atoms = np.array([bool(x) for x in label_atoms], dtype=bool)
        return {"lab": lab, "known": known, "dist": dist, "sizes": sizes, "shape": shape, "cap": cap_atoms,
                "label_atoms": label_atoms, "names": names, "metric": metric, "height": height,
                "class_count": np.array([counts[g] for g in groups]),
                "has_cap": has_cap, "has_names": has_names, "has_label_atoms": has_label_atoms}

    return scene.cache.slot(_FEATURES, mk)


def _balanced_distances(scene: Scene) -> np.ndarray | None:
    """Colour-name distances of the wall-balanced colours (:func:`_wall_balanced`; cached per scene, made on
    the first colour word): None when the colours are the objects' own or the scene has no wall colour."""

    def mk() -> np.ndarray | None:
        f = _features(scene)
        known = f["known"]
        if scene.conv.colours_reliable or not known.any():
            return None
        balanced = _wall_balanced(scene, np.asarray(scene.colors, float).reshape(scene.n, 3), known)
        if balanced is None:
            return None
        out = np.full((scene.n, len(_NAME_LIST)), np.nan)
        out[known] = _name_distances(_linear_to_lab(balanced[known]))
        return out

    return scene.cache.slot(_BALANCED, mk)


def _text_atoms(text: str) -> set[str]:
    """Attribute atoms mentioned in a free text (caption / label)."""
    toks = re.findall(r"[a-z]+", text.lower().replace("-", " "))
    out: set[str] = set()
    i = 0
    while i < len(toks):
        if i + 1 < len(toks):
            pair = f"{toks[i]} {toks[i + 1]}"
            if pair in SYNONYMS:
                out.add(SYNONYMS[pair])
                i += 2
                continue
            c0 = _canon_token(toks[i])
            c1 = _canon_token(toks[i + 1])
            if c0 in LIGHTNESS_WORDS and c1 is not None and f"{c0} {c1}" in COLOR_WORDS:
                combo = f"{c0} {c1}"
                out.update({combo, c1})
                base = next(b for nm, b, _ in _PALETTE if nm == combo)
                out.add(base)
                i += 2
                continue
        c = _canon_token(toks[i])
        if c is not None and c not in LIGHTNESS_WORDS:  # "light" alone in text is usually a lamp
            out.add(c)
            if c in COLOR_WORDS:
                out.add(next(b for nm, b, _ in _PALETTE if nm == c))
        i += 1
    return out


# ------------------------------------------------------------------------------------- scoring
def _atom_scores(scene: Scene, rows: np.ndarray, atom: str) -> np.ndarray:
    f = _features(scene)
    rows = np.asarray(rows, dtype=np.int64)
    if atom in COLOR_WORDS or atom in COLOR_BASES:
        out = np.full(len(rows), UNKNOWN)
        known = f["known"][rows]
        if known.any():
            fam = _family(atom)
            wb = _balanced_distances(scene)
            readings = [f["dist"]] + ([wb] if wb is not None else [])
            acc = np.zeros(int(known.sum()))
            for d in readings:  # a scan's colour: the mean of its raw and its wall-balanced reading
                dist = d[rows][known]
                d_word = dist[:, fam].min(axis=1)
                d_best = dist.min(axis=1)
                # mostly "is this the best name", plus a small closeness term that orders equally named objects
                acc += 0.85 * np.exp(-np.maximum(0.0, d_word - d_best) / _COLOR_TAU) + 0.15 * np.exp(
                    -d_word / _COLOR_TAU2
                )
            out[known] = acc / len(readings)
        buckets = _BUCKETS.get(atom)
        text = f["has_cap"][rows] | (f["has_names"][rows] if buckets else False)
        for j in np.flatnonzero(text).tolist():  # rows without names or caption keep the colour score
            k = int(rows[j])
            names = f["names"][k]
            if names and buckets:
                hit = [p for p, nm in enumerate(names) if nm in buckets]
                out[j] = (1.0 if hit[0] == 0 else 0.9) if hit else min(out[j], 0.35)
            cap = f["cap"][k]
            if cap is not None:
                if atom in cap:
                    out[j] = 1.0
                elif cap & (COLOR_WORDS | COLOR_BASES):
                    out[j] = min(out[j], 0.5)
        return out
    if atom in LIGHTNESS_WORDS:
        L = f["lab"][rows, 0]
        s = _sig((L - 62) / 7) if atom == "light" else _sig((38 - L) / 7)
        return np.where(np.isnan(L), UNKNOWN, s)
    if atom in SIZE_WORDS:
        base = f["sizes"][atom][rows].copy()
    elif atom in SHAPE_WORDS or atom in STATE_WORDS:
        base = f["shape"][atom][rows].copy()
    elif atom in MATERIAL_WORDS:
        base = np.array([UNKNOWN if f["cap"][k] is None else 0.1 for k in rows])
    else:
        raise UnknownAttributeError(atom)
    for j in np.flatnonzero(f["has_cap"][rows] | f["has_label_atoms"][rows]).tolist():
        k = int(rows[j])
        cap = f["cap"][k]
        if (cap is not None and atom in cap) or atom in f["label_atoms"][k]:
            base[j] = max(base[j], 1.0 if atom in MATERIAL_WORDS or atom == "round" else 0.95)
    return np.clip(base, 0.0, 1.0)


def attribute_score(scene: Scene, rows: ArrayLike, word: str) -> np.ndarray:
    """Scores in [0, 1] of how well each row's object matches an attribute word / phrase.

    Raises UnknownAttributeError (a ValueError) naming the word and the accepted vocabulary.
    """
    atoms = parse_attribute(word)
    if atoms is None:
        raise UnknownAttributeError(f"unknown attribute {word!r}; accepted: {vocabulary_summary()}")
    rows = np.asarray(rows, dtype=np.int64).reshape(-1)
    out = np.ones(len(rows))
    for a in atoms:
        out *= _atom_scores(scene, rows, a)
    return out


def attribute_evident(scene: Scene, word: str) -> bool:
    """Can this scene tell its objects apart by ``word``? False for a phrase made only of material / style
    words ("wooden", "leather") when no caption or label of the scene names them: every object would get
    the same "unknown" score, and ranking on it would pick an arbitrary one."""
    atoms = parse_attribute(word)
    if not atoms or not all(a in MATERIAL_WORDS for a in atoms):
        return True
    f = _features(scene)
    return any(c is not None and a in c for a in atoms for c in f["cap"]) or any(
        a in la for a in atoms for la in f["label_atoms"])


def _size_word(v: float, large: str, small: str) -> str:
    return large if v >= MATCH else (small if v <= 1 - MATCH else "medium")


def _nearest_names(f: dict[str, Any], rows: np.ndarray) -> list[int]:
    """Per row, the index in ``_NAME_LIST`` of the palette name nearest its colour (np.nanargmin per row)."""
    dist = f["dist"][rows]
    return np.where(np.isnan(dist), np.inf, dist).argmin(axis=1).tolist() if len(rows) else []


def summary_words(scene: Scene, rows: ArrayLike) -> tuple[list[str | None], list[str], list[str]]:
    """The ``color``, ``size`` and ``height`` words ``object_attributes`` gives ``rows``, without building
    the whole-scene summary (its per-colour scores)."""
    f = _features(scene)
    rows = np.asarray(rows, dtype=np.int64).reshape(-1)
    nearest = _nearest_names(f, rows)
    known = f["known"][rows].tolist()
    big = f["sizes"]["big"][rows].tolist()
    tall = f["sizes"]["tall"][rows].tolist()
    colour: list[str | None] = []
    for j, k in enumerate(rows.tolist()):
        names = f["names"][k]
        colour.append(names[0] if names else (_NAME_LIST[nearest[j]] if known[j] else None))
    return colour, [_size_word(v, "big", "small") for v in big], [_size_word(v, "tall", "short") for v in tall]


def object_attributes(scene: Scene) -> list[dict[str, Any]]:
    """Per-object attribute summary (cached per scene): colour name(s), size / height words, shape hints."""

    def mk() -> list[dict[str, Any]]:
        f = _features(scene)
        n = scene.n
        rows = np.arange(n)
        shape_words = sorted(SHAPE_WORDS)
        # (word, object) -> score >= MATCH, as nested lists (one row per object)
        colour_ok = (np.stack([_atom_scores(scene, rows, w) for w in _NAME_LIST]) >= MATCH).T.tolist() if n else []
        shape_ok = (np.stack([_atom_scores(scene, rows, w) for w in shape_words]) >= MATCH).T.tolist() if n else []
        colour, size, height_w = summary_words(scene, rows)
        known = f["known"].tolist()
        nearest = _nearest_names(f, rows)
        ids = scene.ids.tolist()
        metric = f["metric"].tolist()
        height = f["height"].tolist()
        class_count = f["class_count"].tolist()
        out = []
        for k in range(n):
            names = f["names"][k]
            primary = _NAME_LIST[nearest[k]] if known[k] else None
            colours = list(dict.fromkeys(
                [nm for nm in names]
                + ([primary] if primary else [])
                + [w for w, ok in zip(_NAME_LIST, colour_ok[k], strict=True) if ok]
            ))
            cap = f["cap"][k]
            out.append({
                "id": int(ids[k]),
                "label": scene.labels[k],
                "color": colour[k],
                "colors": colours,
                "rgb": None if not known[k] else [int(round(x)) for x in scene.colors[k]],
                "size": size[k],
                "height": height_w[k],
                "shape": [w for w, ok in zip(shape_words, shape_ok[k], strict=True) if ok],
                "materials": sorted((cap or set()) & MATERIAL_WORDS | (f["label_atoms"][k] & MATERIAL_WORDS)),
                "caption_words": sorted(cap) if cap else [],
                "size_metric": round(float(metric[k]), 4),
                "height_m": round(float(height[k]), 3),
                "same_class_count": int(class_count[k]),
            })
        return out

    return scene.cache.slot(_SUMMARY, mk)


__all__ = [
    "MATCH",
    "UnknownAttributeError",
    "attribute_evident",
    "attribute_score",
    "attribute_vocabulary",
    "color_name",
    "is_attribute_word",
    "is_comparative",
    "object_attributes",
    "parse_attribute",
    "srgb_to_lab",
    "summary_words",
]

