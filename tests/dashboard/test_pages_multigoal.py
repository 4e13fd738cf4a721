"""The multi-goal and fine-tuning pages run headless (AppTest), draw their figures, and caption
numbers they measured."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
from streamlit.testing.v1 import AppTest

from rlinf.core.envs import GOAL_NAMES
from rlinf.study.finetune import CONDITIONS
from ui import state


def unescaped(text: str) -> str:
    """Caption text with the markdown escapes of ui.text.plain undone."""
    return re.sub(r"\\(.)", r"\1", text)


def decoded(a) -> np.ndarray:
    """A plotly array from a chart's JSON spec: a list, or {"dtype", "bdata"} base64."""
    if isinstance(a, dict):
        return np.frombuffer(base64.b64decode(a["bdata"]), dtype=a["dtype"]).astype(np.float64)
    return np.asarray(a, dtype=np.float64)


def click(at: AppTest, key: str) -> None:
    at.button(key=key).click()
    at.run()
    assert not at.exception, [e.message for e in at.exception]


def test_multigoal_page_trains_and_shows_goals_visits_and_values(open_page, captions):
    at = open_page("pages/multigoal.py")
    assert not at.get("plotly_chart")
    at.number_input(key="mg-seeds").set_value(2)
    at.number_input(key="mg-episodes").set_value(500)
    at.number_input(key="mg-rollouts").set_value(20)
    click(at, "mg-run")
    charts = at.get("plotly_chart")
    assert len(charts) == 7  # totals, 2 per-seed, 2 values, 2 visits
    assert '"type":"bar"' in charts[0].proto.spec.replace(" ", "")
    result = at.session_state["multigoal-result"]
    assert result.pretrained.config.hard_policy == "argmax"
    text = unescaped(captions(at))
    assert all(line in text for line in result.verdict_lines()) and "tied_at_start" in text
    assert " ".join(result.verdict_lines()) == result.verdict()  # the CLI's paragraph, unchanged
    for element in (*at.caption, *at.subheader):
        assert len(unescaped(element.value).split()) <= 80, element.value  # no paragraph over 80 words
    # 2/2 hard seeds are tied at the start: arg max sends both north by the tie rule, so no verdict on commitment
    assert "2/2 hard seeds hold exactly equal Q" in text and "no verdict on whether hard agents commit" in text
    assert "every hard seed commits to one goal" not in text and "as the study's §4 says" not in text
    summary = result.summary()
    headline = unescaped(at.subheader[0].value)
    assert headline == result.headline() and headline.endswith("(the tie rule decides).")  # 2/2 tied
    assert f"goal entropy {summary['soft']['goal_entropy']:.2f} of at most 1.39 nats" in headline
    assert f"in {summary['hard']['seeds_committed']}/2 seeds, 2 of them only because tied Q-values" in headline
    seeds = at.dataframe[0].value
    assert list(seeds.columns[:3]) == ["agent", "seed", "p_north"] and len(seeds) == 4
    assert seeds[seeds["agent"] == "hard"]["largest_share"].tolist() == [1.0, 1.0]
    at.selectbox(key="mg-pic-seed").set_value("seed 1")
    at.run()  # a widget rerun draws from the kept result: no retraining
    assert not at.exception and at.session_state["multigoal-result"] is result


def test_multigoal_page_with_split_ties_says_it_measures_the_tie_rule(open_page, captions):
    at = open_page("pages/multigoal.py")
    at.number_input(key="mg-seeds").set_value(2)
    at.number_input(key="mg-episodes").set_value(500)
    at.number_input(key="mg-rollouts").set_value(10)
    at.radio(key="mg-hard-policy").set_value("split")
    click(at, "mg-run")
    text = unescaped(captions(at))
    assert "2/2 hard seeds hold exactly equal Q" in text and "measures the tie rule" in text
    at.number_input(key="mg-perturb").set_value(1e-6)
    click(at, "mg-run")
    result = at.session_state["multigoal-result"]
    assert result.pretrained.config.perturb == 1e-6
    assert "every hard seed commits to one goal" in captions(at)


def test_finetune_page_pretrains_shows_goals_and_fine_tunes(open_page, captions):
    at = open_page("pages/finetune.py")
    at.number_input(key="ft-seeds").set_value(2)
    at.number_input(key="ft-pretrain").set_value(60)
    at.number_input(key="ft-episodes").set_value(20)
    at.number_input(key="ft-hold").set_value(3)
    click(at, "ft-pretrain-run")
    commit = at.dataframe[0].value  # AppTest does not expose a dataframe's key
    assert list(commit.columns) == [
        "seed",
        "hard: likeliest goal (share)",
        "hard: goal entropy (nats)",
        "hard: first moves tied",
        "soft: likeliest goal (share)",
        "soft: goal entropy (nats)",
        "soft: first moves tied",
    ]
    tied = int((commit["hard: first moves tied"] > 1).sum())
    assert len(commit) == 4  # 2 seeds a block, 2 blocks by default
    assert f"{tied}/4 hard seeds hold exactly equal Q" in unescaped(captions(at))
    at.radio(key="ft-goal").set_value("south")
    click(at, "ft-run")
    assert len(at.get("plotly_chart")) == 2
    result = at.session_state["finetune-result"]
    assert list(result.runs) == ["south"] and result.config.hold == 3
    exact = json.loads(at.get("plotly_chart")[0].proto.spec)
    assert exact["layout"]["yaxis"]["title"]["text"] in ("expected return (exact)", "expected return (exact, symlog)")
    assert exact["layout"]["xaxis"]["title"]["text"] == "fine-tuning episodes (0: before)"
    first = next(t for t in exact["data"] if t.get("name") == "hard-pretrained/q" and "customdata" in t)
    x, y = decoded(first["x"]), decoded(first["customdata"])  # customdata: the mean in reward units
    np.testing.assert_array_equal(x, np.arange(21))  # column 0, before fine-tuning, is drawn at x = 0
    np.testing.assert_allclose(y, result.evaluation("hard-pretrained/q").mean(axis=0))
    assert exact["layout"]["legend"]["title"]["text"].endswith("over 4 seeds")  # one goal: the band is over seeds
    from rlinf.study.finetune_words import LEGEND, by_threshold, headline, student_table

    assert unescaped(at.subheader[0].value) == headline(result)
    assert at.dataframe[1].value["answer"].tolist() == student_table(result)["answer"]
    moves = at.dataframe[2].value
    assert moves["depends on the threshold"].tolist() == by_threshold(result)["depends on the threshold"]
    verdict = at.dataframe[3].value
    assert verdict["learner"].tolist() == ["q", "q", "soft", "soft"] and verdict["seeds"].tolist() == ["0–1", "2–3"] * 2
    words = {v.word for v in result.verdicts().values()}
    assert set(verdict["verdict"]) == words and result.replicates == 2
    assert at.dataframe[4].value["code"].tolist() == list(LEGEND)
    summary = at.dataframe[5].value
    assert summary["condition"].tolist() == list(CONDITIONS)
    text = unescaped(captions(at))
    assert "Paying goal(s): south" in text and [t.value for t in at.text] == result.verdict_lines()
    for element in (*at.text, *at.caption, *at.subheader):
        assert len(unescaped(element.value).split()) <= 80, element.value  # no paragraph over 80 words
    assert "also evaluated with the other tie rule" in text
    run = result.runs["south"]
    assert f"Q-learning {run.threshold_return('scratch/q'):.2f} (optimum {run.optimum['q']:.2f})" in text
    assert f"soft Q {run.threshold_return('scratch/soft'):.2f} (optimum {run.optimum['soft']:.2f})" in text
    row = result.summary()["hard-pretrained/q"]
    assert summary["reached and held"].tolist()[0] == f"{row['held']}/{row['runs']}"
    assert at.get("download_button")


def test_finetune_page_goes_straight_to_all_four_goals(open_page, captions):
    at = open_page("pages/finetune.py")
    at.number_input(key="ft-seeds").set_value(2)
    at.number_input(key="ft-pretrain").set_value(40)
    at.number_input(key="ft-episodes").set_value(10)
    at.number_input(key="ft-hold").set_value(2)
    click(at, "ft-run")
    assert len(at.get("plotly_chart")) == 2
    result = at.session_state["finetune-result"]
    assert list(result.runs) == list(GOAL_NAMES)
    assert "Paying goal(s): north, east, south, west" in unescaped(captions(at))
    spec = json.loads(at.get("plotly_chart")[0].proto.spec)
    assert spec["layout"]["legend"]["title"]["text"].endswith("over 4 seeds × 4 goals")
    by_goal = at.dataframe[-1].value
    assert list(by_goal.columns) == ["condition", *GOAL_NAMES]


def errors(at: AppTest) -> list[str]:
    """The st.error lines, with the markdown escapes undone."""
    return [re.sub(r"\\(.)", r"\1", e.value) for e in at.error]


def test_multigoal_page_refuses_out_of_range_numbers_in_one_line(open_page):
    at = open_page("pages/multigoal.py")
    for key, value, message in (
        ("mg-seeds", 5000, "seeds must be a whole number in 1..1,000, got 5000"),
        ("mg-episodes", 2.5, "training episodes must be a whole number in 1..1,000,000, got 2.5"),
        ("mg-beta", 1e6, "β must be a number in [0.001, 10000], got 1e+06"),
        ("mg-rollouts", -5, "rollouts must be a whole number in 1..1,000,000, got -5"),
        ("mg-perturb", 20, "perturbation must be a number in [0, 10), got 20"),
    ):
        default = at.number_input(key=key).value
        at.number_input(key=key).set_value(value).run()
        assert not at.exception
        assert errors(at) == [message] and at.number_input(key=key).value == value
        assert at.button(key="mg-run").disabled
        at.number_input(key=key).set_value(default).run()
        assert not at.error


def test_multigoal_settings_and_result_survive_a_page_change(open_page):
    at = open_page("pages/multigoal.py")
    at.number_input(key="mg-seeds").set_value(2)
    at.number_input(key="mg-episodes").set_value(100)
    at.number_input(key="mg-rollouts").set_value(10)
    at.radio(key="mg-hard-policy").set_value("split")
    click(at, "mg-run")
    result = at.session_state["multigoal-result"]
    at.switch_page("pages/beta_sweep.py").run()
    at.switch_page("pages/multigoal.py").run()
    assert not at.exception
    assert at.number_input(key="mg-seeds").value == 2 and at.radio(key="mg-hard-policy").value == "split"
    assert at.session_state["multigoal-result"] is result
    assert "the settings above have changed" not in "\n".join(c.value for c in at.caption)


def test_finetune_page_refuses_out_of_range_numbers_in_one_line(open_page):
    at = open_page("pages/finetune.py")
    for key, value, message in (
        ("ft-seeds", 0, "seeds must be a whole number in 1..1,000, got 0"),
        ("ft-episodes", 999999999, "fine-tuning episodes must be a whole number in 1..1,000,000, got 1e+09"),
        ("ft-hold", 2.5, "held for must be a whole number in 1..1,000,000, got 2.5"),
        ("ft-eps", 7, "ε must be a number in [0, 1], got 7"),
        ("ft-threshold", 0, "threshold must be a number in (0, 1], got 0"),
    ):
        default = at.number_input(key=key).value
        at.number_input(key=key).set_value(value).run()
        assert not at.exception
        assert errors(at) == [message] and at.number_input(key=key).value == value
        assert not at.button  # nothing to press until the settings are allowed
        at.number_input(key=key).set_value(default).run()
        assert not at.error and at.button(key="ft-run")


def test_finetune_settings_survive_a_page_change(open_page):
    at = open_page("pages/finetune.py")
    at.number_input(key="ft-seeds").set_value(2)
    at.number_input(key="ft-pretrain").set_value(60)
    at.number_input(key="ft-episodes").set_value(20)
    at.radio(key="ft-goal").set_value("east")
    click(at, "ft-run")
    result = at.session_state["finetune-result"]
    at.switch_page("pages/library.py").run()
    at.switch_page("pages/finetune.py").run()
    assert not at.exception
    assert at.number_input(key="ft-seeds").value == 2 and at.radio(key="ft-goal").value == "east"
    assert at.session_state["finetune-result"] is result and len(at.get("plotly_chart")) == 2
    assert "the settings above have changed" not in "\n".join(c.value for c in at.caption)


def test_training_needs_a_free_slot_and_says_so_in_one_line(open_page):
    at = open_page("pages/multigoal.py")
    at.number_input(key="mg-seeds").set_value(2)
    at.number_input(key="mg-episodes").set_value(50)
    held = [state.manager().take_slot("other work") for _ in range(state.MAX_ACTIVE)]  # the server is full
    try:
        click(at, "mg-run")
        assert len(at.error) == 1 and "run the multi-goal training" in at.error[0].value
        assert "multigoal-result" not in at.session_state
        at.switch_page("pages/finetune.py").run()
        at.number_input(key="ft-seeds").set_value(2)
        at.number_input(key="ft-pretrain").set_value(50)
        click(at, "ft-pretrain-run")
        assert len(at.error) == 1 and "run the pretraining" in at.error[0].value
        click(at, "ft-run")
        assert len(at.error) == 1 and "run the pretraining" in at.error[0].value
        assert "finetune-result" not in at.session_state
    finally:
        for slot in held:
            slot.release()
    click(at, "ft-run")
    assert not at.error and "finetune-result" in at.session_state
