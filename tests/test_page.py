"""The live page and the HTML replay in a real browser: headless Chromium (Debian's) driven by
Playwright. Skipped, with the reason shown (pytest -rs), where either is missing; .ci/run
installs both. ``AGVFLEET_SCREENSHOT=path`` also keeps the page's screenshot there."""

from __future__ import annotations

import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

CHROMIUM = os.environ.get("AGVFLEET_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
LOCAL = ("http://127.0.0.1", "ws://127.0.0.1", "data:", "blob:", "file:", "about:")


def _missing(module: str) -> bool:
    """True when ``module`` cannot be imported (found without importing it)."""
    try:
        return importlib.util.find_spec(module) is None
    except ImportError:  # its parent package is missing
        return True


def _why_not() -> str | None:
    if _missing("playwright.sync_api"):
        return "no browser test: playwright is not installed (pip install -e '.[test]'; .ci/run installs it)"
    if not os.access(CHROMIUM, os.X_OK):
        return f"no browser test: no Chromium at {CHROMIUM} (apt-get install chromium; .ci/run installs it as root)"
    if _missing("solara"):
        return "no browser test: Solara is not installed (pip install -e '.[viz]')"
    return None


pytestmark = pytest.mark.skipif(_why_not() is not None, reason=_why_not() or "")


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """``agvfleet serve grid-small`` on a free port; yields its address."""
    port = _free_port()
    log = tmp_path_factory.mktemp("serve") / "serve.log"
    with open(log, "wb") as handle:
        proc = subprocess.Popen([sys.executable, "-m", "agvfleet.cli", "serve", "grid-small", "--port", str(port)],
                                stdout=handle, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            assert proc.poll() is None, log.read_text()
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1):
                    break
            except OSError:
                time.sleep(0.3)
        else:
            pytest.fail(f"agvfleet serve did not listen on {port}: {log.read_text()}")
        assert f"http://127.0.0.1:{port}/" in log.read_text()
        yield f"http://127.0.0.1:{port}/"
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=15)


def _clock(page) -> float:
    return float(page.locator(".agvfleet-clock").get_attribute("data-time-s"))


def _wait_clock(page, above: float, timeout_ms: float = 60000) -> float:
    page.wait_for_function(f"() => {{ const c = document.querySelector('.agvfleet-clock'); "
                           f"return c && parseFloat(c.dataset.timeS) > {above} + 1e-6; }}", timeout=timeout_ms)
    return _clock(page)


def test_the_live_page_steps_and_plays_offline_with_a_marker_per_agv(browser, server, tmp_path):
    page = browser.new_page(viewport={"width": 1500, "height": 1100})
    outside: list[str] = []
    page.on("request", lambda r: None if r.url.startswith(LOCAL) else outside.append(r.url))
    page.goto(server)
    page.wait_for_selector("svg.fleet", timeout=90000)
    assert page.locator("svg.fleet .agv").count() == 8  # grid-small's fleet
    start = _clock(page)
    step = page.get_by_role("button", name="Step")
    now = start
    for _ in range(3):
        step.click()
        now = _wait_clock(page, now)
    assert now == pytest.approx(start + 3 * 5.0)  # three steps of 5 simulated seconds
    page.get_by_role("button", name="▶").click()
    playing = _wait_clock(page, now + 10.0)
    page.get_by_role("button", name="❚❚").click()
    assert playing >= now + 10.0
    assert page.locator("svg.fleet .agv").count() == 8
    assert "tasks done" in page.locator(".agvfleet-counters").inner_text()
    shot = tmp_path / "page.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 10000
    if os.environ.get("AGVFLEET_SCREENSHOT"):
        shutil.copyfile(shot, os.environ["AGVFLEET_SCREENSHOT"])
    assert outside == []  # every script, style and font came from the installed packages
    page.close()


def test_the_html_replay_plays_in_the_browser(browser, tmp_path):
    from agvfleet.model import run_scenario
    from agvfleet.replay import replay
    from agvfleet.scenario import load_builtin

    result = run_scenario(load_builtin("paper-fig"), tmp_path / "run", seed=1, figures=False)
    path, frames = replay(tmp_path / "run", tmp_path / "replay.html", speed=5.0)
    page = browser.new_page()
    outside: list[str] = []
    page.on("request", lambda r: None if r.url.startswith(LOCAL) else outside.append(r.url))
    page.goto(Path(path).as_uri())
    assert page.locator("#fleet .agv").count() == len(result.summary["agvs"])
    page.wait_for_function("() => parseFloat(document.getElementById('clock').textContent) > 1.0", timeout=30000)
    assert f"of {frames}" in page.locator("#frameno").inner_text()
    assert outside == []
    page.close()
