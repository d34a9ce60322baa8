"""Fuzzing the edges: generated scene documents, IRef-VLA csv rows, statement files and utterances
(valid, almost valid and hostile) against the loaders and the engine.

Every call must end, within a time bound, in a result or in one of the project's own errors (which
name the problem) — never another exception, a hang or a crash. The hypothesis strategies live here
so that the test suite (a short profile, ``tests/test_fuzz.py``) and the benchmark command
(``sort3d bench fuzz``, a long profile) run the very same generators.

hypothesis is a test dependency: ``pip install 'sort3d[test]'``.
"""

from __future__ import annotations

import contextlib
import json
import math
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from sort3d.bench.datasets import DatasetError, load_statements
from sort3d.engine import GroundingError, ground
from sort3d.scene.io import SceneFormatError, load_scene, scene_from_dict
from sort3d.scene.model import Scene

#: the errors a caller may get for bad input: each names the problem
PROJECT_ERRORS: tuple[type[BaseException], ...] = (SceneFormatError, DatasetError, GroundingError)

#: seconds one call may take before it counts as a hang
CALL_TIMEOUT_S = 20.0

LABELS = ["chair", "table", "sofa", "lamp", "bed", "door", "window", "tv", "plant", "desk", "trash can",
          "kitchen cabinets", "shelf", "pillow", "[/]", "x\x1b[31m", "椅子", "a" * 300, "", " "]
WORDS = ["the", "chair", "table", "closest", "to", "left", "of", "between", "and", "on", "under", "facing",
         "second", "last", "0th", "-1st", "not", "go", "then", "red", "big", "[/]", "\x00", "😀", "near", "middle"]
ODD_NUMBERS = [0.0, -0.0, 1e-300, 1e300, 1e308, -1e308, 2**63, 2**70, -(2**64), 10**400, 1e20,
               float("nan"), float("inf"), 1e5, 99_999.0, 100_001.0]


class CallTimeout(Exception):
    """A fuzzed call took longer than its bound (a hang)."""


@contextlib.contextmanager
def time_bound(seconds: float = CALL_TIMEOUT_S) -> Iterator[None]:
    """Raise ``CallTimeout`` in the main thread when the block runs longer than ``seconds`` (POSIX
    SIGALRM; elsewhere, or off the main thread, the block is only timed afterwards)."""
    use_alarm = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    t0 = time.monotonic()
    if use_alarm:
        def on_alarm(signum: int, frame: Any) -> None:
            raise CallTimeout(f"call took more than {seconds:g} s")

        old = signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
    if time.monotonic() - t0 > seconds:
        raise CallTimeout(f"call took {time.monotonic() - t0:.1f} s (bound {seconds:g} s)")


def outcome(fn: Callable[[], Any], bound_s: float = CALL_TIMEOUT_S) -> tuple[str, Any]:
    """Run ``fn`` and classify: ("ok", value) or ("error", project error). Any other exception, and a
    call past ``bound_s``, propagates: that is a bug the fuzzer found."""
    with time_bound(bound_s):
        try:
            return "ok", fn()
        except PROJECT_ERRORS as e:
            msg = str(e)
            if not msg.strip():
                raise AssertionError(f"{type(e).__name__} without a message") from e
            return "error", e


def _strategies() -> Any:
    try:
        from hypothesis import strategies as st
    except ImportError as e:  # pragma: no cover - depends on the extra
        raise RuntimeError("fuzzing needs hypothesis: pip install 'sort3d[test]'") from e
    return st


# ------------------------------------------------------------------------------------ strategies
def numbers() -> Any:
    st = _strategies()
    return st.one_of(
        st.floats(min_value=-20, max_value=20, allow_nan=False),
        st.sampled_from(ODD_NUMBERS),
        st.integers(min_value=-(2**80), max_value=2**80),
    )


def json_values(depth: int = 2) -> Any:
    st = _strategies()
    leaves = st.one_of(st.none(), st.booleans(), numbers(), st.text(max_size=20))
    return st.recursive(leaves, lambda c: st.one_of(st.lists(c, max_size=4),
                                                    st.dictionaries(st.text(max_size=8), c, max_size=4)),
                        max_leaves=12)


def vec3(hostile: bool) -> Any:
    st = _strategies()
    good = st.lists(st.floats(min_value=-10, max_value=10, allow_nan=False), min_size=3, max_size=3)
    if not hostile:
        return good
    return st.one_of(good, st.lists(numbers(), min_size=0, max_size=5), json_values())


def scene_objects(hostile: bool) -> Any:
    st = _strategies()
    size = st.lists(st.floats(min_value=0.0, max_value=3.0, allow_nan=False), min_size=3, max_size=3)
    obj = st.fixed_dictionaries(
        {"label": st.sampled_from(LABELS[:13]) if not hostile else st.one_of(st.sampled_from(LABELS), st.text(max_size=30), json_values()),
         "center": vec3(hostile), "size": size if not hostile else st.one_of(size, vec3(True))},
        optional={
            "heading": st.floats(min_value=-7, max_value=7, allow_nan=False) if not hostile else numbers(),
            "color_rgb": st.lists(st.integers(0, 255), min_size=3, max_size=3) if not hostile else vec3(True),
            "caption": st.text(max_size=40) if not hostile else json_values(),
            "region_id": st.integers(-1, 5) if not hostile else numbers(),
            "front": st.lists(st.floats(-1, 1, allow_nan=False), min_size=2, max_size=2) if not hostile else vec3(True),
            "color_names": st.lists(st.sampled_from(["red", "grey", "white"]), max_size=3) if not hostile else json_values(),
        },
    )
    return obj


def scene_documents(hostile: bool = False) -> Any:
    """Native scene documents: valid ones (``hostile=False``), or valid ones with one to three
    mutations (a field set to an odd value, a field removed, a duplicated id, odd free space or
    regions), or now and then any JSON value at all."""
    st = _strategies()

    @st.composite
    def build(draw: Any) -> Any:
        objs = draw(st.lists(scene_objects(False), min_size=1, max_size=12))
        ids = draw(st.lists(st.integers(0, 10_000), min_size=len(objs), max_size=len(objs), unique=True))
        for o, i in zip(objs, ids, strict=True):
            o["id"] = i
        doc: dict[str, Any] = {"scene_id": "fuzz", "objects": objs}
        if not hostile:
            return doc
        if draw(st.integers(0, 19)) == 0:
            return draw(json_values())  # not even a scene
        fields = ["id", "label", "center", "size", "heading", "color_rgb", "caption", "region_id", "front",
                  "color_names", "aabb_min", "aabb_max", "obb", "front_point", "nyu_label"]
        for _ in range(draw(st.integers(1, 3))):
            what = draw(st.sampled_from(["set", "drop", "dup_id", "free_space", "regions", "top"]))
            o = objs[draw(st.integers(0, len(objs) - 1))]
            if what == "set":
                o[draw(st.sampled_from(fields))] = draw(st.one_of(numbers(), vec3(True), json_values(),
                                                                  st.sampled_from(LABELS)))
            elif what == "drop":
                o.pop(draw(st.sampled_from(["id", "label", "center", "size"])), None)
            elif what == "dup_id":
                o["id"] = objs[0].get("id", 0)
            elif what == "free_space":
                doc["free_space"] = draw(st.one_of(st.lists(vec3(True), max_size=6), json_values()))
            elif what == "regions":
                doc["regions"] = draw(st.one_of(json_values(), st.lists(st.fixed_dictionaries(
                    {"id": numbers(), "center": vec3(True), "size": vec3(True)}), max_size=3)))
            else:
                doc[draw(st.sampled_from(["scene_id", "dataset", "objects", "free_space_source"]))] = draw(
                    st.one_of(json_values(), st.text(max_size=300)))
        return doc

    return build()


def utterances() -> Any:
    st = _strategies()
    return st.one_of(
        st.lists(st.sampled_from(WORDS), min_size=1, max_size=14).map(" ".join),
        st.text(max_size=80),
        st.sampled_from(["", " ", "x" * 3000, "the " * 500, "\x00\x1b[2J", "go to the chair, then " * 20]),
    )


IREF_COLS = ["object_id", "region_id", "raw_label", "nyu_label", "object_bbox_cx", "object_bbox_cy", "object_bbox_cz",
             "object_bbox_xlength", "object_bbox_ylength", "object_bbox_zlength", "object_bbox_heading",
             "object_front_heading", "object_color_r1", "object_color_g1", "object_color_b1",
             "object_color_scheme1", "object_color_scheme_percentage1"]


def _cell() -> Any:
    st = _strategies()
    return st.one_of(
        numbers().map(lambda v: repr(v) if isinstance(v, float) else str(v)),
        st.sampled_from(["", "_", "nan", "inf", "-1", "0.5", "chair", '"', ",", "\n", "\ufeff", "1e30"]),
        st.text(max_size=12),
    )


def irefvla_csv_texts() -> Any:
    """Text of a ``*_object_result.csv``: a valid header with fuzzed rows, or a fuzzed header."""
    st = _strategies()

    @st.composite
    def build(draw: Any) -> str:
        header = list(IREF_COLS)
        if draw(st.booleans()):
            header = draw(st.lists(st.sampled_from(IREF_COLS + ["x", ""]), min_size=1, max_size=20))
        rows = draw(st.lists(st.lists(_cell(), min_size=len(header), max_size=len(header)), max_size=6))
        bom = "\ufeff" if draw(st.booleans()) else ""
        return bom + "\n".join(",".join(r) for r in [header, *rows]) + "\n"

    return build()


SR3D_COLS = ["scan_id", "target_id", "distractor_ids", "utterance", "stimulus_id", "coarse_reference_type",
             "reference_type", "instance_type", "anchors_types", "anchor_ids", "tokens", "dataset",
             "mentions_target_class", "correct_guess"]


def _sr3d_row() -> Any:
    st = _strategies()

    @st.composite
    def build(draw: Any) -> list[str]:
        target = draw(st.integers(0, 40))
        n = draw(st.integers(1, 5))
        row = [draw(st.sampled_from(["scene0000_00", "scene0001_00", "../x", "/abs", "s*"])), str(target),
               str(draw(st.lists(st.integers(0, 40), max_size=4))),
               draw(utterances()).replace("\n", " "), f"scene0000_00-chair-{n}-{target}-1",
               draw(st.sampled_from(["horizontal", "vertical", "between"])),
               draw(st.sampled_from(["closest", "farthest", "between", "left"])), "chair", "['table']", "[3]",
               str(["the", "chair"]), draw(st.sampled_from(["sr3d", "nr3d"])), "True", "True"]
        for _ in range(draw(st.integers(0, 3))):
            row[draw(st.integers(0, len(row) - 1))] = draw(_cell())
        return [c if not any(ch in c for ch in ',"\n\r') else '"' + c.replace('"', '""') + '"' for c in row]

    return build()


def statement_texts() -> Any:
    """(suffix, text) of a statements file: a ReferIt3D csv (mostly valid rows with a few mutated
    cells) or an IRef-VLA statements JSON (valid-looking or any JSON, and deeply nested)."""
    st = _strategies()
    csv_text = st.lists(_sr3d_row(), min_size=0, max_size=5).map(
        lambda rows: "\n".join(",".join(r) for r in [SR3D_COLS, *rows]) + "\n"
    )
    entry = st.fixed_dictionaries({
        "target_index": st.one_of(st.integers(0, 30), numbers(), json_values()),
        "target_class": st.one_of(st.sampled_from(LABELS[:6]), json_values()),
        "relation": st.sampled_from(["near", "closest", "between", "above", "?"]),
        "anchors": st.one_of(st.dictionaries(st.text(max_size=3), json_values(), max_size=2), json_values()),
        "distractor_ids": st.one_of(st.lists(st.integers(0, 30), max_size=3), json_values()),
    })
    iref = st.one_of(
        json_values(),
        st.fixed_dictionaries({"scene_name": st.text(max_size=10), "regions": st.dictionaries(
            st.text(max_size=3), st.dictionaries(utterances(), st.lists(entry, max_size=2), max_size=2), max_size=2)}),
    ).map(lambda v: json.dumps(v, allow_nan=True))
    deep = st.integers(10, 50_000).map(lambda n: '{"regions": ' + "[" * n + "]" * n + "}")
    return st.one_of(csv_text.map(lambda t: (".csv", t)), iref.map(lambda t: ("_referential_statements.json", t)),
                     deep.map(lambda t: ("_referential_statements.json", t)))


# ------------------------------------------------------------------------------------ targets
def check_scene_document(doc: Any, utterance: str) -> str:
    """Load a document; when it loads, ground an utterance in it. Returns 'ok' or 'error'."""
    kind, scene = outcome(lambda: scene_from_dict(doc))
    if kind == "error":
        return kind
    assert isinstance(scene, Scene)
    kind, res = outcome(lambda: ground(scene, utterance))
    if kind == "ok":
        d = res.to_dict()
        json.dumps(d, allow_nan=False)  # the result is strict JSON
        tid = d["target_id"]
        assert tid is None or int(tid) in {int(i) for i in scene.ids}
    return kind


def check_utterance(scene: Scene, utterance: str, robot: Any = None) -> str:
    kind, res = outcome(lambda: ground(scene, utterance, robot_position=robot))
    if kind == "ok":
        d = res.to_dict()
        json.dumps(d, allow_nan=False)
        for step in d.get("steps") or []:
            wp = step.get("waypoint")
            if wp:
                assert all(math.isfinite(float(wp[k])) for k in ("x", "y", "yaw"))
    return kind


def check_irefvla_csv(text: str, folder: Path) -> str:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "fz_object_result.csv").write_text(text, encoding="utf-8")
    return outcome(lambda: load_scene(folder))[0]


def check_statement_file(suffix: str, text: str, folder: Path) -> str:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / f"fz{suffix}"
    p.write_text(text, encoding="utf-8")
    return outcome(lambda: load_statements(p))[0]


# ------------------------------------------------------------------------------------ the benchmark
def run_fuzz(examples: int = 500, seed: int = 0, bound_s: float = CALL_TIMEOUT_S) -> dict[str, Any]:
    """The long profile: ``examples`` generated inputs per target; returns counts per target and the
    first failure (a non-project exception or a hang) as text, or raises nothing when all held."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import seed as hseed
    from hypothesis import strategies as st

    from sort3d.scene.io import load_demo_scene

    demo = load_demo_scene()
    report: dict[str, Any] = {"examples_per_target": examples, "seed": seed, "targets": {}}
    cfg = settings(max_examples=examples, deadline=None, database=None, derandomize=False,
                   suppress_health_check=list(HealthCheck))
    with tempfile.TemporaryDirectory(prefix="sort3d-fuzz-") as tmp:
        root = Path(tmp)
        counter = {"n": 0}

        def fresh() -> Path:
            counter["n"] += 1
            return root / str(counter["n"])

        targets: dict[str, Any] = {
            "scene_documents_valid": given(scene_documents(False), utterances())(
                lambda d, u: _tally(report, "scene_documents_valid", check_scene_document(d, u))),
            "scene_documents_hostile": given(scene_documents(True), utterances())(
                lambda d, u: _tally(report, "scene_documents_hostile", check_scene_document(d, u))),
            "utterances_demo": given(utterances(), st.one_of(st.none(), st.lists(numbers(), min_size=0, max_size=4)))(
                lambda u, r: _tally(report, "utterances_demo", check_utterance(demo, u, r))),
            "irefvla_csv": given(irefvla_csv_texts())(
                lambda t: _tally(report, "irefvla_csv", check_irefvla_csv(t, fresh()))),
            "statement_files": given(statement_texts())(
                lambda s: _tally(report, "statement_files", check_statement_file(s[0], s[1], fresh()))),
        }
        t0 = time.perf_counter()
        for name, test in targets.items():
            t1 = time.perf_counter()
            try:
                hseed(seed)(cfg(test))()
            except Exception as e:  # noqa: BLE001 - reported: this is what the fuzzer looks for
                import traceback

                frames = traceback.extract_tb(e.__traceback__)
                where = f" at {frames[-1].filename}:{frames[-1].lineno}" if frames else ""
                report["targets"].setdefault(name, {})["failure"] = f"{type(e).__name__}: {e}{where}"[:2000]
            report["targets"].setdefault(name, {})["seconds"] = round(time.perf_counter() - t1, 2)
        report["seconds"] = round(time.perf_counter() - t0, 2)
    report["failures"] = sum(1 for v in report["targets"].values() if "failure" in v)
    return report


def _tally(report: dict[str, Any], target: str, kind: str) -> None:
    t = report["targets"].setdefault(target, {})
    t[kind] = t.get(kind, 0) + 1
