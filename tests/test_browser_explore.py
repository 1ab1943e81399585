"""The explorer as a person uses it: JupyterLab in headless Chromium (Debian's package),
driven by Playwright. Opens notebooks/06_explore.ipynb (on a short simulated run), runs every
cell, moves the scan slider, and checks that the plot changed.

Needs ``chromium`` on PATH (``apt-get install chromium``; ``.ci/run`` installs it). Without
it the test is skipped, except under CI, where it fails.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from thesis_lib import paths

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
NOTEBOOK = "06_explore"
STEPS = 6

pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _notebook_copy(folder: Path, trace: Path) -> Path:
    """notebooks/06_explore.ipynb with its parameters set as papermill would set them."""
    nb = json.loads((paths.NOTEBOOKS / f"{NOTEBOOK}.ipynb").read_text(encoding="utf-8"))
    cell = next(c for c in nb["cells"] if "parameters" in c["metadata"].get("tags", []))
    cell["source"] += ["\n", f"trace_path = {str(trace)!r}\n",
                       "methods = ['elfes', 'leerecce']\n", "quality_every = 2\n",
                       "watermaze = None\n"]
    out = folder / f"{NOTEBOOK}.ipynb"
    out.write_text(json.dumps(nb), encoding="utf-8")
    return out


@pytest.fixture()
def lab(tmp_path):
    from thesis_lib.robot.runs import simulate_run
    from thesis_lib.world import load_environment

    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (CI installs it in .ci/run)")
        pytest.skip("no chromium on PATH (apt-get install chromium)")
    trace = tmp_path / "run-00.jsonl"
    simulate_run(load_environment("empty"), 0, STEPS, 3, trace)
    root = tmp_path / "lab"
    root.mkdir()
    _notebook_copy(root, trace)
    port, token = _free_port(), "thesis-browser-test"
    env = {**os.environ, "THESIS_SCRATCH": str(tmp_path / "scratch"),
           "JUPYTER_CONFIG_DIR": str(tmp_path / "jupyter-config"),
           "JUPYTER_RUNTIME_DIR": str(tmp_path / "jupyter-runtime")}
    env.pop("MPLBACKEND", None)  # the notebook chooses ipympl itself
    proc = subprocess.Popen(
        [sys.executable, "-m", "jupyterlab", "--no-browser", "--allow-root",
         f"--ServerApp.port={port}", "--ServerApp.ip=127.0.0.1",
         f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root}",
         "--LabApp.expose_app_in_browser=True", "--ServerApp.port_retries=0"],
        env=env, cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                break
        except OSError:
            if proc.poll() is not None:
                pytest.fail("jupyter lab exited at start")
            time.sleep(0.5)
    else:
        proc.kill()
        pytest.fail("jupyter lab did not start")
    yield f"{url}/lab/tree/{NOTEBOOK}.ipynb?token={token}"
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()


def _wait(predicate, timeout: float, what: str, step: float = 0.5):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(step)
    raise AssertionError(f"timed out waiting for {what}")


def _settled(element, timeout: float = 30.0) -> bytes:
    """The element's screenshot once two taken a second apart agree."""
    last = element.screenshot()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        time.sleep(1.0)
        now = element.screenshot()
        if now == last:
            return now
        last = now
    return last


def test_slider_redraws_the_explorer_in_jupyterlab(lab, tmp_path):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                    args=["--no-sandbox", "--disable-gpu",
                                          "--disable-dev-shm-usage"])
        page = browser.new_page(viewport={"width": 1400, "height": 1000})

        def log(what):  # progress, for a CI log that stops somewhere
            print(f"[browser test] {what}", flush=True)
            page.screenshot(path=str(tmp_path / "last.png"))

        try:
            page.goto(lab, wait_until="domcontentloaded")
            page.wait_for_selector(".jp-Notebook", timeout=90_000)
            log("notebook open")
            # the notebook's kernel must be up and idle before "run all" (JupyterLab starts
            # it on open)
            page.wait_for_function(
                "() => { const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;"
                " const k = w && w.sessionContext && w.sessionContext.session"
                " && w.sessionContext.session.kernel;"
                " return !!k && k.status === 'idle'"
                " && !!document.querySelector('.jp-Notebook .jp-Cell'); }",
                timeout=120_000, polling=500)
            log("kernel idle")
            page.evaluate("() => window.jupyterapp.commands.execute("
                          "'notebook:run-all-cells')")
            canvas = page.wait_for_selector(".jupyter-matplotlib-canvas-div canvas",
                                            timeout=180_000)
            status = page.locator(".widget-html-content", has_text="scan 1/")
            status.first.wait_for(timeout=60_000)
            log("explorer shown")
            before = _settled(canvas)  # the first frame, fully drawn
            (tmp_path / "before.png").write_bytes(before)
            handle = page.locator(".widget-slider .noUi-handle").first
            handle.focus()
            for _ in range(STEPS - 2):
                handle.press("ArrowRight")
            log("slider moved")
            page.locator(".widget-html-content",
                         has_text=f"scan {STEPS - 1}/{STEPS}").first.wait_for(timeout=60_000)
            after = _wait(lambda: (lambda s: s if s != before else None)(canvas.screenshot()),
                          60, "the plot to change")
            (tmp_path / "after.png").write_bytes(after)
            assert after != before
        finally:
            browser.close()
