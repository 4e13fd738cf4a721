"""The Robustness page headless (AppTest): the default study on a click, its charts and verdict,
the views without retraining, and bad input as one st.error."""

from __future__ import annotations

import json

import pytest

from rlinf.core.config import ConfigError, parse_betas
from rlinf.study.robustness import comparisons, hangs_on, headline, mechanism_lines, student_table
from ui.text import plain


def run_default(at) -> None:
    at.button(key="robust-run").click()
    at.run()
    assert not at.exception and not at.error, [e.value for e in at.error]


def trace_names(at) -> list[set[str]]:
    return [{t.get("name") for t in json.loads(c.proto.spec)["data"]} for c in at.get("plotly_chart")]


def test_the_default_study_draws_both_charts_and_states_its_verdict(open_page):
    at = open_page("pages/robustness.py")
    assert not at.get("plotly_chart")
    run_default(at)
    _, result = at.session_state["robust-result"]
    assert result.config.betas == (3.0, 10.0) and result.config.all_seeds == 12
    names = trace_names(at)
    assert len(names) == 2
    assert {"q-split", "sarsa-split", "soft-b3", "soft-b10"} <= names[0] and "q-first" not in names[0]
    assert at.subheader[0].value == plain(headline(result, "slip", "discounted"))
    answer = at.dataframe[0].value
    assert list(answer["agent"]) == student_table(result, "slip", "discounted")["agent"]
    assert list(answer["agent"]) == [
        "soft Q-learning, β = 3", "soft Q-learning, β = 10", "SARSA", "Q-learning (either tie rule)",
    ]  # fmt: skip
    shown = [t.value for t in at.text]
    expected = [c.sentence() for c in comparisons(result, "split", "discounted", ("slip",))]
    assert shown[: len(expected)] == expected
    assert shown[len(expected) :] == mechanism_lines(result, "slip", "discounted", "split")
    assert at.get("download_button")
    grid = at.dataframe[1].value
    assert list(grid["agent"]) == ["soft-b3", "soft-b10", "sarsa"]
    assert list(grid.columns)[1:] == [
        f"{reading}: {ties}, {conv}"
        for reading in ("level", "change")
        for ties in ("split", "first")
        for conv in ("discounted", "capped")
    ]
    assert grid.loc[0, "change: first, capped"] == hangs_on(result, "slip")[0]["change: first, capped"]
    legend = at.dataframe[2].value
    codes = set(grid.iloc[:, 1:].to_numpy().ravel())
    spelled = " ".join(legend["code"])
    assert all(code in spelled for code in codes), codes
    for element in (*at.text, *at.caption, *at.subheader):
        assert len(str(element.value).split()) <= 80, element.value  # no paragraph over 80 words


def test_the_views_change_without_training_again(open_page):
    at = open_page("pages/robustness.py")
    run_default(at)
    _, result = at.session_state["robust-result"]
    at.radio(key="robust-ties").set_value("first")
    at.radio(key="robust-kind").set_value("wind")
    at.radio(key="robust-convention").set_value("capped")
    at.radio(key="robust-measure").set_value("return")
    at.radio(key="robust-reading").set_value("change")
    at.run()
    assert not at.exception and at.session_state["robust-result"][1] is result
    names = trace_names(at)
    assert "q-first" in names[0] and "optimum (exact)" in names[0]
    expected = [c.sentence() for c in comparisons(result, "first", "capped", ("wind",), "change")]
    assert all("change from each agent's own p = 0" in line for line in expected)
    assert [t.value for t in at.text][: len(expected)] == expected
    loops = result.optimum_loops_from("wind")
    assert loops is not None and any(
        f"From p = {loops:g} on, the optimum at γ = 0.95 itself never reaches the goal" in c.value for c in at.caption
    )


def test_bad_betas_and_too_many_are_one_error_each(open_page):
    at = open_page("pages/robustness.py")
    at.text_input(key="robust-betas").set_value("3,zero")
    at.run()
    with pytest.raises(ConfigError) as refused:
        parse_betas("3,zero", "β")
    assert [e.value for e in at.error] == [plain(refused.value)] and "'zero'" in str(refused.value)
    at.text_input(key="robust-betas").set_value("1,3,10,30")
    at.run()
    assert [e.value for e in at.error] == ["at most 3 βs on this page, got 4; the CLI takes more"]
    at.text_input(key="robust-betas").set_value("3")
    at.number_input(key="robust-seeds").set_value(11)
    at.run()
    assert [e.value for e in at.error] == ["seeds per block must be a whole number in 6..10, got 11"]
    assert not at.exception


def test_a_study_stopped_before_it_finished_is_reported_once(open_page):
    at = open_page("pages/robustness.py")
    at.session_state["robust-running"] = object()  # what a study leaves when Streamlit stops its script
    at.run()
    assert [w.value for w in at.warning] == [
        "The last study was cancelled before it finished (leaving the page or editing a field stops it)."
    ]
    at.run()
    assert not at.warning and "robust-result" not in at.session_state
