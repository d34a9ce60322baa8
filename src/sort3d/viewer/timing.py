"""Load time of a viewer page in headless Chromium (``sort3d bench view``; a benchmark, not a test).

Uses Playwright for Python (the ``viz`` extra) with the system Chromium (Debian's ``chromium``
package); it never downloads a browser.
"""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

CHROMIUM_ARGS = ["--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]


class BrowserUnavailable(RuntimeError):
    """Playwright or Chromium is missing (the message says how to install them)."""


def launch_chromium(playwright: Any, chromium: str = "/usr/bin/chromium") -> Any:
    """Headless Chromium with software WebGL (SwiftShader)."""
    if not Path(chromium).exists():
        raise BrowserUnavailable(f"no Chromium at {chromium} (Debian: apt-get install -y chromium)")
    return playwright.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)


def time_page_loads(page_path: str | Path, *, repeats: int = 5, chromium: str = "/usr/bin/chromium",
                    viewport: tuple[int, int] = (1280, 800), timeout_ms: int = 120_000) -> dict[str, Any]:
    """Milliseconds from navigation start until ``sort3dView.state().ready``, over ``repeats`` fresh
    pages (one browser). Returns median / min / max and what the page drew."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise BrowserUnavailable("the viewer benchmark needs the viz extra: pip install 'sort3d[viz]'") from None
    url = Path(page_path).resolve().as_uri()
    times: list[float] = []
    state: dict[str, Any] = {}
    with sync_playwright() as p:
        browser = launch_chromium(p, chromium)
        try:
            for _ in range(repeats):
                ctx = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]})
                page = ctx.new_page()
                page.goto(url)
                page.wait_for_function("window.sort3dView && window.sort3dView.state().ready", timeout=timeout_ms)
                times.append(float(page.evaluate("performance.now()")))
                state = page.evaluate("window.sort3dView.state()")
                ctx.close()
        finally:
            browser.close()
    return {
        "median_ms": round(statistics.median(times), 1),
        "min_ms": round(min(times), 1),
        "max_ms": round(max(times), 1),
        "loads_ms": [round(t, 1) for t in times],
        "n_boxes": state.get("n_boxes"),
        "target_id_shown": state.get("target_id"),
        "renderer": "chromium headless, SwiftShader WebGL",
    }
