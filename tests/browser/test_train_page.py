"""The Train page in a real browser: what it shows must be what happened.

Default settings stream visibly; a tweak of β alone changes β alone in the exported CSV; a typed
value out of range is refused in one line; run controls fit one row on a phone. (The pictures'
readability is measured in test_pictures_readable.py.)
"""

from __future__ import annotations

import csv
import re
import time

import pyarrow.parquet as pq
from playwright.sync_api import Page, expect

from harness.browser import curves_js, live, plots_js, settled
from rlinf.store.export import EPISODE_COLUMNS

expect.set_options(timeout=20_000)  # a loaded 2-core machine redraws slowly


def curve_points(page: Page) -> int:
    """Points drawn on the return chart (the canvas chart's data, not the payload)."""
    return page.evaluate(curves_js("return curves.length ? curves[0].data[0].length : 0;"))


def button(page: Page, key_prefix: str):
    """Streamlit buttons by key (the run controls are icons, named by their tooltips)."""
    return page.locator(f"[class*='st-key-{key_prefix}'] button").filter(visible=True)


def enabled_stops(page: Page) -> list:
    return [b for b in button(page, "stop-").all() if b.is_visible() and b.is_enabled()]


def stop_all(page: Page) -> None:
    """Press every enabled Stop, waiting after each click until the page shows one fewer."""
    for _ in range(10):
        enabled = enabled_stops(page)
        if not enabled:
            return
        enabled[0].click()
        deadline = time.monotonic() + 20
        while len(enabled_stops(page)) >= len(enabled):
            assert time.monotonic() < deadline, "a pressed Stop stayed enabled"
            page.wait_for_timeout(100)


def field(page: Page, label: str, value: str) -> None:
    box = page.get_by_label(label, exact=True)
    box.fill(value)
    box.press("Enter")
    expect(box).to_have_value(value)
    settled(page)


def episode_shown(page: Page) -> int:
    """The episode the (first) live line shows."""
    found = re.search(r"episode (\d+)/", live(page).locator("#runs").inner_text())
    return int(found.group(1)) if found else 0


def wait_for_episode(page: Page, episode: int, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while episode_shown(page) < episode:
        assert time.monotonic() < deadline, f"the run did not reach episode {episode}"
        page.wait_for_timeout(100)


def no_exception(page: Page) -> None:
    assert page.locator("[data-testid='stException']").count() == 0


def download(page: Page, tmp_path, name: str = "Download episodes CSV") -> list[dict]:
    try:
        page.get_by_role("button", name=name).wait_for(timeout=15_000)
    except Exception:
        page.screenshot(path="/tmp/shots/fail.png", full_page=True)
        raise
    # A download built on click (data=callable) is fetched by the button's file id; a click that
    # lands while a page rerun replaces the button (e.g. the one that ends polling after the
    # last run stops) asks for the old id and gets nothing, as a user's click would. So a
    # second click, once, after the rerun: a download that never comes still fails.
    for attempt in (1, 2):
        try:
            with page.expect_download(timeout=15_000) as info:
                page.get_by_role("button", name=name).click()
            break
        except Exception:
            if attempt == 2:
                raise
            settled(page)
    path = tmp_path / "episodes.csv"
    info.value.save_as(path)
    ids = [i for i in re.findall(r"[?&]run=([^&]+)", page.url)]
    expected = ids[0] if len(ids) == 1 else f"{ids[0]}-and-{len(ids) - 1}-more"
    assert info.value.suggested_filename == f"{expected}-episodes.csv"  # named after the runs
    with path.open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[: len(EPISODE_COLUMNS)] == list(EPISODE_COLUMNS)
    return rows


def test_default_runs_stream_visibly_then_stop_and_download(server, page: Page, tmp_path):
    page.set_viewport_size({"width": 1400, "height": 1000})
    page.goto(server.url)
    start = page.get_by_role("button", name=re.compile("Start"))
    expect(start).to_be_visible()
    box = start.bounding_box()
    assert box["y"] + box["height"] <= 1000, box  # Start is in view without scrolling
    start.click()
    expect(live(page).get_by_text(re.compile(r"running · episode \d+/1000")).first).to_be_visible()

    seen = []
    deadline = time.monotonic() + 40
    while len({p for p in seen if p > 0}) < 3 and time.monotonic() < deadline:
        seen.append(curve_points(page))
        time.sleep(0.7)
    growth = sorted({p for p in seen if p > 0})
    assert len(growth) >= 3, f"the reward chart did not update twice after first drawing: {seen}"
    assert live(page).get_by_text(re.compile(r"running · episode \d+/1000")).count() >= 1  # still streaming

    stop_all(page)
    expect(live(page).get_by_text(re.compile(r"(stopped|done) · episode \d+/1000"))).to_have_count(2)
    rows = download(page, tmp_path)
    shown = lambda: re.findall(r"(?:stopped|done) · episode (\d+)/1000", live(page).locator("#runs").inner_text())
    deadline = time.monotonic() + 20  # the lines show the stored runs' last episodes within a refresh or two
    while len(rows) != 5 * sum(int(n) for n in shown()) and time.monotonic() < deadline:
        page.wait_for_timeout(100)
    assert len(rows) == 5 * sum(int(n) for n in shown())  # 5 seeds per run (the page's default)
    with page.expect_download() as info:  # the same rows as Parquet
        page.get_by_role("button", name="Download episodes Parquet").click()
    info.value.save_as(tmp_path / "episodes.parquet")
    table = pq.read_table(tmp_path / "episodes.parquet")
    assert table.column_names == list(EPISODE_COLUMNS) and table.num_rows == len(rows)
    assert table.column("return").to_pylist() == [float(r["return"]) for r in rows]
    no_exception(page)


def test_a_beta_tweak_changes_beta_alone_in_the_exported_csv(server, page: Page, tmp_path):
    page.goto(server.url)
    page.get_by_role("button", name="Remove Q-learning").click()  # soft Q alone
    field(page, "Seeds", "1")
    field(page, "Episodes", "100000")
    page.get_by_role("button", name=re.compile("Start")).click()
    expect(live(page).get_by_text(re.compile(r"running · episode \d+/100000"))).to_have_count(1)
    page.get_by_text("Tweak a running run").click()
    wait_for_episode(page, 100)  # ε has decayed from 0.9 by now
    field(page, "β", "10")
    page.get_by_role("button", name="Apply to the running run").click()
    expect(page.get_by_text(re.compile(r"Applied β → 10"))).to_be_visible()
    expect(page.get_by_text(re.compile(r"Soft Q-learning β 1→10")).first).to_be_visible()
    wait_for_episode(page, episode_shown(page) + 100)  # episodes trained at β = 10
    stop_all(page)
    expect(live(page).get_by_text(re.compile(r"stopped · episode \d+/100000"))).to_be_visible()

    rows = download(page, tmp_path)
    episode = [int(r["episode"]) for r in rows]
    beta = [float(r["beta"]) for r in rows]
    changed = [e for e, b, b_next in zip(episode, beta, beta[1:]) if b != b_next]
    assert len(changed) == 1 and beta[0] == 1.0 and beta[-1] == 10.0, changed
    for r in rows:  # ε followed its schedule throughout and α never moved
        assert float(r["epsilon"]) == max(0.9 - int(r["episode"]) * 0.001, 0.1)
        assert float(r["alpha"]) == 0.8
    no_exception(page)


def test_values_out_of_range_are_refused_in_one_line(server, page: Page):
    page.goto(server.url)
    field(page, "β for soft Q", "1e6")
    page.get_by_role("button", name=re.compile("Start")).click()
    expect(page.get_by_text("β must be in [0.001, 10000], got 1e+06")).to_be_visible()
    field(page, "β for soft Q", "1")
    field(page, "Seeds", "1001")
    expect(page.get_by_label("Seeds", exact=True)).to_have_value("1001")  # what was typed stays
    page.get_by_role("button", name=re.compile("Start")).click()
    expect(page.get_by_text("seeds must be a whole number in 1..1,000, got '1001'")).to_be_visible()
    expect(page.get_by_text("No runs yet")).to_be_visible()
    no_exception(page)


READABLE_CELLS = plots_js(
    """const cells = plots
         .filter(el => el._fullLayout && el._fullLayout.yaxis.autorange === false
                       && el._fullLayout.yaxis.range[0] > el._fullLayout.yaxis.range[1])
         .map(el => el._fullLayout.xaxis._length
                    / (el._fullLayout.xaxis.range[1] - el._fullLayout.xaxis.range[0]));
       return cells;"""
)
"""Pixels per cell of every grid picture on the page."""
AT_LEAST_45 = "Math.min(...cells) >= 45;"


def test_pictures_have_readable_cells_in_every_mode(server, page: Page, tmp_path):
    page.set_viewport_size({"width": 1400, "height": 1000})
    page.goto(server.url)
    page.get_by_role("slider").press("End")  # speed: max
    page.get_by_role("button", name=re.compile("Run Fig. 3.4")).click()
    expect(live(page).get_by_text(re.compile(r"done · episode 1000/1000"))).to_have_count(2, timeout=60_000)
    for mode in ("V(s) and π(a|s) arrows", "Q(s, a) triangles", "state visits"):
        page.get_by_text(mode, exact=True).click()
        settled(page)
        # the cells as measured when the condition held (a 15 s picture refresh may redraw them after)
        cells = page.wait_for_function(
            READABLE_CELLS.replace(
                "return cells;", "return cells.length >= 2 && Math.min(...cells) >= 45 ? cells : null;"
            )
        ).json_value()
        assert len(cells) >= 2 and min(cells) >= 45, (mode, cells)  # both runs, cells ≥ 45 px
        page.screenshot(path=tmp_path / f"{mode[:5]}.png")
    no_exception(page)


def test_on_a_phone_run_controls_fit_one_row_and_charts_the_width(server, page: Page):
    page.set_viewport_size({"width": 390, "height": 844})
    page.goto(server.url)
    page.get_by_role("button", name=re.compile("Start")).click()
    expect(live(page).get_by_text(re.compile(r"running · episode \d+/1000")).first).to_be_visible()
    controls = [button(page, f"{kind}-").first for kind in ("pause", "stop", "remove")]
    controls[0].scroll_into_view_if_needed()
    tops = [round(c.bounding_box()["y"]) for c in controls]
    assert len(set(tops)) == 1, tops  # pause, stop and remove side by side
    page.wait_for_function(curves_js("return curves.length === 3;"))
    widths = page.evaluate(curves_js("return curves.map(u => u.width);"))
    assert min(widths) >= 0.8 * 390 - 40, widths  # side-by-side charts stack: each takes the width
    below = page.evaluate(
        curves_js(
            "return curves.every(u => u.root.querySelector('.u-legend').getBoundingClientRect().top"
            " >= u.over.getBoundingClientRect().bottom);"
        )
    )
    assert below  # the legend sits under the chart, not beside it
    # each run line's parts stack one under another, none drawn over the next
    tops = (
        live(page)
        .locator(".run-line")
        .first.evaluate(
            """el => [...el.querySelectorAll('.name, .bar, .run-progress, .detail')].map(e => {
             const r = e.getBoundingClientRect(); return [r.top, r.bottom, r.right]; })"""
        )
    )
    assert all(a[1] <= b[0] + 1 for a, b in zip(tops, tops[1:])), tops
    assert max(right for _, _, right in tops) <= 390, tops
    no_exception(page)
