"""Incremental edits of a native scene document (a robot's map growing as it sees more of the room).

``apply_object_patch(doc, upsert, delete)`` returns a *new* native scene document: the objects whose
ids are in ``delete`` are removed, and every object of ``upsert`` replaces the object with the same id
(keeping its position in the list) or is appended. The input document is not modified. An id may
not be both upserted and deleted in one patch. A free space that was *estimated* from the objects
(``free_space_source == "estimated"``) is dropped when the objects change (it is re-estimated when the
scene is loaded); a free space from a file is kept. The result is validated through the native
loader, so a bad object raises ``SceneFormatError`` naming it.

``scene_after_patch(previous, doc)`` builds the Scene of the patched document and hands it the values of
the previous revision that can be updated instead of rebuilt (their slots say ``carry``): the free-space
graph of navigation is then updated locally, around the free points the edit added or removed, by the
first navigation command of the new revision (``sort3d.navigation.graph.update_graph``).
"""

from __future__ import annotations

import copy
from typing import Any

from .io import SceneFormatError
from .model import Scene


def _int_id(v: Any, where: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int | float) or (isinstance(v, float) and not v.is_integer()):
        raise SceneFormatError(f"{where}: id must be an integer, got {type(v).__name__} {v!r}")
    return int(v)


def apply_object_patch(doc: dict[str, Any], upsert: list[dict[str, Any]], delete: list[int]) -> dict[str, Any]:
    """A new native scene document with ``delete`` ids removed and ``upsert`` objects put in.

    - ``upsert``: native object dicts (the ``objects[]`` entries of docs/formats.md); an object with
      the id of an existing one replaces it, a new id is appended. Two upserts with one id are an error.
    - ``delete``: object ids; an id not in the document, or also in ``upsert``, is an error naming it.
    - Raises ``SceneFormatError`` (a ``ValueError``) naming the problem; the result is validated by
      ``sort3d.scene.io.scene_from_dict``.
    """
    if not isinstance(doc, dict):
        raise SceneFormatError(f"patch: the scene must be a JSON object, got {type(doc).__name__}")
    objects = doc.get("objects")
    if not isinstance(objects, list):
        raise SceneFormatError("patch: the scene has no 'objects' list")
    if not isinstance(upsert, list):
        raise SceneFormatError(f"patch: upsert must be a list of objects, got {type(upsert).__name__}")
    if not isinstance(delete, list):
        raise SceneFormatError(f"patch: delete must be a list of ids, got {type(delete).__name__}")

    existing: dict[int, int] = {}
    for k, o in enumerate(objects):
        if isinstance(o, dict) and "id" in o:
            existing.setdefault(_int_id(o["id"], f"objects[{k}]"), k)
    del_ids = [_int_id(v, f"delete[{k}]") for k, v in enumerate(delete)]
    unknown = sorted({i for i in del_ids if i not in existing})
    if unknown:
        raise SceneFormatError(f"patch: cannot delete unknown object id(s) {unknown}")

    seen: dict[int, int] = {}
    for k, o in enumerate(upsert):
        if not isinstance(o, dict):
            raise SceneFormatError(f"patch: upsert[{k}] must be a JSON object, got {type(o).__name__}")
        if "id" not in o:
            raise SceneFormatError(f"patch: upsert[{k}]: missing field 'id'")
        oid = _int_id(o["id"], f"patch: upsert[{k}]")
        if oid in seen:
            raise SceneFormatError(f"patch: upsert[{k}]: duplicate object id {oid} (also upsert[{seen[oid]}])")
        seen[oid] = k

    both = sorted(set(del_ids) & set(seen))
    if both:
        raise SceneFormatError(f"patch: object id(s) {both} are both upserted and deleted")

    gone = set(del_ids)
    new_objects: list[Any] = []
    placed: set[int] = set()
    for o in objects:
        cur = int(o["id"]) if isinstance(o, dict) and "id" in o else None
        if cur is not None and cur in gone:
            continue
        if cur is not None and cur in seen:
            if cur in placed:
                continue
            new_objects.append(copy.deepcopy(upsert[seen[cur]]))
            placed.add(cur)
        else:
            new_objects.append(copy.deepcopy(o))
    for oid, k in seen.items():
        if oid not in placed:
            new_objects.append(copy.deepcopy(upsert[k]))

    out = {key: copy.deepcopy(v) for key, v in doc.items() if key != "objects"}
    out["objects"] = new_objects
    if (upsert or delete) and out.get("free_space_source") == "estimated":
        out.pop("free_space", None)
        out.pop("free_space_source", None)
    from .io import scene_from_dict

    scene_from_dict(out, source="patch", estimate_free=False)  # validation only
    return out


def scene_after_patch(previous: Scene | None, doc: dict[str, Any], source: str = "patch",
                      estimate_free: bool = True) -> Scene:
    """The Scene of ``doc`` (a revision made by :func:`apply_object_patch`), carrying the values of the
    ``previous`` revision's Scene that its builders update locally (the free-space graph)."""
    from .io import scene_from_dict

    scene = scene_from_dict(doc, source=source, estimate_free=estimate_free)
    if previous is not None:
        scene.cache.carry_over(previous.cache)
    return scene


__all__ = ["apply_object_patch", "scene_after_patch"]
