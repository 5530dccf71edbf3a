"""fleet report: the HTML page opened in a real headless Chromium: every picture loads, no console errors."""
from __future__ import annotations

import os

import pytest

from clutch_sim_ros.fleet.report import write_fleet_report

from .cdp import Browser, chromium_binary

NO_BROWSER = ("chromium is not installed: scripts/test.sh installs the Debian package with apt-get, which needs "
              "root and the Debian archive")


@pytest.fixture
def browser():
    binary = chromium_binary()
    if binary is None:
        pytest.skip(NO_BROWSER)
    b = Browser(binary)
    yield b
    b.close()


def test_report_files(fleet_results, tmp_path):
    files = write_fleet_report(fleet_results, str(tmp_path))
    html = (tmp_path / "index.html").read_text()
    assert "drift_leakage.png" in html and "effects.png" in html and "nrmse.png" in html
    assert all(os.path.getsize(f) > 0 for f in files)
    pages = [f for f in files if f.endswith(".html") and "/sets/" in f]
    assert pages and all(f'sets/{os.path.basename(p)}' in html for p in pages)


def test_report_in_chromium(fleet_results, tmp_path, browser):
    write_fleet_report(fleet_results, str(tmp_path / "report"))
    browser.load(f"file://{tmp_path / 'report' / 'index.html'}")
    images = browser.images()
    assert len(images) >= 3
    assert [i for i in images if not (i["complete"] and i["width"] > 0)] == []
    assert browser.console_errors() == []
    shot = tmp_path / "report.png"
    browser.screenshot(str(shot))
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 10_000


def test_broken_picture_is_caught(tmp_path, browser):
    (tmp_path / "page.html").write_text('<!doctype html><html><body><img src="missing.png"></body></html>')
    browser.load(f"file://{tmp_path / 'page.html'}")
    (img,) = browser.images()
    assert img["width"] == 0
