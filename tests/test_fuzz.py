"""Fuzzing (issue 8 §2), the short profile: generated scene documents, IRef-VLA csv files, statement
files and utterances — valid, almost valid and hostile — must each end in a result or one of the
project's own errors within a time bound. The long profile is `sort3d bench fuzz` (same generators)."""

from __future__ import annotations

import json
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sort3d.bench import fuzz
from sort3d.scene.io import load_demo_scene

N = int(os.environ.get("SORT3D_FUZZ_EXAMPLES", "40"))
CFG = settings(max_examples=N, deadline=None, database=None, derandomize=True,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                      HealthCheck.filter_too_much, HealthCheck.data_too_large])
DEMO = load_demo_scene()


@CFG
@given(fuzz.scene_documents(hostile=False), fuzz.utterances())
def test_valid_scene_documents_load_and_answer(doc, utterance):
    assert fuzz.check_scene_document(doc, utterance) in ("ok", "error")
    # a valid document must load
    assert fuzz.outcome(lambda: fuzz.scene_from_dict(doc))[0] == "ok"


@CFG
@given(fuzz.scene_documents(hostile=True), fuzz.utterances())
def test_hostile_scene_documents(doc, utterance):
    assert fuzz.check_scene_document(doc, utterance) in ("ok", "error")


@CFG
@given(fuzz.utterances(), st.one_of(st.none(), st.lists(fuzz.numbers(), min_size=0, max_size=4)))
def test_utterances_and_robot_positions_on_the_demo(utterance, robot):
    assert fuzz.check_utterance(DEMO, utterance, robot) in ("ok", "error")


@CFG
@given(fuzz.irefvla_csv_texts())
def test_irefvla_csv_files(tmp_path_factory, text):
    assert fuzz.check_irefvla_csv(text, tmp_path_factory.mktemp("iref")) in ("ok", "error")


@CFG
@given(fuzz.statement_texts())
def test_statement_files(tmp_path_factory, item):
    suffix, text = item
    assert fuzz.check_statement_file(suffix, text, tmp_path_factory.mktemp("st")) in ("ok", "error")


def test_outcome_lets_foreign_exceptions_through():
    """The harness itself can fail: a non-project exception is not swallowed."""
    with pytest.raises(ZeroDivisionError):
        fuzz.outcome(lambda: 1 / 0)
    with pytest.raises(fuzz.CallTimeout):
        fuzz.outcome(lambda: __import__("time").sleep(2), bound_s=0.2)
    assert fuzz.outcome(lambda: json.loads("1")) == ("ok", 1)
