"""REPORT.html in a real browser: headless Chromium (Debian's chromium and chromium-driver).

The page is written from the committed results, opened from the file system at 1280 and at
1920 CSS pixels wide, and measured: no table wider than its container, no identifier broken
across lines, every image decoded, no console error, and at 1280 px the text of every figure at
least 9 CSS pixels high (the smallest font of the figure's style, in pixels at the PNG's own
dpi, scaled by the rendered width over the PNG's width). Full-page screenshots, in tiles of
at most 6000 px, are saved under ``SERVO_SCREENSHOTS`` (a folder; a temporary one if unset) and
their paths printed. Skipped where Chromium is not installed; ``.ci/run`` installs it.
"""

from __future__ import annotations

import base64
import io
import os
import shutil
from pathlib import Path

import pytest

from servo_cli.defaults import shipped_experiments, spec_files
from servo_cli.record.outputs import STYLE
from servo_cli.record.sweep_plots import SWEEP_STYLE
from servo_cli.report.html import report_html
from servo_cli.spec.loading import load

ROOT = shipped_experiments().parent
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
MIN_TEXT_PX = 9.0
"""The smallest text height a figure may show at 1280 px (issue 30), CSS pixels."""
TILE = 6000
"""Height of one screenshot tile, px (Chromium captures at most 16384 px at once)."""

MEASURE = """
const out = {innerWidth: window.innerWidth, tables: [], broken: [], images: []};
const root = document.documentElement;
out.page = [root.scrollWidth, root.clientWidth];
for (const t of document.querySelectorAll('table')) {
  const box = t.parentElement.clientWidth;
  out.tables.push([t.id || t.className || t.rows[0].textContent.slice(0, 40),
                   t.scrollWidth, t.clientWidth, t.getBoundingClientRect().width, box]);
}
for (const c of document.querySelectorAll('code')) {
  const text = c.textContent;
  if (/\\s/.test(text)) continue;  // an expression with spaces may wrap at them
  const lines = new Set(Array.from(c.getClientRects()).map(r => Math.round(r.top)));
  if (lines.size > 1) out.broken.push(text);
}
for (const i of document.images) {
  out.images.push([i.alt, i.complete, i.naturalWidth, i.getBoundingClientRect().width,
                   i.getAttribute('src')]);
}
return out;
"""


def _smallest_font_px(png: bytes) -> float:
    """The smallest text of a figure at its own size, px: the smallest font size of the style
    it was drawn with (told apart by the PNG's dpi) in points, times dpi / 72."""
    from PIL import Image

    dpi = round(Image.open(io.BytesIO(png)).info["dpi"][0])
    styles = {int(STYLE["figure.dpi"]): STYLE, int(SWEEP_STYLE["figure.dpi"]): SWEEP_STYLE}
    style = styles[dpi]  # KeyError: a figure drawn at a dpi of neither style
    sizes = [float(v) for k, v in style.items() if "size" in str(k) and "figsize" not in str(k)]
    return min(sizes) * dpi / 72


def _open(tmp_path: Path, width: int):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    flags = [
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-sync",
        "--disable-component-update",
        "--hide-scrollbars",
        f"--user-data-dir={tmp_path / f'profile-{width}'}",
        f"--window-size={width},1000",
    ]
    for flag in flags:
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    driver.execute_cdp_cmd(
        "Emulation.setDeviceMetricsOverride",
        {"width": width, "height": 1000, "deviceScaleFactor": 1, "mobile": False},
    )
    return driver


def _screenshots(driver, width: int, folder: Path) -> list[Path]:
    height = driver.execute_script("return document.documentElement.scrollHeight;")
    paths = []
    for n, top in enumerate(range(0, height, TILE)):
        clip = {"x": 0, "y": top, "width": width, "height": min(TILE, height - top), "scale": 1}
        shot = driver.execute_cdp_cmd(
            "Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True, "clip": clip}
        )
        path = folder / f"report-{width}-{n}.png"
        path.write_bytes(base64.b64decode(shot["data"]))
        paths.append(path)
    return paths


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> Path:
    specs = [load(p) for p in spec_files(ROOT / "experiments")]
    folder = tmp_path_factory.mktemp("report")
    path = folder / "REPORT.html"
    path.write_text(report_html(ROOT / "results", specs, page_dir=folder))
    return path


@pytest.mark.skipif(not (CHROMIUM and DRIVER), reason="no chromium / chromedriver installed")
@pytest.mark.parametrize("width", [1280, 1920])
def test_the_report_reads_in_headless_chromium(page, width, tmp_path):
    folder = Path(os.environ.get("SERVO_SCREENSHOTS") or tmp_path)
    folder.mkdir(parents=True, exist_ok=True)
    driver = _open(tmp_path, width)
    try:
        driver.get(page.as_uri())
        shots = _screenshots(driver, width, folder)  # as a reader first sees it: reasons folded
        folded = driver.execute_script(MEASURE)
        driver.execute_script("document.querySelectorAll('details').forEach(d => d.open = true);")
        seen = driver.execute_script(MEASURE)  # every reason open
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    finally:
        driver.quit()
    print(f"\n{width} px: screenshots", *shots, sep="\n  ")
    assert seen["innerWidth"] == width
    assert not errors, errors
    for state, measured in (("folded", folded), ("open", seen)):
        page_width = measured["page"]
        assert page_width[0] <= page_width[1], f"{state}: the page scrolls sideways: {page_width}"
        wide = [t for t in measured["tables"] if t[1] > t[2] or t[3] > t[4] + 0.5]
        assert not wide, f"{state}: tables wider than their container at {width} px: {wide}"
        broken = measured["broken"]
        assert not broken, f"{state}: identifiers broken across lines at {width} px: {broken}"
    assert len(seen["tables"]) > 10 and len(seen["broken"]) == 0
    assert len(seen["images"]) > 30
    broken = [alt for alt, complete, natural, _, _ in seen["images"] if not (complete and natural)]
    assert not broken, broken
    if width != 1280:
        return
    small, heights = [], []
    for alt, _, natural, rendered, src in seen["images"]:
        png = base64.b64decode(src.split(",", 1)[1])
        text_px = _smallest_font_px(png) * rendered / natural
        heights.append(text_px)
        if text_px < MIN_TEXT_PX:
            small.append(f"{alt}: {text_px:.2f} px ({rendered:.0f} of {natural} px)")
    print(f"smallest figure text at 1280 px: {min(heights):.2f} px over {len(heights)} figures")
    assert not small, f"figure text under {MIN_TEXT_PX} px at 1280 px: {small}"


def test_every_link_to_a_figure_opens_its_png(page):
    """Each figure is a link to its PNG at full size (relative to the page: it opens offline)."""
    import re

    text = page.read_text()
    hrefs = set(re.findall(r'<a href="([^"#][^"]*\.png)">', text))
    assert len(hrefs) > 30
    missing = [h for h in sorted(hrefs) if not (page.parent / h).is_file()]
    assert not missing, missing
