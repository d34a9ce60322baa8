"""Follow-ups in a conversation: "no, the other one", "not that one, the one by the window", "the one
on the left", "closer to the door", "yes", "and then go to the sofa", or "the red one" in answer to a
clarifying question.

``read_followup(utterance, previous)`` reads a turn against the previous answer (the dict of
``GroundResult.to_dict()``) and says what to do: confirm the previous answer, take another of its
candidates, ground a rewritten request ("the chair by the window") restricted to or excluding some
objects, or chain a navigation command after the previous target. A turn that is none of these is a
new request (``kind == "new"``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

__all__ = ["FollowUp", "read_followup"]

_CONFIRM = re.compile(
    r"^(?:yes|yeah|yep|yup|correct|right|exactly|that one|that's it|that is it|that's the one|ok|okay|sure|"
    r"perfect|great|good)(?:\s*(?:please|thanks|thank you|that one|that's it|exactly|go there|go))*$"
)
_REJECT = re.compile(r"^(?:no|nope|nah|not that one|not this one|not that|wrong|wrong one|the wrong one|not quite|"
                     r"other way)\b[\s,.;:!-]*")
_OTHER = re.compile(r"^(?:the |that |this )?(?:other|another|next|different)(?: one)?$|^(?:the )?other one$")
_THEN = re.compile(r"^(?:and\s+)?(?:then|after that|afterwards|next)\b[\s,]*(.+)$|^and\s+(go|take me|navigate|head)\b(.*)$")
_CLOSER = re.compile(r"^(?:a bit |a little |slightly |much )?(closer|nearer|further|farther)\s+(to|from)\s+(.+)$")
_ONE = re.compile(r"\b(?:the\s+)?(?:(\w+)\s+)?ones?\b")
_PRONOUN_START = re.compile(r"^(?:the\s+|that\s+|this\s+)?(?:[a-z]+\s+)?ones?\b|^the\s+(?:left|right|front|back)"
                            r"(?:most)?\b|^(?:on|by|near|next to|closest to|beside|behind|in front of|under|"
                            r"above|left of|right of|to the)\b")


@dataclass(frozen=True)
class FollowUp:
    kind: str  # confirm | other | refine | then | new
    text: str | None = None  # what to ground (None: nothing to compile)
    exclude: tuple[int, ...] = ()  # these ids may not be the answer
    restrict: tuple[int, ...] = ()  # only these ids may be the answer (empty: no restriction)
    go_first: tuple[int, ...] = ()  # "and then ...": go near these before the new command

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "text": self.text, "exclude": list(self.exclude), "restrict": list(self.restrict),
                "go_first": list(self.go_first)}


def _clean(text: str) -> str:
    return " ".join(text.lower().replace("’", "'").strip(" .!?").split())


def _ids(previous: dict[str, Any], key: str) -> list[int]:
    out = []
    for o in previous.get(key) or []:
        if isinstance(o, dict) and isinstance(o.get("id"), int):
            out.append(int(o["id"]))
    return out


def _same_label_candidates(previous: dict[str, Any]) -> list[int]:
    label = previous.get("label")
    out = []
    for c in previous.get("candidates") or []:
        if isinstance(c, dict) and isinstance(c.get("id"), int) and (label is None or c.get("label") == label):
            out.append(int(c["id"]))
    return out


def _with_label(phrase: str, label: str | None) -> str:
    """"the one by the window" -> "the chair by the window"; "the red one" -> "the red chair";
    "on the left" -> "the chair on the left"."""
    if not label:
        return phrase
    m = _ONE.search(phrase)
    if m is not None and m.start() <= 12:
        adj = m.group(1)
        keep_adj = adj if adj and adj not in ("the", "that", "this") else ""
        repl = " ".join(w for w in ("the", keep_adj, label) if w)
        return (phrase[: m.start()] + repl + phrase[m.end():]).strip()
    if re.match(r"^the\s+(?:left|right|front|back)(?:most)?\b", phrase):
        return f"{phrase} {label}"
    return f"the {label} {phrase}"


def read_followup(utterance: str, previous: dict[str, Any] | None) -> FollowUp:
    """What a turn means given the previous answer (see the module docstring)."""
    if not previous or not isinstance(previous, dict):
        return FollowUp("new", utterance)
    text = _clean(utterance)
    prev_id = previous.get("target_id")
    prev = (int(prev_id),) if isinstance(prev_id, int) else ()
    label = previous.get("label") if isinstance(previous.get("label"), str) else None
    options = _ids(previous, "options")
    pool = list(dict.fromkeys(options + _same_label_candidates(previous)))
    # objects rejected earlier in the conversation stay rejected
    before = previous.get("context") or {}
    earlier = tuple(int(i) for i in before.get("excluded") or [] if isinstance(i, int))

    if _CONFIRM.match(text):
        return FollowUp("confirm", None, restrict=prev)
    m = _THEN.match(text)
    if m is not None:
        rest = (m.group(1) or " ".join(x for x in (m.group(2), m.group(3)) if x)).strip()
        if not re.match(r"^(?:go|navigate|head|take me|move|drive)\b", rest):
            rest = f"go to {rest}" if not rest.startswith(("to ", "the ")) else f"go {rest}" if rest.startswith("to ") else f"go to {rest}"
        go_first = prev or tuple(int(i) for s in previous.get("steps") or [] for i in (s.get("ids") or [])[-1:])
        return FollowUp("then", rest, go_first=go_first)
    rejected = False
    r = _REJECT.match(text)
    if r is not None:
        rejected = True
        text = text[r.end():].strip(" ,.;:-")
        text = re.sub(r"^(?:i mean|i meant|i said|it's|it is)\s+", "", text)
        if not text or _OTHER.match(text):
            ex = prev + earlier
            return FollowUp("other", None, exclude=ex, restrict=tuple(i for i in pool if i not in ex))
    elif _OTHER.match(text):
        ex = prev + earlier
        return FollowUp("other", None, exclude=ex, restrict=tuple(i for i in pool if i not in ex))
    c = _CLOSER.match(text)
    if c is not None:
        sup = "closest" if c.group(1) in ("closer", "nearer") else "farthest"
        phrase = f"the {label or 'one'} {sup} {c.group(2)} {c.group(3)}"
        return FollowUp("refine", phrase, exclude=(prev + earlier) if rejected else earlier,
                        restrict=tuple(i for i in _same_label_candidates(previous)) if label else ())
    if rejected or _PRONOUN_START.match(text):
        phrase = _with_label(text, label)
        restrict = tuple(options) if previous.get("status") == "ambiguous" and options else ()
        ex = (prev + earlier) if rejected else earlier
        return FollowUp("refine", phrase, exclude=ex, restrict=tuple(i for i in restrict if i not in ex))
    return FollowUp("new", utterance)
