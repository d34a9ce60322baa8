"""Attributes without a VLM: colour naming, synonyms, relative size, shapes, captions, filter_attributes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sort3d.scene.attributes import (
    MATCH,
    UnknownAttributeError,
    attribute_score,
    attribute_vocabulary,
    color_name,
    is_attribute_word,
    object_attributes,
    parse_attribute,
    srgb_to_lab,
)
from sort3d.scene.io import load_demo_scene, load_scene
from sort3d.scene.model import make_scene
from sort3d.toolbox.registry import ToolError, call_tool

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.mark.parametrize(
    "rgb,name",
    [
        ((255, 0, 0), "red"), ((0, 160, 0), "green"), ((0, 0, 255), "blue"), ((255, 255, 0), "yellow"),
        ((255, 140, 0), "orange"), ((128, 0, 128), "purple"), ((255, 150, 190), "pink"),
        ((255, 255, 255), "white"), ((0, 0, 0), "black"), ((128, 128, 128), "gray"),
        ((200, 200, 200), "light gray"), ((60, 60, 60), "dark gray"), ((145, 146, 139), "gray"),
        ((139, 69, 19), "brown"), ((160, 82, 45), "brown"), ((128, 112, 94), "brown"),
        ((70, 40, 20), "dark brown"), ((210, 180, 140), "beige"), ((222, 205, 170), "beige"),
        ((150, 190, 230), "light blue"), ((20, 30, 100), "dark blue"),
    ],
)
def test_color_names(rgb, name):
    assert color_name(rgb) == name


def test_color_name_unknown_and_lab():
    assert color_name([np.nan, np.nan, np.nan]) is None
    lab = srgb_to_lab(np.array([[255, 255, 255], [0, 0, 0]]))
    assert np.allclose(lab[0], [100, 0, 0], atol=0.05) and np.allclose(lab[1], [0, 0, 0], atol=1e-6)


@pytest.mark.parametrize(
    "word,atoms",
    [
        ("grey", ["gray"]), ("Light-Grey", ["light gray"]), ("tan", ["beige"]), ("large", ["big"]),
        ("little", ["small"]), ("tiny", ["small"]), ("huge", ["big"]), ("high", ["high"]), ("low", ["low"]), ("higher", ["high"]),
        ("biggest", ["big"]), ("reddish", ["red"]), ("very large", ["big"]), ("big brown", ["big", "brown"]),
        ("dark pink", ["pink", "dark"]), ("navy blue", ["navy"]), ("gray-colored", ["gray"]),
        ("wood", ["wooden"]), ("circular", ["round"]),
    ],
)
def test_parse_attribute_synonyms(word, atoms):
    assert parse_attribute(word) == atoms
    assert is_attribute_word(word)


@pytest.mark.parametrize("word", ["sparkly", "", "  ", "chair", "big sparkly"])
def test_unknown_words(word):
    assert not is_attribute_word(word)
    s = make_scene("s", [{"id": 1, "label": "chair", "center": [0, 0, 0], "size": [1, 1, 1]}])
    with pytest.raises(UnknownAttributeError, match="unknown attribute"):
        attribute_score(s, [0], word)


def test_vocabulary_lists_categories():
    v = attribute_vocabulary()
    assert "brown" in v["color"] and "light gray" in v["color"] and "big" in v["size"] and "long" in v["shape"]
    assert "grey" in v["synonyms"] and "tallest" in v["synonyms"]


def chairs():
    return make_scene("s", [
        {"id": 1, "label": "chair", "center": [0, 0, 0.4], "size": [0.4, 0.4, 0.8], "color": [120, 80, 40]},
        {"id": 2, "label": "chair", "center": [2, 0, 0.5], "size": [0.7, 0.7, 1.0], "color": [30, 30, 30]},
        {"id": 3, "label": "chair", "center": [4, 0, 0.45], "size": [0.5, 0.5, 0.9], "color": [200, 30, 30]},
        {"id": 4, "label": "table", "center": [6, 0, 0.4], "size": [2.0, 0.5, 0.8], "color": [240, 240, 240]},
        {"id": 5, "label": "cup", "center": [6, 0, 0.85], "size": [0.08, 0.08, 0.1], "color": [0, 0, 255]},
    ])


def test_relative_size_within_class():
    s = chairs()
    rows = np.array([0, 1, 2])
    big = attribute_score(s, rows, "big")
    assert np.argmax(big) == 1 and np.argmin(big) == 0
    assert big[1] >= MATCH and big[0] < 1 - MATCH
    small = attribute_score(s, rows, "small")
    assert np.allclose(small, 1 - big)
    tall = attribute_score(s, rows, "tallest")
    assert list(np.argsort(-tall)) == [1, 2, 0]
    assert np.allclose(attribute_score(s, rows, "large"), big)


def test_size_of_flat_objects_is_their_face_in_scans():
    # two windows: the first has the larger face, the second the deeper (sill, curtain) and larger box
    objs = [
        {"id": 1, "label": "window", "center": [0, 0, 1.5], "size": [2.4, 0.3, 1.7]},
        {"id": 2, "label": "window", "center": [4, 0, 1.5], "size": [2.2, 0.8, 1.7]},
        {"id": 3, "label": "chair", "center": [0, 2, 0.55], "size": [0.5, 0.5, 1.1]},
        {"id": 4, "label": "chair", "center": [2, 2, 0.35], "size": [0.7, 0.7, 0.7]},
    ]
    scan = make_scene("s", objs, dataset="scannet")
    assert scan.conv.size_metric == "apparent"
    big = attribute_score(scan, [0, 1], "large")
    assert big[0] > MATCH > big[1]
    # a bulky class is still compared on its volume (0.275 vs 0.343 m^3; by its face the first is larger)
    chairs = attribute_score(scan, [2, 3], "big")
    assert chairs[1] > MATCH > chairs[0]
    # native maps keep the volume
    native = make_scene("s", objs)
    assert attribute_score(native, [0, 1], "large")[1] > MATCH


def test_high_low_use_the_top_height():
    s = make_scene("s", [
        {"id": 1, "label": "shelf", "center": [0, 0, 0.3], "size": [1.0, 0.3, 0.3]},
        {"id": 2, "label": "shelf", "center": [0, 0, 1.8], "size": [1.0, 0.3, 0.3]},
        {"id": 3, "label": "floor", "center": [0, 0, -0.01], "size": [4, 4, 0.02]},
    ])
    high = attribute_score(s, [0, 1], "higher")
    assert high[1] > MATCH > high[0]
    assert np.allclose(attribute_score(s, [0, 1], "lowest"), 1 - high)
    assert np.allclose(attribute_score(s, [0, 1], "tall"), [0.5, 0.5])  # same box height


def test_absolute_fallback_when_alone():
    s = chairs()
    big = attribute_score(s, [3, 4], "big")  # the table and the cup are alone in their class
    assert big[0] > 0.7 and big[1] < 0.3


def test_shapes():
    s = make_scene("s", [
        {"id": 1, "label": "bench", "center": [0, 0, 0.2], "size": [2.0, 0.4, 0.45]},
        {"id": 2, "label": "board", "center": [2, 0, 0.01], "size": [1.0, 0.9, 0.02]},
        {"id": 3, "label": "box", "center": [4, 0, 0.25], "size": [0.5, 0.5, 0.5]},
        {"id": 4, "label": "pole", "center": [6, 0, 1.0], "size": [0.05, 0.05, 2.0]},
    ])
    rows = np.arange(4)
    assert np.argmax(attribute_score(s, rows, "long")) == 0
    assert np.argmax(attribute_score(s, rows, "flat")) == 1
    assert attribute_score(s, rows, "cube")[2] == 1.0 and attribute_score(s, rows, "cube")[0] == 0.0
    assert attribute_score(s, rows, "thin")[3] == 1.0
    assert attribute_score(s, rows, "square")[2] == 1.0 and attribute_score(s, rows, "square")[0] == 0.0


def test_misspelt_colour_words():
    assert parse_attribute("bronw") == ["brown"] and parse_attribute("balck") == ["black"]
    assert parse_attribute("yello") == ["yellow"] and parse_attribute("biege") == ["beige"]
    assert parse_attribute("dark bronw") == ["dark brown"] and parse_attribute("redish") == ["red"]
    for word in ("back", "brow", "while", "bed", "lack", "whit"):  # real words (or too short to tell) stay
        assert parse_attribute(word) is None, word


def test_skinny_is_narrow_not_thin():
    """"the tall skinny cabinet": skinny / slim / slender say the object is narrow for its height; "thin"
    stays the smallest dimension (a thin board)."""
    s = make_scene("s", [
        {"id": 1, "label": "cabinet", "center": [0, 0, 0.9], "size": [0.4, 0.5, 1.8]},
        {"id": 2, "label": "cabinet", "center": [3, 0, 0.9], "size": [0.06, 1.2, 1.8]},
    ])
    for word in ("skinny", "slim", "slender"):
        sk = attribute_score(s, [0, 1], word)
        assert sk[0] > sk[1], word
    assert np.allclose(attribute_score(s, [0, 1], "skinny"), attribute_score(s, [0, 1], "narrow"))
    th = attribute_score(s, [0, 1], "thin")
    assert th[1] > th[0]


def test_square_is_the_main_face():
    """"the square pillow" standing up: its largest face is square, its footprint is not; a tall cabinet with
    a square footprint is not square."""
    s = make_scene("s", [
        {"id": 1, "label": "pillow", "center": [0, 0, 0.5], "size": [0.15, 0.5, 0.48]},
        {"id": 2, "label": "pillow", "center": [1, 0, 0.5], "size": [0.15, 0.6, 0.3]},
        {"id": 3, "label": "cabinet", "center": [3, 0, 0.9], "size": [0.5, 0.5, 1.8]},
    ])
    sq = attribute_score(s, [0, 1, 2], "square")
    assert sq[0] >= MATCH > sq[1]
    assert sq[2] < MATCH
    assert attribute_score(s, [2], "round")[0] == 0.8  # round-ish stays a square footprint


def test_colour_scores_and_light_dark():
    s = chairs()
    rows = np.arange(5)
    assert np.argmax(attribute_score(s, rows, "brown")) == 0
    assert np.argmax(attribute_score(s, rows, "black")) == 1
    assert np.argmax(attribute_score(s, rows, "red")) == 2
    assert np.argmax(attribute_score(s, rows, "white")) == 3
    assert attribute_score(s, rows, "blue")[4] > 0.85
    assert attribute_score(s, [3], "light")[0] > 0.9 and attribute_score(s, [1], "dark")[0] > 0.9
    # base words accept their variants: light gray counts as gray
    g = make_scene("g", [{"id": 1, "label": "x", "center": [0, 0, 0], "size": [1, 1, 1], "color": [195, 195, 195]}])
    assert attribute_score(g, [0], "gray")[0] > 0.85 and attribute_score(g, [0], "light gray")[0] > 0.85
    assert attribute_score(g, [0], "dark gray")[0] < MATCH


def _pillows_under_warm_light(dataset=None, walls=True):
    wall = [160, 140, 110]  # white walls scanned under a warm, dim light
    objs = [
        {"id": 3, "label": "pillow", "center": [0, 0, 0.5], "size": [0.5, 0.2, 0.4], "color": wall},
        {"id": 4, "label": "pillow", "center": [1, 0, 0.5], "size": [0.5, 0.2, 0.4], "color": [150, 150, 150]},
    ]
    if walls:
        objs += [
            {"id": 1, "label": "wall", "center": [0, -2, 1.3], "size": [6, 0.1, 2.6], "color": wall},
            {"id": 2, "label": "wall", "center": [-3, 0, 1.3], "size": [0.1, 4, 2.6], "color": wall},
        ]
    return make_scene("s", objs, dataset=dataset) if dataset else make_scene("s", objs)


def test_scanned_colours_are_seen_against_the_walls():
    # raw, the pillow the colour of the walls reads beige-brown, less white than the gray one; seen against
    # the walls (white under that light) it is the white one
    native = _pillows_under_warm_light()
    raw = attribute_score(native, [0, 1], "white")
    assert raw[1] > raw[0] and raw[0] < 0.1
    scan = _pillows_under_warm_light("scannet")
    white = attribute_score(scan, [0, 1], "white")
    assert white[0] > white[1] and white[0] > 0.45
    r = call_tool(scan, "filter_attributes", {"target": "pillow", "attributes": ["white"]})
    assert r.ids[0] == 3
    # "light" / "dark" stay on the raw lightness
    assert np.allclose(attribute_score(scan, [0, 1], "dark"), attribute_score(native, [0, 1], "dark"))
    # a scan without walls has nothing to judge the light by: the raw reading
    bare = _pillows_under_warm_light("scannet", walls=False)
    assert np.allclose(attribute_score(bare, [0, 1], "white"), raw)


def test_unknown_colour_is_uncertain():
    s = make_scene("s", [{"id": 1, "label": "x", "center": [0, 0, 0], "size": [1, 1, 1]}])
    assert attribute_score(s, [0], "red")[0] == pytest.approx(0.3)


def test_captions_count():
    s = make_scene("s", [
        {"id": 1, "label": "chair", "center": [0, 0, 0.4], "size": [0.5, 0.5, 0.8], "color": [40, 60, 200],
         "caption": "A red wooden chair with a round seat."},
        {"id": 2, "label": "chair", "center": [2, 0, 0.4], "size": [0.5, 0.5, 0.8], "color": [40, 60, 200],
         "caption": "a blue plastic chair"},
        {"id": 3, "label": "chair", "center": [4, 0, 0.4], "size": [0.5, 0.5, 0.8], "color": [40, 60, 200]},
    ])
    rows = np.arange(3)
    assert attribute_score(s, rows, "red").tolist()[0] == 1.0  # caption wins over the blue RGB
    assert attribute_score(s, rows, "blue")[0] <= 0.5 and attribute_score(s, rows, "blue")[1] == 1.0
    wood = attribute_score(s, rows, "wood")
    assert wood.tolist() == pytest.approx([1.0, 0.1, 0.3])
    assert attribute_score(s, rows, "round")[0] == 1.0
    attrs = object_attributes(s)
    assert attrs[0]["materials"] == ["wooden"] and "red" in attrs[0]["caption_words"]
    assert object_attributes(s) is attrs  # cached per scene


def test_irefvla_colour_names_are_honoured():
    s = make_scene("s", [
        {"id": 1, "label": "sofa", "center": [0, 0, 0.4], "size": [2, 1, 0.8], "color": [105, 105, 105]},
        {"id": 2, "label": "sofa", "center": [3, 0, 0.4], "size": [2, 1, 0.8], "color": [105, 105, 105]},
    ])
    s.color_names[0] = ["maroon", "gray"]
    rows = np.arange(2)
    assert attribute_score(s, rows, "maroon")[0] == 1.0 and attribute_score(s, rows, "maroon")[1] < MATCH
    assert attribute_score(s, rows, "gray")[0] == pytest.approx(0.9)
    assert attribute_score(s, rows, "red")[0] >= MATCH  # maroon is a red
    assert attribute_score(s, rows, "brown")[0] <= 0.35
    assert object_attributes(s)[0]["color"] == "maroon"


def test_irefvla_scene_attributes():
    folder = SHARED / "irefvla" / "ARKitScenes" / "47204840"
    if not folder.exists():
        pytest.skip(f"shared data not available: {folder}")
    s = load_scene(folder)
    rows = np.flatnonzero([lab == "table" for lab in s.labels])
    small = attribute_score(s, rows, "small")
    # IRef-VLA ranks size by the largest face area
    face = np.max(np.stack([s.obb_size[rows, 0] * s.obb_size[rows, 1], s.obb_size[rows, 0] * s.obb_size[rows, 2],
                            s.obb_size[rows, 1] * s.obb_size[rows, 2]]), axis=0)
    assert np.argmax(small) == np.argmin(face)


# --------------------------------------------------------------------------------------- the tool
def test_filter_attributes_tool_orders_and_explains():
    s = chairs()
    r = call_tool(s, "filter_attributes", {"target": "chair", "attributes": ["big", "black"]})
    assert r.ids[0] == 2 and sorted(r.ids) == [1, 2, 3]
    assert r.evidence[0]["holds"] is True and r.evidence[1]["holds"] is False
    assert set(r.evidence[0]) >= {"score_big", "score_black", "combined", "color", "holds"}
    assert r.scores == sorted(r.scores, reverse=True)
    assert "chair 2" in r.message
    r2 = call_tool(s, "filter_attributes", {"target": [1, 3], "attributes": ["red"]})
    assert r2.ids == [3, 1]


def test_a_word_every_target_has_does_not_rank_them():
    """"the big brown chair" among brown chairs: brown is shared, so the size decides (not how close each
    brown is to the palette's brown)."""
    s = make_scene("s", [
        {"id": 1, "label": "chair", "center": [0, 0, 0.4], "size": [0.4, 0.4, 0.8], "color": [130, 85, 50]},
        {"id": 2, "label": "chair", "center": [2, 0, 0.5], "size": [0.7, 0.7, 1.0], "color": [105, 75, 55]},
        {"id": 3, "label": "chair", "center": [4, 0, 0.45], "size": [0.5, 0.5, 0.9], "color": [120, 88, 60]},
    ])
    r = call_tool(s, "filter_attributes", {"target": "chair", "attributes": ["brown"]})
    assert all(e["holds"] for e in r.evidence) and len(set(r.scores)) == 1
    r2 = call_tool(s, "filter_attributes", {"target": "chair", "attributes": ["big", "brown"]})
    assert r2.ids[0] == 2 and r2.evidence[0]["score_brown"] < max(e["score_brown"] for e in r2.evidence)
    # one target alone keeps its score (nothing to tell apart)
    r3 = call_tool(s, "filter_attributes", {"target": [1], "attributes": ["brown"]})
    assert r3.scores[0] == pytest.approx(float(attribute_score(s, [0], "brown")[0]))


def test_a_comparative_still_compares_when_every_target_has_the_attribute():
    s = make_scene("s", [
        {"id": 1, "label": "chair", "center": [0, 0, 0.4], "size": [0.5, 0.5, 0.8], "color": [60, 50, 45]},
        {"id": 2, "label": "chair", "center": [2, 0, 0.4], "size": [0.5, 0.5, 0.8], "color": [20, 20, 22]},
    ])
    assert (attribute_score(s, [0, 1], "dark") >= MATCH).all()  # both read dark
    r = call_tool(s, "filter_attributes", {"target": "chair", "attributes": ["darker"]})
    assert r.ids[0] == 2 and r.scores[0] > r.scores[1]
    r2 = call_tool(s, "filter_attributes", {"target": "chair", "attributes": ["dark"]})
    assert r2.scores[0] == r2.scores[1]  # the plain word does not rank them


def test_filter_attributes_errors():
    s = chairs()
    with pytest.raises(ToolError, match=r"unknown attribute word\(s\) \['sparkly'\]; accepted: colours"):
        call_tool(s, "filter_attributes", {"target": "chair", "attributes": ["sparkly"]})
    with pytest.raises(ToolError, match="at least one attribute word"):
        call_tool(s, "filter_attributes", {"target": "chair", "attributes": []})
    with pytest.raises(ToolError, match="invalid arguments for filter_attributes"):
        call_tool(s, "filter_attributes", {"target": "chair", "attributes": "red"})
    with pytest.raises(ToolError, match="no object labelled 'lamp'"):
        call_tool(s, "filter_attributes", {"target": "lamp", "attributes": ["red"]})


def test_demo_scene_attribute_cases():
    s = load_demo_scene()
    r = call_tool(s, "filter_attributes", {"target": "pillow", "attributes": ["yellow"]})
    assert s.label_of(r.ids[0]) == "pillow" and r.evidence[0]["holds"] and not r.evidence[1]["holds"]
    r = call_tool(s, "filter_attributes", {"target": "table", "attributes": ["white"]})
    assert r.evidence[0]["holds"] and r.evidence[0]["color"] == "white"
    r = call_tool(s, "filter_attributes", {"target": "lamp", "attributes": ["tall"]})
    assert s.captions[s.index_of(r.ids[0])] == "a tall black floor lamp"


def _naive_relative(values, groups, ref, tau):
    v = np.maximum(np.round(np.asarray(values, float), 9), 1e-9)
    out = np.empty(len(v))
    for g in set(groups):
        r = np.array([k for k, x in enumerate(groups) if x == g])
        if len(r) == 1:
            out[r] = 1 / (1 + np.exp(-np.log(v[r] / ref) / tau))
            continue
        vals = v[r]
        ranks = np.array([(vals < x).sum() + ((vals == x).sum() - 1) / 2 for x in vals])
        pct = ranks / (len(r) - 1)
        out[r] = 0.6 * pct + 0.4 / (1 + np.exp(-np.log(vals / np.median(vals)) / 0.2))
    return out


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([0.1, 0.5, 1.0, 2.0, 3.3]), st.integers(0, 3)), min_size=1, max_size=12))
def test_relative_scores_match_naive_definition(items):
    from sort3d.scene.attributes import _relative

    values = [v for v, _ in items]
    groups = [(0, f"c{g}") for _, g in items]
    assert np.allclose(_relative(values, groups, 0.5, 0.7), _naive_relative(values, groups, 0.5, 0.7))


def _doors():
    """Three doors in a wall along x: two closed (flat in the wall, full height), one swung open (its box deep
    for its width and, scanned edge-on, shorter); a shelf (does not open) and a door frame."""
    return make_scene("doors", [
        {"id": 1, "label": "door", "center": [0, 0, 1.05], "size": [0.9, 0.1, 2.1]},
        {"id": 2, "label": "door", "center": [2, 0.3, 0.85], "size": [0.6, 0.55, 1.7]},
        {"id": 3, "label": "door", "center": [4, 0, 1.05], "size": [0.9, 0.12, 2.1]},
        {"id": 4, "label": "shelf", "center": [6, 0, 1.0], "size": [0.9, 0.3, 2.0]},
        {"id": 5, "label": "shelf", "center": [8, 0, 1.0], "size": [0.9, 0.6, 2.0]},
        {"id": 6, "label": "doorframe", "center": [0, 0, 1.05], "size": [1.0, 0.2, 2.2]},
        {"id": 7, "label": "doorframe", "center": [2, 0, 1.05], "size": [1.0, 0.5, 2.2]},
    ])


def test_open_and_closed_doors():
    s = _doors()
    op = attribute_score(s, [0, 1, 2], "open")
    assert op[1] >= MATCH > max(op[0], op[2])
    cl = attribute_score(s, [0, 1, 2], "closed")
    assert min(cl[0], cl[2]) >= MATCH > cl[1]
    for word in ("ajar", "opened", "wide open", "slightly open"):
        assert parse_attribute(word) == ["open"], word
    assert parse_attribute("shut") == ["closed"]
    # a shelf or a door frame does not open: the word scores them all alike (it does not rank them)
    for rows in ([3, 4], [5, 6]):
        sc = attribute_score(s, rows, "open")
        assert sc[0] == sc[1] == 1.0
        assert np.all(attribute_score(s, rows, "closed") == 1.0)


def test_upright_is_taller_than_the_footprint():
    """"the upright pillow" stands on its edge; the other one lies flat."""
    s = make_scene("s", [
        {"id": 1, "label": "pillow", "center": [0, 0, 0.6], "size": [0.5, 0.2, 0.45]},
        {"id": 2, "label": "pillow", "center": [1, 0, 0.5], "size": [0.5, 0.45, 0.15]},
    ])
    up = attribute_score(s, [0, 1], "upright")
    assert up[0] >= MATCH > up[1]
    assert parse_attribute("standing up") == ["upright"]
