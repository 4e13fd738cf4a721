"""Words on every page say what the page measures now: no paragraph about an earlier version of
itself (history lives in git), and an arrow that agrees with its words."""

from __future__ import annotations

import pytest
from streamlit.testing.v1 import AppTest

from ui.menu import MENU

PAGES = [path for entries in MENU.values() for path, *_ in entries]
PAST = ("earlier version", "correction:", "withdrawn", "used to ", "previous version", "no longer")


def page_text(at: AppTest) -> str:
    """Every prose element the page drew (titles, markdown, captions, alerts, metric labels)."""
    kinds = ("title", "header", "subheader", "markdown", "caption", "info", "warning", "success", "error")
    parts = [el.value for kind in kinds for el in at.get(kind)]
    parts += [f"{m.label} {m.value} {m.proto.delta}" for m in at.metric]
    return "\n".join(str(p) for p in parts).lower()


@pytest.mark.parametrize("path", PAGES)
def test_no_page_narrates_its_own_past(db, open_page, path: str):
    at = open_page(path)
    text = page_text(at)
    assert text.strip(), path  # the page said something
    assert not [w for w in PAST if w in text], (path, [w for w in PAST if w in text])


@pytest.mark.parametrize(("beta", "arrow", "words"), [(0.5, "UP", "gains"), (100.0, "DOWN", "loses")])
def test_the_uniform_step_arrow_points_the_way_its_words_say(db, open_page, beta: float, arrow: str, words: str):
    """At β = 100 a uniform step loses: the arrow points down (it pointed up, in green)."""
    at = open_page("pages/theory.py")
    at.select_slider(key="theory-beta").set_value(beta).run()
    (step,) = [m for m in at.metric if "uniform step" in m.label]
    assert step.proto.delta == f"a uniform step {words}"
    assert step.proto.direction == getattr(type(step.proto).MetricDirection, arrow)
    assert step.proto.color == type(step.proto).MetricColor.GRAY  # no colour verdict on wandering
