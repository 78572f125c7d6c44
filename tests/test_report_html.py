"""REPORT.html in a real browser: headless Chromium (Debian's chromium and chromium-driver).

The page is written from the committed results, opened from the file system, and must load
with no console error and every image decoded; a full-page screenshot is saved (set
``SERVO_SCREENSHOT`` to keep it somewhere). Skipped where Chromium is not installed;
``.ci/run`` installs it.
"""

import base64
import os
import shutil
from pathlib import Path

import pytest

from servo_cli.defaults import shipped_experiments, spec_files
from servo_cli.record.comparison import STATUSES
from servo_cli.report.html import report_html
from servo_cli.report.tally import groups
from servo_cli.spec.loading import load

ROOT = shipped_experiments().parent
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")


def test_the_page_counts_each_paper_and_keeps_the_cross_paper_rows_apart():
    specs = [load(p) for p in spec_files(ROOT / "experiments")]
    page = report_html(ROOT / "results", specs)
    assert "<h2>Paper A:" in page and "<h2>Paper B:" in page
    assert "cross-paper experiments" in page and 'id="exp10"' in page
    assert "http://" not in page and "https://" not in page and "<script" not in page
    assert "object at 0x" not in page and "&lt;built-in" not in page  # no Python repr leaks
    # the tally counts each paper's distinct values (servo_cli.report.tally), cells in status order
    for g in groups(ROOT / "results", specs):
        cells = "".join(f'<td class="num">{g.counts[s]}</td>' for s in STATUSES)
        cells += f'<td class="num">{len(g.values)}</td><td class="num">{g.readings}</td>'
        cells += f'<td class="num">{len(g.derived)}</td><td class="num">{len(g.checks)}</td>'
        assert f"<tr><td>{g.key}</td>{cells}</tr>" in page, g.key
    figures = sum(len(s.plots) for s in specs)
    assert page.count('src="data:image/png;base64,') >= figures  # the sweeps' plots come on top


@pytest.mark.skipif(not (CHROMIUM and DRIVER), reason="no chromium / chromedriver installed")
def test_the_report_loads_in_headless_chromium_with_every_image(tmp_path):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    specs = [load(p) for p in spec_files(ROOT / "experiments")]
    page = tmp_path / "REPORT.html"
    page.write_text(report_html(ROOT / "results", specs))
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 "--no-first-run", "--disable-background-networking", "--disable-sync",
                 "--disable-component-update", f"--user-data-dir={tmp_path / 'profile'}",
                 "--window-size=1500,1000"):  # fmt: skip
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    try:
        driver.get(page.as_uri())
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth]);"
        )
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        height = driver.execute_script("return document.documentElement.scrollHeight;")
        shot = driver.execute_cdp_cmd("Page.captureScreenshot", {
            "format": "png", "captureBeyondViewport": True,
            "clip": {"x": 0, "y": 0, "width": 1500, "height": min(height, 16000), "scale": 1},
        })  # fmt: skip
    finally:
        driver.quit()
    assert not errors, errors
    assert len(images) > 20
    broken = [alt for alt, complete, width in images if not (complete and width > 0)]
    assert not broken, broken
    png = base64.b64decode(shot["data"])
    assert png.startswith(b"\x89PNG")
    (tmp_path / "report.png").write_bytes(png)
    keep = os.environ.get("SERVO_SCREENSHOT")
    if keep:
        Path(keep).write_bytes(png)
