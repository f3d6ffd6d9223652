"""The built documentation site (out/site/, `make docs`): its front page and the tumbling
page, with the paper scenario's recording embedded, render in headless Chromium (Debian's),
and the generated pages hold what the code has: every scenario field, every public module,
every notebook executed, every benchmark result.

Marked `site`: `make docs` runs these after `mkdocs build --strict`; `make test` does not
(the site is not built then)."""

import json
import re

import numpy as np
import pytest
from browser import needs_chromium, recording_at, robot_pixels, with_chromium
from conftest import REPO_ROOT

from cobra_drake.config.fields import scenario_fields

SITE = REPO_ROOT / "out" / "site"

pytestmark = [
    pytest.mark.site,
    pytest.mark.skipif(not (SITE / "index.html").exists(), reason="run `make docs` first"),
]

# mkdocs-material's header, primary colour indigo (#3f51b5).
INDIGO = np.array([0x3F, 0x51, 0xB5]) / 255


def text(page: str) -> str:
    return (SITE / page).read_text()


def opened(page, path):
    """A look for `with_chromium`: the page loaded, its fonts ready, then a screenshot."""

    def look(browser):
        browser.open(page)
        browser.evaluate("document.fonts.ready.then(() => true)")
        return browser.screenshot(path)

    return look


@needs_chromium
def test_front_page_renders(tmp_path):
    html = text("index.html")
    assert "make demo" in html and "make test" in html
    image = with_chromium((1200, 900), opened(SITE / "index.html", tmp_path / "front.png"))
    header = np.abs(image[5:40] - INDIGO).max(axis=2) < 0.08
    assert header.mean() > 0.8  # the theme's header bar is drawn across the page
    body = image[80:]
    dark = body.max(axis=2) < 0.35  # text
    assert dark.mean() > 0.005, "no text drawn on the front page"


@needs_chromium
def test_tumbling_page_plays_its_recording(tmp_path):
    html = text("tumbling.html")
    src = re.search(r'<iframe src="([^"]+)"', html).group(1)
    assert (SITE / src).exists(), src

    def look(browser):
        browser.open(SITE / "tumbling.html")
        return recording_at(browser, (1.0, 6.0), tmp_path, browser.frame_context(0))

    seen = with_chromium((1400, 1600), look)
    assert seen["playing"], "the embedded recording does not start playing by itself"
    # The text column around the recording is static (the side navigation may scroll):
    # what changes there is the robot, at two playback times.
    early, late = seen[1.0], seen[6.0]
    width = early.shape[1]
    column = slice(width // 4, 3 * width // 4)
    changed = np.abs(early[:, column] - late[:, column]).max(axis=2) > 0.05
    assert changed.sum() > 100, "the embedded recording does not move the robot"


@needs_chromium
def test_embedded_recording_draws_the_robot(tmp_path):
    def look(browser):
        browser.open(SITE / "recordings" / "paper_tumble.html")
        return recording_at(browser, (0.8,), tmp_path)  # 10 s in view

    image = with_chromium((1600, 1200), look)[0.8]
    masks = robot_pixels(image)
    assert masks["orange"].sum() > 20 and masks["blue"].sum() > 20  # the head, the tail


def test_scenario_fields_page_has_every_field():
    html = text("scenario-fields.html")
    for f in scenario_fields():
        leaf = f.path.rsplit(".", 1)[-1]
        if f.group is not None:
            assert f"<code>{f.path}</code>" in html, f.path
        else:
            assert f"<code>{leaf}</code>" in html, f.path


def test_every_public_module_has_an_api_page():
    for path in (REPO_ROOT / "cobra_drake").rglob("*.py"):
        parts = list(path.relative_to(REPO_ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        if any(p.startswith("_") for p in parts):
            continue
        module = ".".join(parts)
        page = SITE / "api" / f"{module}.html"
        assert page.exists(), module
        assert 'class="doc doc-' in page.read_text(), f"{module}: no docstrings rendered"


def test_every_notebook_is_rendered_executed():
    for source in sorted((REPO_ROOT / "notebooks").glob("*.ipynb")):
        html = text(f"notebooks/{source.stem}.html")
        assert "jp-OutputArea" in html or "output_area" in html, source.name
        nb = json.loads(source.read_text())
        # A notebook whose source draws figures shows them (images in its output cells;
        # the stylesheet names the class too, without `class="`).
        if any("plt." in "".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code"):
            assert 'class="jp-RenderedImage' in html, f"{source.name}: no figures"


def test_benchmarks_page_has_every_result():
    html = text("benchmarks.html")
    for path in sorted((REPO_ROOT / "benchmarks" / "results").glob("*.json")):
        assert f"benchmarks/results/{path.name}" in html, path.name
