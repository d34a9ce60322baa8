"""The viewer's HTML without a browser: self-contained files, safe data embedding, validation, the
CLI, thinning of free space, the bench summary page."""

from __future__ import annotations

import json
import re

import pytest
from typer.testing import CliRunner

from sort3d.cli import app
from sort3d.engine import ground
from sort3d.scene.io import load_demo_scene, scene_to_dict
from sort3d.viewer import (
    ViewerError,
    bench_summary_html,
    served_index_html,
    standalone_html,
    static_dir,
    thin_scene_doc,
)
from sort3d.viewer.report import latency_histogram, record_key


def _data(page: str) -> dict:
    m = re.search(r'<script type="application/json" id="sort3d-data">(.*?)</script>', page, re.S)
    assert m, "no data block"
    return json.loads(m.group(1))


def test_standalone_is_self_contained():
    scene = load_demo_scene()
    res = ground(scene, "the chair closest to the closet door")
    page = standalone_html(scene_to_dict(scene), [res])  # a result object is converted with to_dict()
    r = res.to_dict()
    assert not re.search(r'<script[^>]+src=|<link[^>]+href=|https?://(?!www\.w3\.org/)', page), \
        "a standalone page references nothing outside itself"
    assert "OrbitControls" in page and "sort3dView" in page
    d = _data(page)
    assert d["mode"] == "standalone" and d["scene"]["scene_id"] == scene.scene_id
    assert d["answers"][0]["target_id"] == r["target_id"]


def test_data_cannot_break_out_of_the_script_block():
    scene = load_demo_scene()
    doc = scene_to_dict(scene)
    doc["objects"][0]["label"] = "</script><script>alert(1)</script>"
    page = standalone_html(doc, [{"utterance": "<!-- </script>", "target_id": None}])
    block = page.split('id="sort3d-data">', 1)[1].split("</script>", 1)[0]
    assert "<" not in block
    d = _data(page)
    assert d["scene"]["objects"][0]["label"].startswith("</script>")
    assert d["answers"][0]["utterance"] == "<!-- </script>"


@pytest.mark.parametrize("doc, results, match", [
    ([], [], "native scene document"),
    ({"scene_id": "x"}, [], "no 'objects' list"),
    ({"objects": []}, {"target_id": 1}, "list of result dicts"),
    ({"objects": []}, [3], r"answers\[0\]"),
    ({"objects": [], "x": float("nan")}, [], "NaN"),
])
def test_bad_input_is_named(doc, results, match):
    with pytest.raises(ViewerError, match=match):
        standalone_html(doc, results)


def test_free_space_is_thinned_and_rounded():
    doc = {"objects": [], "free_space": [[i * 0.001234, 0.5, 0.0] for i in range(10_000)]}
    out = thin_scene_doc(doc, max_free_points=1000)
    assert 900 <= len(out["free_space"]) <= 1000
    assert out["free_space"][1] == [round(10 * 0.001234, 3), 0.5, 0.0]
    assert len(doc["free_space"]) == 10_000, "the input is not modified"


def test_served_page_inline_or_linked():
    page = served_index_html()
    assert _data(page) == {"mode": "served", "api": "", "poll_ms": 2000}
    linked = served_index_html("/api/", static_url="/viewer-static")
    assert '<script src="/viewer-static/three.bundle.min.js"></script>' in linked
    assert _data(linked)["api"] == "/api"
    for name in ("three.bundle.min.js", "viewer.js", "viewer.css", "LICENSE-three.txt"):
        assert (static_dir() / name).is_file()
    with pytest.raises(ViewerError):
        served_index_html(poll_ms=5)


def test_cli_view_writes_every_answer(tmp_path):
    out = tmp_path / "v.html"
    res = CliRunner().invoke(app, ["view", "the chair closest to the closet door",
                                   "go to the table next to the bookshelf, then to the chair next to the plant",
                                   "--out", str(out), "--robot", "1,1"])
    assert res.exit_code == 0, res.output
    d = _data(out.read_text())
    assert [a["utterance"] for a in d["answers"]] == ["the chair closest to the closet door",
                                                     "go to the table next to the bookshelf, then to the chair next to the plant"]
    assert d["answers"][1]["steps"] and d["robot_pose"] == {"x": 1.0, "y": 1.0}
    bad = CliRunner().invoke(app, ["view", "x", "--robot", "1", "--out", str(out)])
    assert bad.exit_code == 2 and "--robot" in bad.output
    missing = CliRunner().invoke(app, ["view", "--scene", str(tmp_path / "nope.json"), "--out", str(out)])
    assert missing.exit_code == 2 and "does not exist" in missing.output


def test_cli_view_reads_results_file(tmp_path):
    scene = load_demo_scene()
    r = ground(scene, "the bed").to_dict()
    f = tmp_path / "r.json"
    f.write_text(json.dumps(r))
    out = tmp_path / "v.html"
    res = CliRunner().invoke(app, ["view", "--results", str(f), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert _data(out.read_text())["answers"][0]["target_id"] == r["target_id"]
    f.write_text("[1, 2]")
    res = CliRunner().invoke(app, ["view", "--results", str(f), "--out", str(out)])
    assert res.exit_code == 2 and "result dict" in res.output


def test_bench_summary_page_has_charts_and_failure_links():
    recs = [{"id": f"s{i}", "trial": 0, "scan_id": "a", "utterance": f"u{i}", "target_id": 1, "prediction": i % 3,
             "correct": i % 3 == 1, "reference_type": "near" if i % 2 else "far", "latency_ms": float(i)}
            for i in range(30)]
    summary = {"engine": "offline", "dataset": "sr3d", "n": 30, "accuracy": 33.3,
               "categories": {"easy": 40.0, "hard": None}, "counts": {"easy": 10},
               "by_reference_type": {"near": {"n": 15, "accuracy": 20.0}, "far": {"n": 15, "accuracy": 46.7}}}
    failures = [r for r in recs if not r["correct"]]
    links = {record_key(failures[0]): "viewer/a.html#answer=0"}
    page = bench_summary_html(summary, recs, links)
    assert page.count("<svg") == 3
    assert 'href="viewer/a.html#answer=0"' in page and page.count(">open</a>") == 1
    assert f"Failures ({len(failures)} of 30)" in page
    assert "n/a" in page  # the category without a value
    assert "near" in page and "46.7% · n=15" in page
    hist = latency_histogram([r["latency_ms"] for r in recs])
    assert hist.count("<rect") == 25
    assert "no latencies" in latency_histogram([])
