"""Stage 4: a noun phrase -> its typed constraints and the plan for compiling them.

``plan_constraints(m)`` reads a ``Mention`` (never changes it) and returns a :class:`ConstraintPlan`:
the exclusions (negated relations), the attribute filters, the positive constraints in sentence
order and which of them is *primary* (the last superlative / ordinal / anchorless ordering, else the
last relation). An ordinal on the noun ("the second chair from the left") moves to the ordering
relation it belongs to.
"""

from __future__ import annotations

from dataclasses import dataclass

from .lexicon import attribute_accepted
from .mentions import Mention, Mod
from .relations import RELATION_KINDS

MAX_MODS = 6  # constraints compiled per noun phrase


@dataclass(frozen=True)
class RelationConstraint:
    """A relation phrase ("next to the door", "second from the left") with its effective ordinal."""

    mod: Mod
    ordinal: int | None
    pos: int

    @property
    def kind(self) -> str:
        return self.mod.kind

    @property
    def why(self) -> str:
        return " ".join(self.mod.words)

    @property
    def is_ordering(self) -> bool:
        """Ranks rather than filters: an ordinal, an anchorless ordering ("on the left") or a superlative
        relation ("closest to")."""
        spec = RELATION_KINDS.get(self.mod.kind)
        if spec is None:
            return False
        if self.ordinal:
            return True
        if not self.mod.anchors and spec.bare is not None:
            return True
        return spec.superlative


@dataclass(frozen=True)
class SuperlativeConstraint:
    """"the largest", "the top one", "the second tallest": an ordering key and the pick index."""

    key: str
    index: int | str
    pos: int
    why: str

    is_ordering = True


@dataclass(frozen=True)
class OrdinalConstraint:
    """A bare ordinal ("the second chair"): counted left to right."""

    k: int
    pos: int = -1

    is_ordering = True

    @property
    def index(self) -> int:
        return self.k - 1 if self.k > 0 else self.k


Constraint = RelationConstraint | SuperlativeConstraint | OrdinalConstraint


@dataclass(frozen=True)
class ConstraintPlan:
    exclusions: tuple[RelationConstraint, ...]
    neg_attrs: tuple[str, ...]  # accepted attribute words of "not the white one"
    attrs: tuple[str, ...]  # accepted attribute words of the phrase
    rejected_attrs: tuple[str, ...]  # attribute words the toolbox does not know (reported as ignored)
    items: tuple[Constraint, ...]  # positive constraints, sentence order
    primary: Constraint | None
    ordinal: int | None  # the noun's own ordinal once an ordering relation has taken it (else None)

    @property
    def soft(self) -> tuple[Constraint, ...]:
        return tuple(it for it in self.items if it is not self.primary)


def _ordinal_owner(mods: list[Mod], m: Mention) -> Mod | None:
    """The ordering relation a noun's ordinal belongs to ("the second chair from the left")."""
    if m.ordinal is None or m.sup is not None:
        return None
    for x in mods:
        spec = RELATION_KINDS.get(x.kind)
        if not x.neg and x.ordinal is None and spec is not None and (
                (not x.anchors and spec.bare is not None) or spec.superlative):
            return x
    return None


def _superlative(m: Mention) -> SuperlativeConstraint | None:
    if m.sup is None:
        return None
    key, idx = m.sup
    k = m.ordinal or 1
    if idx != "middle":
        idx = (k - 1) if idx == 0 else -k
    return SuperlativeConstraint(key=key, index=idx, pos=m.sup_pos, why=" ".join(m.words) or key)


def _has_ordinal(it: Constraint) -> bool:
    if isinstance(it, OrdinalConstraint):
        return True
    if isinstance(it, RelationConstraint):
        return bool(it.ordinal) and it.ordinal != 1 and it.is_ordering
    return isinstance(it.index, int) and it.index not in (0, -1)


def plan_constraints(m: Mention) -> ConstraintPlan:
    mods = m.mods[:MAX_MODS]
    owner = _ordinal_owner(mods, m)
    ordinal = None if owner is not None else m.ordinal  # the noun's ordinal, unless it moved

    def rel(x: Mod) -> RelationConstraint:
        return RelationConstraint(mod=x, ordinal=m.ordinal if x is owner else x.ordinal, pos=x.pos)

    items: list[Constraint] = [rel(x) for x in mods if not x.neg]
    sup = _superlative(m)
    if sup is not None:
        items.append(sup)
    if ordinal is not None and m.sup is None:
        items.append(OrdinalConstraint(k=int(ordinal)))
    items.sort(key=lambda it: it.pos)
    # an ordinal is categorical ("the second from the left"): it ranks, whatever comes after it
    primary: Constraint | None = next((it for it in reversed(items) if _has_ordinal(it)), None)
    if primary is None:
        primary = next((it for it in reversed(items) if it.is_ordering), None)
    if primary is None and items:
        primary = items[-1]
    return ConstraintPlan(
        exclusions=tuple(rel(x) for x in mods if x.neg),
        neg_attrs=tuple(a for a in m.neg_attrs if attribute_accepted(a)),
        attrs=tuple(a for a in m.attrs if a and attribute_accepted(a)),
        rejected_attrs=tuple(a for a in m.attrs if a and not attribute_accepted(a)),
        items=tuple(items),
        primary=primary,
        ordinal=ordinal,
    )
