"""The offline compiler: English referring expression / navigation command -> ``Program``.

``compile_utterance(utterance, scene)`` runs the stages in order, each on the previous one's value:

1. ``tokens.tokenize``: text -> tokens;
2. ``chunks.chunk``: tokens -> typed chunks (``ChunkKind``);
3. ``parser.parse_chunks``: chunks -> ``Parse`` (target noun phrase, relations, viewpoints);
4. ``constraints.plan_constraints``: each noun phrase -> typed constraints and which one is primary;
5. this module: constraints -> toolbox calls, emitted through ``builder.ProgramBuilder``.

For a noun phrase with candidates C: exclusions (negated relations -> ``exclude``), soft filters
(attributes and all constraints but the primary one: each keeps only the candidates for which it
holds, and is skipped when it would keep none), then the *primary* constraint whose full ranking the
final ``pick`` indexes, so the program always ends with a best guess. Anchors are compiled the same
way (an anchor with its own relation is a nested sub-program whose best id is taken); pronoun anchors
("it", "them", "this couch") refer to the last object mentioned; viewpoint clauses give ``facing`` /
``standing_at`` / ``frame`` to the view-dependent tools. To size the soft filters the builder runs
each call at compile time on the given scene (deterministic and cheap) and the program records the
count of candidates that hold as the ``take`` of the next step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from ..program.ir import CallStep, GoBetweenStep, GoNearStep, PickStep, Program, VarRef
from ..scene.attributes import attribute_evident, parse_attribute
from ..scene.geometry import pairwise_center_distance, size_metric
from ..scene.labels import normalize, phrase_matches_label, singular
from ..scene.model import Scene
from ..scene.observer import (
    VIEW_HALF_ANGLE_DEG,
    ViewerFrame,
    default_viewer,
    flat_front,
    known_front,
    room_centre,
    viewer_from_refs,
)
from .builder import ProgramBuilder
from .chunks import chunk
from .constraints import (
    Constraint,
    ConstraintPlan,
    OrdinalConstraint,
    RelationConstraint,
    SuperlativeConstraint,
    plan_constraints,
)
from .counts import between_order, near_count_order, side_count_order, stack_order
from .lexicon import ANCHOR_PROXIES, PART_LABEL_WORDS, PART_OWNERS, ROOM_WORDS
from .mentions import Mention, Mod, Parse, View
from .nouns import NounIndex, NounRef, noun_index
from .orientation import (
    facing_order,
    front_side_order,
    has_known_fronts,
    is_seat,
    is_table_like,
    side_facing_object,
    viewer_facing_order,
)
from .parser import PART_WORDS, parse_chunks
from .placement import end_order, middle_order, nearest_footprint_points, side_order, tucked_order
from .regions import region_key, region_marker_ids
from .relations import CONTACT_GAP, IMAGE_FACING_KINDS, RELATION_KINDS, VIEWER_FACING_KINDS, KindSpec
from .tokens import tokenize
from .view_phrases import ENTRANCE_LABELS

__all__ = ["MAX_TOKENS", "compile_debug", "compile_utterance", "explain_parse"]

MAX_TOKENS = 160  # longer inputs are cut (the rest is listed as ignored)
MAX_DEPTH = 4  # nesting depth of noun phrases compiled as sub-programs
JOINT_RANK_WEIGHT = 0.5  # joint scoring: a constraint's rank counts up to half of its holding
# the one object of the speaker's class keeps this prior: a label variant replaces it only when it holds for
# strictly more of the description's relations
VARIANT_PRIOR = 0.5
FLAT_DEPTH = 0.3  # metres: a candidate thinner than this (and than half its next side) is a flat panel

_SIZE_METRIC = {"volume": "volume", "height": "height", "length": "length", "footprint": "footprint",
                "largest_face": "largest_face"}

# same-class relations ranked by ``rank_within_group`` (relation kind -> its ``relation`` argument)
_GROUP_RELATION: dict[str, str] = {
    "near": "clustered", "with": "clustered", "closest": "clustered",
    "farthest": "isolated", "far": "isolated",
    "between": "middle", "middle": "middle", "end_of": "clustered", "long_side": "clustered", "tucked": "clustered", "untucked": "clustered",
    "against": "clustered", "side_of": "clustered",
}
# same-class relations read as an ordering of the class (tool, pick index)
_SAME_CLASS: dict[str, tuple[str, int | str]] = {
    "on": ("order_bottom_to_top", -1), "above": ("order_bottom_to_top", -1), "top": ("order_bottom_to_top", -1),
    "below": ("order_bottom_to_top", 0), "bottom": ("order_bottom_to_top", 0),
    "supporting": ("order_bottom_to_top", 0), "has_on": ("order_bottom_to_top", 0),
    "between": ("order_left_to_right", "middle"), "middle": ("order_left_to_right", "middle"),
    "left": ("order_left_to_right", 0), "right": ("order_left_to_right", -1),
    "front": ("order_front_to_back", 0), "behind": ("order_front_to_back", -1),
}
# a structure missing from the scene read as a height: index into the bottom-to-top order
_LEVEL_OF: dict[str, int] = {"ceiling": -1, "floor": 0, "ground": 0}
# counted / other members of the class (counts.py): vertical kinds -> the others are below the target
_STACK_KINDS: dict[str, bool] = {"on": True, "above": True, "top": True, "below": False, "bottom": False}
# "N others to its left": the view ordering and the side (+1: the others lie later in it)
_COUNT_SIDES: dict[str, tuple[str, int]] = {
    "left": ("order_left_to_right", 1), "right": ("order_left_to_right", -1),
    "front": ("order_front_to_back", 1), "behind": ("order_front_to_back", -1),
}
_VIEW_ORDERINGS = {"order_left_to_right", "order_front_to_back"}
_ROOM_STRUCTURES = {"wall", "floor", "ceiling"}
_FACING_PARTS = {"foot", "front", "end"}  # standing at these parts of X is looking at X
_ORIENTATION_KINDS = {"facing", "back_to"}  # relations read from the target's own front (orientation.py)
_SIDE_KINDS = {"left", "right", "front", "behind", "top", "bottom"}
_END_KINDS = {"end_of": "end", "long_side": "long", "tucked": "tucked", "untucked": "untucked"}  # parts of the anchor's footprint (placement.py)

Step = tuple[str, int | str]  # (variable, pick index into its ranking)
# the toolbox orderings an ordinal counts along ("the third from the left", "the second closest to the door")
_ORDERING_TOOLS = frozenset({"order_left_to_right", "order_front_to_back", "order_bottom_to_top",
                             "order_by_distance", "order_smallest_to_largest"})


def _ord_index(ordinal: int | None, base: int) -> int:
    if not ordinal:
        return base
    return ordinal - 1 if ordinal > 0 else ordinal


def _index_into(ids: list[int], index: int | str) -> int:
    if index == "middle":
        return ids[(len(ids) - 1) // 2]
    k = max(-len(ids), min(len(ids) - 1, int(index)))
    return ids[k]


def _compares(plan: ConstraintPlan) -> bool:
    """Does the noun phrase compare its class's members ("the lower cabinet", "the second chair")?"""
    return any(isinstance(it, (SuperlativeConstraint, OrdinalConstraint)) for it in plan.items)


_SIZE_ATOMS = frozenset({"big", "small"})


def _size_word(plan: ConstraintPlan) -> str | None:
    """The size the phrase gives its object ("the big printer", "a small table": "big" / "small"), None for
    none or both. A size word on a class with one object sets it apart from its kind: the label variants."""
    got = {x for a in plan.attrs for x in (parse_attribute(a) or ()) if x in _SIZE_ATOMS}
    return got.pop() if len(got) == 1 else None


def _relates_to_own_class(plan: ConstraintPlan, m: Mention) -> bool:
    """Is the noun phrase related to another member of its own class ("the door next to the other door")?"""
    return any(isinstance(it, RelationConstraint) and any(a.head == m.head for a in it.mod.anchors)
               for it in plan.items)


# parts named as written that the noun index maps to an object class ("with a silver frame" is not a picture,
# "with black handles", "with a lid", "on wheels"): after "with" / "has" they describe the object
_WRITTEN_PARTS = {"frame", "frames", "handle", "handles", "knob", "knobs", "lid", "lids", "wheel", "wheels", "trim",
                  "rim", "border", "legs"}


def _half(n: int | None) -> int | None:
    return max(1, math.ceil(n / 2)) if n else None


@dataclass
class _Views:
    """The viewpoint arguments of the current sentence / command."""

    args: dict[str, Any] = field(default_factory=dict)
    front_of_ref: Any = None
    front_of_mention: Mention | None = None


class _Compiler:
    def __init__(self, scene: Scene, index: NounIndex, embedder: Callable[[list[str]], Any] | None):
        self.scene = scene
        self.index = index
        self.embedder = embedder
        self.b = ProgramBuilder(scene, index)
        self.notes = self.b.notes  # one list, in the order things happened
        self.ignored: list[str] = []
        self.views = _Views()
        self.last_anchor_ref: Any = None
        self.active: set[int] = set()  # noun phrases being compiled (guards pronoun cycles)
        self.understood: set[str] = set()  # unknown words that still resolved to a scene label

    # -------------------------------------------------------------- sentences
    def compile_reference(self, parse: Parse) -> None:
        if parse.target is None:
            return
        self.setup_views(parse.views, parse.target)
        res = self.compile_np(parse.target, final=True)
        if res is not None:
            var, index = res
            if isinstance(index, int):
                var = self._ordinal_room(var, index)
            pick_index: int | Literal["middle"] = index if isinstance(index, int) else "middle"
            self.b.steps.append(PickStep(source=VarRef(var=var), index=pick_index, why="the answer"))

    def _ordinal_room(self, var: str, index: int) -> str:
        """"The third pillow from the left" where the constraints kept two pillows: an ordinal larger than the
        group it counts in says the speaker counts among more of them, so the ordering that made ``var`` is
        run again on the candidates before that narrowing (the group's source without its ``take``)."""
        n = self.b.count(VarRef(var=var))
        if n is None or n > (index if index >= 0 else -index - 1):
            return var
        step = next((st for st in reversed(self.b.steps) if isinstance(st, CallStep) and st.out == var), None)
        if step is None or step.tool not in _ORDERING_TOOLS:
            return var
        src = step.args.get("target")
        if not isinstance(src, VarRef) or src.take is None:
            return var
        wider = VarRef(var=src.var)
        if (self.b.count(wider) or 0) <= (index if index >= 0 else -index - 1):
            return var
        out = self.b.call(step.tool, {**step.args, "target": wider}, step.why + " (the ordinal counts among more)")
        if out is None:
            return var
        self.notes.append(f"ordinal {index + 1 if index >= 0 else index} beyond the {n} kept: counted among all")
        return out

    def compile_navigation(self, parse: Parse) -> None:
        for cmd in parse.nav:
            self.views = _Views()
            if cmd.nav_between is not None:
                self._go_between(*cmd.nav_between)
            elif cmd.target is not None:
                self._go_near(cmd)

    def _go_between(self, a: Mention, b: Mention) -> None:
        ra, rb = self.anchor_ref(a), self.anchor_ref(b)
        if a is b and isinstance(ra, str):
            ids = self.b.ids_of(ra) or []
            if len(ids) >= 2:
                ra, rb = [ids[0]], [ids[1]]
        if ra is not None and rb is not None:
            self.b.steps.append(GoBetweenStep(a=ra, b=rb, why="go between"))

    def _go_near(self, cmd: Parse) -> None:
        assert cmd.target is not None
        self.setup_views(cmd.views, cmd.target)
        res = self.compile_np(cmd.target, final=True)
        self.ignored.extend(cmd.ignored)
        if res is None:
            return
        var, index = res
        why = " ".join(cmd.target.words)
        ids = self.b.ranking(var) if index != 0 else None
        if ids:
            self.b.steps.append(GoNearStep(target=[_index_into(ids, index)], why=why))
        else:
            self.b.steps.append(GoNearStep(target=VarRef(var=var, take=1), why=why or ("go" if index == 0 else "")))

    # -------------------------------------------------------------- viewpoints
    def setup_views(self, views: list[View], target: Mention | None = None) -> None:
        self.views = _Views()
        for v in views:
            if v.obj is not None and v.obj.bare_pronoun and target is not None and target.head:
                # "when facing them": the target objects themselves
                r = self.index.resolve(target.head)
                if r is not None and v.role in {"facing", "standing_at", "back_to"}:
                    self.views.args.setdefault("facing" if v.role == "facing" else "standing_at", r.ref)
                continue
            self._one_view(v)

    def _one_view(self, v: View) -> None:
        if v.role == "enter":
            for lab in ENTRANCE_LABELS:
                r = self.index.resolve(lab)
                if r is not None and r.how in {"exact", "synonym"}:
                    self.views.args.setdefault("standing_at", r.ref)
                    return
            return
        if v.obj is None:
            return
        if v.role in {"side_left", "side_right"}:
            r = self.resolve_head(v.obj, "anchor")
            y = side_facing_object(self.scene, r.rows, v.role[5:]) if r is not None else None
            if y is not None:
                self.views.args.setdefault("facing", [y])
                self.notes.append(f"viewpoint: facing {self.scene.label_of(y)} {y} puts the {v.obj.head} on "
                                  f"your {v.role[5:]}")
            return
        key = {"facing": "facing", "standing_at": "standing_at", "back_to": "standing_at"}.get(v.role)
        if key == "standing_at" and v.role == "standing_at" and v.obj.part in _FACING_PARTS:
            key = "facing"  # "standing at the foot of the bed": at its end, looking along it (facing it)
        if key is None and v.role != "front_of":
            return
        r = self.anchor_ref(v.obj)
        if r is None:
            return
        if key is not None:
            self.views.args.setdefault(key, r)
        else:
            self.views.front_of_ref = r
            self.views.front_of_mention = v.obj

    def view_kwargs(self, anchor_ref: Any = None, anchor_m: Mention | None = None) -> dict[str, Any]:
        vw = self.views
        if vw.front_of_ref is not None and (anchor_ref is None or anchor_ref == vw.front_of_ref
                                            or (anchor_m is not None and anchor_m.pronoun)
                                            or (anchor_m is not None and vw.front_of_mention is not None
                                                and anchor_m.head == vw.front_of_mention.head)):
            return {"frame": "intrinsic"}
        kw: dict[str, Any] = {k: vw.args[k] for k in ("facing", "standing_at") if k in vw.args}
        if kw:
            kw["frame"] = "viewer"
        return kw

    def _ordering_kwargs(self, tool: str) -> dict[str, Any]:
        """Viewpoint arguments for an ordering tool (no frame argument)."""
        if tool not in _VIEW_ORDERINGS:
            return {}
        kw = self.view_kwargs()
        if kw.get("frame") == "intrinsic" and self.views.front_of_ref is not None:
            # "looking at the front of the chairs, the right most one": an ordering has no anchor to take
            # the front from; the observer faces those objects (from their front where it is known)
            return {"facing": self.views.front_of_ref}
        kw.pop("frame", None)
        return kw

    # -------------------------------------------------------------- nouns
    def resolve_head(self, m: Mention, role: str, host: Mention | None = None) -> NounRef | None:
        """The scene objects a noun phrase names. An anchor never falls back (compound modifier, word
        overlap) to its host's own class: "the towel on the towel rack" with no rack is not "on a towel"."""
        if not m.head:
            return None
        own = self.index.resolve(host.head) if host is not None and host.head else None

        def is_own(r: NounRef | None) -> bool:
            return r is not None and own is not None and bool(set(r.rows.tolist()) & set(own.rows.tolist()))

        r = self.index.resolve(m.head, self.embedder)
        if r is None or r.how == "overlap":
            for alt in m.alt_heads:  # "the sofa table" when the scene has no table: the sofa
                r2 = self.index.resolve(alt, self.embedder)
                if r2 is not None and r2.how in {"exact", "synonym"} and not is_own(r2):
                    self.notes.append(f"{m.head!r} not in the scene; used {alt!r} ({role})")
                    r = r2
                    break
        if r is not None and r.how in {"overlap", "embedding"} and is_own(r):
            r = None
        if r is None and role == "anchor":
            r = self._proxy(m, is_own)
        if r is None and role == "target" and m.head in PART_OWNERS:
            # "there are two armrests on it": the object that has them
            r = next((x for x in map(self.index.resolve, PART_OWNERS[m.head]) if x is not None), None)
            if r is not None:
                self.notes.append(f"{m.head!r} is a part: the target is a {r.ref}")
        if r is None:
            self.ignored.extend(m.words or m.head.split())
            self.notes.append(f"no scene object for {m.head!r} ({role})")
            return None
        if r.how in {"overlap", "embedding"}:
            self.notes.append(f"{m.head!r} matched scene label {r.ref!r} by {r.how} ({role})")
        if m.unknown:
            self.understood.update(m.words)
        return r

    def _proxy(self, m: Mention, is_own: Callable[[NounRef | None], bool]) -> NounRef | None:
        """An anchor the scene does not have, read through an object that stands where it is ("the chair
        closest to the window" with no window but a radiator under it; "the chair at the bar": the counter)."""
        head = m.head or ""
        for key in dict.fromkeys((head, head.split()[-1] if head else "")):
            for alt in ANCHOR_PROXIES.get(key, ()):
                r = self.index.resolve(alt)
                if r is not None and r.how == "exact" and not is_own(r):
                    self.notes.append(f"{head!r} not in the scene; read through the {alt} (anchor)")
                    if m.unknown:
                        self.understood.update(m.words)
                    return r
        return None

    def surface_ids(self, words: list[str]) -> list[int]:
        """Ids whose raw label is exactly the words as written (case-insensitive; a plural as written names
        its singular label too: "the trash cans" -> "trash can", not "recycling bin")."""
        got = self.index.surface.get(" ".join(words))
        if got is None and words and singular(words[-1]) != words[-1]:
            got = self.index.surface.get(" ".join(words[:-1] + [singular(words[-1])]))
        return list(got or ())

    def _distinct_surface(self, a: list[str], b: list[str]) -> list[int] | None:
        """The ids labelled exactly ``a`` when the scene also has ``b`` as a disjoint raw label."""
        own, other = self.surface_ids(a), self.surface_ids(b)
        return own if own and other and not set(own) & set(other) else None

    # -------------------------------------------------------------- anchors
    def anchor_ref(self, m: Mention, host: Mention | None = None) -> Any:
        """A reference to the anchor object(s): label phrase, VarRef (take 1) or explicit ids; None if unknown."""
        if m.classless and not m.head:
            return self._any_anchor(m, host)
        if m.bare_pronoun:
            own = self._own_class_one(m, host)
            return own if own is not None else self._pronoun_ref(m, host)
        if m.head and m.head.split()[-1] in {"room"}:
            return None
        attrs = self._evident(m.attrs)
        if len(attrs) < len(m.attrs) and not (m.mods or m.sup or m.ordinal):
            self.ignored.extend(a for a in m.attrs if a not in attrs)  # (compile_np lists them otherwise)
        has_constraints = bool(attrs or m.mods or m.sup or m.ordinal)
        r = self.resolve_head(m, "anchor", host)
        if r is None:
            return None
        if host is not None and host.head == m.head and host.words != m.words and not has_constraints:
            own = self._distinct_surface(m.words, host.words)
            if own is not None:
                self.last_anchor_ref = own
                return own
        ref: Any = r.ref if not has_constraints or r.n == 1 else self._constrained_anchor(m, r)
        self.last_anchor_ref = ref
        return ref

    def _any_anchor(self, m: Mention, host: Mention | None) -> Any:
        """"has a pink item on it", "it has objects on it": some object of any class but the room's structures
        and the host's own class — those its attributes fit when they fit some (all of them otherwise)."""
        own: set[int] = set()
        r = self.index.resolve(host.head) if host is not None and host.head else None
        if r is not None:
            own = set(r.rows.tolist())
        for head in m.but:  # "anything besides pillows"
            rb = self.index.resolve(head)
            if rb is not None:
                own.update(rb.rows.tolist())
        labs = self.index.norm_labels
        ids = [int(self.scene.ids[k]) for k in range(self.scene.n) if labs[k] not in _ROOM_STRUCTURES and k not in own]
        if not ids:
            return None
        ref: Any = ids
        attrs = self._evident(m.attrs)
        self.ignored.extend(a for a in m.attrs if a not in attrs)
        if attrs:
            out = self.b.call("filter_attributes", {"target": ids, "attributes": list(attrs)}, " ".join(m.words))
            h = self.b.holds(out) if out is not None else None
            if out is not None and h == 0:
                # "the desk with blue objects on it" and nothing reads blue: no such object here (the probe
                # step is not kept)
                if self.b.steps and getattr(self.b.steps[-1], "out", None) == out:
                    self.b.steps.pop()
                self.ignored.extend(m.words)
                return None
            if out is not None and h and h < len(ids):
                ref = VarRef(var=out, take=h)
        self.notes.append("a generic anchor ('item', 'objects'): any object it fits")
        self.last_anchor_ref = ref
        return ref

    def _own_class_one(self, m: Mention, host: Mention | None) -> Any:
        """"the shelf next to the tall skinny one", "the chair beside the black one": a "one" described by
        attributes, with no other antecedent, is another member of the host's own class, picked by them."""
        ante = m.antecedent
        if not (m.one and m.attrs) or m.sup or m.plural or host is None or not host.head \
                or not (ante is None or ante is m or ante is host or ante.head == host.head):
            return None
        one = Mention(head=host.head, attrs=list(m.attrs), words=list(m.attrs) + host.head.split())
        r = self.resolve_head(one, "anchor", None)
        if r is None or r.n < 2:
            return None
        ref = self._constrained_anchor(one, r)
        self.last_anchor_ref = ref
        return ref

    def _evident(self, attrs: Any) -> tuple[str, ...]:
        """The attribute words this scene can judge (material words no caption of the scene names are not)."""
        return tuple(a for a in attrs if a and attribute_evident(self.scene, a))

    def _plan(self, m: Mention) -> ConstraintPlan:
        """``plan_constraints`` without the attribute words the scene cannot judge (listed as ignored)."""
        plan = plan_constraints(m)
        attrs = self._evident(plan.attrs)
        if attrs == plan.attrs:
            return plan
        dropped = tuple(a for a in plan.attrs if a not in attrs)
        return replace(plan, attrs=attrs, rejected_attrs=plan.rejected_attrs + dropped)

    def _pronoun_ref(self, m: Mention, host: Mention | None) -> Any:
        ante = m.antecedent
        if ante is None or ante is m:
            return self.last_anchor_ref
        if id(ante) in self.active or ante is host:
            # "the table that has chairs around it": "it" is the phrase being compiled — its class
            r = self.index.resolve(ante.head) if ante.head else None
            return r.ref if r is not None else self.last_anchor_ref
        return self.anchor_ref(ante, host)

    def _constrained_anchor(self, m: Mention, r: NounRef) -> Any:
        if m.number and m.number >= 2 and m.mods and not (m.sup or m.ordinal or m.attrs or m.neg_attrs):
            # "between the three chairs by the wall": the counted group, as for a target
            plan = plan_constraints(m)
            if plan.items and not plan.exclusions and not any(it.is_ordering for it in plan.items):
                group = self._counted_group(plan, r.ref, m, m.number, plan.items)
                if group is not r.ref:
                    return group
        res = self.compile_np(m, final=False)
        if res is None:
            return r.ref
        var, index = res
        ids = self.b.ranking(var)
        plan = plan_constraints(m)
        if m.plural and not (m.sup or plan.ordinal):
            h = self.b.holds(var)
            return VarRef(var=var, take=h if h else None)
        if index != 0 and ids:
            return [_index_into(ids, index)]
        if not (m.attrs or m.neg_attrs) and plan.items and not any(it.is_ordering for it in plan.items):
            h = self.b.holds(var)
            if h and h > 1:
                # "underneath the mirror on the wall" with every mirror on a wall: a relation (no ordering)
                # says which objects qualify, not which one is meant, so any that qualify is the anchor (not
                # the first of them in the relation's ranking)
                return VarRef(var=var, take=h)
        return VarRef(var=var, take=1)

    # -------------------------------------------------------------- noun phrases
    def compile_np(self, m: Mention, final: bool) -> Step | None:
        """Compile a noun phrase with its constraints. Returns (variable, pick index)."""
        if id(m) in self.active or len(self.active) > MAX_DEPTH:
            return None
        self.active.add(id(m))
        try:
            return self._compile_np(m, final)
        finally:
            self.active.discard(id(m))

    def _compile_np(self, m: Mention, final: bool) -> Step | None:
        r = self._any_object(m) if m.classless and final else self.resolve_head(m, "target" if final else "anchor")
        if r is None:
            if not final or not m.head:
                return None
            # the target class is not in the scene: keep the step so that running it reports the missing
            # class ("no object labelled 'piano' in this scene") instead of guessing an unrelated object
            out = self.b.call("select", {"target": m.head}, " ".join(m.words) or m.head, force=True)
            return (out, 0) if out else None
        base = self._candidates(m, r, final)
        why_np = " ".join(m.words) if m.words else (m.head or "")
        plan = self._plan(m)
        if final and self.b.count(base) == 1 and (_compares(plan) or _size_word(plan) is not None or _relates_to_own_class(plan, m)
                                                   and not self._other_spelling_anchor(m)):
            base = self._with_variants(m, r, base, plan)
        elif final and self.b.count(base) == 1 and plan.items:
            base = self._variant_choice(m, r, base, plan)
        if self.b.count(base) == 1 and final:
            out = self.b.call("select", {"target": base}, why_np)
            return (out, 0) if out else None
        cur = self._exclude_relations(plan.exclusions, base, m)
        cur = self._exclude_attributes(plan.neg_attrs, cur)
        self.ignored.extend(plan.rejected_attrs)
        if plan.primary is not None and not plan.primary.is_ordering and len(plan.items) + bool(plan.attrs) > 1:
            got = self._joint(plan, cur, m)
            if got is not None:
                return got
        gplan, size = plan, m.number
        side = self._side_with_count(m)
        if side is not None:
            # "on the side with three chairs (pushed against the wall), the middle chair": the count names the
            # target's group; the "with" is not a relation to the other chairs
            gplan = self._plan(replace(m, mods=[x for x in m.mods if x is not side]))
            size = size or side.anchors[0].number
        if size and size >= 2 and gplan.primary is not None and gplan.primary.is_ordering \
                and not (isinstance(gplan.primary, RelationConstraint) and gplan.primary.kind == "alone"):
            # (an isolation, "the one by itself", is against the whole class, not within a counted group)
            group = self._counted_group(gplan, cur, m, size)
            if group is not cur:
                got = self.constraint_step(gplan.primary, group, m)
                if got is not None:
                    return got
        if plan.attrs:
            out = self.b.call("filter_attributes", {"target": cur, "attributes": list(plan.attrs)},
                              " ".join(plan.attrs))
            if out is not None:
                if plan.primary is None:
                    return out, 0  # the attributes are the only constraint
                cur = self._narrow(cur, out, self.b.holds(out))
        for it in plan.soft:
            cur = self._soft(it, cur, m)
        if plan.primary is not None:
            got = self.constraint_step(plan.primary, cur, m)
            if got is not None:
                return got
        out = self.b.call("select", {"target": cur}, why_np)
        return (out, 0) if out else None

    def _other_spelling_anchor(self, m: Mention) -> bool:
        """"the recycling bin left of the trash can" (one normalised class, two raw labels in the scene): the
        anchor is the other label's object, not another member of the target's own class."""
        return any(a.head == m.head and a.words != m.words and self._distinct_surface(m.words, a.words) is not None
                   for x in m.mods for a in x.anchors)

    def _any_object(self, m: Mention) -> NounRef | None:
        """A target no noun names ("it is wall mounted ..."): every object but the room's walls, floors and
        ceilings and the objects of its anchors' classes (what it is described against is something else)."""
        anchor_rows: set[int] = set()
        for mod in m.mods:
            for a in mod.anchors:
                r = self.index.resolve(a.head) if a.head and not a.unknown else None
                if r is not None:
                    anchor_rows.update(r.rows.tolist())
        labs = self.index.norm_labels
        rows = np.array([k for k in range(self.scene.n) if labs[k] not in _ROOM_STRUCTURES and k not in anchor_rows],
                        dtype=int)
        if not len(rows):
            return None
        self.notes.append("no target noun: every object is a candidate")
        return NounRef([int(self.scene.ids[k]) for k in rows], rows, "classless", "")

    def _candidates(self, m: Mention, r: NounRef, final: bool) -> Any:
        """The target's candidate set: the resolved class, or the raw label exactly as written when the scene
        holds two spellings of one normalised class ("kitchen cabinet" and "kitchen cabinets")."""
        base: Any = r.ref
        if not final:
            return base
        if isinstance(base, str):
            own = self.surface_ids(m.words)
            labs = {self.scene.labels[k] for k in r.rows}
            if own and len(labs) > 1 and len(own) < r.n:
                base = own
        same = [a for x in m.mods for a in x.anchors if a.head == m.head and a.words != m.words]
        if same:
            own2 = self._distinct_surface(m.words, same[0].words)
            if own2 is not None:
                base = own2  # "the kitchen cabinet closer to the kitchen cabinets": two raw labels
        return base

    def _with_variants(self, m: Mention, r: NounRef, base: Any, plan: ConstraintPlan) -> Any:
        """"The lower cabinet" with one "cabinet" and two "kitchen cabinets": a comparison needs at least two
        objects, so the speaker's class takes in the scene's labels with the same head word (the word as
        written too: "the lowest bin" is a trash can or a storage bin)."""
        written = m.words[-1:]
        heads = {w for w in ((m.head or "").split()[-1:] + written + [w[:-1] for w in written if w.endswith("s")])
                 if w}
        if not heads:
            return base
        labs = self.index.norm_labels
        rows = [k for k in range(self.scene.n) if labs[k].split()[-1:] and labs[k].split()[-1] in heads]
        size = _size_word(plan)
        same_head = len(rows)
        if len(rows) <= r.n and size:
            # no label shares the head word: a size word then takes in the broader class ("the big printer"
            # and a copier)
            rows += [self.scene.index_of(i) for i in sorted(set(self._variant_ids(m, r)) - {
                int(self.scene.ids[k]) for k in rows})]
        if len(rows) <= r.n:
            return base
        exact = set(self.b.ids_of(base) or [])
        kinds: dict[str, list[int]] = {}
        for k in rows[:same_head]:  # (not the broader class a size word takes in: "the small printer", copiers)
            if int(self.scene.ids[k]) not in exact:
                kinds.setdefault(labs[k], []).append(k)
        several = [g for g in kinds.values() if len(g) >= 2]
        if len(several) == 1:
            # a comparison contrasts members of one kind: one variant with several members is that kind ("the
            # larger table" with one table and two coffee tables, "the lower kitchen cabinet" with one kitchen
            # cabinet and two kitchen cabinets), the lone exact object is not among them
            self.notes.append(f"a comparison among one {m.head}: the label variant with several objects")
            return [int(self.scene.ids[k]) for k in several[0]]
        if size and not _compares(plan):
            # the size word is what sets the object apart from its kind: the largest / smallest of them
            metric = size_metric(self.scene, np.asarray(rows), self.scene.conv.size_metric)
            k = rows[int(np.argmax(metric) if size == "big" else np.argmin(metric))]
            self.notes.append(f"one {m.head} called {size}: the {'biggest' if size == 'big' else 'smallest'} of "
                              "its label variants")
            return [int(self.scene.ids[k])]
        self.notes.append(f"a comparison among one {m.head}: its label variants are candidates too")
        return [int(self.scene.ids[k]) for k in rows]

    def _variant_ids(self, m: Mention, r: NounRef) -> list[int]:
        """The scene's label variants of the speaker's class: labels ending with its head word, or members
        of its broader class ("table": desk, end table, coffee table ...; ``scene.labels.BROADER``)."""
        head = m.head or ""
        if not head:
            return []
        labs = self.scene.labels
        return [int(self.scene.ids[k]) for k in range(self.scene.n) if phrase_matches_label(head, labs[k])
                and not set(self.index.norm_labels[k].split()) & PART_LABEL_WORDS]

    def _variant_choice(self, m: Mention, r: NounRef, base: Any, plan: ConstraintPlan) -> Any:
        """One object of the speaker's class, but the description constrains it ("the table with three
        monitors on it" with one table and two desks): the label variants are scored on the relations
        together with the exact one; the exact label keeps a prior (a variant must hold for more
        relations than it)."""
        exact = self.b.ids_of(base) or []
        ids = self._variant_ids(m, r)
        if len(exact) != 1 or len(ids) < 2 or exact[0] not in ids:
            return base
        # relations that depend on an unrecorded viewpoint (left / right / in front / behind) say little here
        rels = [it for it in plan.items if isinstance(it, RelationConstraint) and it.mod.anchors
                and it.kind not in _SIDE_KINDS]
        if not rels:
            return base
        save = (len(self.b.steps), self.b.nvar, len(self.notes), len(self.ignored), set(self.understood),
                self.last_anchor_ref)
        n = len(ids)
        score = dict.fromkeys(ids, 0.0)
        score[exact[0]] += VARIANT_PRIOR
        used = 0
        for it in rels:
            got = self.constraint_step(it, ids, m)
            if got is None:
                continue
            var, idx = got
            held = set(self._held(var, idx, n))
            if 0 < len(held) < n:
                used += 1
                for i in held:
                    score[i] += 1.0
        best = max(ids, key=lambda i: (score[i], i == exact[0]))
        if best == exact[0] or not used:
            del self.b.steps[save[0]:]
            self.b.nvar = save[1]
            del self.notes[save[2]:]
            del self.ignored[save[3]:]
            self.understood, self.last_anchor_ref = save[4], save[5]
            return base
        self.notes.append(f"one {m.head} in the scene, but its label variants fit the description better")
        return [i for i in ids if i != exact[0]]

    def _held(self, var: str, idx: int | str | None, n_now: int | None) -> list[int]:
        """The candidates a constraint's result holds for (an ordering: its best end, ``h`` long)."""
        ids = self.b.ranking(var) or []
        h = self.b.holds(var)
        if h == 0:
            return []
        if not h:
            h = _half(n_now) or 0
        if idx in (0, None):
            return ids[:h]
        if idx == "middle":
            return ids[max(0, (len(ids) - h) // 2):][:h]
        return ids[-h:]

    def _joint(self, plan: ConstraintPlan, cur: Any, m: Mention) -> Step | None:
        """Several constraints, none of them an ordering ("the brown chair next to the desk, facing the
        window"): every candidate is scored on all of them together instead of filtering one after the
        other, so one constraint that is a little wrong cannot remove the right object for good. Each
        constraint gives a candidate 1 when it holds (when it holds for some but not all) plus up to
        ``JOINT_RANK_WEIGHT`` for its rank in that constraint's ordering. The result is the candidates in
        joint order (an ``intersect`` of that explicit order with the candidates)."""
        ids_all = self.b.ids_of(cur)
        if not ids_all or len(ids_all) < 2:
            return None
        results, attr_var = self._constraint_results(plan, cur, m, plan.items)
        if len(results) < 2:
            return results[-1] if results else None
        order = self._joint_order(results, ids_all, attr_var)
        out = self.b.call("intersect", {"target": order, "other": cur},
                          f"all {len(results)} constraints together (joint score)")
        return (out, 0) if out else None

    def _constraint_results(self, plan: ConstraintPlan, cur: Any, m: Mention, items: tuple[Constraint, ...]
                            ) -> tuple[list[tuple[str, int | str]], str | None]:
        """Each constraint run on the candidates ``cur``: the attribute filter first (its variable is also
        returned, for the tie-aware rank credit), then ``items``; constraints that give nothing are left out."""
        results: list[tuple[str, int | str]] = []
        attr_var = None
        if plan.attrs:
            out = self.b.call("filter_attributes", {"target": cur, "attributes": list(plan.attrs)},
                              " ".join(plan.attrs))
            if out is not None:
                results.append((out, 0))
                attr_var = out
        for it in items:
            got = self.constraint_step(it, cur, m)
            if got is not None:
                results.append(got)
        return results, attr_var

    def _joint_scores(self, results: list[tuple[str, int | str]], ids_all: list[int],
                      attr_var: str | None = None) -> tuple[dict[int, float], dict[int, int]]:
        """Per candidate: the joint score (per constraint result, 1 when it holds, if it holds for some but
        not all, plus up to ``JOINT_RANK_WEIGHT`` for the rank in its ordering; the attribute result
        ``attr_var`` gives tied scores the same rank credit) and the number of such informative
        constraints that hold."""
        n = len(ids_all)
        score = dict.fromkeys(ids_all, 0.0)
        nheld = dict.fromkeys(ids_all, 0)
        for var, idx in results:
            held = set(self._held(var, idx, n))
            rank = [i for i in (self.b.ranking(var) or []) if i in score]
            if idx not in (0, None):
                rank = rank[::-1]  # an ordering read from its end
            informative = 0 < len(held) < n
            pos = self._tied_positions(var, rank) if var == attr_var else list(range(len(rank)))
            for k, i in zip(pos, rank, strict=True):
                if informative and i in held:
                    score[i] += 1.0
                    nheld[i] += 1
                if len(rank) > 1:
                    score[i] += JOINT_RANK_WEIGHT * (1 - k / (len(rank) - 1))
                elif informative:
                    score[i] += JOINT_RANK_WEIGHT  # the one it holds for is also the first of its order
        return score, nheld

    def _joint_order(self, results: list[tuple[str, int | str]], ids_all: list[int],
                     attr_var: str | None = None) -> list[int]:
        """The candidates by joint score (:meth:`_joint_scores`); ties keep the input order."""
        score, _ = self._joint_scores(results, ids_all, attr_var)
        return sorted(ids_all, key=lambda i: -score[i])

    @staticmethod
    def _side_with_count(m: Mention) -> Mod | None:
        """The "with N <the target's own class>" relation of "the side with three chairs, the middle chair"."""
        for x in m.mods:
            if x.kind == "with" and not x.neg and len(x.anchors) == 1:
                a = x.anchors[0]
                if a.head == m.head and a.number and a.number >= 2 and not (a.mods or a.sup or a.ordinal):
                    return x
        return None

    def _counted_group(self, plan: ConstraintPlan, cur: Any, m: Mention, size: int,
                       items: tuple[Constraint, ...] | None = None) -> Any:
        """"The middle one of the three chairs against the wall", "the left one of the two by the door", "There
        are three chairs on a wall. It is the one in the middle": the ordering picks within the group the
        sentence counts, not within those a relation's threshold keeps (often one, or none) nor the whole
        class. The group is ``size`` candidates that fit the other constraints best (scored jointly) and stand
        together: of the candidates that fit best, the ``size`` closest to one another."""
        ids_all = self.b.ids_of(cur)
        if not ids_all or len(ids_all) <= size:
            return cur
        items = plan.soft if items is None else items
        results, attr_var = self._constraint_results(plan, cur, m, items)
        score, nheld = self._joint_scores(results, ids_all, attr_var)
        order = sorted(ids_all, key=lambda i: -score[i])
        best = max(nheld.values())
        pool = [i for i in order if nheld[i] == best]
        if len(pool) > size and (not results or any(not it.is_ordering for it in items)):
            # (no other constraint: "the bigger of the two monitors" among five is one of the two standing together)
            # (a group given by orderings only, "the two tables on the left", is their first ``size``)
            group = self._tightest(pool, size, score)
            order = group + [i for i in order if i not in group]
        out = self.b.call("intersect", {"target": order, "other": cur},
                          f"the {size} that fit the other constraints best and stand together (the group the "
                          f"sentence counts)")
        return VarRef(var=out, take=size) if out else cur

    def _tightest(self, pool: list[int], size: int, score: dict[int, float]) -> list[int]:
        """The ``size`` members of ``pool`` standing closest together: each member with its ``size - 1``
        nearest (centre distance on the floor), the group with the smallest sum of pairwise distances
        (then the best joint score). Returned in ``pool`` order."""
        rows = self.scene.indices(pool)
        d = pairwise_center_distance(self.scene, rows, rows, dims=2)
        best_key: tuple[float, float] | None = None
        best: list[int] = pool[:size]
        npair = max(1, size * (size - 1))
        for k in range(len(pool)):
            members = np.argsort(d[k], kind="stable")[:size]
            rest = np.setdiff1d(np.arange(len(pool)), members)
            spacing = float(d[np.ix_(members, members)].sum()) / npair
            # a group of exactly ``size``: the nearest member left out should stand apart from it
            out_gap = float(d[np.ix_(members, rest)].min()) if len(rest) else 0.0
            key = (spacing - out_gap, -sum(score[pool[j]] for j in members))
            if best_key is None or key < best_key:
                best_key, best = key, [pool[j] for j in sorted(members)]
        return best

    def _tied_positions(self, var: str, rank: list[int]) -> list[float]:
        """Rank positions of ``rank`` (ids, best first) where equal scores share their mean position: an
        attribute that does not tell two candidates apart ("wooden" with no caption, a colour they all have)
        gives them the same rank credit instead of favouring the lower id."""
        b = self.b.interp.bindings.get(var)
        by_id = {} if b is None else dict(zip(b.ids, b.scores, strict=False))
        if any(i not in by_id for i in rank):
            return [float(k) for k in range(len(rank))]
        out: list[float] = []
        k = 0
        while k < len(rank):
            j = k
            while j + 1 < len(rank) and abs(by_id[rank[j + 1]] - by_id[rank[k]]) <= 1e-9:
                j += 1
            out.extend([(k + j) / 2.0] * (j - k + 1))
            k = j + 1
        return out

    def _narrow(self, cur: Any, var: str, h: int | None) -> Any:
        """Keep the ``h`` best of ``var`` when that is fewer than the current candidates (half when unknown)."""
        n_now = self.b.count(cur)
        if h is None:
            h = _half(n_now)
        if h and (n_now is None or h < n_now):
            return VarRef(var=var, take=h)
        return cur

    def _exclude_relations(self, exclusions: tuple[RelationConstraint, ...], cur: Any, m: Mention) -> Any:
        for x in exclusions:
            self._negated = True  # "not facing a desk": facing_step gives the ones that do face it
            try:
                got = self.relation_step(x, cur, m)
            finally:
                self._negated = False
            if got is None:
                continue
            var = got[0]
            n_now = self.b.count(cur)
            if n_now is not None and n_now <= 1:
                continue  # nothing left to exclude from
            take = max(1, self.b.holds(var) or 1)
            if n_now:
                take = min(take, n_now - 1)
            out = self.b.call("exclude", {"target": cur, "remove": VarRef(var=var, take=take)}, f"not {x.why}")
            if out is not None and (self.b.count(VarRef(var=out)) or 1) > 0:
                cur = VarRef(var=out)
        return cur

    def _exclude_attributes(self, neg_attrs: tuple[str, ...], cur: Any) -> Any:
        """"the brown door, not the white one"."""
        if not neg_attrs:
            return cur
        why = "not " + " ".join(neg_attrs)
        out = self.b.call("filter_attributes", {"target": cur, "attributes": list(neg_attrs)}, why)
        n_now = self.b.count(cur) or 0
        if out is None or n_now <= 1:
            return cur
        h = min(self.b.holds(out) or 1, n_now - 1)
        out2 = self.b.call("exclude", {"target": cur, "remove": VarRef(var=out, take=h)}, why)
        return VarRef(var=out2) if out2 is not None else cur

    def _soft(self, it: Constraint, cur: Any, m: Mention) -> Any:
        """A non-primary constraint as a soft filter: keep the candidates for which it holds (none: skip)."""
        got = self.constraint_step(it, cur, m)
        if got is None:
            return cur
        var, idx = got
        n_now = self.b.count(cur)
        h = self.b.holds(var)
        if h == 0:
            return cur  # the relation holds for no candidate: ignore it (soft)
        if not h:
            h = _half(n_now)
        if idx not in (0, None):
            # an ordering read from the end ("on the right"): keep the other end
            ids = self.b.ranking(var)
            if ids and h:
                return ids[-h:] if idx != "middle" else ids[max(0, (len(ids) - h) // 2):][:h]
            return cur
        if h and (n_now is None or h < n_now):
            return VarRef(var=var, take=h)
        return cur

    # -------------------------------------------------------------- constraints -> calls
    def constraint_step(self, it: Constraint, target: Any, m: Mention) -> Step | None:
        if isinstance(it, RelationConstraint):
            return self.relation_step(it, target, m)
        if isinstance(it, SuperlativeConstraint):
            return self.order_step(it.key, it.index, target, it.why)
        if isinstance(it, OrdinalConstraint):
            return self.order_step("left", it.index, target, f"ordinal {it.k}")
        return None

    def _mostly_flat(self, target: Any) -> bool:
        """Most candidates are flat panels (doors, pictures, windows, boards: the thinnest side under FLAT_DEPTH
        and under half the next one): "the smallest of the doors" compares their faces, since a flat scan's
        depth (an open door's swing, a frame's thickness) says nothing of its size."""
        ids = self.b.ids_of(target)
        if not ids or len(ids) < 2:
            return False
        sz = np.sort(self.scene.aabb_size[self.scene.indices(ids)], axis=1)
        flat = (sz[:, 0] < FLAT_DEPTH) & (sz[:, 0] < 0.5 * sz[:, 1])
        return bool(2 * int(flat.sum()) > len(ids))

    def order_step(self, key: str, idx: int | str, target: Any, why: str) -> Step | None:
        if key in _SIZE_METRIC:
            metric = "largest_face" if key == "volume" and self._mostly_flat(target) else _SIZE_METRIC[key]
            out = self.b.call("order_smallest_to_largest", {"target": target, "metric": metric}, why)
        elif key == "bottom":
            out = self.b.call("order_bottom_to_top", {"target": target}, why)
        elif key in {"left", "front"}:
            tool = "order_left_to_right" if key == "left" else "order_front_to_back"
            out = self.b.call(tool, {"target": target, **self._ordering_kwargs(tool)}, why)
        else:
            return None
        return (out, idx) if out else None

    def relation_step(self, rc: RelationConstraint, target: Any, host: Mention) -> Step | None:
        kind = "near" if rc.kind == "middle_of" else rc.kind
        spec = RELATION_KINDS.get(kind)
        if spec is None:
            return None
        if kind in VIEWER_FACING_KINDS:
            return self.viewer_facing_step(kind, rc, target)
        if kind == "corner":
            out = self.b.call("find_objects_near_room_corner", {"target": target}, rc.why)
            return (out, _ord_index(rc.ordinal, 0)) if out else None
        anchors = list(rc.mod.anchors)
        if kind in {"with", "has_on", "contains"} and anchors and all(
                a.head and a.head.split()[-1] in PART_WORDS
                or kind == "with" and a.words and a.words[-1] in _WRITTEN_PARTS for a in anchors):
            # "the chair has a cream colored seat", "with a black back": a part of the target describes it
            self.notes.append(f"relation {rc.why!r} names a part of the object; not an anchor")
            self.understood.update(w for a in anchors for w in a.words)
            return None
        room_only = bool(anchors) and all(self._is_room(a) for a in anchors)
        refs: list[Any] = []
        for a in anchors:
            if self._is_room(a):
                continue
            if a.other and a.number and a.mods and a.head == host.head and _GROUP_RELATION.get(kind) == "middle":
                # "between two other monitors on a desk": the counted group is those two and the target
                a = replace(a, number=a.number + 1)
            ref = self.anchor_ref(a, host)
            if ref is None:
                continue
            if isinstance(ref, VarRef) and a.number and a.head == host.head and _GROUP_RELATION.get(kind) == "middle" \
                    and not self._same_class(target, ref):
                # "the one in the middle of the three chairs by the wall": the middle member of the counted group
                return self.same_class_step(kind, rc, ref, ref)
            if a.other and not a.pronoun and not self._same_class(target, ref):
                # "to the left of another gray trash can", "the similar lamp": the anchor is another member of
                # the target's own class (never the candidate itself), not the one its words fit best
                r_cls = self.index.resolve(a.head) if a.head else None
                if r_cls is not None and self._same_class(target, r_cls.ref):
                    ref = r_cls.ref
            if self._same_class(target, ref):
                if kind in {"with", "has_on", "contains"} and (a.number or a.plural) and not a.pronoun:
                    # "the shelf has 3 shelves", "the cabinet with 5 drawers": its own parts, not others
                    self.notes.append(f"relation {rc.why!r} names parts of the object; not an anchor")
                    self.understood.update(a.words)
                    return None
                if kind in _ORIENTATION_KINDS:
                    # "a chair facing another chair": each candidate's front against the others of its class
                    got = self.facing_step(kind, rc, target, [ref], same_class=True)
                    if got is not None:
                        return got
                return self.same_class_step(kind, rc, target, ref, a, host)
            refs.append(ref)
        if anchors and not refs and kind not in {"far", "farthest"}:
            level = _LEVEL_OF.get((anchors[0].head or "").split()[-1] if anchors[0].head else "")
            if level is not None:
                # "near the ceiling", "on the ground" with no such object in the scene: the highest / lowest
                out = self.b.call("order_bottom_to_top", {"target": target}, rc.why + " (height)")
                self.understood.update(anchors[0].words)
                if rc.ordinal and rc.ordinal > 0:  # "the second closest to the ground"
                    level = rc.ordinal - 1 if level == 0 else -rc.ordinal
                return (out, level) if out else None
        if anchors and not refs and room_only:
            got = self.region_step(kind, rc, target, anchors)
            if got is not None:
                return got
        if anchors and not refs and not (room_only and kind in _SIDE_KINDS):
            # ("on the left side of the room" falls through to the anchorless ordering)
            self.notes.append(f"relation {rc.why!r} dropped: anchor not in the scene")
            return None
        if refs and kind in _ORIENTATION_KINDS:
            got = self.facing_step(kind, rc, target, refs)
            if got is not None:
                return got
        if refs and kind in {"front", "behind"} and not self.views.args:
            got = self.own_front_step(kind, rc, target, refs)
            if got is not None:
                return got
        if refs and kind in _END_KINDS:
            got = self.end_step(kind, rc, target, refs)
            if got is not None:
                return got
            kind, spec = "near", RELATION_KINDS["near"]  # an anchor with no ends: by it
        if refs and rc.kind in {"side_of", "middle_of"}:
            got = self.side_step(rc, target, refs, host)
            if got is not None:
                return got
            # no side / middle can be told: the relation as it stands ("on the left side of": left of it), else by it
            kind = rc.mod.side_kind if rc.kind == "side_of" and rc.mod.side_kind in RELATION_KINDS else "near"
            spec = RELATION_KINDS[kind]
        if refs and spec.tool is not None:
            return self._anchored_relation(kind, spec, rc, target, refs, anchors)
        return self.anchorless_step(rc, spec, target, host, room_only)

    def region_step(self, kind: str, rc: RelationConstraint, target: Any, anchors: list[Mention]) -> Step | None:
        """"the sink in the bathroom", "far from the kitchen": distance to the objects that mark the region."""
        region = next((k for a in anchors if (k := region_key(a.words or [a.head or ""]))), None)
        ids = self.b.ids_of(target)
        if region is None or not ids or len(ids) < 2 or kind in _SIDE_KINDS:
            return None
        markers = region_marker_ids(self.scene, region, ids)
        if not markers:
            return None
        order = "farthest" if kind in {"far", "farthest"} else "closest"
        out = self.b.call("order_by_distance", {"target": target, "anchor": markers, "order": order},
                          f"{rc.why} the {region} (by its {', '.join(sorted({self.scene.label_of(i) for i in markers}))})")
        return (out, _ord_index(rc.ordinal, 0)) if out else None

    def facing_step(self, kind: str, rc: RelationConstraint, target: Any, refs: list[Any], same_class: bool = False
                    ) -> Step | None:
        """"the chair facing the tv", "with its back to the window": the candidates ranked by how well their
        own front (the scene's, else estimated: seats face their table, the rest the room centre) points at
        (away from) the anchor, as an explicit order intersected with the candidates."""
        ids = self.b.ids_of(target)
        anchor_ids = sorted({i for ref in refs for i in (self.b.ids_of(ref) or [])} - (set() if same_class else set(ids or [])))
        if not ids or not anchor_ids or len(ids) < 2:
            return None
        order, held = facing_order(self.scene, ids, anchor_ids, away=kind == "back_to")
        if getattr(self, "_negated", False):
            # "the chair that is not facing a desk": remove the ones that face it (a seat's estimated front
            # facing a table says it stands at that table, which is what the negation denies)
            if held in (0, len(ids)):
                return None
            out = self.b.call("intersect", {"target": order[:held], "other": target},
                              f"{rc.why} (by its front; seats face their table, others the open floor when not known)")
            return (out, 0) if out else None
        if held == len(ids) or (kind == "facing" and is_table_like(self.scene, anchor_ids)
                                and is_seat(self.scene, ids) and not has_known_fronts(self.scene, ids)):
            # all of them face it, or seats facing a table (their estimated fronts come from that table):
            # the facing says nothing, keep the positional reading
            return None
        why = f"{rc.why} (by its front; seats face their table, others the open floor when not known)"
        out = self.b.call("intersect", {"target": order, "other": target}, why)
        return (out, _ord_index(rc.ordinal, 0)) if out else None

    def own_front_step(self, kind: str, rc: RelationConstraint, target: Any, refs: list[Any]) -> Step | None:
        """"The table in front of the couch" with no viewpoint said, of an anchor with no known front that is
        not flat: by the anchor's estimated front (seats face their table, desk screens their seat, the rest
        the open floor), as an explicit order; None (the viewer's reading) when all or none lie there."""
        ids = self.b.ids_of(target)
        anchor_ids = [i for i in dict.fromkeys(i for ref in refs for i in (self.b.ids_of(ref) or []))
                      if i not in set(ids or [])]  # best-ranked anchors first ("a white desk")
        if not ids or not anchor_ids or len(ids) < 2:
            return None
        rows = self.scene.indices(anchor_ids)
        if any(known_front(self.scene, r) is not None or flat_front(self.scene, r) is not None for r in rows) \
                or any(self.scene.label_of(i) in {"wall", "walls", "floor", "ceiling"} for i in anchor_ids):
            return None
        order, held = front_side_order(self.scene, ids, anchor_ids, behind=kind == "behind")
        if held in (0, len(ids)):
            return None
        out = self.b.call("intersect", {"target": order, "other": target}, f"{rc.why} (by its own front, estimated)")
        return (out, _ord_index(rc.ordinal, 0)) if out else None

    def end_step(self, kind: str, rc: RelationConstraint, target: Any, refs: list[Any]) -> Step | None:
        """"the chair at the end of the table", "at the long side of the desk", "pushed in under the table",
        "pulled out from the desk": the candidates beyond one of the anchor's short ends (beside a long side;
        with their centre at or inside its footprint; at it but farthest out), as an explicit order of those
        that hold, best first. None (the plain "near" reading) when the anchor has no ends or none holds."""
        ids = self.b.ids_of(target)
        anchor_ids = sorted({i for ref in refs for i in (self.b.ids_of(ref) or [])} - set(ids or []))
        if not ids or not anchor_ids or len(ids) < 2:
            return None
        words = set(rc.mod.words) | {a.part for a in rc.mod.anchors if a.part}
        beds = all("bed" in self.scene.label_of(i).split() for i in anchor_ids)
        which = next((w for w in ("foot", "head") if w in words), None) if beds else None  # a bed's head is at a wall
        got = (tucked_order(self.scene, ids, anchor_ids, out=kind == "untucked") if kind in {"tucked", "untucked"}
               else end_order(self.scene, ids, anchor_ids, _END_KINDS[kind], which))
        if got is None or got[1] == 0:
            return None
        order, held = got
        how = {"end_of": "by its short ends", "long_side": "by its long sides", "tucked": "pushed in under it",
               "untucked": "at it, pulled out"}[kind]
        out = self.b.call("intersect", {"target": order[:held], "other": target}, f"{rc.why} ({how})")
        return (out, _ord_index(rc.ordinal, 0)) if out else None

    def side_step(self, rc: RelationConstraint, target: Any, refs: list[Any], host: Mention) -> Step | None:
        """"on the side of the table by the window", "on the same side of the table as the podium", "the far side
        of the desk" (``side_of``): the candidates beside the face of the anchor that the named object (the
        default viewer) lies off, or the face across; "in the middle of the table" (``middle_of``): the
        candidates at it nearest the middle of its long axis. An explicit order of those that hold, best first;
        None (the plain "near" reading) when no side or middle can be told."""
        ids = self.b.ids_of(target)
        anchor_ids = sorted({i for ref in refs for i in (self.b.ids_of(ref) or [])} - set(ids or []))
        if not ids or not anchor_ids or len(ids) < 2:
            return None
        if rc.kind == "middle_of":
            got, how = middle_order(self.scene, ids, anchor_ids), "by the middle of its long axis"
        else:
            face, side_ref = rc.mod.side_face, rc.mod.side_ref
            if side_ref is not None:
                ref = self.anchor_ref(side_ref, host)
                ref_ids = sorted(set(self.b.ids_of(ref) or []) - set(ids) - set(anchor_ids)) if ref is not None else []
                if not ref_ids:
                    return None
                pts = nearest_footprint_points(self.scene, ref_ids, anchor_ids)
                how = f"the side {'across from' if face == 'opposite' else 'toward'} {side_ref.head}"
                got = side_order(self.scene, ids, anchor_ids, pts, opposite=face == "opposite")
            else:
                viewer = self._relation_viewer(ids, anchor_ids)
                if face in {"viewer_left", "viewer_right"}:
                    how = f"its side on the viewer's {face[7:]}"
                    got = side_order(self.scene, ids, anchor_ids,
                                     direction=viewer.left if face == "viewer_left" else viewer.right)
                else:
                    how = f"the side {'away from' if face == 'viewer_far' else 'toward'} the viewer"
                    got = side_order(self.scene, ids, anchor_ids, viewer.position[None], opposite=face == "viewer_far")
        if got is None or got[1] == 0:
            return None
        order, held = got
        out = self.b.call("intersect", {"target": order[:held], "other": target}, f"{rc.why} ({how})")
        return (out, _ord_index(rc.ordinal, 0)) if out else None

    def _relation_viewer(self, ids: list[int], anchor_ids: list[int]) -> ViewerFrame:
        """The observer a view relation of these candidates to these anchors is read from: the sentence's
        viewpoint when it gives one, else the default observer of both (as the view tools choose it)."""
        t_rows, a_rows = self.scene.indices(ids), self.scene.indices(anchor_ids)
        kw = self.view_kwargs()
        f_ids = self.b.ids_of(kw["facing"]) if "facing" in kw else None
        s_ids = self.b.ids_of(kw["standing_at"]) if "standing_at" in kw else None
        viewer = viewer_from_refs(self.scene, None if not f_ids else self.scene.indices(f_ids),
                                  None if not s_ids else self.scene.indices(s_ids), a_rows)
        return viewer if viewer is not None else default_viewer(self.scene, np.concatenate([a_rows, t_rows]), a_rows)

    def viewer_facing_step(self, kind: str, rc: RelationConstraint, target: Any) -> Step | None:
        """"it is facing the viewer", "this chair is facing away": the candidates ranked by how well their
        own front (known, else estimated) points at (away from) the default observer, as an explicit order
        intersected with the candidates; nothing when every candidate or none faces that way."""
        ids = self.b.ids_of(target)
        if not ids or len(ids) < 2:
            return None
        side = kind.removeprefix("faces_") if kind in {"faces_left", "faces_right"} | IMAGE_FACING_KINDS else None
        order, held = viewer_facing_order(self.scene, ids, away=kind == "back_to_viewer", side=side)
        if held in (0, len(ids)):
            return None
        why = f"{rc.why} (by its front against the default viewpoint; seats face their table, others the open floor)"
        out = self.b.call("intersect", {"target": order, "other": target}, why)
        return (out, _ord_index(rc.ordinal, 0)) if out else None

    def _is_room(self, a: Mention) -> bool:
        head = a.head
        return bool(head) and head is not None and (head.split()[-1] in ROOM_WORDS or region_key(head.split()[-1:])
                                                    is not None) and not a.mods and self.index.resolve(head) is None

    def _same_class(self, target: Any, ref: Any) -> bool:
        tids, aids = self.b.ids_of(target), self.b.ids_of(ref)
        return bool(tids and aids and set(tids) <= set(aids))

    def same_class_step(self, kind: str, rc: RelationConstraint, target: Any, ref: Any,
                        anchor: Mention | None = None, host: Mention | None = None) -> Step | None:
        """The anchor is the target's own class ("the chair next to the other chair", "the box on top of the
        other box"): rank each candidate against the other members, or read the relation as an ordering."""
        why = rc.why + " (the others of its class)"
        if anchor is not None and not rc.ordinal:
            got = self._counted_others(kind, rc, target, ref, anchor, host)
            if got is not None:
                return got
        group = _GROUP_RELATION.get(kind)
        if group is not None:
            out = self.b.call("rank_within_group", {"target": target, "relation": group, "group": ref}, why)
            return (out, _ord_index(rc.ordinal, 0)) if out else None
        same = _SAME_CLASS.get(kind)
        if same is None:
            self.notes.append(f"relation {rc.why!r} to the same class cannot be ranked; dropped")
            return None
        tool, idx = same
        out = self.b.call(tool, {"target": target, **self._ordering_kwargs(tool)}, why)
        return (out, idx) if out else None

    def _counted_others(self, kind: str, rc: RelationConstraint, target: Any, ref: Any,
                        anchor: Mention, host: Mention | None = None) -> Step | None:
        """A relation to a counted or explicitly other member of the target's own class, read against each
        candidate's own neighbours (``counts.py``): "two other monitors to the right of it", "behind three
        other bookshelves", "between two other chairs", "next to the other three pillows", "the picture above
        another picture". None when the reading does not apply or holds for no candidate (the whole-class
        reading stays)."""
        n = anchor.number if anchor.number and anchor.number > 0 else None
        if not (n or anchor.other):
            return None
        cands, members = self.b.ids_of(target), self.b.ids_of(ref)
        if not cands or not members or len(cands) < 2:
            return None
        group = sorted(set(members) | set(cands))
        how = ""
        if kind in _STACK_KINDS:
            order, held = stack_order(self.scene, cands, group, _STACK_KINDS[kind], n)
            how = "stacked with it"
        elif kind in _COUNT_SIDES and (n or anchor.other):
            plain = not n
            n = n or 1
            tool, sign = _COUNT_SIDES[kind]
            out = self.b.call(tool, {"target": group, **self._ordering_kwargs(tool)}, rc.why + " (its class)")
            b = self.b.interp.bindings.get(out) if out else None
            if b is None or b.failed or not b.scores:
                return None
            coord = {int(i): -float(s) for i, s in zip(b.ids, b.scores, strict=False)}
            if any(i not in coord for i in group):
                return None
            # "two chairs to the right, and one chair to the left": the counts on both ends of that axis add up
            total = n + sum(a2.number or 0 for x in (host.mods if host is not None else []) if x is not rc.mod
                            and not x.neg and _COUNT_SIDES.get(x.kind, ("",))[0] == tool
                            for a2 in x.anchors if a2.head == anchor.head and a2.number)
            order, held = side_count_order(self.scene, cands, group, coord, n, sign, total)
            if plain:
                # "to the left of another chair": its nearest member on its right; the class's left end first
                hold_ids = sorted(order[:held], key=lambda i: sign * coord[i])
                order = hold_ids + order[held:]
            how = f"{n} of its {total} nearest of its class on that side"
        elif kind == "between" and n == 2 and anchor.other and len(group) > 3:
            order, held = between_order(self.scene, cands, group)
            how = "its two nearest of its class on either side"
        elif _GROUP_RELATION.get(kind) == "clustered" and n and n >= 2:
            order, held = near_count_order(self.scene, cands, group, n)
            how = f"its {n} nearest of its class next to it"
        else:
            return None
        if not held:
            return None
        out = self.b.call("intersect", {"target": order[:held], "other": target}, f"{rc.why} ({how})")
        return (out, 0) if out else None

    def _anchored_relation(self, kind: str, spec: KindSpec, rc: RelationConstraint, target: Any,
                           refs: list[Any], anchors: list[Mention]) -> Step | None:
        if spec.n_anchors == 2:
            return self._two_anchor(spec, rc, target, refs)
        if len(refs) > 1:
            # "near the desk and the window": every anchor counts; soft on all but the last
            cur = target
            for ref in refs[:-1]:
                got = self.anchored(kind, spec, cur, ref, None, rc.why, None)
                if got is not None:
                    h = self.b.holds(got[0])
                    n_now = self.b.count(cur)
                    if not h and n_now:
                        h = _half(n_now)
                    if h and n_now and h < n_now:
                        cur = VarRef(var=got[0], take=h)
            return self.anchored(kind, spec, cur, refs[-1], None, rc.why, rc.ordinal)
        return self.anchored(kind, spec, target, refs[0], anchors[0] if anchors else None, rc.why, rc.ordinal)

    def _two_anchor(self, spec: KindSpec, rc: RelationConstraint, target: Any, refs: list[Any]) -> Step | None:
        """"between A and B"; one plural anchor ("between the two beds") gives both."""
        if len(refs) == 1:
            ids = self.b.ids_of(refs[0]) or []
            if len(ids) < 2:
                return self._simple("find_near", target, refs[0], rc.why, rc.ordinal)
            refs = [refs[0], refs[0]]
        assert spec.tool is not None
        out = self.b.call(spec.tool, {"target": target, "anchor_a": refs[0], "anchor_b": refs[1]}, rc.why)
        return (out, _ord_index(rc.ordinal, 0)) if out else None

    def anchorless_step(self, rc: RelationConstraint, spec: KindSpec, target: Any, host: Mention,
                        room_only: bool) -> Step | None:
        """"on the left", "in the back", "by itself", "in the middle"."""
        if spec.bare is None:
            return None
        tool, idx = spec.bare
        if tool == "rank_within_group":
            # "the chair by itself", "the lone chair": against the other members of the target's class
            args: dict[str, Any] = {"target": target, "relation": idx}
            r = self.index.resolve(host.head) if host.head else None
            if r is not None and not isinstance(target, str):
                args["group"] = r.ref
            out = self.b.call(tool, args, rc.why)
            return (out, _ord_index(rc.ordinal, 0)) if out else None
        if tool == "find_objects_near_room_corner":
            out = self.b.call(tool, {"target": target}, rc.why)
            return (out, 0) if out else None
        ordinal = rc.ordinal
        of_room = room_only or any(w in ROOM_WORDS for w in rc.mod.words)  # "in the middle of the room"
        ids2 = self.b.ids_of(target) if idx == "middle" and not ordinal and not self.view_kwargs() else None
        if ids2 is not None and len(ids2) == 2:
            # "the ottoman in the middle", "the coffee table in the center of the room" with two of them: two
            # objects have no middle one, so the middle is the room's (the one nearer the room centre)
            rows = self.scene.indices(ids2)
            d = np.hypot(*(self.scene.centers[rows, :2] - room_centre(self.scene)[None, :]).T)
            order = [ids2[k] for k in np.argsort(d, kind="stable")]
            out = self.b.call("intersect", {"target": order, "other": target}, rc.why + " (of the room: nearer its centre)")
            return (out, 0) if out else None
        if idx == "middle" and not ordinal and not of_room and not self.view_kwargs():
            # "the bed in the middle" (of its group, not of the room) with no viewpoint: the member with
            # others on both sides along the group's main axis
            out = self.b.call("rank_within_group", {"target": target, "relation": "middle"}, rc.why)
            return (out, 0) if out else None
        if ordinal == -1 and idx in (0, -1):
            # "the last chair from the left" is the far end of that ordering: the rightmost
            idx = -1 if idx == 0 else 0
        elif ordinal and ordinal > 0 and idx != "middle":
            idx = (ordinal - 1) if idx == 0 else -ordinal
        kw = self._ordering_kwargs(tool)
        target = self._in_view(target, kw, rc.why)
        out = self.b.call(tool, {"target": target, **kw}, rc.why)
        return (out, idx) if out else None

    def _in_view(self, target: Any, kw: dict[str, Any], why: str) -> Any:
        """With a viewpoint said ("facing the bed, the lamp on the left"), a position phrase is among the
        candidates the observer sees: within +-60 deg of the viewing direction, ahead of them. Applied when
        at least two of three or more are in view and some are not (an explicit intersect step); never to
        the room's walls (the side walls are the ones out of view). Superlatives ("the left-most one") keep
        every candidate."""
        if not kw:
            return target
        ids = self.b.ids_of(target)
        f_ids = self.b.ids_of(kw["facing"]) if "facing" in kw else None
        s_ids = self.b.ids_of(kw["standing_at"]) if "standing_at" in kw else None
        if not ids or len(ids) < 3 or (f_ids is None and s_ids is None) or set(f_ids or []) & set(ids):
            return target
        t_rows = self.scene.indices(ids)
        if any(normalize(str(self.scene.labels[r])) in _ROOM_STRUCTURES for r in t_rows):
            return target  # "the wall on the right": the side walls are the ones out of view
        f_rows = None if not f_ids else self.scene.indices(f_ids)
        s_rows = None if not s_ids else self.scene.indices(s_ids)
        if s_rows is not None:
            t_rows = t_rows[~np.isin(t_rows, s_rows)]
            if len(t_rows) < 3:
                return target
        viewer = viewer_from_refs(self.scene, f_rows, s_rows, t_rows)
        if viewer is None:
            return target
        c = self.scene.centers[t_rows, :2]
        seen = (np.abs(viewer.bearing_deg(c)) <= VIEW_HALF_ANGLE_DEG) & (viewer.depth(c) > 0)
        if seen.sum() < 2 or seen.all():
            return target
        keep = [int(self.scene.ids[r]) for r in t_rows[seen]]
        out = self.b.call("intersect", {"target": keep, "other": target}, f"{why} (the ones in view)")
        return VarRef(var=out, take=None) if out else target

    def anchored(self, kind: str, spec: KindSpec, target: Any, ref: Any, anchor_m: Mention | None, why: str,
                 ordinal: int | None) -> Step | None:
        """One single-anchor relation call."""
        assert spec.tool is not None
        if spec.tool == "order_by_distance":
            out = self.b.call("order_by_distance", {"target": target, "anchor": ref, "order": spec.order}, why)
            return (out, _ord_index(ordinal, 0)) if out else None
        if spec.viewpoint:
            kw = {} if kind == "facing" else self.view_kwargs(ref, anchor_m)
            out = self.b.call(spec.tool, {"target": target, "anchor": ref, **kw}, why)
            return (out, _ord_index(ordinal, 0)) if out else None
        tool = {"top": "find_on", "bottom": "find_near"}.get(kind, spec.tool)
        if kind == "against":  # in contact: the smallest gap, holding within CONTACT_GAP
            out = self.b.call(tool, {"target": target, "anchor": ref, "max_distance": CONTACT_GAP}, why)
            return (out, _ord_index(ordinal, 0)) if out else None
        got = self._simple(tool, target, ref, why, ordinal)
        if kind == "on" and got is not None and anchor_m is not None and (anchor_m.head or "").endswith("wall") \
                and self.b.holds(got[0]) == 0 and (self.b.count(target) or 0) > 1:
            # nothing hangs on the wall ("the chairs on the wall", "the bed on the far wall"): floor-standing
            # objects are "on" a wall when they stand against it, so the candidates rank by closeness
            return self._simple("find_near", target, ref, why + " (against the wall: nothing hangs on it)", ordinal)
        return got

    def _simple(self, tool: str, target: Any, anchor: Any, why: str, ordinal: int | None) -> Step | None:
        out = self.b.call(tool, {"target": target, "anchor": anchor}, why)
        return (out, _ord_index(ordinal, 0)) if out else None


# ------------------------------------------------------------------ public API
def compile_utterance(utterance: str, scene: Scene, embedder: Callable[[list[str]], Any] | None = None) -> Program:
    """Compile an English utterance into a Program for ``scene``.

    ``embedder`` (optional): a callable mapping a list of strings to an (n, d) array of sentence
    embeddings, used only to match unknown nouns to scene labels.
    """
    if not isinstance(utterance, str):
        raise ValueError(f"utterance must be a string, got {type(utterance).__name__}")
    if scene is None or not hasattr(scene, "labels") or not hasattr(scene, "ids"):
        raise ValueError(f"scene must be a sort3d Scene, got {type(scene).__name__}")
    if embedder is not None and not callable(embedder):
        raise ValueError("embedder must be callable (list[str] -> array) or None")
    return compile_debug(utterance, scene, embedder)[0]


def compile_debug(utterance: str, scene: Scene, embedder: Callable[[list[str]], Any] | None = None
                  ) -> tuple[Program, Parse | None, list[str]]:
    """``compile_utterance`` plus the intermediate parse and the compiler's notes (fallbacks, dropped
    relations). Arguments are not re-validated here."""
    toks = tokenize(utterance)
    extra = toks[MAX_TOKENS:]
    toks = toks[:MAX_TOKENS]
    index = noun_index(scene)
    if not toks or scene.n == 0:
        return Program(steps=[], utterance=utterance, engine="offline",
                       ignored_words=[t for t in toks if t.isalnum()] + extra), None, []
    parse = parse_chunks(chunk(toks, index), index)
    comp = _Compiler(scene, index, embedder)
    if parse.nav:
        comp.compile_navigation(parse)
    else:
        comp.compile_reference(parse)
    # the parser and the compiler may both report the same unused word (e.g. a dropped anchor): list it once
    seen = dict.fromkeys(w for w in parse.ignored + comp.ignored if w.isalnum() and w not in comp.understood)
    prog = comp.b.program(utterance, list(seen) + extra)
    return prog, parse, parse.notes + comp.notes


def explain_parse(utterance: str, scene: Scene) -> Parse:
    """The intermediate parse (for debugging and docs)."""
    index = noun_index(scene)
    return parse_chunks(chunk(tokenize(utterance)[:MAX_TOKENS], index), index)
