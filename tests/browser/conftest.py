"""A real server and a real browser: `streamlit run app.py` on a free loopback port, driven by
Playwright's Python package in Debian's chromium (never a downloaded browser)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, sync_playwright

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
]

PLOTS = """[...document.querySelectorAll('.js-plotly-plot'),
    ...[...document.querySelectorAll('iframe')].flatMap(f => {
        try { return [...f.contentDocument.querySelectorAll('.js-plotly-plot')]; } catch (e) { return []; } })]"""
"""A JS expression: every plotly chart of the page, the live ones in same-origin component frames too."""


CURVES = """(() => { const f = document.querySelector('.st-key-curves iframe');
    const d = f && f.contentDocument; return d ? [...d.querySelectorAll('.uplot')].map(el => el._uplot) : []; })()"""
"""A JS expression: the live view's canvas charts (uPlot instances: return, length, entropy)."""


def curves_js(body: str) -> str:
    """A page function whose ``body`` sees ``curves`` (:data:`CURVES`)."""
    return "() => { const curves = " + CURVES + "; " + body + " }"


def live(page):
    """The live view's frame (ui.live_feed): its run lines ("running · episode n/N") and curves."""
    return page.frame_locator(".st-key-curves iframe")


def plots_js(body: str) -> str:
    """A page function whose ``body`` sees ``plots`` (:data:`PLOTS`)."""
    return "() => { const plots = " + PLOTS + "; " + body + " }"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """One `streamlit run app.py` process; restartable on the same port and run store."""

    def __init__(self, db: Path, env: dict | None = None, *, as_user: bool = False) -> None:
        self.db = db
        self.as_user = as_user
        """Start it exactly as a user does: the project's .streamlit/config.toml in force,
        nothing overridden but the port (and headless)."""
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.extra_env = env or {}
        self.proc: subprocess.Popen | None = None
        self.log = db.with_suffix(".log")

    def start(self, timeout: float = 60.0) -> Server:
        env = {**os.environ, "RLINF_DB": str(self.db), **self.extra_env}
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "streamlit",
                "run",
                str(ROOT / "app.py"),
                "--server.headless",
                "true",
                "--server.port",
                str(self.port),
                *([] if self.as_user else ["--server.address", "127.0.0.1", "--browser.gatherUsageStats", "false"]),
            ],
            cwd=ROOT,
            env=env,
            stdout=self.log.open("ab"),
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"{self.url}/_stcore/health", timeout=2) as r:
                    if r.status == 200:
                        return self
            except OSError:
                time.sleep(0.2)
            if self.proc.poll() is not None:
                raise RuntimeError(f"streamlit exited: {self.log.read_text()[-2000:]}")
        raise TimeoutError("streamlit did not become healthy")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture()
def server(tmp_path) -> Iterator[Server]:
    srv = Server(tmp_path / "runs.sqlite").start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def shared_server(tmp_path_factory) -> Iterator[Server]:
    """One server for a whole test module (pages that only need to be looked at)."""
    srv = Server(tmp_path_factory.mktemp("server") / "runs.sqlite").start()
    yield srv
    srv.stop()


@pytest.fixture(scope="session")
def browser() -> Iterator[Browser]:
    assert Path(CHROMIUM).exists(), "Debian's chromium is required: apt-get install -y chromium"
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture()
def page(browser: Browser) -> Iterator[Page]:
    context = browser.new_context(viewport={"width": 1400, "height": 1800}, accept_downloads=True)
    pg = context.new_page()
    pg.set_default_timeout(30_000)
    yield pg
    context.close()
