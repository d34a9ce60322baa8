"""Protocol rules: drops, easy/hard from the stimulus id, view-dependence, stratified sampling, trials."""

from __future__ import annotations

import collections
import math

import pytest

from sort3d.bench.datasets import Statement
from sort3d.bench.protocol import (
    annotate,
    apply_filters,
    is_view_dependent,
    mean_std,
    parse_stimulus,
    prepare,
    stratified_sample,
    stratum_of,
    trial_samples,
)


def _st(i, dataset="nr3d", stimulus=None, tokens=(), distractors=(), target=5, cg=True, mtc=True, scan="scene0001_00"):
    return Statement(
        id=f"{dataset}:{i}", dataset=dataset, scan_id=scan, utterance="u", target_id=target,
        target_label="chair", stimulus_id=stimulus, tokens=list(tokens), distractor_ids=list(distractors),
        correct_guess=cg, mentions_target_class=mtc,
    )


# ------------------------------------------------------------------------- easy / hard
def test_parse_stimulus_plain():
    info = parse_stimulus("scene0565_00-chair-4-25-0-1-24", "scene0565_00", 25)
    assert (info.label, info.n_same_class, info.target_id, info.distractor_ids) == ("chair", 4, 25, (0, 1, 24))


@pytest.mark.parametrize(
    "stimulus,label,n",
    [
        ("scene0001_00-file_cabinet-2-7-9", "file_cabinet", 2),
        ("scene0001_00-kitchen_counter_top-3-7-9-11", "kitchen_counter_top", 3),
        ("scene0001_00-t-shirt-2-7-9", "t-shirt", 2),
        ("scene0001_00-x-2-2-7-9", "x-2", 2),  # a class ending in digits still parses by the n+1 rule
        ("scene0001_00-lamp-1-7", "lamp", 1),
    ],
)
def test_parse_stimulus_labels_with_separators(stimulus, label, n):
    info = parse_stimulus(stimulus, "scene0001_00", 7)
    assert info is not None and info.label == label and info.n_same_class == n and info.target_id == 7


def test_parse_stimulus_scan_id_with_hyphens():
    scan = "02b33e01-be2b-2d54-93fb-4145a709cec5"
    info = parse_stimulus(f"{scan}-chair-3-4-5-6", scan, 4)
    assert info.scan_id == scan and info.label == "chair" and info.n_same_class == 3


def test_parse_stimulus_prefers_row_target():
    # "b-1-2-1-5" reads as class "b-1" (n=2, target 1, distractor 5) or class "b-1-2" (n=1,
    # target 5); the row's target picks the reading.
    assert parse_stimulus("s-b-1-2-1-5", "s", 5).target_id == 5
    assert parse_stimulus("s-b-1-2-1-5", "s", 1).target_id == 1


@pytest.mark.parametrize("bad", ["", "scene-chair", "scene0001_00-chair-x-1", "scene0001_00-chair-3-7-2"])
def test_parse_stimulus_undecodable(bad):
    assert parse_stimulus(bad, "scene0001_00", 1) is None


def test_easy_hard_threshold():
    assert annotate(_st(1, stimulus="scene0001_00-chair-2-5-6")).hard is False
    assert annotate(_st(2, stimulus="scene0001_00-chair-3-5-6-7")).hard is True
    assert annotate(_st(3, stimulus="scene0001_00-file_cabinet-1-5")).hard is False


def test_easy_hard_fallback_on_distractors_and_irefvla():
    st = annotate(_st(1, dataset="sr3d", stimulus="garbage", distractors=[1, 2]))
    assert st.n_same_class == 3 and st.hard is True
    iref = annotate(_st(2, dataset="irefvla", distractors=[9]))
    assert iref.hard is False and iref.view_dep is False and iref.n_same_class == 2
    assert annotate(_st(3, dataset="irefvla", distractors=[])).n_same_class == 1
    assert annotate(_st(4, stimulus=None)).hard is None  # Nr3D without a stimulus: uncategorised


# ------------------------------------------------------------------------- view-dependence
@pytest.mark.parametrize(
    "tokens,expected",
    [
        (["the", "chair", "on", "the", "left"], True),
        (["facing", "the", "bed"], True),
        (["the", "backpack", "near", "the", "door"], False),  # exact tokens: backpack is not back
        (["the", "bright", "lamp", "upright"], False),
        (["infront", "of", "the", "tv"], False),
        (["LEFTMOST", "chair"], True),
        (["across", "from", "it"], True),
        ([], False),
    ],
)
def test_view_dependent_exact_tokens(tokens, expected):
    assert is_view_dependent(tokens) is expected


def test_view_dep_uses_tokens_not_utterance():
    st = _st(1, tokens=["the", "chair", "near", "the", "desk"])
    st.utterance = "the chair on the left"  # the tokens column is authoritative
    assert annotate(st).view_dep is False


# ------------------------------------------------------------------------- drops
def test_filters_drop_false_flags_only():
    sts = [_st(1), _st(2, cg=False), _st(3, mtc=False), _st(4, cg=False, mtc=False), _st(5, cg=None, mtc=None)]
    kept, dropped = apply_filters(sts)
    assert [s.id for s in kept] == ["nr3d:1", "nr3d:5"]
    assert dropped == {"correct_guess": 2, "mentions_target_class": 2}
    p = prepare(sts)
    assert p.n_input == 5 and p.n_dropped == 3 and all(s.hard is not None or s.stimulus_id is None for s in p.statements)


# ------------------------------------------------------------------------- sampling
def _population():
    sts = []
    k = 0
    # easy/indep 50, easy/dep 20, hard/indep 25, hard/dep 5 -> 100
    for n_sc, vd, count in [(2, False, 50), (2, True, 20), (4, False, 25), (4, True, 5)]:
        for _ in range(count):
            stim = f"scene0001_00-chair-{n_sc}-5-" + "-".join(str(100 + j) for j in range(n_sc - 1))
            sts.append(annotate(_st(k, stimulus=stim, tokens=["left"] if vd else ["near"])))
            k += 1
    return sts


def test_stratified_sample_preserves_mix_largest_remainder():
    sts = _population()
    sample = stratified_sample(sts, 10, seed=3)
    mix = collections.Counter(stratum_of(s) for s in sample)
    # exact quotas: 5.0, 2.0, 2.5, 0.5 -> floors 5, 2, 2, 0; one left, tie 0.5 vs 0.5 broken by name
    assert mix["easy/view_indep"] == 5 and mix["easy/view_dep"] == 2
    assert mix["hard/view_indep"] + mix["hard/view_dep"] == 3
    assert mix["hard/view_dep"] == 1 and mix["hard/view_indep"] == 2  # "hard/view_dep" < "hard/view_indep"
    assert len(sample) == 10 and len({s.id for s in sample}) == 10


def test_stratified_sample_exact_shares_for_many_sizes():
    sts = _population()
    counts = collections.Counter(stratum_of(s) for s in sts)
    for n in range(1, 100):
        mix = collections.Counter(stratum_of(s) for s in stratified_sample(sts, n, seed=n))
        assert sum(mix.values()) == n
        for k, c in counts.items():
            assert abs(mix.get(k, 0) - n * c / len(sts)) < 1.0


def test_stratified_sample_deterministic_and_ordered():
    sts = _population()
    a = [s.id for s in stratified_sample(sts, 20, seed=7)]
    b = [s.id for s in stratified_sample(sts, 20, seed=7)]
    c = [s.id for s in stratified_sample(sts, 20, seed=8)]
    assert a == b and a != c
    order = {s.id: i for i, s in enumerate(sts)}
    assert [order[i] for i in a] == sorted(order[i] for i in a)


def test_stratified_sample_larger_than_input_and_invalid():
    sts = _population()
    assert [s.id for s in stratified_sample(sts, 1000, seed=0)] == [s.id for s in sts]
    with pytest.raises(ValueError, match="positive integer"):
        stratified_sample(sts, 0, seed=0)


def test_trial_samples_seeds_and_full_set():
    sts = _population()
    plan = trial_samples(sts, 10, seed=5, trials=3)
    assert [(t, s) for t, s, _ in plan] == [(0, 5), (1, 6), (2, 7)]
    assert [x.id for x in plan[1][2]] == [x.id for x in stratified_sample(sts, 10, 6)]
    full = trial_samples(sts, None, seed=0, trials=2)
    assert all(len(c) == len(sts) for _, _, c in full)
    with pytest.raises(ValueError):
        trial_samples(sts, 10, 0, 0)


def test_mean_std():
    m, s = mean_std([50.0, 60.0, 70.0])
    assert m == pytest.approx(60.0) and s == pytest.approx(10.0)
    assert mean_std([42.0]) == (42.0, None)
    assert mean_std([]) == (None, None)
    m, s = mean_std([1.0, 1.0])
    assert s == 0.0 and not math.isnan(m)
