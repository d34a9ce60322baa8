"""summary.html from a real bench run: charts, failures linked to viewer pages that exist and hold
the failed statements (program replayed, expected id), bounded number of pages, bad programs and
missing scenes reported instead of failing the run."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

from sort3d.bench import report
from sort3d.bench.runner import default_grounder, run_ground_bench
from sort3d.engine import ground
from sort3d.scene.io import load_demo_scene, scene_to_dict

COLS = ["scan_id", "target_id", "distractor_ids", "utterance", "stimulus_id", "coarse_reference_type",
        "reference_type", "instance_type", "anchors_types", "anchor_ids", "tokens", "dataset",
        "mentions_target_class", "correct_guess", "is_train"]


def _bench(tmp_path: Path, scans: tuple[str, ...] = ("demo_a", "demo_b")) -> tuple[Path, Path]:
    """Sr3D-style statements on copies of the demo scene; the gold target of every other statement is
    a chair that is *not* the closest to the closet door, so the offline engine fails those."""
    scene = load_demo_scene()
    chairs = [c["id"] for c in ground(scene, "the chair closest to the closet door").to_dict()["candidates"]]
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    rows = []
    for scan in scans:
        (scenes / f"{scan}.json").write_text(json.dumps({**scene_to_dict(scene), "scene_id": scan}))
        for k in range(4):
            target = chairs[0] if k % 2 == 0 else chairs[1 + k // 2]
            dis = [c for c in chairs if c != target]
            rows.append([scan, target, str(dis), "the chair closest to the closet door",
                         f"{scan}-chair-{len(chairs)}-{target}-" + "-".join(map(str, dis)), "horizontal",
                         "closest", "chair", "['door']", "[18]", "['the', 'chair']", "sr3d", "True", "True", "False"])
    path = tmp_path / "sr3d.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLS)
        w.writerows(rows)
    return path, scenes


def _page_data(path: Path) -> dict:
    m = re.search(r'id="sort3d-data">(.*?)</script>', path.read_text(), re.S)
    assert m
    return json.loads(m.group(1))


def test_bench_run_writes_summary_html_with_working_links(tmp_path):
    statements, scenes = _bench(tmp_path)
    out = tmp_path / "out"
    summary = run_ground_bench(statements, scenes, out, default_grounder("offline"), engine_name="offline",
                               progress=False)
    assert summary["n"] == 8 and summary["accuracy"] == 50.0
    html = (out / "summary.html").read_text()
    assert html.count("<svg") == 4 and "Failures (4 of 8)" in html  # accuracy x2, latency, verdicts
    found = summary["verdict"]["status_counts"]["found"]
    assert re.search(rf'class="l">found</text>.*?class="v">{found} · {summary["verdict"]["wrong_by_status"]["found"]} wrong<', html)
    links = re.findall(r'href="(viewer/[^"#]+)#answer=(\d+)"', html)
    assert len(links) == 4
    assert sorted({p for p, _ in links}) == ["viewer/demo_a.html", "viewer/demo_b.html"]
    assert (out / "viewer" / "three.bundle.min.js").is_file() and (out / "viewer" / "LICENSE-three.txt").is_file()
    for page, k in links:
        data = _page_data(out / page)
        a = data["answers"][int(k)]
        assert a["expected_id"] != a["target_id"] and a["trace"], "the failure's program was replayed"
        assert data["scene"]["scene_id"] == Path(page).stem
        assert '<script src="three.bundle.min.js">' in (out / page).read_text()


def test_viewer_pages_are_bounded_and_problems_noted(tmp_path):
    scene = load_demo_scene()
    recs = [{"id": f"s{i}", "trial": 0, "scan_id": "a" if i < 5 else "missing", "utterance": "the chair",
             "target_id": 1, "prediction": 20, "correct": False, "latency_ms": 1.0,
             "program": {"steps": [{"op": "nonsense"}]} if i == 0 else None}
            for i in range(12)]
    summary = {"engine": "x", "dataset": "d", "n": 12, "accuracy": 0.0}

    def scene_for(scan_id: str):
        if scan_id == "missing":
            raise FileNotFoundError("no such scene")
        return scene

    out = report.write_summary_html(summary, recs, tmp_path, scene_for=scene_for, max_viewers=3)
    html = out.read_text()
    assert len(re.findall(r">open</a>", html)) == 3
    assert "3 failures have a viewer page" in html
    data = _page_data(tmp_path / "viewer" / "a.html")
    assert len(data["answers"]) == 3
    assert any("could not be replayed" in n for n in data["answers"][0]["notes"])
    assert data["answers"][1]["target_id"] == 20 and data["answers"][1]["expected_id"] == 1
    # no scene: no links, still a report
    out = report.write_summary_html(summary, recs[5:], tmp_path / "b", scene_for=scene_for)
    assert ">open</a>" not in out.read_text() and "Failures (7 of 7)" in out.read_text()
