"""The verdict on an answer: ``found``, ``not_found`` or ``ambiguous`` — checked against everything the
request states, not only what the program used to pick the answer.

The compiler picks the best object; it may skip constraints that do not change the pick (a single
fireplace needs no colour check). The verdict reads the whole parse again and checks it on the scene:

- **target class**: the request names no class present here (the compiler had to guess one from the
  anchors, or found nothing) → ``not_found``;
- **target colour**: no object of the target's class has the stated colour → ``not_found``, with the
  measured colours ("fireplace 3 is gray, not orange");
- **anchor class**: an object the request relates the target to is not in the scene → ``not_found``
  ("no computer in this scene");
- **anchor colour**: no object of the anchor's class has the stated colour → ``not_found``;
- **ambiguity**: several objects fit and the request says nothing that tells them apart ("the chair"
  with five chairs) → ``ambiguous`` with a question and the options it distinguishes, each described
  from the scene ("the chair by the window").

Colour evidence differs in strength: colour *names* (from the dataset or a captioner) are trusted; a
mean RGB colour alone (ScanNet) is only used to flag a blatant contradiction, since speakers use loose
colour words and mean colours are often greyish.

``not_found`` answers come with ``alternatives``: the objects that match everything except the
mismatch, described in words. ``target_id`` stays the best guess either way; a robot acts only on
``found``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scene import labels as L
from ..scene.attributes import (
    COLOR_BASES,
    COLOR_WORDS,
    LIGHTNESS_WORDS,
    attribute_score,
    object_attributes,
    parse_attribute,
)
from ..scene.model import Scene
from . import lexicon as lx
from .mentions import Mention, Mod, Parse
from .nouns import STRUCTURES, noun_index

__all__ = ["UNCONFIRMED_RELATION", "Mismatch", "Option", "Verdict", "assess", "check_model_answer", "check_relations",
           "describe_object"]

#: a colour is contradicted when no object of the class scores above these (names / mean RGB only)
COLOUR_MIN_NAMED = 0.5
COLOUR_MIN_RGB = 0.12
#: relation kinds that describe the target by another object (their anchors must exist)
_NO_ANCHOR_KINDS = {"corner", "alone"}
_STRUCTURE_WORDS = STRUCTURES | {"room", "corner", "middle", "center", "side", "end", "door", "window"}


@dataclass(frozen=True)
class Mismatch:
    role: str  # target | anchor
    phrase: str
    kind: str  # class | colour | size | shape | relation
    detail: str

    def to_dict(self) -> dict[str, str]:
        return {"role": self.role, "phrase": self.phrase, "kind": self.kind, "detail": self.detail}


@dataclass(frozen=True)
class Option:
    id: int
    label: str
    description: str

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "label": self.label, "description": self.description}


@dataclass(frozen=True)
class Verdict:
    status: str  # found | not_found | ambiguous
    mismatches: tuple[Mismatch, ...] = ()
    alternatives: tuple[Option, ...] = ()
    question: str | None = None
    options: tuple[Option, ...] = ()
    notes: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"status": self.status, "mismatches": [m.to_dict() for m in self.mismatches]}
        if self.status == "not_found":
            d["alternatives"] = [o.to_dict() for o in self.alternatives]
        if self.status == "ambiguous":
            d["question"] = self.question
            d["options"] = [o.to_dict() for o in self.options]
        if self.notes:
            d["verdict_notes"] = list(self.notes)
        return d


# ----------------------------------------------------------------------------------- helpers
def _colour_words(attrs: Sequence[str]) -> list[str]:
    """The colour words among a mention's attributes ("dark brown", "grey"; not "big")."""
    out = []
    for a in attrs:
        atoms = parse_attribute(a) or []
        if atoms and all(x in COLOR_WORDS or x in COLOR_BASES or x in LIGHTNESS_WORDS for x in atoms) and any(
            x in COLOR_WORDS or x in COLOR_BASES for x in atoms
        ):
            out.append(a)
    return out


def _syn(word: str) -> set[str]:
    out = {L.normalize(v) for v in lx.NOUN_SYNONYMS.get(word, ())}
    out |= {L.normalize(v) for k, vs in lx.NOUN_SYNONYMS.items() if L.normalize(k) == word for v in vs}
    return out


def _same_thing(a: str, b: str) -> bool:
    """Two class words name the same kind of thing: each lists the other as a synonym (couch / sofa),
    not a one-way association (computer -> monitor)."""
    a, b = L.normalize(a), L.normalize(b)
    return a == b or (b in _syn(a) and a in _syn(b))


def _rows_of(scene: Scene, head: str | None) -> np.ndarray:
    """Rows of the objects a class word names, for checking: exact, plural or broader-word matches,
    true synonyms, and label variants sharing the head word ("computer desk" -> "desk"); never a
    one-way association (computer -> monitor) or an embedding guess."""
    if not head:
        return np.zeros(0, dtype=np.int64)
    rows = np.flatnonzero(L.match_label(head, scene))
    if len(rows):
        return rows
    ref = noun_index(scene).resolve(head)
    if ref is None or not isinstance(ref.ref, str):
        return np.zeros(0, dtype=np.int64)
    if ref.how == "synonym" and _same_thing(head, ref.ref):
        return np.asarray(ref.rows, dtype=np.int64)
    if ref.how == "overlap":
        h, r = L.normalize(head).split(), L.normalize(ref.ref).split()
        if h and r and (h[-1] == r[-1] or h[-1] in r or r[-1] in h):
            return np.asarray(ref.rows, dtype=np.int64)
    return np.zeros(0, dtype=np.int64)


#: words for parts, shapes and places rather than objects: a missing one is never "not found"
_NOT_OBJECTS = {"knob", "handle", "leg", "arm", "armrest", "headboard", "footboard", "edge", "corner", "side",
                "top", "bottom", "front", "back", "surface", "entrance", "entry", "opening", "hole", "curve",
                "shape", "pattern", "design", "stripe", "logo", "reflection", "shadow", "end", "part", "area",
                "spot", "space", "stack", "pile", "row", "set", "group", "pair", "line", "way", "direction",
                "left", "right", "middle", "center", "centre", "view", "position", "one", "thing", "object",
                "item", "stuff", "piece"}


def map_is_complete(scene: Scene) -> bool:
    """Does the map list every object a request may mention (``scene.conv.map_complete``)? A missing
    anchor is then "not found"; otherwise only "not checked"."""
    return bool(scene.conv.map_complete)


def colours_are_reliable(scene: Scene) -> bool:
    """Are the map's RGB colours the objects' colours (``scene.conv.colours_reliable``), or only the
    mean colour of scanned points? Only trusted colours make an answer "not found"."""
    return bool(scene.conv.colours_reliable)


def _colour_of(scene: Scene, row: int) -> str:
    info = object_attributes(scene)[row]
    cols = [c for c in info.get("colors") or [] if c][:2]
    return "/".join(cols) if cols else "of unknown colour"


def _named_colours(scene: Scene, rows: np.ndarray) -> bool:
    return bool(len(rows)) and all(bool(scene.color_names[int(r)]) if scene.color_names else False for r in rows)


def _colour_contradicted(scene: Scene, rows: np.ndarray, word: str) -> str | None:
    """"named" when colour names (dataset / captions) contradict ``word`` for every row, "rgb" when only
    mean colours do (weak evidence: a note, never a verdict), None when some row fits."""
    if not len(rows):
        return None
    scores = attribute_score(scene, rows, word)
    if _named_colours(scene, rows) or colours_are_reliable(scene):
        return "named" if float(np.nanmax(scores)) < COLOUR_MIN_NAMED else None
    return "rgb" if float(np.nanmax(scores)) < COLOUR_MIN_RGB else None


def _phrase(m: Mention) -> str:
    words = [*m.attrs, m.head or ""]
    return " ".join(w for w in words if w).strip() or " ".join(m.words)


def describe_object(scene: Scene, row: int, avoid: Sequence[str] = ()) -> str:
    """A short description from the scene: colour, label and the nearest other object
    ("the gray fireplace by the table")."""
    label = scene.labels[row]
    info = object_attributes(scene)[row]
    colour = info.get("color")
    centres = (scene.aabb_min + scene.aabb_max) / 2.0
    own = L.normalize(label)
    d = np.linalg.norm(centres[:, :2] - centres[row, :2], axis=1)
    order = np.argsort(d)
    near = None
    for k in order:
        k = int(k)
        if k == row:
            continue
        lab = scene.labels[k]
        nl = L.normalize(lab)
        if nl == own or nl in STRUCTURES or nl in {"object", "doorframe"} or lab in avoid:
            continue
        near = lab
        break
    bits = ["the"]
    if colour:
        bits.append(str(colour))
    bits.append(label)
    if near is not None:
        bits += ["by the", near]
    return " ".join(bits)


def _options(scene: Scene, rows: Sequence[int], n: int = 3) -> tuple[Option, ...]:
    out: list[Option] = []
    used: list[str] = []
    anchors_used: list[str] = []
    for r in list(rows)[:n]:
        desc = describe_object(scene, int(r))
        if desc in used:  # same words as an earlier option: describe it by another neighbour
            desc = describe_object(scene, int(r), avoid=anchors_used)
        if " by the " in desc:
            anchors_used.append(desc.split(" by the ", 1)[1])
        if desc in used:  # two options read the same: add the id so they stay distinct
            desc = f"{desc} (object {int(scene.ids[int(r)])})"
        used.append(desc)
        out.append(Option(id=int(scene.ids[int(r)]), label=scene.labels[int(r)], description=desc))
    return tuple(out)


def _discriminates(m: Mention, parse: Parse) -> bool:
    """Does the request say anything that tells same-class objects apart?"""
    return bool(m.attrs or m.mods or m.sup or m.ordinal or m.neg_attrs or parse.views or m.pronoun)


# ----------------------------------------------------------------------------------- the verdict
_BAD_ORDINAL = re.compile(r"(?<![\w.])(?:-\s*\d+|0+)\s*(?:st|nd|rd|th)\b|\bzeroth\b|\bminus\s+(?:first|one)\b")
_ORD_NAMES = {1: "first", 2: "second", 3: "third", 4: "fourth", 5: "fifth", 6: "sixth", 7: "seventh",
              8: "eighth", 9: "ninth", 10: "tenth"}

_PRONOUNS = {"one", "ones", "it", "its", "it's", "itself", "this", "these", "those", "them", "they", "thing",
             "object", "item"}


def assess(
    scene: Scene,
    parse: Parse | None,
    answer_id: int | None,
    ranked: Sequence[tuple[int, float]] = (),
    compiler_notes: Sequence[str] = (),
    utterance: str = "",
) -> Verdict:
    """The verdict on ``answer_id`` for a request read as ``parse`` (see the module docstring).

    ``ranked``: the executed program's candidates (id, score), best first.
    """
    notes: list[str] = []
    if parse is None or parse.nav or parse.nav_between is not None:
        # navigation commands carry a status per step; an unparsed request has nothing to check
        status = "found" if answer_id is not None else "not_found"
        return Verdict(status=status)
    target = parse.target
    mismatches: list[Mismatch] = []
    alternatives: tuple[Option, ...] = ()
    id_to_row = dict(zip(scene.ids.tolist(), range(scene.n), strict=True))

    # 1. the target class
    # the compiler guessed the target from the anchors with no pronoun to refer to them: the request's
    # own target word ("the orange that is between the tables") names nothing here
    said = {w.strip(".,!?;:").lower() for w in utterance.split()}
    view_heads = {v.obj.head for v in parse.views if v.obj is not None and v.obj.head}
    guessed = (any("no target noun" in n for n in compiler_notes) and not (said & _PRONOUNS)
               and not (target is not None and target.head in view_heads))
    if target is None or (not target.head and not target.pronoun) or guessed:
        words = _phrase(target) if target is not None and target.attrs else ""
        mismatches.append(Mismatch(
            "target", words or "(no object named)", "class",
            "the request names no object class present in this scene"
            + (f" ('{words}' describes no object here)" if words else ""),
        ))
        return Verdict(status="not_found", mismatches=tuple(mismatches))
    bad_ord = _BAD_ORDINAL.search(utterance.lower())
    if bad_ord is not None:
        mismatches.append(Mismatch("target", bad_ord.group(0).strip(), "relation",
                                   f"there is no '{bad_ord.group(0).strip()}' one: counting starts at the first"))
        return Verdict(status="not_found", mismatches=tuple(mismatches))
    if answer_id is None:
        head = target.head or "object"
        mismatches.append(Mismatch("target", _phrase(target), "class", f"no {head} in this scene"))
        return Verdict(status="not_found", mismatches=tuple(mismatches))
    ans_row = id_to_row.get(int(answer_id))
    # the target's class as the compiler resolved it (speakers' label variants are the target's own words)
    target_rows = _rows_of(scene, target.head)
    if ans_row is not None and not len(target_rows):
        target_rows = np.flatnonzero([L.normalize(x) == L.normalize(scene.labels[ans_row]) for x in scene.labels])

    # a broader word took another kind of object ("the chair" -> the couch): say so
    if ans_row is not None and target.head:
        head_n, lab_n = L.normalize(target.head), L.normalize(scene.labels[ans_row])
        if head_n != lab_n and not lab_n.endswith(" " + head_n) and not _same_thing(head_n, lab_n):
            notes.append(f"no {target.head} as such here; '{target.head}' was taken to cover "
                         f"{scene.labels[ans_row]} {int(scene.ids[ans_row])}")
    # an ordinal past the number of candidates ("the fifth chair" of three)
    k = target.ordinal if isinstance(target.ordinal, int) else None
    if k is not None and k > 0 and len(target_rows) and k > len(target_rows):
        mismatches.append(Mismatch("target", _phrase(target), "relation",
                                   f"there are only {len(target_rows)} {target.head}s, no {_ORD_NAMES.get(k, str(k) + 'th')}"))

    # 2. the target's colour
    for word in _colour_words(target.attrs):
        how = _colour_contradicted(scene, target_rows, word)
        if how == "rgb":
            notes.append(f"the scan's colours do not look {word} for any {target.head}; not confirmed")
        if how == "named":
            who = ans_row if ans_row is not None else int(target_rows[0])
            n_class = len(target_rows)
            detail = (f"{scene.labels[who]} {int(scene.ids[who])} is {_colour_of(scene, who)}, not {word}"
                      if n_class == 1 else
                      f"none of the {n_class} {target.head}s is {word} (the chosen one, {scene.labels[who]} "
                      f"{int(scene.ids[who])}, is {_colour_of(scene, who)})")
            mismatches.append(Mismatch("target", _phrase(target), "colour", detail))
            alternatives = _options(scene, [who] + [int(r) for r in target_rows if int(r) != who])

    # 3. the anchors: present, and of the stated colour
    complete = map_is_complete(scene)
    for mod in target.mods:
        if mod.neg or mod.kind in _NO_ANCHOR_KINDS:
            continue
        for a in mod.anchors:
            if a.pronoun or not a.head or L.normalize(a.head) in _STRUCTURE_WORDS:
                continue
            rows = _rows_of(scene, a.head)
            if not len(rows):
                last = L.normalize(a.head).split()[-1] if L.normalize(a.head) else ""
                if complete and last not in _NOT_OBJECTS and last not in lx.ROOM_WORDS:
                    mismatches.append(Mismatch("anchor", _phrase(a), "class", f"no {a.head} in this scene"))
                else:
                    notes.append(f"no {a.head} in this map; that part of the request was not checked")
                continue
            for word in _colour_words(a.attrs):
                how = _colour_contradicted(scene, rows, word)
                if how == "rgb":
                    notes.append(f"the scan's colours do not look {word} for any {a.head}; not confirmed")
                if how == "named":
                    cols = sorted({_colour_of(scene, int(r)) for r in rows})
                    mismatches.append(Mismatch(
                        "anchor", _phrase(a), "colour",
                        f"no {a.head} here is {word} ({'the' if len(rows) == 1 else 'they are'} "
                        f"{', '.join(cols)})",
                    ))
    if mismatches:
        if not alternatives and ans_row is not None:
            alternatives = _options(scene, [ans_row] + [int(r) for r in target_rows if int(r) != ans_row])
        return Verdict(status="not_found", mismatches=tuple(mismatches), alternatives=alternatives,
                       notes=tuple(notes))

    # 4. ambiguity: several candidates and nothing in the request tells them apart
    cand_rows = [id_to_row[int(i)] for i, _ in ranked if int(i) in id_to_row]
    if len(target_rows) >= 2 and not _discriminates(target, parse):
        opt_rows: list[int] = cand_rows or [int(r) for r in target_rows]
        opts = _options(scene, opt_rows)
        plural = L.normalize(target.head or scene.labels[opt_rows[0]])
        q = (f"Which {plural} do you mean: " + ", ".join(o.description for o in opts[:-1])
             + f" or {opts[-1].description}?") if len(opts) > 1 else None
        if q is not None:
            return Verdict(status="ambiguous", question=q, options=opts, notes=tuple(notes))
    return Verdict(status="found", notes=tuple(notes))


# ----------------------------------------------------------------------------------- LLM answers
_MODEL_KINDS = ("class", "colour", "size", "shape", "relation")


def _model_mismatches(raw: Any) -> tuple[Mismatch, ...]:
    """The model's mismatches (already schema-checked by the agent), checked again field by field:
    anything malformed is dropped, never trusted."""
    out = []
    for m in raw if isinstance(raw, list) else []:
        if not isinstance(m, dict):
            continue
        role, kind = m.get("role"), m.get("kind")
        phrase, detail = m.get("phrase"), m.get("detail", "")
        if role in ("target", "anchor") and kind in _MODEL_KINDS and isinstance(phrase, str) and phrase.strip() \
                and isinstance(detail, str):
            out.append(Mismatch(str(role), " ".join(phrase.split())[:120], str(kind), " ".join(detail.split())[:300]))
    return tuple(out)


def check_model_answer(scene: Scene, parse: Parse | None, answer_id: int | None, model: dict[str, Any] | None = None,
                       *, ranked: Sequence[tuple[int, float]] = (), compiler_notes: Sequence[str] = (),
                       utterance: str = "") -> Verdict:
    """The verdict on an LLM answer to a referring request.

    The project's own checks (``assess``) run on the offline parse of the same request, whatever the
    model answered: a missing class, a contradicted colour, a missing anchor and ambiguity are
    properties of the request and the scene, not of who picked the object. A pick outside the class the
    request names is a note. ``model`` is the model's own verdict when it ended with
    ``report_not_found`` or ``ask_question``; it then decides the status (the model saw the scene and
    the tools' numbers), with the offline reading added as a note when it differs:

    - ``ambiguous``: the model's question; its options are the ids that are in this scene (at least
      two, else the offline verdict stands), each described from the scene ("the red chair by the
      table");
    - ``not_found``: the model's mismatches (or the offline ones when it gave none and the offline
      checks agree), its reason as a note, and the alternatives from the offline checks or its best
      guess.
    """
    id_to_row = {int(i): k for k, i in enumerate(scene.ids)}
    if parse is None:
        own = Verdict(status="found" if answer_id is not None else "not_found",
                      notes=("the request could not be read offline; the model's answer was not checked",))
    else:
        target = parse.target
        row = id_to_row.get(int(answer_id)) if answer_id is not None else None
        probe = answer_id
        if row is None and isinstance(model, dict) and target is not None:
            # the model gave no guess: check the request itself, on the first object of its class
            first = _rows_of(scene, target.head)
            if len(first):
                row = int(first[0])
                probe = int(scene.ids[row])
        if len(ranked) < 2 and row is not None and target is not None:
            # a model's pick names one object: the options of a question are the pick and its class
            others = [int(scene.ids[int(r)]) for r in _rows_of(scene, target.head) if int(r) != row]
            ranked = [(int(scene.ids[row]), 1.0)] + [(i, 0.0) for i in others]
        own = assess(scene, parse, probe, ranked, compiler_notes, utterance)
        if row is not None and target is not None and target.head and not parse.nav:
            rows = _rows_of(scene, target.head)
            if len(rows) and row not in {int(r) for r in rows}:
                own = Verdict(own.status, own.mismatches, own.alternatives, own.question, own.options,
                              own.notes + (f"the model picked {scene.labels[row]} {int(scene.ids[row])}, not one of "
                                           f"the {len(rows)} {target.head}(s) the request names",))
    if not isinstance(model, dict) or model.get("status") not in ("not_found", "ambiguous"):
        return own
    differs = () if own.status == model["status"] else (
        f"the offline checks read this request as {own.status}"
        + (": " + "; ".join(m.detail for m in own.mismatches) if own.mismatches else ""),)
    if model["status"] == "ambiguous":
        opts: list[Option] = []
        raw_opts = model.get("options")
        for oid in raw_opts if isinstance(raw_opts, list) else []:
            if not isinstance(oid, int) or isinstance(oid, bool) or oid not in id_to_row \
                    or any(x.id == oid for x in opts):
                continue
            opts.append(Option(id=oid, label=scene.labels[id_to_row[oid]],
                               description=describe_object(scene, id_to_row[oid])))
        q = model.get("question")
        if len(opts) < 2 or not isinstance(q, str) or not q.strip():
            return Verdict(own.status, own.mismatches, own.alternatives, own.question, own.options,
                           own.notes + ("the model's question named fewer than two objects of this scene; "
                                        "the offline verdict stands",))
        return Verdict(status="ambiguous", question=" ".join(q.split())[:300], options=tuple(opts),
                       notes=own.notes + differs)
    mismatches = _model_mismatches(model.get("mismatches"))
    if not mismatches and own.status == "not_found":
        mismatches = own.mismatches
    alternatives = own.alternatives
    guess = model.get("best_guess_id")
    if not alternatives and isinstance(guess, int) and guess in id_to_row:
        alternatives = _options(scene, [id_to_row[guess]])
    reason = model.get("reason")
    said = (f"the model: {' '.join(reason.split())[:300]}",) if isinstance(reason, str) and reason.strip() else ()
    return Verdict(status="not_found", mismatches=mismatches, alternatives=alternatives,
                   notes=said + own.notes + differs)


# ----------------------------------------------------------------------------------- relations
#: how far from holding a relation must be for the best candidate before "no X is <rel> the Y" is
#: claimed: the toolbox's own ``holds`` is strict (a table resting on a rug is not "above" it by a
#: hair), so only a clear miss counts. Tool -> test on the best candidate's evidence.
RELATION_MARGIN_NEAR_M = 1.0  # near: the gap exceeds the tool's threshold by this much
RELATION_MARGIN_VERTICAL_M = 0.3  # on / above / below: the vertical gap misses by this much
RELATION_MARGIN_BETWEEN_M = 1.0  # between: this far from the line joining the two anchors
#: the end of the note a false relation gets in a scan (the benchmark summary counts them)
UNCONFIRMED_RELATION = "not confirmed (a scan's relations are loose)"


def _num_ev(ev: dict[str, Any], key: str) -> float | None:
    v = ev.get(key)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) else None


def _clearly_false(tool: str, ev: dict[str, Any]) -> bool:
    """Does the best candidate's evidence miss the relation by a clear margin (not just the tool's
    threshold)? Relations without a test here (viewpoint sides, orderings, groups) are never claimed."""
    if tool == "find_near":
        d, thr = _num_ev(ev, "distance_m"), _num_ev(ev, "threshold_m")
        return d is not None and thr is not None and d > thr + RELATION_MARGIN_NEAR_M
    if tool in ("find_above", "find_below"):
        gap, overlap = _num_ev(ev, "gap_m"), _num_ev(ev, "overlap")
        return (overlap is not None and overlap <= 0.01) or (gap is not None and gap < -RELATION_MARGIN_VERTICAL_M)
    if tool in ("find_on", "find_supporting"):
        gap, cover = _num_ev(ev, "gap_m"), _num_ev(ev, "cover")
        return (cover is not None and cover <= 0.01) or (gap is not None and abs(gap) > RELATION_MARGIN_VERTICAL_M)
    if tool == "find_inside":
        frac = _num_ev(ev, "inside_fraction")
        return frac is not None and frac <= 0.05
    if tool == "find_between":
        occ, dist = _num_ev(ev, "occupancy"), _num_ev(ev, "distance_to_line_m")
        return occ is not None and occ <= 0.01 and dist is not None and dist > RELATION_MARGIN_BETWEEN_M
    return False


_EVIDENCE_FIRST = {"find_near": ("distance_m", "threshold_m"), "find_between": ("distance_to_line_m", "occupancy"),
                   "find_inside": ("inside_fraction",)}


def _evidence_words(tool: str, ev: dict[str, Any]) -> str:
    """The best candidate's measured values, the relation's own first ("distance 1.41 m")."""
    bits = []
    first = _EVIDENCE_FIRST.get(tool, ())
    for k in [*first, *(x for x in ev if x not in first)]:
        if k in ("holds", "anchor_id", "anchor_ids", "mode", "stacked", "aligned", "center_inside"):
            continue
        x = _num_ev(ev, k)
        if x is None:
            continue
        bits.append(f"{k[:-2].replace('_', ' ')} {x:.2f} m" if k.endswith("_m") else f"{k.replace('_', ' ')} {x:.2f}")
    return ", ".join(bits[:2])


def _relation_mods(parse: Parse) -> list[tuple[str, Mention, Mod]]:
    """(role, owner, mod) for every stated relation: the target's, and its anchors' own ("the table by
    the window" in "the chair next to the table by the window")."""
    from .relations import RELATION_KINDS

    out: list[tuple[str, Mention, Mod]] = []
    target = parse.target
    if target is None:
        return out
    stack: list[tuple[str, Mention]] = [("target", target)]
    seen: set[int] = set()
    while stack:
        role, m = stack.pop(0)
        if id(m) in seen:
            continue
        seen.add(id(m))
        for mod in m.mods:
            spec = RELATION_KINDS.get(mod.kind)
            if spec is not None and spec.tool is not None:
                out.append((role, m, mod))
            stack.extend(("anchor", a) for a in mod.anchors)
    return out


#: relation tools the verdict runs itself when the program did not (cheap ones: find_between's corridor
#: test costs ~10 ms a call, so "between" is only judged from the program's own calls)
_DIRECT_TOOLS = ("find_near", "find_above", "find_below", "find_on", "find_supporting", "find_inside")


def _direct_check(scene: Scene, owner: Mention, mod: Mod) -> tuple[list[int], int, list[dict[str, Any]]] | None:
    """The relation tool run once on the target's class, for a relation the program did not use (a
    single candidate needs no relation to be picked): (ids best first, how many hold, evidence)."""
    from ..toolbox.registry import ToolError, call_tool
    from .relations import RELATION_KINDS

    spec = RELATION_KINDS[mod.kind]
    heads = [a.head for a in mod.anchors if a.head and not a.pronoun]
    rows = _rows_of(scene, owner.head)
    if spec.tool not in _DIRECT_TOOLS or len(heads) != spec.n_anchors or not len(rows):
        return None
    if any(not len(_rows_of(scene, h)) or L.normalize(h) in _STRUCTURE_WORDS for h in heads):
        return None
    ids = [int(scene.ids[int(r)]) for r in rows]
    args: dict[str, Any] = {"target": ids, "anchor": heads[0]}
    try:
        res = call_tool(scene, str(spec.tool), args)
    except (ToolError, ValueError):
        return None
    if res.holds is None or not res.ids or not res.evidence:
        return None
    return [int(i) for i in res.ids], int(sum(res.holds)), [dict(e) for e in res.evidence[:1]]


def check_relations(scene: Scene, parse: Parse | None, verdict: Verdict, trace: Sequence[Any]) -> Verdict:
    """Relation falsity: a stated relation that holds for none of the candidates ("the lamp above the
    piano" where no lamp is above it) becomes a ``relation`` mismatch with the measured detail, and the
    alternatives are the candidates that match the rest, best first.

    Read from the executed program's ``trace``: a call step of a relation tool that holds for 0 of its
    candidates, whose best candidate misses by a clear margin (``_clearly_false``), matched to a
    non-negated relation of the parse with the same tool and anchor word. In a complete map, a relation
    of the target the program did not use (one candidate needs none) is checked with one direct tool
    call. In a complete map a false relation is ``not_found``; in a scan (``map_is_complete`` false)
    only a ``verdict_note``: speakers' relations are loose and scans' boxes noisy. Verdicts that are
    already ``not_found`` and navigation commands are left as they are."""
    if parse is None or parse.nav or parse.nav_between is not None or verdict.status == "not_found":
        return verdict
    from .relations import RELATION_KINDS

    mods = _relation_mods(parse)
    if not mods:
        return verdict
    id_to_row = {int(i): k for k, i in enumerate(scene.ids)}
    complete = map_is_complete(scene)
    # (mod index, tool, ids best first, number of candidates, evidence of the best) of false relations
    seen: list[tuple[int, str, list[int], int, dict[str, Any]]] = []
    done: set[int] = set()
    for t in trace:
        if getattr(t, "op", None) != "call" or getattr(t, "error", None) or getattr(t, "skipped", False):
            continue
        args = t.args or {}
        anchor_arg = args.get("anchor", args.get("anchor_a"))
        for k, (_role, _owner, mod) in enumerate(mods):
            if k in done or RELATION_KINDS[mod.kind].tool != t.tool:
                continue
            heads = [a.head for a in mod.anchors if a.head]
            if isinstance(anchor_arg, str) and heads and L.normalize(anchor_arg) not in {L.normalize(h) for h in heads}:
                continue
            done.add(k)
            if t.holds == 0 and t.ids and t.evidence:
                seen.append((k, str(t.tool), [int(i) for i in t.ids], int(t.n_ids), t.evidence[0]))
            break
    if complete:
        for k, (role, owner, mod) in enumerate(mods):
            if k in done or role != "target" or owner is not parse.target or mod.neg:
                continue
            got = _direct_check(scene, owner, mod)
            if got is not None and got[1] == 0:
                seen.append((k, str(RELATION_KINDS[mod.kind].tool), got[0], len(got[0]), got[2][0]))
    mismatches: list[Mismatch] = []
    notes: list[str] = []
    alt_rows: list[int] = []
    for k, tool, ids, n, ev in seen:
        role, owner, mod = mods[k]
        best = id_to_row.get(ids[0])
        if mod.neg or best is None or not _clearly_false(tool, ev):
            continue
        anchors = " and ".join(f"the {a.head}" for a in mod.anchors if a.head) or "it"
        words = " ".join(mod.words) or mod.kind
        head = owner.head or scene.labels[best]
        who = f"{scene.labels[best]} {int(scene.ids[best])}"
        measured = _evidence_words(tool, ev)
        detail = (f"no {head} is {words} {anchors}: " + (f"the best of the {n} {head}s, {who}" if n > 1 else who)
                  + (f", has {measured}" if measured else ""))
        phrase = f"{_phrase(owner)} {words} {anchors}".strip()
        if complete:
            mismatches.append(Mismatch(role, phrase, "relation", detail))
            if role == "target" and not alt_rows:
                alt_rows = [id_to_row[i] for i in ids if i in id_to_row]
        else:
            notes.append(f"{detail}; {UNCONFIRMED_RELATION}")
    if not mismatches:
        if not notes:
            return verdict
        return Verdict(verdict.status, verdict.mismatches, verdict.alternatives, verdict.question, verdict.options,
                       verdict.notes + tuple(notes))
    alternatives = _options(scene, alt_rows) if alt_rows else verdict.alternatives
    return Verdict(status="not_found", mismatches=verdict.mismatches + tuple(mismatches), alternatives=alternatives,
                   notes=verdict.notes + tuple(notes))
