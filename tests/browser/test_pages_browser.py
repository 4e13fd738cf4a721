"""Every page in a real browser, and a run that outlives its server (train, restart, find it
in the library, export it)."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Page, expect

from harness.browser import live, settled
from rlinf.store.export import EPISODE_COLUMNS

PAGES = [  # menu title, URL path, a heading the page shows
    ("Train and watch", "", "Standard vs soft Q-learning, trained live"),
    ("Why β = 1 wanders", "theory", "Why soft Q-learning wanders"),
    ("β sweep", "beta_sweep", "β sweep"),
    ("Exact vs variational", "inference", "Exact vs variational inference"),
    ("Watch the solvers", "dp_steps", "Watch the solvers, sweep by sweep"),
    ("Multi-goal exploration", "multigoal", "Multi-goal exploration"),
    ("Deep: multi-goal", "deep_multigoal", "Deep: multi-goal"),
    ("Fine-tuning", "finetune", "Fine-tuning"),
    ("Robustness", "robustness", "Robustness: does soft optimality lose less when the world changes?"),
    ("Play the cliff", "play", "Play the cliff"),
    ("The class", "class_view", "The class: is soft optimality a good model of how people play?"),
    ("Run library", "library", "Run library"),
]
MENU_TITLES = [title for title, _, _ in PAGES]


def menu(page: Page):
    """The one shared sidebar menu (ui/menu.py)."""
    return page.locator(".st-key-menu")


def no_exception(page: Page) -> None:
    assert page.locator("[data-testid='stException']").count() == 0, page.locator(
        "[data-testid='stException']"
    ).all_inner_texts()


@pytest.mark.parametrize("title,path,heading", PAGES, ids=[p[0] for p in PAGES])
def test_a_deep_link_first_on_a_fresh_server(server, page: Page, title: str, path: str, heading: str):
    """The first request a new server sees is a deep link: the right page, the full menu, and no
    automatic pages/ list beside it."""
    page.goto(f"{server.url}/{path}")
    expect(page.get_by_role("heading", name=re.compile(re.escape(heading))).first).to_be_visible(timeout=60_000)
    # a page link is a skeleton until the browser has fetched its lazily loaded JS chunk, which a
    # fresh server busy with its first script run can take tens of seconds to serve under load
    expect(menu(page).locator("[data-testid='stPageLink']")).to_have_count(len(PAGES), timeout=90_000)
    links = menu(page).locator("[data-testid='stPageLink']").all_inner_texts()
    assert [text.split("\n")[-1] for text in links] == MENU_TITLES  # after the icon's ligature
    assert page.get_by_test_id("stSidebarNav").count() == 0
    no_exception(page)


@pytest.mark.parametrize("title,path,heading", PAGES, ids=[p[0] for p in PAGES])
def test_every_page_renders(shared_server, page: Page, title: str, path: str, heading: str):
    page.goto(shared_server.url)
    expect(page.get_by_text("New runs")).to_be_visible()
    menu(page).get_by_text(title, exact=True).click()
    expect(page.get_by_role("heading", name=re.compile(re.escape(heading))).first).to_be_visible()
    settled(page)  # the page's script ran to its end
    no_exception(page)


def test_run_outlives_its_server_and_exports_from_the_library(server, page: Page, tmp_path):
    page.goto(server.url)
    page.get_by_label("Episodes", exact=True).fill("200")
    page.get_by_label("Episodes", exact=True).press("Enter")
    page.get_by_role("slider").press("End")  # speed: max
    page.get_by_role("button", name=re.compile("Start")).click()
    expect(live(page).get_by_text("done · episode 200/200")).to_have_count(2, timeout=60_000)

    server.stop()
    server.start()

    page.goto(server.url)
    menu(page).get_by_text("Run library", exact=True).click()
    expect(page.get_by_role("heading", name="Run library")).to_be_visible()
    expect(page.get_by_text("2 of 2 run(s) shown")).to_be_visible()  # both runs, from the old server
    page.get_by_role("combobox", name="Selected runs").click()
    page.get_by_role("option", name=re.compile(r"^Q-learning · ")).click()
    page.keyboard.press("Escape")
    with page.expect_download() as info:
        page.get_by_role("button", name=re.compile(r"Download episodes CSV")).click()
    path = tmp_path / "runs.csv"
    info.value.save_as(path)
    lines = path.read_text().splitlines()
    assert lines[0].split(",")[: len(EPISODE_COLUMNS)] == list(EPISODE_COLUMNS)
    assert {line.split(",")[2] for line in lines[1:]} == {"q"}, {line.split(",")[0] for line in lines[1:]}
    assert len(lines) - 1 == 5 * 200  # the Q-learning run: the page's default 5 seeds
    no_exception(page)
