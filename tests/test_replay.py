"""replay.html in a real headless Chromium: robots sit where the simulation puts them.

``mcsynth flow --replay`` writes the page; the test opens it with Selenium
(Debian's ``chromium`` and ``chromium-driver``), moves the time slider to
three steps and reads each robot's drawn position back from the SVG; the
expected cells come from an independent in-process run of the same flow
(the simulator's recorded trace).  Skips cleanly without the browser.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Iterator

import pytest

from tests.conftest import ENCODINGS, ROOT

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    if CHROMIUM is None or DRIVER is None:
        pytest.skip("chromium and chromium-driver not installed")
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium not installed")
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = str(CHROMIUM)
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}"):
        opts.add_argument(flag)
    drv = webdriver.Chrome(service=Service(str(DRIVER)), options=opts)
    try:
        yield drv
    finally:
        drv.quit()


def _flow(scenario: str, out: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mcsynth", "flow", str(scenario), "-o", str(out),
                           "--no-ros", "-q", "--executor", "inprocess", "--replay"],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)


def _simulated(scenario: Path) -> tuple[Any, Any]:
    """The run the flow records, from an in-process flow: (trace, failure or None)."""
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.robots.scenario import load_scenario

    r = run_flow(load_scenario(scenario), FlowOptions(executor="inprocess"))
    v = r.validation
    assert v is not None
    return (v.failure.trace, v.failure) if v.failure is not None else (v.example, None)


@pytest.mark.parametrize("name, passes", [("paper_fig2", True), ("flow_corridor_swap", False)])
def test_replay_shows_the_simulated_run(browser: Any, tmp_path: Path, name: str,
                                        passes: bool) -> None:
    scen = ENCODINGS / "scenarios" / f"{name}.toml"
    out = tmp_path / "design"
    res = _flow(str(scen), out)
    assert res.returncode == (0 if passes else 3), res.stderr
    page = out / "replay.html"
    html = page.read_text(encoding="utf-8")
    # self-contained: nothing fetched (the SVG namespace is a name, not a request)
    assert "src=" not in html.replace('id="replay-data"', "") and "<link" not in html
    assert "https://" not in html and html.count("http://") == html.count("http://www.w3.org/2000/svg")
    trace, failure = _simulated(scen)
    names = json.loads((out / "trace.json").read_text())["robots"]
    robots = [r["name"] for r in names]
    browser.get(page.as_uri())
    steps = browser.execute_script("return window.mcsynthReplay.steps")
    assert steps == trace.cells.shape[0]
    if failure is not None:
        # the page opens on the failing step and says what failed
        assert browser.execute_script("return window.mcsynthReplay.step()") == failure.step
        status = browser.find_element("id", "status")
        assert "fail" in status.get_attribute("class") and failure.kind in status.text
        assert browser.find_elements("css selector", "circle.blocked")
    picks = sorted({0, steps // 2, steps - 1})
    assert len(picks) == 3
    for i, k in enumerate(picks):
        if i == 1:      # through the slider, as a person would
            browser.execute_script(
                "var s=document.getElementById('slider'); s.value=arguments[0];"
                "s.dispatchEvent(new Event('input'));", k)
        else:
            browser.execute_script("window.mcsynthReplay.setStep(arguments[0])", k)
        assert browser.execute_script("return window.mcsynthReplay.step()") == k
        drawn = {r: browser.execute_script("return window.mcsynthReplay.robotCell(arguments[0])", r)
                 for r in robots}
        assert drawn == {r: int(trace.cells[k, j]) for j, r in enumerate(robots)}, k
        label = browser.find_element("id", "stepno").text
        assert label.startswith(f"step {k} ")
        rows = browser.find_elements("css selector", "#state tbody tr")
        assert [row.find_elements("tag name", "td")[1].text for row in rows] == \
            [str(int(trace.cells[k, j])) for j in range(len(robots))]
    # play advances the steps
    browser.execute_script("window.mcsynthReplay.setStep(0)")
    browser.find_element("id", "play").click()
    t0 = time.monotonic()
    while browser.execute_script("return window.mcsynthReplay.step()") == 0 and time.monotonic() - t0 < 20:
        time.sleep(0.05)
    assert browser.execute_script("return window.mcsynthReplay.step()") > 0


def test_replay_command_rewrites_the_page(tmp_path: Path) -> None:
    out = tmp_path / "design"
    res = _flow(str(ENCODINGS / "scenarios" / "paper_fig2.toml"), out)
    assert res.returncode == 0, res.stderr
    (out / "replay.html").unlink()
    r = subprocess.run([sys.executable, "-m", "mcsynth", "replay", str(out)],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert (out / "replay.html").read_text().startswith("<!DOCTYPE html>")
    (out / "trace.json").unlink()
    r = subprocess.run([sys.executable, "-m", "mcsynth", "replay", str(out)],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 1 and "trace.json" in r.stderr and "Traceback" not in r.stderr
