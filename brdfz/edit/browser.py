"""Drive the explorer page in headless Chromium (Playwright with Debian's ``chromium``).

Used by the end-to-end test and by ``benchmarks/latent_editing.py`` for the README screenshot.
Never downloads a browser (no ``playwright install``): it needs ``/usr/bin/chromium`` (or
``$BRDFZ_CHROMIUM``) and the ``playwright`` package (``pip install 'brdfz[browser]'``).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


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
            page.goto(url)
            page.wait_for_selector('[data-testid="entry"]')
            page.locator(f'[data-testid="entry"][data-name="{entry_name}"]').click()
            page.wait_for_selector('[data-testid="neighbour"]')
            if blend_step is not None:
                page.locator('[data-testid="slider"]').fill(str(blend_step))
            page.wait_for_function("Array.from(document.images).every(i => i.complete)")
            out = {
                "selected": page.locator('[data-testid="selected-name"]').inner_text(),
                "neighbours": page.locator('[data-testid="neighbour"]').evaluate_all(
                    "els => els.map(e => e.getAttribute('data-name'))"),
                "blend_src": page.locator('[data-testid="blend-image"]').get_attribute("src"),
                "blend_t": page.locator('[data-testid="blend-t"]').inner_text(),
                "images_broken": page.evaluate(
                    "Array.from(document.images).filter(i => i.naturalWidth === 0).length"),
            }
            if screenshot:
                page.screenshot(path=screenshot)
        finally:
            ctx.close()
    out["console_errors"] = errors
    return out
