"""The main page in a real browser: start a throttled training, watch the reward chart grow,
stop, download the episodes CSV and check it against what the page says."""

from __future__ import annotations

import re
import time

from playwright.sync_api import Page, expect

from rlinf.export import EPISODE_COLUMNS


def curve_points(page: Page) -> int:
    """Most points in any trace of the return chart (plotly's decoded data, not the payload)."""
    return page.evaluate(
        """() => { const el = document.querySelector('.js-plotly-plot');
                   if (!el || !el._fullData) return 0;
                   return Math.max(0, ...el._fullData.map(t => (t.x || []).length)); }"""
    )


def test_train_stream_stop_download(server, page: Page, tmp_path):
    page.goto(server.url)
    expect(page.get_by_text("New runs")).to_be_visible()
    page.get_by_text("throttled").click()
    page.get_by_role("button", name="Start").click()
    expect(page.get_by_text(re.compile(r"running · episode \d+/1000")).first).to_be_visible()

    seen = []
    deadline = time.monotonic() + 40
    while len({p for p in seen if p > 0}) < 3 and time.monotonic() < deadline:
        seen.append(curve_points(page))
        time.sleep(0.7)
    growth = sorted({p for p in seen if p > 0})
    assert len(growth) >= 3, f"the reward chart did not update twice after first drawing: {seen}"

    for button in page.get_by_role("button", name="Stop").all():
        if button.is_enabled():
            button.click()
    expect(page.get_by_text(re.compile(r"stopped · episode \d+/1000")).first).to_be_visible()
    time.sleep(1.5)
    shown = re.findall(r"(?:stopped|done) · episode (\d+)/1000", page.content())
    assert len(shown) == 2, shown  # Q-learning and soft Q, the page's default pair
    done = sum(int(n) for n in shown)

    with page.expect_download() as info:
        page.get_by_role("button", name="Download episodes CSV").click()
    path = tmp_path / "episodes.csv"
    info.value.save_as(path)
    lines = path.read_text().splitlines()
    assert lines[0].split(",")[: len(EPISODE_COLUMNS)] == list(EPISODE_COLUMNS)
    assert len(lines) - 1 == 5 * done  # 5 seeds per run (the page's default)
