"""Regions and room parts that are not objects: "in the bathroom", "far from the kitchen", "in the middle
of the room".

A scan has no room segmentation, so a named region is read through the objects that make it that
region (``REGION_MARKERS``: a kitchen is where the refrigerator, stove and counters are; a bathroom where
the toilet, tub and shower are). "The sink in the bathroom" is the sink closest to the bathroom's
markers; "far from the kitchen" the one farthest from them. The target's own class never marks its
region ("the toilet in the bathroom" says nothing about which toilet). (Ranking "in the middle of the
room" by the distance to the room's or the floor's centre was tried and rejected: Nr3D +0.1, ScanRefer
-0.1 to -0.4 against the viewer's left-to-right middle.)
"""

from __future__ import annotations

from ..scene import labels as L
from ..scene.model import Scene

__all__ = ["REGION_MARKERS", "region_key", "region_marker_ids"]

REGION_MARKERS: dict[str, tuple[str, ...]] = {
    "bathroom": ("toilet", "bathtub", "shower", "shower curtain", "shower walls", "bathroom vanity",
                 "bathroom stall", "toilet paper dispenser", "towel rack"),
    "kitchen": ("refrigerator", "stove", "oven", "microwave", "dishwasher", "kitchen counter", "kitchen cabinet",
                "kitchen cabinets", "kitchen island", "range hood", "toaster", "kettle", "coffee maker"),
    "bedroom": ("bed", "nightstand", "dresser"),
    "office": ("desk", "office chair", "monitor", "computer tower"),
    "living": ("couch", "sofa", "tv", "coffee table"),
    "laundry": ("washing machine", "clothes dryer", "laundry basket", "laundry hamper"),
    "dining": ("dining table",),
}
_ALIASES = {"restroom": "bathroom", "washroom": "bathroom", "toilet room": "bathroom", "lounge": "living",
            "study": "office", "pantry": "kitchen", "seating": "living", "sitting": "living",
            "sleeping": "bedroom", "eating": "dining"}  # "the seating area", "the sleeping area"


def region_key(words: list[str]) -> str | None:
    """The region a room phrase names ("the kitchen area", "the living room"), or None ("the room")."""
    for w in words:
        w = w.lower()
        if w in REGION_MARKERS:
            return w
        if w in _ALIASES:
            return _ALIASES[w]
    return None


def region_marker_ids(scene: Scene, region: str, exclude_ids: list[int]) -> list[int]:
    """Ids of the objects that mark ``region`` in this scene, the target's own class excluded."""
    markers = {L.normalize(m) for m in REGION_MARKERS.get(region, ())}
    own = {L.normalize(scene.label_of(i)) for i in exclude_ids}
    return [int(scene.ids[k]) for k in range(scene.n)
            if (lab := L.normalize(scene.labels[k])) in markers and lab not in own]
