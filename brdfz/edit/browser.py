"""Drive the explorer page in headless Chromium (Playwright with Debian's ``chromium``).

Used by the end-to-end tests, ``benchmarks/explorer_scale.py`` and ``benchmarks/latent_editing.py``
(the docs' screenshot). WebGL2 runs in software (SwiftShader through ANGLE) where there is no GPU.
Never downloads a browser (no ``playwright install``): it needs ``/usr/bin/chromium`` (or
``$BRDFZ_CHROMIUM``) and the ``playwright`` package (``pip install 'brdfz[browser]'``).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 # WebGL2 without a GPU: SwiftShader, which Chromium only enables when asked
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]
TIMEOUT_MS = 180_000  # software WebGL on a loaded 2-core machine: seconds per frame


def chromium_path() -> str:
    return os.environ.get("BRDFZ_CHROMIUM", CHROMIUM)


def unavailable() -> str | None:
    """Why the browser cannot run here, or None."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "needs the playwright package (pip install 'brdfz[browser]')"
    if not os.path.isfile(chromium_path()):
        return f"needs Chromium at {chromium_path()} (apt-get install chromium)"
    return None


def visit(site_dir: str, entry_name: str, screenshot: str | None = None, blend_step: int | None = None,
          viewport=(1180, 900)) -> dict:
    """Open ``site_dir``/index.html from disk, click the entry ``entry_name`` on the map, optionally
    move the blend slider to ``blend_step``, and report what the page shows.

    Returns {"selected": name shown, "neighbours": [names listed], "blend_src": image shown,
    "blend_t": label, "console_errors": [...]}; writes a PNG screenshot if asked.
    """
    from playwright.sync_api import sync_playwright

    url = Path(site_dir, "index.html").resolve().as_uri()
    errors: list = []
    with tempfile.TemporaryDirectory(prefix="brdfz-chromium-") as profile, sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            profile, executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS,
            viewport={"width": viewport[0], "height": viewport[1]})
        try:
            page = ctx.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.set_default_timeout(TIMEOUT_MS)
            page.goto(url)
            page.wait_for_selector('[data-testid="entry"]')
            page.locator(f'[data-testid="entry"][data-name="{entry_name}"]').click()
            page.wait_for_selector('[data-testid="neighbour"]')
            if blend_step is not None:
                page.locator('[data-testid="slider"]').fill(str(blend_step))
            page.wait_for_function("Array.from(document.images).every(i => i.complete)")
            page.wait_for_function(SETTLED.format(n=0))
            out = {
                "selected": page.locator('[data-testid="selected-name"]').inner_text(),
                "neighbours": page.locator('[data-testid="neighbour"]').evaluate_all(
                    "els => els.map(e => e.getAttribute('data-name'))"),
                "blend_src": page.locator('[data-testid="blend-image"]').get_attribute("src"),
                "blend_t": page.locator('[data-testid="blend-t"]').inner_text(),
                "images_broken": page.evaluate(
                    "Array.from(document.images).filter(i => i.naturalWidth === 0).length"),
                "live_error": page.evaluate("window.brdfzLive.error"),
            }
            if screenshot:
                page.screenshot(path=screenshot)
        finally:
            ctx.close()
    out["console_errors"] = errors
    return out


SETTLED = "window.brdfzLive && (window.brdfzLive.error !== null || window.brdfzLive.settled > {n})"


class ExplorerPage:
    """One explorer page open in headless Chromium, for tests and benchmarks.

        with ExplorerPage(site) as page:
            page.select("gold"); img = page.linear()   # (R, R, 4) float32, rows bottom-up

    Every action that re-renders the live view waits for its full (not quick) frame.
    """

    def __init__(self, site_dir: str, viewport=(1240, 1150)):
        self.url = Path(site_dir, "index.html").resolve().as_uri()
        self.viewport = viewport
        self.errors: list = []

    def __enter__(self):
        from playwright.sync_api import sync_playwright

        self._tmp = tempfile.TemporaryDirectory(prefix="brdfz-chromium-")
        self._pw = sync_playwright().start()
        self.ctx = self._pw.chromium.launch_persistent_context(
            self._tmp.name, executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS,
            viewport={"width": self.viewport[0], "height": self.viewport[1]})
        self.page = self.ctx.new_page()
        self.page.set_default_timeout(TIMEOUT_MS)
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(self.url)
        self.page.wait_for_function(SETTLED.format(n=0))
        self.page.wait_for_selector('[data-testid="entry"]')
        return self

    def __exit__(self, *exc):
        try:
            self.ctx.close()
        finally:
            self._pw.stop()
            self._tmp.cleanup()

    def js(self, expr: str):
        return self.page.evaluate(expr)

    def state(self) -> dict:
        """What the live view last drew, its rotation (rows), timings, and the page's error."""
        return self.js("({drawn: brdfzLive.drawn, rotation: brdfzLive.rotation, error: brdfzLive.error, "
                       "first_frame_ms: brdfzLive.firstFrameMs, settled: brdfzLive.settled, "
                       "grid_ms: brdfzLive.gridMs, grid_format: brdfzLive.gridFormat})")

    def _settle(self, action):
        n = self.js("brdfzLive.settled")
        action()
        self.page.wait_for_function(SETTLED.format(n=n))

    def select(self, name: str, on_map: bool = False):
        """Open entry ``name`` from the page's entry picker (``on_map``: by clicking its sphere)."""
        if on_map:
            self._settle(lambda: self.page.locator(f'[data-testid="entry"][data-name="{name}"]').click())
            return
        index = self.js(f"E.findIndex(e => e.name === {json.dumps(name)})")
        # as the picker does, also when the entry is open already (a change event re-renders it)
        self._settle(lambda: self.js(f"(() => {{ const s = document.getElementById('open'); s.value = '{index}'; "
                                     "s.dispatchEvent(new Event('change')); })()"))

    def compare(self, name: str | None, view: int | None = None):
        """Compare with entry ``name`` (None: none); ``view``: 0 this, 1 compared, 2 split, 3 difference."""
        index = -1 if name is None else self.js(f"E.findIndex(e => e.name === {json.dumps(name)})")
        self._settle(lambda: self.page.select_option('[data-testid="compare"]', str(index)))
        if view is not None:
            self._settle(lambda: self.page.select_option('[data-testid="view"]', str(view)))

    def point_light(self, on: bool = True):
        sel = 'input[name=mode][value="point"]' if on else 'input[name=mode][value="environment"]'
        self._settle(lambda: self.page.locator(sel).check())

    def drag(self, dx: float, dy: float, steps: int = 4):
        """Drag on the live sphere from its centre by (dx, dy) CSS pixels."""
        box = self.page.locator('[data-testid="live"]').bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        m = self.page.mouse

        def go():
            m.move(x, y)
            m.down()
            m.move(x + dx, y + dy, steps=steps)
            m.up()
        self._settle(go)

    def linear(self):
        """The live view's float target: (R, R, 4) float32 linear radiance, rows bottom-up."""
        import base64

        import numpy as np

        r = self.js("brdfzLive.drawn.resolution")
        raw = base64.b64decode(self.js("brdfzLive.readLinear()"))
        return np.frombuffer(raw, "<f4").reshape(r, r, 4)

    def set_range(self, testid: str, value):
        self.page.locator(f'[data-testid="{testid}"]').fill(str(value))

    def polar(self, theta_i: int, log: bool = False) -> dict:
        self.set_range("theta-i", theta_i)
        box = self.page.locator('[data-testid="polar-log"]')
        box.check() if log else box.uncheck()
        return self.js("brdfzPlots.polar")

    def slice(self, phi_d: int) -> dict:
        self.set_range("phi-d", phi_d)
        return self.js("brdfzPlots.slice")

    def live_png(self) -> bytes:
        return self.page.locator('[data-testid="live"]').screenshot()
