"""The workspace report opened in headless Chromium (Debian's ``chromium`` + ``chromium-driver``,
driven by Selenium): every image loads, the timeline has one entry per stored event, a click on a
link point shows its images, a timeline entry marks its place on the map, no console errors.

A screenshot of each page is kept as a test artefact in ``out/test-artifacts/report/`` (override
with ``MAPMGR_TEST_ARTIFACTS``): ``small.png`` (fast suite); ``campus.png``, ``corridor.png`` and
``aces.png`` (slow: the sample logs replayed, and a CARMEN log of ../shared/data replayed with
manual commands), each with a ``*_linkpoint.png`` of the open link-point panel.
"""
from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest

from exporters.report import write_report
from mapmgr.config import load_config
from mapmgr.replay import ReplayOptions, replay
from mapmgr.store import Workspace
from tests.support.paths import REPO

ARTIFACTS = Path(os.environ.get("MAPMGR_TEST_ARTIFACTS", REPO / "out" / "test-artifacts")) / "report"
ACES_COMMANDS = "log_time_s,action\n300.0,set_linkpoint_candidate\n600.0,set_linkpoint\n"

# every <img> and SVG <image> of the page, loaded again by the browser: how many failed
IMAGES_FAILED_JS = """
const done = arguments[arguments.length - 1];
const srcs = [...document.querySelectorAll('img')].map(i => i.src)
  .concat([...document.querySelectorAll('image')].map(i => i.getAttribute('href')));
Promise.all(srcs.map(s => new Promise(ok => { const im = new Image(); im.onload = () => ok(im.naturalWidth > 0);
  im.onerror = () => ok(false); im.src = s; }))).then(r => done([r.length, r.filter(x => !x).length]));
"""

# the wheel zooms the world drawing (its viewBox shrinks); hovering a link point shows its values
ZOOM_AND_HOVER_JS = """
const svg = document.getElementById('world-svg'), before = svg.getAttribute('viewBox').split(' ').map(Number);
const r = svg.getBoundingClientRect();
svg.dispatchEvent(new WheelEvent('wheel', {deltaY: -100, clientX: r.x + r.width / 2, clientY: r.y + r.height / 2,
                                           bubbles: true, cancelable: true}));
const after = svg.getAttribute('viewBox').split(' ').map(Number);
const lp = svg.querySelector('circle.lp');
lp.dispatchEvent(new MouseEvent('mouseover', {bubbles: true}));
const tip = document.getElementById('tip');
return [after[2] < before[2], tip.style.display === 'block' && tip.textContent.startsWith('link point L')];
"""


def _browser():
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if chromium is None or driver is None:
        pytest.skip("Debian's chromium and chromium-driver are not installed (bash bootstrap.sh test installs them)")
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed (the test extras)")
    from selenium.webdriver.chrome.service import Service
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,1000"):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(driver), options=opts)


@pytest.fixture(scope="module")
def browser():
    d = _browser()
    yield d
    d.quit()


def _errors(browser) -> list[str]:
    return [e["message"] for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]


def check_page(browser, page: Path, workspace: Path, name: str) -> None:
    """Everything the issue asks of a report, checked in the browser; screenshots kept."""
    with Workspace.open(workspace, writable=False) as ws:
        n_events = len(ws.events())
        lps = [(lp.lp_id, len(ws.images("link_point", lp.lp_id))) for lp in ws.link_points()]
    browser.get(page.resolve().as_uri())
    browser.set_script_timeout(30)
    n_images, failed = browser.execute_async_script(IMAGES_FAILED_JS)
    assert n_images > 0 and failed == 0
    assert len(browser.find_elements("css selector", "ol.timeline li.event")) == n_events
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    browser.save_screenshot(str(ARTIFACTS / f"{name}.png"))
    assert lps, "the workspace has no link point to click"
    lp_id, n_stored = lps[0]
    panel = browser.find_element("id", "lp-panel")
    assert not panel.is_displayed()
    browser.find_element("css selector", f'#world-svg circle.lp[data-lp="{lp_id}"]').click()
    detail = browser.find_element("id", f"lp-{lp_id}")
    assert panel.is_displayed() and detail.is_displayed()
    shown = [i for i in detail.find_elements("tag name", "img") if i.is_displayed()]
    assert len(shown) >= n_stored
    assert all(browser.execute_script("return arguments[0].complete && arguments[0].naturalWidth > 0", i) for i in shown)
    browser.save_screenshot(str(ARTIFACTS / f"{name}_linkpoint.png"))
    browser.find_element("id", "lp-close").click()
    assert browser.execute_script(ZOOM_AND_HOVER_JS) == [True, True]
    link = browser.find_elements("css selector", "li.event a.where")[-1]
    browser.execute_script("arguments[0].scrollIntoView({block: 'center'})", link)
    time.sleep(0.2)
    link.click()
    m = link.find_element("xpath", "..").get_attribute("data-map")
    assert browser.find_element("css selector", f"#map-svg-{m} circle.here").value_of_css_property("display") != "none"
    assert _errors(browser) == []


def test_the_small_workspace_report_in_chromium(browser, replayed_small, small_log, tmp_path):
    page = tmp_path / "small.html"
    write_report(replayed_small, page, logs=[small_log], truth_path=small_log.with_name("small.truth.json"))
    check_page(browser, page, replayed_small, "small")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["campus", "corridor"])
def test_the_sample_log_reports_in_chromium(browser, sample_logs, tmp_path, name):
    log = sample_logs / f"{name}.mcap"
    replay([log], tmp_path / "ws")
    page = tmp_path / f"{name}.html"
    r = write_report(tmp_path / "ws", page, logs=[log], truth_path=sample_logs / f"{name}.truth.json")
    assert r.size_bytes < 5_000_000
    assert r.confirmations == r.confirmations_with_images  # every recognition drawn with its matches
    if name == "campus":  # the loop closure: its candidate's cloud and the one seen then, registered
        assert r.confirmations >= 1 and "registered onto it" in page.read_text(encoding="utf-8")
    check_page(browser, page, tmp_path / "ws", name)


@pytest.mark.slow
def test_a_real_carmen_log_report_in_chromium(browser, shared_data, tmp_path):
    """ACES (a real CARMEN log, no camera) replayed with manual commands: two maps, one link point."""
    cmds, cfg = tmp_path / "cmds.csv", tmp_path / "cfg.yaml"
    cmds.write_text(ACES_COMMANDS)
    cfg.write_text("record_imgs_and_pc: false\n")
    log = shared_data / "carmen" / "aces-corrected.log.gz"
    replay([log], tmp_path / "ws", config=load_config(cfg), options=ReplayOptions(mode="manual", commands_file=cmds))
    page = tmp_path / "aces.html"
    r = write_report(tmp_path / "ws", page)
    assert r.maps == 2 and r.link_points == 1
    check_page(browser, page, tmp_path / "ws", "aces")
