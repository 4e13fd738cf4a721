"""A cap set to something that is not a number (RLINF_MAX_RUNS=lots) does not kill the server:
its pages show a SettingError and the server's log has the one line naming the variable."""

from __future__ import annotations

import time

from playwright.sync_api import Page, expect

from harness.server import Server


def test_a_bad_cap_leaves_the_server_up_and_every_page_says_so(tmp_path, page: Page) -> None:
    server = Server(tmp_path / "runs.sqlite", env={"RLINF_MAX_RUNS": "lots"}).start()
    try:
        for path in ("/", "/beta_sweep", "/library"):
            page.goto(server.url + path)
            expect(page.get_by_text("misconfigured (SettingError)")).to_be_visible()
        time.sleep(1.0)
        assert server.proc.poll() is None
        log = server.log.read_text()
        assert "RLINF_MAX_RUNS must be a whole number >= 1, got 'lots'" in log
        assert "Traceback" not in log
    finally:
        server.stop()
