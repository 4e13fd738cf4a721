"""Play the cliff in a real browser: an episode played with the arrow keys is stored as a
demonstration, step for step, and the page fits it."""

from __future__ import annotations

import time

from playwright.sync_api import Page, expect

from rlinf.store.demos import DemoStore, demos_csv_text
from rlinf.store.runstore import RunStore

# Up from the start, right along the row above the cliff, down into the goal: CliffWalking's
# shortest path (actions 0 up, 1 right, 2 down).
KEYS = ["ArrowUp"] + ["ArrowRight"] * 11 + ["ArrowDown"]
ACTIONS = [0] + [1] * 11 + [2]
STATES = [36, 24, *range(25, 36)]
NEXT = [24, *range(25, 36), 47]


def stored_sets(db) -> list:
    with RunStore(db) as runs:
        store = DemoStore(runs)
        return [(r, store.get(r.demo_id)[1]) for r in store.list_sets(None, everyone=True)]


def wait_for_sets(db, count: int, timeout: float = 30.0) -> list:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        sets = stored_sets(db)
        if len(sets) >= count and all(r.steps for r, _ in sets):
            return sets
        time.sleep(0.3)
    raise AssertionError(f"expected {count} stored set(s), found {stored_sets(db)}")


def test_an_episode_played_with_the_keyboard_is_stored_step_for_step(server, page: Page):
    page.goto(f"{server.url}/play")
    grid = page.frame_locator("iframe[title='ui.play_grid.play_grid']")
    board = grid.locator("#board")
    expect(board.locator(".cell")).to_have_count(48)
    board.click()
    expect(board).to_have_attribute("data-state", "36")
    for key in KEYS[:-1]:
        board.press(key)
    expect(board).to_have_attribute("data-state", "35")  # every step drawn at once, no rerun
    expect(board).to_have_attribute("data-steps", "12")
    board.press(KEYS[-1])  # into the goal: the episode ends and goes to the server
    ((record, steps),) = wait_for_sets(server.db, 1)
    assert record.env == "CliffWalking-v1" and record.owner and record.episodes == 1
    assert steps.t.tolist() == list(range(13)) and steps.episode.tolist() == [0] * 13
    assert steps.state.tolist() == STATES
    assert steps.action.tolist() == ACTIONS
    assert steps.reward.tolist() == [-1.0] * 13
    assert steps.next_state.tolist() == NEXT
    expect(page.get_by_text(f"Kept episode 0 in set {record.demo_id}.")).to_be_visible()
    expect(board).to_have_attribute("data-state", "36")  # a new episode started at once

    # a fall: right from the start is the cliff (−100, back to the start), then end the episode
    board.press("ArrowRight")
    expect(grid.get_by_text("Fell off the cliff: -100, back to the start.")).to_be_visible()
    grid.get_by_role("button", name="End episode and keep it").click()
    deadline = time.monotonic() + 30
    while stored_sets(server.db)[0][0].episodes < 2 and time.monotonic() < deadline:
        time.sleep(0.3)
    record, steps = stored_sets(server.db)[0]
    assert record.episodes == 2
    fall = steps.select(steps.episode == 1)
    assert (fall.state.tolist(), fall.action.tolist(), fall.reward.tolist(), fall.next_state.tolist()) == (
        [36],
        [1],
        [-100.0],
        [36],
    )

    # the set's CSV, built on click through the pages' one download path (ui.downloads, the row cap)
    download = page.get_by_role("button", name="Download the set as CSV")
    with page.expect_download() as info:
        download.click()
    assert open(info.value.path(), encoding="utf-8").read() == demos_csv_text(steps)

    page.get_by_role("button", name="Fit β and ε").click()
    expect(page.get_by_text("On 14 steps in 2 episodes (γ = 0.95)")).to_be_visible(timeout=90_000)
    assert page.locator("[data-testid='stException']").count() == 0
