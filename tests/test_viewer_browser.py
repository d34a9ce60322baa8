"""The viewer in a real browser (headless Chromium via Playwright, software WebGL): standalone files
from `sort3d view`, the served page against the service endpoints, trace-step clicks, and screenshot
pixels where the highlighted boxes project. Skipped with a reason when Chromium / Playwright are
missing; `.ci/run` sets SORT3D_REQUIRE_BROWSER=1, which turns the skip into a failure."""

from __future__ import annotations

import json

import pytest

from sort3d.engine import ground
from sort3d.scene.io import load_demo_scene, load_scene, scene_to_dict
from sort3d.viewer import write_standalone
from viewer_support import (
    SHARED,
    FakeService,
    box_pixel,
    browser_or_skip,
    close_to,
    hex_rgb,
    pixels_near,
    wait_ready,
)

REFER = "the chair closest to the closet door"
ROUTE = "go to the table next to the bookshelf, then to the chair next to the plant"


@pytest.fixture(scope="module")
def browser():
    holder: list = []
    b = browser_or_skip(holder)
    yield b
    b.close()
    for pw in holder:
        pw.stop()


@pytest.fixture
def page(browser):
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.errors = errors  # type: ignore[attr-defined]
    yield pg
    ctx.close()
    assert not errors, f"page errors: {errors}"


@pytest.fixture(scope="module")
def demo():
    scene = load_demo_scene()
    return scene, [ground(scene, REFER).to_dict(), ground(scene, ROUTE).to_dict(),
                   ground(scene, "the purple giraffe").to_dict()]


@pytest.fixture(scope="module")
def demo_file(demo, tmp_path_factory):
    scene, answers = demo
    return write_standalone(tmp_path_factory.mktemp("view") / "demo.html", scene_to_dict(scene), answers)


def _colors(page) -> dict:
    return {k: hex_rgb(v) for k, v in page.evaluate("sort3dView.colors()").items()}


def test_standalone_state_and_target_pixels(page, demo, demo_file):
    scene, answers = demo
    requested: list[str] = []
    page.on("request", lambda req: requested.append(req.url))
    page.goto(demo_file.as_uri())
    st = wait_ready(page)
    assert requested == [demo_file.as_uri()], f"a standalone file loads nothing else: {requested}"
    assert st["scene_id"] == scene.scene_id
    assert st["n_boxes"] == scene.n
    assert st["target_id"] == answers[0]["target_id"] is not None
    assert st["highlighted"]["target"] == [answers[0]["target_id"]]
    assert st["highlighted"]["anchors"], "the anchor (closet door) is highlighted"
    ranked = [c["id"] for c in answers[0]["candidates"] if c["id"] != answers[0]["target_id"]]
    assert st["highlighted"]["candidates"] == ranked
    assert st["steps"] == len(answers[0]["trace"]) and st["n_answers"] == 3
    colors = _colors(page)
    px = pixels_near(page, box_pixel(page, answers[0]["target_id"]))
    assert sum(close_to(p, colors["target"]) for p in px) >= len(px) // 2, f"target pixels {px}"
    anchor = st["highlighted"]["anchors"][0]
    px = pixels_near(page, box_pixel(page, anchor))
    assert sum(close_to(p, colors["anchor"]) for p in px) >= len(px) // 2, f"anchor pixels {px}"
    lines = [t.strip() for t in page.locator("#answer .answer-line").all_inner_texts()]
    assert lines == [f"answer: {answers[0]['label']} {answers[0]['target_id']}"]
    # the label of the highlighted target is shown; hovering an object shows its label
    assert page.locator(".label.target").first.inner_text().endswith(str(answers[0]["target_id"]))
    x, y = box_pixel(page, answers[0]["target_id"])
    page.mouse.move(x, y)
    page.wait_for_function("sort3dView.state().hover !== null")
    hovered = page.evaluate("sort3dView.state().hover")
    page.wait_for_selector(".label.hover")
    assert page.locator(".label.hover").inner_text().startswith(page.evaluate(f"sort3dView.box({hovered}).label"))


def test_layer_toggles(page, demo_file):
    page.goto(demo_file.as_uri())
    st = wait_ready(page)
    assert st["layers"] == {"free": True, "plan": True, "structure": True, "grid": True, "labels": True}
    page.uncheck("[data-toggle=free]")
    page.uncheck("[data-toggle=labels]")
    st = page.evaluate("sort3dView.state()")
    assert st["layers"]["free"] is False and st["layers"]["labels"] is False
    assert page.evaluate("sort3dView.app.view.layers.free.visible") is False
    page.wait_for_timeout(100)
    assert page.locator(".label.target:visible").count() == 0


def test_trace_step_click_changes_the_highlight(page, demo, demo_file):
    _, answers = demo
    page.goto(demo_file.as_uri())
    wait_ready(page)
    first = answers[0]["trace"][0]
    page.locator("#trace li.step").nth(0).click()
    st = page.evaluate("sort3dView.state()")
    assert st["selected_step"] == 0
    assert st["highlighted"]["target"] == first["ids"][:1]
    assert st["highlighted"]["candidates"] == first["ids"][1:]
    # after the click, the second-ranked object of the step is drawn in the candidate colour
    page.wait_for_function("sort3dView.state().ready")
    colors = _colors(page)
    second = first["ids"][1]
    px = pixels_near(page, box_pixel(page, second))
    assert sum(close_to(p, colors["candidate"], 80) for p in px) >= len(px) // 2, f"candidate pixels {px}"
    page.locator("#trace li.step").nth(0).click()  # again: back to the whole answer
    st = page.evaluate("sort3dView.state()")
    assert st["selected_step"] is None and st["highlighted"]["target"] == [answers[0]["target_id"]]
    page.locator("#trace li.step").nth(1).focus()  # the keyboard works too
    page.keyboard.press("Enter")
    assert page.evaluate("sort3dView.state().selected_step") == 1
    assert page.evaluate("sort3dView.state().highlighted.target") == answers[0]["trace"][1]["ids"][:1]
    page.goto(demo_file.as_uri() + "#answer=1&step=2")  # a link to one step of one answer
    page.reload()
    st = wait_ready(page)
    assert st["answer_index"] == 1 and st["selected_step"] == 2
    assert st["highlighted"]["target"] == answers[1]["trace"][2]["ids"][:1]


def test_route_and_not_found_answers(page, demo, demo_file):
    _, answers = demo
    page.goto(demo_file.as_uri() + "#answer=1")
    st = wait_ready(page)
    assert st["answer_index"] == 1 and st["target_id"] is None
    assert st["route"] == 2
    assert st["highlighted"]["target"] == [s["ids"][0] for s in answers[1]["steps"]]
    assert page.locator("#route li").count() == 2
    assert page.locator(".label.waypoint").count() == 2
    # the route between the two waypoints is drawn in the route colour
    a, b = (s["waypoint"] for s in answers[1]["steps"])
    z = page.evaluate("sort3dView.app.view.floorZ") + 0.06
    mid = page.evaluate("(p) => sort3dView.project(p)", [(a["x"] + b["x"]) / 2, (a["y"] + b["y"]) / 2, z])
    px = pixels_near(page, (mid["x"], mid["y"]), radius=2)
    assert sum(close_to(p, _colors(page)["route"], 80) for p in px) >= 3, f"route pixels {px}"
    page.select_option("#answer-select", "2")
    st = page.evaluate("sort3dView.state()")
    assert st["status"] == "not_found" and st["highlighted"]["target"] == []
    assert "giraffe" in page.locator("#answer .error").first.inner_text()
    assert page.locator("#answer .status").inner_text().lower() == "not found"


def test_verdicts_are_shown(page, tmp_path):
    """ambiguous (question + options), not_found with a best guess (mismatch + alternatives), from
    the engine's own verdicts; an old result without verdict fields still shows a status."""
    scene = load_demo_scene()
    amb = ground(scene, "the chair").to_dict()
    nf = ground(scene, "the red chair next to the bed").to_dict()
    assert amb["status"] == "ambiguous" and nf["status"] == "not_found" and nf["alternatives"]
    old = {k: v for k, v in ground(scene, REFER).to_dict().items() if k not in ("status", "mismatches", "question", "options", "alternatives")}
    f = write_standalone(tmp_path / "v.html", scene_to_dict(scene), [amb, nf, old])
    page.goto(f.as_uri())
    st = wait_ready(page)
    assert st["status"] == "ambiguous" and st["target_id"] == amb["target_id"]
    opts = [o["id"] for o in amb["options"] if o["id"] != amb["target_id"]]
    assert st["highlighted"]["candidates"][: len(opts)] == opts
    text = page.locator("#answer").inner_text()
    assert amb["question"] in text
    assert all(o["description"] in text for o in amb["options"])
    assert "best guess" in text
    page.select_option("#answer-select", "1")
    st = page.evaluate("sort3dView.state()")
    assert st["status"] == "not_found" and st["target_id"] == nf["target_id"]
    text = page.locator("#answer").inner_text()
    assert page.locator("#answer .status").inner_text().lower() == "not found"
    assert nf["mismatches"][0]["detail"] in text and "alternatives" in text
    page.select_option("#answer-select", "2")
    st = page.evaluate("sort3dView.state()")
    assert st["status"] == "found" and st["target_id"] == old["target_id"]


def test_cli_view_on_scannet_and_irefvla(page, tmp_path):
    from typer.testing import CliRunner

    from sort3d.cli import app

    scannet = SHARED / "scannet" / "scenes" / "scene0000_00.json"
    iref = SHARED / "irefvla" / "ARKitScenes" / "47204840"
    if not scannet.exists() or not iref.exists():
        pytest.skip(f"shared data not available: {scannet.parent} / {iref}")
    for path in (scannet, iref):
        scene = load_scene(path)
        label = next(lab for lab in scene.labels if lab.lower() not in ("wall", "floor", "ceiling"))
        utterance = f"the {label}"
        expected = ground(scene, utterance).to_dict()["target_id"]
        out = tmp_path / f"{scene.scene_id}.html"
        res = CliRunner().invoke(app, ["view", "--scene", str(path), utterance, "--out", str(out)])
        assert res.exit_code == 0, res.output
        page.goto(out.as_uri())
        st = wait_ready(page, timeout=120_000)
        assert st["scene_id"] == scene.scene_id and st["n_boxes"] == scene.n
        assert st["target_id"] == expected is not None


def test_served_page_end_to_end(page):
    scene = load_demo_scene()
    small = {"objects": [{"id": 1, "label": "table", "center": [0, 0, 0.4], "size": [1, 1, 0.8]},
                         {"id": 2, "label": "chair", "center": [1, 0, 0.4], "size": [0.5, 0.5, 0.8], "heading": 0.5}]}
    with FakeService({scene.scene_id: scene_to_dict(scene), "kitchen": small}) as svc:
        page.goto(svc.url + "/")
        st = wait_ready(page)
        assert st["scene_id"] == scene.scene_id and st["n_boxes"] == scene.n and st["target_id"] is None
        assert st["revision"] == 1
        assert "GET /viewer/static/three.bundle.min.js" in svc.requests
        assert page.locator("#scene-pick option").all_inner_texts() == [scene.scene_id, "kitchen"]
        # the picker: a stored document without a scene_id is named by its store id
        page.select_option("#scene-pick", "kitchen")
        page.wait_for_function("sort3dView.state().scene_id === 'kitchen' && sort3dView.state().ready")
        assert page.evaluate("sort3dView.state().n_boxes") == 2
        assert page.evaluate("sort3dView.box(2).heading") == 0.5
        page.select_option("#scene-pick", scene.scene_id)
        page.wait_for_function(f"sort3dView.state().scene_id === '{scene.scene_id}' && sort3dView.state().ready")
        page.fill("#utterance", REFER)
        page.click("#ask button[type=submit]")
        page.wait_for_function("sort3dView.state().target_id !== null && sort3dView.state().ready")
        st = page.evaluate("sort3dView.state()")
        expected = ground(scene, REFER).to_dict()["target_id"]
        assert st["target_id"] == expected
        assert any(r.startswith("POST /scenes/") for r in svc.requests)
        colors = _colors(page)
        px = pixels_near(page, box_pixel(page, expected))
        assert sum(close_to(p, colors["target"]) for p in px) >= len(px) // 2, f"target pixels {px}; {page.evaluate('sort3dView.state()')}"
        # patch the map: the chosen chair disappears; the page notices the new revision, redraws and re-asks
        rev = svc.patch(scene.scene_id, delete=[expected])
        page.wait_for_function(f"sort3dView.state().revision === {rev} && sort3dView.state().ready", timeout=30_000)
        page.wait_for_function(f"sort3dView.state().target_id !== {expected} && sort3dView.state().target_id !== null",
                               timeout=30_000)
        st = page.evaluate("sort3dView.state()")
        assert st["n_boxes"] == scene.n - 1
        assert st["target_id"] == ground(load_scene(_without(scene, expected)), REFER).to_dict()["target_id"]
        # a request the service rejects is shown as an error, not a crash
        page.fill("#utterance", " ")
        page.evaluate("sort3dView.ask('   ')")
        page.wait_for_function("sort3dView.state().error !== null")
        assert "422" in page.evaluate("sort3dView.state().error")


def test_served_page_with_a_bearer_token(page):
    scene = load_demo_scene()
    with FakeService({scene.scene_id: scene_to_dict(scene)}, token="s3cret") as svc:
        page.goto(svc.url + "/")
        page.wait_for_function("sort3dView.state().error !== null")
        assert "#token=" in page.evaluate("sort3dView.state().error")
        page.goto(svc.url + "/#token=s3cret")
        page.reload()
        st = wait_ready(page)
        assert st["error"] is None and st["n_boxes"] == scene.n
        page.evaluate(f"sort3dView.ask({json.dumps(REFER)})")
        page.wait_for_function("sort3dView.state().target_id !== null")


def _without(scene, oid: int) -> dict:
    d = scene_to_dict(scene)
    d["objects"] = [o for o in d["objects"] if o["id"] != oid]
    return json.loads(json.dumps(d))


def test_bench_summary_links_open_in_the_viewer(page, tmp_path):
    from sort3d.bench.report import write_summary_html

    scene = load_demo_scene()
    scene_path = tmp_path / "demo_studio.json"
    scene_path.write_text(json.dumps(scene_to_dict(scene)))
    r = ground(scene, REFER).to_dict()
    wrong = next(c["id"] for c in r["candidates"] if c["id"] != r["target_id"])
    records = [
        {"id": "s1", "trial": 0, "scan_id": scene.scene_id, "utterance": REFER, "target_id": wrong,
         "target_label": "chair", "prediction": r["target_id"], "label": "chair", "correct": False,
         "categories": ["easy", "view_indep"], "reference_type": "closest", "program": r["program"],
         "candidates": r["candidates"], "latency_ms": 2.0},
        {"id": "s2", "trial": 0, "scan_id": scene.scene_id, "utterance": "the bed", "target_id": 1,
         "prediction": 1, "correct": True, "categories": ["easy"], "reference_type": "closest", "latency_ms": 1.0},
    ]
    summary = {"engine": "offline", "dataset": "demo", "n": 2, "accuracy": 50.0, "categories": {"easy": 50.0},
               "counts": {"easy": 2}, "by_reference_type": {"closest": {"n": 2, "accuracy": 50.0}},
               "latency_ms": {"p50": 1.5, "p95": 2.0}}
    out = write_summary_html(summary, records, tmp_path, scene_for=lambda scan_id: scene_path)
    page.goto(out.as_uri())
    assert page.locator("svg.chart").count() == 3
    link = page.locator("a", has_text="open")
    assert link.count() == 1
    link.click()
    st = wait_ready(page)
    assert st["target_id"] == r["target_id"] and st["scene_id"] == scene.scene_id
    assert wrong in st["highlighted"]["expected"]


def test_odd_documents_still_draw(page, tmp_path):
    """Objects without a usable box are skipped and counted; an empty scene and a result without the
    optional fields draw without errors."""
    doc = {"scene_id": "odd", "objects": [
        {"id": 1, "label": "box", "aabb_min": [0, 0, 0], "aabb_max": [1, 1, 1]},
        {"id": 2, "label": "flat", "center": [2, 0, 0], "size": [0, 0, 0]},
        {"id": 3, "label": "oriented", "obb": {"center": [0, 2, 0.5], "size": [1, 0.5, 1], "heading": 0.7}},
        {"id": "4", "label": "string id", "center": [0, 0, 0], "size": [1, 1, 1]},
        {"id": 5, "label": "no box"},
    ], "free_space": [[0, 0, 0], [1, 1, 0]], "regions": [{"id": 0, "label": "hall", "center": [0, 0, 0], "size": [4, 4, 3]}]}
    f = write_standalone(tmp_path / "odd.html", doc, [{"target_id": 3}, {"utterance": "x", "trace": [{"op": "call"}]}])
    page.goto(f.as_uri())
    st = wait_ready(page)
    assert st["n_boxes"] == 3 and st["target_id"] == 3 and st["highlighted"]["target"] == [3]
    assert "2 without a box skipped" in page.locator("#scene-meta").inner_text()
    assert page.evaluate("sort3dView.box(3).heading") == 0.7
    page.select_option("#answer-select", "1")
    st = page.evaluate("sort3dView.state()")
    assert st["status"] == "not_found" and st["steps"] == 1
    empty = write_standalone(tmp_path / "empty.html", {"objects": []}, [])
    page.goto(empty.as_uri())
    st = wait_ready(page)
    assert st["n_boxes"] == 0 and st["target_id"] is None and st["scene_id"] == "scene"


def test_between_answer_highlights_both_anchors(page, tmp_path):
    scene = load_demo_scene()
    # "the white table": the demo has two tables, so a bare "the desk" leaves the anchor pair open
    r = ground(scene, "the chair between the bed and the white table").to_dict()
    step = next(t for t in r["trace"] if t["op"] == "call" and t["tool"] == "find_between")
    pair = step["evidence"][0]["anchor_ids"]
    f = write_standalone(tmp_path / "b.html", scene_to_dict(scene), [r])
    page.goto(f.as_uri())
    st = wait_ready(page)
    assert st["target_id"] == r["target_id"]
    assert sorted(st["highlighted"]["anchors"]) == sorted(pair) and len(pair) == 2
    colors = _colors(page)
    for a in pair:
        px = pixels_near(page, box_pixel(page, a))
        assert sum(close_to(p, colors["anchor"]) for p in px) >= len(px) // 2, f"anchor {a} pixels {px}"
