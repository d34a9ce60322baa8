"""The offline compiler: English referring expression / navigation command -> ``Program``.

``compile_utterance(utterance, scene)`` tokenises, chunks and parses the sentence (``parser.py``), then
turns the parse into toolbox calls:

- the target class is the head noun of the target noun phrase, resolved against the scene's labels
  (``nouns.py``: exact / plural / synonym / broader word, then token overlap, noted);
- constraints on the target run in this order: exclusions (negated relations -> ``exclude``), soft
  filters (attributes and all relations but one: each keeps only the candidates for which it holds,
  and is skipped when it would keep none), then the *primary* constraint — the last superlative /
  ordinal / anchorless ordering in the sentence, else the last relation, else the attributes — whose
  full ranking the final ``pick`` indexes. So the program always ends with a best guess;
- anchors are compiled the same way (an anchor with its own relation is a nested sub-program whose
  best id is taken), pronoun anchors ("it", "them", "this couch") refer to the last object mentioned;
- viewpoint clauses give ``facing`` / ``standing_at`` / ``frame`` to the view-dependent tools.

To size soft filters, the compiler runs the filter tools at compile time on the given scene (it is
deterministic and cheap) and counts the candidates for which the relation holds; the program records
that count as the ``take`` of the next step. When the toolbox cannot be imported the compiler still
emits the same steps with a default ``take`` (half of the candidates).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from ..program.interpreter import Interpreter, StepError, StepSkipped
from ..program.ir import CallStep, GoBetweenStep, GoNearStep, PickStep, Program, VarRef
from ..toolbox.registry import all_tools
from .lexicon import ROOM_WORDS, attribute_accepted
from .nouns import NounIndex, noun_index
from .parser import Mention, Mod, Parse, View, chunk, parse_chunks, tokenize
from .relations import RELATION_KINDS
from .viewpoint import ENTRANCE_LABELS

MAX_TOKENS = 160  # longer inputs are cut (the rest is listed as ignored)
MAX_MODS = 6
MAX_DEPTH = 4  # nesting depth of noun phrases compiled as sub-programs
SURFACE_PREF = True
  # constraints compiled per noun phrase

_SIZE_METRIC = {"volume": "volume", "height": "height", "length": "length", "footprint": "footprint",
                "largest_face": "largest_face"}


class _Ctx:
    def __init__(self, scene, index: NounIndex, parse: Parse, embedder):
        self.scene = scene
        self.index = index
        self.parse = parse
        self.embedder = embedder
        self.steps: list[Any] = []
        # compile-time evaluation: the program's own interpreter binds each call step as it is emitted
        self.interp = Interpreter(scene)
        self.nvar = 0
        self.notes: list[str] = []
        self.ignored: list[str] = []
        self.tools = set(all_tools())
        self.last_anchor_ref: Any = None
        self.view_args: dict[str, Any] = {}
        self.front_of_ref: Any = None
        self.front_of_mention: Mention | None = None
        self.active: set[int] = set()  # noun phrases being compiled (guards pronoun cycles)
        self.understood: set[str] = set()  # unknown words that still resolved to a scene label

    # -------------------------------------------------------------- steps
    def new_var(self) -> str:
        self.nvar += 1
        return f"s{self.nvar}"

    def value(self, var: str) -> list[int] | None:
        """The ids a call step produced at compile time (None: not evaluated, or it failed)."""
        return self.interp.value(VarRef(var=var))

    def n_hold(self, var: str) -> int | None:
        """How many of them the relation holds for (None: unknown)."""
        b = self.interp.bindings.get(var)
        return None if b is None or b.failed or not b.holds else sum(b.holds)

    def ids_of(self, ref: Any) -> list[int] | None:
        if isinstance(ref, VarRef):
            return self.interp.value(ref)
        if isinstance(ref, list):
            return [int(x) for x in ref]
        if isinstance(ref, str):
            r = self.index.resolve(ref)
            return None if r is None else [int(self.scene.ids[k]) for k in sorted(r.rows)]
        return None

    def call(self, tool: str, args: dict[str, Any], why: str, force: bool = False) -> str | None:
        """Append a call step, evaluated now by the interpreter. None when it cannot run (unless
        ``force``: then the step is kept so that the executor reports the error)."""
        out = self.new_var()
        if tool in self.tools:
            try:
                self.interp.call(tool, args, out)
            except StepSkipped:
                pass  # depends on a step that could not be evaluated: keep it, unevaluated
            except StepError as e:
                internal = e.kind == "internal" and not isinstance(e.cause, ValueError)
                if internal:  # a tool bug must not break compilation
                    self.notes.append(f"{tool} failed at compile time: {type(e.cause).__name__}")
                elif e.kind in ("tool", "internal"):  # a ValueError: this step would fail at run time too
                    msg = e.tool_message
                    if force:
                        self.notes.append(f"{tool} ({why}) will fail: {msg}")
                        self.steps.append(CallStep(tool=tool, args=args, out=out, why=why))
                        return out
                    view_keys = [k for k in ("facing", "standing_at") if k in args]
                    if view_keys and any(k in msg for k in view_keys):
                        # the viewpoint object is one of the candidates ("facing the chairs, the chair on
                        # the left"): run without it
                        self.nvar -= 1
                        self.notes.append(f"{tool}: viewpoint dropped ({msg})")
                        rest = {k: v for k, v in args.items() if k not in view_keys}
                        if rest.get("frame") == "viewer":
                            rest.pop("frame")
                        return self.call(tool, rest, why)
                    self.notes.append(f"dropped {tool} ({why}): {msg}")
                    self.nvar -= 1
                    return None
                # kind "reference": an unbound variable; keep the step unevaluated
        self.steps.append(CallStep(tool=tool, args=args, out=out, why=why))
        return out

    def count(self, ref: Any) -> int | None:
        ids = self.ids_of(ref)
        return None if ids is None else len(ids)


# ------------------------------------------------------------------ public API
def compile_utterance(utterance: str, scene, embedder: Callable[[list[str]], Any] | None = None) -> Program:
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


def compile_debug(utterance: str, scene, embedder=None) -> tuple[Program, Parse | None, list[str]]:
    """``compile_utterance`` plus the intermediate parse and the compiler's notes (fallbacks, dropped
    relations). Arguments are not re-validated here."""
    toks = tokenize(utterance)
    extra: list[str] = []
    if len(toks) > MAX_TOKENS:
        extra = toks[MAX_TOKENS:]
        toks = toks[:MAX_TOKENS]
    index = noun_index(scene)
    if not toks or scene.n == 0:
        return Program(steps=[], utterance=utterance, engine="offline",
                       ignored_words=[t for t in toks if t.isalnum()] + extra), None, []
    chunks = chunk(toks, index)
    parse = parse_chunks(chunks, index)
    ctx = _Ctx(scene, index, parse, embedder)
    if parse.nav:
        _compile_navigation(ctx, parse)
    else:
        _compile_reference(ctx, parse)
    # the parser and the compiler may both report the same unused word (e.g. a dropped anchor): list it once
    seen = dict.fromkeys(w for w in parse.ignored + ctx.ignored if w.isalnum() and w not in ctx.understood)
    ignored = list(seen) + extra
    prog = Program(steps=ctx.steps, utterance=utterance, engine="offline", ignored_words=ignored)
    return prog, parse, parse.notes + ctx.notes


def explain_parse(utterance: str, scene) -> Parse:
    """The intermediate parse (for debugging and docs)."""
    index = noun_index(scene)
    return parse_chunks(chunk(tokenize(utterance)[:MAX_TOKENS], index), index)


# ------------------------------------------------------------------ compilation
def _compile_reference(ctx: _Ctx, parse: Parse) -> None:
    if parse.target is None:
        return
    _setup_views(ctx, parse.views, parse.target)
    res = _compile_np(ctx, parse.target, final=True)
    if res is None:
        return
    var, index = res
    ctx.steps.append(PickStep(source=VarRef(var=var), index=index, why="the answer"))


def _compile_navigation(ctx: _Ctx, parse: Parse) -> None:
    for cmd in parse.nav:
        ctx.view_args = {}
        ctx.front_of_ref = None
        if cmd.nav_between is not None:
            a, b = cmd.nav_between
            ra = _anchor_ref(ctx, a)
            rb = _anchor_ref(ctx, b)
            if a is b and isinstance(ra, str):
                ids = ctx.ids_of(ra) or []
                if len(ids) >= 2:
                    ra, rb = [ids[0]], [ids[1]]
            if ra is not None and rb is not None:
                ctx.steps.append(GoBetweenStep(a=ra, b=rb, why="go between"))
            continue
        if cmd.target is None:
            continue
        _setup_views(ctx, cmd.views, cmd.target)
        res = _compile_np(ctx, cmd.target, final=True)
        ctx.ignored.extend(cmd.ignored)
        if res is None:
            continue
        var, index = res
        if index == 0:
            ctx.steps.append(GoNearStep(target=VarRef(var=var, take=1), why=" ".join(cmd.target.words) or "go"))
        else:
            ids = ctx.value(var)
            if ids:
                ctx.steps.append(GoNearStep(target=[_index_into(ids, index)], why=" ".join(cmd.target.words)))
            else:
                ctx.steps.append(GoNearStep(target=VarRef(var=var, take=1), why=" ".join(cmd.target.words)))


def _index_into(ids: list[int], index: int | str) -> int:
    if index == "middle":
        return ids[(len(ids) - 1) // 2]
    k = int(index)
    k = max(-len(ids), min(len(ids) - 1, k))
    return ids[k]


def _setup_views(ctx: _Ctx, views: list[View], target: Mention | None = None) -> None:
    ctx.view_args = {}
    ctx.front_of_ref = None
    ctx.front_of_mention = None
    for v in views:
        if v.obj is not None and v.obj.pronoun and not v.obj.head and target is not None and target.head:
            # "when facing them": the target objects themselves
            r = ctx.index.resolve(target.head)
            if r is not None and v.role in {"facing", "standing_at", "back_to"}:
                ctx.view_args.setdefault("facing" if v.role == "facing" else "standing_at", r.ref)
            continue
        if v.role == "facing" and v.obj is not None:
            r = _anchor_ref(ctx, v.obj)
            if r is not None:
                ctx.view_args.setdefault("facing", r)
        elif v.role in {"standing_at", "back_to"} and v.obj is not None:
            r = _anchor_ref(ctx, v.obj)
            if r is not None:
                ctx.view_args.setdefault("standing_at", r)
        elif v.role == "enter":
            for lab in ENTRANCE_LABELS:
                r = ctx.index.resolve(lab)
                if r is not None and r.how in {"exact", "synonym"}:
                    ctx.view_args.setdefault("standing_at", r.ref)
                    break
        elif v.role == "front_of" and v.obj is not None:
            r = _anchor_ref(ctx, v.obj)
            if r is not None:
                ctx.front_of_ref = r
                ctx.front_of_mention = v.obj


def _resolve_head(ctx: _Ctx, m: Mention, role: str):
    if not m.head:
        return None
    r = ctx.index.resolve(m.head, ctx.embedder)
    if r is None or r.how == "overlap":
        for alt in m.alt_heads:  # "the sofa table" when the scene has no table: the sofa
            r2 = ctx.index.resolve(alt, ctx.embedder)
            if r2 is not None and r2.how in {"exact", "synonym"}:
                ctx.notes.append(f"{m.head!r} not in the scene; used {alt!r} ({role})")
                r = r2
                break
    if r is None:
        ctx.ignored.extend(m.words or m.head.split())
        ctx.notes.append(f"no scene object for {m.head!r} ({role})")
        return None
    if r.how in {"overlap", "embedding"}:
        ctx.notes.append(f"{m.head!r} matched scene label {r.ref!r} by {r.how} ({role})")
    if m.unknown:
        ctx.understood.update(m.words)
    return r


def _surface_ids(ctx: _Ctx, words: list[str]) -> list[int]:
    """Ids whose raw label is exactly the words as written (case-insensitive)."""
    text = " ".join(words)
    return [int(ctx.scene.ids[k]) for k, lab in enumerate(ctx.scene.labels) if lab.lower() == text]


def _anchor_ref(ctx: _Ctx, m: Mention, host: Mention | None = None) -> Any:
    """A reference to the anchor object(s): label phrase, VarRef (take 1) or explicit ids; None if unknown."""
    if m.pronoun and not m.head:
        ante = m.antecedent
        if ante is not None and ante is not m:
            if id(ante) in ctx.active or ante is host:
                # "the table that has chairs around it": "it" is the phrase being compiled — its class
                r = ctx.index.resolve(ante.head) if ante.head else None
                return r.ref if r is not None else ctx.last_anchor_ref
            return _anchor_ref(ctx, ante, host)
        return ctx.last_anchor_ref
    if m.head and m.head.split()[-1] in {"room"}:
        return None
    has_constraints = bool(m.attrs or m.mods or m.sup or m.ordinal)
    r = _resolve_head(ctx, m, "anchor")
    if r is None:
        return None
    if host is not None and host.head == m.head and host.words != m.words and not has_constraints:
        own, other = _surface_ids(ctx, m.words), _surface_ids(ctx, host.words)
        if own and other and not set(own) & set(other):
            ctx.last_anchor_ref = own
            return own
    if not has_constraints or r.n == 1:
        ref: Any = r.ref
        ctx.last_anchor_ref = ref
        return ref
    res = _compile_np(ctx, m, final=False)
    if res is None:
        ref = r.ref
    else:
        var, index = res
        ids = ctx.value(var)
        plural = m.plural and not (m.sup or m.ordinal)
        if plural:
            h = ctx.n_hold(var)
            ref = VarRef(var=var, take=h if h else None)
        elif index == 0:
            ref = VarRef(var=var, take=1)
        elif ids:
            ref = [_index_into(ids, index)]
        else:
            ref = VarRef(var=var, take=1)
    ctx.last_anchor_ref = ref
    return ref


def _is_superlative(item: tuple) -> bool:
    kind, obj = item[0], item[1]
    if kind in {"sup", "ord"}:
        return True
    mod: Mod = obj
    spec = RELATION_KINDS.get(mod.kind)
    if spec is None:
        return False
    if mod.ordinal:
        return True
    if not mod.anchors and spec.bare is not None:
        return True
    return spec.superlative


def _compile_np(ctx: _Ctx, m: Mention, final: bool) -> tuple[str, int | str] | None:
    """Compile a noun phrase with its constraints. Returns (variable, pick index)."""
    if id(m) in ctx.active or len(ctx.active) > MAX_DEPTH:
        return None
    ctx.active.add(id(m))
    try:
        return _compile_np_inner(ctx, m, final)
    finally:
        ctx.active.discard(id(m))


def _compile_np_inner(ctx: _Ctx, m: Mention, final: bool) -> tuple[str, int | str] | None:
    r = _resolve_head(ctx, m, "target" if final else "anchor")
    if r is None:
        if not final or not m.head:
            return None
        # the target class is not in the scene: keep the step so that running it reports the missing class
        # ("no object labelled 'piano' in this scene") instead of guessing an unrelated object
        out = ctx.call("select", {"target": m.head}, " ".join(m.words) or m.head, force=True)
        return (out, 0) if out else None
    else:
        base = r.ref
        if final and isinstance(base, str) and SURFACE_PREF:
            own = _surface_ids(ctx, m.words)
            labs = {ctx.scene.labels[k] for k in r.rows}
            if own and len(labs) > 1 and len(own) < r.n:
                base = own  # the scene has both "kitchen cabinet" and "kitchen cabinets": as written
        if final:
            same = [a for x in m.mods for a in x.anchors if a.head == m.head and a.words != m.words]
            if same:
                own = _surface_ids(ctx, m.words)
                other = _surface_ids(ctx, same[0].words)
                if own and other and not set(own) & set(other):
                    base = own  # "the kitchen cabinet closer to the kitchen cabinets": two raw labels
    why_np = " ".join(m.words) if m.words else (m.head or "")
    n_cand = ctx.count(base)
    cur: Any = base

    mods = m.mods[:MAX_MODS]
    if m.ordinal is not None and m.sup is None:
        # "the second chair from the left": the ordinal belongs to the ordering relation
        for x in mods:
            spec = RELATION_KINDS.get(x.kind)
            if not x.neg and x.ordinal is None and spec is not None and (
                    (not x.anchors and spec.bare is not None) or spec.superlative):
                x.ordinal = m.ordinal
                m.ordinal = None
                break
    negs = [x for x in mods if x.neg]
    pos_mods = [x for x in mods if not x.neg]

    # items in sentence order: relations, superlative, ordinal
    items: list[tuple] = [("mod", x, x.pos) for x in pos_mods]
    if m.sup is not None:
        items.append(("sup", m.sup, m.sup_pos))
    if m.ordinal is not None and m.sup is None:
        items.append(("ord", m.ordinal, -1))
    items.sort(key=lambda it: it[2])

    if n_cand == 1 and final:
        out = ctx.call("select", {"target": base}, why_np)
        return (out, 0) if out else None

    # 1. exclusions
    for x in negs:
        got = _relation_step(ctx, x, cur, m)
        if got is None:
            continue
        var, _idx = got
        h = ctx.n_hold(var)
        n_now = ctx.count(cur)
        if n_now is not None and n_now <= 1:
            continue  # nothing left to exclude from
        take = max(1, h or 1)
        if n_now:
            take = min(take, n_now - 1)
        out = ctx.call("exclude", {"target": cur, "remove": VarRef(var=var, take=take)},
                       f"not {' '.join(x.words)}")
        if out is not None and (ctx.count(VarRef(var=out)) or 1) > 0:
            cur = VarRef(var=out)

    m.neg_attrs = [a for a in m.neg_attrs if attribute_accepted(a)]
    if m.neg_attrs:
        out = ctx.call("filter_attributes", {"target": cur, "attributes": list(m.neg_attrs)},
                       "not " + " ".join(m.neg_attrs))
        n_now = ctx.count(cur) or 0
        if out is not None and n_now > 1:
            h = ctx.n_hold(out) or 1
            h = min(h, n_now - 1)
            out2 = ctx.call("exclude", {"target": cur, "remove": VarRef(var=out, take=h)},
                            "not " + " ".join(m.neg_attrs))
            if out2 is not None:
                cur = VarRef(var=out2)

    # the primary constraint: the last superlative / ordinal / anchorless ordering mentioned, else the last
    # relation ("the chair next to the desk, closest to the window": closest ranks those next to the desk)
    primary = None
    for it in reversed(items):
        if _is_superlative(it):
            primary = it
            break
    if primary is None and items:
        primary = items[-1]

    # 2. attributes (soft unless they are the only constraint)
    attrs = [a for a in m.attrs if a and attribute_accepted(a)]
    ctx.ignored.extend(a for a in m.attrs if a and not attribute_accepted(a))
    if attrs:
        out = ctx.call("filter_attributes", {"target": cur, "attributes": attrs}, " ".join(attrs))
        if out is not None:
            if primary is None:
                return out, 0
            h = ctx.n_hold(out)
            n_now = ctx.count(cur)
            if h is None and n_now:
                h = max(1, math.ceil(n_now / 2))
            if h and (n_now is None or h < n_now):
                cur = VarRef(var=out, take=h)

    # 3. soft relations
    for it in items:
        if it is primary:
            continue
        got = _item_step(ctx, it, cur, m)
        if got is None:
            continue
        var, idx = got
        n_now = ctx.count(cur)
        h = ctx.n_hold(var)
        if h == 0:
            continue  # the relation holds for no candidate: ignore it (soft)
        if not h:
            h = max(1, math.ceil(n_now / 2)) if n_now else None
        if idx not in (0, None):
            # an ordering read from the end ("on the right"): keep the other end
            ids = ctx.value(var)
            if ids and h:
                keep = ids[-h:] if idx != "middle" else ids[max(0, (len(ids) - h) // 2):][:h]
                cur = keep
            continue
        if h and (n_now is None or h < n_now):
            cur = VarRef(var=var, take=h)

    # 4. primary
    if primary is not None:
        got = _item_step(ctx, primary, cur, m)
        if got is not None:
            return got
    out = ctx.call("select", {"target": cur}, why_np)
    return (out, 0) if out else None


def _item_step(ctx: _Ctx, it: tuple, target: Any, m: Mention) -> tuple[str, int | str] | None:
    kind, obj = it[0], it[1]
    if kind == "mod":
        return _relation_step(ctx, obj, target, m)
    if kind == "sup":
        key, idx = obj
        k = m.ordinal or 1
        if idx != "middle":
            idx = (k - 1) if idx == 0 else -k
        return _order_step(ctx, key, idx, target, m.sup and " ".join(m.words))
    if kind == "ord":
        k = int(obj)
        idx = k - 1 if k > 0 else k
        return _order_step(ctx, "left", idx, target, f"ordinal {k}")
    return None


def _view_kwargs(ctx: _Ctx, anchor_ref: Any = None, anchor_m: Mention | None = None) -> dict[str, Any]:
    if ctx.front_of_ref is not None and (anchor_ref is None or anchor_ref == ctx.front_of_ref
                                         or (anchor_m is not None and anchor_m.pronoun)
                                         or (anchor_m is not None and ctx.front_of_mention is not None
                                             and anchor_m.head == ctx.front_of_mention.head)):
        return {"frame": "intrinsic"}
    kw: dict[str, Any] = {}
    if "facing" in ctx.view_args:
        kw["facing"] = ctx.view_args["facing"]
    if "standing_at" in ctx.view_args:
        kw["standing_at"] = ctx.view_args["standing_at"]
    if kw:
        kw["frame"] = "viewer"
    return kw


def _order_step(ctx: _Ctx, key: str, idx: int | str, target: Any, why: str | None) -> tuple[str, int | str] | None:
    why = why or key
    if key in _SIZE_METRIC:
        out = ctx.call("order_smallest_to_largest", {"target": target, "metric": _SIZE_METRIC[key]}, why)
    elif key == "bottom":
        out = ctx.call("order_bottom_to_top", {"target": target}, why)
    elif key in {"left", "front"}:
        tool = "order_left_to_right" if key == "left" else "order_front_to_back"
        kw = _view_kwargs(ctx)
        kw.pop("frame", None)
        out = ctx.call(tool, {"target": target, **kw}, why)
    else:
        return None
    return (out, idx) if out else None


def _relation_step(ctx: _Ctx, mod: Mod, target: Any, host: Mention) -> tuple[str, int | str] | None:
    kind = mod.kind
    why = " ".join(mod.words)
    if kind == "middle_of":
        kind = "near"
    spec = RELATION_KINDS.get(kind)
    if spec is None:
        return None
    ordinal = mod.ordinal
    anchors = [a for a in mod.anchors]
    if kind == "corner":
        out = ctx.call("find_objects_near_room_corner", {"target": target}, why)
        return (out, 0) if out else None
    refs: list[Any] = []
    room_only = bool(anchors)
    for a in anchors:
        if a.head and a.head.split()[-1] in ROOM_WORDS and not a.mods and ctx.index.resolve(a.head) is None:
            continue
        room_only = False
        ref = _anchor_ref(ctx, a, host)
        if ref is None:
            continue
        tids, aids = ctx.ids_of(target), ctx.ids_of(ref)
        if tids and aids and set(tids) <= set(aids):
            # "the box on top of the other box", "the window between two other windows": the anchor is the
            # target's own class, so every candidate is also an anchor; read the relation as an ordering
            group = _GROUP_RELATION.get(kind)
            if group is not None:
                # "the chair next to the other chair", "the pillow farthest from the other pillows": rank
                # each candidate against the other members of its class
                out = ctx.call("rank_within_group", {"target": target, "relation": group, "group": ref},
                               why + " (the others of its class)")
                return (out, _ord_index(ordinal, 0)) if out else None
            same = _SAME_CLASS.get(kind)
            if same is None:
                ctx.notes.append(f"relation {why!r} to the same class cannot be ranked; dropped")
                return None
            tool, idx = same
            kw: dict[str, Any] = {}
            if tool in {"order_left_to_right", "order_front_to_back"}:
                kw = _view_kwargs(ctx)
                kw.pop("frame", None)
            out = ctx.call(tool, {"target": target, **kw}, why + " (the others of its class)")
            return (out, idx) if out else None
        refs.append(ref)
    if anchors and not refs:
        if room_only and kind in {"left", "right", "front", "behind", "top", "bottom"}:
            pass  # "on the left side of the room": fall through to the anchorless ordering
        else:
            ctx.notes.append(f"relation {why!r} dropped: anchor not in the scene")
            return None
    if refs and spec.tool is not None:
        if spec.n_anchors == 2:
            if len(refs) == 1:
                a = refs[0]
                ids = ctx.ids_of(a) or []
                if len(ids) >= 2:
                    refs = [a, a]
                else:
                    return _simple(ctx, "find_near", target, refs[0], why, ordinal)
            out = ctx.call(spec.tool, {"target": target, "anchor_a": refs[0], "anchor_b": refs[1]}, why)
            return (out, _ord_index(ordinal, 0)) if out else None
        if len(refs) > 1:
            # "near the desk and the window": every anchor counts; soft on all but the last
            cur = target
            for ref in refs[:-1]:
                got = _anchored(ctx, kind, spec, cur, ref, None, why, None)
                if got is None:
                    continue
                h = ctx.n_hold(got[0])
                n_now = ctx.count(cur)
                if not h and n_now:
                    h = max(1, math.ceil(n_now / 2))
                if h and n_now and h < n_now:
                    cur = VarRef(var=got[0], take=h)
            return _anchored(ctx, kind, spec, cur, refs[-1], None, why, ordinal)
        return _anchored(ctx, kind, spec, target, refs[0], anchors[0] if anchors else None, why, ordinal)
    # anchorless
    if spec.bare is None:
        return None
    tool, idx = spec.bare
    if tool == "rank_within_group":
        # "the chair by itself", "the lone chair": against the other members of the target's class
        args: dict[str, Any] = {"target": target, "relation": idx}
        r = ctx.index.resolve(host.head) if host.head else None
        if r is not None and not isinstance(target, str):
            args["group"] = r.ref
        out = ctx.call(tool, args, why)
        return (out, _ord_index(ordinal, 0)) if out else None
    if tool == "find_objects_near_room_corner":
        out = ctx.call(tool, {"target": target}, why)
        return (out, 0) if out else None
    of_room = room_only or any(w in ROOM_WORDS for w in mod.words)  # "in the middle of the room"
    if idx == "middle" and not ordinal and not of_room and not _view_kwargs(ctx):
        # "the bed in the middle" (of its group, not of the room) with no viewpoint: the member with
        # others on both sides along the group's main axis
        out = ctx.call("rank_within_group", {"target": target, "relation": "middle"}, why)
        return (out, 0) if out else None
    if ordinal and ordinal != -1 and idx != "middle":
        idx = (ordinal - 1) if idx == 0 else -ordinal
    kw: dict[str, Any] = {}
    if tool in {"order_left_to_right", "order_front_to_back"}:
        kw = _view_kwargs(ctx)
        kw.pop("frame", None)
    out = ctx.call(tool, {"target": target, **kw}, why)
    return (out, idx) if out else None


# same-class relations ranked by ``rank_within_group`` (relation kind -> its ``relation`` argument)
_GROUP_RELATION: dict[str, str] = {
    "near": "clustered", "with": "clustered", "closest": "clustered",
    "farthest": "isolated", "far": "isolated",
    "between": "middle", "middle": "middle",
}

_SAME_CLASS: dict[str, tuple[str, int | str]] = {
    "on": ("order_bottom_to_top", -1), "above": ("order_bottom_to_top", -1), "top": ("order_bottom_to_top", -1),
    "below": ("order_bottom_to_top", 0), "bottom": ("order_bottom_to_top", 0),
    "supporting": ("order_bottom_to_top", 0), "has_on": ("order_bottom_to_top", 0),
    "between": ("order_left_to_right", "middle"), "middle": ("order_left_to_right", "middle"),
    "left": ("order_left_to_right", 0), "right": ("order_left_to_right", -1),
    "front": ("order_front_to_back", 0), "behind": ("order_front_to_back", -1),
}


def _anchored(ctx: _Ctx, kind: str, spec, target: Any, ref: Any, anchor_m: Mention | None, why: str,
              ordinal: int | None) -> tuple[str, int | str] | None:
    """One single-anchor relation call."""
    if spec.tool == "order_by_distance":
        out = ctx.call("order_by_distance", {"target": target, "anchor": ref, "order": spec.order}, why)
        return (out, _ord_index(ordinal, 0)) if out else None
    if spec.viewpoint:
        kw = {} if kind == "facing" else _view_kwargs(ctx, ref, anchor_m)
        out = ctx.call(spec.tool, {"target": target, "anchor": ref, **kw}, why)
        return (out, _ord_index(ordinal, 0)) if out else None
    if kind == "top":
        return _simple(ctx, "find_on", target, ref, why, ordinal)
    if kind == "bottom":
        return _simple(ctx, "find_near", target, ref, why, ordinal)
    return _simple(ctx, spec.tool, target, ref, why, ordinal)


def _ord_index(ordinal: int | None, base: int) -> int:
    if not ordinal:
        return base
    return ordinal - 1 if ordinal > 0 else ordinal


def _simple(ctx: _Ctx, tool: str, target: Any, anchor: Any, why: str, ordinal: int | None):
    out = ctx.call(tool, {"target": target, "anchor": anchor}, why)
    return (out, _ord_index(ordinal, 0)) if out else None
