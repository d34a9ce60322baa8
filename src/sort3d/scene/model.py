"""The scene model: every object attribute is a numpy array so relations vectorise.

Frame: metres, right-handed, z up. Each object has
- an axis-aligned box (``aabb_min`` / ``aabb_max``) — always present;
- an oriented box (``obb_center``, ``obb_size`` = local (l, w, h), ``obb_heading`` = yaw of local +x
  about +z). When the source has no oriented box it equals the axis-aligned box with heading 0;
  ``has_obb`` says which;
- a colour (mean RGB 0-255, NaN when unknown), optional caption, optional front direction (unit xy
  vector, NaN when unknown), optional NYU label and dominant colour names (IRef-VLA).
Scene-level: free-space points (M x 3) and regions.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import Any, Generic, TypeVar

import numpy as np

from .conventions import Conventions, conventions_for

T = TypeVar("T")


class Slot(Generic[T]):
    """The name and type of a derived value that a module above the geometry keeps on a scene (the
    free-space graph, default viewers, the noun index...). Declare one per value, at module level, in the
    module that owns it: ``GRAPH: Slot[FreeSpaceGraph | None] = Slot("free-space graph")``."""

    __slots__ = ("carry", "name", "uses_free_space")

    def __init__(self, name: str, uses_free_space: bool = False, carry: bool = False) -> None:
        self.name = name
        # dropped when only the free space changes (the object geometry keeps its derived values)
        self.uses_free_space = uses_free_space
        # offered to the next revision's builder (``SceneCache.inherited``), which may update it locally
        # instead of starting over (the free-space graph after an object edit)
        self.carry = carry

    def __repr__(self) -> str:
        return f"Slot({self.name!r})"


class SceneCache:
    """Derived values of one scene revision, each computed on first use.

    The geometry every relation shares is a named lazy field here; values owned by other modules are
    kept under their :class:`Slot`. A new cache replaces this one whenever the scene changes
    (:meth:`Scene.invalidate`), so nothing derived outlives the data it came from.
    """

    def __init__(self, scene: Scene) -> None:
        # a weak reference: no scene <-> cache cycle, so a dropped scene is freed at once (not by the
        # cyclic garbage collector, whose pauses would land in later queries)
        self._scene: Scene = weakref.proxy(scene)
        self._slots: dict[Slot[Any], Any] = {}
        self._inherited: dict[Slot[Any], Any] = {}

    @cached_property
    def aabb_center(self) -> np.ndarray:
        s = self._scene
        return (s.aabb_min + s.aabb_max) / 2.0

    @cached_property
    def aabb_size(self) -> np.ndarray:
        s = self._scene
        return s.aabb_max - s.aabb_min

    @cached_property
    def corners(self) -> np.ndarray:
        """(N, 8, 3) oriented-box corners (``geometry.obb_corners`` order)."""
        from .geometry import obb_corners

        s = self._scene
        return obb_corners(s.obb_center, s.obb_size, s.obb_heading)

    @cached_property
    def footprint_obb(self) -> np.ndarray:
        """(N, 4, 2) oriented footprints, counter-clockwise."""
        return self.corners[:, [3, 2, 1, 0], :2].copy()

    @cached_property
    def footprint_aabb(self) -> np.ndarray:
        """(N, 4, 2) axis-aligned footprints, counter-clockwise."""
        lo, hi = self._scene.aabb_min[:, :2], self._scene.aabb_max[:, :2]
        return np.stack([lo, np.stack([hi[:, 0], lo[:, 1]], 1), hi, np.stack([lo[:, 0], hi[:, 1]], 1)], axis=1)

    @cached_property
    def rect_obb(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) lower and upper corners of each oriented footprint's bounding rectangle."""
        fp = self.footprint_obb
        return fp.min(axis=1), fp.max(axis=1)

    @cached_property
    def polygons_obb(self) -> np.ndarray:
        """Shapely polygons of the oriented footprints (object array, N)."""
        return _polygons(self.footprint_obb)

    @cached_property
    def polygons_aabb(self) -> np.ndarray:
        return _polygons(self.footprint_aabb)

    @cached_property
    def norm_labels(self) -> list[str]:
        """Normalised labels (``labels.normalize``), one per object."""
        from .labels import normalize

        return [normalize(lab) for lab in self._scene.labels]

    @cached_property
    def label_matches(self) -> dict[tuple[str, bool], np.ndarray]:
        """Memo of ``labels.match_label`` masks by (phrase, broad)."""
        return {}

    def drop_free_space_values(self) -> None:
        """Forget the values derived from the free space (their slots say ``uses_free_space``)."""
        for key in [k for k in self._slots if k.uses_free_space]:
            value = self._slots.pop(key)
            if key.carry:
                self._inherited[key] = value

    def carry_over(self, previous: SceneCache) -> None:
        """Offer the values of a previous revision's cache whose slots say ``carry`` to this revision's
        builders (see :meth:`inherited`); values not built yet are offered from further back."""
        got = {k: v for k, v in previous._inherited.items() if k.carry}
        got.update({k: v for k, v in previous._slots.items() if k.carry})
        self._inherited = got

    def inherited(self, key: Slot[Any]) -> Any:
        """The previous revision's value of ``key`` (once; None when there is none): a builder may update it
        instead of building from scratch. The value is the old revision's, not this one's."""
        return self._inherited.pop(key, None)

    def slot(self, key: Slot[T], build: Callable[[], T]) -> T:
        """The value kept under ``key``, built by ``build()`` on first use."""
        try:
            return self._slots[key]
        except KeyError:
            v = self._slots[key] = build()
            return v


def _polygons(fp: np.ndarray) -> np.ndarray:
    import shapely

    if len(fp) == 0:
        return np.array([], dtype=object)
    return np.asarray(shapely.polygons(fp))


@dataclass
class Region:
    id: int
    label: str
    center: np.ndarray  # (3,)
    size: np.ndarray  # (3,)
    heading: float = 0.0


@dataclass
class Scene:
    scene_id: str
    ids: np.ndarray  # (N,) int64, unique
    labels: list[str]
    aabb_min: np.ndarray  # (N, 3)
    aabb_max: np.ndarray  # (N, 3)
    obb_center: np.ndarray  # (N, 3)
    obb_size: np.ndarray  # (N, 3)  local extents (l, w, h)
    obb_heading: np.ndarray  # (N,)  yaw of local +x
    has_obb: np.ndarray  # (N,) bool
    colors: np.ndarray  # (N, 3) float RGB 0-255, NaN if unknown
    fronts: np.ndarray  # (N, 2) unit xy front direction, NaN if unknown
    captions: list[str | None] = field(default_factory=list)
    nyu_labels: list[str | None] = field(default_factory=list)
    color_names: list[list[str]] = field(default_factory=list)  # dominant colour names per object
    region_ids: np.ndarray | None = None  # (N,) int, -1 unassigned
    regions: list[Region] = field(default_factory=list)
    free_space: np.ndarray | None = None  # (M, 3) traversable points
    free_space_source: str = "none"  # "file" | "estimated" | "none"
    free_space_region_ids: np.ndarray | None = None  # (M,) region id per free-space point, when known
    dataset: str = "native"
    source_path: str | None = None
    conventions: Conventions | None = None  # set by the loader; default: from the dataset name

    # ------------------------------------------------------------------ basics
    def __post_init__(self) -> None:
        n = len(self.ids)
        if not self.captions:
            self.captions = [None] * n
        if not self.nyu_labels:
            self.nyu_labels = [None] * n
        if not self.color_names:
            self.color_names = [[] for _ in range(n)]
        if self.conventions is None:
            self.conventions = conventions_for(self.dataset)
        self._index: dict[int, int]
        self.cache: SceneCache
        self.revision: int
        self.invalidate()

    def __setattr__(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)
        # assigning a data field makes a new revision: derived values are recomputed lazily (only those
        # that use the free space when the free space changes; names and paths derive nothing)
        if "cache" not in self.__dict__ or name not in _FIELD_NAMES or name in _NAME_FIELDS:
            return
        if name in _FREE_SPACE_FIELDS:
            self.cache.drop_free_space_values()
            object.__setattr__(self, "revision", self.revision + 1)
        else:
            old = self.cache
            self.invalidate()
            self.cache.carry_over(old)

    def invalidate(self) -> None:
        """Start a new revision: drop every derived value (geometry, free-space graph, default viewers...).

        Assigning a field does this automatically; call it after changing an array in place.
        """
        object.__setattr__(self, "_index", {int(i): k for k, i in enumerate(self.ids)})
        object.__setattr__(self, "cache", SceneCache(self))
        object.__setattr__(self, "revision", int(self.__dict__.get("revision", -1)) + 1)

    @property
    def conv(self) -> Conventions:
        """The dataset conventions (never None after construction)."""
        assert self.conventions is not None
        return self.conventions

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def n(self) -> int:
        return len(self.ids)

    def index_of(self, obj_id: int) -> int:
        """Row index of an object id; KeyError with a clear message when absent."""
        try:
            return self._index[int(obj_id)]
        except KeyError:
            raise KeyError(f"object id {obj_id} is not in scene {self.scene_id}") from None

    def has_id(self, obj_id: int) -> bool:
        return int(obj_id) in self._index

    def indices(self, obj_ids: Iterable[int]) -> np.ndarray:
        return np.array([self.index_of(i) for i in obj_ids], dtype=np.int64)

    def label_of(self, obj_id: int) -> str:
        return self.labels[self.index_of(obj_id)]

    # --------------------------------------------------------- derived arrays
    @property
    def aabb_center(self) -> np.ndarray:
        return self.cache.aabb_center

    @property
    def aabb_size(self) -> np.ndarray:
        return self.cache.aabb_size

    @property
    def centers(self) -> np.ndarray:
        """Canonical object centre: the oriented box centre (equals the AABB centre without an OBB)."""
        return self.obb_center

    def subset_ids(self, mask: np.ndarray) -> list[int]:
        return [int(i) for i in self.ids[mask]]

    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        """Scene bounds (min, max) over all object boxes (and free space when present)."""
        if self.n == 0 and (self.free_space is None or len(self.free_space) == 0):
            return np.zeros(3), np.zeros(3)
        parts_min, parts_max = [], []
        if self.n:
            parts_min.append(self.aabb_min.min(axis=0))
            parts_max.append(self.aabb_max.max(axis=0))
        if self.free_space is not None and len(self.free_space):
            parts_min.append(self.free_space.min(axis=0))
            parts_max.append(self.free_space.max(axis=0))
        return np.min(parts_min, axis=0), np.max(parts_max, axis=0)

    def object_dict(self, obj_id: int) -> dict[str, Any]:
        """A JSON-ready description of one object."""
        k = self.index_of(obj_id)
        d = {
            "id": int(self.ids[k]),
            "label": self.labels[k],
            "center": [round(float(v), 4) for v in self.obb_center[k]],
            "size": [round(float(v), 4) for v in self.obb_size[k]],
            "heading": round(float(self.obb_heading[k]), 4),
        }
        if not np.isnan(self.colors[k]).any():
            d["color_rgb"] = [int(round(v)) for v in self.colors[k]]
        if self.captions[k]:
            d["caption"] = self.captions[k]
        return d


_FIELD_NAMES = frozenset(f.name for f in fields(Scene))
_FREE_SPACE_FIELDS = frozenset({"free_space", "free_space_source", "free_space_region_ids"})
_NAME_FIELDS = frozenset({"scene_id", "source_path"})


def make_scene(
    scene_id: str,
    objects: list[dict[str, Any]],
    free_space: np.ndarray | None = None,
    **kwargs: Any,
) -> Scene:
    """Build a Scene from simple dicts (for tests and programmatic use).

    Each dict: ``id``, ``label``, ``center`` (3), ``size`` (3), optional ``heading`` (rad, makes it an
    oriented box), ``color`` (RGB 0-255), ``caption``, ``front`` (xy direction), ``nyu_label``.
    The AABB is derived from the (possibly rotated) box.
    """
    n = len(objects)
    ids = np.array([int(o["id"]) for o in objects], dtype=np.int64)
    centers = np.array([o["center"] for o in objects], dtype=float).reshape(n, 3)
    sizes = np.array([o["size"] for o in objects], dtype=float).reshape(n, 3)
    headings = np.array([float(o.get("heading", 0.0)) for o in objects], dtype=float)
    has_obb = np.array(["heading" in o for o in objects], dtype=bool)
    c, s = np.abs(np.cos(headings)), np.abs(np.sin(headings))
    half = np.stack(
        [c * sizes[:, 0] / 2 + s * sizes[:, 1] / 2, s * sizes[:, 0] / 2 + c * sizes[:, 1] / 2, sizes[:, 2] / 2],
        axis=1,
    ) if n else np.zeros((0, 3))
    colors = np.array(
        [o.get("color", [np.nan] * 3) for o in objects], dtype=float
    ).reshape(n, 3)
    fronts = np.full((n, 2), np.nan)
    for k, o in enumerate(objects):
        if o.get("front") is not None:
            f = np.asarray(o["front"], dtype=float)[:2]
            nf = np.linalg.norm(f)
            if nf > 0:
                fronts[k] = f / nf
    return Scene(
        scene_id=scene_id,
        ids=ids,
        labels=[str(o["label"]) for o in objects],
        aabb_min=centers - half,
        aabb_max=centers + half,
        obb_center=centers.copy(),
        obb_size=sizes.copy(),
        obb_heading=headings,
        has_obb=has_obb,
        colors=colors,
        fronts=fronts,
        captions=[o.get("caption") for o in objects],
        nyu_labels=[o.get("nyu_label") for o in objects],
        free_space=None if free_space is None else np.asarray(free_space, dtype=float).reshape(-1, 3),
        free_space_source="file" if free_space is not None else "none",
        **kwargs,
    )
