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
from conftest import REPO_ROOT
from test_browser import needs_chromium, robot_pixels, screenshot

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


@needs_chromium
def test_front_page_renders(tmp_path):
    html = text("index.html")
    assert "make demo" in html and "make test" in html
    image = screenshot(SITE / "index.html", tmp_path / "front.png", 2000, "1200,900")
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
    page = SITE / "tumbling.html"
    early = screenshot(page, tmp_path / "early.png", 1000, "1400,1600")
    late = screenshot(page, tmp_path / "late.png", 6000, "1400,1600")
    # The text column around the recording is static (the side navigation may scroll):
    # what changes there is the animation playing.
    width = early.shape[1]
    column = slice(width // 4, 3 * width // 4)
    changed = np.abs(early[:, column] - late[:, column]).max(axis=2) > 0.05
    assert changed.sum() > 100, "the embedded recording does not play"


@needs_chromium
def test_embedded_recording_draws_the_robot(tmp_path):
    page = SITE / "recordings" / "paper_tumble.html"
    image = screenshot(page, tmp_path / "recording.png", 800, "1600,1200")  # 10 s in view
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
