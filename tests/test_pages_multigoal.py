"""The multi-goal and fine-tuning pages run headless (AppTest), draw their figures, and caption
numbers they measured."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest






def click(at: AppTest, key: str) -> None:
    at.button(key=key).click()
    at.run()
    assert not at.exception, [e.message for e in at.exception]


def test_multigoal_page_trains_and_shows_goals_visits_and_values(open_page, captions):
    at = open_page("pages/multigoal.py")
    assert not at.get("plotly_chart")
    at.number_input(key="mg-seeds").set_value(2)
    at.number_input(key="mg-episodes").set_value(60)
    at.number_input(key="mg-rollouts").set_value(20)
    click(at, "mg-run")
    charts = at.get("plotly_chart")
    assert len(charts) == 7  # totals, 2 per-seed, 2 values, 2 visits
    assert '"type":"bar"' in charts[0].proto.spec.replace(" ", "")
    result = at.session_state["multigoal-result"]
    s = result.summary()
    text = captions(at)
    assert (f"soft reached {s['soft']['distinct_goals']:.2f} distinct goals on average per seed vs hard "
            f"{s['hard']['distinct_goals']:.2f}") in text  # fmt: skip
    at.selectbox(key="mg-pic-seed").set_value("seed 1")
    at.run()  # a widget rerun draws from the kept result: no retraining
    assert not at.exception and at.session_state["multigoal-result"] is result


def test_finetune_page_pretrains_shows_commitments_and_fine_tunes(open_page, captions):
    at = open_page("pages/finetune.py")
    at.number_input(key="ft-seeds").set_value(2)
    at.number_input(key="ft-pretrain").set_value(60)
    at.number_input(key="ft-episodes").set_value(20)
    click(at, "ft-pretrain-run")
    commit = at.dataframe[0].value  # AppTest does not expose a dataframe's key
    assert list(commit.columns) == ["seed", "hard: goal committed to", "soft: goal committed to"]
    assert "Hard seeds committed to" in captions(at)
    at.radio(key="ft-goal").set_value("south")
    click(at, "ft-run")
    assert len(at.get("plotly_chart")) == 2
    result = at.session_state["finetune-result"]
    assert result.config.goal == "south" and result.evaluation["hard-scratch"].n == 20
    summary = at.dataframe[1].value
    assert summary["condition"].tolist() == ["hard-pretrained", "soft-pretrained", "hard-scratch", "soft-scratch"]
    text = captions(at)
    assert "Only south pays" in text
    assert re.search(rf"threshold.*{result.threshold_return:.2f}", text, re.IGNORECASE)
    row = result.summary()["hard-scratch"]
    assert f"({row['reached']}/2 seeds)" in text
    assert at.get("download_button")


def test_finetune_page_goes_straight_to_fine_tuning_and_then_shows_commitments(open_page, captions):
    at = open_page("pages/finetune.py")
    at.number_input(key="ft-seeds").set_value(2)
    at.number_input(key="ft-pretrain").set_value(40)
    at.number_input(key="ft-episodes").set_value(10)
    click(at, "ft-run")
    assert len(at.get("plotly_chart")) == 2
    assert "Hard seeds committed to" in captions(at)  # pretrained within step 2, drawn after its rerun
