"""The evaluation protocol: drops, easy/hard, view-dependence, stratified sampling, trials.

Rules (see docs/protocol.md for the rationale and the differences from SORT3D):

- **Drops** (Nr3D and Sr3D): a row is dropped when ``correct_guess`` or ``mentions_target_class`` is
  False. Missing values keep the row (Sr3D files may omit them; in the released Sr3D both flags
  are True everywhere, so nothing is dropped there). IRef-VLA has no such flags.
- **Easy / hard** (ReferIt3D): ``n`` = the number of same-class objects, decoded from the stimulus id
  ``<scan>-<class>-<n>-<target>-<distractor>...``; easy iff ``n <= 2``. When the stimulus id is absent
  or undecodable, ``n = 1 + len(distractor_ids)`` if distractors are known. IRef-VLA: ``n = 1 +
  len(distractor_ids)`` (its distractors are all other same-``nyu_label`` objects of the region),
  easy iff ``n <= 2`` — the same rule in the same terms.
- **View-dependent** (ReferIt3D ``is_explicitly_view_dependent``): the ``tokens`` column intersects
  ``VIEW_DEP_WORDS`` by exact token (so "backpack" is not "back"). IRef-VLA relations are all
  view-independent.
"""

from __future__ import annotations

import math
import random
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from sort3d.bench.datasets import Statement

__all__ = [
    "CATEGORIES",
    "SPLIT_CATEGORIES",
    "VIEW_DEP_WORDS",
    "PreparedSet",
    "StimulusInfo",
    "annotate",
    "apply_filters",
    "is_view_dependent",
    "mean_std",
    "parse_stimulus",
    "prepare",
    "stratified_sample",
    "stratum_of",
    "trial_samples",
]

VIEW_DEP_WORDS = frozenset(
    {"front", "behind", "back", "right", "left", "facing", "leftmost", "rightmost", "looking", "across"}
)
EASY_MAX_SAME_CLASS = 2
CATEGORIES = ("easy", "hard", "view_dep", "view_indep")
# ScanRefer's split: the target is the only object of its class in the scene, or not (summarised only
# when some record carries it)
SPLIT_CATEGORIES = ("unique", "multiple")
_INT_RE = re.compile(r"^\d+$")


@dataclass(frozen=True)
class StimulusInfo:
    scan_id: str
    label: str
    n_same_class: int
    target_id: int
    distractor_ids: tuple[int, ...]


def parse_stimulus(
    stimulus_id: str, scan_id: str | None = None, target_id: int | None = None
) -> StimulusInfo | None:
    """Decode ``<scan>-<class>-<n>-<target>-<d1>-...`` robustly; None when it cannot be decoded.

    The class may itself contain hyphens or underscores (``file_cabinet``, ``t-shirt``), and scan ids
    may contain hyphens (3RScan UUIDs), so the string is not split naively: the scan id is taken from
    the row when it prefixes the stimulus, and the class/number boundary is the split whose integer
    tail has exactly ``n + 1`` fields (n, the target, and n - 1 distractors). When several splits fit,
    the one whose target equals the row's target wins, then the shortest class.
    """
    if not stimulus_id or not isinstance(stimulus_id, str):
        return None
    s = stimulus_id.strip()
    if scan_id and s.startswith(scan_id + "-"):
        scan, rest = scan_id, s[len(scan_id) + 1 :].split("-")
    else:
        parts = s.split("-")
        if len(parts) < 4:
            return None
        scan, rest = parts[0], parts[1:]
    candidates: list[StimulusInfo] = []
    for c in range(1, len(rest) - 1):
        tail = rest[c:]
        if not all(_INT_RE.match(t) for t in tail):
            continue
        ints = [int(t) for t in tail]
        if ints[0] != len(ints) - 1 or ints[0] < 1:
            continue
        candidates.append(StimulusInfo(scan, "-".join(rest[:c]), ints[0], ints[1], tuple(ints[2:])))
    if not candidates:
        return None
    if target_id is not None:
        for cand in candidates:
            if cand.target_id == int(target_id):
                return cand
    return candidates[0]


def is_view_dependent(tokens: Iterable[str] | None) -> bool:
    """ReferIt3D's rule: any exact token (lower-cased) in ``VIEW_DEP_WORDS``."""
    if not tokens:
        return False
    return any(str(t).lower() in VIEW_DEP_WORDS for t in tokens)


def annotate(st: Statement) -> Statement:
    """Fill ``n_same_class``, ``hard`` and ``view_dep`` in place (and return the statement)."""
    n = None
    if st.dataset in ("nr3d", "sr3d") and st.stimulus_id:
        info = parse_stimulus(st.stimulus_id, st.scan_id, st.target_id)
        if info is not None:
            n = info.n_same_class
    if n is None and (st.dataset == "irefvla" or st.distractor_ids):
        n = 1 + len(st.distractor_ids)
    st.n_same_class = n
    st.hard = None if n is None else n > EASY_MAX_SAME_CLASS
    st.view_dep = False if st.dataset == "irefvla" else is_view_dependent(st.tokens)
    return st


def apply_filters(statements: Sequence[Statement]) -> tuple[list[Statement], dict[str, int]]:
    """Drop rows whose ``correct_guess`` or ``mentions_target_class`` is False (both ReferIt3D sets)."""
    kept: list[Statement] = []
    dropped = {"correct_guess": 0, "mentions_target_class": 0}
    for st in statements:
        bad = False
        if st.correct_guess is False:
            dropped["correct_guess"] += 1
            bad = True
        if st.mentions_target_class is False:
            dropped["mentions_target_class"] += 1
            bad = True
        if not bad:
            kept.append(st)
    return kept, dropped


@dataclass
class PreparedSet:
    statements: list[Statement]
    n_input: int
    dropped: dict[str, int] = field(default_factory=dict)

    @property
    def n_dropped(self) -> int:
        return self.n_input - len(self.statements)


def prepare(statements: Sequence[Statement]) -> PreparedSet:
    """Apply the drops, then annotate categories."""
    kept, dropped = apply_filters(statements)
    for st in kept:
        annotate(st)
    return PreparedSet(kept, len(statements), dropped)


# ------------------------------------------------------------------------------- sampling
def stratum_of(st: Statement) -> str:
    h = "unknown" if st.hard is None else ("hard" if st.hard else "easy")
    v = "unknown" if st.view_dep is None else ("view_dep" if st.view_dep else "view_indep")
    return f"{h}/{v}"


def stratified_sample(statements: Sequence[Statement], n: int, seed: int) -> list[Statement]:
    """``n`` statements with the input's easy/hard x view-dep/indep mix, deterministic for ``seed``.

    Quotas use largest-remainder allocation (ties broken by stratum name); members are drawn
    uniformly without replacement inside each stratum; the result keeps the input order.
    ``n >= len(statements)`` returns all statements.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"sample size must be a positive integer, got {n!r}")
    total = len(statements)
    if n >= total:
        return list(statements)
    groups: dict[str, list[int]] = {}
    for i, st in enumerate(statements):
        groups.setdefault(stratum_of(st), []).append(i)
    keys = sorted(groups)
    exact = {k: n * len(groups[k]) / total for k in keys}
    quota = {k: math.floor(exact[k]) for k in keys}
    left = n - sum(quota.values())
    for k in sorted(keys, key=lambda k: (-(exact[k] - quota[k]), k))[:left]:
        quota[k] += 1
    rng = random.Random(int(seed))
    chosen: list[int] = []
    for k in keys:
        chosen.extend(rng.sample(groups[k], quota[k]))
    return [statements[i] for i in sorted(chosen)]


def trial_samples(
    statements: Sequence[Statement], sample: int | None, seed: int, trials: int
) -> list[tuple[int, int, list[Statement]]]:
    """``[(trial, seed, statements)]`` for ``trials`` runs with seeds ``seed .. seed + trials - 1``.

    Without ``sample`` every trial uses the whole set (repeats measure a stochastic engine).
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials must be a positive integer, got {trials!r}")
    out = []
    for t in range(trials):
        s = int(seed) + t
        chosen = list(statements) if sample is None else stratified_sample(statements, sample, s)
        out.append((t, s, chosen))
    return out


def mean_std(values: Sequence[float]) -> tuple[float | None, float | None]:
    """Mean and sample standard deviation (ddof=1); std is None with fewer than two values."""
    vals = [float(v) for v in values if v is not None]
    if not vals:
        return None, None
    m = sum(vals) / len(vals)
    if len(vals) < 2:
        return m, None
    var = sum((v - m) ** 2 for v in vals) / (len(vals) - 1)
    return m, math.sqrt(var)
