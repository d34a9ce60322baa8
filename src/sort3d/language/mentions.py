"""The parse's values: noun phrases (``Mention``), relations on them (``Mod``), viewpoint clauses
(``View``) and the whole reading of a sentence (``Parse``).

The parser builds them; later stages (the constraint planner, the compiler) only read them.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Mention:
    head: str | None = None  # normalised noun phrase
    attrs: list[str] = field(default_factory=list)
    sup: tuple[str, int | str] | None = None  # superlative (ordering key, index)
    ordinal: int | None = None
    number: int | None = None  # "two chairs"
    plural: bool = False
    pronoun: bool = False  # "it", "them", "this one"
    one: bool = False  # the pronoun is "one" ("the tall one"), not "it" / "them"
    mods: list[Mod] = field(default_factory=list)
    words: list[str] = field(default_factory=list)
    view_index: int | None = None  # set when this mention is the object of a viewpoint clause
    alt_heads: list[str] = field(default_factory=list)  # other nouns of a compound ("sofa table")
    unknown: bool = False  # the head is not a known noun
    neg_attrs: list[str] = field(default_factory=list)  # "the brown door, not the white one"
    start: int = 0  # chunk index where the phrase starts
    antecedent: Mention | None = None  # what a pronoun refers to
    part: str | None = None  # "the end of the table": the part word ("end") this anchor was named by
    sup_pos: int = -1  # sentence position of a superlative stated after the noun ("the one that is tallest")
    classless: bool = False  # "it is wall mounted. under it a sink ...": no class named; any object
    but: list[str] = field(default_factory=list)  # "anything besides pillows": classes a classless anchor leaves out
    other: bool = False  # "another chair", "two other monitors", "a similar lamp": other members of a class

    def __repr__(self) -> str:  # compact, for debugging and docs
        bits = [self.head or ("<any>" if self.classless else "<pron>" if self.pronoun else "<none>")]
        if self.attrs:
            bits.append(f"attrs={self.attrs}")
        if self.sup:
            bits.append(f"sup={self.sup}")
        if self.ordinal:
            bits.append(f"ord={self.ordinal}")
        if self.mods:
            bits.append(f"mods={self.mods}")
        return "NP(" + ", ".join(bits) + ")"

    @property
    def bare_pronoun(self) -> bool:
        """"it", "them", "the one": a pronoun with no noun of its own."""
        return self.pronoun and not self.head


@dataclass
class Mod:
    """A relation phrase on a noun phrase: kind, anchors, negation, ordinal ("second closest")."""

    kind: str
    anchors: list[Mention] = field(default_factory=list)
    neg: bool = False
    ordinal: int | None = None  # "second closest", "third from the left"
    words: list[str] = field(default_factory=list)
    pos: int = 0  # order in the sentence
    # "on the side of the table by the window" (kind ``side_of``): the object that names the anchor's side, and
    # which face it names: "same" (the face it lies off), "opposite" ("the far side of the table from the
    # door"), "viewer_near" / "viewer_far" (no object: the viewer's side of the anchor, or the side across)
    side_ref: Mention | None = None
    side_face: str | None = None
    side_kind: str | None = None  # the relation's own kind, read when no side can be told ("left", "farthest")

    def __repr__(self) -> str:
        return f"{'NOT ' if self.neg else ''}{self.kind}{self.anchors}{f'#{self.ordinal}' if self.ordinal else ''}"


@dataclass
class View:
    role: str  # facing | standing_at | back_to | front_of | enter | sit_side
    obj: Mention | None = None


@dataclass
class Parse:
    target: Mention | None = None
    views: list[View] = field(default_factory=list)
    ignored: list[str] = field(default_factory=list)
    nav: list[Parse] = field(default_factory=list)  # navigation commands, in order
    nav_between: tuple[Mention, Mention] | None = None  # a "go between A and B" command
    notes: list[str] = field(default_factory=list)
