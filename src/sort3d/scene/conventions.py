"""Dataset conventions: the few places where datasets define a relation differently, decided once.

A :class:`Conventions` value is set on every :class:`~sort3d.scene.model.Scene` by its loader (or
derived from the scene's ``dataset`` name when a scene is built in code). Relations read these fields;
nothing else looks at the dataset name.

- ``box``: the box that tightly bounds an object's points. IRef-VLA / VLA-3D store one yaw box that is
  a minimum-area rectangle of the points (never looser than the AABB); ScanNet / Sr3D / Nr3D take the
  axis-aligned box from the points while the Scan2CAD oriented box is a fitted CAD model.
- ``size_metric`` / ``size_ref``: what "big" / "small" measure (IRef-VLA: the largest face area,
  SORT3D's measure; ScanNet: ``apparent``, the box volume, but the largest face for a class of flat
  objects such as windows and pictures, whose scanned depth is noise; native maps: the box volume) and
  the typical size of a lone object.
- ``near_rule``: "surface" (gap between box surfaces, adaptive 0.5-1 m threshold) or "centre"
  (IRef-VLA: 3-D centre distance, near below 1 % of the region volume in metres).
- ``group_by_region``: relative attributes ("the big chair") compare an object with the objects of its
  class in the same region (IRef-VLA regions are rooms of a house) instead of the whole scene.
- ``map_complete``: does the map list every object a request may mention? Maps made for grounding
  (IRef-VLA, a robot's semantic map, native scenes) do, so a missing anchor means "not here";
  ground-truth instance annotations of scans (ScanNet) leave many small things unlabelled.
- ``colours_reliable``: are the RGB colours the objects' colours (a mapper's, a designer's), or only
  the mean colour of scanned points (ScanNet), greyish and brownish under indoor light?
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

BoxKind = Literal["aabb", "obb"]
SizeMetric = Literal["volume", "largest_face", "apparent"]
NearRule = Literal["surface", "centre"]


@dataclass(frozen=True)
class Conventions:
    name: str
    box: BoxKind
    size_metric: SizeMetric
    size_ref: float  # typical size of a lone object in the metric's unit (m^3 or m^2)
    near_rule: NearRule
    group_by_region: bool
    map_complete: bool = True
    colours_reliable: bool = True


SCANNET = Conventions("scannet", box="aabb", size_metric="apparent", size_ref=0.2, near_rule="surface",
                      group_by_region=False, map_complete=False, colours_reliable=False)
#: native scenes (a robot's map, the demo): ScanNet's geometry rules, but a complete map with real colours
NATIVE = Conventions("native", box="aabb", size_metric="volume", size_ref=0.1, near_rule="surface",
                     group_by_region=False, map_complete=True, colours_reliable=True)
IREFVLA = Conventions("irefvla", box="obb", size_metric="largest_face", size_ref=0.25, near_rule="centre",
                      group_by_region=True)

_IREF_NAMES = ("iref", "vla")
_SCAN_NAMES = ("scannet", "referit3d", "sr3d", "nr3d", "scanrefer")


def conventions_for(dataset: str | None) -> Conventions:
    """The conventions of a dataset name: IRef-VLA / VLA-3D names ("irefvla", "vla3d", ...) get the
    IRef-VLA rules, scanned datasets (ScanNet and the ReferIt3D / ScanRefer sets on it) the ScanNet
    ones, every other (native) scene the native ones."""
    name = (dataset or "").lower()
    if any(k in name for k in _IREF_NAMES):
        return IREFVLA
    return SCANNET if any(k in name for k in _SCAN_NAMES) else NATIVE
