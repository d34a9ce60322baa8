"""What the service keeps of a conversation turn, and how a stored turn is checked when it is read back.

A turn is stored in the scene store (``SceneStore.put_session``) as the part of the answer that the
follow-up reader (``sort3d.language.dialogue``) and the engine use: the target, the label, the verdict's
status and options, the candidates, the navigation steps' ids and how the turn itself was read. A value
read back is accepted only when every one of those fields has its JSON type; anything else (a damaged
row, a value written by another program) reads as no session, so the turn is answered afresh.
"""

from __future__ import annotations

from typing import Any

MAX_CANDIDATES = 200  # a turn keeps at most this many candidates ("the other one" chooses among them)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _ids_ok(items: Any, *, need_id: bool) -> bool:
    """A list of objects, each with an integer ``id`` (required when ``need_id``)."""
    if not isinstance(items, list):
        return False
    for o in items:
        if not isinstance(o, dict):
            return False
        if "id" in o or need_id:
            if not _is_int(o.get("id")):
                return False
    return True


def session_value(answer: dict[str, Any]) -> dict[str, Any]:
    """The stored form of one answer (``GroundResult.to_dict()``)."""
    out: dict[str, Any] = {k: answer[k] for k in ("utterance", "target_id", "label", "status", "options", "question")
                           if k in answer}
    out["candidates"] = list(answer.get("candidates") or [])[:MAX_CANDIDATES]
    if answer.get("steps"):
        out["steps"] = [{"command": s.get("command"), "ids": list(s.get("ids") or [])} for s in answer["steps"]]
    if isinstance(answer.get("context"), dict):
        out["context"] = answer["context"]
    return out


def session_context(value: Any) -> dict[str, Any] | None:
    """A stored turn if it has the shape ``session_value`` writes, else None (no session)."""
    if not isinstance(value, dict):
        return None
    checks = (
        value.get("target_id") is None or _is_int(value.get("target_id")),
        value.get("label") is None or isinstance(value.get("label"), str),
        value.get("status") is None or isinstance(value.get("status"), str),
        value.get("utterance") is None or isinstance(value.get("utterance"), str),
        _ids_ok(value.get("candidates", []), need_id=True)
        and all(isinstance(c.get("label", ""), str) and _is_int(c.get("rank", 0)) for c in value.get("candidates", [])),
        value.get("options") is None or _ids_ok(value.get("options"), need_id=True),
        value.get("steps") is None or (isinstance(value.get("steps"), list) and all(
            isinstance(s, dict) and isinstance(s.get("ids", []), list) and all(_is_int(i) for i in s.get("ids", []))
            for s in value["steps"])),
        value.get("context") is None or (isinstance(value.get("context"), dict) and isinstance(
            value["context"].get("excluded", []), list)),
    )
    return value if all(checks) else None
