"""Incremental edits of a native scene document: the map as a robot sees more of the room.

``apply_object_patch(doc, upsert, delete)`` is shared by the HTTP service (``PATCH
/scenes/{id}/objects``) and the ROS 2 node (MarkerArray ADD / DELETE): it returns a **new** document
(the input is not modified) in which

- every object of ``upsert`` replaces the object with the same ``id`` (keeping its position in the
  list) or is appended when the id is new;
- every id of ``delete`` is removed; an id that is not in the document is an error naming it;
- an id may not be both upserted and deleted in one patch.

The result is validated with the native loader (``sort3d.scene.io_native.scene_from_dict``), so it is
exactly what ``sort3d ground --scene`` accepts; problems raise ``ScenePatchError`` (a
``SceneFormatError``, so a ``ValueError``) whose message names the object. A free space that was
*estimated* from the objects (``free_space_source == "estimated"``) is dropped from the new document,
because the objects it was estimated from changed; it is re-estimated when the scene is loaded. A free
space that came from a file (a real scan) is kept.
"""

from __future__ import annotations

import math
from typing import Any

from .io import SceneFormatError


class ScenePatchError(SceneFormatError):
    """An object patch cannot be applied (bad shape, unknown ids, or the result does not validate)."""


def _type_name(x: Any) -> str:
    return "null" if x is None else type(x).__name__


def _as_id(v: Any, where: str) -> int:
    if isinstance(v, bool) or not (
        isinstance(v, int) or (isinstance(v, float) and math.isfinite(v) and v.is_integer())
    ):
        raise ScenePatchError(f"{where} must be an integer object id, got {_type_name(v)} {v!r}")
    return int(v)


def apply_object_patch(doc: dict, upsert: list[dict], delete: list[int]) -> dict:
    """A new scene document: ``doc`` with the objects of ``upsert`` put in and the ids of ``delete``
    taken out, validated by the native loader (see the module docstring)."""
    from .io_native import scene_from_dict

    if not isinstance(doc, dict):
        raise ScenePatchError(f"the scene document must be a JSON object, got {_type_name(doc)}")
    objects = doc.get("objects")
    if not isinstance(objects, list):
        raise ScenePatchError(f"the scene document's objects must be a list, got {_type_name(objects)}")
    if upsert is None:
        upsert = []
    if delete is None:
        delete = []
    if not isinstance(upsert, list | tuple):
        raise ScenePatchError(f"upsert must be a list of objects, got {_type_name(upsert)}")
    if not isinstance(delete, list | tuple):
        raise ScenePatchError(f"delete must be a list of object ids, got {_type_name(delete)}")

    new_by_id: dict[int, dict] = {}
    for k, o in enumerate(upsert):
        if not isinstance(o, dict):
            raise ScenePatchError(f"upsert[{k}] must be a JSON object, got {_type_name(o)}")
        if "id" not in o:
            raise ScenePatchError(f"upsert[{k}]: missing field 'id'")
        oid = _as_id(o["id"], f"upsert[{k}].id")
        if oid in new_by_id:
            raise ScenePatchError(f"upsert[{k}]: object id {oid} appears twice in upsert")
        new_by_id[oid] = dict(o)
    del_ids: list[int] = []
    for k, v in enumerate(delete):
        oid = _as_id(v, f"delete[{k}]")
        if oid in new_by_id:
            raise ScenePatchError(f"object id {oid} is both upserted and deleted")
        del_ids.append(oid)

    existing: set[int] = set()
    for o in objects:
        if isinstance(o, dict) and "id" in o:
            try:
                existing.add(_as_id(o["id"], "id"))
            except ScenePatchError:
                pass  # the loader below names the bad object
    unknown = sorted(set(del_ids) - existing)
    if unknown:
        raise ScenePatchError(
            f"cannot delete object id(s) not in the scene: {', '.join(str(i) for i in unknown)}"
        )

    gone = set(del_ids)
    out_objects: list[Any] = []
    placed: set[int] = set()
    for o in objects:
        oid = None
        if isinstance(o, dict) and "id" in o:
            try:
                oid = _as_id(o["id"], "id")
            except ScenePatchError:
                oid = None
        if oid is not None and oid in gone:
            continue
        if oid is not None and oid in new_by_id and oid not in placed:
            out_objects.append(new_by_id[oid])
            placed.add(oid)
            continue
        out_objects.append(o)
    out_objects.extend(o for oid, o in new_by_id.items() if oid not in placed)

    new_doc = {k: v for k, v in doc.items() if k != "objects"}
    new_doc["objects"] = out_objects
    if (upsert or delete) and new_doc.get("free_space_source") == "estimated":
        new_doc.pop("free_space", None)
        new_doc.pop("free_space_source", None)
    try:
        scene_from_dict(new_doc, source="<patched scene>", estimate_free=False)
    except SceneFormatError as e:
        raise ScenePatchError(str(e)) from None
    return new_doc


__all__ = ["ScenePatchError", "apply_object_patch"]
