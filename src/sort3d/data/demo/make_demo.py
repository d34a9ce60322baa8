"""Generate the bundled demo scene ``demo_scene.json`` (deterministic; no randomness).

A 6 m x 5 m studio (living room + bedroom + office corner), z up, floor at z = 0:

- south wall (y = 0): the entrance door, a plant by the door, the TV on its stand;
- west wall (x = 0): the bed (head at the wall) with a nightstand and a lamp on each side, a picture
  above it, and the closet (with its closet door) in the north-west corner;
- north wall (y = 5): a window with curtains and the sofa under it (three pillows on it), a floor
  lamp, a clock; a plant and a reading chair in the north-east corner;
- east wall (x = 6): the bookshelf, a table next to it (laptop, chair), a window with a radiator, a
  trash can;
- middle: the dining table with three chairs (at different distances from the closet door), the
  coffee table on a rug in front of the sofa.

Run: ``python src/sort3d/data/demo/make_demo.py`` (writes demo_scene.json next to this file).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from sort3d.scene.freespace import estimate_free_space
from sort3d.scene.io import scene_from_dict, scene_to_dict

HALF_PI = math.pi / 2

# (label, center, size, extra); extra may hold heading (makes an oriented box), front (xy), color, caption
OBJECTS: list[tuple[str, tuple, tuple, dict]] = [
    # structure
    ("floor", (3.0, 2.5, -0.025), (6.0, 5.0, 0.05), {"color": (176, 136, 96)}),
    ("wall", (3.0, -0.05, 1.35), (6.2, 0.1, 2.7), {"color": (236, 234, 228)}),
    ("wall", (3.0, 5.05, 1.35), (6.2, 0.1, 2.7), {"color": (236, 234, 228)}),
    ("wall", (-0.05, 2.5, 1.35), (0.1, 5.0, 2.7), {"color": (236, 234, 228)}),
    ("wall", (6.05, 2.5, 1.35), (0.1, 5.0, 2.7), {"color": (236, 234, 228)}),
    ("ceiling", (3.0, 2.5, 2.725), (6.0, 5.0, 0.05), {"color": (245, 245, 243)}),
    # entrance
    ("door", (2.05, 0.03, 1.0), (0.9, 0.05, 2.0), {"color": (122, 82, 50), "front": (0, 1),
                                                   "caption": "a brown wooden entrance door"}),
    ("plant", (2.85, 0.3, 0.45), (0.4, 0.4, 0.9), {"color": (60, 125, 55)}),
    ("shoes", (1.3, 0.3, 0.06), (0.3, 0.3, 0.12), {"color": (35, 30, 30)}),
    # bedroom side (west)
    ("bed", (1.0, 1.85, 0.3), (2.0, 1.6, 0.6), {"heading": 0.0, "front": (1, 0), "color": (225, 225, 230),
                                                "caption": "a double bed with white sheets"}),
    ("blanket", (1.25, 1.85, 0.625), (1.3, 1.6, 0.05), {"color": (70, 90, 150)}),
    ("pillow", (0.3, 1.85, 0.68), (0.4, 0.7, 0.16), {"heading": 0.05, "color": (240, 240, 238)}),
    ("nightstand", (0.25, 0.75, 0.275), (0.45, 0.4, 0.55), {"front": (1, 0), "color": (95, 62, 38)}),
    ("nightstand", (0.25, 2.95, 0.275), (0.45, 0.4, 0.55), {"front": (1, 0), "color": (95, 62, 38)}),
    ("lamp", (0.25, 0.75, 0.8), (0.28, 0.28, 0.5), {"color": (238, 232, 210)}),
    ("lamp", (0.25, 2.95, 0.8), (0.28, 0.28, 0.5), {"color": (238, 232, 210)}),
    ("picture", (0.03, 1.85, 1.55), (0.03, 1.0, 0.7), {"color": (70, 110, 160)}),
    ("closet", (0.33, 4.15, 1.1), (1.6, 0.62, 2.2), {"heading": HALF_PI, "front": (1, 0),
                                                     "color": (232, 230, 222),
                                                     "caption": "a tall white closet"}),
    ("closet door", (0.665, 4.15, 1.05), (1.5, 0.04, 2.0), {"heading": HALF_PI, "front": (1, 0),
                                                            "color": (228, 226, 218)}),
    # dining area (middle)
    ("table", (2.6, 3.9, 0.375), (1.2, 0.8, 0.75), {"color": (178, 134, 90),
                                                    "caption": "a light brown wooden dining table"}),
    ("chair", (1.75, 3.9, 0.45), (0.45, 0.45, 0.9), {"heading": 0.0, "front": (1, 0), "color": (120, 78, 45),
                                                     "caption": "a wooden dining chair"}),
    ("chair", (3.45, 3.9, 0.45), (0.45, 0.45, 0.9), {"heading": math.pi, "front": (-1, 0),
                                                     "color": (120, 78, 45)}),
    ("chair", (2.6, 3.2, 0.45), (0.45, 0.45, 0.9), {"heading": HALF_PI, "front": (0, 1), "color": (120, 78, 45)}),
    ("bowl", (2.6, 3.9, 0.8), (0.25, 0.25, 0.1), {"color": (200, 60, 40)}),
    # living area (north)
    ("window", (4.3, 4.98, 1.5), (1.6, 0.06, 1.3), {"color": (190, 210, 228)}),
    ("curtain", (3.35, 4.94, 1.35), (0.3, 0.08, 2.3), {"color": (205, 190, 160)}),
    ("curtain", (5.25, 4.94, 1.35), (0.3, 0.08, 2.3), {"color": (205, 190, 160)}),
    ("sofa", (4.3, 4.42, 0.42), (2.2, 0.9, 0.84), {"heading": 0.0, "front": (0, -1), "color": (82, 82, 88),
                                                   "caption": "a dark gray fabric three-seat sofa"}),
    ("pillow", (3.6, 4.5, 0.93), (0.45, 0.16, 0.42), {"heading": 0.15, "color": (190, 40, 40)}),
    ("pillow", (4.3, 4.52, 0.93), (0.45, 0.16, 0.42), {"heading": 0.0, "color": (228, 205, 60)}),
    ("pillow", (5.0, 4.5, 0.93), (0.45, 0.16, 0.42), {"heading": -0.2, "color": (190, 40, 40)}),
    ("rug", (4.3, 3.55, 0.005), (2.4, 1.7, 0.01), {"color": (150, 45, 55)}),
    ("coffee table", (4.3, 3.5, 0.22), (1.1, 0.6, 0.44), {"color": (105, 70, 42),
                                                          "caption": "a low dark brown wooden coffee table"}),
    ("lamp", (3.0, 4.6, 0.8), (0.35, 0.35, 1.6), {"color": (30, 30, 32), "caption": "a tall black floor lamp"}),
    ("clock", (4.3, 4.97, 2.35), (0.3, 0.04, 0.3), {"color": (245, 245, 245)}),
    ("plant", (5.65, 4.55, 0.55), (0.5, 0.5, 1.1), {"color": (50, 130, 60), "caption": "a tall green potted plant"}),
    ("chair", (5.45, 3.45, 0.45), (0.7, 0.7, 0.9), {"heading": -2.4, "front": (-0.74, -0.67),
                                                    "color": (140, 90, 55),
                                                    "caption": "a brown leather reading armchair"}),
    # tv wall (south)
    ("tv stand", (4.3, 0.25, 0.25), (1.6, 0.45, 0.5), {"front": (0, 1), "color": (35, 35, 38)}),
    ("tv", (4.3, 0.25, 0.83), (1.2, 0.08, 0.66), {"front": (0, 1), "color": (20, 20, 22)}),
    # office corner (east)
    ("bookshelf", (5.8, 0.9, 0.95), (1.0, 0.36, 1.9), {"heading": HALF_PI, "front": (-1, 0),
                                                       "color": (110, 72, 44)}),
    ("books", (5.8, 0.9, 1.25), (0.8, 0.25, 0.25), {"heading": HALF_PI, "color": (150, 60, 50)}),
    ("table", (5.5, 1.95, 0.375), (0.9, 0.6, 0.75), {"heading": HALF_PI, "color": (240, 240, 236),
                                                     "caption": "a small white table"}),
    ("laptop", (5.5, 1.95, 0.76), (0.34, 0.24, 0.02), {"heading": 0.3, "color": (180, 182, 186),
                                                       "caption": "a silver laptop"}),
    ("chair", (4.95, 1.95, 0.45), (0.5, 0.5, 0.95), {"heading": 0.0, "front": (1, 0), "color": (40, 40, 45),
                                                     "caption": "a black office chair"}),
    ("window", (5.98, 2.0, 1.5), (0.06, 1.4, 1.3), {"color": (190, 210, 228)}),
    ("radiator", (5.92, 2.0, 0.35), (0.1, 1.0, 0.6), {"color": (240, 240, 240)}),
    ("trash can", (5.75, 2.75, 0.2), (0.3, 0.3, 0.4), {"color": (120, 122, 125)}),
    ("ceiling light", (3.0, 2.5, 2.64), (0.5, 0.5, 0.12), {"color": (250, 250, 245)}),
]


def build_dict() -> dict:
    objs = []
    for k, (label, c, s, extra) in enumerate(OBJECTS):
        o: dict = {"id": k, "label": label}
        if "heading" in extra:
            o["obb"] = {"center": list(c), "size": list(s), "heading": round(float(extra["heading"]), 6)}
        else:
            o["center"] = list(c)
            o["size"] = list(s)
        if "color" in extra:
            o["color_rgb"] = list(extra["color"])
        if "front" in extra:
            o["front"] = list(extra["front"])
        if "caption" in extra:
            o["caption"] = extra["caption"]
        objs.append(o)
    d = {"scene_id": "demo_studio", "dataset": "demo", "frame": "metres, z up, floor at z = 0", "objects": objs}
    scene = scene_from_dict(d, source="<demo>", estimate_free=False)
    scene.free_space = estimate_free_space(scene, resolution=0.1)
    scene.free_space_source = "estimated"
    out = scene_to_dict(scene)
    out["description"] = "sort3d demo: a 6 m x 5 m studio (living room, bedroom, dining and office corners)"
    return out


def main(path: Path | None = None) -> Path:
    path = path or Path(__file__).with_name("demo_scene.json")
    path.write_text(json.dumps(build_dict(), separators=(",", ":")) + "\n", encoding="utf-8")
    return path


if __name__ == "__main__":
    p = main()
    print(f"wrote {p}")
